import json
import os

import jax
import numpy as np
import pytest

from ppo_mjx import checkpoint, evaluate, logs, provenance, runner

from tests.common import TINY


def grid_experiment():
    configs = [TINY.replace(gamma=0.9), TINY.replace(gamma=0.99)]
    return runner.Experiment(env="pendulum", configs=configs, seeds=[0, 1], grid={"gamma": [0.9, 0.99]})


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("full") / "run")
    return out, runner.run(grid_experiment(), out, checkpoint_every=1, keep=2, progress=False)


def leaves_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_round_trip_of_a_full_grid_state(uninterrupted, tmp_path):
    _, result = uninterrupted
    states = result.states
    meta = {"env": "pendulum", "obs_size": 3}
    checkpoint.save(str(tmp_path / "ck"), 7, {"state": states}, meta)
    target = jax.tree.map(lambda x: jax.ShapeDtypeStruct(np.shape(x), np.asarray(x).dtype), states)
    step, restored, got_meta = checkpoint.restore(str(tmp_path / "ck"), "state", target, meta)
    assert step == 7 and got_meta["obs_size"] == 3
    leaves_equal(restored, states)
    # grid and seed axes survive: 2 points x 2 seeds in one batch of 4 runs
    assert np.asarray(restored[0].update).shape == (4,)
    assert restored[0].env_state.obs.shape[:2] == (4, TINY.num_envs)


def test_keep_last_n_and_metrics(uninterrupted):
    out, result = uninterrupted
    steps = sorted(int(d) for d in os.listdir(os.path.join(out, "checkpoints")) if d.isdigit())
    assert steps == [3, 4]
    rows = logs.read_rows(os.path.join(out, "metrics.csv"))
    assert len(rows) == 2 * 2 * TINY.num_updates


def test_kill_and_resume_equals_uninterrupted(uninterrupted, tmp_path):
    _, full = uninterrupted
    out = str(tmp_path / "run")
    runner.run(grid_experiment(), out, checkpoint_every=1, progress=False, stop_after_chunks=2)
    assert checkpoint.latest_step(os.path.join(out, "checkpoints")) == 2
    # a save killed midway leaves only a temporary directory, which is ignored
    os.makedirs(os.path.join(out, "checkpoints", "3.orbax-checkpoint-tmp-123"))
    assert checkpoint.latest_step(os.path.join(out, "checkpoints")) == 2
    resumed = runner.run(grid_experiment(), out, checkpoint_every=1, resume=True, progress=False)
    leaves_equal(resumed.states[0].params, full.states[0].params)
    leaves_equal(resumed.states[0].opt_state, full.states[0].opt_state)
    rows = logs.read_rows(os.path.join(out, "metrics.csv"))
    assert [r["update"] for r in rows if r["point"] == 0 and r["seed"] == 0] == [1, 2, 3, 4]


def test_existing_run_is_never_overwritten(uninterrupted):
    out, _ = uninterrupted
    before = open(os.path.join(out, "config.json")).read()
    with pytest.raises(FileExistsError, match="--resume"):
        runner.run(grid_experiment(), out, progress=False)
    assert open(os.path.join(out, "config.json")).read() == before


def test_missing_corrupt_and_incompatible_checkpoints(uninterrupted, tmp_path):
    out, _ = uninterrupted
    with pytest.raises(checkpoint.CheckpointError, match="nothing to resume"):
        runner.run(grid_experiment(), str(tmp_path / "empty"), resume=True, progress=False)
    # incompatible: the same run dir, but the env now shows its mass to the policy
    exp = grid_experiment()
    exp.env_options = {"observe_params": True}
    with pytest.raises(checkpoint.CheckpointError, match="obs_size: checkpoint has 3, this run has 4"):
        runner.run(exp, out, resume=True, progress=False)
    wider = runner.Experiment(
        env="pendulum", configs=[c.replace(policy_hidden=(32,)) for c in grid_experiment().configs], seeds=[0, 1]
    )
    with pytest.raises(checkpoint.CheckpointError, match="policy_hidden"):
        runner.run(wider, out, resume=True, progress=False)
    # corrupt: truncate every data file of a copy of the latest checkpoint
    import shutil

    bad = str(tmp_path / "bad")
    shutil.copytree(out, bad)
    step_dir = os.path.join(bad, "checkpoints", "4", "policy")
    for root, _, files in os.walk(step_dir):
        for f in files:
            with open(os.path.join(root, f), "r+b") as fh:
                fh.truncate(3)
    with pytest.raises(checkpoint.CheckpointError, match="corrupt or truncated"):
        evaluate.load_policy(bad, step=4)  # by name; the latest falls back (test_reliability)


