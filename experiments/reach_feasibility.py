"""`python -m experiments.reach_feasibility`: can the Panda reach franka_reach's targets at all,
and where does a trained policy miss them?

Samples targets exactly as the task does (`FrankaReach.sample_target`) and solves IK for each
within the joint limits (`envs.franka.solve_ik`, from the default pose and then from random
restarts). It reports the fraction within the success tolerance (2 cm and 0.1 rad): the
ceiling on the success any policy can reach, which tells a learning failure from an
unreachable task. `--policy RUN_DIR` instead bins a trained policy's end-of-episode errors by
the target's yaw (`success_by_yaw`; the acceptance report of reach includes it): a policy
must switch IK branches somewhere in the yaw range, since joint 7 spans only 5.8 of the
2 pi rad, and that is where it fails. It also solves IK from where each missed episode
stopped (`fixable_in_place`), which tells a correction the policy did not make from a turn
through a joint stop that no correction fixes.
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

import envs
from envs import franka
from ppo_mjx import cli


def _succeeds(pos_err: float, orient_err: float) -> bool:
    """franka_reach's success test (`franka.REACH_SUCCESS`) on one pair of IK errors."""
    return pos_err < franka.REACH_SUCCESS[0] and orient_err < franka.REACH_SUCCESS[1]


def reachable_fraction(num_targets: int, restarts: int = 5, seed: int = 0) -> tuple[float, list[dict]]:
    """(fraction of sampled targets IK puts within 2 cm / 0.1 rad, the targets it did not)."""
    env = envs.make("franka_reach")
    m = env.mj_model
    q_home = np.asarray(m.key("home").qpos)
    rng = np.random.default_rng(seed)
    misses = []
    for key in jax.random.split(jax.random.PRNGKey(seed), num_targets):
        pos, quat = (np.asarray(x, np.float64) for x in env.sample_target(key))
        best = (np.inf, np.inf)
        for attempt in range(1 + restarts):
            q = q_home.copy()
            if attempt:
                q[: franka.ARM_DOF] = rng.uniform(m.jnt_range[: franka.ARM_DOF, 0], m.jnt_range[: franka.ARM_DOF, 1])
            _, pos_err, orient_err = franka.solve_ik(m, q, pos, quat, iterations=400)
            best = min(best, (pos_err, orient_err), key=lambda e: max(np.divide(e, franka.REACH_SUCCESS)))
            if _succeeds(pos_err, orient_err):
                break
        if not _succeeds(*best):
            misses.append({"pos": pos.tolist(), "quat": quat.tolist(), "pos_error": best[0], "orient_error": best[1]})
    return 1.0 - len(misses) / num_targets, misses


# yaws (rad) of the flip scan; outside them one end of the default pose's branch reaches every target
FLIP_SCAN_YAWS = np.round(np.arange(-0.6, 1.81, 0.1), 2)


def branch_reach(m, pos: np.ndarray, yaws: np.ndarray, tolerance: tuple[float, float] = (0.01, 0.05)) -> np.ndarray:
    """Which targets at TCP position `pos` [3] and yaws `yaws` [Y] (ascending, within [-pi, pi])
    the two ends of the default pose's IK branch reach on franka_reach's MjModel `m`: [2, Y]
    booleans. Row 0 continues the branch up from yaws[0], row 1 down from yaws[-1] (IK from
    the default pose, then each solution seeds the next yaw). The default hand yaw is -3.08,
    so the two ends meet at the other side of the circle, where joint 7 (5.8 rad) runs out."""
    quats = np.asarray(jax.vmap(lambda y: franka.quat_from_euler_xyz(0.0, np.pi, y))(jnp.asarray(yaws)), np.float64)
    reached = np.zeros((2, len(yaws)), bool)
    for row, order in enumerate((range(len(yaws)), range(len(yaws) - 1, -1, -1))):
        q = np.asarray(m.key("home").qpos).copy()
        for n, i in enumerate(order):
            q[: franka.ARM_DOF], pos_err, orient_err = franka.solve_ik(
                m, q, pos, quats[i], iterations=600 if n == 0 else 200
            )
            reached[row, i] = pos_err < tolerance[0] and orient_err < tolerance[1]
    return reached


