import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest
from scipy import stats as scipy_stats

from experiments import claims, sweep
from ppo_mjx import evaluate, logs, runner
from ppo_mjx.config import PPOConfig

from tests.common import TINY as BASE

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_list_prints_every_parameter_with_its_grid(capsys):
    sweep.main(["--list"])
    out = capsys.readouterr().out
    for name in (
        "gamma",
        "gae_lambda",
        "learning_rate",
        "clip_ratio",
        "entropy_coef",
        "scheduler_preprocessor",
        "num_envs",
    ):
        assert name in out
    assert "0.8, 0.9, 0.95, 0.99, 0.995" in out


def test_unknown_parameter_lists_valid_names():
    with pytest.raises(
        ValueError, match=r"unknown sweep parameter 'gama' \(did you mean 'gamma'\?\).*scheduler_preprocessor"
    ):
        sweep.main(["gama"])  # the command's error boundary (cli.command) prints it as one line


def test_scheduler_preprocessor_study_is_a_2x2_grid():
    grid = sweep.grid_for("scheduler_preprocessor", None)
    pairs = set(zip(grid["lr_schedule"], grid["normalize_obs"]))
    assert pairs == {("constant", False), ("constant", True), ("kl_adaptive", False), ("kl_adaptive", True)}
    assert sweep.grid_for("lambda", [0.9, 0.95]) == {"gae_lambda": [0.9, 0.95]}


@pytest.fixture(scope="module")
def lr_sweep(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("sweep") / "lr")
    summary = sweep.sweep("pendulum", BASE, {"learning_rate": [1e-3, 1e30]}, [0, 1], out, progress=False)
    return out, summary


def test_sweep_writes_every_output(lr_sweep):
    out, summary = lr_sweep
    for f in ("config.json", "metrics.csv", "learning_curve.png", "summary.md", "best.json", "checkpoints"):
        assert os.path.exists(os.path.join(out, f)), f
    assert sorted(os.listdir(os.path.join(out, "tb"))) == ["learning_rate=0.001", "learning_rate=1e+30"]
    cfg = json.load(open(os.path.join(out, "config.json")))
    assert [c["learning_rate"] for c in cfg["configs"]] == [1e-3, 1e30]
    best = json.load(open(os.path.join(out, "best.json")))
    assert best["point"] == 0 and best["values"] == {"learning_rate": 1e-3}
    policy = evaluate.load_policy(out, index=best["index"])  # the best config's final params reload
    assert policy.config.learning_rate == pytest.approx(1e-3)


def test_diverging_point_is_flagged_and_isolated(lr_sweep):
    out, summary = lr_sweep
    assert summary["diverged"] == [1] and summary["points"][1]["diverged_seeds"] == [0, 1]
    assert "diverged (non-finite loss) in 2 of 2 seeds" in open(os.path.join(out, "summary.md")).read()
    # the healthy point equals a separate run with the same config and seed
    single = runner.run(
        runner.Experiment(env="pendulum", configs=[BASE.replace(learning_rate=1e-3)], seeds=[1]), progress=False
    )
    policy = evaluate.load_policy(out, index=1)  # point 0, seed 1
    for a, b in zip(jax.tree.leaves(policy.params), jax.tree.leaves(single.state_of(0, 0).params["policy"])):
        np.testing.assert_allclose(np.asarray(a), b, rtol=2e-4, atol=2e-5)
    assert np.all(np.isfinite(single.metrics["episode_return"][..., -1]))


def test_summary_names_the_diverged_seeds_and_keeps_the_finite_ones():
    """Point 1's seed 2 goes non-finite at update 6 of 10: the point is excluded from the
    takeaway, and its summary says which seed, from when, and what the other seeds reached."""
    P, S, U = 2, 3, 10
    ret = np.arange(P * S * U, dtype=float).reshape(P, S, U)
    loss = np.ones((P, S, U))
    loss[1, 2, 5:] = np.nan
    steps = np.broadcast_to(100.0 * np.arange(1, U + 1), (P, S, U))
    metrics = {"episode_return": ret, "value_loss": loss, "policy_loss": np.ones((P, S, U)), "env_steps": steps}
    summary = sweep.summarize({"gamma": [0.9, 0.99]}, metrics)
    pt = summary["points"][1]
    assert summary["diverged"] == [1] and summary["best_point"] == 0
    assert np.isnan(pt["final_return_mean"]) and np.isnan(pt["final_return_std"])
    assert pt["diverged_seeds"] == [2] and pt["diverged_from_env_steps"] == 600.0
    assert pt["finite_seeds_return_mean"] == pytest.approx(
        np.mean([ret[1, 0, -1], ret[1, 1, -1]])
    )  # last 10% = 1 update
    assert summary["test"]["tests"] == []  # its finite seeds do not make it a runner-up either: nothing to test
    md = sweep.summary_markdown("t", {"gamma": [0.9, 0.99]}, summary, S)
    assert (
        "its 2 finite seeds: 44, sd 7.1" in md
    )  # sample sd (ddof 1) of 39 and 49 and "in 1 of 3 seeds** (seed index 2; from 600 env steps)" in md


