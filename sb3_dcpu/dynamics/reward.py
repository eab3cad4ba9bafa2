"""Known reward functions of gymnasium tasks whose reward is an exact function of ``(obs, action, next_obs)``.

Each function takes batched tensors (env-scale actions) and returns the reward ``[batch]``
exactly as the environment computes it with its default weights. Tasks whose reward needs
what the observation leaves out are not here and keep the learned reward: HalfCheetah,
Hopper, Walker2d, Ant and Humanoid reward the x-velocity of a finite difference of the
excluded x position (not the observed ``qvel``). InvertedDoublePendulum's (the tip's position
through the poles' geometry, velocities the observation clips) is not implemented.
"""

from collections.abc import Callable

import torch as th

RewardFn = Callable[[th.Tensor, th.Tensor, th.Tensor], th.Tensor]


def pendulum_reward(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    # Pendulum-v1 costs the state before the step: obs = [cos th, sin th, thdot]; the torque is clipped to [-2, 2].
    theta = th.atan2(obs[:, 1], obs[:, 0])  # already in [-pi, pi]: gymnasium's angle_normalize
    torque = action[:, 0].clamp(-2.0, 2.0)
    return -(theta**2 + 0.1 * obs[:, 2] ** 2 + 0.001 * torque**2)


def inverted_pendulum_reward(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    # InvertedPendulum-v5: 1 while the pole stays within 0.2 rad (the reward stops with termination).
    healthy = th.isfinite(next_obs).all(dim=-1) & (next_obs[:, 1].abs() <= 0.2)
    return healthy.to(next_obs.dtype)


def inverted_pendulum_balance_reward(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    # sb3_dcpu/InvertedPendulumBalance-v0: InvertedPendulum-v5's reward minus 0.001 ||a||^2.
    return inverted_pendulum_reward(obs, action, next_obs) - 0.001 * (action**2).sum(dim=-1)


def inverted_pendulum_swing_up_reward(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    # sb3_dcpu/InvertedPendulumSwingUp-v0: cos of the pole's angle after the step minus 0.001 ||a||^2.
    return th.cos(next_obs[:, 1]) - 0.001 * (action**2).sum(dim=-1)


def pusher_reward(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    # Pusher-v5, after the physics step: next_obs[14:17] the arm's tip, [17:20] the object, [20:23] the goal.
    tip, target, goal = next_obs[:, 14:17], next_obs[:, 17:20], next_obs[:, 20:23]
    near = th.linalg.vector_norm(target - tip, dim=-1)
    dist = th.linalg.vector_norm(target - goal, dim=-1)
    return -dist - 0.5 * near - 0.1 * (action**2).sum(dim=-1)


def reacher_reward(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    # Reacher-v5, after the physics step: next_obs[8:11] is fingertip - target.
    return -th.linalg.vector_norm(next_obs[:, 8:11], dim=-1) - (action**2).sum(dim=-1)


def mountain_car_continuous_reward(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    # MountainCarContinuous-v0: +100 on reaching the goal (position >= 0.45, velocity >= 0), minus 0.1 a^2.
    goal = (next_obs[:, 0] >= 0.45) & (next_obs[:, 1] >= 0.0)
    return 100.0 * goal.to(next_obs.dtype) - 0.1 * action[:, 0] ** 2


REWARD_FNS: dict[str, RewardFn] = {
    "Pendulum": pendulum_reward,
    "InvertedPendulum": inverted_pendulum_reward,
    "InvertedPendulumBalance": inverted_pendulum_balance_reward,
    "InvertedPendulumSwingUp": inverted_pendulum_swing_up_reward,
    "Pusher": pusher_reward,
    "Reacher": reacher_reward,
    "MountainCarContinuous": mountain_car_continuous_reward,
}


def reward_fn_for(env_name: str | None) -> RewardFn | None:
    """
    The known reward function for a gymnasium env name (``EnvSpec.name``), or ``None`` where
    the reward is not an exact function of the transition (the ensemble then learns it).
    """
    return REWARD_FNS.get(env_name or "")