def flip_coverage(reached: np.ndarray, yaws: np.ndarray, flip_yaw: float) -> float:
    """Fraction of the targets of `branch_reach` results [..., 2, Y] a policy can reach on one
    continuous branch whose input jumps at `flip_yaw`: the upward end below it, the downward
    end from it on."""
    return float(np.where(yaws >= flip_yaw, reached[..., 1, :], reached[..., 0, :]).mean())


def target_yaw(quat: np.ndarray) -> np.ndarray:
    """Yaw [...] of wxyz quaternions [..., 4] of the form Rz(yaw) Ry(pi): the x axis they
    rotate is (-cos yaw, -sin yaw, 0)."""
    return np.arctan2(*franka.target_yaw_sin_cos(np.asarray(quat, np.float64)))


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if x.size else float("nan")


def fixable_in_place(m, qpos: np.ndarray, pos: np.ndarray, quat: np.ndarray, iterations: int = 400) -> np.ndarray:
    """Whether IK started where each episode stopped (`qpos` [N, nq]) puts the TCP within
    2 cm / 0.1 rad of its target (`pos` [N, 3], wxyz `quat` [N, 4]): [N] booleans. Local
    IK cannot turn a joint through its stop, so a miss it fixes needed only a continuous
    correction of the pose the policy chose, and one it cannot fix needed another branch."""
    return np.array([_succeeds(*franka.solve_ik(m, q, p, r, iterations)[1:]) for q, p, r in zip(qpos, pos, quat)], bool)


def success_by_yaw(policy, num_envs: int = 512, bins: int = 8, seed: int = 0, fix_misses: bool = False) -> list[dict]:
    """A reach policy (`ppo_mjx.load_policy`), deterministic, on `num_envs` episodes: its
    errors at the last step, binned by the yaw of the target then held. One row per bin:
    {yaw_low, yaw_high, episodes, success, pos_error_median (m), orient_error_median (rad),
    joint7_hits_median, joint7_misses_median (rad: joint 7 at the last step, median over the
    bin's successes and misses; misses at one stop (+-2.90) and hits near the other mean the
    wrist turned the short way into the wrong stop)}. With `fix_misses` (host-side IK, about
    0.1 s per miss), rows also give misses_fixed_in_place: the fraction of the bin's misses
    that `fixable_in_place` fixes (NaN without misses)."""
    if not isinstance(policy.env, franka.FrankaReach):
        raise ValueError(f"success_by_yaw needs a franka_reach policy, got {type(policy.env).__name__}")
    batched = envs.wrap(policy.env, num_envs)

    @jax.jit
    def last_state(key):  # one full episode minus its final step, so the wrapper does not reset
        step = lambda s, _: (batched.step(s, policy.act(s.obs)), None)
        return jax.lax.scan(step, batched.reset(key), None, length=policy.env.episode_length - 1)[0]

    state = jax.device_get(last_state(jax.random.PRNGKey(seed)))
    yaw = target_yaw(state.info["target_quat"])
    pos, orient = np.asarray(state.metrics["pos_error"]), np.asarray(state.metrics["orient_error"])
    ok = np.asarray(state.metrics["success"]) > 0.5  # the task's own 2 cm / 0.1 rad test
    qpos = np.asarray(state.pipeline_state.qpos, np.float64)
    q7 = qpos[:, franka.ARM_DOF - 1]
    edges = np.linspace(-np.pi, np.pi, bins + 1)
    which = np.clip(np.digitize(yaw, edges) - 1, 0, bins - 1)
    rows = []
    for b in range(bins):
        k = which == b
        rows.append(
            {
                "yaw_low": float(edges[b]),
                "yaw_high": float(edges[b + 1]),
                "episodes": int(k.sum()),
                "success": float(ok[k].mean()) if k.any() else float("nan"),
                "pos_error_median": _median(pos[k]),
                "orient_error_median": _median(orient[k]),
                "joint7_hits_median": _median(q7[k & ok]),
                "joint7_misses_median": _median(q7[k & ~ok]),
            }
        )
    if fix_misses:
        missed = np.flatnonzero(~ok)
        fixed = fixable_in_place(
            policy.env.mj_model,
            qpos[missed],
            np.asarray(state.info["target_pos"], np.float64)[missed],
            np.asarray(state.info["target_quat"], np.float64)[missed],
        )
        for b, row in enumerate(rows):
            in_bin = which[missed] == b
            row["misses_fixed_in_place"] = float(fixed[in_bin].mean()) if in_bin.any() else float("nan")
    return rows