def _constant_curves(final: list[list[float]], updates: int = 10) -> dict:
    """Metrics [P, S, U] whose return stays at final[p][s] for every update; finite losses."""
    ret = np.repeat(np.asarray(final, float)[..., None], updates, -1)
    steps = np.broadcast_to(100.0 * np.arange(1, updates + 1), ret.shape)
    return {
        "episode_return": ret,
        "value_loss": np.ones_like(ret),
        "policy_loss": np.ones_like(ret),
        "env_steps": steps,
    }


def test_takeaway_states_the_tests_behind_it():
    """One numeric axis: the final return's trend over the grid and the best against the
    runner-up (paired), Holm over both (no threshold reached: no speed test); several fields:
    the best against the runner-up alone."""
    best, weak, close = [10.0, 11.0, 12.0, 13.0], [1.0, 2.0, 3.0, 4.0], [9.5, 11.5, 12.5, 12.0]
    rising = sweep.summarize({"gamma": [0.9, 0.95, 0.99]}, _constant_curves([weak, close, best]), threshold=100.0)
    assert rising["direction"] == "higher"
    trend, versus = rising["test"]["tests"]
    # independent reference: the slope of return on the grid step with one intercept per seed (OLS)
    y = np.array([weak, close, best]).ravel()
    X = np.column_stack([np.repeat([0.0, 1.0, 2.0], 4), np.tile(np.eye(4), (3, 1))])
    coef, rss, *_ = np.linalg.lstsq(X, y, rcond=None)
    se = np.sqrt(rss[0] / (12 - 5) / ((np.repeat([0.0, 1.0, 2.0], 4) - 1.0) ** 2).sum())
    assert trend["effect"] == pytest.approx(coef[0]) and trend["p"] == pytest.approx(
        2 * scipy_stats.t.sf(coef[0] / se, 7)
    )
    d = np.subtract(best, close)
    assert versus["effect"] == pytest.approx(d.mean())
    assert versus["p"] == pytest.approx(scipy_stats.ttest_rel(best, close).pvalue)  # paired by seed
    assert [t["p_holm"] for t in (trend, versus)] == pytest.approx(claims.holm([trend["p"], versus["p"]]))
    assert trend["verdict"] == "agrees" and versus["verdict"] == "inconclusive"
    assert "Tests (Holm over 2): the final return rises with γ: " in rising["takeaway"]
    assert "the best is not distinguishable from the runner-up (gamma=0.95)" in rising["takeaway"]
    two = sweep.summarize(
        {"gamma": [0.9, 0.95, 0.99], "gae_lambda": [0.9, 0.95, 0.9]}, _constant_curves([best, weak, close])
    )
    assert two["direction"] == "best" and [t["name"] for t in two["test"]["tests"]] == ["best"]
    assert two["test"]["tests"][0]["versus"] == 2


def test_a_sweep_tests_the_speed_to_its_threshold():
    """Seeds that reach the threshold sooner at higher γ: the speed trend agrees."""
    ret = np.zeros((3, 3, 10))
    for p, first in enumerate([8, 5, 2]):  # about the update at which each point's seeds reach 1.0
        for s in range(3):
            ret[p, s, first + (s + p) % 2 :] = 1.0
    steps = np.broadcast_to(100.0 * np.arange(1, 11), ret.shape)
    out = sweep.summarize(
        {"gamma": [0.9, 0.95, 0.99]},
        {"episode_return": ret, "value_loss": np.ones_like(ret), "policy_loss": np.ones_like(ret), "env_steps": steps},
        threshold=1.0,
    )
    speed = next(t for t in out["test"]["tests"] if t["name"] == "speed")
    assert speed["effect"] == pytest.approx(300.0)  # by hand: (900 - 300) env steps over 2 grid steps, every seed
    assert speed["verdict"] == "agrees" and "higher γ reaches the threshold in fewer env steps" in out["takeaway"]


