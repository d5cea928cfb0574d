import argparse

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from ppo_mjx import runner
from ppo_mjx.config import PPOConfig
from ppo_mjx.config import SCHEDULES
from ppo_mjx.train import ADAM_EPS, make_learner, make_train, sgd_epochs

from tests.common import TINY


@pytest.fixture(scope="module")
def pendulum():
    return envs.make("pendulum")


def test_kl_early_stop_really_skips_updates(pendulum):
    learner = make_learner(pendulum, TINY)
    update = jax.jit(learner.update)
    key = jax.random.PRNGKey(0)
    # Threshold ~0: the first mini-batch (KL exactly 0) updates, every later one is skipped.
    cfg = TINY.replace(kl_threshold=1e-12)
    state = learner.init(cfg, key)
    new, m = update(cfg, state)
    assert float(m["skipped_minibatches"]) == TINY.num_epochs * TINY.num_minibatches - 1
    # params moved by exactly one Adam step: |delta| <= lr per parameter (Adam's first-step bound).
    delta = jax.tree.leaves(jax.tree.map(lambda a, b: jnp.max(jnp.abs(a - b)), new.params, state.params))
    assert max(float(d) for d in delta) <= cfg.learning_rate * 1.001 and max(float(d) for d in delta) > 0
    # Disabled (0): nothing skipped and params move further.
    off = TINY.replace(kl_threshold=0.0)
    new_off, m_off = update(off, learner.init(off, key))
    assert float(m_off["skipped_minibatches"]) == 0
    # the value scaler's statistics are logged as they leave the update
    assert float(m_off["value_scale_mean"]) == float(new_off.value_stats.mean[0])
    assert float(m_off["value_scale_std"]) == pytest.approx(float(jnp.sqrt(new_off.value_stats.var[0])))
    delta_off = jax.tree.leaves(jax.tree.map(lambda a, b: jnp.max(jnp.abs(a - b)), new_off.params, state.params))
    assert max(float(d) for d in delta_off) > max(float(d) for d in delta)


@pytest.mark.parametrize(
    "schedule, kl, lr_factors",
    [
        ("kl_adaptive", 0.0, [1.0, 1.5, 1.5**2]),  # KL < target / 2: x1.5 after every epoch
        ("kl_adaptive", 1.0, [1.0, 1 / 1.5, 1 / 1.5**2]),  # KL > 2 target: / 1.5
        ("constant", 0.0, [1.0, 1.0, 1.0]),
    ],
)
def test_each_epoch_steps_at_the_lr_the_previous_epoch_left(schedule, kl, lr_factors):
    # A linear loss g . w has a constant gradient, so every Adam step is -lr * g / (|g| + eps)
    # exactly (bias-corrected moments m = g, v = g^2): w after 3 epochs x 2 mini-batches is
    # -2 * sum(epoch lrs) * g / (|g| + eps), by hand.
    import optax

    g = jnp.array([1.0, -2.0, 0.5])
    loss_fn = lambda params, mb: (jnp.dot(g, params["w"]) + 0.0 * mb["x"].sum(), {"approx_kl": jnp.asarray(kl)})
    cfg = PPOConfig(
        lr_schedule=jnp.asarray(SCHEDULES[schedule]),
        kl_target=0.01,
        min_lr=1e-9,
        max_lr=1.0,
        kl_threshold=0.0,
        max_grad_norm=0.0,
    )
    params = {"w": jnp.zeros(3)}
    adam = optax.scale_by_adam(eps=ADAM_EPS)
    lr0 = 1e-3
    new, _, lr, m = jax.jit(lambda p, o, lr, b, k: sgd_epochs(loss_fn, adam, cfg, 3, 2, p, o, lr, b, k))(
        params, adam.init(params), jnp.asarray(lr0), {"x": jnp.zeros((4, 1))}, jax.random.PRNGKey(0)
    )
    expected = -2 * lr0 * sum(lr_factors) * g / (jnp.abs(g) + ADAM_EPS)
    np.testing.assert_allclose(np.asarray(new["w"]), np.asarray(expected), rtol=1e-5)
    last = {"kl_adaptive": lr_factors[-1] * (1.5 if kl == 0.0 else 1 / 1.5), "constant": 1.0}[schedule]
    assert float(lr) == pytest.approx(lr0 * last, rel=1e-5)
    assert float(m["skipped_minibatches"]) == 0


