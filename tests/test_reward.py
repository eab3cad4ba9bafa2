"""The known reward functions against each environment's own reward on real transitions."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th

import sb3_dcpu  # noqa: F401 (registers the sb3_dcpu tasks)
from sb3_dcpu.dynamics.reward import REWARD_FNS, reward_fn_for

ENV_IDS = {
    "Pendulum": "Pendulum-v1",
    "InvertedPendulum": "InvertedPendulum-v5",
    "InvertedPendulumBalance": "sb3_dcpu/InvertedPendulumBalance-v0",
    "InvertedPendulumSwingUp": "sb3_dcpu/InvertedPendulumSwingUp-v0",
    "Pusher": "Pusher-v5",
    "Reacher": "Reacher-v5",
    "MountainCarContinuous": "MountainCarContinuous-v0",
}
# Rewards with a branch that the transitions must take for the comparison to cover it.
BRANCH_TAKEN = {
    "InvertedPendulum": lambda rewards: bool((rewards == 0).any()),  # a step that ends the episode
    "InvertedPendulumBalance": lambda rewards: bool((rewards < 0.5).any()),
    "MountainCarContinuous": lambda rewards: bool((rewards > 50).any()),  # the goal bonus
}


def test_every_known_reward_is_tested():
    assert set(ENV_IDS) == set(REWARD_FNS)


@pytest.mark.parametrize("name", sorted(ENV_IDS))
def test_known_reward_matches_the_env(name):
    env = gym.make(ENV_IDS[name])
    assert env.spec is not None and reward_fn_for(env.spec.name) is REWARD_FNS[name]
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    rows = []
    for step in range(300):
        if name == "MountainCarContinuous":  # full force along the velocity pumps the car up to the goal
            action = np.where(obs[1:2] >= 0, env.action_space.high, env.action_space.low)
        else:  # random actions, with stretches of full force so that the pendulums fall
            action = env.action_space.sample() if step % 50 < 40 else env.action_space.high * np.sign(rng.normal())
        next_obs, reward, terminated, truncated, _ = env.step(action)
        rows.append((obs, action, next_obs, reward))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    obs_t, actions, next_obs_t, rewards = (
        th.as_tensor(np.array(column), dtype=th.float64) for column in zip(*rows, strict=True)
    )
    predicted = REWARD_FNS[name](obs_t, actions, next_obs_t)
    assert predicted.shape == rewards.shape
    assert float((predicted - rewards).abs().max()) <= 1e-5
    assert BRANCH_TAKEN.get(name, lambda _: True)(rewards)


@pytest.mark.parametrize("name", ["HalfCheetah", "Hopper", "Walker2d", "Ant", "InvertedDoublePendulum"])
def test_inexact_rewards_stay_learned(name):
    assert reward_fn_for(name) is None