def test_a_flat_grid_has_no_trend():
    flat = sweep.summarize({"gamma": [0.9, 0.95, 0.99]}, _constant_curves([[1.0, 2.0]] * 3))
    assert flat["direction"] == "none" and "no clear trend in γ (Spearman ρ = +0.00)" in flat["takeaway"]
    assert all(t["verdict"] == "inconclusive" for t in flat["test"]["tests"])


def test_static_parameter_runs_separate_programs(tmp_path, capsys):
    out = str(tmp_path / "mb")
    summary = sweep.sweep("pendulum", BASE, {"num_minibatches": [1, 2]}, [0, 1], out, progress=False)
    assert "separate compiled programs" in capsys.readouterr().out
    assert summary["static"] and len(summary["split"]) == 2
    assert os.path.isdir(os.path.join(out, "num_minibatches=1")) and os.path.exists(os.path.join(out, "metrics.csv"))


def test_sharded_run_equals_unsharded():
    code = textwrap.dedent(
        """
        from ppo_mjx import process
        process.configure()
        import jax, numpy as np
        from ppo_mjx import runner
        assert len(jax.devices()) == 2
        from tests.common import TINY as base
        exp = runner.Experiment(env="pendulum", configs=[base.replace(gamma=0.9), base.replace(gamma=0.99)],
                                seeds=[0, 1], grid={"gamma": [0.9, 0.99]})
        sharded = runner.run(exp, progress=False)
        single = runner.run(exp, progress=False, devices=jax.devices()[:1])
        assert sharded.split["devices"] == 2 and single.split["devices"] == 1
        for a, b in zip(jax.tree.leaves(sharded.states), jax.tree.leaves(single.states)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-4, atol=2e-5)  # float-level, as for grids
        print("SHARDED_OK")
        """
    )
    env = dict(
        os.environ,
        XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip(),
        JAX_PLATFORMS="cpu",
        PYTHONPATH=ROOT,
    )  # the tests' XLA flags (conftest) and two CPU devices
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert "SHARDED_OK" in res.stdout, res.stderr[-3000:]


def test_report_collects_summaries(lr_sweep, tmp_path):
    from experiments import report

    out, summary = lr_sweep
    study = tmp_path / "reach" / "learning_rate"
    import shutil

    shutil.copytree(out, study, ignore=shutil.ignore_patterns("checkpoints", "tb"))
    doc = tmp_path / "docs" / "results.md"
    report.main([str(tmp_path / "reach"), "--out", str(doc)])
    text = doc.read_text()
    assert "![reach_learning_rate](figures/reach_learning_rate.png)" in text
    assert (tmp_path / "docs" / "figures" / "reach_learning_rate.png").exists()
    assert "high η converges faster" in text and summary["takeaway"] in text
    # each claim tested as stated: the diverged lr point leaves no seed finite at every point
    assert '**Claim "higher η helped":** **inconclusive**' in text
    assert '**Claim "higher η converges faster":** **' in text and "Holm-adjusted" in text
    sections = lambda t: t.count("### ") - t.count("### " + report.TABLE_HEADING)  # the claims table is one heading
    assert text.count("### " + report.TABLE_HEADING) == 1 and "| **inconclusive** |" in text
    report.main([str(tmp_path / "reach"), "--out", str(doc)])  # regenerating replaces, not appends
    assert sections(doc.read_text()) == 1
    # a section of the same study and task from an older run (other seeds, no plot) is replaced too
    name = json.load(open(study / "summary.json"))["name"]
    stale = f"### {name} (3 seeds)\n\n**No current verdict** (stale).\n"
    doc.write_text(doc.read_text().replace("### ", stale + "\n### ", 1))
    report.main([str(tmp_path / "reach"), "--out", str(doc)])
    assert sections(doc.read_text()) == 1 and "stale" not in doc.read_text()
    # another task's study is added next to it, and the first one's section is kept as it was
    shutil.copytree(study, tmp_path / "lift" / "gamma")
    lift_summary = json.load(open(tmp_path / "lift" / "gamma" / "summary.json"))
    lift_summary["name"] += " (another task)"
    json.dump(lift_summary, open(tmp_path / "lift" / "gamma" / "summary.json", "w"))
    report.main([str(tmp_path / "lift"), "--out", str(doc)])
    both = doc.read_text()
    first = text.index(f"### {name} (")  # the first study's section, after the claims table
    assert sections(both) == 2 and text[first : text.index("<!-- /studies -->")] in both
    assert (tmp_path / "docs" / "figures" / "lift_gamma.png").exists()
    report.main([str(tmp_path / "reach"), "--out", str(doc)])  # regenerating one keeps the text as it was
    assert doc.read_text() == both
    with pytest.raises(SystemExit):  # a path without studies: a clear error, and the document is untouched
        report.main([str(tmp_path / "reach"), str(tmp_path / "typo"), "--out", str(doc)])
    assert doc.read_text() == both


