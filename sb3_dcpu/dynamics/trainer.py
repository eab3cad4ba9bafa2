"""The fit of the dynamics ensemble on real transitions: its settings, its optimizer and the training loop."""

import itertools
import time
from dataclasses import dataclass

import torch as th

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble

# Relative holdout improvement that counts as progress for early stopping (as MBPO/mbrl-lib).
_MIN_IMPROVEMENT = 0.01
FIT_PRECISIONS = ("auto", "float32", "bfloat16")


def fit_dtype(precision: str, device: th.device) -> th.dtype:
    """
    The dtype of the members' matrix products in the fit's training steps. ``"auto"`` is
    resolved on the machine that runs the model, not stored resolved: bfloat16 where the device
    multiplies it natively (:func:`native_bfloat16`), float32 elsewhere.

    :param precision: One of :data:`FIT_PRECISIONS`.
    :param device: Where the ensemble lives.
    """
    if precision == "auto":
        return th.bfloat16 if native_bfloat16(device) else th.float32
    return getattr(th, precision)


def native_bfloat16(device: th.device) -> bool:
    """Whether ``device`` multiplies bfloat16 matrices natively: a GPU that supports it, or a CPU with AVX512-BF16 or AMX."""
    if device.type == "cuda":
        return th.cuda.is_bf16_supported()
    if device.type != "cpu" or not th.backends.mkldnn.is_available():
        return False
    # torch's own probes of the CPU's instruction sets (absent from some builds: then float32).
    probes = [getattr(th.cpu, name, None) for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")]
    return any(probe is not None and probe() for probe in probes)


@dataclass(frozen=True)
class FitStats:
    """What one fit of the ensemble did."""

    diverged: bool
    """A non-finite loss stopped the fit (every member is then back at its best weights)."""
    dropped_nonfinite: int
    """Non-finite transitions left out."""
    train_loss: float
    """The members' mean training loss over the last whole epoch."""
    holdout_loss: float
    """The elites' mean holdout MSE (normalized units)."""
    epochs: int
    """Epochs run (the last one cut short where the ``max_steps`` budget ran out)."""
    steps: int
    """Minibatch steps taken."""
    n_train: int
    """Transitions trained on."""
    n_holdout: int
    """Transitions held out."""
    stopped_early: bool
    """Whether ``patience`` epochs without improvement ended the fit."""
    seconds: float
    """Wall-clock duration."""
    calibration_error_before: float | None = None
    """With ``calibrate``, the mean calibration error on the holdout before recalibration (else ``None``)."""
    calibration_error_after: float | None = None
    """With ``calibrate``, the mean calibration error after recalibration (else ``None``)."""


class ModelTrainer:
    """
    Fits a dynamics ensemble on real transitions, warm-started from its current weights.

    Each member keeps the weights of its best holdout epoch, its warm start counted as epoch 0:
    a member that no epoch improves by 1% ends the fit as it began (MBPO's code keeps each
    member's best epoch of the fit, mbrl-lib the last epoch when none improves). Training stops
    after ``patience`` epochs without a 1% improvement of any member, or when ``max_epochs`` or
    ``max_steps`` is spent; the ``num_elites`` members with the lowest holdout MSE become the
    elites. A fit reads and writes only the ensemble and the optimizer the trainer holds, so a
    deep copy of the trainer fits a copy of the ensemble (in another thread, say) while the
    original predicts.

    :param model: The ensemble it fits.
    :param learning_rate: Adam learning rate.
    :param weight_decay: Adam L2 penalty.
    :param batch_size: Minibatch size per member.
    :param max_epochs: Upper bound on epochs over the training split (``None``: until early stopping).
    :param max_steps: Budget of minibatch steps per fit (``None``: none), so that a fit's cost
        does not grow with the data; the last epoch is cut short where it runs out.
    :param patience: Epochs without improvement before stopping.
    :param holdout_ratio: Fraction of the data held out (at most ``max_holdout``).
    :param max_holdout: Cap on the holdout size; held-out transitions past it are trained on.
    :param bootstrap: Resample each member's data with replacement; else each member sees the
        whole training split in its own independent order.
    :param calibrate: Recalibrate the predictive std on the holdout split after each fit.
    :param dtype: The dtype of the members' matrix products in training steps (:func:`fit_dtype`);
        with bfloat16 they run under autocast, while the weights, the optimizer, the holdout
        evaluation and every prediction stay float32.
    """

    def __init__(
        self,
        model: DynamicsEnsemble,
        learning_rate: float = 1e-3,
        weight_decay: float = 1e-4,
        batch_size: int = 256,
        max_epochs: int | None = None,
        max_steps: int | None = None,
        patience: int = 5,
        holdout_ratio: float = 0.1,
        max_holdout: int = 5000,
        bootstrap: bool = True,
        calibrate: bool = False,
        dtype: th.dtype = th.float32,
    ) -> None:
        for name, value in (("batch_size", batch_size), ("patience", patience), ("max_holdout", max_holdout)):
            if value < 1:
                raise ValueError(f"{name}={value} must be an int >= 1.")
        for name, value in (("max_epochs", max_epochs), ("max_steps", max_steps)):
            if value is not None and value < 1:
                raise ValueError(f"{name}={value} must be None (no bound) or an int >= 1.")
        if not 0.0 <= holdout_ratio < 1.0:
            raise ValueError(f"holdout_ratio={holdout_ratio} must be in [0, 1): some data must be left to train on.")
        self.model = model
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.max_steps = max_steps
        self.patience = patience
        self.holdout_ratio = holdout_ratio
        self.max_holdout = max_holdout
        self.bootstrap = bootstrap
        self.calibrate = calibrate
        self.dtype = dtype
        self.optimizer = th.optim.Adam(model.parameters(), lr=learning_rate, weight_decay=weight_decay, fused=True)

    def indexed_holdout(self, n: int, device: th.device | str = "cpu") -> th.Tensor:
        """
        The holdout of transitions indexed ``0..n-1`` by their place in storage: a fixed
        pseudo-random function of the index (Knuth's multiplicative hash) that holds out about
        ``holdout_ratio`` of them, so a transition is held out, or not, for as long as it is
        stored (warm-started members are never evaluated on data they trained on) and nothing
        needs saving.

        :param n: Number of transitions.
        :param device: Torch device of the mask.
        :return: ``[n]`` bool, True for the held-out transitions.
        """
        index = th.arange(n, dtype=th.int64, device=device)
        return (index * 2654435761) % 2**32 < int(self.holdout_ratio * 2**32)

    def fit(
        self,
        obs: th.Tensor,
        actions: th.Tensor,
        next_obs: th.Tensor,
        rewards: th.Tensor,
        holdout: th.Tensor | None = None,
        generator: th.Generator | None = None,
    ) -> FitStats:
        """
        Train every member on real transitions.

        :param obs: ``[N, obs_dim]``
        :param actions: ``[N, action_dim]``
        :param next_obs: ``[N, obs_dim]``
        :param rewards: ``[N]``
        :param holdout: ``[N]`` bool, True for the held-out transitions (at most ``max_holdout``
            of them are used), fixed per transition by the caller (:meth:`indexed_holdout`);
            ``None``: a random ``holdout_ratio`` of the data, drawn afresh.
        :param generator: Where the fit's random draws come from (``None``: torch's global RNG);
            a fit in another thread needs its own, so that its draws do not depend on timing.
        """
        start = time.perf_counter()
        model = self.model
        # Non-finite transitions (a poisoned buffer) would corrupt the normalizers and every member.
        finite = th.isfinite(th.cat([obs, actions, next_obs, rewards.reshape(-1, 1)], dim=-1)).all(dim=-1)
        dropped = int((~finite).sum())
        if dropped:
            obs, actions, next_obs, rewards = obs[finite], actions[finite], next_obs[finite], rewards[finite]
            holdout = None if holdout is None else holdout[finite]
        if obs.shape[0] == 0:
            raise ValueError("No finite transitions to fit the dynamics model on.")
        train_idx, holdout_idx = self._split(obs.shape[0], holdout, obs.device, generator)
        targets = model.targets(obs, next_obs, rewards)
        model.fit_normalizers(th.cat([obs, actions], dim=-1)[train_idx], targets[train_idx], th.cat([obs, next_obs]))
        inputs = model.normalize_inputs(obs, actions)
        targets = model.normalize_targets(targets)
        # Holdout falls back to the training data when there is too little data to split.
        eval_idx = holdout_idx if len(holdout_idx) > 0 else train_idx
        E = model.ensemble_size
        holdout_inputs = inputs[eval_idx].unsqueeze(0).expand(E, -1, -1)
        holdout_targets = targets[eval_idx].unsqueeze(0).expand(E, -1, -1)
        n_train = len(train_idx)
        if self.bootstrap:
            member_idx = train_idx[th.randint(n_train, (E, n_train), device=obs.device, generator=generator)]
        else:
            member_idx = train_idx[th.argsort(th.rand(E, n_train, device=obs.device, generator=generator), dim=1)]

        best_loss = model.mean_squared_error(holdout_inputs, holdout_targets)
        best_state = {name: param.detach().clone() for name, param in model.named_parameters()}
        epochs_since_improvement, epoch, train_losses, diverged, steps = 0, 0, th.zeros(E), False, 0
        epochs = itertools.count(1) if self.max_epochs is None else range(1, self.max_epochs + 1)
        for epoch in epochs:  # noqa: B007 (read after the loop)
            if self.max_steps is not None and steps >= self.max_steps:
                epoch -= 1
                break
            order = member_idx.gather(1, th.argsort(th.rand(E, n_train, device=obs.device, generator=generator), dim=1))
            epoch_losses = []
            end = n_train if self.max_steps is None else min(n_train, (self.max_steps - steps) * self.batch_size)
            for lo in range(0, end, self.batch_size):
                steps += 1
                idx = order[:, lo : lo + self.batch_size]
                with th.autocast(obs.device.type, dtype=self.dtype, enabled=self.dtype != th.float32):
                    loss = model.loss(inputs[idx], targets[idx])
                if not bool(th.isfinite(loss).all()):
                    diverged = True  # the best weights are restored below
                    break
                self.optimizer.zero_grad(set_to_none=True)
                loss.sum().backward()
                self.optimizer.step()
                epoch_losses.append(loss.detach())
            if diverged:
                # The optimizer's moments may hold non-finite values too: start them afresh.
                self.optimizer.state.clear()
                break
            train_losses = th.stack(epoch_losses).mean(dim=0)
            holdout_loss = model.mean_squared_error(holdout_inputs, holdout_targets)
            improved = (best_loss - holdout_loss) / best_loss.abs().clamp_min(1e-12) > _MIN_IMPROVEMENT
            if improved.any():
                best_loss = th.where(improved, holdout_loss, best_loss)
                for name, param in model.named_parameters():
                    best_state[name][improved] = param.detach()[improved]
                epochs_since_improvement = 0
            else:
                epochs_since_improvement += 1
                if epochs_since_improvement >= self.patience:
                    break
        with th.no_grad():
            for name, param in model.named_parameters():
                param.copy_(best_state[name])
        model.select_elites(best_loss)
        calibration: tuple[float | None, float | None] = (None, None)
        if self.calibrate and len(holdout_idx) > 0:
            calibration = model.calibrate(inputs[holdout_idx], targets[holdout_idx])
        return FitStats(
            diverged=diverged,
            dropped_nonfinite=dropped,
            train_loss=float(train_losses.mean()),
            holdout_loss=float(best_loss[model.elite_indices].mean()),
            epochs=epoch,
            steps=steps,
            n_train=n_train,
            n_holdout=len(holdout_idx),
            stopped_early=epochs_since_improvement >= self.patience,
            seconds=time.perf_counter() - start,
            calibration_error_before=calibration[0],
            calibration_error_after=calibration[1],
        )

    def _split(
        self, n: int, holdout: th.Tensor | None, device: th.device, generator: th.Generator | None
    ) -> tuple[th.Tensor, th.Tensor]:
        """The training and holdout indices of ``n`` transitions (no holdout below 10 of them)."""
        if holdout is None:
            perm = th.randperm(n, device=device, generator=generator)
            n_holdout = min(int(n * self.holdout_ratio), self.max_holdout) if n >= 10 else 0
            return perm[n_holdout:], perm[:n_holdout]
        held = holdout.to(device=device, dtype=th.bool) if n >= 10 else th.zeros_like(holdout, dtype=th.bool)
        # Past the cap, the first max_holdout held rows stay the holdout and the later ones are
        # trained on: they were never trained on before, and data left out of both is wasted.
        held = held & (held.cumsum(dim=0) <= self.max_holdout)
        return th.nonzero(~held).reshape(-1), th.nonzero(held).reshape(-1)


__all__ = ["FIT_PRECISIONS", "FitStats", "ModelTrainer", "fit_dtype", "native_bfloat16"]
