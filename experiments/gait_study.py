"""`python -m experiments.gait_study --out DIR`: the biped's gait reward (preset biped_gait)
against the report's reward, in one program (issue 44).

Two arms, each a reward table of the same biped and the same PPO settings (biped_gait's,
which are biped_gpu's), trained as one vmapped grid over `--seeds` seeds:
  report  forward_velocity 1, alive 1, ctrl_cost -1e-3, every gait term 0 (the biped's default);
  gait    BIPED_GAIT_WEIGHTS (ppo_mjx/presets.py): the walk terms on, forward_velocity off.
Every (arm, seed) policy is then evaluated, deterministic, on the same `--eval-envs` first
episodes with fall detection on, and the gait metrics of envs/biped.py are reported per arm with
95% CIs over seeds. The claims (registered in experiments/claims_registry.py, family "gait
study", before any data) are tested as one Holm family:
  the gait reward halves the time in flight: flight(gait) < 0.5 x flight(report), paired by seed;
  ... at >= 70% of the distance: distance(gait) > 0.7 x distance(report), paired by seed.
`render DIR --video PATH --frames PNG` draws both gaits side by side (seed 0) on this machine.

Writes DIR/run/ (the sweep), DIR/results.json (per-seed metrics), DIR/claims.json (the tested
claims with their inputs) and DIR/gait.md (the table and the verdicts).
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

import envs
from envs.biped import GAIT_METRICS
from experiments import claims, stats, sweep
from ppo_mjx import cli, presets, provenance

STUDY = "gait study biped"
PRESET = "biped_gait"
TERMS = tuple(presets.BIPED_GAIT_WEIGHTS)
METRICS = ("distance", *GAIT_METRICS, "fell")  # what the table reports, per arm
ARMS = ("report", "gait")
# (metric, the way the gait arm should go, the fraction of the report arm it is held against, the claim)
CLAIMS = (
    ("flight", "lower", 0.5, "the gait reward halves the time in flight"),
    ("distance", "higher", 0.7, "the gait reward keeps >= 70% of the report reward's distance"),
)


def report_weights() -> dict[str, float]:
    """The report's reward table over TERMS: the biped's defaults (gait terms 0)."""
    return {t: float(envs.get_class("biped").REWARD_WEIGHTS[t]) for t in TERMS}


def grid() -> dict[str, list]:
    """{reward_weights.TERM: [report, gait]}: two points whose weights move together."""
    report, gait = report_weights(), presets.BIPED_GAIT_WEIGHTS
    return {f"reward_weights.{t}": [report[t], float(gait[t])] for t in TERMS}


def train(out: str, seeds: int, overrides: dict, env_options: dict, max_seconds=None, resume=False) -> bool:
    """The two arms x `seeds` in one program into out/run; False when the time budget stopped it."""
    preset = presets.get(PRESET)
    base = preset.build_config(**overrides).validate()
    options = {**preset.env_options, **env_options}
    return (
        sweep.sweep(
            "biped",
            base,
            grid(),
            list(range(seeds)),
            os.path.join(out, "run"),
            options,
            name="gait reward vs the report's on biped",
            max_seconds=max_seconds,
            resume=resume,
        )
        is not None
    )


def analyse(out: str, eval_envs: int) -> dict:
    """Evaluate every (arm, seed), test the claims, write results.json, claims.json and gait.md."""
    from ppo_mjx import evaluate

    rows = evaluate.evaluate_points(os.path.join(out, "run"), eval_envs, env_overrides={"fall_detection": True})
    per_seed = {arm: {m: rows[i][f"{m}_per_seed"] for m in METRICS} for i, arm in enumerate(ARMS)}
    records = []
    for metric, better, fraction, claim in CLAIMS:
        record = claims.tested(
            "arms", a=per_seed["gait"][metric], b=[fraction * v for v in per_seed["report"][metric]], better=better
        )
        records.append({**record, "study": STUDY, "claim": claim, "unit": metric})
    decided = claims.decide(records)
    made = provenance.collect()
    claims.save(os.path.join(out, "claims.json"), decided, {STUDY: {"dir": out, "provenance": made}})
    results = {"study": STUDY, "eval_envs": eval_envs, "arms": list(ARMS), "per_seed": per_seed, "provenance": made}
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(results, f, indent=1)
    with open(os.path.join(out, "gait.md"), "w") as f:
        f.write(markdown(per_seed, decided, made))
    return results


def markdown(per_seed: dict, decided: list[dict], made: dict) -> str:
    """The two gaits' metrics (mean ± 95% CI over seeds) and the claims' verdicts."""
    n = len(per_seed["report"]["distance"])
    lines = [
        f"Gait study, biped ({provenance.line(made)}): {n} seeds per arm, every policy deterministic on the "
        "same first episodes, fall detection on; mean ± 95% CI half-width over seeds.",
        "",
        "| metric | report reward | gait reward (biped_gait) |",
        "|---|---|---|",
    ]
    for m in METRICS:
        cells = []
        for arm in ARMS:
            s = stats.ci95(per_seed[arm][m])
            cells.append(f"{claims.num(s['mean'])} ± {claims.num(s['ci'])}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += ["", "Claims (registered before the data; one Holm family):", ""]
    lines += [f"- {r['claim']}: {claims.describe(r)}" for r in decided]
    return "\n".join(lines) + "\n"


def render(out: str, video: str | None, frames_png: str | None, steps: int | None = None, seed: int = 0) -> None:
    """Both arms' seed-`seed` policies from one reset, drawn side by side (report left)."""
    import jax

    from ppo_mjx import evaluate

    run_dir = os.path.join(out, "run")
    drawn = []
    for point in range(len(ARMS)):
        policy = evaluate.load_policy(run_dir, index=(point, seed))
        length = steps or int(policy.env.episode_length)
        act = lambda obs, key, policy=policy: policy.act(obs)
        _, _, traj = jax.jit(evaluate.run_episodes, static_argnums=(0, 1, 3, 4, 5))(
            policy.env, act, jax.random.PRNGKey(0), length, 1, True
        )
        drawn.append((policy.env.render(traj), 1.0 / policy.env.dt))
    frames = np.concatenate([drawn[0][0], drawn[1][0]], axis=2)  # [T, H, 2W, 3]
    if video:
        os.makedirs(os.path.dirname(os.path.abspath(video)), exist_ok=True)
        evaluate.write_video(video, frames, fps=drawn[0][1])
    if frames_png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        picks = np.linspace(0, frames.shape[0] - 1, 6).astype(int)
        fig, axes = plt.subplots(len(ARMS), len(picks), figsize=(2.4 * len(picks), 2.0 * len(ARMS)))
        width = frames.shape[2] // 2
        for row, arm in enumerate(ARMS):
            for col, t in enumerate(picks):
                ax = axes[row, col]
                ax.imshow(frames[t, :, row * width : (row + 1) * width])
                ax.set_xticks([]), ax.set_yticks([])
                if row == 0:
                    ax.set_title(f"t = {t * (1.0 / drawn[0][1]):.1f} s", fontsize=9)
                if col == 0:
                    ax.set_ylabel(f"{arm} reward", fontsize=9)
        fig.tight_layout()
        os.makedirs(os.path.dirname(os.path.abspath(frames_png)), exist_ok=True)
        fig.savefig(frames_png, dpi=110)
        plt.close(fig)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.gait_study", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "command",
        nargs="?",
        default="run",
        choices=("run", "analyse", "render"),
        help="run: train and analyse; analyse: evaluate a trained --out again; render: draw both gaits",
    )
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--eval-envs", type=int, default=64, help="first episodes per (arm, seed)")
    p.add_argument("--num-envs", type=int, default=None)
    p.add_argument("--total-steps", type=int, default=None)
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="config field or env option of both arms"
    )
    p.add_argument("--video", default=None, help="render: the side-by-side MP4")
    p.add_argument("--frames", default=None, help="render: a PNG of six frames per gait")
    p.add_argument("--steps", type=int, default=None, help="render: control steps (default: one episode)")
    cli.add_time_budget(p)
    args = cli.parse_args(p, argv)
    cli.require("--seeds", args.seeds, args.seeds >= 2, "an integer >= 2 (the claims pair arms by seed)")
    cli.require("--eval-envs", args.eval_envs, args.eval_envs >= 1, "an integer >= 1")
    if args.command != "run":
        if not os.path.exists(os.path.join(args.out, "run")):
            raise ValueError(f"--out {args.out!r} holds no gait study (no run/); train it with `run` first")
        if args.command == "render":
            if not (args.video or args.frames):
                raise ValueError("render: give --video PATH and/or --frames PNG")
            render(args.out, args.video, args.frames, args.steps)
        else:
            analyse(args.out, args.eval_envs)
            print(open(os.path.join(args.out, "gait.md")).read())
        return
    overrides, env_options = cli.config_overrides(args, "biped")
    presets.get(PRESET).build_config(**overrides).validate()  # refused before anything is written
    if not train(args.out, args.seeds, overrides, env_options, cli.time_budget(args), args.resume):
        print("[gait_study] stopped by the time budget; continue with the same command and --resume")
        return
    analyse(args.out, args.eval_envs)
    print(open(os.path.join(args.out, "gait.md")).read())


if __name__ == "__main__":
    cli.command(main)
