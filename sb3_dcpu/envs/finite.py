"""The finite-value check at the env boundary: nothing non-finite reaches the replay buffer."""

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn


class VecCheckFinite(VecEnvWrapper):
    """
    Raise a ``ValueError`` at the first NaN or inf observation or reward, naming the step and
    the env, before it can reach the replay buffer (and from there the dynamics model).

    Warn once (``UserWarning``) at the first observation far outside the finite bounds of the
    observation space: more than :attr:`FAR` times the width of the bounds beyond them, a sign
    of a wrong space or wrong units rather than of rounding.

    :param venv: The vectorized env.
    """

    FAR = 10.0

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.num_steps = 0
        self._warned_out_of_bounds = False

    def reset(self) -> VecEnvObs:
        obs = self.venv.reset()
        self._check("observation", obs, "reset")
        self._check_bounds(obs, "reset")
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        self.num_steps += 1
        where = f"step {self.num_steps} (counted over this VecEnv's life)"
        self._check("observation", obs, where)
        self._check("reward", rewards, where)
        self._check_bounds(obs, where)
        for info in infos:
            if "terminal_observation" in info:
                self._check("terminal observation", info["terminal_observation"][None], where)
        return obs, rewards, dones, infos

    @staticmethod
    def _check(what: str, values: Any, where: str) -> None:
        array = np.asarray(values, dtype=np.float64)
        finite = np.isfinite(array.reshape(len(array), -1)).all(axis=1)
        if not finite.all():
            env_index = int(np.flatnonzero(~finite)[0])
            raise ValueError(
                f"The env returned a non-finite {what} at {where}, env index {env_index}: {array[env_index]}. "
                "DCPU stops here so that the replay buffer and the dynamics model stay clean: fix the env, or wrap "
                "it to replace or clip such values (for example gymnasium.wrappers.TransformObservation)."
            )

    def _check_bounds(self, obs: Any, where: str) -> None:
        space = self.observation_space
        if self._warned_out_of_bounds or not isinstance(space, spaces.Box):
            return
        low, high = space.low.astype(np.float64), space.high.astype(np.float64)
        bounded = np.isfinite(low) & np.isfinite(high)
        if not bounded.any():
            return
        margin = self.FAR * (high - low)
        array = np.asarray(obs, dtype=np.float64).reshape(len(obs), -1)
        far = bounded & ((array < low - margin) | (array > high + margin))
        if far.any():
            env_index, dim = (int(i[0]) for i in np.nonzero(far))
            self._warned_out_of_bounds = True
            warnings.warn(
                f"The env returned an observation far outside its observation space at {where}, env index {env_index}: "
                f"dimension {dim} is {array[env_index, dim]:g}, the bounds are [{low[dim]:g}, {high[dim]:g}]. DCPU "
                "trains on it, but check the env's observation_space (or its units). This warning is shown once.",
                UserWarning,
                stacklevel=2,
            )
