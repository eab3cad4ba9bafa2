"""The paper's task settings as gymnasium ids under the ``sb3_dcpu`` namespace.

Built on gymnasium's v5 MuJoCo environments with wrappers (no copies of their XML or code):

- ``sb3_dcpu/InvertedPendulumBalance-v0``: what the authors' code calls "inverted pendulum":
  the MuJoCo balancing task, reward ``1 - 0.001 ||a||^2`` while upright, horizon 200.
- ``sb3_dcpu/InvertedPendulumSwingUp-v0``: the swing-up the paper's text names: the pole
  starts hanging down, the hinge is unlimited, no termination, reward
  ``cos(theta) - 0.001 ||a||^2``, horizon 200. (``Pendulum-v1`` is another swing-up.)
- ``sb3_dcpu/Pusher-v0``: ``Pusher-v5`` with horizon 150 (its control cost is 0.1).
- ``sb3_dcpu/HalfCheetah-v0``: ``HalfCheetah-v5`` as it is (control cost 0.1, horizon 1000).
"""

from typing import Any

import gymnasium as gym

from sb3_dcpu.envs.wrappers import ControlCost, SwingUp

NAMESPACE = "sb3_dcpu"


# The inner env gets the task's horizon too: its own registered limit (Pusher-v5: 100) would
# otherwise end episodes before the outer one.
def _balance(**kwargs: Any) -> gym.Env:
    return ControlCost(gym.make("InvertedPendulum-v5", max_episode_steps=200, **kwargs), weight=0.001)


def _swing_up(**kwargs: Any) -> gym.Env:
    return SwingUp(gym.make("InvertedPendulum-v5", max_episode_steps=200, **kwargs), control_weight=0.001)


def _pusher(**kwargs: Any) -> gym.Env:
    return gym.make("Pusher-v5", max_episode_steps=150, **{"reward_control_weight": 0.1, **kwargs})


def _half_cheetah(**kwargs: Any) -> gym.Env:
    return gym.make("HalfCheetah-v5", max_episode_steps=1000, **{"ctrl_cost_weight": 0.1, **kwargs})


TASKS = {
    "InvertedPendulumBalance-v0": (_balance, 200),
    "InvertedPendulumSwingUp-v0": (_swing_up, 200),
    "Pusher-v0": (_pusher, 150),
    "HalfCheetah-v0": (_half_cheetah, 1000),
}


def register_envs() -> None:
    """Register the tasks (idempotent; done on ``import sb3_dcpu``)."""
    for name, (entry_point, horizon) in TASKS.items():
        env_id = f"{NAMESPACE}/{name}"
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry_point, max_episode_steps=horizon)