def test_load_policy_evaluate_and_video(uninterrupted, tmp_path):
    out, result = uninterrupted
    policy = evaluate.load_policy(out, value=0.99)
    assert policy.index == 2  # point 1, seed 0
    np.testing.assert_array_equal(
        np.asarray(policy.params["params"]["log_std"]), result.state_of(1, 0).params["policy"]["params"]["log_std"]
    )
    obs = np.zeros((5, 3), np.float32)
    assert policy.act(obs).shape == (5, 1)
    assert not np.allclose(policy.act(obs, jax.random.PRNGKey(0)), policy.act(obs))
    video = str(tmp_path / "eval.mp4")
    report = evaluate.evaluate(policy, steps=30, episodes=2, video=video, height=64, width=64)
    assert report["video_frames"] == 31
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(video)
    info = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(info["size"][1], info["size"][0], 3) for f in reader]
    assert len(frames) == 31
    assert all(f.std() > 5 for f in frames)  # not blank
    assert not np.array_equal(frames[0], frames[-1])  # the pendulum moved


def test_evaluate_command_runs_as_a_module(uninterrupted, capsys, monkeypatch):
    """`python -m ppo_mjx.evaluate` (run as __main__, as the README does) prints the report
    of the selected run, equal to evaluate.evaluate on the same policy."""
    import runpy
    import sys

    out, _ = uninterrupted
    monkeypatch.setattr(sys, "argv", ["ppo_mjx.evaluate", out, "--index", "2", "--steps", "40", "--episodes", "3"])
    runpy.run_module("ppo_mjx.evaluate", run_name="__main__", alter_sys=True)
    printed = capsys.readouterr().out
    expected = evaluate.format_table(evaluate.evaluate(evaluate.load_policy(out, index=2), steps=40, episodes=3))
    assert expected in printed


def test_tensorboard_scalars_read_back(uninterrupted):
    out, result = uninterrupted
    scalars = logs.read_scalars(os.path.join(out, "tb", "gamma=0.99"))
    for tag in (
        "episode_return",
        "entropy",
        "policy_loss",
        "value_loss",
        "approx_kl",
        "lr",
        "skipped_minibatches",
        "steps_per_s",
    ):
        assert tag in scalars
    values = [v for _, v in sorted(scalars["entropy"])]
    np.testing.assert_allclose(values, result.metrics["entropy"][1].mean(0), rtol=1e-5)
    cfg = json.load(open(os.path.join(out, "config.json")))
    assert cfg["labels"] == ["gamma=0.9", "gamma=0.99"]
    assert cfg["provenance"]["commit"] == provenance.commit() and cfg["provenance"]["device"].endswith("(cpu)")


def test_time_budget_stops_with_a_checkpoint_and_resume_continues_the_clock(uninterrupted, tmp_path):
    _, full = uninterrupted
    out = str(tmp_path / "run")
    part = runner.run(grid_experiment(), out, chunk_updates=1, progress=False, max_seconds=0.0)
    assert part.metrics["env_steps"].shape[-1] == 1  # stopped after its first chunk
    assert checkpoint.latest_step(os.path.join(out, "checkpoints")) == 1  # saved although no cadence was set
    # resumed under a budget that is already spent: nothing is trained or written
    again = runner.run(grid_experiment(), out, chunk_updates=1, resume=True, progress=False, max_seconds=0.0)
    assert again.metrics == {} and checkpoint.latest_step(os.path.join(out, "checkpoints")) == 1
    resumed = runner.run(grid_experiment(), out, chunk_updates=1, resume=True, progress=False)
    leaves_equal(resumed.states[0].params, full.states[0].params)
    rows = [r for r in logs.read_rows(os.path.join(out, "metrics.csv")) if r["point"] == 0 and r["seed"] == 0]
    walls = [r["wall_s"] for r in rows]
    assert [r["update"] for r in rows] == [1, 2, 3, 4]
    assert walls[0] > 0 and all(b > a for a, b in zip(walls, walls[1:]))  # the resumed part's clock goes on


