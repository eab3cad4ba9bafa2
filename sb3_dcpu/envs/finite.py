"""The finite-value check at the env boundary: nothing non-finite reaches the replay buffer."""

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecCheckNan, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

# The singular names of what VecCheckNan checks, for the error messages.
_WHAT = {"actions": "action", "observations": "observation", "rewards": "reward", "dones": "done"}
_ENV_FIX = "fix the env, or wrap it to replace or clip such values (for example gymnasium.wrappers.TransformObservation)"


class VecCheckFinite(VecCheckNan):
    """
    SB3's ``VecCheckNan`` raising a ``ValueError`` at the first NaN or inf action, observation
    (terminal observations included) or reward, with a message naming the step, the env and
    the fix, before the value can reach the replay buffer (and from there the dynamics model).

    Warn once (``UserWarning``) at the first observation far outside the finite bounds of the
    observation space: more than :attr:`FAR` times the width of the bounds beyond them, a sign
    of a wrong space or wrong units rather than of rounding.

    :param venv: The vectorized env.
    """

    FAR = 10.0

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv, raise_exception=True, check_inf=True)
        self.num_steps = 0
        self._warned_out_of_bounds = False

    def reset(self) -> VecEnvObs:
        obs = super().reset()
        self._check_bounds(obs, "reset")
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        self.num_steps += 1  # before VecCheckNan's check, whose message names the step
        obs, rewards, dones, infos = super().step_wait()
        where = self._where("step_wait")
        self._check_bounds(obs, where)
        ended = [i for i, info in enumerate(infos) if "terminal_observation" in info]
        if ended:
            terminal = np.stack([infos[i]["terminal_observation"] for i in ended])
            self._raise_if_nonfinite("terminal observation", terminal, where, env_indices=ended)
        return obs, rewards, dones, infos

    def _check_val(self, event: str, **kwargs: Any) -> None:
        # VecCheckNan's one check of every event (the actions at step_async, the observations and
        # rewards at step_wait and reset), raising with DCPU's message instead of its own.
        for name, values in kwargs.items():
            self._raise_if_nonfinite(_WHAT.get(name, name), values, self._where(event))

    def _where(self, event: str) -> str:
        if event == "reset":
            return "reset"
        step = self.num_steps + (event == "step_async")  # the actions of the step about to be taken
        return f"step {step} (counted over this VecEnv's life)"

    @staticmethod
    def _raise_if_nonfinite(what: str, values: Any, where: str, env_indices: list[int] | None = None) -> None:
        """
        :param what: What ``values`` are, for the message.
        :param values: One row per env (or per env of ``env_indices``).
        :param where: When they were seen, for the message.
        :param env_indices: The env of each row (``None``: row ``i`` is env ``i``).
        """
        array = np.asarray(values, dtype=np.float64)
        finite = np.isfinite(array.reshape(len(array), -1)).all(axis=1)
        if finite.all():
            return
        row = int(np.flatnonzero(~finite)[0])
        env_index = row if env_indices is None else env_indices[row]
        source, fix = f"returned a non-finite {what}", _ENV_FIX
        if what == "action":
            source, fix = "was given a non-finite action", "check the policy (or the actions passed to step)"
        raise ValueError(
            f"The env {source} at {where}, env index {env_index}: {array[row]}. DCPU stops here so that the "
            f"replay buffer and the dynamics model stay clean: {fix}."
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