def test_a_studies_step_files_each_studys_claims_data(lr_sweep, tmp_path):
    """The GPU plan's report-1 step: its sections are regenerated, and each study's per-seed
    claims (the verdicts' inputs) are filed under docs/data/campaign/<step>/<study>/."""
    import shutil

    from experiments import campaign

    out, _ = lr_sweep
    shutil.copytree(out, tmp_path / "step" / "learning_rate", ignore=shutil.ignore_patterns("checkpoints", "tb"))
    docs = tmp_path / "docs"
    written = campaign.file_step("studies", "report1_x", str(tmp_path / "step"), str(docs), "provenance", 0)
    filed = docs / "data" / "campaign" / "report1_x" / "learning_rate"
    assert (filed / "claims.json").read_bytes() == (tmp_path / "step" / "learning_rate" / "claims.json").read_bytes()
    assert str(filed / "summary.json") in written and not (filed / "metrics.csv").exists()
    assert "### " in (docs / "results.md").read_text()


def test_five_studies_merge_into_one_grid_of_distinct_configs():
    from experiments import studies
    from ppo_mjx import presets

    base = presets.get("reach_budget").build_config()
    grids = {s: sweep.grid_for(s, None) for s in studies.ORDER}
    union, members = studies.merge_grids(base, grids)
    assert len(union["gamma"]) == 4 + 5 + 4 + 5 + 3 - 4  # the base config is in all five studies, trained once
    base_point = members["gamma"][grids["gamma"]["gamma"].index(0.99)]
    assert members["clip_ratio"][grids["clip_ratio"]["clip_ratio"].index(0.2)] == base_point
    assert members["learning_rate"][grids["learning_rate"]["learning_rate"].index(1e-3)] == base_point
    for study, grid in grids.items():
        for i, u in enumerate(members[study]):
            ours = base.with_overrides({f: grid[f][i] for f in grid})
            assert ours == base.with_overrides({f: union[f][u] for f in union}), (study, i)


def test_a_study_cut_from_the_merged_program_keeps_its_rows(tmp_path):
    from experiments import studies

    base = BASE.replace(total_steps=BASE.batch_size * 2)
    grids = {"gamma": {"gamma": [0.9, 0.99]}, "clip_ratio": {"clip_ratio": [0.1, 0.2]}}
    union, members = studies.merge_grids(base, grids)
    assert members == {"gamma": [0, 1], "clip_ratio": [2, 1]}
    run_dir = str(tmp_path / "all")
    metrics, splits, _ = sweep.train_grid("pendulum", base, union, [0], run_dir, progress=False)
    out = str(tmp_path / "clip_ratio")
    summary = sweep.write_outputs(
        out,
        "pendulum",
        grids["clip_ratio"],
        [0],
        {k: v[[2, 1]] for k, v in metrics.items()},
        splits,
        trained_in=(run_dir, [2, 1]),
    )
    rows = logs_rows(out)
    union_rows = logs_rows(run_dir)
    for p, u in ((0, 2), (1, 1)):
        ours = [r["policy_loss"] for r in rows if r["point"] == p]
        theirs = [r["policy_loss"] for r in union_rows if r["point"] == u]
        assert len(ours) == 2 and ours == theirs
    best = json.load(open(os.path.join(out, "best.json")))
    assert best["run_dir"] == run_dir and best["index"] == [2, 1][summary["best_point"]]
    assert os.path.exists(os.path.join(out, "learning_curve.png")) and os.path.exists(os.path.join(out, "summary.md"))


