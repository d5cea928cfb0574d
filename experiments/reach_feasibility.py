"""`python -m experiments.reach_feasibility`: can the Panda reach franka_reach's targets at all?

Samples targets exactly as the task does (`FrankaReach.sample_target`) and solves IK for each
within the joint limits (`envs.franka.solve_ik`, from the default pose and then from random
restarts). It reports the fraction within the success tolerance (2 cm and 0.1 rad): the
ceiling on the success any policy can reach, which tells a learning failure from an
unreachable task.
"""
from __future__ import annotations

import argparse
import json

import jax
import numpy as np

import envs
from envs import franka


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
                q[:franka.ARM_DOF] = rng.uniform(m.jnt_range[:franka.ARM_DOF, 0], m.jnt_range[:franka.ARM_DOF, 1])
            _, pos_err, orient_err = franka.solve_ik(m, q, pos, quat, iterations=400)
            best = min(best, (pos_err, orient_err), key=lambda e: max(e[0] / 0.02, e[1] / 0.1))
            if pos_err < 0.02 and orient_err < 0.1:
                break
        if not (best[0] < 0.02 and best[1] < 0.1):
            misses.append({"pos": pos.tolist(), "quat": quat.tolist(), "pos_error": best[0], "orient_error": best[1]})
    return 1.0 - len(misses) / num_targets, misses


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m experiments.reach_feasibility", description=__doc__.split("\n\n")[0])
    p.add_argument("--targets", type=int, default=300)
    p.add_argument("--restarts", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="write the result as JSON here")
    args = p.parse_args(argv)
    fraction, misses = reachable_fraction(args.targets, args.restarts, args.seed)
    print(f"reachable within 2 cm / 0.1 rad: {fraction:.3f} of {args.targets} targets")
    for miss in misses:
        print(f"  missed: pos {np.round(miss['pos'], 3)}, quat {np.round(miss['quat'], 3)}, "
              f"errors {miss['pos_error']:.4f} m / {miss['orient_error']:.3f} rad")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"targets": args.targets, "restarts": args.restarts, "fraction": fraction, "misses": misses}, f, indent=1)


if __name__ == "__main__":
    main()
