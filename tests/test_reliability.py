"""Nothing lost, nothing misleading: runs that refuse to overwrite, stop cleanly on a signal,
resume what they checkpointed (and only that), and report a divergence as one."""

import dataclasses
import json
import os
import re
import signal
import sys

import jax
import numpy as np
import pytest

from experiments import claims, sweep
from ppo_mjx import checkpoint, cli, evaluate, logs, runner
from tests.common import TINY

LONGER = TINY.replace(total_steps=TINY.batch_size * 6)
GRID = {"gamma": [0.9, 0.99]}


def _grid_exp(cfg=LONGER):
    return runner.Experiment(env="pendulum", configs=sweep.grid_configs(cfg, GRID), seeds=[0, 1], grid=GRID)


def _signal_after_first_chunk(monkeypatch, signum):
    """The run receives `signum` while its second chunk trains (deterministic: sent from the loop)."""
    chunk, calls = runner._chunk, []

    def chunk_then_signal(*args, **kwargs):
        done = chunk(*args, **kwargs)
        calls.append(done)
        if len(calls) == 2:
            signal.raise_signal(signum)
        return done

    monkeypatch.setattr(runner, "_chunk", chunk_then_signal)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("rel") / "whole")
    return out, runner.run(_grid_exp(), out, chunk_updates=1, checkpoint_every=2, progress=False)


def test_sigterm_asks_the_run_to_stop_like_ctrl_c():
    with runner._StopRequest(True) as stop:
        signal.raise_signal(signal.SIGTERM)
        assert stop.signal == "SIGTERM"  # the loop then checkpoints and raises Interrupted, as for SIGINT below


def test_a_signal_checkpoints_the_chunk_and_resume_equals_the_uninterrupted_run(whole, tmp_path, monkeypatch, capsys):
    signum = signal.SIGINT
    out = str(tmp_path / "cut")
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    _signal_after_first_chunk(monkeypatch, signum)
    with pytest.raises(runner.Interrupted, match=rf"{signal.Signals(signum).name}: stopped at update 2/6"):
        runner.run(_grid_exp(), out, chunk_updates=1, progress=False)
    assert "finishing this chunk, then checkpointing" in capsys.readouterr().out
    assert checkpoint.latest_step(os.path.join(out, "checkpoints")) == 2
    monkeypatch.undo()
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers  # given back
    resumed = runner.run(runner.Experiment.load(out), out, chunk_updates=1, resume=True, progress=False)
    for a, b in zip(jax.tree.leaves(whole[1].states), jax.tree.leaves(resumed.states)):
        np.testing.assert_array_equal(a, b)


def test_the_command_line_says_how_to_resume_an_interrupted_run(monkeypatch, capsys):
    def interrupted(argv):
        raise runner.Interrupted("runs/x", 300, 2000, "SIGINT")

    monkeypatch.setattr(sys, "argv", ["train"])
    with pytest.raises(SystemExit) as e:
        cli.command(interrupted)
    assert e.value.code == 130
    assert "SIGINT: stopped at update 300/2000 with a checkpoint in 'runs/x'; resume" in capsys.readouterr().err


def test_an_interrupted_sweep_resumes_to_the_same_summary(tmp_path, monkeypatch):
    # the same experiment as `whole` (2 points x 2 seeds, chunks of 1): its programs are compiled already
    whole = sweep.sweep("pendulum", LONGER, GRID, [0, 1], str(tmp_path / "whole"), progress=False, checkpoint_every=1)
    out = str(tmp_path / "cut")
    _signal_after_first_chunk(monkeypatch, signal.SIGINT)
    with pytest.raises(runner.Interrupted):
        sweep.sweep("pendulum", LONGER, GRID, [0, 1], out, progress=False, checkpoint_every=1)
    monkeypatch.undo()
    resumed = sweep.sweep("pendulum", LONGER, GRID, [0, 1], out, progress=False, checkpoint_every=1, resume=True)
    assert [p["final_return_mean"] for p in resumed["points"]] == [p["final_return_mean"] for p in whole["points"]]
    saved = json.load(open(os.path.join(out, "claims.json")))  # the sweep's tests, with their per-seed inputs
    finals = [p["final_return_per_seed"] for p in resumed["points"]]
    best = resumed["best_point"]
    assert [c["name"] for c in saved["claims"]] == ["best"] and saved["claims"][0]["study"] == "sweep: pendulum"
    assert saved["claims"][0]["inputs"] == {"a": finals[best], "b": finals[1 - best], "better": "higher"}
    assert json.dumps(claims.recompute(saved["claims"]), sort_keys=True) == json.dumps(saved["claims"], sort_keys=True)


