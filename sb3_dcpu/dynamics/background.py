"""Model fits in a worker thread, off the critical path of the policy procedures."""

import copy
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import torch as th

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble

FitFn = Callable[[DynamicsEnsemble, th.Generator], dict[str, Any]]
"""Fits the ensemble it is given on data bound in advance, drawing its randomness from the generator."""


def copy_fitted_state(source: DynamicsEnsemble, target: DynamicsEnsemble) -> None:
    """Copy every parameter and buffer (elites and the fitted flag included) of ``source`` into ``target``."""
    with th.no_grad():
        for tensor, into in zip(source.parameters(), target.parameters(), strict=True):
            into.copy_(tensor)
        for tensor, into in zip(source.buffers(), target.buffers(), strict=True):
            into.copy_(tensor)


class BackgroundFit:
    """
    Fits a private copy of the dynamics ensemble in a worker thread while the policy
    procedures roll out the live one; the fitted weights replace the live ones at the next
    refit, so the model in use is one refit behind the synchronous schedule.

    The result does not depend on timing: the worker fits its own copy (warm-started from its
    previous fit, with its own optimizer state) on data copied at submission, with a generator
    seeded from the caller's torch RNG, and the live ensemble changes only in :meth:`collect`,
    which waits for the fit if it is still running. Torch runs each op on the thread that calls
    it when it has one intra-op thread, so the fit takes a second core where there is one.
    """

    def __init__(self) -> None:
        self._executor: ThreadPoolExecutor | None = None
        self._shadow: DynamicsEnsemble | None = None
        self._pending: Future[dict[str, Any]] | None = None

    @property
    def pending(self) -> bool:
        """Whether a fit was submitted and not collected yet."""
        return self._pending is not None

    def submit(self, live: DynamicsEnsemble, fit: FitFn) -> None:
        """
        Start ``fit`` on the private copy (made from ``live`` at the first submission).

        :param live: The ensemble the policy procedures use.
        :param fit: The fit, its data already copied (the replay buffer keeps changing meanwhile).
        """
        if self._pending is not None:
            raise RuntimeError("collect() the running model fit before submitting another.")
        if self._shadow is None:
            self._shadow = copy.deepcopy(live)
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dcpu-model-fit")
        seed = int(th.randint(2**62, (1,)))  # drawn here, on the caller's stream, at a fixed point
        generator = th.Generator(device=live.input_mean.device).manual_seed(seed)
        self._pending = self._executor.submit(fit, self._shadow, generator)

    def collect(self, live: DynamicsEnsemble) -> dict[str, Any] | None:
        """
        Wait for the submitted fit, copy its weights into ``live`` and return its statistics
        (``None`` if nothing was submitted). A fit that raised raises here, ``live`` unchanged.
        """
        if self._pending is None:
            return None
        future, self._pending = self._pending, None
        stats = future.result()
        assert self._shadow is not None
        copy_fitted_state(self._shadow, live)
        return stats

    def reset(self) -> None:
        """Drop the running fit and the private copy: the live ensemble was replaced (loaded weights)."""
        self.close()
        self._shadow = None

    def close(self) -> None:
        """Wait for a running fit (its result is dropped) and stop the worker thread."""
        if self._pending is not None:
            self._pending.exception()  # waits; an error of a dropped fit is not the caller's
            self._pending = None
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None
