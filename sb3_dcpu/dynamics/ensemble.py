"""The dynamics ensemble: E members predicting ``(Δs, r)`` from normalized ``(s, a)``."""

import math
from typing import Literal

import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_dcpu.ensemble_layers import EnsembleMLP

ModelType = Literal["deterministic", "probabilistic"]
MODEL_TYPES = ("deterministic", "probabilistic")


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

    def normalize_targets(self, targets: th.Tensor) -> th.Tensor:
        """Raw targets (:meth:`targets`) in the members' normalized units."""
        return (targets - self.target_mean) / self.target_std

    def decode(self, obs: th.Tensor, normalized_targets: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        """
        The raw next observations and rewards of normalized predicted targets: ``s + Δs``
        clipped to the observation range seen in real data (widened by 10%), and ``r``.

        :param obs: ``[..., obs_dim]`` raw observations.
        :param normalized_targets: ``[..., out]`` normalized targets predicted at ``obs``.
        :return: next observations ``[..., obs_dim]`` and rewards ``[...]`` (``None`` when the
            ensemble does not learn the reward).
        """
        target = normalized_targets * self.target_std + self.target_mean
        next_obs = th.clamp(obs + target[..., : self.obs_dim], self.obs_low, self.obs_high)
        return next_obs, (target[..., self.obs_dim] if self.learn_reward else None)

    def confidence_width(self, elite_means: th.Tensor) -> th.Tensor:
        """
        The paper's width of the confidence set (eq. 5), ``omega(s, a) = max_{f, f'} ||f(s, a) - f'(s, a)||_2``
        over pairs of elite members, in normalized target units with the calibration temperature,
        averaged over the batch (0 with a single elite). The paper's models map ``(s, a)`` to the
        next state (its rewards are known), so a learned reward output is left out.

        :param elite_means: ``[elites, batch, out]`` normalized predicted means.
        """
        if elite_means.shape[0] < 2:
            return elite_means.new_zeros(())
        scaled = (elite_means * self.calibration_scale)[..., : self.obs_dim]
        pairwise = th.cdist(scaled.transpose(0, 1), scaled.transpose(0, 1))  # [batch, elites, elites]
        return pairwise.amax(dim=(1, 2)).mean()

    def predictive(self, normalized_inputs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        The ensemble's Gaussian predictive distribution by moment matching over the elites
        (``var = mean(sigma_e^2 + mu_e^2) - mean(mu_e)^2``), in normalized target units, with
        the calibration temperature applied.

        :return: mean and std, each ``[batch, out]``.
        """
        return self.moments(*self(normalized_inputs))

    def moments(self, mean: th.Tensor, logvar: th.Tensor | None) -> tuple[th.Tensor, th.Tensor]:
        """
        The moment-matched mean and std over the elites of the members' predictions.

        :param mean: ``[E, batch, out]`` normalized means of every member.
        :param logvar: Their log-variances (``None``: deterministic members, the spread of the means alone).
        :return: mean and std (calibrated), each ``[batch, out]``.
        """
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
    def targets(self, obs: th.Tensor, next_obs: th.Tensor, rewards: th.Tensor) -> th.Tensor:
        """The raw targets ``(s' - s, r)`` (``r`` only when learned) of transitions, ``[N, out]``."""
        targets = next_obs - obs
        return th.cat([targets, rewards.reshape(-1, 1)], dim=-1) if self.learn_reward else targets

    @th.no_grad()
    def fit_normalizers(self, inputs: th.Tensor, targets: th.Tensor, observations: th.Tensor) -> None:
        """
        Fit the input and target normalizers and the observation range of the predictions.

        :param inputs: ``[N, obs_dim + action_dim]`` raw training inputs ``(s, a)``.
        :param targets: ``[N, out]`` their raw targets (:meth:`targets`).
        :param observations: ``[M, obs_dim]`` every real observation (states and next states).
        """
        self.input_mean.copy_(inputs.mean(dim=0))
        self.input_std.copy_(_safe_std(inputs))
        self.target_mean.copy_(targets.mean(dim=0))
        self.target_std.copy_(_safe_std(targets))
        # Predicted states are clipped to the real range widened by 10% on each side: room to
        # extrapolate a little, not enough for a poor model to blow up the critic.
        low, high = observations.min(dim=0).values, observations.max(dim=0).values
        margin = 0.1 * (high - low)
        self.obs_low.copy_(low - margin)
        self.obs_high.copy_(high + margin)

    def loss(self, inputs: th.Tensor, targets: th.Tensor) -> th.Tensor:
        """Per-member training loss on normalized ``[E, batch, ·]`` tensors, shape ``[E]``."""
        mean, logvar = self(inputs)
        if logvar is None:
            return ((mean - targets) ** 2).mean(dim=(1, 2))
        nll = ((mean - targets) ** 2 * th.exp(-logvar) + logvar).mean(dim=(1, 2))
        bound_penalty = 0.01 * (self.max_logvar.sum(dim=(1, 2)) - self.min_logvar.sum(dim=(1, 2)))
        return nll + bound_penalty

    @th.no_grad()
    def mean_squared_error(self, inputs: th.Tensor, targets: th.Tensor) -> th.Tensor:
        """Per-member MSE of the predicted means on normalized ``[E, batch, ·]`` tensors, shape ``[E]``."""
        mean, _ = self(inputs)
        return ((mean - targets) ** 2).mean(dim=(1, 2))

    @th.no_grad()
    def select_elites(self, losses: th.Tensor) -> None:
        """The ``num_elites`` members of lowest ``losses`` (``[E]``, on held-out data) become the elites."""
        self.elite_indices.copy_(th.argsort(losses)[: self.num_elites])
        self.fitted.fill_(True)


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


__all__ = ["MODEL_TYPES", "DynamicsEnsemble", "calibration_error"]
