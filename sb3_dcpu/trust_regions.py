"""KL trust regions of DCPU's two policy procedures, as SB3 callbacks.

A trust region constrains ``E_s[KL(new(·|s) || reference(·|s))] <= eta`` through a
Lagrangian: the actor loss gets ``lambda * KL`` and the dual variable ``lambda`` follows
projected gradient ascent on ``lambda * (KL - eta)`` (log-parameterized, as SAC's entropy
coefficient, so it stays positive).

Each trust region is a :class:`~stable_baselines3.common.callbacks.BaseCallback`: DCPU adds
its two trust regions to the callbacks of :meth:`~sb3_dcpu.DCPU.learn`, so a new rule for
the threshold is written the way any SB3 callback is (override :meth:`TrustRegion.current_eta`
or any hook such as ``_on_rollout_end``), and they log to the SB3 logger.
"""

from collections.abc import Callable
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger

# Attributes bound while training that must not be pickled with the hyperparameters.
_RUNTIME_ATTRIBUTES = ("model", "parent", "locals", "globals")


class TrustRegion(BaseCallback):
    """
    Base class: a KL trust region with its own dual variable.

    :param init_lambda: Initial value of the dual variable.
    :param verbose: Verbosity level.
    """

    name: str = "trust_region"

    def __init__(self, init_lambda: float = 1.0, verbose: int = 0) -> None:
        super().__init__(verbose)
        if init_lambda <= 0:
            raise ValueError(f"init_lambda={init_lambda!r} must be > 0.")
        self.init_lambda = init_lambda
        self.model = None  # type: ignore[assignment]  # bound by init_callback
        self.log_lambda: th.Tensor | None = None
        self.dual_optimizer: th.optim.Optimizer | None = None
        self._kls: list[float] = []

    # -------------------------------------------------------------- set up by DCPU
    def setup(self, name: str, device: th.device, dual_learning_rate: float) -> None:
        """Create the dual variable and its optimizer (called by ``DCPU._setup_model``)."""
        self.name = name
        if self.constrained:
            self.log_lambda = th.log(th.full((1,), float(self.init_lambda), device=device)).requires_grad_(True)
            # One tensor: the plain loop steps it in half the time of the foreach kernels.
            self.dual_optimizer = th.optim.Adam([self.log_lambda], lr=dual_learning_rate, foreach=False)

    @property
    def constrained(self) -> bool:
        """Whether this trust region constrains the update at all."""
        return True

    def current_eta(self) -> float | None:
        """The threshold for the coming update; ``None`` means unconstrained."""
        raise NotImplementedError

    def observe_uncertainty(self, omega: float) -> None:
        """
        Take the width of the confidence set measured along the procedure's rollouts (what an
        uncertainty-dependent threshold follows; the others ignore it).
        """

    def state_objects(self) -> list[Any]:
        """The dual variable and its optimizer (what an update changes here), if constrained."""
        return [obj for obj in (self.log_lambda, self.dual_optimizer) if obj is not None]

    # -------------------------------------------------------------- used by the update
    @property
    def lambda_(self) -> float:
        return 0.0 if self.log_lambda is None else float(self.log_lambda.detach().exp())

    def penalty(self, kl: th.Tensor) -> th.Tensor:
        """The Lagrangian term added to the actor loss (the dual variable is a constant here)."""
        if self.log_lambda is None:
            return kl.new_zeros(())
        return self.log_lambda.detach().exp() * kl

    def update_dual(self, kl: th.Tensor) -> None:
        """One ascent step on ``lambda * (KL - eta)``: lambda rises while KL exceeds eta."""
        self._kls.append(float(kl.detach()))
        eta = self.current_eta()
        if self.log_lambda is None or self.dual_optimizer is None or eta is None:
            return
        # Gradient of the dual loss -log_lambda * (KL - eta), set by hand (no backward pass).
        self.log_lambda.grad = -(kl.detach() - eta).reshape(1)
        self.dual_optimizer.step()

    def log_stats(self, logger: Logger) -> None:
        """Write ``kl``, ``lambda`` and ``eta`` of the last update to the SB3 logger."""
        if self._kls:
            logger.record(f"{self.name}/kl", sum(self._kls) / len(self._kls))
            self._kls = []
        logger.record(f"{self.name}/lambda", self.lambda_)
        eta = self.current_eta()
        logger.record(f"{self.name}/eta", float("nan") if eta is None else eta)

    # -------------------------------------------------------------- callback hooks
    def _on_step(self) -> bool:
        return True

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for key in _RUNTIME_ATTRIBUTES:
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, model=None, parent=None, locals={}, globals={})


class FixedTrustRegion(TrustRegion):
    """
    A constant threshold (the paper's default, ``eta = 0.1``).

    :param eta: The KL threshold, ``>= 0``.
    :param init_lambda: Initial value of the dual variable.
    """

    def __init__(self, eta: float, init_lambda: float = 1.0) -> None:
        super().__init__(init_lambda)
        if not eta >= 0:
            raise ValueError(f"eta={eta!r} must be a number >= 0 (or None for no constraint).")
        self.eta = float(eta)

    def current_eta(self) -> float:
        return self.eta


