"""CPU smoke run of the benchmark: the script runs and writes its files (no speed is checked)."""
import json

from experiments.bench.__main__ import main


def test_bench_quick_writes_json_and_markdown(tmp_path):
    main(["--quick", "--envs", "pendulum", "--sections", "raw,fused,sweep,scaling", "--out", str(tmp_path)])
    res = json.load(open(tmp_path / "benchmarks_quick.json"))
    assert res["info"]["platform"] == "cpu"
    assert res["raw"][0]["steps_per_s"] > 0 and res["fused"][0]["ratio_to_raw"] > 0
    assert set(res["fused"][0]["breakdown_s_per_update"]) == {"physics", "policy_forward_and_sampling", "gae_and_sgd", "total"}
    assert res["sweep"]["sequential_s"] > 0 and len(res["scaling"]) == 2
    md = (tmp_path / "benchmarks_quick.md").read_text()
    for heading in ("## Raw physics", "## Fused training", "## Sweep scaling", "## Scaling curve", "## Goals"):
        assert heading in md