def test_checkpoints_come_by_wall_clock_and_a_resume_keeps_the_runs_cadence(tmp_path):
    out = str(tmp_path / "clock")
    runner.run(_grid_exp(), out, chunk_updates=1, checkpoint_minutes=0.0, keep=0, stop_after_chunks=3, progress=False)
    assert checkpoint.all_steps(os.path.join(out, "checkpoints")) == [1, 2, 3]  # due after every chunk
    runner.run(
        runner.Experiment.load(out),
        out,
        chunk_updates=1,
        checkpoint_minutes=0.0,
        keep=runner.DEFAULT_KEEP,
        resume=True,
        progress=False,
    )  # a keep given on resume wins, even the default's value
    assert checkpoint.all_steps(os.path.join(out, "checkpoints")) == [4, 5, 6]
    every = str(tmp_path / "every")
    runner.run(
        _grid_exp(),
        every,
        chunk_updates=1,
        checkpoint_every=2,
        keep=10,
        checkpoint_minutes=None,
        stop_after_chunks=2,
        progress=False,
    )
    runner.run(
        runner.Experiment.load(every), every, chunk_updates=1, resume=True, checkpoint_minutes=None, progress=False
    )
    assert checkpoint.all_steps(os.path.join(every, "checkpoints")) == [2, 4, 6]  # its every-2 and keep 10


def test_no_run_or_sweep_writes_into_a_directory_holding_another(whole, tmp_path):
    out, _ = whole
    before = {f: open(os.path.join(out, f), "rb").read() for f in ("metrics.csv", "config.json")}
    with pytest.raises(FileExistsError, match="already holds a run"):
        sweep.sweep("pendulum", TINY, {"num_minibatches": [1, 2]}, [0], out, progress=False)  # static
    with pytest.raises(FileExistsError, match="already holds a run"):
        sweep.sweep("pendulum", TINY, GRID, [0], out, progress=False)  # traced
    assert {f: open(os.path.join(out, f), "rb").read() for f in before} == before
    static = tmp_path / "static"  # what a static sweep leaves in its --out: summary.json, metrics.csv, out/<value>/
    static.mkdir()
    (static / "summary.json").write_text('{"static": true}')
    with pytest.raises(FileExistsError):
        sweep.sweep("pendulum", TINY, GRID, [0], str(static), progress=False)
    assert (static / "summary.json").read_text() == '{"static": true}'


def test_resume_refuses_an_edited_experiment_naming_the_field(tmp_path):
    out = str(tmp_path / "edited")
    runner.run(_grid_exp(), out, chunk_updates=1, stop_after_chunks=2, checkpoint_every=1, progress=False)
    path = os.path.join(out, "config.json")
    saved = json.load(open(path))
    for edit, field in (
        (lambda d: d["configs"][0].update(gamma=0.5), r"configs\[0\]\.gamma: checkpoint 0.9"),
        (lambda d: d["env_options"].update(mass=0.3), r"env_options\.mass: checkpoint None"),
    ):
        edited = json.loads(json.dumps(saved))
        edit(edited)
        json.dump(edited, open(path, "w"))
        with pytest.raises(checkpoint.CheckpointError, match=field):
            runner.run(runner.Experiment.load(out), out, resume=True, progress=False)
    json.dump(saved, open(path, "w"))
    runner.run(runner.Experiment.load(out), out, resume=True, progress=False)  # unedited: it resumes


def test_a_corrupt_latest_checkpoint_falls_back_to_the_newest_intact_one(tmp_path, capsys):
    out = str(tmp_path / "corrupt")
    runner.run(_grid_exp(), out, chunk_updates=1, checkpoint_every=2, progress=False)
    for root, _, files in os.walk(os.path.join(out, "checkpoints", "6", "policy")):
        for f in files:
            with open(os.path.join(root, f), "r+b") as fh:
                fh.truncate(3)
    policy = evaluate.load_policy(out)
    said = capsys.readouterr().out
    assert "checkpoint step 6" in said and "is corrupt or truncated" in said and "using step 4" in said
    assert policy.index == 0
    with pytest.raises(checkpoint.CheckpointError) as e:
        evaluate.load_policy(out, step=6)  # asked for by name: no fallback
    assert "\n" not in str(e.value) and e.value.__cause__ is None  # one line, no buried async traceback


def test_a_row_cut_by_a_kill_mid_append_is_dropped_on_resume(tmp_path):
    out = str(tmp_path / "cut_row")
    runner.run(_grid_exp(), out, chunk_updates=1, checkpoint_every=2, stop_after_chunks=3, progress=False)
    csv_path = os.path.join(out, "metrics.csv")
    with open(csv_path, "a") as f:
        f.write("0,0,4,0.12")  # a partial row, no newline
    assert max(r["update"] for r in logs.read_rows(csv_path)) == 3
    runner.run(runner.Experiment.load(out), out, resume=True, progress=False)
    rows = logs.read_rows(csv_path)
    assert sorted((r["point"], r["seed"], r["update"]) for r in rows) == [
        (p, s, u) for p in range(2) for s in range(2) for u in range(1, 7)
    ]


def test_tensorboard_after_a_resume_has_each_step_once(tmp_path):
    out = str(tmp_path / "tb")
    runner.run(_grid_exp(), out, chunk_updates=1, checkpoint_every=2, stop_after_chunks=3, progress=False)
    runner.run(runner.Experiment.load(out), out, resume=True, progress=False)
    steps = [s for s, _ in logs.read_scalars(os.path.join(out, "tb", "gamma=0.9"))["value_loss"]]
    assert sorted(steps) == [TINY.batch_size * u for u in range(1, 7)]