class ScheduleTrustRegion(TrustRegion):
    """
    A threshold that follows a schedule of the training progress (SB3's convention:
    ``progress_remaining`` goes from 1 at the start of ``learn`` to 0 at its end). It is
    updated by the callback hooks, at the start of training and after every collection.

    :param schedule: ``progress_remaining -> eta``.
    :param init_lambda: Initial value of the dual variable.
    """

    def __init__(self, schedule: Callable[[float], float], init_lambda: float = 1.0) -> None:
        super().__init__(init_lambda)
        self.schedule = schedule
        self._eta = self._eta_at(1.0)

    def _eta_at(self, progress_remaining: float) -> float:
        return max(0.0, float(self.schedule(progress_remaining)))

    def _on_training_start(self) -> None:
        self._eta = self._eta_at(self.model._current_progress_remaining)

    def _on_rollout_end(self) -> None:
        self._eta = self._eta_at(self.model._current_progress_remaining)

    def current_eta(self) -> float:
        return self._eta


class LinearTrustRegion(ScheduleTrustRegion):
    """
    A threshold decaying linearly from ``start`` to ``end`` over the run.

    :param start: Threshold at the start of ``learn``.
    :param end: Threshold at its end.
    :param init_lambda: Initial value of the dual variable.
    """

    def __init__(self, start: float, end: float, init_lambda: float = 1.0) -> None:
        if not (start >= 0 and end >= 0):
            raise ValueError(f"A linear trust-region schedule needs start, end >= 0, got start={start!r}, end={end!r}.")
        self.start, self.end = float(start), float(end)
        super().__init__(self._linear, init_lambda)

    def _linear(self, progress_remaining: float) -> float:
        return self.end + progress_remaining * (self.start - self.end)


class AdaptiveTrustRegion(TrustRegion):
    """
    The uncertainty-dependent threshold of Corollary 1. Eq. 12 bounds the *total variation*
    by ``alpha * omega``, with omega the width of the ensemble's confidence set (eq. 5, the
    largest distance between two elite members' predictions) averaged along the policy's model
    rollouts. DCPU constrains the KL, so the bound is carried over by Pinsker's inequality
    (``TV <= sqrt(KL / 2)``): ``eta = 2 * (alpha * omega)**2`` keeps ``TV <= alpha * omega``.
    Omega is measured on each procedure's own rollouts before its updates
    (:meth:`observe_uncertainty`), so the first iteration is constrained too.

    :param alpha: The coefficient, ``> 0``.
    :param init_lambda: Initial value of the dual variable.
    """

    def __init__(self, alpha: float = 1.0, init_lambda: float = 1.0) -> None:
        super().__init__(init_lambda)
        if not alpha > 0:
            raise ValueError(f"eta2_alpha={alpha!r} must be > 0 for the adaptive trust region.")
        self.alpha = float(alpha)
        self.omega: float | None = None

    def observe_uncertainty(self, omega: float) -> None:
        self.omega = float(omega)

    def current_eta(self) -> float | None:
        return None if self.omega is None else 2.0 * (self.alpha * self.omega) ** 2


class NoTrustRegion(TrustRegion):
    """No constraint (``eta=None``): the KL is still measured and logged."""

    @property
    def constrained(self) -> bool:
        return False

    def current_eta(self) -> None:
        return None


TrustRegionSpec = float | str | None | Callable[[float], float] | TrustRegion


def make_trust_region(spec: TrustRegionSpec, parameter: str, alpha: float = 1.0) -> TrustRegion:
    """
    Build a trust region from a hyperparameter value.

    :param spec: a number (fixed threshold), ``"adaptive"`` (``2 * (alpha * omega) ** 2``),
        ``"lin_<start>_<end>"`` (linear decay), a callable of the progress remaining,
        ``None`` (no constraint), or a :class:`TrustRegion` instance.
    :param parameter: The hyperparameter's name, for error messages.
    :param alpha: Coefficient of the adaptive threshold.
    """
    if isinstance(spec, TrustRegion):
        return spec
    if spec is None:
        return NoTrustRegion()
    if isinstance(spec, bool):
        raise ValueError(f"{parameter}={spec!r} is not a trust-region threshold.")
    if isinstance(spec, int | float):
        if not spec >= 0:
            raise ValueError(f"{parameter}={spec!r} must be >= 0 (or None for no constraint).")
        return FixedTrustRegion(float(spec))
    if isinstance(spec, str):
        if spec == "adaptive":
            return AdaptiveTrustRegion(alpha)
        parts = spec.split("_")
        if len(parts) == 3 and parts[0] == "lin":
            try:
                return LinearTrustRegion(float(parts[1]), float(parts[2]))
            except ValueError:
                pass
        raise ValueError(
            f"{parameter}={spec!r} is not understood: use a number >= 0, 'adaptive', 'lin_<start>_<end>' "
            "(for example 'lin_0.1_0.01'), a callable of the progress remaining, a TrustRegion, or None."
        )
    if callable(spec):
        return ScheduleTrustRegion(spec)
    raise ValueError(f"{parameter}={spec!r} is not a trust-region threshold.")
