"""Faults survived: finite-value checks at the env boundary, atomic file writes, weight snapshots."""

import copy
import os
import pathlib
import re
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch as th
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


def atomic_write(path: pathlib.Path, write: Callable[[pathlib.Path], None]) -> None:
    """
    Write ``path`` through ``write(temporary_path)`` and rename it into place, so that a
    crash during the write never leaves a truncated file where the last good one was.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path.parent)
    temporary = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        write(temporary)
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


# The temporary files of atomic_write: ".<stem>.tmp<pid><suffix>".
_TEMPORARY = re.compile(r"\..+\.tmp(\d+)(\.[^.]*)?")


def remove_stale_temporaries(folder: pathlib.Path) -> list[pathlib.Path]:
    """
    Remove the temporary files that killed ``atomic_write`` calls left in ``folder`` (those of
    processes that are no longer running; a live process may still be writing its own).

    :param folder: The folder to clean.
    :return: The files removed.
    """
    removed = []
    for path in folder.glob(".*.tmp*"):
        match = _TEMPORARY.fullmatch(path.name)
        if match and path.is_file() and not _process_alive(int(match.group(1))):
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it runs, as another user
        pass
    return True


def with_suffix(path: str | pathlib.Path, suffix: str) -> pathlib.Path:
    """The file name SB3 writes for ``path``: ``suffix`` is added when the path has none."""
    path = pathlib.Path(path)
    return path if path.suffix else path.with_suffix(suffix)


class Snapshot:
    """
    The last good state of modules, optimizers and plain tensors, restored when an update diverges.

    :param objects: Modules and optimizers (``state_dict``/``load_state_dict``) or tensors.
    """

    def __init__(self, objects: list[Any]) -> None:
        self.objects = objects
        self.states = [
            obj.detach().clone() if isinstance(obj, th.Tensor) else copy.deepcopy(obj.state_dict()) for obj in objects
        ]

    def restore(self) -> None:
        with th.no_grad():
            for obj, state in zip(self.objects, self.states, strict=True):
                if isinstance(obj, th.Tensor):
                    obj.copy_(state)
                else:
                    obj.load_state_dict(state)


@contextmanager
def frozen(module: th.nn.Module) -> Iterator[None]:
    """
    ``module``'s parameters get no gradients inside the block (it is a constant of the loss);
    their ``requires_grad`` flags come back on leaving it, even through an exception or a Ctrl-C.

    :param module: The network to freeze.
    """
    flags = [param.requires_grad for param in module.parameters()]
    module.requires_grad_(False)
    try:
        yield
    finally:
        for param, flag in zip(module.parameters(), flags, strict=True):
            param.requires_grad_(flag)


@contextmanager
def evaluating(*modules: th.nn.Module) -> Iterator[None]:
    """
    ``modules`` in evaluation mode inside the block (batch-norm statistics are used, not
    updated), back in their previous modes on leaving it, even through an exception.

    :param modules: The networks to evaluate.
    """
    modes = [module.training for module in modules]
    for module in modules:
        module.train(False)
    try:
        yield
    finally:
        for module, mode in zip(modules, modes, strict=True):
            module.train(mode)


def all_finite(*tensors: th.Tensor) -> bool:
    return all(bool(th.isfinite(t).all()) for t in tensors)