def test_a_diverged_run_says_so_at_once_and_in_its_final_line(tmp_path, capsys):
    cli.train_main(
        [
            "--env",
            "pendulum",
            "--num-envs",
            "8",
            "--total-steps",
            "512",
            "--set",
            "rollout_length=16",
            "--set",
            "num_minibatches=2",
            "--set",
            "num_epochs=2",
            "--set",
            "policy_hidden=16",
            "--set",
            "value_hidden=16",
            "--set",
            "lr=1e30",
            "--no-progress",
            "--out",
            str(tmp_path / "nan"),
        ]
    )
    out = capsys.readouterr().out
    assert re.search(r"warning: seed 0 diverged: non-finite loss at update \d+\n", out)
    assert "final {'episode_return': 'diverged', 'success': 'diverged'}" in out


@pytest.mark.parametrize(
    "field, value, allowed",
    [
        ("learning_rate", float("inf"), "a finite number"),
        ("gamma", float("nan"), "a finite number"),
        ("total_steps", 100, "from one update, num_envs \\* rollout_length = 128"),
        ("total_steps", 10**20, "from one update.*to 2147483647 updates"),
    ],
)
def test_config_values_outside_their_range_are_refused(field, value, allowed):
    with pytest.raises(ValueError, match=f"config field '{field}' = .* is invalid; allowed: {allowed}"):
        TINY.replace(**{field: value}).validate()


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["ppo_mjx.train", "--env", "pendulum", "--set", "observe_params=maybe"],
            "env option 'observe_params' = 'maybe' is invalid; allowed: true or false",
        ),
        (
            ["ppo_mjx.train", "--env", "pendulum", "--video", "/proc/nope/v.mp4"],
            "--video '/proc/nope/v.mp4': cannot create",
        ),
        (["ppo_mjx.train", "--env", "pendulum", "--set", "lr=inf"], "config field 'learning_rate' = inf is invalid"),
    ],
)
def test_command_line_errors_are_one_line_before_anything_compiles(argv, message, monkeypatch, tmp_path):
    monkeypatch.setattr(jax, "jit", lambda *a, **k: pytest.fail("compiled before validating"))
    monkeypatch.setattr(sys, "argv", argv + ["--out", str(tmp_path / "x")])
    with pytest.raises(SystemExit) as e:
        cli.command(cli.train_main)
    assert str(e.value.code).startswith("error: ") and message in str(e.value.code) and "\n" not in str(e.value.code)
    monkeypatch.setenv(cli.DEBUG_ENV, "1")  # the traceback, for a developer
    with pytest.raises(ValueError, match=message.split(" is invalid")[0].replace("(", r"\(")):
        cli.command(cli.train_main)


def test_evaluate_refuses_empty_evaluations(whole):
    for flag in ("--steps", "--episodes"):
        for value in ("0", "-5"):
            with pytest.raises(SystemExit):
                cli.evaluate_main([whole[0], flag, value])


def test_evaluate_loads_a_checkpoint_by_step(whole):
    out, _ = whole
    steps = runner.RunDir(out).checkpoint_steps()
    assert len(steps) >= 2
    first, last = (evaluate.load_policy(out, step=s) for s in (steps[0], steps[-1]))
    assert not np.allclose(jax.tree.leaves(first.params)[0], jax.tree.leaves(last.params)[0])
    with pytest.raises(checkpoint.CheckpointError, match="999"):
        cli.evaluate_main([out, "--step", "999"])


def test_a_training_state_larger_than_memory_is_refused_with_its_size():
    huge = TINY.replace(num_envs=10**9, total_steps=10**9 * 16)
    with pytest.raises(
        ValueError,
        match=r"'num_envs' = 1000000000 is too large: the training state alone needs "
        r"[\d,.]+ GiB, the 1 device\(s\) hold [\d,.]+ GiB",
    ):
        runner.run(runner.Experiment(env="pendulum", configs=[huge]), progress=False)


@pytest.mark.parametrize("made", [False, True], ids=["new_out", "existing_empty_out"])
def test_a_run_refused_for_its_memory_leaves_its_out_free(tmp_path, made):
    """Issue 41 item 3: the memory refusal comes once the program's state is known, after
    config.json is written; that file used to block the --out for good. Now train and sweep
    leave nothing behind (an --out that existed stays, empty), and the corrected command runs."""
    from experiments import sweep as sweep_pkg

    for command, argv in (
        (cli.train_main, ["--env", "pendulum", "--num-envs", "1000000000", "--total-steps", str(10**15)]),
        (sweep_pkg.main, ["gamma", "--values", "0.9,0.99", "--num-envs", "1000000000", "--total-steps", str(10**15)]),
    ):
        out = tmp_path / f"{command.__module__}-{made}"
        if made:
            out.mkdir()
        with pytest.raises(ValueError, match="is too large"):
            command(argv + ["--out", str(out), "--no-progress"])
        assert (os.listdir(out) == []) if made else not out.exists()
    cli.train_main(["--preset", "demo", "--num-envs", "4", "--total-steps", "256", "--no-progress", "--out", str(out)])
    assert runner.RunDir(str(out)).checkpoint_steps() != []


