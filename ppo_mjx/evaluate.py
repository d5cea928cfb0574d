"""Policy reload, evaluation under the reports' protocol, and video.

    policy = ppo_mjx.load_policy("runs/demo")            # jitted act(obs[, key])
    report = evaluate(policy, steps=2000, video="pendulum.mp4")

CLI (`ppo_mjx.cli.evaluate_main`): python -m ppo_mjx.evaluate RUN_DIR [--steps 2000] [--episodes N]
     [--set mass=1.0] [--index I | --value V] [--all-points] [--step K] [--stochastic] [--video out.mp4]
"""

from __future__ import annotations

if __name__ == "__main__":  # the command owns the process flags: set before mujoco and jax load
    from ppo_mjx import process

    process.configure()

import dataclasses
import os
import shutil
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

import envs as envs_lib
from ppo_mjx import checkpoint, networks, normalize
from ppo_mjx.config import PPOConfig


@dataclasses.dataclass
class Policy:
    """A trained policy with its normaliser, ready to act on raw observations [..., O]."""

    env: envs_lib.MjxTask
    config: PPOConfig
    params: Any  # policy params of this run
    obs_stats: normalize.RunningStats
    act: Callable  # act(obs) -> deterministic action; act(obs, key) -> sampled action
    index: int  # flat run index (point * seeds + seed)
    run_dir: str


def _select_index(exp_json: dict, index, value) -> int:
    """Flat run index (point * seeds + seed) of `index` (flat, or (point, seed)) or of the first
    seed of the grid point whose swept values are `value`: a value of a one-field grid, or a
    dict {field: value} naming any of the grid's fields."""
    num_seeds = len(exp_json["seeds"])
    num_points = len(exp_json["configs"])
    if value is not None:
        grid = exp_json.get("grid") or {}
        if index is not None:
            raise ValueError("select a run by index or by value, not both")
        if not grid:
            raise ValueError("this run is not a sweep; select by index instead of value")
        if isinstance(value, dict):
            wanted = value
        elif len(grid) == 1:
            wanted = {next(iter(grid)): value}
        else:
            raise ValueError(
                f"this sweep varies {sorted(grid)} together; select by index (point * seeds + seed) "
                "or by a dict of values, e.g. value={field: v, ...}"
            )
        unknown = sorted(set(wanted) - set(grid))
        if unknown:
            raise ValueError(f"{unknown} not swept in this run; its grid fields are {sorted(grid)}")
        same = lambda v, w: (
            str(v) == str(w) if isinstance(v, str) or isinstance(w, str) else bool(np.isclose(float(v), float(w)))
        )
        matches = [p for p in range(num_points) if all(same(grid[f][p], w) for f, w in wanted.items())]
        if not matches:
            raise ValueError(f"no grid point with {wanted}; the grid is {grid}")
        return matches[0] * num_seeds
    if index is None:
        return 0
    if isinstance(index, tuple):
        point, seed = index
        index = point * num_seeds + seed
    if not 0 <= index < num_points * num_seeds:
        raise ValueError(f"index {index} out of range: the run has {num_points} points x {num_seeds} seeds")
    return int(index)


def load_policy(
    run_dir: str,
    index: int | tuple[int, int] | None = None,
    value: Any = None,
    env_overrides: dict | None = None,
    step: int | None = None,
) -> Policy:
    """Rebuild the env and policy of a run (or one grid point of a sweep: `index` as a flat
    index or (point, seed), or `value` of the swept field, or {field: value} of several)
    from its latest checkpoint (or `step`). The env has that point's options (a sweep over
    env options gives each point its own); `env_overrides` pin env options on top for
    evaluation, e.g. {"mass": 1.0}."""
    exp = _experiment(run_dir)
    b = _select_index(exp.to_json(), index, value)
    point, seed = divmod(b, len(exp.seeds))
    batch = load_policies(run_dir, point=point, step=step)  # the point's seeds [S]
    config = exp.configs[point]
    env = (
        envs_lib.make(exp.env, **envs_lib.merge_options(exp.point_env_options(point), env_overrides))
        if env_overrides
        else batch.env
    )
    params = jax.tree.map(lambda x: jnp.asarray(x[seed]), batch.params)
    obs_stats = jax.tree.map(lambda x: jnp.asarray(x[seed]), batch.obs_stats)
    inference = networks.PPONetworks.of(config, env.action_size).inference_fn(bool(config.normalize_obs))
    act = jax.jit(lambda obs, key=None: inference(params, obs_stats, obs, key))

    return Policy(env, config, params, obs_stats, act, b, run_dir)


