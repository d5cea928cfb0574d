"""`python -m experiments.co_optimization {pendulum,biped}`: the Unity report's
co-optimization study (section 6) with statistics over seeds.

    python -m experiments.co_optimization pendulum --out runs/coopt-pendulum          # GPU, 10 seeds
    python -m experiments.co_optimization biped --out runs/coopt-biped --seeds 5
    python -m experiments.co_optimization pendulum --tiny --out /tmp/coopt            # CPU smoke run

Protocol ("co-optimization" = the robot's mass is an input of the policy):
  (1) co_opt:       train on random masses in the training range WITH the mass input
                    (`observe_params=True`);
  (2) fixed:        train on a fixed low mass WITHOUT it;
  (3) evaluate (1) at the low mass and compare with (2) at the low mass;
  (4) evaluate (2) at the high mass and compare with (1) at the high mass;
  (5) random_blind: (extra) train on random masses WITHOUT the mass input, evaluate at
                    the high mass.
All seeds of one setting train together as ONE vmapped `runner.run` call (the settings
differ in env options, so each is its own program), in --out/<setting>/ (config.json,
metrics.csv, checkpoints/: `ppo_mjx.load_policy(out/co_opt, index=seed)` reloads one).

Evaluation is one vectorised program per setting (`ppo_mjx.evaluate.evaluate_at_params`):
every seed's policy x every pinned mass x `eval_envs` envs, deterministic (mean) action,
each env's first episode only, the same initial states for every policy and mass.

Masses. Pendulum: bob `mass`, training range 0.1-1.0 kg, fixed/low 0.1 kg, high 1.0 kg,
generalization curve 0.1-1.5 kg (15 points). Biped: `torso_mass` (torso + head), training
range 5-15 kg (around the 10 kg default; whole walker 23-33 kg), fixed/low 5 kg (the low
end, as the pendulum's 0.1 kg), high 15 kg, curve 5-20 kg (16 points: the same relative
extension beyond the range as the pendulum's 1.0 -> 1.5 kg). The observed mass is
normalised by the task's nominal range (pendulum 0.1-1.0, biped 5-20 kg).

Metrics. Pendulum: reset time (s: time to swing over the top, 20 s if it never does; lower
is better) and cumulative reward (episode return; higher is better). Biped: distance (m)
and return (higher is better), plus time upright. Per seed, a metric is the mean over the
evaluation envs; tables give mean +- 95% CI over seeds with the t-distribution
(mean +- t_{0.975, n-1} s / sqrt(n)), comparisons a Welch t-test.

Convergence. For each setting and seed, the env steps (and wall-clock, including compile)
until the training return, smoothed by a trailing moving average over 5% of the updates,
reaches 90% of its own final return (mean of the last 10% of updates) and stays there to the
end of training. The report found co-optimization converged ~20% faster (25 vs 34 minutes).

Writes to --out: table.md, generalization.png, training_curves.png, results.json.
--tiny (or PPO_MJX_TINY=1): 2 seeds, 16 envs, 4 updates, 4 masses, 4 evaluation envs.
GPU defaults (10 seeds): pendulum = preset pendulum_gpu (2048 envs, 20M env steps per seed;
~7.5M env steps/s per program on one H100, the study ~4 min), biped = preset biped_gpu cut
to 1024 envs and 4M env steps per seed (measured with 5 seeds: ~5 min on a shared H100).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any, Sequence

import jax
import numpy as np

import envs
from experiments import claims as claims_lib
from experiments.common import fmt, is_tiny, jsonable, tiny_config, wall_per_update
from experiments.stats import ci95
from ppo_mjx import cli, evaluate, logs, presets, provenance, runner
from ppo_mjx.config import PPOConfig

# ---------------------------------------------------------------------- setup
SPECS: dict[str, dict[str, Any]] = {
    "pendulum": dict(
        param="mass",
        unit="kg",
        train_range=(0.1, 1.0),
        low=0.1,
        high=1.0,
        sweep=list(np.round(np.linspace(0.1, 1.5, 15), 6)),
        tiny_sweep=[0.1, 0.55, 1.0, 1.5],
        # (metric key, label, "lower"/"higher" is better); the first two are the report's columns
        metrics=[("reset_time_s", "reset time (s)", "lower"), ("return", "cumulative reward", "higher")],
        extra_metrics=[("success", "success rate", "higher")],
        curve_metric="reset_time_s",
        preset="pendulum_gpu",
        overrides={},
        eval_envs=64,
        # Unity report's table (ten runs, "approximated average"): (reset time s, cumulative reward)
        report={
            ("fixed", "low"): (17, 78),
            ("co_opt", "low"): (19, 75),
            ("co_opt", "high"): (20, 66),
            ("fixed", "high"): (31, 45),
            ("random_blind", "high"): (28, 49),
        },
    ),
    "biped": dict(
        param="torso_mass",
        unit="kg",
        train_range=(5.0, 15.0),
        low=5.0,
        high=15.0,
        sweep=list(np.round(np.linspace(5.0, 20.0, 16), 6)),
        tiny_sweep=[5.0, 10.0, 15.0, 20.0],
        metrics=[("distance", "distance (m)", "higher"), ("return", "cumulative reward", "higher")],
        extra_metrics=[("time_upright", "time upright (s)", "higher")],
        curve_metric="distance",
        preset="biped_gpu",
        # biped_gpu (4096 envs, 200M steps) resized for the study: 1024 envs and 4M steps per
        # seed. Measured on one H100 with 5 seeds: every setting walks 50-140 m and the
        # study took ~5 min (GPU shared); 10 seeds (10240 envs per program) should take ~6.
        overrides={"total_steps": 4_000_000, "num_envs": 1024},
        eval_envs=32,
        report={},
    ),
}
SETTINGS = {  # key -> (report number, description, random mass?, mass input?)
    "co_opt": ("(1)", "random mass, mass input (co-optimization)", True, True),
    "fixed": ("(2)", "fixed low mass, no mass input", False, False),
    "random_blind": ("(5)", "random mass, no mass input (extra)", True, False),
}
ROWS = [("fixed", "low"), ("co_opt", "low"), ("co_opt", "high"), ("fixed", "high"), ("random_blind", "high")]
TINY_SEEDS, TINY_EVAL_ENVS, GPU_SEEDS = 2, 4, 10


def default_config(env_name: str, tiny: bool = False, preset: str | None = None, **overrides) -> PPOConfig:
    """The study's base config: the env's GPU preset (with the study's sizing), or the tiny one."""
    spec = SPECS[env_name]
    base = presets.get(preset or spec["preset"])
    if base.env != env_name:
        raise ValueError(f"preset {preset!r} is for env {base.env!r}, not {env_name!r}")
    cfg = base.build_config(**({} if preset else spec["overrides"]))
    if tiny:
        cfg = cfg.with_overrides(tiny_config(4))
    return cfg.with_overrides(overrides).validate()


def setting_options(env_name: str, setting: str, env_options: dict | None = None) -> dict:
    """Env options of one setting: the study parameter random/fixed, observe_params on/off."""
    spec = SPECS[env_name]
    _, _, random_mass, observe = SETTINGS[setting]
    opts = dict(env_options or {})
    if spec["param"] in opts or "observe_params" in opts:
        raise ValueError(f"{spec['param']!r} and 'observe_params' are set by the study; do not pass them")
    opts[spec["param"]] = list(spec["train_range"]) if random_mass else spec["low"]
    opts["observe_params"] = observe
    return opts


# ----------------------------------------------------------------- statistics
def compare(a: dict, b: dict, better: str) -> dict:
    """The claim "`a` does better than `b`" (per-seed dicts with mean/ci/per_seed; the same seeds,
    so paired by seed): `claims.arms`'s effect, CI and p, and whether the two 95% CIs overlap.
    Its verdict comes from `claims.decide` over all claims of the study."""
    ma, mb = a["mean"], b["mean"]
    lo_a, hi_a, lo_b, hi_b = ma - a["ci"], ma + a["ci"], mb - b["ci"], mb + b["ci"]
    overlap = bool(not (hi_a < lo_b or hi_b < lo_a)) if np.isfinite(a["ci"]) and np.isfinite(b["ci"]) else None
    return {**claims_lib.tested("arms", a=a["per_seed"], b=b["per_seed"], better=better), "ci_overlap": overlap}


def smooth(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average along the last axis, ignoring NaNs (NaN until a value exists)."""
    x = np.asarray(x, float)
    ok = np.isfinite(x)
    c = np.cumsum(np.where(ok, x, 0.0), -1)
    k = np.cumsum(ok, -1).astype(float)
    pad = lambda a: np.concatenate([np.zeros(a.shape[:-1] + (1,)), a], -1)
    c, k = pad(c), pad(k)
    idx = np.arange(x.shape[-1]) + 1
    lo = np.maximum(idx - window, 0)
    num, den = c[..., idx] - c[..., lo], k[..., idx] - k[..., lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1), np.nan)


def convergence(result: runner.Result, fraction: float = 0.9) -> dict:
    """Per seed: env steps and wall-clock until the training return, smoothed by a trailing
    moving average over 5% of the updates, reaches `fraction` of its own final return (final =
    mean of the last 10% of updates; for a negative final, final - (1 - fraction) |final|) and
    stays there to the end. "Stays" makes it robust to early overshoots: while few episodes
    have finished, the mean return is biased towards the short (e.g. quickly successful) ones."""
    ret = result.metrics["episode_return"][0]  # [S, U]
    S, U = ret.shape
    steps = result.metrics["env_steps"][0, 0]
    wall = wall_per_update(result)
    sm = smooth(ret, max(1, U // 20))
    final = logs.nanmean(ret[:, -max(1, U // 10) :], -1)
    out_steps, out_wall, targets, updates = [], [], [], []
    for s in range(S):
        if not np.isfinite(final[s]):
            out_steps.append(float("nan")), out_wall.append(float("nan")), targets.append(float("nan"))
            updates.append(None)
            continue
        target = final[s] - (1.0 - fraction) * abs(final[s])
        below = ~(sm[s] >= target)  # NaN (no episode finished yet) counts as below
        hit = (int(np.flatnonzero(below)[-1]) + 1) if below.any() else 0
        targets.append(float(target))
        updates.append(hit if hit < U else None)
        out_steps.append(float(steps[hit]) if hit < U else float("nan"))
        out_wall.append(float(wall[hit]) if hit < U else float("nan"))
    return {
        "fraction": fraction,
        "target_return": targets,
        "final_return": [float(v) for v in final],
        "update": updates,
        "steps": {**ci95(out_steps), "per_seed": out_steps},
        "wall_s": {**ci95(out_wall), "per_seed": out_wall},
        "total_wall_s": float(result.wall_s),
    }


def instability(result: runner.Result, conv: dict) -> list[float]:
    """Per seed: the mean |change| of the training return from one update to the next, up to
    its convergence update (`convergence`), as a fraction of |its final return| (NaN when it
    converged within 2 updates or never)."""
    ret = result.metrics["episode_return"][0]  # [S, U]
    out = []
    for s, (hit, final) in enumerate(zip(conv["update"], conv["final_return"])):
        before = ret[s, : (hit or 0) + 1]
        ok = before[np.isfinite(before)]
        out.append(float(np.mean(np.abs(np.diff(ok))) / abs(final)) if hit and ok.size > 2 and final else float("nan"))
    return out


def training_claims(results: dict[str, runner.Result], conv: dict) -> list[dict]:
    """Report 2's claims about the training curves of (1) co_opt and (2) fixed, seed paired
    with seed (undecided until `claims.decide`)."""
    co, fixed = conv["co_opt"], conv["fixed"]
    unstable = {k: instability(results[k], conv[k]) for k in ("co_opt", "fixed")}
    return [
        {
            **claims_lib.tested("arms", a=co["steps"]["per_seed"], b=fixed["steps"]["per_seed"], better="lower"),
            "unit": "env steps to 90% of the final return",
            "claim": "co-optimization (1) converges faster than (2) (the report: ~20%, 25 vs 34 min)",
        },
        {
            **claims_lib.tested("arms", a=unstable["co_opt"], b=unstable["fixed"], better="higher"),
            "unit": "mean |return change| per update before convergence / |final return|",
            "claim": "co-optimization's learning is less stable before convergence",
        },
        {
            **claims_lib.tested("arms", a=co["final_return"], b=fixed["final_return"], better="higher"),
            "unit": "final training return",
            "claim": "co-optimization converges to a slightly higher reward",
        },
    ]


# ----------------------------------------------------------------- the study
def _value_index(values: Sequence[float], v: float) -> int:
    return int(np.flatnonzero(np.isclose(values, v))[0])


def run_study(
    env_name: str = "pendulum",
    out: str | None = None,
    seeds: int | Sequence[int] | None = None,
    config: PPOConfig | None = None,
    tiny: bool | None = None,
    env_options: dict | None = None,
    values: Sequence[float] | None = None,
    eval_envs: int | None = None,
    extra: bool = True,
    progress: bool = True,
    max_parallel: int | None = None,
    eval_seed: int = 12345,
    resume: bool = False,
) -> dict:
    """Train the settings, evaluate them at pinned masses, write table.md, generalization.png,
    training_curves.png and results.json into `out`; returns the results dict. `resume`
    continues each setting's run from its checkpoint (a finished one is only loaded), so an
    interrupted study ends as the uninterrupted one would."""
    if env_name not in SPECS:
        raise ValueError(f"co-optimization study supports {sorted(SPECS)}, not {env_name!r}")
    tiny = is_tiny(tiny)
    spec = SPECS[env_name]
    out = out or os.path.join("runs", f"co_optimization-{env_name}")
    if seeds is None:
        seeds = TINY_SEEDS if tiny else GPU_SEEDS
    seeds = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
    config = (config or default_config(env_name, tiny)).validate()
    eval_envs = int(eval_envs or (TINY_EVAL_ENVS if tiny else spec["eval_envs"]))
    sweep = [float(v) for v in (values if values is not None else (spec["tiny_sweep"] if tiny else spec["sweep"]))]
    values = sorted({round(v, 6) for v in sweep + [spec["low"], spec["high"]]})
    settings = [k for k in SETTINGS if extra or k != "random_blind"]
    param = spec["param"]
    os.makedirs(out, exist_ok=True)
    print(
        f"[co-opt] {env_name}: {len(settings)} settings x {len(seeds)} seeds (vmapped), "
        f"{config.num_envs} envs x {config.num_updates} updates = {config.num_updates * config.batch_size:,} "
        f"env steps per seed; evaluation at {len(values)} {param} values x {eval_envs} envs"
    )

    results = train_settings(env_name, settings, config, seeds, env_options, out, resume, progress, max_parallel)
    per_seed, eval_wall = evaluate_settings(
        env_name, settings, results, config, values, eval_envs, env_options, eval_seed
    )
    summary, curves = summarize(
        env_name, settings, results, per_seed, eval_wall, values, config, seeds, eval_envs, tiny, out, extra, eval_seed
    )
    write_report(summary, curves, results, out)
    return summary


def train_settings(
    env_name: str,
    settings: Sequence[str],
    config: PPOConfig,
    seeds: list[int],
    env_options: dict | None,
    out: str,
    resume: bool = False,
    progress: bool = True,
    max_parallel: int | None = None,
) -> dict[str, runner.Result]:
    """Each setting's seeds as one vmapped run in out/<setting>/ (resumed or only loaded with `resume`)."""
    results: dict[str, runner.Result] = {}
    for key in settings:
        opts = setting_options(env_name, key, env_options)
        exp = runner.Experiment(
            env=env_name, configs=[config], seeds=seeds, env_options=opts, name=f"{env_name} {SETTINGS[key][0]} {key}"
        )
        results[key] = runner.resume_or_run(
            exp, os.path.join(out, key), resume, progress=progress, max_parallel=max_parallel
        )
        sps = results[key].metrics["steps_per_s"][0, 0]
        print(
            f"[co-opt] trained {SETTINGS[key][0]} {key} in {results[key].wall_s:.1f} s "
            f"({np.median(sps[1:] if sps.size > 1 else sps):,.0f} env steps/s after the first chunk)",
            flush=True,
        )
    return results


def evaluate_settings(
    env_name: str,
    settings: Sequence[str],
    results: dict[str, runner.Result],
    config: PPOConfig,
    values: list[float],
    eval_envs: int,
    env_options: dict | None,
    eval_seed: int,
):
    """Every seed's policy of every setting at every pinned mass (one program per setting) ->
    ({setting: {metric: [S, V] per-seed means over the envs}}, {setting: evaluation seconds})."""
    spec = SPECS[env_name]
    metric_keys = [m for m, _, _ in spec["metrics"] + spec["extra_metrics"]]
    eval_envs_by_observe: dict[bool, envs.MjxTask] = {}
    per_seed: dict[str, dict[str, np.ndarray]] = {}
    eval_wall = {}
    for key in settings:
        observe = SETTINGS[key][3]
        if observe not in eval_envs_by_observe:  # one env object per obs layout: one compile each
            eval_envs_by_observe[observe] = envs.make(env_name, observe_params=observe, **(env_options or {}))
        env = eval_envs_by_observe[observe]
        batch = evaluate.stack_policies(results[key])
        t0 = time.time()
        stats = evaluate.evaluate_at_params_jit(
            env,
            config,
            batch.params,
            batch.obs_stats,
            {spec["param"]: np.asarray(values, np.float32)},
            jax.random.PRNGKey(eval_seed),
            eval_envs,
            None,
        )
        stats = jax.device_get(stats)
        eval_wall[key] = time.time() - t0
        print(f"[co-opt] evaluated {key} in {eval_wall[key]:.1f} s", flush=True)
        per_seed[key] = {m: logs.nanmean(np.asarray(stats[m]), -1) for m in metric_keys + ["length"]}  # [S, V]
    return per_seed, eval_wall


def summarize(
    env_name: str,
    settings: Sequence[str],
    results: dict[str, runner.Result],
    per_seed: dict,
    eval_wall: dict,
    values: list[float],
    config: PPOConfig,
    seeds: list[int],
    eval_envs: int,
    tiny: bool,
    out: str,
    extra: bool,
    eval_seed: int,
) -> tuple[dict, dict]:
    """(The study's results: the report's table rows, every claim tested and decided, Holm over
    all of them, convergence and the per-seed evaluation; the generalization curves
    {setting: {metric: [ci95 per value]}})."""
    spec = SPECS[env_name]
    param, unit = spec["param"], spec["unit"]
    metric_keys = [m for m, _, _ in spec["metrics"] + spec["extra_metrics"]]
    curves = {
        key: {m: [ci95(per_seed[key][m][:, v]) for v in range(len(values))] for m in metric_keys} for key in settings
    }

    def cell(key: str, which: str, metric: str) -> dict:
        v = _value_index(values, spec[which])
        col = per_seed[key][metric][:, v]
        return {**ci95(col), "per_seed": [float(x) for x in col]}

    rows = []
    for key, which in ROWS:
        if key not in settings:
            continue
        rows.append(
            {
                "setting": key,
                "policy": SETTINGS[key][0],
                "description": SETTINGS[key][1],
                "at": which,
                "value": spec[which],
                "metrics": {m: cell(key, which, m) for m in metric_keys},
                "report": spec["report"].get((key, which)),
            }
        )

    claims = [
        (
            "A",
            "the fixed-mass policy (2) is best on the mass it was trained on: (2) beats (1) at the low mass",
            ("fixed", "low"),
            ("co_opt", "low"),
        ),
        ("B", "co-optimization generalises: (1) beats (2) at the high mass", ("co_opt", "high"), ("fixed", "high")),
    ]
    if extra:
        claims.append(
            (
                "extra",
                "it is the mass input, not randomisation: (1) beats (5) at the high mass",
                ("co_opt", "high"),
                ("random_blind", "high"),
            )
        )
    verdicts = []
    for name, claim, a, b in claims:
        per_metric = {m: compare(cell(*a, m), cell(*b, m), better) for m, _, better in spec["metrics"]}
        verdicts.append({"name": name, "claim": claim, "a": list(a), "b": list(b), "metrics": per_metric})
    conv = {key: convergence(results[key]) for key in settings}
    curve_claims = training_claims(results, conv)
    decided = iter(claims_lib.decide([v["metrics"][m] for v in verdicts for m in v["metrics"]] + curve_claims))  # Holm
    for v in verdicts:
        v["metrics"] = {m: {**next(decided), "ci_overlap": c["ci_overlap"]} for m, c in v["metrics"].items()}
    curve_claims = [{**c, **next(decided)} for c in curve_claims]

    summary = {
        "env": env_name,
        "param": param,
        "unit": unit,
        "train_range": list(spec["train_range"]),
        "low": spec["low"],
        "high": spec["high"],
        "values": values,
        "seeds": seeds,
        "eval_envs": eval_envs,
        "tiny": tiny,
        "config": config.to_dict(),
        "env_steps_per_seed": config.num_updates * config.batch_size,
        "settings": {
            key: {
                "policy": SETTINGS[key][0],
                "description": SETTINGS[key][1],
                "env_options": results[key].experiment.env_options,
                "run_dir": os.path.join(out, key),
                "train_wall_s": float(results[key].wall_s),
                "eval_wall_s": float(eval_wall[key]),
                "split": results[key].split,
                "convergence": conv[key],
            }
            for key in settings
        },
        "evaluation": {
            key: {
                **{
                    m: {
                        "mean": [c["mean"] for c in curves[key][m]],
                        "ci": [c["ci"] for c in curves[key][m]],
                        "per_seed": np.asarray(per_seed[key][m]).tolist(),
                    }
                    for m in metric_keys
                },
                "length": {"per_seed": np.asarray(per_seed[key]["length"]).tolist()},
            }
            for key in settings
        },
        "eval_seed": eval_seed,
        "provenance": provenance.collect(),
        "table": rows,
        "verdicts": verdicts,
        "training_claims": curve_claims,
        "speedup": _speedup(conv),
    }
    return summary, curves


def write_report(summary: dict, curves: dict, results: dict[str, runner.Result], out: str) -> None:
    """generalization.png, training_curves.png, results.json and table.md into `out`."""
    env_name = summary["env"]
    spec = SPECS[env_name]
    settings, values, seeds = list(summary["settings"]), summary["values"], summary["seeds"]
    param, unit = summary["param"], summary["unit"]
    metric_keys = [m for m, _, _ in spec["metrics"] + spec["extra_metrics"]]
    conv = {key: summary["settings"][key]["convergence"] for key in settings}
    labels = {key: f"{SETTINGS[key][0]} {SETTINGS[key][1]}" for key in settings}
    plot_generalization(
        values,
        {labels[k]: {m: curves[k][m] for m in metric_keys} for k in settings},
        spec["metrics"],
        os.path.join(out, "generalization.png"),
        train_range=spec["train_range"],
        fixed_value=spec["low"],
        xlabel=f"{param} ({unit})",
        title=f"{env_name}: generalization over {param} (mean ± 95% CI over {len(seeds)} seeds)",
    )
    plot_training_curves(
        {labels[k]: results[k] for k in settings},
        ["episode_return", spec["curve_metric"]],
        os.path.join(out, "training_curves.png"),
        marks={labels[k]: conv[k]["steps"]["mean"] for k in settings},
        title=f"{env_name}: training (mean ± std over {len(seeds)} seeds)",
    )
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(jsonable(summary), f, indent=2)
    with open(os.path.join(out, "table.md"), "w") as f:
        f.write(table_markdown(summary, spec))


def _speedup(conv: dict) -> dict:
    """Co-optimization's convergence relative to the fixed-mass policy (report: ~20% faster)."""
    a, b = conv.get("co_opt"), conv.get("fixed")
    if not a or not b:
        return {}
    ratio = lambda k: a[k]["mean"] / b[k]["mean"] if b[k]["mean"] else float("nan")
    return {"steps_ratio_co_opt_over_fixed": ratio("steps"), "wall_ratio_co_opt_over_fixed": ratio("wall_s")}


# ------------------------------------------------------------------ markdown
def table_markdown(summary: dict, spec: dict) -> str:
    env, param, unit = summary["env"], summary["param"], summary["unit"]
    metrics = spec["metrics"] + spec["extra_metrics"]
    n = len(summary["seeds"])
    cfg = summary["config"]
    lo, hi = summary["train_range"]
    lines = [
        f"# Co-optimization study: {env}",
        "",
        f"Parameter `{param}`: training range {lo:g}–{hi:g} {unit}, fixed/low {summary['low']:g} {unit}, "
        f"high {summary['high']:g} {unit}. {n} seeds per setting (vmapped in one program each), "
        f"{cfg['num_envs']} envs, {summary['env_steps_per_seed']:,} env steps per seed. "
        f"Evaluation: deterministic policy, first episode of {summary['eval_envs']} envs per seed and {param} "
        f"value (same initial states for all); per-seed values are means over those envs. "
        f"Cells: mean ± 95% CI over seeds (t-distribution, n = {n}).",
        "",
    ]
    has_report = any(r["report"] for r in summary["table"])
    head = "| policy | trained on | evaluated at | " + " | ".join(lbl for _, lbl, _ in metrics) + " |"
    if has_report:
        head += " Unity report (reset s / reward) |"
    lines += [head, "|" + "---|" * (3 + len(metrics) + has_report)]
    for r in summary["table"]:
        s = summary["settings"][r["setting"]]
        trained = s["description"]
        cells = " | ".join(fmt(r["metrics"][m]) for m, _, _ in metrics)
        line = f"| {r['policy']} | {trained} | {r['value']:g} {unit} ({r['at']}) | {cells} |"
        if has_report:
            line += f" {r['report'][0]} s / {r['report'][1]} |" if r["report"] else " – |"
        lines.append(line)
    lines += ["", "## Observations", ""]
    if has_report:
        lines += [
            "(The report's prose swaps the policy numbers in A and B; the claims below follow its table "
            "and reasoning.)",
            "",
        ]
    for v in summary["verdicts"]:
        parts = []
        for m, label, better in spec["metrics"]:
            c = v["metrics"][m]
            a = next(r for r in summary["table"] if [r["setting"], r["at"]] == v["a"])["metrics"][m]
            b = next(r for r in summary["table"] if [r["setting"], r["at"]] == v["b"])["metrics"][m]
            overlap = {True: "95% CIs overlap", False: "95% CIs do not overlap", None: "CIs undefined"}[c["ci_overlap"]]
            parts.append(f"{label}: {claims_lib.describe(c)} ({fmt(a)} vs {fmt(b)}, {better} is better; {overlap})")
        name = "Extra" if v["name"] == "extra" else v["name"]
        lines.append(f"- **{name}** — {v['claim']}. " + "; ".join(parts) + ".")
    lines += [
        "",
        "## Convergence",
        "",
        "Env steps and wall-clock (including compilation; seeds of a setting share one program) until the "
        "training return, smoothed over 5% of the updates, reaches 90% of its own final return (mean of the "
        "last 10% of updates) and stays there to the end.",
        "",
        "| policy | final return | env steps to 90% | wall-clock to 90% (s) | training wall-clock (s) |",
        "|---|---|---|---|---|",
    ]
    for key, s in summary["settings"].items():
        c = s["convergence"]
        lines.append(
            f"| {s['policy']} {s['description']} | {fmt(ci95(c['final_return']))} | "
            f"{fmt(c['steps'], 4)} | {fmt(c['wall_s'])} | {s['train_wall_s']:.1f} |"
        )
    lines += [""] + [
        f'- **Claim "{c["claim"]}":** {claims_lib.describe(c)}' for c in summary.get("training_claims", [])
    ]
    sp = summary.get("speedup") or {}
    if sp and np.isfinite(sp["steps_ratio_co_opt_over_fixed"]):
        r = sp["steps_ratio_co_opt_over_fixed"]
        lines += [
            "",
            f"Co-optimization (1) needed {r:.2f}× the env steps of (2) to reach 90% "
            f"({(1 - r) * 100:+.0f}% {'faster' if r < 1 else 'slower'}; wall-clock ratio "
            f"{sp['wall_ratio_co_opt_over_fixed']:.2f}). The Unity report found (1) ~20% faster "
            "(25 vs 34 min).",
        ]
    lines += [
        "",
        "Files: `generalization.png` (metrics over " + param + ", training range shaded), "
        "`training_curves.png`, `results.json` (all numbers, per seed); run directories "
        + ", ".join(f"`{k}/`" for k in summary["settings"])
        + " (reload with `ppo_mjx.load_policy(dir, index=seed)`).",
    ]
    return "\n".join(lines) + "\n"


# -------------------------------------------------------------------- plots
def plot_generalization(
    values: Sequence[float],
    curves: dict[str, dict[str, list[dict]]],
    metrics: Sequence[tuple],
    path: str,
    train_range: tuple[float, float] | None = None,
    fixed_value: float | None = None,
    xlabel: str = "",
    title: str = "",
):
    """One panel per metric: for each label, mean ± 95% CI (dicts from `ci95`) over `values`;
    the training range is shaded and the fixed training value marked, so extrapolation shows.

    curves: {label: {metric: [ci95 dict per value]}}; metrics: [(key, axis label, ...)].
    Saves to `path` and returns the matplotlib Figure (pyplot untouched: shows in notebooks)."""
    from matplotlib.figure import Figure  # no pyplot state: notebooks keep their backend

    x = np.asarray(values, float)
    fig = Figure(figsize=(5.5 * len(metrics), 4))
    axes = fig.subplots(1, len(metrics), squeeze=False)
    for ax, (metric, label, *_) in zip(axes[0], metrics):
        if train_range is not None:
            ax.axvspan(*train_range, color="0.85", alpha=0.6, label="training range (random)")
        if fixed_value is not None:
            ax.axvline(fixed_value, color="0.4", ls=":", lw=1, label="fixed-mass training value")
        for name, by_metric in curves.items():
            mean = np.array([c["mean"] for c in by_metric[metric]], float)
            ci = np.array([c["ci"] for c in by_metric[metric]], float)
            ax.plot(x, mean, marker="o", ms=3, label=name)
            ax.fill_between(x, mean - np.nan_to_num(ci), mean + np.nan_to_num(ci), alpha=0.2)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path, dpi=110)
    return fig


def plot_training_curves(
    results: dict[str, runner.Result],
    metrics: Sequence[str],
    path: str,
    marks: dict[str, float] | None = None,
    title: str = "",
):
    """Panels of `metrics` vs env steps, mean ± std over seeds, one line per labelled Result;
    `marks` draws a dashed vertical line per label (e.g. steps to 90% of final return).
    Saves to `path` and returns the matplotlib Figure."""
    from matplotlib.figure import Figure  # no pyplot state: notebooks keep their backend

    fig = Figure(figsize=(5.5 * len(metrics), 4))
    axes = fig.subplots(1, len(metrics), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for i, (name, res) in enumerate(results.items()):
            if metric not in res.metrics:
                continue
            steps = res.metrics["env_steps"][0, 0]
            vals = res.metrics[metric][0]
            mean, std = logs.nanmean(vals, 0), logs.nanstd(vals, 0)
            (line,) = ax.plot(steps, mean, label=name)
            ax.fill_between(steps, mean - std, mean + std, alpha=0.2, color=line.get_color())
            if marks and name in marks and np.isfinite(marks[name]) and metric == "episode_return":
                ax.axvline(marks[name], color=line.get_color(), ls="--", lw=1)
        ax.set_xlabel("env steps")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    if title:
        fig.suptitle(title + " — dashed: 90% of own final return", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path, dpi=110)
    return fig


# ---------------------------------------------------------------------- CLI
def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.co_optimization", description=__doc__.split("\n\n")[0])
    parser.add_argument("env", choices=sorted(SPECS))
    cli.add_study_args(
        parser,
        "runs/co_optimization-ENV",
        f"{GPU_SEEDS}; tiny {TINY_SEEDS}",
        "pendulum_gpu / biped_gpu with the study's sizing",
    )
    parser.add_argument("--values", default=None, help="comma-separated masses for the generalization curve")
    parser.add_argument("--no-extra", action="store_true", help="skip the extra setting (5)")
    parser.add_argument("--resume", action="store_true", help="continue the stopped study in --out (same arguments)")
    args = cli.parse_args(parser, argv)
    tiny = is_tiny(True if args.tiny else None)
    cfg_over, env_opts = cli.config_overrides(args, args.env)
    config = default_config(args.env, tiny, args.preset, **cfg_over)
    seeds = (TINY_SEEDS if tiny else GPU_SEEDS) if args.seeds is None else args.seeds
    cli.require("--seeds", seeds, seeds >= 2, "an integer >= 2 (the claims compare seeds)")
    values = cli.number_list("--values", args.values, low=0.0) if args.values is not None else None
    if args.eval_envs is not None:
        cli.require("--eval-envs", args.eval_envs, args.eval_envs >= 1, "an integer >= 1")
    out = args.out or os.path.join("runs", f"co_optimization-{args.env}")
    if args.resume and not os.path.isdir(out):
        raise ValueError(f"--resume: {out!r} holds no study to continue; drop --resume to start one")
    for key in SETTINGS:
        setting_options(args.env, key, env_opts)
    run_study(
        args.env,
        out,
        [args.seed + i for i in range(seeds)],
        config,
        tiny,
        env_opts,
        values,
        args.eval_envs,
        extra=not args.no_extra,
        progress=not args.no_progress,
        max_parallel=args.max_parallel,
        resume=args.resume,
    )
    print(open(os.path.join(out, "table.md")).read())
    print(
        f"[co-opt] wrote {out}: table.md, generalization.png, training_curves.png, results.json, "
        + ", ".join(f"{k}/" for k in SETTINGS if not (args.no_extra and k == "random_blind"))
    )


if __name__ == "__main__":
    cli.command(main)
