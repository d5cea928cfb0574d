"""`python -m experiments.lift_carry RUN [--pregrasp-fraction F] [--envs N]`: does a lift policy
carry the cube? One deterministic episode per env from reset: the cube–target distance at the
start, its minimum and at the episode's end; how often the cube is held and lifted; the cube's
lowest height; how many episodes end early (a drop or, with drop_termination, the workspace)."""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

import envs
from ppo_mjx import cli
from ppo_mjx.evaluate import load_policy


def carry_stats(run_dir: str, pregrasp_fraction: float, num_envs: int = 128, seed: int = 7) -> dict:
    """The module's statistics over `num_envs` first episodes (means unless named otherwise)."""
    policy = load_policy(run_dir)
    env = envs.make("franka_lift", **{**policy.env.options(), "pregrasp_fraction": pregrasp_fraction})
    batched, T = envs.wrap(env, num_envs), env.episode_length
    cube = slice(env._cube_qpos, env._cube_qpos + 3)

    @jax.jit
    def roll(key):
        s0 = batched.reset(key)

        def step(carry, _):
            s, alive = carry
            s = batched.step(s, policy.act(s.obs))
            m = s.info["episode"]
            return (s, alive * (1 - s.done)), (
                m["cube_target_dist"],
                m["held"],
                m["lifted"],
                s.pipeline_state.qpos[:, cube][:, 2],
                alive,
                s.done,
            )

        start = jnp.linalg.norm(s0.pipeline_state.qpos[:, cube] - s0.info["target_pos"], axis=-1)
        return start, jax.lax.scan(step, (s0, jnp.ones(num_envs)), None, T)[1]

    start, (dist, held, lifted, z, alive, done) = jax.device_get(roll(jax.random.PRNGKey(seed)))
    ended = done.any(0)
    last = np.where(ended, np.argmax(done > 0, 0), T - 1)  # each env's first episode's last step
    envs_ = np.arange(num_envs)
    end, first = dist[last, envs_], alive > 0  # the steps of each env's first episode
    return {
        "envs": num_envs,
        "ended_early": int(ended.sum()),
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
    args = cli.parse_args(p, argv)
    cli.require("--pregrasp-fraction", args.pregrasp_fraction, 0 <= args.pregrasp_fraction <= 1, "a fraction in [0, 1]")
    cli.require("--envs", args.envs, args.envs >= 1, "an integer >= 1")
    r = carry_stats(args.run_dir, args.pregrasp_fraction, args.envs)
    print(
        f"{r['ended_early']} of {r['envs']} episodes ended early (mean length {r['length']:.0f} of {r['of']}); "
        f"cube-target start / minimum / end {r['start']:.3f} / {r['minimum']:.3f} / {r['end']:.3f} m, end nearer than "
        f"start in {r['end_nearer']}; held {r['held']:.0%} and lifted {r['lifted']:.0%} of steps; lowest cube centre "
        f"{r['lowest_z_mean']:.3f} m (lowest {r['lowest_z']:.3f}; rests at {r['rest_z']:.3f})"
    )


if __name__ == "__main__":
    cli.command(main)
