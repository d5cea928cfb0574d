"""Env options as grid axes: traced ones vary inside one vmapped program, static ones cannot."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from experiments import sweep
from ppo_mjx import evaluate, runner
from ppo_mjx.train import make_train

from tests.common import TINY


def test_a_grid_over_an_env_option_equals_the_runs_made_separately():
    masses = [0.1, 0.6]
    exp = runner.Experiment(env="pendulum", configs=[TINY] * 2, seeds=[0], grid={"mass": masses})
    result = runner.run(exp, progress=False)
    finals = []
    for p, mass in enumerate(masses):  # each alone: its own env, the option a host constant
        state, metrics = jax.jit(make_train(envs.make("pendulum", mass=mass), TINY))(TINY, jax.random.PRNGKey(0))
        grid_state = result.state_of(p, 0)
        for a, b in zip(jax.tree.leaves(state.params), jax.tree.leaves(grid_state.params)):
            np.testing.assert_allclose(np.asarray(a), b, rtol=2e-4, atol=2e-5)  # the grid tolerance of test_train
        np.testing.assert_allclose(np.asarray(metrics["reward_mean"]), result.metrics["reward_mean"][p, 0], rtol=1e-4)
        finals.append(result.metrics["reward_mean"][p, 0])
    assert not np.allclose(finals[0], finals[1])  # the option changed the physics: the points differ


def test_each_point_of_a_mixed_env_and_learner_grid_has_its_own_setting():
    grid = sweep.product_grid(
        {"reward_weights.lifting_object": [5.0, 15.0], "lift_height": [0.015, 0.04], "entropy_coef": [0.001, 0.006]}
    )
    exp = runner.Experiment(env="franka_lift", configs=sweep.grid_configs(TINY, grid), seeds=[0], grid=grid)
    point_envs = exp.make_envs()
    env = point_envs[0]
    tasks = runner.stack_trees([e.task_params() for e in point_envs])  # what the runner vmaps

    # A crafted state: TCP on the cube, cube raised 3 cm, goal 0.2 m away along x, no motion.
    cube = jnp.array([0.5, 0.0, env.cube_rest_z + 0.03])
    target = cube + jnp.array([0.2, 0.0, 0.0])
    zeros = jnp.zeros(8)

    def reward(task):
        bound = env.bind(task)
        terms = bound.reward_terms(cube, cube, target, zeros, zeros, jnp.zeros(9))
        return bound.reward(bound.curriculum_terms(terms, {}), scale=bound.dt)

    rewards = np.asarray(jax.jit(jax.vmap(reward))(tasks))
    for p in range(8):
        w_lift, height = grid["reward_weights.lifting_object"][p], grid["lift_height"][p]
        lifted = float(0.03 > height)  # by hand: 3 cm is lifted under Isaac Lab's 1.5 cm, not under 4 cm
        expected = 0.02 * (
            1.0 + w_lift * lifted + lifted * (16.0 * (1 - np.tanh(0.2 / 0.3)) + 5.0 * (1 - np.tanh(0.2 / 0.05)))
        )
        assert rewards[p] == pytest.approx(expected, rel=1e-5), (p, exp.labels[p])
    assert len(set(np.round(rewards, 6))) == 3  # not lifted (any weight), lifted at 5, lifted at 15
    assert [c.entropy_coef for c in exp.configs] == grid["entropy_coef"]
    assert exp.point_env_options(3) == {"reward_weights": {"lifting_object": 5.0}, "lift_height": 0.04}
    assert exp.labels[3] == "reward_weights.lifting_object=5,lift_height=0.04,entropy_coef=0.006"


def _no_jit(monkeypatch):
    monkeypatch.setattr(jax, "jit", lambda *a, **k: pytest.fail("compiled before validating"))


def test_unknown_or_static_env_options_are_refused_before_compiling(monkeypatch, capsys):
    _no_jit(monkeypatch)
    unknown = runner.Experiment(env="pendulum", configs=[TINY] * 2, grid={"masss": [0.1, 0.2]})
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['masss'\]; options are \[.*'mass'"):
        runner.run(unknown, progress=False)
    static = runner.Experiment(env="pendulum", configs=[TINY] * 2, grid={"solver_iterations": [10, 20]})
    with pytest.raises(
        ValueError,
        match=r"env option 'solver_iterations' is static \(10 at point 0, 20 at point 1\).*"
        r"Traced env options: \[.*'friction_scale'.*'mass'",
    ):
        runner.run(static, progress=False)
    bad_value = runner.Experiment(env="franka_lift", configs=[TINY] * 2, grid={"lift_height": [0.02, 0.5]})
    with pytest.raises(ValueError, match=r"env option 'lift_height' = 0.5 is invalid; allowed: \(0, 0.225\) m"):
        runner.run(bad_value, progress=False)
    with pytest.raises(ValueError, match=r"unknown sweep parameter 'masss'.*env options of 'pendulum': \[.*'mass'"):
        sweep.main(["masss", "--values", "0.1,0.2", "--env", "pendulum"])
    with pytest.raises(ValueError, match=r"unknown reward term 'heigth' of env 'pendulum'; terms: \['height'"):
        sweep.main(["--grid", "reward_weights.heigth=1,2", "--env", "pendulum"])
    with pytest.raises(ValueError, match="the grid of 'mass' is empty"):
        sweep.main(["mass", "--values=", "--env", "pendulum"])


def test_list_env_shows_every_option_with_its_kind_and_default(capsys):
    sweep.main(["--list", "--env", "franka_lift"])
    out = capsys.readouterr().out
    rows = {line.split()[0]: line.split()[1:] for line in out.split("env options of franka_lift")[1].splitlines()[2:]}
    assert rows["reward_weights.lifting_object"] == ["traced", "15"]
    assert rows["lift_height"] == ["traced", "0.04"] and rows["success_distance"] == ["traced", "0.05"]
    assert rows["curriculum_steps"] == ["traced", "10000"] and rows["friction_scale"] == ["traced", "1"]
    for static in ("timestep", "solver_iterations", "cone", "actuators", "substeps"):
        assert rows[static][0] == "static", static
    assert set(rows) == {k for k, _, _ in envs.describe_options("franka_lift")}


def test_bound_options_change_the_physics_and_the_task():
    pendulum = envs.make("pendulum")
    task = pendulum.task_params()
    model = pendulum.bind({**task, "friction_scale": np.float32(2.0), "damping_scale": np.float32(0.0)}).model_for(
        {"mass": jnp.float32(0.1)}
    )
    np.testing.assert_allclose(np.asarray(model.geom_friction), 2.0 * pendulum.mj_model.geom_friction, rtol=1e-6)
    assert float(jnp.abs(model.dof_damping).max()) == 0.0
    biped = envs.make("biped")
    standing = biped.reset(jax.random.PRNGKey(0))
    step = jax.jit(lambda task, s: biped.bind(task).step(s, jnp.zeros(6)))
    assert float(step(biped.task_params(), standing).metrics["fell"]) == 0.0
    for detect in (True, False):  # a threshold above the head (2x its standing height): it counts as fallen
        task = {**biped.task_params(), "fall_height_fraction": np.float32(2.0), "fall_detection": np.asarray(detect)}
        stepped = step(task, standing)
        assert float(stepped.metrics["fell"]) == 1.0 and float(stepped.done) == float(detect)
    reach = envs.make("franka_reach")
    reach_step = jax.jit(lambda task, s: reach.bind(task).step(s, jnp.zeros(7)))  # one program, both settings
    loose = {**reach.task_params(), "success_distance": np.float32(10.0), "success_angle": np.float32(4.0)}
    s = reach.reset(jax.random.PRNGKey(1))
    assert float(reach_step(reach.task_params(), s).metrics["success"]) == 0.0
    assert float(reach_step(loose, s).metrics["success"]) == 1.0


def test_resuming_an_env_option_grid_is_exact(tmp_path):
    grid = {"reward_weights.height": [1.0, 3.0], "gamma": [0.9, 0.99]}
    exp = runner.Experiment(env="pendulum", configs=sweep.grid_configs(TINY, grid), seeds=[0, 1], grid=grid)
    whole = runner.run(exp, str(tmp_path / "whole"), checkpoint_every=2, progress=False, tensorboard=False)
    cut = str(tmp_path / "cut")
    runner.run(exp, cut, checkpoint_every=2, stop_after_chunks=1, progress=False, tensorboard=False)
    resumed = runner.run(
        runner.Experiment.load(cut), cut, checkpoint_every=2, resume=True, progress=False, tensorboard=False
    )
    for p in range(2):
        for s in range(2):
            for a, b in zip(jax.tree.leaves(whole.state_of(p, s)), jax.tree.leaves(resumed.state_of(p, s))):
                np.testing.assert_array_equal(a, b)
    assert not np.array_equal(whole.metrics["reward_mean"][0], whole.metrics["reward_mean"][1])


def test_sweep_cli_over_env_options_names_every_points_setting(tmp_path):
    out = str(tmp_path / "grid")
    sweep.main(
        [
            "--grid",
            "reward_weights.height=1,3",
            "entropy_coef=0,0.01",
            "--env",
            "pendulum",
            "--seeds",
            "1",
            "--num-envs",
            "8",
            "--total-steps",
            "256",
            "--set",
            "rollout_length=16",
            "--set",
            "num_minibatches=2",
            "--set",
            "num_epochs=1",
            "--out",
            out,
            "--no-progress",
        ]
    )
    cfg = json.load(open(os.path.join(out, "config.json")))
    assert cfg["grid"] == {"reward_weights.height": [1, 1, 3, 3], "entropy_coef": [0, 0.01, 0, 0.01]}
    assert [o["reward_weights"]["height"] for o in cfg["point_env_options"]] == [1, 1, 3, 3]
    header = open(os.path.join(out, "metrics.csv")).readline().strip().split(",")
    assert "reward_weights.height" in header and "entropy_coef" in header
    best = json.load(open(os.path.join(out, "best.json")))
    assert best["env_options"]["reward_weights"]["height"] == best["values"]["reward_weights.height"]
    assert best["config"]["entropy_coef"] == pytest.approx(best["values"]["entropy_coef"])
    policy = evaluate.load_policy(out, value={"reward_weights.height": 3, "entropy_coef": 0.01})
    assert policy.index == 3 and policy.env.reward_weights["height"] == 3.0
    assert policy.config.entropy_coef == pytest.approx(0.01)
    with pytest.raises(ValueError, match="varies env options"):
        evaluate.load_policies(out)  # the points' envs differ: one point at a time
    assert evaluate.load_policies(out, point=2).env.reward_weights["height"] == 3.0


def test_a_static_env_option_sweeps_as_separate_programs(tmp_path, capsys):
    out = str(tmp_path / "iters")
    summary = sweep.sweep("pendulum", TINY, {"solver_iterations": [10, 20]}, [0], out, progress=False)
    assert "separate compiled programs" in capsys.readouterr().out and summary["static"]
    for n in (10, 20):
        assert evaluate.load_policy(os.path.join(out, f"solver_iterations={n}")).env.mj_model.opt.iterations == n