def _signed(x: float) -> str:
    return "-" if np.isnan(x) else f"{x:+.2f}"


def yaw_table(rows: list[dict]) -> str:
    """Markdown table of `success_by_yaw` rows (with their misses_fixed_in_place column if any)."""
    fixes = "misses_fixed_in_place" in rows[0]
    head = [
        "target yaw (rad)",
        "episodes",
        "success",
        "median pos error (cm)",
        "median orient error (rad)",
        "joint 7 at the end, median of hits / misses (rad)",
    ] + (["misses IK fixes from their last pose"] if fixes else [])
    body = [
        [
            f"[{r['yaw_low']:+.2f}, {r['yaw_high']:+.2f})",
            str(r["episodes"]),
            f"{r['success']:.2f}",
            f"{100 * r['pos_error_median']:.2f}",
            f"{r['orient_error_median']:.3f}",
            f"{_signed(r['joint7_hits_median'])} / {_signed(r['joint7_misses_median'])}",
        ]
        + (["-" if np.isnan(r["misses_fixed_in_place"]) else f"{r['misses_fixed_in_place']:.2f}"] if fixes else [])
        for r in rows
    ]
    lines = ["| " + " | ".join(cells) + " |" for cells in [head, *body]]
    return "\n".join([lines[0], "|" + "---|" * len(head), *lines[1:]])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.reach_feasibility", description=__doc__.split("\n\n")[0])
    p.add_argument("--targets", type=int, default=300)
    p.add_argument("--restarts", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="write the result as JSON here")
    p.add_argument("--policy", default=None, metavar="RUN_DIR", help="bin this trained policy's success by target yaw")
    p.add_argument("--episodes", type=int, default=512, help="with --policy: episodes to evaluate")
    p.add_argument(
        "--flip-scan",
        action="store_true",
        help="where the IK branch of the default pose can switch: coverage by target_quat_flip_yaw",
    )
    args = cli.parse_args(p, argv)
    if args.flip_scan:
        yaws, env = FLIP_SCAN_YAWS, envs.make("franka_reach")
        positions = [
            np.asarray(env.sample_target(k)[0], np.float64)
            for k in jax.random.split(jax.random.PRNGKey(args.seed), args.targets)
        ]
        reached = np.stack([branch_reach(env.mj_model, pos, yaws) for pos in positions])
        rows = [{"flip_yaw": float(f), "coverage": flip_coverage(reached, yaws, f)} for f in yaws]
        print("| target_quat_flip_yaw (rad) | targets in [-0.6, 1.8] rad of yaw one branch reaches |\n|---|---|")
        print("\n".join(f"| {r['flip_yaw']:+.1f} | {r['coverage']:.3f} |" for r in rows))
        if args.out:
            with open(args.out, "w") as f:
                json.dump({"positions": args.targets, "yaws": yaws.tolist(), "rows": rows}, f, indent=1)
        return
    if args.policy:
        from ppo_mjx import evaluate

        rows = success_by_yaw(evaluate.load_policy(args.policy), args.episodes, seed=args.seed, fix_misses=True)
        print(yaw_table(rows))
        if args.out:
            with open(args.out, "w") as f:
                json.dump(rows, f, indent=1)
        return
    fraction, misses = reachable_fraction(args.targets, args.restarts, args.seed)
    print(f"reachable within 2 cm / 0.1 rad: {fraction:.3f} of {args.targets} targets")
    for miss in misses:
        print(
            f"  missed: pos {np.round(miss['pos'], 3)}, quat {np.round(miss['quat'], 3)}, "
            f"errors {miss['pos_error']:.4f} m / {miss['orient_error']:.3f} rad"
        )
    if args.out:
        with open(args.out, "w") as f:
            json.dump(
                {"targets": args.targets, "restarts": args.restarts, "fraction": fraction, "misses": misses},
                f,
                indent=1,
            )


if __name__ == "__main__":
    cli.command(main)