def logs_rows(run_dir):
    from ppo_mjx import logs

    return logs.read_rows(os.path.join(run_dir, "metrics.csv"))


def test_sweep_in_parts_equals_the_uninterrupted_sweep(lr_sweep, tmp_path):
    full_out, full = lr_sweep
    out = str(tmp_path / "parts")
    grid = {"learning_rate": [1e-3, 1e30]}
    assert sweep.sweep("pendulum", BASE, grid, [0, 1], out, progress=False, max_seconds=1e-9) is None  # stopped
    assert not os.path.exists(os.path.join(out, "summary.md"))
    parts = sweep.sweep("pendulum", BASE, grid, [0, 1], out, progress=False, resume=True)
    assert [p["final_return_mean"] for p in parts["points"]] == pytest.approx(
        [p["final_return_mean"] for p in full["points"]], nan_ok=True
    )
    assert parts["best_point"] == full["best_point"] and parts["diverged"] == full["diverged"]
    rows_full = [r for r in logs.read_rows(os.path.join(full_out, "metrics.csv"))]
    rows_parts = [r for r in logs.read_rows(os.path.join(out, "metrics.csv"))]
    strip = lambda rows: [{k: v for k, v in r.items() if k not in ("steps_per_s", "wall_s")} for r in rows]
    assert json.dumps(strip(rows_parts)) == json.dumps(strip(rows_full))


def test_resume_or_budget_errors_before_compiling(tmp_path, lr_sweep):
    full_out, _ = lr_sweep
    with pytest.raises(sweep.PartsError, match="different experiment"):
        sweep.train_grid(
            "pendulum", BASE, {"learning_rate": [1e-3, 3e-3]}, [0, 1], full_out, progress=False, resume=True
        )
    with pytest.raises(sweep.PartsError, match=r"traced fields; \['num_envs'\] are static"):
        sweep.train_grid("pendulum", BASE, {"num_envs": [8, 16]}, [0], str(tmp_path), max_seconds=60)
    with pytest.raises(ValueError, match=r"--max-minutes = 0.0 is invalid; allowed: a finite number of minutes > 0"):
        sweep.main(["gamma", "--env", "pendulum", "--max-minutes", "0", "--out", str(tmp_path)])


def test_studies_time_budget_needs_the_merged_program(tmp_path):
    from experiments import studies

    with pytest.raises(SystemExit, match="not with --separate"):
        studies.main(["reach", "--separate", "--max-minutes", "5", "--out", str(tmp_path)])


def test_studies_only_takes_the_five_studies(tmp_path):
    from experiments import studies

    with pytest.raises(SystemExit, match=r"--only: unknown studies \['lr'\]; allowed: scheduler_preprocessor,gamma,"):
        studies.main(["lift", "--only", "gamma,lr", "--out", str(tmp_path)])
    assert not any(tmp_path.iterdir())  # refused before anything was written


def test_the_options_doc_is_generated_from_the_code():
    with open(os.path.join(ROOT, "docs", "options.md")) as f:
        assert f.read() == sweep.options_markdown(), (
            "regenerate: python -m experiments.sweep --list --markdown docs/options.md"
        )


def test_a_sweep_without_preset_or_env_trains_the_pumping_pendulum(monkeypatch, capsys):
    """`python -m experiments.sweep gamma` alone: the default study is preset pendulum_pump (the
    0.5 kg pendulum, above its 0.204 kg lift threshold), the γ grid over PPOConfig's defaults
    but unclipped value targets; --env keeps the env's own defaults (0.1 kg)."""
    calls = []
    monkeypatch.setattr(
        sweep.command,  # where the command looks it up
        "sweep",
        lambda env, base, grid, seeds, out, env_options, **kw: calls.append((env, base, grid, seeds, env_options)),
    )
    sweep.main(["gamma"])
    env, base, grid, seeds, options = calls[-1]
    assert (env, options, seeds) == ("pendulum", {"mass": 0.5}, [0, 1, 2])
    assert grid == {"gamma": sweep.DEFAULT_GRIDS["gamma"]} and base == PPOConfig(value_target_clip=0.0)
    assert "preset pendulum_pump" in capsys.readouterr().out
    sweep.main(["gamma", "--env", "pendulum"])
    assert calls[-1][4] == {}
