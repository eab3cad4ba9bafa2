"""Known termination functions of gymnasium's MuJoCo tasks (v5 observations).

Each function takes batched tensors ``(obs, action, next_obs)`` and returns a boolean
``[batch]`` tensor, True where ``next_obs`` ends the episode, exactly as the environment's
``terminated`` flag does with its default ``healthy_*`` ranges and
``exclude_current_positions_from_observation=True``.
"""

from collections.abc import Callable

import torch as th

TerminationFn = Callable[[th.Tensor, th.Tensor, th.Tensor], th.Tensor]


def _finite(x: th.Tensor) -> th.Tensor:
    return th.isfinite(x).all(dim=-1)


def hopper_termination(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    z, angle, state = next_obs[:, 0], next_obs[:, 1], next_obs[:, 1:]
    healthy = (state.abs() < 100).all(dim=-1) & (z > 0.7) & (angle.abs() < 0.2)
    return ~healthy


def walker2d_termination(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    z, angle = next_obs[:, 0], next_obs[:, 1]
    healthy = (z > 0.8) & (z < 2.0) & (angle > -1.0) & (angle < 1.0)
    return ~healthy


def ant_termination(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    z = next_obs[:, 0]
    healthy = _finite(next_obs) & (z >= 0.2) & (z <= 1.0)
    return ~healthy


def humanoid_termination(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    z = next_obs[:, 0]
    healthy = (z > 1.0) & (z < 2.0)
    return ~healthy


def inverted_pendulum_termination(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    healthy = _finite(next_obs) & (next_obs[:, 1].abs() <= 0.2)
    return ~healthy


def inverted_double_pendulum_termination(obs: th.Tensor, action: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
    # obs = [x, sin q1, sin q2, cos q1, cos q2, ...]; the tip height is 0.6 cos q1 + 0.6 cos(q1 + q2).
    sin1, sin2, cos1, cos2 = next_obs[:, 1], next_obs[:, 2], next_obs[:, 3], next_obs[:, 4]
    tip_height = 0.6 * cos1 + 0.6 * (cos1 * cos2 - sin1 * sin2)
    return tip_height <= 1.0


TERMINATION_FNS: dict[str, TerminationFn] = {
    "Hopper": hopper_termination,
    "Walker2d": walker2d_termination,
    "Ant": ant_termination,
    "Humanoid": humanoid_termination,
    "InvertedPendulum": inverted_pendulum_termination,
    "InvertedPendulumBalance": inverted_pendulum_termination,  # sb3_dcpu's balancing task
    "InvertedDoublePendulum": inverted_double_pendulum_termination,
}


def termination_fn_for(env_name: str | None) -> TerminationFn | None:
    """
    The known termination function for a gymnasium env name (``EnvSpec.name``, the id
    without namespace and version), or ``None`` for tasks that never terminate
    (HalfCheetah, Pusher, Pendulum, ...) and unknown tasks.
    """
    return TERMINATION_FNS.get(env_name or "")