BAD_INPUTS = [  # (entry point, argv, what the one error line must name)
    (
        "train",
        ["--env", "pendulum", "--set", "gamma=2"],
        "config field 'gamma' = 2.0 is invalid; allowed: 0 < gamma <= 1",
    ),
    (
        "train",
        ["--env", "pendulum", "--set", "gamma=abc"],
        "config field 'gamma' = 'abc' is invalid; allowed: a number",
    ),
    ("train", ["--env", "pendulum", "--set", "lr=-1"], "config field 'learning_rate' = -1.0 is invalid"),
    ("train", ["--env", "pendulum", "--set", "lr=inf"], "config field 'learning_rate' = inf is invalid"),
    (
        "train",
        ["--env", "pendulum", "--set", "lr_schedule=cosine"],
        "'lr_schedule' = 'cosine' is invalid; allowed: ['constant'",
    ),
    ("train", ["--env", "pendulum", "--set", "num_minibatches=7"], "'num_minibatches' = 7 does not divide"),
    ("train", ["--env", "pendulum", "--set", "activation=gelu"], "'activation' = 'gelu' is invalid; allowed: ('tanh'"),
    ("train", ["--env", "pendulum", "--set", "policy_hidden=0"], "config field 'policy_hidden' = (0,) is invalid"),
    (
        "train",
        ["--env", "pendulum", "--total-steps", "100"],
        "config field 'total_steps' = 100 is invalid; allowed: from one update",
    ),
    (
        "train",
        ["--env", "pendulum", "--num-envs", "0"],
        "config field 'num_envs' = 0 is invalid; allowed: integer >= 1",
    ),
    (
        "train",
        ["--env", "pendulum", "--set", "mass=-1"],
        "env option 'mass' = -1 is invalid; allowed: a positive number",
    ),
    ("train", ["--env", "pendulum", "--set", "mass=2,1"], "env parameter 'mass': range low 2.0 > high 1.0"),
    (
        "train",
        ["--env", "pendulum", "--set", "observe_params=maybe"],
        "env option 'observe_params' = 'maybe' is invalid",
    ),
    (
        "train",
        ["--env", "pendulum", "--set", "masss=1"],
        "--set 'masss': not a config field or an option of env 'pendulum'",
    ),
    ("train", ["--env", "pendulum", "--set", "reward_weights.heigth=1"], "unknown reward term 'heigth'; terms are"),
    (
        "train",
        ["--env", "pendulum", "--set", "reward_weights.height=x"],
        "--set 'reward_weights.height': a reward weight is a number",
    ),
    ("train", ["--env", "pendulum", "--set", "gamma"], "--set expects key=value, got 'gamma'"),
    (
        "train",
        ["--env", "pendulum", "--set", "cone=round"],
        "env option 'cone' = 'round' is invalid; allowed: ['elliptic', 'pyramidal']",
    ),
    (
        "train",
        ["--env", "pendulum", "--set", "timestep=0"],
        "env option 'timestep' = 0 is invalid; allowed: a positive number",
    ),
    ("train", ["--env", "franka_lift", "--set", "lift_height=1"], "env option 'lift_height' = 1 is invalid"),
    ("train", ["--env", "franka_lift", "--set", "grasp_gate=-0.1"], "env option 'grasp_gate' = -0.1 is invalid"),
    (
        "train",
        ["--env", "franka_lift", "--set", "pregrasp_fraction=2"],
        "env option 'pregrasp_fraction' = 2 is invalid",
    ),
    ("train", ["--env", "franka_reach", "--set", "actuators=isaac"], "env option 'actuators' = 'isaac' is invalid"),
    (
        "train",
        ["--env", "biped", "--set", "fall_height_fraction=1.5"],
        "env option 'fall_height_fraction' = 1.5 is invalid",
    ),
    ("train", ["--env", "cartpole"], "unknown env 'cartpole'; registered envs are"),
    ("train", ["--preset", "reach_gpu", "--env", "franka_lift"], "--preset 'reach_gpu' is for env 'franka_reach'"),
    ("train", ["--preset", "reach_gpux"], "unknown preset 'reach_gpux'; presets are"),
    ("sweep", ["gama"], "unknown sweep parameter 'gama'"),
    ("sweep", ["mass", "--values=", "--env", "pendulum"], "the grid of 'mass' is empty"),
    ("sweep", ["gamma", "--values", "0.9,2", "--env", "pendulum"], "config field 'gamma' = 2.0 is invalid"),
    ("sweep", ["--grid", "gamma=0.9", "gamma=0.99", "--env", "pendulum"], "--grid names 'gamma' twice"),
    ("sweep", ["--grid", "gamma", "--env", "pendulum"], "--grid expects KEY=V1,V2,..., got 'gamma'"),
    ("sweep", ["gamma", "--grid", "lr=1e-3", "--env", "pendulum"], "give one PARAM (with --values) or --grid"),
    (
        "sweep",
        ["lift_height", "--values", "0.02,0.5", "--env", "franka_lift"],
        "env option 'lift_height' = 0.5 is invalid",
    ),
    # issue 41: inputs that were accepted, gave tracebacks or vague errors
    (
        "train",
        ["--env", "pendulum", "--set", "total_steps=1e400"],
        "--set 'total_steps' = '1e400' is invalid: '1e400' overflows",
    ),
    (
        "train",
        ["--env", "pendulum", "--set", "init_log_std=nan"],
        "--set 'init_log_std' = 'nan' is invalid: 'nan' is not a number; allowed: a finite number",
    ),
    ("train", ["--env", "pendulum", "--set", "mass=nan,1"], "--set 'mass' = 'nan,1' is invalid: 'nan' is not a number"),
    ("train", ["--env", "pendulum", "--set", "mass=1,1e400"], "--set 'mass' = '1,1e400' is invalid: '1e400' overflows"),
    (
        "sweep",
        ["init_log_std", "--values", "0,nan", "--env", "pendulum"],
        "--values '0,nan': element 2 is invalid: 'nan' is not a number",
    ),
    ("sweep", ["--grid", "gamma=0.9,1e400", "--env", "pendulum"], "element 2 is invalid: '1e400' overflows a float"),
    (
        "train",
        ["--env", "pendulum", "--max-minutes", "nan"],
        "--max-minutes = nan is invalid; allowed: a finite number",
    ),
    ("train", ["--env", "pendulum", "--max-minutes", "-1"], "--max-minutes = -1.0 is invalid"),
    (
        "train",
        ["--env", "pendulum", "--set", "gamma=0.9", "--set", "gamma=0.99"],
        "--set 'gamma' is given twice ('0.9', then '0.99')",
    ),
    (
        "train",
        ["--env", "pendulum", "--set", "lr=1e-3", "--set", "learning_rate=1e-4"],
        "--set 'learning_rate' is given twice",
    ),
    (
        "train",
        ["--env", "pendulum", "--set", "gama=0.9"],
        "not a config field or an option of env 'pendulum' (did you mean 'gamma'?)",
    ),
    ("train", ["--env", "pendulum", "--set", "entropy_coeff=0.1"], "(did you mean 'entropy_coef'?)"),
    ("train", ["--env", "franka_lift", "--set", "lift_heigth=0.1"], "(did you mean 'lift_height'?)"),
    ("train", ["--env", "franka_lift", "--set", "held_gate=2"], "env option 'held_gate' = 2 is invalid"),
    ("train", ["--env", "franka_lift", "--set", "held_width=-1"], "env option 'held_width' = -1 is invalid"),
    ("sweep", ["gama", "--env", "pendulum"], "unknown sweep parameter 'gama' (did you mean 'gamma'?)"),
    ("sweep", ["gamma", "--values", "0.9,,0.99", "--env", "pendulum"], "--values '0.9,,0.99': element 2 is empty"),
    ("sweep", ["gamma", "--env", "pendulum", "--seeds", "0"], "--seeds = 0 is invalid; allowed: an integer >= 1"),
    ("sweep", ["gamma", "--env", "pendulum", "--max-minutes", "nan"], "--max-minutes = nan is invalid"),
    (
        "sweep",
        ["gamma", "--env", "pendulum", "--threshold", "nan"],
        "--threshold = nan is invalid; allowed: a finite number",
    ),
    (
        "sweep",
        ["gamma", "--env", "pendulum", "--set", "gamma=0.9", "--set", "gamma=0.9"],
        "--set 'gamma' is given twice",
    ),
    (
        "co_optimization",
        ["pendulum", "--values", "0.1,-1"],
        "--values '0.1,-1': element 2 ('-1') is invalid; allowed: finite numbers > 0",
    ),
    ("co_optimization", ["pendulum", "--values", "0.1,abc"], "--values '0.1,abc': element 2 ('abc') is not a number"),
    ("co_optimization", ["pendulum", "--values", "0.1,,1"], "--values '0.1,,1': element 2 is empty"),
    ("co_optimization", ["pendulum", "--eval-envs", "-4"], "--eval-envs = -4 is invalid; allowed: an integer >= 1"),
    ("co_optimization", ["pendulum", "--seeds", "0"], "--seeds = 0 is invalid; allowed: an integer >= 2"),
    ("co_optimization", ["pendulum", "--set", "masss=1"], "(did you mean 'mass'?)"),
    ("fall_detection", ["--snapshots", "0"], "--snapshots = 0 is invalid; allowed: an integer >= 1"),
    ("fall_detection", ["--snapshots", "-1"], "--snapshots = -1 is invalid"),
    ("fall_detection", ["--threshold", "nan"], "--threshold = nan is invalid; allowed: a finite number"),
    ("fall_detection", ["--seeds", "1"], "--seeds = 1 is invalid; allowed: an integer >= 2"),
    ("fall_detection", ["--set", "fall_detection=false"], "'fall_detection' is what the study varies"),
    ("acceptance", ["reach", "--eval-envs", "0"], "--eval-envs = 0 is invalid; allowed: an integer >= 1"),
    (
        "acceptance",
        ["reach", "--minutes", "nan"],
        "--minutes = nan is invalid; allowed: a finite number of minutes > 0",
    ),
    ("acceptance", ["reach", "--minutes", "0"], "--minutes = 0.0 is invalid"),
    ("acceptance", ["reach", "--set", "gamma=2"], "config field 'gamma' = 2.0 is invalid"),
]