def _experiment(run_dir: str):
    """The runner.Experiment saved in `run_dir` (a CheckpointError if it is not a run directory)."""
    from ppo_mjx import runner

    return runner.RunDir(run_dir).experiment()


def run_episodes(env, act, key, steps: int, num_envs: int, record: bool = False):
    """Run `num_envs` envs for `steps` steps with `act(obs, key)`; pure and jittable.

    Returns (sums, counts, trajectory): per-episode statistic sums over finished episodes
    {return, length, **metrics} [], the number finished [], and, if `record`, the State of
    env 0 at every step (leaves [steps, ...]) for rendering.
    """
    batched = envs_lib.wrap(env, num_envs, reset_pool=False)  # every episode from a fresh reset
    k_reset, k_run = jax.random.split(key)

    def step(state, key):
        state = batched.step(state, act(state.obs, key))
        ep = state.info["episode"]
        stats = {k: (v * state.done).sum() for k, v in ep.items()}
        frame = jax.tree.map(lambda x: x[0], state) if record else None
        return state, (stats, state.done.sum(), frame)

    state0 = batched.reset(k_reset)
    _, (stats, counts, traj) = jax.lax.scan(step, state0, jax.random.split(k_run, steps))
    if record:  # prepend the initial state so the video starts at reset
        traj = jax.tree.map(lambda a, x: jnp.concatenate([a[None, 0], x]), state0, traj)
    return jax.tree.map(lambda x: x.sum(0), stats), counts.sum(), traj


def evaluate(
    policy: Policy,
    steps: int = 2000,
    episodes: int = 1,
    deterministic: bool = True,
    seed: int = 0,
    video: str | None = None,
    height: int = 240,
    width: int = 320,
    show: bool = False,
) -> dict:
    """The report's protocol: `episodes` parallel instances (default 1) for `steps` steps.
    Returns {"episodes", "return", "length", **task metrics} as means over finished episodes
    (or, if none finished, NaN). Instance 0 is rendered when `video` is a path (written as
    MP4) or `show` is true (shown inline in a notebook with mediapy)."""
    act = (lambda obs, key: policy.act(obs)) if deterministic else policy.act
    fn = jax.jit(run_episodes, static_argnums=(0, 1, 3, 4, 5))
    record = video is not None or show
    sums, count, traj = fn(policy.env, act, jax.random.PRNGKey(seed), steps, episodes, record)
    count = int(count)
    report = {"episodes": count, **{k: float(v) / count if count else float("nan") for k, v in sums.items()}}
    if record:
        frames = policy.env.render(traj, height=height, width=width)
        if video is not None:
            write_video(video, frames, fps=1.0 / policy.env.dt)
        if show:
            show_video(frames, fps=1.0 / policy.env.dt)
        report["video_frames"] = int(frames.shape[0])
    return report


def _ensure_ffmpeg() -> None:
    import mediapy

    if shutil.which("ffmpeg") is None:
        import imageio_ffmpeg

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


def write_video(path: str, frames: np.ndarray, fps: float) -> None:
    """Frames [T, H, W, 3] -> MP4 with mediapy (ffmpeg from imageio-ffmpeg if needed)."""
    import mediapy

    _ensure_ffmpeg()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    mediapy.write_video(path, frames, fps=fps)


def show_video(frames: np.ndarray, fps: float) -> None:
    """Inline video in a notebook."""
    import mediapy

    _ensure_ffmpeg()
    mediapy.show_video(frames, fps=fps)


def points_table(rows: list[dict]) -> str:
    """Markdown table of `evaluate_points` rows: the grid values, then each metric (mean over seeds)."""
    fields = list(rows[0]["values"])
    metrics = [k for k in rows[0] if k != "values" and not k.endswith("_per_seed")]
    lines = ["| " + " | ".join(fields + metrics) + " |", "|" + "---|" * (len(fields) + len(metrics))]
    for r in rows:
        cells = [str(r["values"][f]) for f in fields] + [f"{r[m]:.4g}" for m in metrics]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_table(report: dict) -> str:
    """Markdown table of an evaluation report."""
    lines = ["| metric | value |", "|---|---|"]
    lines += [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in report.items()]
    return "\n".join(lines)


# ------------------------------------------------------ evaluation at pinned parameters
from brax.envs.base import Wrapper as _Wrapper  # noqa: E402


