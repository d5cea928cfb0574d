"""Report 2's hyperparameter claims (experiments.unity_studies): the grids hold the report's
settings, each claim is tested on the data it names, and a tiny pendulum study runs end to end."""

import json
import os

import numpy as np
import pytest

from experiments import claims, unity_studies
from ppo_mjx import presets


def test_the_grids_hold_the_reports_settings():
    names, grid = unity_studies.settings("pendulum")
    assert names == ["orange", "blue"]
    assert grid == {"learning_rate": [3e-4, 3e-5], "entropy_coef": [0.005, 0.01], "clip_ratio": [0.2, 0.1]}
    names, grid = unity_studies.settings("biped")
    assert len(names) == 12 and grid["fall_detection"] == [False] * 6 + [True] * 6
    red = presets.get("biped_red").config
    assert (
        [grid[f][0] for f in unity_studies.TUNED] == [6e-5, 2e-4, 0.25, 0.93] == [red[f] for f in unity_studies.TUNED]
    )
    defaults = names.index("ML-Agents defaults, fall detection off")
    assert [grid[f][defaults] for f in unity_studies.TUNED] == [3e-4, 5e-3, 0.2, 0.95]
    lr = names.index("lr 3e-4, fall detection on")  # one field departs, the others stay red's
    assert [grid[f][lr] for f in unity_studies.TUNED] == [3e-4, 2e-4, 0.25, 0.93] and grid["fall_detection"][lr]


def test_biped_claims_read_the_evaluation_distance():
    """Red walks 10 m and the others 5 m without fall detection; with it all walk 8 m: red is
    best (agrees) and the settings differ less with fall detection (agrees)."""
    names, _ = unity_studies.settings("biped")
    rng = np.random.default_rng(0)
    evaluation = [
        {"distance_per_seed": ((10.0 if i == 0 else 5.0) if i < 6 else 8.0) + rng.normal(0, 0.2, 5)} for i in range(12)
    ]
    summary = {"points": [{"final_return_per_seed": [0.0] * 5} for _ in names]}
    red, tuning = unity_studies.decide_claims("biped", names, summary, {}, evaluation)
    assert red["verdict"] == "agrees" and set(red["comparisons"]) == {
        "lr 3e-4",
        "beta 5e-3",
        "epsilon 0.2",
        "lambd 0.95",
        "ML-Agents defaults",
    }
    assert red["effect"] == pytest.approx(min(c["effect"] for c in red["comparisons"].values()), abs=1.0)
    assert tuning["verdict"] == "agrees" and tuning["effect"] > 1.5  # sd(10, 5 x 5) = 2.04 against ~0.2
    assert [c["p_holm"] for c in (red, tuning)] == claims.holm([red["p"], tuning["p"]])


def test_a_tiny_pendulum_study_writes_its_claims(tmp_path):
    out = str(tmp_path / "pendulum")
    decided = unity_studies.run_study("pendulum", out, tiny=True, progress=False)
    assert [c["claim"].split(" ")[0] for c in decided] == ["blue", "orange"]
    saved = json.load(open(os.path.join(out, "claims.json")))
    assert saved["names"] == ["orange", "blue"] and saved["seeds"] == [0, 1]
    blue_vs_orange = saved["claims"][0]
    summary = json.load(open(os.path.join(out, "summary.json")))
    finals = [p["final_return_per_seed"] for p in summary["points"]]
    assert blue_vs_orange["inputs"] == {"a": finals[1], "b": finals[0], "better": "higher"}  # blue, orange
    as_json = lambda c: json.dumps(c, sort_keys=True)
    assert as_json(claims.recompute(saved["claims"])) == as_json(saved["claims"])  # the record alone decides
    assert blue_vs_orange["effect"] == pytest.approx(np.mean(finals[1]) - np.mean(finals[0]))  # paired, blue - orange
    md = open(os.path.join(out, "claims.md")).read()
    assert all(f"**{c['verdict']}**" in md for c in decided) and "Holm-adjusted" in md
    with pytest.raises(ValueError, match="what the study varies"):
        unity_studies.run_study("pendulum", str(tmp_path / "x"), tiny=True, env_options={"learning_rate": 1.0})