@pytest.mark.parametrize("entry, argv, message", BAD_INPUTS, ids=[" ".join(a) for _, a, _ in BAD_INPUTS])
def test_every_bad_input_is_one_error_line_naming_the_field_before_compiling(
    entry, argv, message, monkeypatch, tmp_path, capsys
):
    from experiments import sweep as sweep_cli

    from experiments import acceptance, co_optimization, fall_detection

    main = {
        "train": cli.train_main,
        "sweep": sweep_cli.main,
        "co_optimization": co_optimization.main,
        "fall_detection": fall_detection.main,
        "acceptance": acceptance.main,
    }[entry]
    monkeypatch.setattr(jax, "jit", lambda *a, **k: pytest.fail("compiled before validating"))
    monkeypatch.setattr(sys, "argv", [entry] + argv + ["--out", str(tmp_path / "run"), "--no-progress"])
    with pytest.raises(SystemExit) as e:
        cli.command(main)
    said = str(e.value.code) + capsys.readouterr().err
    assert e.value.code not in (0, None) and message in said, said
    errors = [line for line in said.splitlines() if "error" in line]
    assert "Traceback" not in said and len(errors) == 1 and message in errors[0], (
        said
    )  # one error line (argparse may add its usage)
    assert not os.path.exists(tmp_path / "run")  # nothing was written


