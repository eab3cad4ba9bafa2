"""Wrappers that turn gymnasium's MuJoCo tasks into the paper's task settings."""

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


class ControlCost(gym.Wrapper):
    """
    Subtract ``weight * ||a||^2`` from the reward.

    :param env: The wrapped env.
    :param weight: The action penalty.
    """

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = weight

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        cost = self.weight * float(np.sum(np.square(action)))
        info["control_cost"] = cost
        return obs, float(reward) - cost, terminated, truncated, info


class SwingUp(gym.Wrapper):
    """
    InvertedPendulum as a swing-up: the pole starts hanging down (angle pi, small noise), its
    hinge limit is lifted, the env never terminates, and the reward is
    ``cos(angle) - control_weight * ||a||^2``.

    :param env: ``InvertedPendulum-v5``.
    :param control_weight: The action penalty.
    :param noise: Scale of the uniform noise on the initial state.
    """

    def __init__(self, env: gym.Env, control_weight: float = 0.001, noise: float = 0.01) -> None:
        super().__init__(env)
        self.control_weight = control_weight
        self.noise = noise
        mujoco_env = env.unwrapped
        hinge = mujoco_env.model.joint("hinge").id  # type: ignore[attr-defined]
        mujoco_env.model.jnt_limited[hinge] = 0  # type: ignore[attr-defined]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        self.env.reset(seed=seed, options=options)
        env = self.env.unwrapped
        rng = env.np_random  # type: ignore[attr-defined]
        qpos = np.array([0.0, np.pi]) + rng.uniform(-self.noise, self.noise, size=2)
        qvel = rng.uniform(-self.noise, self.noise, size=2)
        env.set_state(qpos, qvel)  # type: ignore[attr-defined]
        return env._get_obs(), {}  # type: ignore[attr-defined]

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, _, _, truncated, info = self.env.step(action)
        reward = float(np.cos(obs[1])) - self.control_weight * float(np.sum(np.square(action)))
        return obs, reward, False, truncated, info
