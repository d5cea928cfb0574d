"""One tiny config shared by the learner tests, so that their programs compile once."""

from ppo_mjx.config import PPOConfig

TINY = PPOConfig(
    num_envs=8,
    rollout_length=16,
    num_epochs=2,
    num_minibatches=2,
    total_steps=8 * 16 * 4,
    policy_hidden=(16,),
    value_hidden=(16,),
)