def test_a_run_directory_reads_back_what_the_run_wrote(whole, tmp_path):
    """runner.RunDir: the experiment, the run options, the checkpoint steps and the logged
    wall-clock of a finished run; a directory without config.json is refused by name."""
    out, _ = whole
    run = runner.RunDir(out)
    assert run.holds_run() and run.experiment().to_json() == json.loads(json.dumps(_grid_exp().to_json()))
    assert run.run_options() == {
        "checkpoint_every": 2,
        "keep": runner.DEFAULT_KEEP,
        "checkpoint_minutes": runner.DEFAULT_CHECKPOINT_MINUTES,
    }
    assert run.checkpoint_steps() == [2, 4, 6] and run.wall_at(6) > run.wall_at(2) > 0 == run.wall_at(99)
    empty = runner.RunDir(str(tmp_path))
    assert not empty.holds_run() and empty.run_options() == {}
    with pytest.raises(checkpoint.CheckpointError, match="is not a run directory"):
        empty.experiment()


def test_refusals_that_need_a_run_on_disk(whole, tmp_path, monkeypatch, capsys):
    """Issue 41's path refusals, each one error line naming the flag, before compiling, writing
    nothing: a file as --out or --compile-cache, an --out inside a run's checkpoints/, a
    --step with no checkpoint (the steps listed), --resume of a directory holding no run."""
    from experiments import acceptance, co_optimization

    out, _ = whole
    afile = tmp_path / "afile"
    afile.write_text("not a directory")
    inside = os.path.join(out, "checkpoints", "new")
    cases = [
        (cli.train_main, ["--env", "pendulum", "--out", str(afile)], f"--out {str(afile)!r} is a file"),
        (
            cli.train_main,
            ["--env", "pendulum", "--out", str(tmp_path / "r"), "--compile-cache", str(afile)],
            f"--compile-cache {str(afile)!r} is a file",
        ),
        (cli.train_main, ["--env", "pendulum", "--out", inside], "lies inside the checkpoints of the run in"),
        (
            cli.evaluate_main,
            [out, "--step", "3"],
            f"--step 3: {out!r} has no checkpoint at update 3; allowed: [2, 4, 6]",
        ),
        (
            co_optimization.main,
            ["pendulum", "--resume", "--out", str(tmp_path / "notarun")],
            "holds no study to continue",
        ),
        (acceptance.main, ["reach", "--resume", "--out", str(tmp_path / "notarun")], "holds no run to continue"),
    ]
    monkeypatch.setattr(jax, "jit", lambda *a, **k: pytest.fail("compiled before validating"))
    before = sorted(os.listdir(tmp_path))
    for main, argv, message in cases:
        monkeypatch.setattr(sys, "argv", ["cmd"] + argv)
        with pytest.raises(SystemExit) as e:
            cli.command(main)
        said = str(e.value.code) + capsys.readouterr().err
        errors = [line for line in said.splitlines() if "error" in line]
        assert e.value.code not in (0, None) and len(errors) == 1 and message in errors[0], said
    assert sorted(os.listdir(tmp_path)) == before and not os.path.exists(inside)


