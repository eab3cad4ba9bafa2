"""The PPO inner optimizer: on-policy updates from imagined trajectories inside a KL trust region."""

from typing import Any

import torch as th
from stable_baselines3.common.logger import Logger
from stable_baselines3.sac.policies import Actor
from torch import nn
from torch.nn import functional as F

from sb3_dcpu.distributions import diag_gaussian_kl, gaussian_log_prob
from sb3_dcpu.guards import Snapshot, all_finite
from sb3_dcpu.inner.base import Improvement, InnerOptimizer, Procedure
from sb3_dcpu.policies import ValueNetwork
from sb3_dcpu.rollouts import Trajectories, imagined_trajectories
from sb3_dcpu.trust_regions import TrustRegion

# The ``inner_kwargs`` of ``inner_optimizer="ppo"``, ConstrainedPPO's keyword arguments below, and their defaults.
PPO_DEFAULTS: dict[str, Any] = {"clip_range": 0.2, "gae_lambda": 0.95, "ent_coef": 0.0, "vf_coef": 0.5, "max_grad_norm": 0.5}


class ConstrainedPPO(InnerOptimizer):
    """
    PPO updates of ``actor`` on imagined trajectories, with its own value function and the
    trust-region term: ``loss = clipped_surrogate + lambda * E_s[KL(actor || reference)]
    - ent_coef * entropy + vf_coef * value_loss``.

    :param name: Logger prefix.
    :param actor: The policy being optimized (a tanh-squashed Gaussian).
    :param reference: The frozen policy of the trust region.
    :param value_net: State-value network with an ``optimizer`` attribute.
    :param trust_region: The KL trust region and its dual variable.
    :param gamma: Discount factor.
    :param gae_lambda: GAE's lambda.
    :param clip_range: PPO's clipping of the probability ratio.
    :param ent_coef: Entropy bonus (estimated by the negative log-probability).
    :param vf_coef: Weight of the value loss.
    :param max_grad_norm: Gradient-norm clipping.
    :param entropy_dims: The leading action dimensions the entropy bonus covers (``None``: all;
        OFU's covers the real action, not the hallucinated control).
    """

    def __init__(
        self,
        name: str,
        actor: Actor,
        reference: Actor,
        value_net: ValueNetwork,
        trust_region: TrustRegion,
        gamma: float,
        gae_lambda: float,
        clip_range: float,
        ent_coef: float,
        vf_coef: float,
        max_grad_norm: float,
        entropy_dims: int | None = None,
    ) -> None:
        super().__init__(name, actor, reference, trust_region)
        self.value_net = value_net
        self.gamma = gamma
        self.gae_lambda = gae_lambda
        self.clip_range = clip_range
        self.ent_coef = ent_coef
        self.vf_coef = vf_coef
        self.max_grad_norm = max_grad_norm
        self.entropy_dims = entropy_dims
        # The pre-tanh actions and advantages of the last trajectories' valid steps: :meth:`surrogate`'s.
        self.surrogate_batch: tuple[th.Tensor, th.Tensor] | None = None

    @property
    def optimizers(self) -> list[th.optim.Optimizer]:
        """Optimizers whose learning rate follows the algorithm's schedule."""
        return [self.actor.optimizer, self.value_net.optimizer]

    def evaluation_state(self) -> list[Any]:
        """The value network and its optimizer."""
        return [self.value_net, self.value_net.optimizer]

    @th.no_grad()
    def advantages(self, trajectories: Trajectories) -> tuple[th.Tensor, th.Tensor]:
        """GAE advantages and value targets, ``[horizon, n]`` each; steps after a termination are masked out."""
        horizon, n = trajectories.rewards.shape
        values = self.value_net(trajectories.observations.reshape(horizon * n, -1)).reshape(horizon, n)
        next_value = self.value_net(trajectories.last_observations).reshape(n)
        advantages = th.zeros_like(values)
        running = th.zeros(n, device=values.device)
        for h in reversed(range(horizon)):
            not_done = 1.0 - trajectories.dones[h]
            delta = trajectories.rewards[h] + self.gamma * not_done * next_value - values[h]
            running = delta + self.gamma * self.gae_lambda * not_done * running
            advantages[h] = running
            next_value = values[h]
        return advantages, advantages + values

    def improve(self, procedure: Procedure) -> Improvement:
        """On-policy: imagined trajectories of the actor from real states, then PPO's minibatch updates."""
        start_obs = self._start_states(procedure, procedure.rollout_length)
        with procedure.timed(f"{self.name}_rollouts"):
            trajectories = imagined_trajectories(procedure.model_env, self.actor, start_obs, procedure.rollout_length)
        self.trust_region.observe_uncertainty(trajectories.disagreement)
        valid = trajectories.valid
        with procedure.timed(f"{self.name}_updates"):
            advantages, returns = self.advantages(trajectories)
            # TRPO's surrogate of the line search: the trajectories' actions with the advantages
            # under the value function before the updates, in the order of the states handed on.
            self.surrogate_batch = (trajectories.gaussian_actions[valid], advantages[valid])
            diverged = self.update(
                trajectories, advantages, returns, procedure.gradient_steps, procedure.batch_size, procedure.logger
            )
        rollout_ids = th.arange(valid.shape[1], device=valid.device).expand_as(valid)[valid]
        return Improvement(diverged, trajectories.observations[valid], trajectories.disagreement, rollout_ids)

    def surrogate(self, obs: th.Tensor, noise: th.Tensor) -> th.Tensor:
        """
        TRPO's surrogate at each of the last trajectories' states ``obs``: the advantage of the
        action taken there, weighted by ``pi(a|s) / pi_ref(a|s)`` (so the reference scores the
        advantage itself); ``noise`` is unused (the actions are the trajectories').
        """
        assert self.surrogate_batch is not None and len(self.surrogate_batch[0]) == len(obs), "the last trajectories' states"
        gaussian_actions, advantages = self.surrogate_batch
        mean, log_std, _ = self.actor.get_action_dist_params(obs)
        ref_mean, ref_log_std, _ = self.reference.get_action_dist_params(obs)
        log_ratio = gaussian_log_prob(mean, log_std, gaussian_actions) - gaussian_log_prob(
            ref_mean, ref_log_std, gaussian_actions
        )
        return th.exp(log_ratio) * advantages

    def entropy_log_prob(self, mean: th.Tensor, log_std: th.Tensor, gaussian_actions: th.Tensor) -> th.Tensor:
        """The log-density whose negative estimates the entropy bonus: over the first ``entropy_dims`` dimensions."""
        dims = self.entropy_dims
        return gaussian_log_prob(mean[..., :dims], log_std[..., :dims], gaussian_actions[..., :dims])

    def update(
        self,
        trajectories: Trajectories,
        advantages: th.Tensor,
        returns: th.Tensor,
        gradient_steps: int,
        batch_size: int,
        logger: Logger,
    ) -> bool:
        """
        Take ``gradient_steps`` minibatch steps on the valid steps of ``trajectories``.

        :param trajectories: On-policy imagined trajectories of ``actor``.
        :param advantages: Their GAE advantages, ``[horizon, n]`` (:meth:`advantages`).
        :param returns: Their value targets, ``[horizon, n]``.
        :param gradient_steps: Number of minibatch updates.
        :param batch_size: Minibatch size.
        :param logger: Where ``<name>/actor_loss``, ``value_loss``, ``clip_fraction``, ``kl``, ... go.
        :return: Whether the update diverged (a non-finite loss): then the networks, optimizers
            and dual variable are back at their state from before this call.
        """
        snapshot = Snapshot([self.actor, self.value_net, *self.optimizers, *self.trust_region.state_objects()])
        valid = trajectories.valid.reshape(-1)
        obs = trajectories.observations.reshape(-1, trajectories.observations.shape[-1])[valid]
        gaussian_actions = trajectories.gaussian_actions.reshape(-1, trajectories.gaussian_actions.shape[-1])[valid]
        old_log_prob = trajectories.log_probs.reshape(-1)[valid]
        advantages, returns = advantages.reshape(-1)[valid], returns.reshape(-1)[valid]
        actor_losses, value_losses, clip_fractions = [], [], []
        for _ in range(gradient_steps):
            idx = th.randint(len(obs), (min(batch_size, len(obs)),), device=obs.device)
            mean, log_std, _ = self.actor.get_action_dist_params(obs[idx])
            log_prob = gaussian_log_prob(mean, log_std, gaussian_actions[idx])
            ratio = th.exp(log_prob - old_log_prob[idx])
            adv = advantages[idx]
            adv = (adv - adv.mean()) / (adv.std() + 1e-8) if len(adv) > 1 else adv
            surrogate = -th.min(ratio * adv, th.clamp(ratio, 1 - self.clip_range, 1 + self.clip_range) * adv).mean()
            with th.no_grad():
                ref_mean, ref_log_std, _ = self.reference.get_action_dist_params(obs[idx])
            kl = diag_gaussian_kl(mean, log_std, ref_mean, ref_log_std).mean()
            value_loss = F.mse_loss(self.value_net(obs[idx]).reshape(-1), returns[idx])
            entropy_log_prob = self.entropy_log_prob(mean, log_std, gaussian_actions[idx])
            loss = (
                surrogate + self.ent_coef * entropy_log_prob.mean() + self.trust_region.penalty(kl) + self.vf_coef * value_loss
            )
            if not all_finite(loss):
                snapshot.restore()
                return True
            self.actor.optimizer.zero_grad()
            self.value_net.optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
            nn.utils.clip_grad_norm_(self.value_net.parameters(), self.max_grad_norm)
            self.actor.optimizer.step()
            self.value_net.optimizer.step()
            self.trust_region.update_dual(kl)
            actor_losses.append(surrogate.detach())
            value_losses.append(value_loss.detach())
            clip_fractions.append(((ratio - 1).abs() > self.clip_range).float().mean())
        if gradient_steps > 0:
            logger.record(f"{self.name}/actor_loss", float(th.stack(actor_losses).mean()))
            logger.record(f"{self.name}/value_loss", float(th.stack(value_losses).mean()))
            logger.record(f"{self.name}/clip_fraction", float(th.stack(clip_fractions).mean()))
            self.trust_region.log_stats(logger)
        return False