class PinnedParams(_Wrapper):
    """A task whose every reset uses `params` ({name: scalar}, may be traced) for the named
    physical parameters; the others are drawn from their configured ranges as usual. The
    reset key is used exactly as `MjxTask.reset(rng)` uses it, so a pinned reset and an
    unpinned one of an env configured with the fixed value agree bit for bit."""

    def __init__(self, env, params):
        super().__init__(env)
        self.pinned = dict(params)

    def reset(self, rng: jax.Array):
        sampled = self.env.sample_params(jax.random.split(rng)[0])
        return self.env.reset(rng, {**sampled, **self.pinned})


def evaluate_at_params(
    env,
    config: PPOConfig,
    policy_params,
    obs_stats,
    param_values: dict,
    key: jax.Array,
    num_envs: int,
    steps: int | None = None,
    tasks=None,
) -> dict:
    """First-episode statistics of every (policy, pinned parameter value) pair; pure and jittable.

    env: the task (unbatched) with the same `observe_params` as the policies' training env.
    config: the policies' PPOConfig (static sizes build the network; `normalize_obs` is used).
    policy_params: policy-network params stacked on a leading policy axis [S, ...]
      (`TrainState.params["policy"]` of each seed, e.g. from `stack_policies`/`load_policies`).
    obs_stats: their observation normalisers (`normalize.RunningStats`) stacked [S].
    param_values: {name: [V]} values to pin (every name the same V); unnamed params are
      sampled from `env`'s configured ranges ({} pins nothing: V = 1).
    key: PRNG key; every (policy, value) pair sees the same initial states (common random
      numbers), derived as `run_episodes(env, act, key, ...)` derives them.
    tasks: optional traced env options per policy (`env.task_params()` of each policy's env,
      stacked [S]), bound to `env` for that policy: a sweep over env options evaluates every
      point in this one program. None: `env`'s own options for every policy.
    Runs `num_envs` envs for `steps` (default `env.episode_length`) control steps with the
    deterministic (mean) action and records each env's FIRST episode (return, length and the
    task metrics at its final step, as `state.info["episode"]`), so the wrapper's auto-reset
    never mixes in other parameters. Returns {"return", "length", **metrics, "finished"},
    each [S, V, num_envs]; "finished" is 1 where the first episode ended within `steps`
    (always, with the default `steps`), entries are NaN where it did not.
    """
    steps = int(steps or env.episode_length)
    inference = networks.PPONetworks.of(config, env.action_size).inference_fn(config.normalize_obs)
    k_reset, _ = jax.random.split(key)

    def one(params, stats, values, task):
        batched = envs_lib.wrap(PinnedParams(env if task is None else env.bind(task), values), num_envs)
        act = lambda obs: inference(params, stats, obs)

        def step(carry, _):
            state, first, seen = carry
            state = batched.step(state, act(state.obs))
            new = (state.done > 0) & ~seen
            first = jax.tree.map(lambda f, e: jnp.where(new, e, f), first, state.info["episode"])
            return (state, first, seen | new), None

        state0 = batched.reset(k_reset)
        first0 = jax.tree.map(lambda x: jnp.full(x.shape, jnp.nan, jnp.float32), state0.info["episode"])
        carry = (state0, first0, jnp.zeros((num_envs,), bool))
        (_, first, seen), _ = jax.lax.scan(step, carry, None, length=steps)
        return {**first, "finished": seen.astype(jnp.float32)}

    if param_values:
        per_value = jax.vmap(one, in_axes=(None, None, 0, None))
    else:  # nothing pinned: one "value" (V = 1), parameters sampled as the env configures them
        per_value = lambda p, s, v, t: jax.tree.map(lambda x: x[None], one(p, s, {}, t))
    values = {k: jnp.asarray(v, jnp.float32) for k, v in param_values.items()}
    return jax.vmap(per_value, in_axes=(0, 0, None, None if tasks is None else 0))(
        policy_params, obs_stats, values, tasks
    )


# env, num_envs and steps are static; config, policies, values and key are traced.
evaluate_at_params_jit = jax.jit(evaluate_at_params, static_argnums=(0, 6, 7))


@dataclasses.dataclass
class PolicyBatch:
    """The policies of several runs stacked on a leading axis, ready for `evaluate_at_params`."""

    env: envs_lib.MjxTask  # the training env (its options as in the run's config.json)
    config: PPOConfig
    params: Any  # policy-network params [R, ...]
    obs_stats: normalize.RunningStats  # [R]
    step: int | None = None  # checkpoint step (updates done) when loaded from disk