def test_resuming_a_finished_run_says_so(whole, capsys):
    """`train --resume` of a finished run used to crash (KeyError 'value_loss'): it says the run
    is finished and how to evaluate it, and changes nothing."""
    out, _ = whole
    files = {f: os.path.getmtime(os.path.join(out, f)) for f in ("config.json", "metrics.csv")}
    cli.train_main(["--resume", out, "--no-progress"])
    said = capsys.readouterr().out
    assert f"{out} is finished (update 6/6); nothing to train" in said and "python -m ppo_mjx.evaluate" in said
    assert {f: os.path.getmtime(os.path.join(out, f)) for f in files} == files


def test_a_metrics_file_missing_rows_is_refused_on_resume(whole, tmp_path):
    """Rows cut out of metrics.csv (not a last line cut mid-append) are named on resume and the
    run is refused, so that a sweep never reports the missing updates as a divergence."""
    import shutil

    out = str(tmp_path / "run")
    shutil.copytree(whole[0], out)
    path = os.path.join(out, "metrics.csv")
    rows = logs.read_rows(path)
    kept = [r for r in rows if not (r["point"] == 1 and r["seed"] == 0 and r["update"] in (2, 3))]
    logs.write_rows(path, kept, append=False)
    before = open(path).read()
    assert logs.missing_updates(kept, 6) == ["point 1 seed 0: updates 2-3"] and logs.missing_updates(rows, 6) == []
    with pytest.raises(
        ValueError, match=r"missing rows the checkpoint at update 6 has trained \(point 1 seed 0: updates 2-3\)"
    ):
        runner.run(runner.Experiment.load(out), out, resume=True, progress=False)
    assert open(path).read() == before


def test_a_sweep_resume_names_the_edited_field(whole, tmp_path):
    import shutil

    out = str(tmp_path / "run")
    shutil.copytree(whole[0], out)
    path = os.path.join(out, "config.json")
    saved = json.load(open(path))
    saved["configs"][0]["gamma"] = 0.5
    json.dump(saved, open(path, "w"))
    with pytest.raises(sweep.PartsError, match=r"configs\[0\]\.gamma: config.json 0.5, these arguments 0.9"):
        sweep.train_grid("pendulum", LONGER, GRID, [0, 1], out, resume=True, progress=False)


def test_evaluating_a_diverged_policy_says_so(whole, monkeypatch, capsys):
    """A policy whose parameters went non-finite is evaluated as diverged, not as 'return nan'."""
    real = evaluate.load_policy

    def poisoned(*args, **kwargs):
        policy = real(*args, **kwargs)
        return dataclasses.replace(policy, params=jax.tree.map(lambda x: x * np.nan, policy.params))

    monkeypatch.setattr(evaluate, "load_policy", poisoned)
    cli.evaluate_main([whole[0], "--steps", "8"])
    said = capsys.readouterr().out
    assert "this policy diverged: its parameters are not finite" in said and "(diverged)" in said
    monkeypatch.setattr(evaluate, "load_policy", real)
    cli.evaluate_main([whole[0], "--steps", "8"])
    assert "diverged" not in capsys.readouterr().out


def _exit_raises(monkeypatch):
    """os._exit (the boundary's exit without teardown) raising SystemExit, so a test survives it."""

    def exit_now(code):
        raise SystemExit(code)

    monkeypatch.setattr(os, "_exit", exit_now)


def test_the_error_boundary_turns_os_errors_and_a_second_ctrl_c_into_one_line(tmp_path, monkeypatch, capsys):
    """A file where a directory should be (an OSError from deep inside) is one error line naming
    the path; a second Ctrl-C (KeyboardInterrupt) exits 130 with how to resume, no traceback.
    Both end the process at once (os._exit): its teardown would add tracebacks (tensorboardX
    flushing to a full disk) or crash (XLA compiling)."""
    _exit_raises(monkeypatch)
    afile = tmp_path / "afile"
    afile.write_text("x")

    def fails_on_disk(argv):
        os.makedirs(str(afile / "sub"))

    with pytest.raises(SystemExit) as e:
        cli.command(fails_on_disk)
    err = capsys.readouterr().err
    assert e.value.code == 1 and f"error: cannot write or read {str(afile / 'sub')!r}: Not a directory" in err

    def interrupted_twice(argv):
        raise KeyboardInterrupt

    with pytest.raises(SystemExit) as e:
        cli.command(interrupted_twice)
    err = capsys.readouterr().err
    assert e.value.code == 130 and "continue with --resume" in err and "Traceback" not in err


