"""Co-optimization and fall-detection studies: tiny end-to-end runs, and the vectorised
pinned-parameter evaluation checked against the independent `evaluate()` path.

The pendulum study reuses the shared tiny learner config (tests.common.TINY) with one
evaluation env per (seed, mass), so that `ppo_mjx.evaluate.evaluate` (one instance) sees
exactly the same initial state as the study's evaluation of that seed and mass.
"""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from experiments import co_optimization as co
from ppo_mjx import evaluate, runner

from tests.common import TINY

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MASSES = [0.1, 0.55, 1.0, 1.5]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("coopt") / "pendulum")
    summary = co.run_study("pendulum", out, seeds=2, config=TINY, tiny=True, values=MASSES, eval_envs=1, progress=False)
    return out, summary


def test_study_writes_table_plots_and_results(study):
    out, summary = study
    for f in ("table.md", "generalization.png", "training_curves.png", "results.json"):
        assert os.path.getsize(os.path.join(out, f)) > 0, f
    for setting in ("co_opt", "fixed", "random_blind"):
        assert os.path.exists(os.path.join(out, setting, "config.json"))
        assert runner.RunDir(os.path.join(out, setting)).checkpoint_steps() == [TINY.num_updates]
    table = open(os.path.join(out, "table.md")).read()
    rows = [line for line in table.splitlines() if line.startswith("| (")]
    assert len(rows) == 5 + 3  # the report's five rows + three convergence rows
    for policy, at in (
        ("(2)", "0.1 kg (low)"),
        ("(1)", "0.1 kg (low)"),
        ("(1)", "1 kg (high)"),
        ("(2)", "1 kg (high)"),
        ("(5)", "1 kg (high)"),
    ):
        assert any(r.startswith(f"| {policy} |") and at in r for r in rows), (policy, at)
    for name in ("**A**", "**B**", "**Extra**"):
        line = next(line for line in table.splitlines() if line.startswith(f"- {name}"))
        assert "reset time (s): **" in line and "cumulative reward: **" in line
        assert any(f"**{w}**" in line for w in ("agrees", "disagrees", "inconclusive")) and "Holm-adjusted" in line
    res = json.load(open(os.path.join(out, "results.json")))
    assert res["values"] == MASSES and len(res["table"]) == 5
    assert [v["name"] for v in res["verdicts"]] == ["A", "B", "extra"]
    # report 2's claims on the training curves, in the same Holm family as A, B and extra
    curve = res["training_claims"]
    assert [c["claim"].split(" ")[1] for c in curve] == ["(1)", "learning", "converges"]
    for c in curve:
        assert f'- **Claim "{c["claim"]}":** **{c["verdict"]}**' in table
    tested = [m for v in res["verdicts"] for m in v["metrics"].values()] + curve
    from experiments import claims

    num = lambda v: np.nan if v is None else v  # results.json writes NaN as null
    np.testing.assert_equal([num(c["p_holm"]) for c in tested], claims.holm([num(c["p"]) for c in tested]))
    ev = np.asarray(res["evaluation"]["co_opt"]["return"]["per_seed"])
    assert ev.shape == (2, len(MASSES)) and np.all(np.isfinite(ev))
    # the observed mass makes the co-optimization policy's program one input wider
    assert res["settings"]["co_opt"]["env_options"] == {"mass": [0.1, 1.0], "observe_params": True}
    assert res["settings"]["fixed"]["env_options"] == {"mass": 0.1, "observe_params": False}


def test_pinned_mass_changes_the_outcome(study):
    _, summary = study
    for setting in ("co_opt", "fixed"):
        ret = np.asarray(summary["evaluation"][setting]["return"]["per_seed"])  # [S, V]
        assert not np.allclose(ret[:, 0], ret[:, 2]), setting  # 0.1 kg vs 1.0 kg, same policy and start


def test_pinned_reset_sets_and_observes_the_mass():
    env = envs.make("pendulum", mass=(0.1, 1.0), observe_params=True)
    key = jax.random.PRNGKey(0)
    for m in (0.1, 0.37, 1.5):  # 1.5 lies outside the training and nominal ranges
        state = evaluate.PinnedParams(env, {"mass": jnp.float32(m)}).reset(key)
        assert float(state.info["params"]["mass"]) == pytest.approx(m)
        assert float(state.obs[-1]) == pytest.approx(2 * (m - 0.1) / 0.9 - 1, abs=1e-6)
        bob = env._bob
        assert float(env.model_for(state.info["params"]).body_mass[bob]) == pytest.approx(m)
    # the same key as an env configured with that fixed mass gives the same start
    fixed = envs.make("pendulum", mass=0.37, observe_params=True).reset(key)
    pinned = evaluate.PinnedParams(env, {"mass": jnp.float32(0.37)}).reset(key)
    np.testing.assert_array_equal(np.asarray(fixed.obs), np.asarray(pinned.obs))


