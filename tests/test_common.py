"""experiments.common: what the studies share (hand-computed cases)."""

import json

import numpy as np

from experiments import common
from ppo_mjx import notebook


def test_one_tiny_sizing_shared_with_the_tests_and_notebooks():
    cfg = common.tiny_config(3)
    assert {k: cfg[k] for k in notebook.TINY_CONFIG} == notebook.TINY_CONFIG
    assert cfg["total_steps"] == 8 * 16 * 3  # 8 envs x 16 steps per update, 3 updates


def test_json_writes_non_finite_numbers_as_null(tmp_path):
    path = tmp_path / "x.json"
    common.write_json(str(path), {1: np.float32(0.5), "a": [np.nan, np.inf, np.int64(3), np.bool_(True)]})
    assert json.loads(path.read_text()) == {"1": 0.5, "a": [None, None, 3, True]}
    assert common.fmt({"mean": 1.23456, "ci": 0.0123}) == "1.23 ± 0.012"
    assert common.fmt({"mean": 2.0, "ci": None}) == "2" and common.fmt({"mean": None}) == "–"


def test_a_block_is_replaced_in_place_or_appended(tmp_path):
    text = "# R\n\nbefore\n<!-- b -->\nold\n<!-- /b -->\nafter\n"
    assert common.replace_block(text, "<!-- b -->", "<!-- /b -->", "<!-- b -->\nnew\n<!-- /b -->") == (
        "# R\n\nbefore\n<!-- b -->\nnew\n<!-- /b -->\nafter\n"
    )
    assert common.replace_block("# R\n\n", "<!-- b -->", "<!-- /b -->", "<!-- b -->x<!-- /b -->") == (
        "# R\n\n<!-- b -->x<!-- /b -->\n"
    )
    path = tmp_path / "new.md"
    common.write_block(str(path), "<!-- b -->", "<!-- /b -->", "<!-- b -->x<!-- /b -->")
    assert path.read_text() == "# Results\n\n<!-- b -->x<!-- /b -->\n"