def test_grid_equals_separate_runs(pendulum):
    configs = [TINY.replace(gamma=0.9, learning_rate=1e-3), TINY.replace(gamma=0.99, learning_rate=3e-4)]
    exp = runner.Experiment(env="pendulum", configs=configs, seeds=[0, 1], grid={"gamma": [0.9, 0.99]})
    result = runner.run(exp, progress=False)
    assert result.metrics["episode_return"].shape == (2, 2, TINY.num_updates)
    train_one = jax.jit(make_train(pendulum, TINY))  # one un-vmapped program for every separate run
    for p, s in ((0, 1), (1, 0)):
        state, metrics = train_one(configs[p], jax.random.PRNGKey(exp.seeds[s]))
        grid_state = result.state_of(p, s)
        for a, b in zip(jax.tree.leaves(state.params), jax.tree.leaves(grid_state.params)):
            np.testing.assert_allclose(np.asarray(a), b, rtol=2e-4, atol=2e-5)
        np.testing.assert_allclose(np.asarray(metrics["value_loss"]), result.metrics["value_loss"][p, s], rtol=1e-3)


def test_a_shorter_last_chunk_compiles_nothing_new_and_trains_the_same(monkeypatch):
    """5 updates in chunks of 2 (2, 2, 1) need exactly the programs of 4 updates in chunks of
    2 (init and one chunk program; a static length for the last chunk would need a third), and
    their first 4 updates are the same; the last chunk's skipped update changes nothing."""
    from ppo_mjx import compile_cache

    built = []  # each program is traced (exported or plain-jitted) or loaded from the cache
    for way in ("_compile", "_export", "_load"):
        real = getattr(compile_cache.Executable, way)
        monkeypatch.setattr(
            compile_cache.Executable,
            way,
            lambda self, *a, real=real, way=way: built.append((self.name, way)) or real(self, *a),
        )

    def run(updates):
        cfg = TINY.replace(total_steps=TINY.batch_size * updates)
        exp = runner.Experiment(env="pendulum", configs=[cfg], seeds=[0])
        before = len(built)
        result = runner.run(exp, chunk_updates=2, progress=False, tensorboard=False)
        return sorted(name for name, _ in built[before:]), result

    n4, four = run(4)
    n5, five = run(5)
    assert n4 == n5 == ["chunk", "init"]
    assert five.metrics["value_loss"].shape == (1, 1, 5) and int(np.asarray(five.state_of(0, 0).update)) == 5
    np.testing.assert_array_equal(five.metrics["value_loss"][..., :4], four.metrics["value_loss"])
    assert np.all(five.metrics["value_loss"][..., 4] != 0)  # the fifth update ran (not a skipped step's zeros)


def test_default_chunks_are_about_20_balanced_and_at_most_100_updates():
    """The host checks `max_seconds` only between chunks, so a long run's chunks stay short."""
    from ppo_mjx.runner import MAX_DEFAULT_CHUNK, default_chunk

    assert [default_chunk(u) for u in (1, 5, 40, 41, 2917, 384_000)] == [1, 1, 2, 3, 98, 100]
    for u in range(1, 5000, 7):
        c = default_chunk(u)
        chunks = -(-u // c)  # 10 to 20 chunks up to 2,000 updates, then chunks of about 100
        assert c <= MAX_DEFAULT_CHUNK and min(10, u) <= chunks <= max(20, -(-u // MAX_DEFAULT_CHUNK))
        assert chunks * c - u < max(20, chunks)


def test_pendulum_learns_on_cpu(tmp_path):
    from ppo_mjx import presets

    cfg = presets.get("demo").build_config()
    exp = runner.Experiment(env="pendulum", configs=[cfg], seeds=[0])
    result = runner.run(exp, str(tmp_path / "run"), progress=False)
    ret, t = result.metrics["episode_return"][0, 0], result.metrics["reset_time_s"][0, 0]
    first = np.flatnonzero(np.isfinite(ret))[0]
    # The first finished episodes are the luckiest (fastest) ones, so this comparison is conservative.
    assert ret[-5:].mean() > ret[first] + 0.5
    assert t[-5:].mean() < 0.6 * t[first]
    assert result.metrics["success"][0, 0, -5:].mean() > 0.95
    for f in ("config.json", "metrics.csv", "learning_curve.png"):
        assert (tmp_path / "run" / f).exists()


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"gamma": 1.5}, "gamma"),
        ({"gamma": 0.0}, "gamma"),
        ({"learning_rate": 0.0}, "learning_rate"),
        ({"learning_rate": -1e-3}, "learning_rate"),
        ({"num_envs": 10, "rollout_length": 3, "num_minibatches": 4}, "num_minibatches"),
        ({"clip_ratio": 0.0}, "clip_ratio"),
        ({"lr_schedule": 7}, "lr_schedule"),
    ],
)
def test_bad_inputs_raise_naming_the_field_before_compiling(overrides, field, monkeypatch):
    def no_compile(*a, **k):
        raise AssertionError("compiled before validating")

    monkeypatch.setattr(jax, "jit", no_compile)
    cfg = TINY.replace(**overrides)
    with pytest.raises(ValueError, match=field):
        runner.run(runner.Experiment(env="pendulum", configs=[cfg]), progress=False)


