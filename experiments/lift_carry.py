"""`python -m experiments.lift_carry RUN [--pregrasp-fraction F] [--envs N] [--sampled]`: does a
lift policy carry the cube? One episode per env from reset, with the mean action (or, with
`--sampled`, actions sampled as in training): the cube–target distance at the start, its
minimum and at the episode's end; where the misses sit (the end's cube-minus-target offset, its
mean and spread per axis); success at the end, ever, and over the last second; how often the
cube is held and lifted; the cube's lowest height; how many episodes end early (a drop or, with
drop_termination, the workspace); how large the arm actions are and how often the gripper
command flips."""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

import envs
from ppo_mjx import cli
from ppo_mjx.evaluate import load_policy


def carry_stats(
    run_dir: str, pregrasp_fraction: float, num_envs: int = 128, seed: int = 7, sampled: bool = False
) -> dict:
    """The module's statistics over `num_envs` first episodes (means unless named otherwise);
    `sampled`: actions drawn from the policy's distribution, not its mean."""
    policy = load_policy(run_dir)
    env = envs.make("franka_lift", **{**policy.env.options(), "pregrasp_fraction": pregrasp_fraction})
    batched, T = envs.wrap(env, num_envs), env.episode_length
    cube = slice(env._cube_qpos, env._cube_qpos + 3)

    @jax.jit
    def roll(key):
        k_reset, k_act = jax.random.split(key)
        s0 = batched.reset(k_reset)

        def step(carry, k):
            s, alive = carry
            offset = s.pipeline_state.qpos[:, cube] - s.info["target_pos"]  # at the step's start
            action = policy.act(s.obs, k) if sampled else policy.act(s.obs)
            s = batched.step(s, action)
            m = s.info["episode"]
            return (s, alive * (1 - s.done)), (
                m["cube_target_dist"],
                m["held"],
                m["lifted"],
                s.pipeline_state.qpos[:, cube][:, 2],
                alive,
                s.done,
                offset,
                action,
            )

        start = jnp.linalg.norm(s0.pipeline_state.qpos[:, cube] - s0.info["target_pos"], axis=-1)
        return start, jax.lax.scan(step, (s0, jnp.ones(num_envs)), jax.random.split(k_act, T))[1]

    start, (dist, held, lifted, z, alive, done, offset, action) = jax.device_get(roll(jax.random.PRNGKey(seed)))
    ended = done.any(0)
    last = np.where(ended, np.argmax(done > 0, 0), T - 1)  # each env's first episode's last step
    envs_ = np.arange(num_envs)
    end, first = dist[last, envs_], alive > 0  # the steps of each env's first episode
    miss = offset[last, envs_]  # [N, 3]: cube minus target at the start of the last step
    near = dist < env.success_distance
    last_second = first & (np.arange(T)[:, None] > last[None] - int(round(1.0 / env.dt)))
    arm, grip = action[..., :7], action[..., 7] >= 0  # [T, N, 7], [T, N]
    flips = ((grip[1:] != grip[:-1]) & first[1:]).sum(0)
    return {
        "sampled": sampled,
        "success_end": float((end < env.success_distance).mean()),
        "success_ever": float((near & first).any(0).mean()),
        "success_last_second": float((near * last_second).sum() / last_second.sum()),
        "miss_mean": [float(v) for v in miss.mean(0)],
        "miss_sd": [float(v) for v in miss.std(0)],
        "arm_action_abs": float(np.abs(arm)[first].mean()),
        "arm_action_beyond_1": float((np.abs(arm) > 1)[first].mean()),
        "gripper_flips": float(flips.mean()),
        "envs": num_envs,
        "ended_early": int((last < T - 1).sum()),  # the time limit ends an episode at step T - 1
        "length": float(np.mean(last + 1)),
        "of": T,
        "start": float(start.mean()),
        "minimum": float(np.where(first, dist, np.inf).min(0).mean()),
        "end": float(end.mean()),
        "end_nearer": int((end < start).sum()),
        "held": float((held * first).sum() / first.sum()),
        "lifted": float((lifted * first).sum() / first.sum()),
        "lowest_z_mean": float(np.where(first, z, np.inf).min(0).mean()),
        "lowest_z": float(np.where(first, z, np.inf).min()),
        "rest_z": env.cube_rest_z,
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.lift_carry", description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir")
    p.add_argument("--pregrasp-fraction", type=float, default=1.0)
    p.add_argument("--envs", type=int, default=128)
    p.add_argument("--sampled", action="store_true", help="sample actions as in training, not the mean")
    args = cli.parse_args(p, argv)
    cli.require("--pregrasp-fraction", args.pregrasp_fraction, 0 <= args.pregrasp_fraction <= 1, "a fraction in [0, 1]")
    cli.require("--envs", args.envs, args.envs >= 1, "an integer >= 1")
    r = carry_stats(args.run_dir, args.pregrasp_fraction, args.envs, sampled=args.sampled)
    xyz = lambda v: "(" + ", ".join(f"{x * 100:+.1f}" for x in v) + ") cm"
    print(
        f"{'sampled' if r['sampled'] else 'mean'} actions: success at the end {r['success_end']:.0%}, ever "
        f"{r['success_ever']:.0%}, over the last second {r['success_last_second']:.0%}; cube minus target at the end: "
        f"mean {xyz(r['miss_mean'])}, sd {xyz(r['miss_sd'])} (x, y, z); mean |arm action| {r['arm_action_abs']:.2f} "
        f"({r['arm_action_beyond_1']:.0%} beyond 1); gripper command flips {r['gripper_flips']:.1f} times an episode"
    )
    print(
        f"{r['ended_early']} of {r['envs']} episodes ended early (mean length {r['length']:.0f} of {r['of']}); "
        f"cube-target start / minimum / end {r['start']:.3f} / {r['minimum']:.3f} / {r['end']:.3f} m, end nearer than "
        f"start in {r['end_nearer']}; held {r['held']:.0%} and lifted {r['lifted']:.0%} of steps; lowest cube centre "
        f"{r['lowest_z_mean']:.3f} m (lowest {r['lowest_z']:.3f}; rests at {r['rest_z']:.3f})"
    )


if __name__ == "__main__":
    cli.command(main)
