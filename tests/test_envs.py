"""The paper's task settings registered under the sb3_dcpu namespace."""

import gymnasium as gym
import numpy as np
import pytest

import sb3_dcpu  # noqa: F401  (registers the ids)
from sb3_dcpu import DCPU


@pytest.mark.parametrize(
    "env_id, horizon, obs_dim, action_dim",
    [
        ("sb3_dcpu/InvertedPendulumBalance-v0", 200, 4, 1),
        ("sb3_dcpu/InvertedPendulumSwingUp-v0", 200, 4, 1),
        ("sb3_dcpu/Pusher-v0", 150, 23, 7),
        ("sb3_dcpu/HalfCheetah-v0", 1000, 17, 6),
    ],
)
def test_task_spaces_and_horizon(env_id, horizon, obs_dim, action_dim):
    env = gym.make(env_id)
    assert env.observation_space.shape == (obs_dim,) and env.action_space.shape == (action_dim,)
    env.reset(seed=0)
    zero = np.zeros(action_dim, dtype=np.float32)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(zero)
        steps += 1
        if steps > horizon:
            break
    # With zero actions no task ends early except by its own termination rule.
    assert (steps == horizon and truncated) or terminated
    env.close()


def test_balance_reward_is_one_minus_action_penalty():
    env = gym.make("sb3_dcpu/InvertedPendulumBalance-v0")
    env.reset(seed=0)
    action = np.array([0.5], dtype=np.float32)
    _, reward, terminated, _, _ = env.step(action)
    assert not terminated
    assert reward == pytest.approx(1 - 0.001 * 0.25)


def test_swing_up_starts_hanging_down_and_never_terminates():
    env = gym.make("sb3_dcpu/InvertedPendulumSwingUp-v0")
    obs, _ = env.reset(seed=0)
    assert abs(obs[1] - np.pi) < 0.05
    _, reward, terminated, _, _ = env.step(np.zeros(1, dtype=np.float32))
    assert reward == pytest.approx(np.cos(np.pi), abs=0.01)
    total_terminated = terminated
    for _ in range(199):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        total_terminated |= terminated
    assert not total_terminated and truncated


def test_dcpu_picks_the_balance_termination():
    model = DCPU("MlpPolicy", "sb3_dcpu/InvertedPendulumBalance-v0", learning_starts=10, _init_setup_model=False)
    assert model.termination_fn.__name__ == "inverted_pendulum_termination"
