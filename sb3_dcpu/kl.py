"""Closed-form KL divergence between the tanh-squashed Gaussian policies of SAC."""

import torch as th
from stable_baselines3.sac.policies import Actor


def diag_gaussian_kl(mean_p: th.Tensor, log_std_p: th.Tensor, mean_q: th.Tensor, log_std_q: th.Tensor) -> th.Tensor:
    """
    ``KL(N(mean_p, std_p²) || N(mean_q, std_q²))`` for diagonal Gaussians, summed over the last axis.

    Because ``tanh`` is a bijection, the KL between the squashed distributions equals this
    KL between the pre-squash Gaussians (the Jacobian terms cancel).
    """
    var_ratio = th.exp(2.0 * (log_std_p - log_std_q))
    mahalanobis = ((mean_p - mean_q) / th.exp(log_std_q)) ** 2
    return 0.5 * (var_ratio + mahalanobis - 1.0 - 2.0 * (log_std_p - log_std_q)).sum(dim=-1)


def policy_kl(actor: Actor, reference: Actor, obs: th.Tensor) -> th.Tensor:
    """
    Per-state ``KL(actor(·|s) || reference(·|s))``, differentiable w.r.t. ``actor`` only.

    :return: ``[batch]``
    """
    mean, log_std, _ = actor.get_action_dist_params(obs)
    with th.no_grad():
        ref_mean, ref_log_std, _ = reference.get_action_dist_params(obs)
    return diag_gaussian_kl(mean, log_std, ref_mean, ref_log_std)
