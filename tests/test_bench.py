"""CPU smoke run of the benchmark: the script runs and writes its files (no speed is checked)."""
import json

import pytest

from experiments.bench.__main__ import main


def test_bench_quick_writes_json_and_markdown(tmp_path):
    main(["--quick", "--envs", "pendulum", "--sections", "raw,fused,sweep,scaling,profile", "--workers", "2", "--out", str(tmp_path)])
    res = json.load(open(tmp_path / "benchmarks_quick.json"))
    assert res["info"]["platform"] == "cpu"
    assert res["raw"][0]["steps_per_s"] > 0 and res["fused"][0]["ratio_to_raw"] > 0
    assert set(res["fused"][0]["breakdown_s_per_update"]) == {"physics", "policy_forward_and_sampling", "gae_and_sgd", "total"}
    assert res["sweep"]["sequential_s"] > 0 and [r["num_envs"] for r in res["scaling"]] == [16, 32]
    assert res["scaling"][0] == res["fused"][0]  # the same program is measured once
    prof = res["profile"]
    assert prof["kernels"] > 0 and sum(prof["fraction"].values()) == pytest.approx(1.0)
    assert {k for k, v in prof["s_per_update"].items() if v > 0} >= {"physics", "policy", "update"}, prof
    md = (tmp_path / "benchmarks_quick.md").read_text()
    for heading in ("## Raw physics", "## Fused training", "## Sweep scaling", "## Scaling curve", "## Profile", "## Goals"):
        assert heading in md


def test_bench_brax_sections_merge_into_an_earlier_run(tmp_path):
    main(["--quick", "--envs", "pendulum", "--sections", "raw", "--out", str(tmp_path)])
    main(["--quick", "--envs", "pendulum", "--sections", "brax,race", "--merge", "--out", str(tmp_path)])
    res = json.load(open(tmp_path / "benchmarks_quick.json"))
    assert res["raw"][0]["steps_per_s"] > 0  # kept from the first run
    # a partial rerun of a table section replaces its own rows and keeps the others, stamped
    first = json.load(open(tmp_path / "benchmarks_quick.json"))
    first["raw"].append({"env": "biped", "num_envs": 16, "steps_per_s": 1.0, "compile_s": 1.0})
    json.dump(first, open(tmp_path / "benchmarks_quick.json", "w"))
    main(["--quick", "--envs", "pendulum", "--sections", "raw", "--merge", "--out", str(tmp_path)])
    rows = {r["env"]: r for r in json.load(open(tmp_path / "benchmarks_quick.json"))["raw"]}
    assert rows["biped"]["steps_per_s"] == 1.0 and "measured" in rows["biped"]
    assert "measured" not in rows["pendulum"] and rows["pendulum"]["steps_per_s"] != first["raw"][0]["steps_per_s"]
    res = json.load(open(tmp_path / "benchmarks_quick.json"))
    assert set(res["measured"]) == {"raw", "brax", "race"}
    (brax,) = res["brax"]
    assert brax["ours_steps_per_s"] > 0 and brax["brax_steps_per_s"] > 0
    assert res["race"]["brax"]["curve"] and res["race"]["ours"]["curve"]
    md = (tmp_path / "benchmarks_quick.md").read_text()
    assert "## Against Brax's PPO: speed" in md and "## Raw physics" in md


def test_bench_rejects_an_unknown_section(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--quick", "--sections", "raw,warp", "--out", str(tmp_path)])
    assert "allowed: raw,fused,scaling,profile,brax,race,sweep" in capsys.readouterr().err
