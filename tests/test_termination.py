import gymnasium as gym
import numpy as np
import pytest
import torch as th

import sb3_dcpu  # noqa: E402,F401  (registers sb3_dcpu/InvertedPendulumBalance-v0)
from sb3_dcpu.dynamics.termination import TERMINATION_FNS, termination_fn_for

# gymnasium's v5 task for each name; the package's own balancing task for its alias.
ENV_IDS = {name: f"{name}-v5" for name in TERMINATION_FNS} | {"InvertedPendulumBalance": "sb3_dcpu/InvertedPendulumBalance-v0"}


@pytest.mark.parametrize("env_name", sorted(TERMINATION_FNS))
def test_termination_fn_matches_the_env(env_name):
    """On random-action rollouts the function reproduces the env's ``terminated`` flag."""
    env = gym.make(ENV_IDS[env_name])
    fn = termination_fn_for(env_name)
    rng = np.random.default_rng(0)
    obs_list, next_list, terminated_list = [], [], []
    obs, _ = env.reset(seed=0)
    for _ in range(600):
        action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        next_obs, _, terminated, truncated, _ = env.step(action)
        obs_list.append(obs)
        next_list.append(next_obs)
        terminated_list.append(terminated)
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    obs_t = th.as_tensor(np.array(obs_list), dtype=th.float32)
    next_t = th.as_tensor(np.array(next_list), dtype=th.float32)
    predicted = fn(obs_t, th.zeros(len(obs_t), 1), next_t).numpy()
    expected = np.array(terminated_list)
    assert expected.any(), "the test rollouts should include terminations"
    np.testing.assert_array_equal(predicted, expected)


@pytest.mark.parametrize("env_name", ["HalfCheetah", "Pusher", "Pendulum", None])
def test_tasks_without_termination(env_name):
    assert termination_fn_for(env_name) is None
