"""The reset pool (envs.wrappers): fresh starts drawn once per rollout, with the same
distribution as the per-step reset it replaced, and bitwise resumable."""

import jax
import jax.numpy as jnp
import numpy as np
from scipy import stats

import envs
from ppo_mjx import checkpoint
from ppo_mjx.train import make_learner

from tests.common import TINY

N, T, ROLLOUTS = 64, 8, 12


def episode_starts(reset_pool: bool, key) -> dict:
    """Mass and initial angle of every episode started after a finish: a pendulum with
    random masses and 3-step episodes, so each env finishes 2-3 times per T-step rollout
    (the pool's rotation is exercised). Returns {"mass", "theta"} [starts]."""
    env = envs.make("pendulum", mass=[0.1, 1.0], episode_seconds=0.15)
    batched = envs.wrap(env, N, reset_pool=reset_pool)

    def rollout(state, key):
        def step(s, k):
            s = batched.step(s, jax.random.uniform(k, (N, 1), minval=-1, maxval=1))
            return s, (s.done, s.info["params"]["mass"], s.pipeline_state.qpos[:, 0])

        return jax.lax.scan(step, batched.refresh_pool(state), jax.random.split(key, T))

    k0, k1 = jax.random.split(key)
    _, (done, mass, theta) = jax.jit(lambda s, k: jax.lax.scan(rollout, s, jax.random.split(k, ROLLOUTS)))(
        batched.reset(k0), k1
    )
    done = np.asarray(done) > 0
    return {"mass": np.asarray(mass)[done], "theta": np.asarray(theta)[done]}


def test_pool_starts_have_the_per_step_resets_distribution():
    pool, per_step = episode_starts(True, jax.random.PRNGKey(0)), episode_starts(False, jax.random.PRNGKey(1))
    env = envs.make("pendulum", mass=[0.1, 1.0])
    direct = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(2), 4000))
    direct = {"mass": np.asarray(direct.info["params"]["mass"]), "theta": np.asarray(direct.pipeline_state.qpos[:, 0])}
    assert len(pool["mass"]) > 1500 and len(per_step["mass"]) > 1500
    # Tolerance: the two-sample KS distance must stay below its alpha = 0.001 critical value.
    for name in ("mass", "theta"):
        for other in (per_step, direct):
            a, b = pool[name], other[name]
            critical = 1.95 * np.sqrt((len(a) + len(b)) / (len(a) * len(b)))
            assert stats.ks_2samp(a, b).statistic < critical, name
    # Fresh draws per rollout: every one of the N x ROLLOUTS pool entries starts an episode.
    # (With 2-3 finishes per env and rollout, each entry starts 2-3: the rotation's price.)
    assert len(np.unique(pool["theta"])) == N * ROLLOUTS
    assert len(np.unique(per_step["theta"])) == len(per_step["theta"])


def test_a_second_finish_in_one_rollout_takes_the_neighbours_entry():
    env = envs.make("pendulum", episode_seconds=0.15)  # 3-step episodes
    n = 4
    batched = envs.wrap(env, n)
    state = batched.refresh_pool(batched.reset(jax.random.PRNGKey(0)))
    pool_theta = np.asarray(state.info["reset_pool"].pipeline_state.qpos[:, 0])
    step = jax.jit(batched.step)
    zero = jnp.zeros((n, 1))
    for _ in range(3):
        state = step(state, zero)
    assert np.all(np.asarray(state.done) == 1)
    np.testing.assert_array_equal(np.asarray(state.pipeline_state.qpos[:, 0]), pool_theta)  # own entry i
    for _ in range(3):
        state = step(state, zero)
    np.testing.assert_array_equal(np.asarray(state.pipeline_state.qpos[:, 0]), np.roll(pool_theta, -1))  # i + 1
    np.testing.assert_array_equal(np.asarray(state.info["pool_uses"]), [2] * n)
    fresh = batched.refresh_pool(state)
    assert np.all(np.asarray(fresh.info["pool_uses"]) == 0)
    assert not np.any(np.asarray(fresh.info["reset_pool"].pipeline_state.qpos[:, 0]) == pool_theta)


def test_per_step_reset_option_is_the_same_program_as_before_the_pool():
    """reset_pool=False: the first finish restarts from reset(split(reset_key)[0]), as the
    wrapper always did, and no pool is carried."""
    env = envs.make("pendulum", episode_seconds=0.15)
    batched = envs.wrap(env, 4, reset_pool=False)
    state = batched.reset(jax.random.PRNGKey(0))
    assert "reset_pool" not in state.info
    for _ in range(3):  # the third step finishes every episode
        expected = jax.vmap(env.reset)(jax.vmap(jax.random.split)(state.info["reset_key"])[:, 0])
        state = batched.step(state, jnp.zeros((4, 1)))
    np.testing.assert_array_equal(np.asarray(state.obs), np.asarray(expected.obs))


def test_resume_with_the_pool_is_bitwise(tmp_path):
    """Two updates, a checkpoint round trip, two more == four straight, with episodes that
    end inside every rollout (the pool and its use counts are part of the saved state)."""
    env = envs.make("pendulum", episode_seconds=0.25)
    learner = make_learner(env, TINY)
    updates = jax.jit(learner.updates, static_argnums=2)
    start = jax.jit(learner.init)(TINY, jax.random.PRNGKey(0))
    straight, _ = updates(TINY, start, 4)
    half, _ = updates(TINY, start, 2)
    checkpoint.save(str(tmp_path / "ck"), 2, {"state": half}, {"env": "pendulum"})
    target = jax.tree.map(lambda x: jax.ShapeDtypeStruct(np.shape(x), np.asarray(x).dtype), half)
    _, restored, _ = checkpoint.restore(str(tmp_path / "ck"), "state", target, {"env": "pendulum"})
    resumed, _ = updates(TINY, restored, 2)
    assert np.asarray(straight.env_state.info["pool_uses"]).sum() > 0
    for a, b in zip(jax.tree.leaves(resumed), jax.tree.leaves(straight)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
