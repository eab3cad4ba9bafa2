"""Model fits in a worker thread, off the critical path of the policy procedures."""

import copy
from concurrent.futures import Future, ThreadPoolExecutor

import torch as th

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.trainer import FitStats, ModelTrainer


def copy_fitted_state(source: DynamicsEnsemble, target: DynamicsEnsemble) -> None:
    """Copy every parameter and buffer (the elites and the fitted flag included) of ``source`` into ``target``."""
    with th.no_grad():
        for tensor, into in zip(source.parameters(), target.parameters(), strict=True):
            into.copy_(tensor)
        for tensor, into in zip(source.buffers(), target.buffers(), strict=True):
            into.copy_(tensor)


class BackgroundFit:
    """
    Fits a private copy of the dynamics ensemble in a worker thread while the policy
    procedures roll out the live one; the fitted weights replace the live ones when the fit is
    collected, at the next refit, so the model in use is one refit behind the synchronous
    schedule.

    The result does not depend on timing: the worker fits its own copy of the trainer
    (ensemble and optimizer, warm-started from its previous fit) on data copied at submission,
    with a generator seeded from the caller's torch RNG, and the live ensemble changes only in
    :meth:`collect`, which waits for the fit if it is still running. With one intra-op thread
    torch runs each op on the thread that calls it, so the fit takes a second core where there
    is one.
    """

    def __init__(self) -> None:
        self._executor: ThreadPoolExecutor | None = None
        self._shadow: ModelTrainer | None = None
        self._pending: Future[FitStats] | None = None

    @property
    def pending(self) -> bool:
        """Whether a fit was submitted and not collected yet."""
        return self._pending is not None

    def submit(
        self,
        trainer: ModelTrainer,
        obs: th.Tensor,
        actions: th.Tensor,
        next_obs: th.Tensor,
        rewards: th.Tensor,
        holdout: th.Tensor | None = None,
    ) -> None:
        """
        Start a fit of the private copy of ``trainer`` (made at the first submission) on a copy
        of the given transitions (the arguments of :meth:`ModelTrainer.fit`), which the caller
        may change meanwhile.
        """
        if self._pending is not None:
            raise RuntimeError("collect() the running model fit before submitting another.")
        if self._shadow is None:
            self._shadow = copy.deepcopy(trainer)
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dcpu-model-fit")
        data = [t.clone() for t in (obs, actions, next_obs, rewards)]
        holdout = None if holdout is None else holdout.clone()
        seed = int(th.randint(2**62, (1,)))  # drawn here, on the caller's stream, at a fixed point
        generator = th.Generator(device=obs.device).manual_seed(seed)
        self._pending = self._executor.submit(self._shadow.fit, *data, holdout=holdout, generator=generator)

    def collect(self, live: ModelTrainer) -> FitStats | None:
        """
        Wait for the submitted fit, copy the fitted ensemble and its optimizer's state into
        ``live`` (what the policy procedures use, and what is saved) and return the fit's
        statistics (``None`` if nothing was submitted). A fit that raised raises here, ``live``
        unchanged.
        """
        if self._pending is None:
            return None
        future, self._pending = self._pending, None
        stats = future.result()
        assert self._shadow is not None
        copy_fitted_state(self._shadow.model, live.model)
        # A copy: load_state_dict keeps the given tensors, which the next fit changes in place
        # while the live trainer is saved.
        live.optimizer.load_state_dict(copy.deepcopy(self._shadow.optimizer.state_dict()))
        return stats

    def reset(self) -> None:
        """Drop the running fit and the private copy: the live ensemble got other weights (loaded ones)."""
        self.close()
        self._shadow = None

    def close(self) -> None:
        """Wait for a running fit (its result is dropped) and stop the worker thread."""
        if self._pending is not None:
            self._pending.exception()  # waits; the error of a dropped fit is nobody's to handle
            self._pending = None
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None
