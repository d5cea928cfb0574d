"""CPU smoke run of the benchmark: the script runs and writes its files (no speed is checked)."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from experiments.bench.__main__ import main


# a device stamp for reports built from hand-made rows
GPU_INFO = {
    "device": "GPU",
    "platform": "gpu",
    "num_devices": 1,
    "jax": "0",
    "mujoco": "0",
    "mujoco_mjx": "0",
    "brax": "0",
    "date": "today",
}


def test_bench_quick_writes_json_and_markdown(tmp_path):
    main(
        [
            "--quick",
            "--envs",
            "pendulum",
            "--sections",
            "raw,fused,resets,sweep,scaling,profile",
            "--workers",
            "2",
            "--out",
            str(tmp_path),
        ]
    )
    res = json.load(open(tmp_path / "benchmarks_quick.json"))
    resets = res["resets"][0]
    assert set(resets["fused_steps_per_s"]) == set(resets["raw_steps_per_s"]) == {"pool", "per_step"}
    assert resets["fused_speedup"] == pytest.approx(
        resets["fused_steps_per_s"]["pool"] / resets["fused_steps_per_s"]["per_step"]
    )
    assert res["info"]["platform"] == "cpu"
    assert res["raw"][0]["steps_per_s"] > 0 and res["fused"][0]["ratio_to_raw"] > 0
    assert set(res["fused"][0]["breakdown_s_per_update"]) == {
        "physics",
        "policy_forward_and_sampling",
        "gae_and_sgd",
        "total",
    }
    assert res["sweep"]["sequential_s"] > 0 and [r["num_envs"] for r in res["scaling"]] == [16, 32]
    assert res["scaling"][0] == res["fused"][0]  # the same program is measured once
    prof = res["profile"]
    assert prof["kernels"] > 0 and sum(prof["fraction"].values()) == pytest.approx(1.0)
    assert {k for k, v in prof["s_per_update"].items() if v > 0} >= {"physics", "policy", "update"}, prof
    assert prof["compiler_options"] == {"xla_gpu_enable_command_buffer": ""}  # for the profiled program only
    md = (tmp_path / "benchmarks_quick.md").read_text()
    for heading in (
        "## Raw physics",
        "## Fused training",
        "## Reset pool against",
        "## Sweep scaling",
        "## Scaling curve",
        "## Profile",
        "## Goals",
    ):
        assert heading in md
    assert "(command buffers off, so that every kernel keeps its HLO op in the trace)" in md


def test_bench_compile_section_reports_cold_and_warm_starts_against_the_goals():
    from experiments.bench import device_info
    from experiments.bench.report import markdown

    rows = [
        {
            "env": "franka_lift",
            "preset": "lift_skrl",
            "num_envs": 4096,
            "cold_compile_s": 41.0,
            "cold_first_update_s": 55.0,
            "warm_compile_s": 0.0,
            "warm_first_update_s": 4.0,
            "warm_cache_hits": 2,
        },
        {
            "env": "pendulum",
            "preset": "pendulum_gpu",
            "num_envs": 4096,
            "cold_compile_s": 6.0,
            "cold_first_update_s": 9.0,
            "warm_compile_s": 0.0,
            "warm_first_update_s": 3.0,
            "warm_cache_hits": 2,
        },
    ]
    md = markdown({"info": device_info(), "compile": rows})
    assert (
        "## Compile, per task preset, fresh processes" in md and "| franka_lift | lift_skrl | 4,096 | 41 | 55 |" in md
    )
    goals = {
        line.split(" | ")[0]: line for line in md.splitlines() if line.startswith("| cold") or line.startswith("| warm")
    }
    assert "**no**" in goals["| cold compile ≤ 30 s on every task's preset (4,096 envs)"]  # lift's 41 s > 30 s
    warm = next(v for k, v in goals.items() if k.startswith("| warm start"))
    assert "yes where measured" in warm and "**no**" not in warm  # 4 s and 3 s <= 5 s; biped and reach not measured


def test_bench_compile_parts_time_each_part_and_each_cut_loop():
    """The compile section's breakdown, measured (quick pendulum, one fresh process): every part
    and cut variant compiled and timed, and the report's table shows them (which part takes
    longer is the bench's finding, not a test's: a loaded machine reorders small compiles)."""
    from experiments.bench import compile as bench_compile
    from experiments.bench.report import PARTS, markdown

    parts = bench_compile.run_probe(bench_compile._PARTS, "pendulum", "16", "1")
    assert set(parts) == set(PARTS) and all(v > 0 for v in parts.values())
    from experiments.bench import device_info

    md = markdown(
        {
            "info": device_info(),
            "compile": [
                {
                    "env": "pendulum",
                    "preset": "pendulum_gpu",
                    "num_envs": 16,
                    "cold_compile_s": 1.0,
                    "cold_first_update_s": 2.0,
                    "warm_compile_s": 0.0,
                    "warm_first_update_s": 1.0,
                    "warm_cache_hits": 1,
                    "parts_compile_s": parts,
                }
            ],
        }
    )
    assert "| env | env step | rollout | update | update, solver 1 iteration |" in md


def test_bench_brax_sections_merge_into_an_earlier_run(tmp_path):
    main(["--quick", "--envs", "pendulum", "--sections", "raw", "--out", str(tmp_path)])
    main(
        [
            "--quick",
            "--envs",
            "pendulum",
            "--sections",
            "brax,race",
            "--race-threshold",
            "common",
            "--merge",
            "--out",
            str(tmp_path),
        ]
    )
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
    (race,) = res["race"]  # one row per raced env
    assert race["env"] == "pendulum" and race["brax"]["curve"] and race["ours"]["curve"]
    assert race["brax"]["time_to_threshold_without_evals_s"] <= race["brax"]["time_to_threshold_s"]
    chunks = np.diff([0] + [step for step, _, _ in race["ours"]["curve"]])
    assert len(chunks) >= 2 and (chunks == chunks[0]).all()  # equal chunks: none compiles a second program
    assert (
        race["ours"]["steps_per_s"] > 0 and race["speedup"] == race["ours"]["steps_per_s"] / race["brax"]["steps_per_s"]
    )
    # raced cold, then warm on the same cache, each side's startup measured and taken out
    assert race["cache"] == "cold" and race["warm"]["threshold"] == race["threshold"]
    for r in (race, race["warm"]):
        for side in ("ours", "brax"):
            startup, t = r[side]["startup_s"], r[side]["time_to_threshold_after_startup_s"]
            assert 0 < startup < r[side]["wall_s"]
            incl = r[side]["time_to_threshold_s" if side == "ours" else "time_to_threshold_without_evals_s"]
            assert (t is None) == (incl is None)  # at this size ours logs no finished episode: never reached
            assert incl is None or t == pytest.approx(max(incl - startup, 0.0))
    md = (tmp_path / "benchmarks_quick.md").read_text()
    assert "## Against Brax's PPO: speed" in md and "## Raw physics" in md
    assert "Startup and caches" in md and "| cold |" in md and "| warm |" in md


def test_bench_rejects_an_unknown_section(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--quick", "--sections", "raw,warp", "--out", str(tmp_path)])
    assert "allowed: raw,fused,resets,scaling,profile,brax,race,sweep,compile" in capsys.readouterr().err


def test_profile_attribution_of_a_hand_written_hlo_and_trace():
    from experiments.bench import profile

    hlo = "\n".join(
        [
            "%fused_computation.1 (p: f32[4]) -> f32[4] {",
            '  %a = f32[4] add(f32[4] %p, f32[4] %p), metadata={op_name="jit(updates)/while/body/physics/add"}',
            '  ROOT %m = f32[4] multiply(f32[4] %a, f32[4] %a), metadata={op_name="jit(updates)/while/body/physics/mul"}',
            "}",
            "ENTRY %main.9 (x: f32[4]) -> f32[4] {",
            "  %fusion.1 = f32[4] fusion(f32[4] %x), kind=kLoop, calls=%fused_computation.1",
            '  %dot.2 = f32[4] dot(f32[4] %fusion.1, f32[4] %x), metadata={op_name="jit(updates)/update/policy/dot"}',
            "  ROOT %copy.3 = f32[4] copy(f32[4] %dot.2)",
            "}",
        ]
    )
    scopes, names = profile.scopes_of_instructions(hlo)
    # a fusion without metadata takes its computation's scope; the innermost marked scope wins
    assert scopes["fusion.1"] == "physics" and scopes["dot.2"] == "policy" and scopes["copy.3"] == "other"
    assert names["dot.2"] == "jit(updates)/update/policy/dot"
    gpu = {"ph": "M", "name": "process_name", "pid": 7, "args": {"name": "/device:GPU:0"}}
    host = {"ph": "X", "pid": 1, "dur": 5.0, "name": "launch", "args": {"hlo_op": "fusion.1"}}
    kernel = {"ph": "X", "pid": 7, "dur": 2.0, "name": "k", "args": {"hlo_op": "fusion.1"}}
    assert profile._device_events({"traceEvents": [gpu, host, kernel]}) == [kernel]  # device time only
    with pytest.raises(RuntimeError, match="no kernel events"):
        profile._device_events({"traceEvents": [gpu, host]})


def test_race_options_default_per_env():
    from experiments.bench.race import race_options

    assert race_options("pendulum", None) == {"mass": 0.5}  # the race's default task
    assert race_options("biped", None) == {}  # no pendulum option leaks into another env
    assert race_options("pendulum", ["mass=1.0", "observe_params=true"]) == {"mass": 1.0, "observe_params": True}
    with pytest.raises(ValueError, match=r"--set 'masss'.*env options: \[.*'mass'"):
        race_options("pendulum", ["masss=1.0"])
    with pytest.raises(ValueError, match=r"not config fields: \['gamma'\]"):
        race_options("pendulum", ["gamma=0.9"])


def test_bench_rejects_a_bad_race_option_before_compiling(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--quick", "--envs", "pendulum", "--sections", "race", "--race-set", "masss=1", "--out", str(tmp_path)])
    assert "'masss'" in capsys.readouterr().err and not list(tmp_path.iterdir())


def test_bench_checks_envs_and_every_race_env_options_before_compiling(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--quick", "--envs", "pendulum,cartpole", "--sections", "raw", "--out", str(tmp_path)])
    assert "--envs: unknown ['cartpole']; allowed: pendulum,biped,franka_reach,franka_lift" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a biped option, but the pendulum races too
        main(
            [
                "--quick",
                "--envs",
                "biped,pendulum",
                "--sections",
                "race",
                "--race-set",
                "fall_detection=false",
                "--out",
                str(tmp_path),
            ]
        )
    assert "option of env 'pendulum'" in capsys.readouterr().err and not list(tmp_path.iterdir())


def test_bench_race_needs_three_evaluations(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--quick", "--envs", "pendulum", "--sections", "race", "--race-evals", "2", "--out", str(tmp_path)])
    assert "--race-evals must be >= 3, got 2" in capsys.readouterr().err


def test_merge_rows_keeps_each_env_once_across_saves():
    from experiments.bench.__main__ import merge_rows

    kept = [{"env": e, "num_envs": 16, "v": "old", "measured": {}} for e in ("pendulum", "biped", "franka_lift")]
    rows = merge_rows(kept, [{"env": "pendulum", "num_envs": 16, "v": "new"}])  # after the first race
    rows = merge_rows(kept, rows + [{"env": "biped", "num_envs": 16, "v": "new"}])  # after the second
    assert [(r["env"], r["v"]) for r in rows] == [("franka_lift", "old"), ("pendulum", "new"), ("biped", "new")]


def test_race_threshold_defaults_and_the_common_return(capsys):
    from experiments.bench.race import common_return, race_threshold

    assert race_threshold("pendulum", None) == 25.0 and race_threshold("biped", None) == 40.0
    assert race_threshold("franka_reach", None) is None  # raced to the common return
    assert race_threshold("pendulum", "common") is None and race_threshold("biped", "12.5") == 12.5
    with pytest.raises(ValueError, match="--race-threshold: 'high' is neither a number nor 'common'"):
        race_threshold("biped", "high")
    # best returns -1.0 (NaNs skipped) and -0.5: both sides reached -1.0
    assert common_return([-3.0, float("nan"), -1.0, -2.0], [-4.0, -0.5]) == -1.0
    with pytest.raises(SystemExit):  # before anything compiles
        main(["--quick", "--sections", "race", "--race-threshold", "high"])
    assert "neither a number nor 'common'" in capsys.readouterr().err


def test_brax_shim_output_compiles_brax_pmaps_once():
    """The shim's copies are sharded like pmap's own outputs, so a pmapped step fed its own
    output (as Brax's training epoch is, epoch after epoch) does not compile again."""
    from brax.training.agents.ppo.train import _PMAP_AXIS_NAME
    from jax import monitoring

    from experiments.bench.brax_baseline import BRAX_PMAP_AXIS, _device_put_replicated

    assert BRAX_PMAP_AXIS == _PMAP_AXIS_NAME
    compiles = []

    def listen(name, _secs, **_):
        if name == "/jax/core/compile/backend_compile_duration":
            compiles.append(name)

    step = jax.pmap(lambda t: jax.tree.map(lambda a: a * 2 + 1, t), axis_name=_PMAP_AXIS_NAME)
    state = _device_put_replicated({"w": jnp.zeros(3), "n": jnp.ones(())}, jax.local_devices()[:1])
    counts = []
    monitoring.register_event_duration_secs_listener(listen)
    try:
        for _ in range(3):
            before = len(compiles)
            state = step(state)
            counts.append(len(compiles) - before)
    finally:
        monitoring.unregister_event_duration_listener(listen)
    assert counts == [1, 0, 0]  # with the mesh axis named otherwise: [1, 1, 0]
    assert float(state["n"][0]) == 15.0  # ((1*2+1)*2+1)*2+1


def test_report_shows_invalid_rows_but_keeps_them_out_of_the_goals():
    from experiments.bench.report import markdown

    info = GPU_INFO
    brax = [
        {"env": "pendulum", "num_envs": 16, "ours_steps_per_s": 4.0, "brax_steps_per_s": 1.0, "speedup": 4.0},
        {
            "env": "biped",
            "num_envs": 16,
            "ours_steps_per_s": 4.0,
            "brax_steps_per_s": 1.0,
            "speedup": 4.0,
            "invalid": "Brax compiled twice",
        },
    ]
    md = markdown({"info": info, "brax": brax})
    assert "| biped | 16 | 4 | 1 | **4×** (invalid: Brax compiled twice) |" in md
    goal = next(line for line in md.splitlines() if line.startswith("| ours/Brax steps/s"))
    assert "| pendulum 4 | yes where measured; invalid: biped; not measured: franka_reach, franka_lift |" in goal
    md = markdown({"info": info, "brax": brax[1:]})
    assert "| – | invalid: biped; not measured: pendulum, franka_reach, franka_lift |" in md


def test_steady_speeds_leave_out_the_compile_of_the_first_chunk_or_epoch():
    from experiments.bench.race import brax_steps_per_s, chunk_steps_per_s

    # cumulative (steps, s): a 10 s first chunk (compile), then chunks of 100 steps in 1, 2 and 1 s
    assert chunk_steps_per_s([100, 200, 300, 400], [10.0, 11.0, 13.0, 14.0]) == 100.0  # median(100, 50, 100)
    assert brax_steps_per_s([5.0, 80.0, 100.0, 90.0]) == 90.0  # the first epoch (compile) left out
    assert np.isnan(chunk_steps_per_s([100], [10.0])) and np.isnan(brax_steps_per_s([5.0]))


def test_brax_times_without_evals_keep_setup_and_training_only():
    from experiments.bench.race import brax_times_without_evals

    # evaluations at 10, 15, 20 s after 0, 100, 200 steps; epochs of 100 steps at 50 and 100 steps/s
    # train 2 s and 1 s, so the other 3 + 4 s were evaluation (and host work)
    assert brax_times_without_evals([10.0, 15.0, 20.0], [0, 100, 200], [50.0, 100.0]) == [10.0, 12.0, 13.0]


def test_speed_goal_takes_the_lowest_valid_measurement_of_speed_table_and_race():
    from experiments.bench.report import markdown

    info = GPU_INFO
    side = {"wall_s": 1.0, "final_return": 1.0, "time_to_threshold_s": 1.0, "steps_per_s": 3.0}
    race = {
        "env": "pendulum",
        "env_options": {},
        "num_envs": 8,
        "total_steps": 64,
        "threshold": 1.0,
        "speedup": 3.0,
        "ours": side,
        "brax": {**side, "steps_per_s": 1.0},
        "note": "n",
    }
    brax = [
        {
            "env": "pendulum",
            "num_envs": 16,
            "ours_steps_per_s": 9.0,
            "brax_steps_per_s": 1.0,
            "speedup": 9.0,
            "invalid": "Brax compiled twice",
        },
        {"env": "biped", "num_envs": 16, "ours_steps_per_s": 4.0, "brax_steps_per_s": 1.0, "speedup": 4.0},
        {"env": "franka_reach", "num_envs": 16, "ours_steps_per_s": 4.0, "brax_steps_per_s": 1.0, "speedup": 4.0},
    ]
    fast_brax = {**race["brax"], "time_to_threshold_s": 4.0, "time_to_threshold_without_evals_s": 2.0}
    md = markdown(
        {"info": info, "brax": brax, "race": [race, {**race, "env": "franka_reach", "speedup": 1.2, "brax": fast_brax}]}
    )
    assert "After compile: ours 3 env steps/s, Brax 1 (**3×**;" in md
    goal = next(line for line in md.splitlines() if line.startswith("| ours/Brax steps/s"))
    # pendulum: the invalid 9× row is left out, its valid race counts; reach: the lower of 4× and 1.2×
    assert "| pendulum 3, biped 4, franka_reach 1.2 | **no** where measured; not measured: franka_lift |" in goal
    assert "Brax reached the threshold at 2 s: Brax / ours 2×." in md
    race_goal = next(line for line in md.splitlines() if line.startswith("| ours reaches the race"))
    # reach: wall-clock 4 s / 1 s, but without Brax's evaluations 2 s / 1 s: the goal takes 2
    assert "| pendulum 1, franka_reach 2 | yes where measured; not measured: biped, franka_lift |" in race_goal
    # a speed from too few chunks (NaN) is not measured; Brax never reaching the threshold is said so
    slow_brax = {**race["brax"], "time_to_threshold_s": None, "time_to_threshold_without_evals_s": None}
    md = markdown({"info": info, "race": [{**race, "env": "biped", "speedup": float("nan"), "brax": slow_brax}]})
    assert "Brax did not reach it: Brax / ours inf×." in md
    goal = next(line for line in md.splitlines() if line.startswith("| ours/Brax steps/s"))
    assert "| – | not measured: pendulum, biped, franka_reach, franka_lift |" in goal


def test_a_race_whose_threshold_the_untrained_policy_meets_is_left_out_of_the_race_goal():
    from experiments.bench.report import markdown

    info = GPU_INFO
    ours = {"wall_s": 9.0, "final_return": -0.009, "time_to_threshold_s": 8.0, "steps_per_s": 2.0}
    brax = {
        "wall_s": 20.0,
        "final_return": 0.009,
        "time_to_threshold_s": 4.0,
        "steps_per_s": 1.0,
        "curve": [[0, 4.0, 0.001], [64, 20.0, 0.009]],
    }  # Brax at step 0, untrained: 0.001 >= -0.008
    race = {
        "env": "franka_lift",
        "env_options": {},
        "num_envs": 8,
        "total_steps": 64,
        "threshold": -0.008,
        "threshold_rule": "common",
        "speedup": 2.0,
        "ours": ours,
        "brax": brax,
        "note": "n",
        "measured": {"device": "H100", "date": "yesterday"},
    }
    md = markdown({"info": info, "race": [race]})
    assert (
        "## Against Brax's PPO: race to a return (franka_lift, 8 envs, 64 steps) (earlier run: H100, yesterday)" in md
    )
    assert "**Not a race:** Brax's untrained policy (its evaluation at step 0, return 0.001) already meets" in md
    lines = md.splitlines()
    race_goal = next(line for line in lines if line.startswith("| ours reaches the race"))
    assert "| – | not a race: franka_lift; not measured: pendulum, biped, franka_reach |" in race_goal
    speed_goal = next(line for line in lines if line.startswith("| ours/Brax steps/s"))
    assert "| franka_lift 2 | yes where measured;" in speed_goal  # its speeds still count
    # once Brax's untrained return is below the threshold, the race counts (Brax / ours = 4 / 8)
    trained = {**brax, "curve": [[0, 4.0, -0.02], [64, 20.0, 0.009]]}
    md = markdown({"info": info, "race": [{**race, "brax": trained}]})
    assert "Not a race" not in md and "| franka_lift 0.5 | **no** where measured;" in md
    # nor is a first evaluation after training (step > 0), or a NaN one, an untrained policy
    for first in ([8, 4.0, 0.001], [0, 4.0, float("nan")]):
        md = markdown({"info": info, "race": [{**race, "brax": {**brax, "curve": [first, [64, 20.0, 0.009]]}}]})
        assert "Not a race" not in md


def test_bench_will_not_replace_another_platforms_results(tmp_path, capsys):
    # A fresh clone's `make bench` on a CPU must not overwrite the committed GPU tables.
    kept = tmp_path / "benchmarks.json"
    kept.write_text(json.dumps({"info": {"device": "NVIDIA H100 80GB HBM3", "platform": "gpu"}, "raw": []}))
    before = kept.read_bytes()
    with pytest.raises(SystemExit):
        main(["--envs", "pendulum", "--sections", "raw", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert "NVIDIA H100 80GB HBM3 (gpu)" in err and "this run is on cpu" in err and "another --out" in err
    assert kept.read_bytes() == before and not (tmp_path / "benchmarks.md").exists()


def test_bench_probe_keeps_the_callers_python_path(tmp_path, monkeypatch):
    """A probe process finds what the caller's PYTHONPATH holds (the GPU machine installs the
    dependencies into a --target folder named there; a probe that saw only the project failed
    to import mujoco in the campaign of 2026-12-22) and the project before it."""
    from experiments.bench import compile as bench_compile

    (tmp_path / "only_on_callers_path.py").write_text("VALUE = 17\n")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    script = (
        "import json, sys, only_on_callers_path, experiments\n"
        "print('RESULT', json.dumps({'value': only_on_callers_path.VALUE, 'first': sys.path[1]}))"
    )
    result = bench_compile.run_probe(script)
    assert result["value"] == 17
    assert result["first"] == bench_compile.ROOT


def test_bench_compile_parts_follow_the_flag(tmp_path, monkeypatch):
    """--no-compile-parts measures every preset's starts without the parts' cold compiles (the
    GPU plan's Franka compile step fits its window so); the demo row never has parts."""
    from experiments.bench import compile as bench_compile

    calls = []

    def fake(env, preset, num_envs, quick, parts=True):
        calls.append((env, preset, parts))
        return {
            "env": env,
            "preset": preset,
            "num_envs": num_envs,
            "cold_compile_s": 1.0,
            "cold_first_update_s": 2.0,
            "warm_compile_s": 0.0,
            "warm_first_update_s": 1.0,
            "warm_cache_hits": 2,
        }

    monkeypatch.setattr(bench_compile, "measure_compile", fake)
    for flag, parts in (("--no-compile-parts", False), ("--compile-parts", True)):
        calls.clear()
        main(["--quick", "--sections", "compile", "--envs", "pendulum,biped", flag, "--out", str(tmp_path)])
        assert calls == [
            ("pendulum", "demo", False),
            ("pendulum", "pendulum_gpu", parts),
            ("biped", "biped_gpu", parts),
        ]