def test_an_os_error_names_the_path_and_the_flags(monkeypatch, capsys):
    """A missing or clashing path the OS reports (errno set) is an OS error naming the path and
    the flags, not a bare '[Errno 2] ...'; one the code raises with its own message stays that message."""
    _exit_raises(monkeypatch)
    monkeypatch.setattr(sys, "argv", ["train", "--env", "pendulum", "--out", "/proc/run", "--no-progress"])
    with pytest.raises(SystemExit):
        cli.command(cli.train_main)
    assert (
        "error: cannot write or read '/proc/run': No such file or directory (a path of --out" in capsys.readouterr().err
    )

    def refuses(argv):
        raise FileExistsError("'x' already holds a run")

    with pytest.raises(SystemExit) as e:
        cli.command(refuses)
    assert e.value.code == "error: 'x' already holds a run"


def test_a_run_stopped_before_its_first_checkpoint_restarts_only_when_nothing_was_trained(tmp_path, capsys):
    """cli.restart_if_never_checkpointed on crafted run directories: config.json alone, or with
    an incomplete checkpoint (kept aside, its files intact) or a header-only metrics.csv, is
    cleared for a fresh start; a logged row, a sweep's summary.json or no config.json is left
    exactly as it was."""

    def run_dir(name, **files):
        d = tmp_path / name
        d.mkdir()
        (d / "config.json").write_text("{}")
        for rel, text in files.items():
            path = d / rel.replace("__", "/")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        return d

    alone = run_dir("alone")
    assert cli.restart_if_never_checkpointed(str(alone)) is True and os.listdir(alone) == []
    assert "stopped before its first checkpoint" in capsys.readouterr().out
    partial = run_dir("partial", checkpoints__7_tmp__x="half a save", **{"metrics.csv": "point,seed,update\n"})
    assert cli.restart_if_never_checkpointed(str(partial)) is True
    assert os.listdir(partial) == ["checkpoints.incomplete"]
    assert (partial / "checkpoints.incomplete" / "7_tmp" / "x").read_text() == "half a save"
    again = run_dir("again", checkpoints__3_tmp__y="")
    (again / "checkpoints.incomplete").mkdir()
    assert cli.restart_if_never_checkpointed(str(again)) is True
    assert sorted(os.listdir(again)) == ["checkpoints.incomplete", "checkpoints.incomplete-2"]
    logged = run_dir("logged")
    logs.write_rows(str(logged / "metrics.csv"), [{"point": 0, "seed": 0, "update": 1, "episode_return": 1.0}])
    swept = run_dir("swept", **{"summary.json": "{}"})
    bare = tmp_path / "bare"
    bare.mkdir()
    for d in (logged, swept, bare):
        before = {f: (d / f).read_bytes() for f in os.listdir(d)}
        assert cli.restart_if_never_checkpointed(str(d)) is False
        assert {f: (d / f).read_bytes() for f in os.listdir(d)} == before


SIGINT_CHILD = """
import atexit, sys
atexit.register(lambda: print("teardown ran", file=sys.stderr))  # a stand-in for XLA's and tensorboardX's
from ppo_mjx import cli
sys.argv = ["train"] + sys.argv[1:]
cli.command(cli.train_main)
"""


def test_ctrl_c_during_the_first_compile_exits_130_in_one_line(tmp_path):
    """Issue 41 item 1: a SIGINT while the first program compiles (before the training loop's
    handler) used to crash the interpreter's teardown (rc -11, XLA's compile threads still
    running). It exits 130 with one line, the teardown skipped."""
    import subprocess
    import time

    out = str(tmp_path / "run")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            SIGINT_CHILD,
            "--preset",
            "demo",
            "--num-envs",
            "4",
            "--total-steps",
            "256",
            "--out",
            out,
            "--no-progress",
            "--compile-cache",
            "off",
        ],
        cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    while (
        not os.path.exists(os.path.join(out, "config.json")) and proc.poll() is None
    ):  # written just before init compiles
        time.sleep(0.02)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "[ppo_mjx] stopped at once (Ctrl-C)" in err and "Traceback" not in err and "teardown ran" not in err, err
    # what it left (config.json, no checkpoint) resumes, as the line says, from the start, and
    # trains what the same command trains in a fresh --out
    assert os.path.exists(os.path.join(out, "config.json")) and not runner.RunDir(out).checkpoint_steps()
    cli.train_main(["--resume", out, "--no-progress"])  # in this process: no --compile-cache off, which is global
    fresh = str(tmp_path / "fresh")
    args = ["--preset", "demo", "--num-envs", "4", "--total-steps", "256", "--no-progress"]
    cli.train_main(args + ["--out", fresh])
    resumed_rows, fresh_rows = (logs.read_rows(os.path.join(d, "metrics.csv")) for d in (out, fresh))
    assert [r["update"] for r in resumed_rows] == [r["update"] for r in fresh_rows] != []
    for a, b in zip(resumed_rows, fresh_rows):  # bitwise, NaN (no finished episode) matching NaN
        keys = sorted(set(a) - {"wall_s", "steps_per_s"})
        np.testing.assert_array_equal([a[k] for k in keys], [b[k] for k in keys])
    assert runner.RunDir(out).checkpoint_steps() == runner.RunDir(fresh).checkpoint_steps() != []
