"""`python -m experiments.unity_studies pendulum|biped`: report 2's hyperparameter claims,
each tested as the report states it (`experiments.claims`), every setting and seed of a study
trained as ONE vmapped program (`experiments.sweep`).

    python -m experiments.unity_studies pendulum --out runs/unity-pendulum          # GPU, 10 seeds
    python -m experiments.unity_studies biped --out runs/unity-biped                # GPU, 5 seeds
    python -m experiments.unity_studies pendulum --tiny --out /tmp/unity            # CPU smoke run

pendulum (section 4.2): "Blue clearly does better than orange" and "orange prefers exploring
  new actions to exploiting learned ones" (its entropy). The grid's two points are the presets
  pendulum_orange (lr 3e-4, beta 0.005, epsilon 0.2) and pendulum_blue (3e-5, 0.01, 0.1),
  which share every other field. Measured per seed: the final training return (mean of the
  last 10% of updates) and the policy's entropy, averaged over training.
biped (section 4.3): "Red curve performs the best" (trained without fall detection) and "with
  fall detection, tuning parameters already lose their effect". The report gives only red's
  values, so red (preset biped_red) is set against the departures to ML-Agents' defaults of
  the fields it tuned: learning rate 3e-4, beta 5e-3, epsilon 0.2, lambd 0.95, and all four
  together. Those six settings, each without and with fall detection, are the grid's 12
  points. Every policy is evaluated on the same env, the biped WITH fall detection
  (deterministic, the first episode of --eval-envs envs, the same initial states for all),
  by the distance walked before falling. "Red is best" compares red with each of the others
  without fall detection; "tuning loses its effect" compares, seed by seed, the spread (sd)
  of the six settings' distance without fall detection against with it.

Verdicts: agrees / disagrees / inconclusive from Holm-adjusted p over the study's claims.
Writes to --out: the sweep's outputs (summary.json, metrics.csv, learning_curve.png,
checkpoints/...), claims.json (each claim's test and the per-seed data behind it) and claims.md.
--tiny (or PPO_MJX_TINY=1): 2 seeds, 16 envs, 4 updates, 4 evaluation envs, 1 s biped episodes.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from experiments import claims as claims_lib
from experiments import sweep
from experiments.common import is_tiny, jsonable, tiny_config
from ppo_mjx import cli, evaluate, presets, provenance

ML_AGENTS_DEFAULTS = {"learning_rate": 3e-4, "entropy_coef": 5e-3, "clip_ratio": 0.2, "gae_lambda": 0.95}
TUNED = ("learning_rate", "entropy_coef", "clip_ratio", "gae_lambda")
BIPED_SETTINGS = {
    "red": {f: presets.get("biped_red").config[f] for f in TUNED},
    "lr 3e-4": {"learning_rate": 3e-4},
    "beta 5e-3": {"entropy_coef": 5e-3},
    "epsilon 0.2": {"clip_ratio": 0.2},
    "lambd 0.95": {"gae_lambda": 0.95},
    "ML-Agents defaults": ML_AGENTS_DEFAULTS,
}
PENDULUM_SETTINGS = {"orange": "pendulum_orange", "blue": "pendulum_blue"}
STUDIES = {
    "pendulum": dict(preset="pendulum_orange", seeds=10, eval_envs=None),
    "biped": dict(preset="biped_red", seeds=5, eval_envs=64),
}
TINY = dict(seeds=2, eval_envs=4, biped_env_options={"episode_seconds": 1.0})


def settings(study: str) -> tuple[list[str], dict[str, list]]:
    """(the name of each grid point, the grid {field: [value per point]}) of a study; the base
    preset gives every field the grid does not set."""
    if study == "pendulum":
        names = list(PENDULUM_SETTINGS)
        rows = [
            {f: presets.get(PENDULUM_SETTINGS[n]).config[f] for f in ("learning_rate", "entropy_coef", "clip_ratio")}
            for n in names
        ]
        return names, {f: [r[f] for r in rows] for f in rows[0]}
    names, grid = [], {f: [] for f in TUNED + ("fall_detection",)}
    for detect in (False, True):
        for name, change in BIPED_SETTINGS.items():
            names.append(f"{name}, fall detection {'on' if detect else 'off'}")
            for f in TUNED:
                grid[f].append(change.get(f, BIPED_SETTINGS["red"][f]))
            grid["fall_detection"].append(detect)
    return names, grid


def decide_claims(
    study: str, names: list[str], summary: dict, metrics: dict, evaluation: list[dict] | None
) -> list[dict]:
    """The study's claims, each with its test (`experiments.claims`) and the per-seed data
    behind it, decided together (Holm)."""
    final = {n: summary["points"][i]["final_return_per_seed"] for i, n in enumerate(names)}
    if study == "pendulum":
        entropy = {n: np.nanmean(metrics["entropy"][i], -1).tolist() for i, n in enumerate(names)}
        tested = [
            {
                **claims_lib.tested("arms", a=final["blue"], b=final["orange"], better="higher"),
                "unit": "final return",
                "claim": "blue clearly does better than orange",
            },
            {
                **claims_lib.tested("arms", a=entropy["orange"], b=entropy["blue"], better="higher"),
                "unit": "nats (mean over training)",
                "claim": "orange prefers exploring to exploiting (its policy entropy is higher)",
            },
        ]
    else:
        distance = {n: evaluation[i]["distance_per_seed"] for i, n in enumerate(names)}
        off = [n for n in names if n.endswith("off")]
        on = [n for n in names if n.endswith("on")]
        red = off[0]
        tested = [
            {
                **claims_lib.tested(
                    "best", arm=distance[red], alternatives={n.split(",")[0]: distance[n] for n in off[1:]}
                ),
                "unit": "m walked",
                "claim": "red performs the best (without fall detection)",
            },
            {
                **claims_lib.tested("spread", values_a=[distance[n] for n in off], values_b=[distance[n] for n in on]),
                "unit": "m (sd of the six settings' distance)",
                "claim": "with fall detection, tuning loses its effect (the six settings differ less)",
            },
        ]
    return [{**c, **d} for c, d in zip(tested, claims_lib.decide(tested))]


def markdown(
    study: str, names: list[str], grid: dict, seeds: list[int], claims: list[dict], config, env_options: dict
) -> str:
    lines = [
        f"# Report 2's {study} claims ({len(seeds)} seeds)",
        "",
        f"Base config: {config.num_envs} envs x {config.rollout_length} steps, "
        f"{config.num_updates * config.batch_size:,} env steps per seed; env options: "
        + (", ".join(f"{k}={v}" for k, v in sorted(env_options.items())) or "the env's defaults")
        + "; "
        "grid points: " + "; ".join(f"**{n}** ({sweep.point_label(grid, i, ', ')})" for i, n in enumerate(names)),
        "",
    ]
    for c in claims:
        lines.append(f'- **Claim "{c["claim"]}":** {claims_lib.describe(c)}')
        for name, r in c.get("comparisons", {}).items():
            lines.append(
                f"  - against {name}: effect {r['effect']:.3g} (95% CI {r['ci'][0]:.3g} to {r['ci'][1]:.3g}), "
                f"p = {r['p']:.3g}"
            )
    lines += ["", "Verdicts: Holm-adjusted p over this study's claims; per-seed data in claims.json.", ""]
    return "\n".join(lines)


def run_study(
    study: str,
    out: str | None = None,
    seeds: list[int] | None = None,
    config=None,
    tiny: bool | None = None,
    env_options: dict | None = None,
    eval_envs: int | None = None,
    progress: bool = True,
    max_parallel: int | None = None,
    preset: str | None = None,
) -> list[dict]:
    """Train the study's grid as one program, evaluate it (biped), test and decide its claims,
    write claims.json and claims.md into `out`; returns the decided claims."""
    if study not in STUDIES:
        raise ValueError(f"study must be one of {sorted(STUDIES)}, not {study!r}")
    spec, tiny = STUDIES[study], is_tiny(tiny)
    out = out or os.path.join("runs", f"unity-{study}")
    preset = presets.get(preset or spec["preset"])
    if preset.env != presets.get(spec["preset"]).env:
        raise ValueError(
            f"the {study} study needs a preset of env {presets.get(spec['preset']).env!r}, not one of {preset.env!r}"
        )
    config = (config or preset.build_config(**(tiny_config(4) if tiny else {}))).validate()
    seeds = seeds or list(range(TINY["seeds"] if tiny else spec["seeds"]))
    env_options = {
        **preset.env_options,
        **(TINY["biped_env_options"] if tiny and study == "biped" else {}),
        **(env_options or {}),
    }
    names, grid = settings(study)
    varied = sorted(set(grid) & set(env_options))
    if varied:
        raise ValueError(f"{varied} are what the study varies; do not pass them")
    trained = sweep.train_grid(
        preset.env,
        config,
        grid,
        seeds,
        out,
        env_options,
        f"report 2 {study}",
        max_parallel=max_parallel,
        progress=progress,
    )
    metrics, splits, static = trained
    summary = sweep.write_outputs(out, preset.env, grid, seeds, metrics, splits, f"report 2 {study}", static=static)
    evaluation = None
    if study == "biped":
        evaluation = evaluate.evaluate_points(
            out,
            int(eval_envs or (TINY["eval_envs"] if tiny else spec["eval_envs"])),
            env_overrides={"fall_detection": True},
        )
    decided = decide_claims(study, names, summary, metrics, evaluation)
    with open(os.path.join(out, "claims.json"), "w") as f:
        json.dump(
            jsonable(
                {
                    "study": study,
                    "names": names,
                    "grid": grid,
                    "seeds": seeds,
                    "config": config.to_dict(),
                    "env_options": env_options,
                    "claims": decided,
                    "provenance": provenance.collect(),
                }
            ),
            f,
            indent=1,
        )
    with open(os.path.join(out, "claims.md"), "w") as f:
        f.write(markdown(study, names, grid, seeds, decided, config, env_options))
    return decided


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.unity_studies", description=__doc__.split("\n\n")[0])
    parser.add_argument("study", choices=sorted(STUDIES))
    cli.add_study_args(parser, "runs/unity-STUDY", "pendulum 10, biped 5; tiny 2", "pendulum_orange / biped_red")
    args = cli.parse_args(parser, argv)
    tiny = is_tiny(True if args.tiny else None)
    spec = STUDIES[args.study]
    preset = presets.get(args.preset or spec["preset"])
    cfg_over, env_opts = cli.config_overrides(args, preset.env)
    varied = sorted(set(cfg_over) & set(settings(args.study)[1]))
    if varied:
        raise ValueError(f"--set {varied}: the {args.study} study varies them; allowed: any other field")
    config = preset.build_config(**{**(tiny_config(4) if tiny else {}), **cfg_over}).validate()
    seeds = [args.seed + i for i in range(args.seeds or (TINY["seeds"] if tiny else spec["seeds"]))]
    out = args.out or os.path.join("runs", f"unity-{args.study}")
    run_study(
        args.study,
        out,
        seeds,
        config,
        tiny,
        env_opts,
        args.eval_envs,
        progress=not args.no_progress,
        max_parallel=args.max_parallel,
        preset=args.preset,
    )
    print(open(os.path.join(out, "claims.md")).read())
    print(
        f"[unity] wrote {out}: claims.md, claims.json, summary.md, summary.json, metrics.csv, learning_curve.png, "
        "checkpoints/"
    )


if __name__ == "__main__":
    cli.command(main)