@pytest.mark.parametrize(
    "name, value, low",
    [
        ("checkpoint_every", -1, 1),
        ("checkpoint_every", 0, 1),
        ("keep", -1, 0),
        ("max_parallel", -2, 1),
        ("max_seconds", -1.0, 0),
    ],
)
def test_bad_run_options_raise_naming_the_option_before_compiling(name, value, low, monkeypatch):
    monkeypatch.setattr(jax, "jit", lambda *a, **k: pytest.fail("compiled before validating"))
    with pytest.raises(ValueError, match=f"{name} = {value!r} is invalid; allowed: a number >= {low}"):
        runner.run(runner.Experiment(env="pendulum", configs=[TINY]), progress=False, **{name: value})


def test_unknown_field_and_schedule_names_are_listed():
    with pytest.raises(ValueError, match="traced:.*gamma"):
        PPOConfig().with_overrides({"gamma_typo": 0.9})
    with pytest.raises(ValueError, match="kl_adaptive"):
        PPOConfig().with_overrides({"lr_schedule": "cosine"})


@pytest.mark.parametrize(
    "env, pair, message",
    [
        ("pendulum", "gamma=abc", "config field 'gamma' = 'abc' is invalid; allowed: a number"),
        ("pendulum", "num_envs=abc", "config field 'num_envs' = 'abc' is invalid; allowed: an integer"),
        (
            "pendulum",
            "policy_hidden=abc",
            "config field 'policy_hidden' = 'abc' is invalid; allowed: integers like 256,128",
        ),
        ("pendulum", "mass=abc", "env option 'mass' = 'abc' is invalid; allowed: a positive number"),
        ("pendulum", "mass=-1", "env option 'mass' = -1 is invalid; allowed: a positive number"),
        (
            "pendulum",
            "mass=0.1,0.5,1",
            "env parameter 'mass' = [0.1, 0.5, 1] is invalid; allowed: a number or a (low, high) pair",
        ),
        ("pendulum", "episode_seconds=-1", "env option 'episode_seconds' = -1 is invalid; allowed: seconds > 0"),
        ("pendulum", "episode_seconds=0", "env option 'episode_seconds' = 0 is invalid; allowed: seconds > 0"),
        ("franka_reach", "target_quat_flip_yaw=abc", "env option 'target_quat_flip_yaw' = 'abc' is invalid"),
        (
            "biped",
            "fall_height_fraction=1.5",
            "env option 'fall_height_fraction' = 1.5 is invalid; allowed: a fraction in (0, 1)",
        ),
    ],
)
def test_set_values_that_do_not_parse_name_the_field_and_allowed_values(env, pair, message):
    from ppo_mjx import cli

    p = argparse.ArgumentParser()
    cli.add_common(p)
    with pytest.raises(ValueError) as e:
        _, _, env_opts = cli.build(p.parse_args(["--env", env, "--set", pair]))
        envs.make(env, **env_opts)
    assert message in str(e.value)


def test_set_splits_config_fields_env_options_and_reward_weights():
    from ppo_mjx import cli

    cfg, opts = cli.split_overrides(["gamma=0.9", "curriculum=true", "reward_weights.action_rate=-0.5"], "franka_reach")
    assert cfg == {"gamma": "0.9"} and opts == {"curriculum": True, "reward_weights": {"action_rate": -0.5}}
    with pytest.raises(ValueError, match="reward_weights.action_rate.*a number"):
        cli.split_overrides(["reward_weights.action_rate=high"], "franka_reach")
    with pytest.raises(ValueError, match="unknown reward term 'typo'"):
        envs.make("franka_reach", reward_weights=opts["reward_weights"] | {"typo": 1.0})
    # A --set weight joins the preset's weights instead of replacing them.
    p = argparse.ArgumentParser()
    cli.add_common(p)
    args = p.parse_args(["--preset", "reach_gpu", "--set", "reward_weights.action_rate=-0.5"])
    weights = cli.build(args)[2]["reward_weights"]
    assert weights == {"end_effector_orientation_track_fine": 0.1, "action_rate": -0.5}


