"""Gaussian math of the tanh-squashed policies: closed-form KL and pre-tanh log-densities."""

import math

import torch as th


def diag_gaussian_kl(mean_p: th.Tensor, log_std_p: th.Tensor, mean_q: th.Tensor, log_std_q: th.Tensor) -> th.Tensor:
    """
    ``KL(N(mean_p, std_p²) || N(mean_q, std_q²))`` for diagonal Gaussians, summed over the last axis.

    Because ``tanh`` is a bijection, the KL between the squashed distributions equals this
    KL between the pre-squash Gaussians (the Jacobian terms cancel).
    """
    var_ratio = th.exp(2.0 * (log_std_p - log_std_q))
    mahalanobis = ((mean_p - mean_q) / th.exp(log_std_q)) ** 2
    return 0.5 * (var_ratio + mahalanobis - 1.0 - 2.0 * (log_std_p - log_std_q)).sum(dim=-1)


def gaussian_log_prob(mean: th.Tensor, log_std: th.Tensor, gaussian_actions: th.Tensor) -> th.Tensor:
    """
    Log-density of pre-tanh actions under a diagonal Gaussian, summed over the last axis.
    The tanh correction depends on the action alone, so it cancels in probability ratios.
    """
    z = (gaussian_actions - mean) / log_std.exp()
    return (-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi)).sum(dim=-1)


def squashed_log_prob(mean: th.Tensor, log_std: th.Tensor, gaussian_actions: th.Tensor, dims: int | None = None) -> th.Tensor:
    """
    Log-density of the tanh-squashed actions ``tanh(gaussian_actions)`` (SB3's
    ``SquashedDiagGaussianDistribution``, the same epsilon), summed over the first ``dims``
    action dimensions (``None``: all of them; OFU's entropy covers the real action, not the
    hallucinated control that follows it).
    """
    mean, log_std, gaussian_actions = (x[..., :dims] for x in (mean, log_std, gaussian_actions))
    return gaussian_log_prob(mean, log_std, gaussian_actions) - th.log(1 - th.tanh(gaussian_actions) ** 2 + 1e-6).sum(dim=-1)


def sample_squashed(mean: th.Tensor, log_std: th.Tensor, dims: int | None = None) -> tuple[th.Tensor, th.Tensor]:
    """
    A reparameterized squashed sample and its :func:`squashed_log_prob` over the first ``dims``
    dimensions. The standardized pre-tanh action ``(gaussian - mean) / std`` is the noise drawn,
    so the Gaussian term takes the noise as it is: the same value and, as the noise does not
    depend on ``mean`` and ``log_std``, the same gradients, with fewer operations.
    """
    noise = th.randn_like(mean)
    actions = th.tanh(mean + log_std.exp() * noise)
    noise, log_std, squashed = (x[..., :dims] for x in (noise, log_std, actions))
    gaussian = (-0.5 * noise**2 - log_std).sum(dim=-1) - 0.5 * math.log(2 * math.pi) * noise.shape[-1]
    return actions, gaussian - th.log(1 - squashed**2 + 1e-6).sum(dim=-1)