def test_acceptance_evaluates_every_checkpoint_like_evaluate(uninterrupted, tmp_path):
    import shutil

    from experiments import acceptance

    src, _ = uninterrupted
    out = str(tmp_path / "run")
    shutil.copytree(src, out)
    rows = acceptance.evaluate_checkpoints(out, num_envs=4)
    assert [r["update"] for r in rows] == [3, 4]
    policy = evaluate.load_policy(out, index=3, step=3)
    ref = evaluate.evaluate(policy, steps=policy.env.episode_length, episodes=4, seed=0)
    assert rows[0]["return_per_run"][3] == pytest.approx(ref["return"], rel=1e-5)
    assert rows[0]["success_per_run"][3] == pytest.approx(ref["success"])
    assert rows[1]["env_steps"] == 4 * TINY.batch_size and rows[1]["wall_s"] > rows[0]["wall_s"] > 0
    # the CLI path (--eval-only) writes the report; 'passed' follows the first checkpoint at the target
    acceptance.main(["reach", "--out", out, "--eval-only", "--eval-envs", "4"])
    report = json.load(open(os.path.join(out, "acceptance.json")))
    met = next((r for r in rows if r["success"] >= 0.95), None)
    assert report["passed"] == (met is not None and met["wall_s"] <= 300)
    assert [r["update"] for r in report["checkpoints"]] == [3, 4]
    assert os.path.getsize(os.path.join(out, "acceptance.png")) > 10_000
    assert "| 4 | 512 |" in open(os.path.join(out, "acceptance.md")).read()
    # beside the verdict: the newest checkpoint's first run with sampled actions, on the same first states
    newest = evaluate.load_policy(out, step=4)
    sampled = evaluate.evaluate(newest, steps=newest.env.episode_length, episodes=4, deterministic=False, seed=0)
    assert report["sampled_final"]["return"] == pytest.approx(sampled["return"], rel=1e-5)
    assert report["sampled_final"]["return"] != pytest.approx(rows[-1]["return_per_run"][0], rel=1e-3)
    assert "with sampled actions instead of the mean" in open(os.path.join(out, "acceptance.md")).read()


def test_acceptance_verdict_from_hand_made_rows():
    from experiments import acceptance

    target = acceptance.Target("p", "success", 0.95, 5.0, "")
    row = lambda update, wall, success: {"update": update, "wall_s": wall, "success": success}
    late = [row(1, 100.0, float("nan")), row(2, 200.0, 0.9), row(3, 310.0, 0.96), row(4, 400.0, 0.99)]
    assert acceptance.verdict(late, target) == (late[2], False)  # first met after 5 min
    early = [row(1, 100.0, 0.5), row(2, 299.0, 0.95), row(3, 310.0, 0.2)]
    assert acceptance.verdict(early, target) == (early[1], True)  # a later dip does not undo it
    assert acceptance.verdict([row(1, float("nan"), 1.0)], target)[1] is False  # no clock: cannot pass
    assert acceptance.verdict([row(1, 10.0, 0.94)], target) == (None, False)


def test_csv_gains_new_columns_without_misaligning_old_rows(tmp_path):
    path = str(tmp_path / "m.csv")
    logs.write_rows(path, [{"point": 0, "seed": 0, "update": 1, "a": 1.5}])
    logs.write_rows(path, [{"point": 0, "seed": 0, "update": 2, "a": 2.5, "wall_s": 9.0}])  # newer code
    logs.write_rows(path, [{"point": 0, "seed": 0, "update": 3, "a": 3.5, "wall_s": 12.0}])
    rows = logs.read_rows(path)
    assert [r["a"] for r in rows] == [1.5, 2.5, 3.5]
    assert np.isnan(rows[0]["wall_s"]) and [r["wall_s"] for r in rows[1:]] == [9.0, 12.0]