def test_vmapping_a_static_field_is_an_error():
    configs = [TINY, TINY.replace(num_envs=16)]
    with pytest.raises(ValueError, match="'num_envs' is static"):
        runner.run(runner.Experiment(env="pendulum", configs=configs), progress=False)


def test_time_limit_bootstrap_adds_discounted_value_only_at_truncation():
    from ppo_mjx import rollout

    env = envs.make("pendulum", episode_seconds=0.25)  # 5-step episodes; every done is a time limit
    learner = make_learner(env, TINY)
    state = learner.init(TINY, jax.random.PRNGKey(0))

    def collect(cfg):
        return rollout.rollout(
            learner.env,
            learner.nets,
            cfg,
            state.params,
            state.obs_stats,
            state.value_stats,
            state.env_state,
            jax.random.PRNGKey(1),
        )[1]

    on, off = jax.jit(collect)(TINY.replace(bootstrap_truncation=True)), jax.jit(collect)(TINY)
    diff = np.asarray(on.rewards - off.rewards)
    truncated = np.asarray(off.dones) > 0
    assert truncated.any() and np.all(diff[~truncated] == 0)
    # Independent replay of the same actions to get V(s_final) before each auto-reset.
    value_of = jax.jit(
        lambda obs: learner.nets.policy_value(state.params, state.obs_stats, state.value_stats, TINY, obs)[3]
    )
    env_state, step = learner.env.refresh_pool(state.env_state), jax.jit(learner.env.step)  # as rollout does
    for t in range(TINY.rollout_length):
        env_state = step(env_state, off.actions[t])
        expected = TINY.gamma * np.asarray(value_of(env_state.info["final_obs"]))
        mask = truncated[t]
        np.testing.assert_allclose(diff[t][mask], expected[mask], rtol=1e-4, atol=1e-5)


def test_every_preset_builds_a_valid_config_and_env():
    """Each named preset validates, and its env accepts its env options (e.g. reach_gpu's curriculum)."""
    import envs
    from ppo_mjx import presets

    for name, preset in presets.PRESETS.items():
        preset.build_config().validate()
        env = envs.make(preset.env, **preset.env_options)
        for key, value in preset.env_options.items():
            got = env.options()[key]
            if key == "reward_weights":  # the env's whole table, with the preset's weights in it
                got = {term: got[term] for term in value}
            assert got == value, (name, key)


def test_vmapped_init_is_each_runs_own_init_and_does_not_deadlock():
    """16 runs of [256, 128, 64] networks and their Adam state: a batched LAPACK QR
    deadlocked here on 2 cores, every time (in a subprocess, so a regression fails instead
    of hanging the suite)."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        from ppo_mjx import process
        process.configure()
        import jax, numpy as np, optax
        from ppo_mjx import networks
        from ppo_mjx.config import PPOConfig
        cfg = PPOConfig(policy_hidden=(256, 128, 64), value_hidden=(256, 128, 64))
        nets = networks.PPONetworks.of(cfg, 8)
        keys = jax.random.split(jax.random.PRNGKey(0), 16)

        def init(k):  # the params and, beside them, the optimiser state (as the learner's init)
            params = nets.init(k, 40)
            return params, optax.scale_by_adam().init(params)

        grid = jax.jit(jax.vmap(init))(keys)
        for i in (0, 7, 15):
            one = jax.jit(init)(keys[i])
            assert jax.tree.all(jax.tree.map(lambda a, b: np.array_equal(a[i], b), grid, one))
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


def test_resume_refuses_flags_it_would_ignore(capsys):
    from ppo_mjx import cli

    with pytest.raises(SystemExit):
        cli.train_main(["--resume", "runs/nowhere", "--preset", "demo", "--set", "gamma=0.9", "--seeds", "2"])
    assert "--preset, --set, --seeds would be ignored" in capsys.readouterr().err


def test_a_preset_with_another_env_is_refused():
    from ppo_mjx import cli

    p = argparse.ArgumentParser()
    cli.add_common(p)
    with pytest.raises(
        ValueError,
        match=r"'reach_gpu' is for env 'franka_reach', not --env 'franka_lift'.*"
        r"\['lift_budget', 'lift_gpu', 'lift_skrl'\]",
    ):
        cli.build(p.parse_args(["--preset", "reach_gpu", "--env", "franka_lift"]))
    assert (
        cli.build(p.parse_args(["--preset", "reach_gpu", "--env", "franka_reach"]))[2]["target_quat_flip_yaw"] == 0.85
    )
