"""The dynamics ensemble: E members predicting ``(Δs, r)`` from normalized ``(s, a)``."""

import itertools
import math
import time
from typing import Any, Literal, NamedTuple

import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_dcpu.ensemble_layers import EnsembleMLP

ModelType = Literal["deterministic", "probabilistic"]
MODEL_TYPES = ("deterministic", "probabilistic")
# Relative holdout improvement that counts as progress for early stopping (as MBPO/mbrl-lib).
_MIN_IMPROVEMENT = 0.01


class ModelStep(NamedTuple):
    """One batched model transition."""

    next_obs: th.Tensor
    """``[batch, obs_dim]``"""
    reward: th.Tensor | None
    """``[batch]``, ``None`` when the ensemble does not learn the reward."""
    disagreement: th.Tensor
    """Scalar: mean std across elite members of the predicted (normalized) targets."""


class DynamicsEnsemble(nn.Module):
    """
    An ensemble of MLP dynamics models computed as one batched tensor program.

    Each member predicts the normalized target ``(s' - s, r)`` (``r`` only when
    ``learn_reward``) from the normalized input ``(s, a)``. Input and target normalizers,
    the observation range seen in real data and the calibration are registered buffers, so
    ``state_dict()`` holds every float needed to predict; the integer state (the elite members
    and the fitted flag) is in non-persistent buffers, which ``DCPU`` saves as variables (SB3
    assumes the state dicts of ``get_parameters()`` hold floats).

    :param obs_dim: Observation size.
    :param action_dim: Action size.
    :param ensemble_size: Number of members E.
    :param num_elites: Members used for prediction, chosen by holdout loss (``None``: all).
    :param hidden_sizes: Width of each hidden layer (the paper: five layers of 200).
    :param model_type: ``"deterministic"`` (MSE, the paper's choice) or ``"probabilistic"``
        (Gaussian NLL with softly bounded log-variance, as PETS).
    :param learn_reward: Whether the members also predict the reward.
    :param learning_rate: Adam learning rate.
    :param weight_decay: Adam L2 penalty.
    :param activation_fn: Hidden activation (Swish/SiLU in the paper).
    """

    input_mean: th.Tensor
    input_std: th.Tensor
    target_mean: th.Tensor
    target_std: th.Tensor
    obs_low: th.Tensor
    obs_high: th.Tensor
    elite_indices: th.Tensor
    fitted: th.Tensor
    calibration_scale: th.Tensor

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        ensemble_size: int = 5,
        num_elites: int | None = None,
        hidden_sizes: list[int] | tuple[int, ...] = (200, 200, 200, 200, 200),
        model_type: ModelType = "deterministic",
        learn_reward: bool = True,
        learning_rate: float = 1e-3,
        weight_decay: float = 1e-4,
        activation_fn: type[nn.Module] = nn.SiLU,
    ) -> None:
        super().__init__()
        if model_type not in MODEL_TYPES:
            raise ValueError(f"model_type={model_type!r} is not supported: use one of {MODEL_TYPES}.")
        num_elites = ensemble_size if num_elites is None else num_elites
        self.obs_dim = obs_dim
        self.action_dim = action_dim
        self.ensemble_size = ensemble_size
        self.num_elites = num_elites
        self.model_type = model_type
        self.learn_reward = learn_reward
        in_dim = obs_dim + action_dim
        self.out_dim = obs_dim + int(learn_reward)
        probabilistic = model_type == "probabilistic"
        self.net = EnsembleMLP(
            ensemble_size, in_dim, self.out_dim * (2 if probabilistic else 1), list(hidden_sizes), activation_fn
        )
        if probabilistic:
            # Learned soft bounds of the log-variance (PETS, Chua et al. 2018).
            self.max_logvar = nn.Parameter(th.full((ensemble_size, 1, self.out_dim), 0.5))
            self.min_logvar = nn.Parameter(th.full((ensemble_size, 1, self.out_dim), -10.0))
        self.register_buffer("input_mean", th.zeros(in_dim))
        self.register_buffer("input_std", th.ones(in_dim))
        self.register_buffer("target_mean", th.zeros(self.out_dim))
        self.register_buffer("target_std", th.ones(self.out_dim))
        self.register_buffer("obs_low", th.full((obs_dim,), -math.inf))
        self.register_buffer("obs_high", th.full((obs_dim,), math.inf))
        self.register_buffer("elite_indices", th.arange(num_elites), persistent=False)
        self.register_buffer("fitted", th.zeros((), dtype=th.bool), persistent=False)
        # Per-output temperature of the predictive std, fitted by ``calibrate`` (1: uncalibrated).
        self.register_buffer("calibration_scale", th.ones(self.out_dim))
        self.optimizer = th.optim.Adam(self.parameters(), lr=learning_rate, weight_decay=weight_decay, fused=True)

    # ------------------------------------------------------------------ prediction
    def forward(self, normalized_inputs: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        """
        :param normalized_inputs: ``[E, batch, in]`` or ``[batch, in]`` (the same input for all).
        :return: normalized target means ``[E, batch, out]`` and log-variances (``None`` when
            deterministic).
        """
        out = self.net(normalized_inputs)
        if self.model_type == "deterministic":
            return out, None
        mean, raw_logvar = out.chunk(2, dim=-1)
        logvar = self.max_logvar - F.softplus(self.max_logvar - raw_logvar)
        logvar = self.min_logvar + F.softplus(logvar - self.min_logvar)
        return mean, logvar

    def normalize_inputs(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        return (th.cat([obs, actions], dim=-1) - self.input_mean) / self.input_std

    def step(
        self,
        obs: th.Tensor,
        actions: th.Tensor,
        mode: str = "mean",
        member: int | th.Tensor | None = None,
        hallucination: th.Tensor | None = None,
        beta: float = 1.0,
        epistemic: bool = True,
    ) -> ModelStep:
        """
        Predict one transition for a batch of states and actions.

        :param obs: ``[batch, obs_dim]`` raw observations.
        :param actions: ``[batch, action_dim]`` actions as stored in the replay buffer.
        :param mode: ``"mean"``: the mean model (mean over elites of the members' means);
            ``"ensemble"``: row ``i`` from elite member ``member[i]`` (a ``[batch]`` tensor, one
            member per trajectory, drawn by :meth:`draw_members`), or from a member drawn for each
            row of this step when ``member`` is ``None`` (sampling its Gaussian when
            probabilistic); ``"member"``: member ``member`` (an int) alone; ``"optimistic"``:
            HUCRL's hallucinated control, next state ``mu + beta * sigma * u`` inside the
            confidence set (the reward is the mean prediction).
        :param member: The member (``"member"``) or the members per row (``"ensemble"``).
        :param hallucination: ``u`` in [-1, 1], ``[batch, obs_dim]``, for ``mode="optimistic"``.
        :param beta: Width of the confidence set for ``mode="optimistic"``.
        :param epistemic: With ``mode="optimistic"``, sigma is the spread of the elites' means
            (HUCRL's epistemic std); ``False``: the moment-matched total std, aleatoric included.
        """
        all_mean, all_logvar = self(self.normalize_inputs(obs, actions))
        elites = self.elite_indices
        mean = all_mean[elites]
        center = mean.mean(dim=0)
        disagreement = self.confidence_width(mean)
        batch = obs.shape[0]
        rows = th.arange(batch, device=obs.device)
        if mode == "mean":
            target = center
        elif mode in ("ensemble", "member"):
            if mode == "ensemble":
                chosen = self.draw_members(batch) if member is None else th.as_tensor(member, device=obs.device)
                if chosen.shape != (batch,):
                    raise ValueError(f"mode='ensemble' needs one member per row, shape {(batch,)}, got {tuple(chosen.shape)}.")
            elif not isinstance(member, int) or not 0 <= member < self.ensemble_size:
                raise ValueError(f"member={member!r} is not a member index in [0, {self.ensemble_size}).")
            else:
                chosen = th.full((batch,), member, device=obs.device, dtype=th.long)
            target = self._calibrated(center, self._sample(all_mean, all_logvar, chosen, rows))
        elif mode == "optimistic":
            if hallucination is None or hallucination.shape != (batch, self.obs_dim):
                shape = None if hallucination is None else tuple(hallucination.shape)
                raise ValueError(f"mode='optimistic' needs hallucination of shape {(batch, self.obs_dim)}, got {shape}.")
            _, std = self._moments(all_mean, None if epistemic else all_logvar)
            u = th.cat([hallucination, hallucination.new_zeros(batch, self.out_dim - self.obs_dim)], dim=1)
            target = center + beta * std * u
        else:
            raise ValueError(f"mode={mode!r} is not a prediction mode: use 'mean', 'ensemble', 'member' or 'optimistic'.")
        target = target * self.target_std + self.target_mean
        next_obs = th.clamp(obs + target[:, : self.obs_dim], self.obs_low, self.obs_high)
        reward = target[:, self.obs_dim] if self.learn_reward else None
        return ModelStep(next_obs, reward, disagreement)

    def draw_members(self, n: int) -> th.Tensor:
        """``n`` elite members drawn uniformly with replacement: one per model trajectory."""
        elites = self.elite_indices
        return elites[th.randint(len(elites), (n,), device=elites.device)]

    def confidence_width(self, elite_means: th.Tensor) -> th.Tensor:
        """
        The paper's width of the confidence set (eq. 5), ``omega(s, a) = max_{f, f'} ||f(s, a) - f'(s, a)||_2``
        over pairs of elite members, in normalized target units with the calibration temperature,
        averaged over the batch (0 with a single elite).

        :param elite_means: ``[elites, batch, out]`` normalized predicted means.
        """
        if elite_means.shape[0] < 2:
            return elite_means.new_zeros(())
        scaled = elite_means * self.calibration_scale
        pairwise = th.cdist(scaled.transpose(0, 1), scaled.transpose(0, 1))  # [batch, elites, elites]
        return pairwise.amax(dim=(1, 2)).mean()

    def _calibrated(self, center: th.Tensor, prediction: th.Tensor) -> th.Tensor:
        # The calibration temperature scales a member's deviation from the ensemble mean, in
        # step and step_members alike (for deterministic members that deviation is all there is).
        return center + self.calibration_scale * (prediction - center)

    def step_members(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        """
        Every member propagates its own states (PETS's "TS-inf" particles): the expectation
        over the ensemble of a whole trajectory, at the cost of one batched forward pass.

        :param obs: ``[E, batch, obs_dim]`` raw observations, row ``e`` for member ``e``.
        :param actions: ``[E, batch, action_dim]`` (or ``[batch, action_dim]`` for all members).
        :return: next observations ``[E, batch, obs_dim]`` (probabilistic members sample their
            Gaussian; the calibration temperature scales each prediction's deviation from the
            elites' mean, as in :meth:`step`) and the learned rewards
            ``[E, batch]`` (``None`` when a known reward function is used).
        """
        actions = actions.expand(obs.shape[0], -1, -1) if actions.dim() == 2 else actions
        mean, logvar = self(self.normalize_inputs(obs, actions))
        target = mean if logvar is None else mean + th.randn_like(mean) * (0.5 * logvar).exp()
        if bool((self.calibration_scale != 1).any()):
            # The elites' mean at each particle's own state: every elite predicts every particle.
            particles = self.normalize_inputs(obs, actions).reshape(1, -1, self.obs_dim + self.action_dim)
            cross, _ = self(particles.expand(self.ensemble_size, -1, -1))
            center = cross[self.elite_indices].mean(dim=0).reshape(mean.shape)
            target = self._calibrated(center, target)
        target = target * self.target_std + self.target_mean
        next_obs = th.clamp(obs + target[..., : self.obs_dim], self.obs_low, self.obs_high)
        return next_obs, (target[..., self.obs_dim] if self.learn_reward else None)

    @staticmethod
    def _sample(mean: th.Tensor, logvar: th.Tensor | None, members: th.Tensor, rows: th.Tensor) -> th.Tensor:
        """Row ``i`` from member ``members[i]``, sampled from its Gaussian when probabilistic."""
        target = mean[members, rows]
        if logvar is not None:
            target = target + th.randn_like(target) * (0.5 * logvar[members, rows]).exp()
        return target

    def predictive(self, normalized_inputs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        The ensemble's Gaussian predictive distribution by moment matching over the elites
        (``var = mean(sigma_e^2 + mu_e^2) - mean(mu_e)^2``), in normalized target units, with
        the calibration temperature applied.

        :return: mean and std, each ``[batch, out]``.
        """
        return self._moments(*self(normalized_inputs))

    def _moments(self, mean: th.Tensor, logvar: th.Tensor | None) -> tuple[th.Tensor, th.Tensor]:
        mean = mean[self.elite_indices]
        second_moment = mean**2 if logvar is None else mean**2 + logvar[self.elite_indices].exp()
        center = mean.mean(dim=0)
        var = (second_moment.mean(dim=0) - center**2).clamp_min(1e-12)
        return center, var.sqrt() * self.calibration_scale

    @th.no_grad()
    def calibrate(self, normalized_inputs: th.Tensor, normalized_targets: th.Tensor) -> tuple[float, float]:
        """
        Recalibrate the predictive std (Kuleshov et al. 2018, the per-dimension temperature
        variant): for each output dimension, choose the scale of the std that minimizes the
        squared calibration error over quantile levels 0.05, 0.10, ..., 0.95 on held-out data.

        :return: The mean calibration error before and after.
        """
        self.calibration_scale.fill_(1.0)
        center, std = self.predictive(normalized_inputs)
        z = (normalized_targets - center) / std
        candidates = th.logspace(-2, 2, 161, device=z.device)
        errors = th.stack([calibration_error(z / c) for c in candidates])  # [candidates, out]
        best = errors.argmin(dim=0)
        self.calibration_scale.copy_(candidates[best])
        rows = th.arange(errors.shape[1], device=z.device)
        return float(calibration_error(z).mean()), float(errors[best, rows].mean())

    # ------------------------------------------------------------------ training
    def _loss(self, inputs: th.Tensor, targets: th.Tensor) -> th.Tensor:
        """Per-member training loss on normalized ``[E, batch, ·]`` tensors, shape ``[E]``."""
        mean, logvar = self(inputs)
        if logvar is None:
            return ((mean - targets) ** 2).mean(dim=(1, 2))
        nll = ((mean - targets) ** 2 * th.exp(-logvar) + logvar).mean(dim=(1, 2))
        bound_penalty = 0.01 * (self.max_logvar.sum(dim=(1, 2)) - self.min_logvar.sum(dim=(1, 2)))
        return nll + bound_penalty

    @th.no_grad()
    def _holdout_mse(self, inputs: th.Tensor, targets: th.Tensor) -> th.Tensor:
        mean, _ = self(inputs)
        return ((mean - targets) ** 2).mean(dim=(1, 2))

    def _member_state(self) -> dict[str, th.Tensor]:
        return {name: p.detach().clone() for name, p in self.named_parameters()}

    def fit(
        self,
        obs: th.Tensor,
        actions: th.Tensor,
        next_obs: th.Tensor,
        rewards: th.Tensor,
        batch_size: int = 256,
        max_epochs: int | None = None,
        patience: int = 5,
        holdout_ratio: float = 0.1,
        max_holdout: int = 5000,
        bootstrap: bool = True,
        calibrate: bool = False,
        holdout: th.Tensor | None = None,
        max_steps: int | None = None,
    ) -> dict[str, Any]:
        """
        Train every member on real transitions (warm-started from the current weights).

        The holdout split is ``holdout`` when given (fixed per transition by the caller, so that
        warm-started members are never evaluated on data they trained on), else drawn afresh;
        each member keeps the weights of its best holdout epoch, training stops after
        ``patience`` epochs without a 1% improvement of any member, or when ``max_epochs`` or
        ``max_steps`` is spent, and the ``num_elites`` members with the lowest holdout MSE
        become elites.

        :param obs: ``[N, obs_dim]``
        :param actions: ``[N, action_dim]``
        :param next_obs: ``[N, obs_dim]``
        :param rewards: ``[N]``
        :param batch_size: Minibatch size per member.
        :param max_epochs: Upper bound on epochs over the training split (``None``: until early stopping).
        :param patience: Epochs without improvement before stopping.
        :param holdout_ratio: Fraction of the data held out (at most ``max_holdout``).
        :param max_holdout: Cap on the holdout size.
        :param bootstrap: Resample each member's data with replacement; else each member sees
            the whole training split in its own independent order.
        :param calibrate: Recalibrate the predictive std on the holdout split afterwards.
        :param holdout: ``[N]`` bool, True for the held-out transitions (at most ``max_holdout``
            of them are used); ``None``: a random ``holdout_ratio`` of the data.
        :param max_steps: Budget of minibatch steps for this fit (``None``: none), so that a
            fit's cost does not grow with the data; the last epoch is cut short where it runs out.
        :return: Statistics for logging; ``diverged`` is True when a non-finite loss stopped
            the fit (every member is then back at its best weights), ``dropped_nonfinite``
            counts the non-finite transitions left out.
        """
        start = time.perf_counter()
        # Non-finite transitions (a poisoned buffer) would corrupt the normalizers and every member.
        finite = th.isfinite(th.cat([obs, actions, next_obs, rewards.reshape(-1, 1)], dim=-1)).all(dim=-1)
        dropped = int((~finite).sum())
        if dropped:
            obs, actions, next_obs, rewards = obs[finite], actions[finite], next_obs[finite], rewards[finite]
            holdout = None if holdout is None else holdout[finite]
        n = obs.shape[0]
        if n == 0:
            raise ValueError("No finite transitions to fit the dynamics model on.")
        inputs = th.cat([obs, actions], dim=-1)
        targets = next_obs - obs
        if self.learn_reward:
            targets = th.cat([targets, rewards.reshape(-1, 1)], dim=-1)
        if holdout is None:
            perm = th.randperm(n, device=obs.device)
            n_holdout = min(int(n * holdout_ratio), max_holdout) if n >= 10 else 0
            holdout_idx, train_idx = perm[:n_holdout], perm[n_holdout:]
        else:
            held = holdout.to(device=obs.device, dtype=th.bool) if n >= 10 else th.zeros_like(holdout, dtype=th.bool)
            holdout_idx = th.nonzero(held).reshape(-1)[:max_holdout]
            train_idx = th.nonzero(~held).reshape(-1)
            n_holdout = len(holdout_idx)
        n_train = len(train_idx)

        self.input_mean.copy_(inputs[train_idx].mean(dim=0))
        self.input_std.copy_(_safe_std(inputs[train_idx]))
        self.target_mean.copy_(targets[train_idx].mean(dim=0))
        self.target_std.copy_(_safe_std(targets[train_idx]))
        all_obs = th.cat([obs, next_obs])
        # Predicted states are clipped to the real range widened by 10% on each side: room to
        # extrapolate a little, not enough for a poor model to blow up the critic.
        low, high = all_obs.min(dim=0).values, all_obs.max(dim=0).values
        margin = 0.1 * (high - low)
        self.obs_low.copy_(low - margin)
        self.obs_high.copy_(high + margin)
        inputs = (inputs - self.input_mean) / self.input_std
        targets = (targets - self.target_mean) / self.target_std
        # Holdout falls back to the training data when there is too little data to split.
        eval_idx = holdout_idx if n_holdout > 0 else train_idx
        holdout_inputs = inputs[eval_idx].unsqueeze(0).expand(self.ensemble_size, -1, -1)
        holdout_targets = targets[eval_idx].unsqueeze(0).expand(self.ensemble_size, -1, -1)

        E = self.ensemble_size
        if bootstrap:
            member_idx = train_idx[th.randint(n_train, (E, n_train), device=obs.device)]
        else:
            member_idx = train_idx[th.argsort(th.rand(E, n_train, device=obs.device), dim=1)]

        best_loss = self._holdout_mse(holdout_inputs, holdout_targets)
        best_state = self._member_state()
        epochs_since_improvement, epoch, train_losses, diverged, steps = 0, 0, th.zeros(E), False, 0
        for epoch in itertools.count(1) if max_epochs is None else range(1, max_epochs + 1):  # noqa: B007 (read after)
            if max_steps is not None and steps >= max_steps:
                epoch -= 1
                break
            order = member_idx.gather(1, th.argsort(th.rand(E, n_train, device=obs.device), dim=1))
            epoch_losses = []
            end = n_train if max_steps is None else min(n_train, (max_steps - steps) * batch_size)
            for lo in range(0, end, batch_size):
                steps += 1
                idx = order[:, lo : lo + batch_size]
                loss = self._loss(inputs[idx], targets[idx])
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
            holdout_loss = self._holdout_mse(holdout_inputs, holdout_targets)
            improved = (best_loss - holdout_loss) / best_loss.abs().clamp_min(1e-12) > _MIN_IMPROVEMENT
            if improved.any():
                best_loss = th.where(improved, holdout_loss, best_loss)
                for name, param in self.named_parameters():
                    best_state[name][improved] = param.detach()[improved]
                epochs_since_improvement = 0
            else:
                epochs_since_improvement += 1
                if epochs_since_improvement >= patience:
                    break
        with th.no_grad():
            for name, param in self.named_parameters():
                param.copy_(best_state[name])
        self.elite_indices.copy_(th.argsort(best_loss)[: self.num_elites])
        self.fitted.fill_(True)
        elite_loss = best_loss[self.elite_indices]
        calibration: dict[str, float] = {}
        if calibrate and n_holdout > 0:
            before, after = self.calibrate(inputs[holdout_idx], targets[holdout_idx])
            calibration = {"calibration_error_before": before, "calibration_error_after": after}
        return {
            **calibration,
            "diverged": diverged,
            "dropped_nonfinite": dropped,
            "train_loss": float(train_losses.mean()),
            "holdout_loss": float(elite_loss.mean()),
            "epochs": epoch,
            "steps": steps,
            "n_train": n_train,
            "n_holdout": n_holdout,
            "stopped_early": epochs_since_improvement >= patience,
            "seconds": time.perf_counter() - start,
        }


def calibration_error(z: th.Tensor) -> th.Tensor:
    """
    Squared calibration error of standardized residuals ``z`` (``[n, out]``) under a
    standard normal, summed over quantile levels 0.05, ..., 0.95: ``[out]``.
    """
    levels = th.linspace(0.05, 0.95, 19, device=z.device)
    cdf = 0.5 * (1 + th.erf(z / math.sqrt(2.0)))
    empirical = (cdf.unsqueeze(0) <= levels.view(-1, 1, 1)).float().mean(dim=1)  # [levels, out]
    return ((empirical - levels.view(-1, 1)) ** 2).sum(dim=0)


def _safe_std(x: th.Tensor) -> th.Tensor:
    # Constant dimensions (std 0) are left unscaled instead of dividing by zero.
    std = x.std(dim=0, unbiased=False) if x.shape[0] > 1 else th.ones_like(x[0])
    return th.where(std < 1e-6, th.ones_like(std), std)


__all__ = ["MODEL_TYPES", "DynamicsEnsemble", "ModelStep"]