def test_select_by_value_handles_string_grids_and_refuses_ambiguity():
    exp = {
        "seeds": [0, 1],
        "configs": [{}] * 4,
        "grid": {"lr_schedule": ["constant", "kl_adaptive"] * 2, "normalize_obs": [False, False, True, True]},
    }
    with pytest.raises(ValueError, match=r"varies \['lr_schedule', 'normalize_obs'\] together; select by index"):
        evaluate._select_index(exp, None, "kl_adaptive")
    one = {"seeds": [0, 1], "configs": [{}] * 2, "grid": {"lr_schedule": ["constant", "kl_adaptive"]}}
    assert evaluate._select_index(one, None, "kl_adaptive") == 2  # point 1, its first seed
    gamma = {"seeds": [0], "configs": [{}] * 2, "grid": {"gamma": [0.9, 0.99]}}
    assert evaluate._select_index(gamma, None, 0.99) == 1
    with pytest.raises(ValueError, match="by index or by value, not both"):
        evaluate._select_index(gamma, 0, 0.99)


def test_evaluation_reward_weights_join_the_runs_weights():
    import envs

    run = {"curriculum": True, "reward_weights": {"end_effector_orientation_track_fine": 0.1}}
    merged = envs.merge_options(run, {"reward_weights": {"action_rate": -0.5}, "curriculum": False})
    assert merged == {
        "curriculum": False,
        "reward_weights": {"end_effector_orientation_track_fine": 0.1, "action_rate": -0.5},
    }
    assert run["reward_weights"] == {"end_effector_orientation_track_fine": 0.1}  # the run's options are not changed


def test_acceptance_report_names_the_gpu_and_what_else_ran(uninterrupted, tmp_path, monkeypatch):
    """The report states the device and what nvidia-smi found before and after training: alone,
    shared (naming the other process), or not checked (no nvidia-smi). A fake nvidia-smi on PATH
    stands in for the GPU; this process's own entry does not count after training."""
    import shutil
    import stat

    from experiments import acceptance
    from ppo_mjx import provenance

    src, _ = uninterrupted
    out = str(tmp_path / "run")
    shutil.copytree(src, out)
    rows = acceptance.evaluate_checkpoints(out, num_envs=4)
    target = acceptance.TARGETS["reach"]
    fake = tmp_path / "bin" / "nvidia-smi"
    fake.parent.mkdir()

    def smi(processes: str) -> dict:
        fake.write_text(
            "#!/bin/sh\ncase \"$1\" in --query-gpu*) echo 'NVIDIA H100 80GB HBM3, 3 MiB';; "
            f"*) printf '{processes}';; esac\n"
        )
        fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
        monkeypatch.setenv("PATH", f"{fake.parent}:{os.environ['PATH']}")
        return provenance.gpu_check(own=True)

    alone = smi(f"{os.getpid()}, python, 900 MiB\\n")  # only this process: alone
    report = acceptance.write_report(out, "reach", target, rows, 5.0, "", gpu={"before": alone, "after": alone})
    assert report["gpu_alone"] is True and report["gpu"]["before"]["gpus"] == ["NVIDIA H100 80GB HBM3, 3 MiB"]
    md = open(os.path.join(out, "acceptance.md")).read()
    assert "Device: " in md and "The GPU ran nothing else (nvidia-smi before and after training" in md
    shared = smi("4242, other_job, 30000 MiB\\n")
    report = acceptance.write_report(out, "reach", target, rows, 5.0, "", gpu={"before": alone, "after": shared})
    assert report["gpu_alone"] is False
    assert "**The GPU was shared:** before: nothing else" in open(os.path.join(out, "acceptance.md")).read()
    assert "after: GPU SHARED: 4242, other_job, 30000 MiB" in open(os.path.join(out, "acceptance.md")).read()
    monkeypatch.setenv("PATH", "/nonexistent")
    none = provenance.gpu_check()
    report = acceptance.write_report(out, "reach", target, rows, 5.0, "", gpu={"before": none, "after": none})
    assert report["gpu_alone"] is None
    assert (
        "Whether the GPU ran anything else: not checked (nvidia-smi unavailable"
        in open(os.path.join(out, "acceptance.md")).read()
    )