@pytest.mark.parametrize("setting,mass", [("co_opt", 1.0), ("fixed", 0.1)])
def test_vectorised_evaluation_equals_evaluate(study, setting, mass):
    """One seed and mass of the study's vmapped evaluation == ppo_mjx.evaluate.evaluate on the
    reloaded policy with envs.make("pendulum", mass=m, observe_params=...) (an independent path)."""
    out, summary = study
    seed, v = 1, MASSES.index(mass)
    ev = summary["evaluation"][setting]
    length = int(ev["length"]["per_seed"][seed][v])
    policy = evaluate.load_policy(os.path.join(out, setting), index=seed, env_overrides={"mass": mass})
    assert policy.env.observe_params == (setting == "co_opt") and policy.env.param_ranges["mass"] == (mass, mass)
    report = evaluate.evaluate(policy, steps=length, episodes=1, seed=summary["eval_seed"])
    assert report["episodes"] == 1 and report["length"] == length  # exactly its first episode
    np.testing.assert_allclose(report["return"], ev["return"]["per_seed"][seed][v], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(report["reset_time_s"], ev["reset_time_s"]["per_seed"][seed][v], rtol=1e-5)


def test_fall_detection_study_writes_its_files(tmp_path):
    """Tiny biped study in a subprocess (the biped's compile dominates; its programs are cached
    in the shared compile cache, at the tests' XLA flags from conftest)."""
    out = str(tmp_path / "fall")
    cache = os.path.join(ROOT, ".pytest_cache", "jax")
    env = dict(
        os.environ,
        PYTHONPATH=ROOT,
        JAX_PLATFORMS="cpu",
        JAX_COMPILATION_CACHE_DIR=cache,
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
        JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0",
    )
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments.fall_detection",
            "--tiny",
            "--out",
            out,
            "--no-progress",
            "--threshold",
            "-100",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    for f in ("fall_detection.md", "fall_detection.png", "results.json"):
        assert os.path.getsize(os.path.join(out, f)) > 0, f
    r = json.load(open(os.path.join(out, "results.json")))
    assert set(r["settings"]) == {"with_detection", "without_detection"} and r["threshold"] == -100
    for s in r["settings"].values():
        assert s["reached"] == 2  # any distance beats -100 m: reached at the first snapshot
        assert s["steps_to_threshold"]["mean"] == 8 * 16  # one update of 8 envs x 16 steps
        assert len(s["curve"]["env_steps"]) == 2 and np.asarray(s["curve"]["distance"]).shape == (2, 2)
    assert r["speedup"]["steps_to_threshold"]["ratio"] == pytest.approx(1.0)
    # the claim is tested on wall-clock with the log-rank test: here every seed reached it (no censoring)
    faster = r["claims"][0]
    wall = {k: r["settings"][k]["wall_to_threshold_s"]["per_seed"] for k in r["settings"]}
    assert faster["kind"] == "logrank" and faster["claim"] == "fall detection makes training faster"
    assert faster["inputs"] == {
        "times_a": wall["with_detection"],
        "reached_a": [1.0, 1.0],
        "times_b": wall["without_detection"],
        "reached_b": [1.0, 1.0],
        "better": "lower",
    }
    assert faster["verdict"] == "inconclusive"  # 2 seeds a side cannot decide it
    md = open(os.path.join(out, "fall_detection.md")).read()
    assert "| with fall detection |" in md and "| without fall detection |" in md and "Speedup" in md
    # intermediate checkpoints pruned, the final one reloads
    assert runner.RunDir(os.path.join(out, "with_detection")).checkpoint_steps() == [2]
    policy = evaluate.load_policy(os.path.join(out, "without_detection"), index=1)
    assert policy.env.fall_detection is False and policy.env.episode_seconds == 1.0


def test_a_study_stopped_after_its_second_setting_resumes_to_the_same_results(study, tmp_path):
    import shutil

    out, _ = study
    cut = str(tmp_path / "cut")
    shutil.copytree(out, cut, ignore=shutil.ignore_patterns("random_blind", "results.json", "table.md"))  # 2 of 3 done
    co.run_study(
        "pendulum", cut, seeds=2, config=TINY, tiny=True, values=MASSES, eval_envs=1, progress=False, resume=True
    )
    whole, resumed = (json.load(open(os.path.join(d, "results.json"))) for d in (out, cut))
    assert resumed["evaluation"] == whole["evaluation"]  # bit for bit
    assert [v["metrics"] for v in resumed["verdicts"]] == [v["metrics"] for v in whole["verdicts"]]
    for key in ("co_opt", "fixed", "random_blind"):
        steps = lambda conv: {k: v for k, v in conv.items() if "wall" not in k}  # wall-clock differs run to run
        assert steps(resumed["settings"][key]["convergence"]) == steps(whole["settings"][key]["convergence"])


def test_instability_is_the_mean_return_change_before_convergence_over_the_final_return():
    """Returns 0, 2, 1, 3, 3, 3 converging at update 3 (final 3): changes 2, 1, 2 before it,
    so 5/3 / 3; a seed converged at update 0 has none (NaN)."""
    from types import SimpleNamespace

    result = SimpleNamespace(metrics={"episode_return": np.array([[[0, 2, 1, 3, 3, 3], [3, 3, 3, 3, 3, 3]]], float)})
    got = co.instability(result, {"update": [3, 0], "final_return": [3.0, 3.0]})
    assert got[0] == pytest.approx(5 / 9) and np.isnan(got[1])