def stack_policies(result, point: int = 0) -> PolicyBatch:
    """Every seed's final policy of one grid point of a `runner.Result`, stacked [S]."""
    exp = result.experiment
    states = [result.state_of(point, s) for s in range(len(exp.seeds))]
    params = jax.tree.map(lambda *xs: np.stack(xs), *[s.params["policy"] for s in states])
    stats = jax.tree.map(lambda *xs: np.stack(xs), *[s.obs_stats for s in states])
    env = envs_lib.make(exp.env, **exp.point_env_options(point))
    return PolicyBatch(env, exp.configs[point], params, stats, int(np.asarray(states[0].update)))


def evaluate_points(
    run_dir: str, num_envs: int, env_overrides: dict | None = None, seed: int = 0, step: int | None = None
) -> list[dict]:
    """Every (point, seed) policy of a run, deterministic, on `num_envs` first episodes each (the
    same initial states for all), in one program: each point on its own env options, with
    `env_overrides` on top (e.g. {"pregrasp_fraction": 0.0} to score a start-state aid on the
    task's own resets). Returns per point {"values" (its grid values), **metric means over
    seeds and envs, "<metric>_per_seed": [S]}."""
    exp = _experiment(run_dir)
    P, S = len(exp.configs), len(exp.seeds)
    from ppo_mjx import runner

    point_envs = exp.make_envs(overrides=env_overrides)  # one program: the points share static options

    tasks = runner.stack_trees([point_envs[b // S].task_params() for b in range(P * S)])
    _, policies = _load_all(run_dir, exp, point_envs[0], step)
    out = jax.device_get(
        evaluate_at_params_jit(
            point_envs[0],
            exp.configs[0],
            policies["params"]["policy"],
            policies["obs_stats"],
            {},
            jax.random.PRNGKey(seed),
            num_envs,
            None,
            tasks,
        )
    )  # each [P * S, 1, num_envs]
    rows = []
    for p in range(P):
        row = {"values": {k: v[p] for k, v in exp.grid.items()}}
        for name, values in out.items():
            per_seed = np.nanmean(values[p * S : (p + 1) * S].reshape(S, -1), 1)
            row[name], row[f"{name}_per_seed"] = float(np.nanmean(per_seed)), [float(v) for v in per_seed]
        rows.append(row)
    return rows


def load_policies(run_dir: str, point: int | None = None, step: int | None = None) -> PolicyBatch:
    """The policies of a run directory from its checkpoint (latest, or `step`), stacked on the
    flat run axis (point * seeds + seed); with `point`, only that grid point's seeds [S]."""
    exp = _experiment(run_dir)
    num_seeds, num_points = len(exp.seeds), len(exp.configs)
    if point is None and exp.env_grid and num_points > 1:
        raise ValueError(
            f"{run_dir!r} varies env options {sorted(exp.env_grid)} across its points, so its "
            "policies have different envs; load one point at a time (point=...)"
        )
    config = exp.configs[point or 0]
    env = envs_lib.make(exp.env, **exp.point_env_options(point or 0))
    step, tree = _load_all(run_dir, exp, env, step)
    if point is not None:
        tree = jax.tree.map(lambda x: x[point * num_seeds : (point + 1) * num_seeds], tree)
    return PolicyBatch(env, config, tree["params"]["policy"], tree["obs_stats"], step)


def _load_all(run_dir: str, exp, env, step: int | None) -> tuple[int, dict]:
    """(step, {"params", "obs_stats"}) of every run of `run_dir`'s checkpoint (latest, or
    `step`), on the flat run axis; `env` gives the observation and action sizes."""
    obs_size = env.observation_size
    nets = networks.PPONetworks.of(exp.configs[0], env.action_size)
    one = jax.eval_shape(
        lambda: {"params": nets.init(jax.random.PRNGKey(0), obs_size), "obs_stats": normalize.init(obs_size)}
    )
    runs = len(exp.configs) * len(exp.seeds)
    target = jax.tree.map(lambda x: jax.ShapeDtypeStruct((runs,) + x.shape, x.dtype), one)
    meta = {"env": exp.env, "obs_size": obs_size, "action_size": env.action_size}
    step, tree, _ = checkpoint.restore(os.path.join(run_dir, "checkpoints"), "policy", target, meta, step=step)
    return step, tree


if __name__ == "__main__":
    from ppo_mjx import cli

    cli.command(cli.evaluate_main)
