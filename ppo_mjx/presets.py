"""Named presets: an env with its options plus PPOConfig overrides.

Mapping of the reports' tables onto PPOConfig (documented once, used everywhere):

skrl / Isaac Lab (report 1):  rollouts -> rollout_length, learning_epochs -> num_epochs,
  mini_batches -> num_minibatches, learning_rate -> learning_rate,
  KLAdaptiveLR(kl_threshold) -> lr_schedule="kl_adaptive", kl_target, discount_factor -> gamma,
  lambda -> gae_lambda, ratio_clip -> clip_ratio, value_clip -> value_clip,
  grad_norm_clip -> max_grad_norm, entropy_loss_scale -> entropy_coef,
  value_loss_scale -> value_coef, rewards_shaper_scale -> reward_scale,
  state/value_preprocessor RunningStandardScaler -> normalize_obs / normalize_value,
  kl_threshold (early stop, 0 = off) -> kl_threshold, models [64, 64] ELU -> *_hidden, activation.
Unity ML-Agents (report 2):  beta -> entropy_coef, epsilon -> clip_ratio, lambd -> gae_lambda,
  time_horizon -> rollout_length, buffer_size -> num_envs * rollout_length,
  batch_size -> minibatch size = buffer_size / num_minibatches, num_epoch -> num_epochs,
  learning_rate_schedule linear (ML-Agents default) -> lr_schedule="linear",
  normalize false (ML-Agents default) -> normalize_obs=False, 3 x 128 layers -> hidden (128,)*3.
  Unity fields the report does not give take ML-Agents defaults (num_epoch 3, gamma 0.99,
  lambd 0.95, batch 1024 / buffer 10240 for the pendulum).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ppo_mjx.config import PPOConfig


@dataclasses.dataclass(frozen=True)
class Preset:
    env: str
    config: dict[str, Any]
    env_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    description: str = ""

    def build_config(self, **overrides) -> PPOConfig:
        return PPOConfig().with_overrides({**self.config, **overrides})


_SKRL_COMMON = dict(
    gamma=0.99,
    gae_lambda=0.95,
    clip_ratio=0.2,
    value_clip=0.2,
    max_grad_norm=1.0,
    normalize_obs=True,
    normalize_value=True,
    lr_schedule="kl_adaptive",
    kl_target=0.01,
    kl_threshold=0.0,
    rollout_length=24,
    num_minibatches=4,
    activation="elu",
    bootstrap_truncation=False,
)
SKRL_REACH = dict(
    _SKRL_COMMON,
    num_epochs=5,
    learning_rate=1e-3,
    entropy_coef=0.01,
    value_coef=1.0,
    reward_scale=1.0,
    policy_hidden=(64, 64),
    value_hidden=(64, 64),
)
SKRL_LIFT = dict(
    _SKRL_COMMON,
    num_epochs=8,
    learning_rate=1e-4,
    entropy_coef=0.001,
    value_coef=2.0,
    reward_scale=0.01,
    policy_hidden=(256, 128, 64),
    value_hidden=(256, 128, 64),
)

_BIPED_GPU = dict(
    num_envs=4096,
    rollout_length=32,
    num_minibatches=8,
    num_epochs=4,
    learning_rate=3e-4,
    entropy_coef=1e-3,
    gamma=0.99,
    gae_lambda=0.95,
    total_steps=200_000_000,
    bootstrap_truncation=True,
    policy_hidden=(128, 128, 128),
    value_hidden=(128, 128, 128),
)
# biped_gait's reward table: the gait terms of envs/biped.py weighed against the report's terms
BIPED_GAIT_WEIGHTS = {
    "forward_velocity": 0.0,
    "alive": 1.0,
    "ctrl_cost": -1e-3,
    "speed_in_band": 1.0,
    "torso_upright": 0.5,
    "cop_centered": 0.5,
    "mechanical_power": -1e-3,
    "foot_air_time": 1.0,
}
_UNITY_PENDULUM = dict(
    rollout_length=64,
    num_envs=160,
    num_minibatches=10,
    num_epochs=3,
    gamma=0.99,
    gae_lambda=0.95,
    lr_schedule="linear",
    normalize_obs=False,
    normalize_value=False,
    value_clip=0.2,
    max_grad_norm=0.0,
    policy_hidden=(128, 128, 128),
    value_hidden=(128, 128, 128),
    activation="tanh",
)

PRESETS: dict[str, Preset] = {
    "demo": Preset(
        "pendulum",
        dict(
            num_envs=64,
            rollout_length=32,
            total_steps=64 * 32 * 60,
            learning_rate=1e-3,
            num_epochs=5,
            num_minibatches=4,
            policy_hidden=(64, 64),
            value_hidden=(64, 64),
        ),
        description="CPU demo: pendulum at 0.1 kg, ~1 minute",
    ),
    "pendulum_pump": Preset(
        "pendulum",
        {"value_target_clip": 0.0},
        env_options={"mass": 0.5},
        description="the default sweep (`python -m experiments.sweep gamma`): the pendulum at "
        "0.5 kg, above its 0.204 kg lift threshold, so the swing-up must pump "
        "energy; PPOConfig defaults but value targets not clipped (with skrl's clip "
        "at 5, 3 of 6 γ = 0.99 runs' value scaler ran away to NaN; docs/lab) "
        "(the γ grid of 5 x 3 seeds: ~7 min on 2 CPU cores)",
    ),
    "pendulum_orange": Preset(
        "pendulum",
        dict(_UNITY_PENDULUM, learning_rate=3e-4, entropy_coef=0.005, clip_ratio=0.2, total_steps=2_000_000),
        description="Unity report, pendulum 'orange': lr 3e-4, beta 0.005, epsilon 0.2",
    ),
    "pendulum_blue": Preset(
        "pendulum",
        dict(_UNITY_PENDULUM, learning_rate=3e-5, entropy_coef=0.01, clip_ratio=0.1, total_steps=2_000_000),
        description="Unity report, pendulum 'blue': lr 3e-5, beta 0.01, epsilon 0.1",
    ),
    "pendulum_gpu": Preset(
        "pendulum",
        dict(
            num_envs=2048,
            rollout_length=32,
            num_minibatches=8,
            num_epochs=4,
            learning_rate=1e-3,
            entropy_coef=0.005,
            total_steps=20_000_000,
            policy_hidden=(128, 128, 128),
            value_hidden=(128, 128, 128),
        ),
        description="GPU pendulum, 2048 envs",
    ),
    "biped_red": Preset(
        "biped",
        dict(
            rollout_length=64,
            num_envs=8,
            num_minibatches=16,
            num_epochs=3,
            clip_ratio=0.25,
            gamma=0.99,
            gae_lambda=0.93,
            learning_rate=6e-5,
            entropy_coef=2e-4,
            lr_schedule="linear",
            normalize_obs=False,
            normalize_value=False,
            max_grad_norm=0.0,
            total_steps=5_000_000,
            policy_hidden=(128, 128, 128),
            value_hidden=(128, 128, 128),
            activation="tanh",
        ),
        description="Unity report, biped 'red': batch 32, buffer 512, horizon 64, eps 0.25, "
        "gamma 0.99, lambda 0.93, lr 6e-5, beta 2e-4",
    ),
    "biped_gpu": Preset("biped", _BIPED_GPU, description="GPU biped, 4096 envs"),
    "biped_gait": Preset(
        "biped",
        _BIPED_GPU,
        env_options={"reward_weights": BIPED_GAIT_WEIGHTS},
        description="GPU biped rewarded for a walk rather than distance: forward_velocity off; "
        "speed_in_band (0.8-1.5 m/s; DMC walker's move tolerance), torso_upright "
        "(DMC walker), cop_centered (the Unity report's ideal-ZMP suggestion), "
        "mechanical_power (the report's torque penalty, as energy), foot_air_time "
        "(legged_gym's feet_air_time, 0.3 s target); alive and ctrl_cost as the "
        "report's reward",
    ),
    # Isaac Lab's skrl agents: 4096 envs, trainer timesteps 24,000 (reach) / 36,000 (lift).
    "reach_skrl": Preset(
        "franka_reach",
        dict(SKRL_REACH, num_envs=4096, total_steps=4096 * 24_000),
        description="Isaac Lab skrl Reach hyperparameters and budget, 4096 envs",
    ),
    "lift_skrl": Preset(
        "franka_lift",
        dict(SKRL_LIFT, num_envs=4096, total_steps=4096 * 36_000),
        description="Isaac Lab skrl Lift hyperparameters and budget, 4096 envs",
    ),
    # The acceptance runs (experiments.acceptance): budgets sized so that a wall-clock cap
    # (5 / 20 min), not the step count, ends the run on an H100.
    # Reach tuned away from skrl's values: gamma 0.99 -> 0.95, entropy 0.01 -> 0.001,
    # [64, 64] -> [256, 128, 64], and Isaac Lab's reward curriculum on. Evidence
    # (docs/results.md, CPU probes at 128 envs, one seed each, deterministic success at
    # 3.7M / 9.8M env steps): skrl's values 0.22 / 0.50; gamma and entropy 0.49 / 0.64;
    # with the larger networks 0.45 / 0.77; with the curriculum too 0.71 / 0.77.
    "reach_gpu": Preset(
        "franka_reach",
        dict(
            SKRL_REACH,
            num_envs=4096,
            total_steps=4096 * 24 * 4000,
            gamma=0.95,
            entropy_coef=0.001,
            policy_hidden=(256, 128, 64),
            value_hidden=(256, 128, 64),
        ),
        env_options={
            "curriculum": True,
            "target_quat_flip_yaw": 0.85,
            "reward_weights": {"end_effector_orientation_track_fine": 0.1},
        },
        description="GPU reach: skrl hyperparameters with gamma 0.95, entropy 0.001, "
        "[256, 128, 64] networks, the reward curriculum, the target "
        "quaternion's sign flip at yaw 0.85 and the orientation fine term "
        "(weight 0.1), 4096 envs, 393M steps",
    ),
    "lift_gpu": Preset(
        "franka_lift",
        dict(SKRL_LIFT, num_envs=4096, total_steps=4096 * 24 * 12_000),
        description="GPU lift: skrl hyperparameters, 4096 envs, 1.18B steps",
    ),
    "reach_budget": Preset(
        "franka_reach",
        dict(SKRL_REACH, num_envs=50, rollout_length=24, num_minibatches=4, total_steps=50 * 20_000),
        description="Report 1 budget: 50 envs x 20,000 steps, skrl hyperparameters",
    ),
    "lift_budget": Preset(
        "franka_lift",
        dict(SKRL_LIFT, num_envs=50, rollout_length=24, num_minibatches=4, total_steps=50 * 70_000),
        description="Report 1 budget: 50 envs x 70,000 steps, skrl hyperparameters",
    ),
}


def get(name: str) -> Preset:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; presets are {sorted(PRESETS)}")
    return PRESETS[name]
