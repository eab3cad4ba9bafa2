"""The SAC inner optimizer: actor-critic updates of one policy inside a KL trust region."""

from collections.abc import Callable, Iterator
from typing import Any

import torch as th
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import get_parameters_by_name
from stable_baselines3.sac.policies import Actor
from torch.nn import functional as F

from sb3_dcpu.distributions import diag_gaussian_kl, sample_squashed, squashed_log_prob
from sb3_dcpu.guards import Snapshot, all_finite, evaluating, frozen
from sb3_dcpu.inner.base import EntropyRegularized, Improvement, Procedure
from sb3_dcpu.policies import EnsembleCritic
from sb3_dcpu.rollouts import ModelBuffer, stacked
from sb3_dcpu.trust_regions import TrustRegion

STACK_ROWS = 1 << 16
"""The most transitions of an update's batches drawn at once (:meth:`ConstrainedSAC.batch_sampler`)."""


class ConstrainedSAC(EntropyRegularized):
    """
    SAC updates of ``actor`` with the trust-region term of ``trust_region``:
    ``actor_loss = SAC_actor_loss + lambda * E_s[KL(actor(·|s) || reference(·|s))]``.

    It owns its entropy coefficient (learned as SB3's SAC does, ``ent_coef="auto"``).

    :param name: Logger prefix (``"local"``, ``"conservative"``, or the system's: ``"greedy"``, ``"psrl"``, ``"ofu"``).
    :param actor: The policy being optimized.
    :param reference: The frozen policy of the trust region.
    :param critic: Critic valuing ``actor``.
    :param critic_target: Its Polyak-averaged target.
    :param trust_region: The KL trust region and its dual variable.
    :param gamma: Discount factor.
    :param tau: Polyak coefficient of the target update.
    :param target_entropy: Target entropy of the entropy-coefficient update.
    :param ent_coef: ``"auto"``/``"auto_<init>"`` to learn it, or a fixed float.
    :param learning_rate: Learning rate of the entropy coefficient.
    :param device: Torch device.
    :param buffer: The model buffer its branched rollouts go to (Dyna).
    :param real_ratio: Fraction of real transitions in each batch.
    :param hallucination_dim: Trailing actor outputs that are OFU's hallucinated controls
        (real transitions enter the critic with ``u = 0``).
    :param entropy_dims: The leading action dimensions the entropy covers (``None``: all).
    """

    def __init__(
        self,
        name: str,
        actor: Actor,
        reference: Actor,
        critic: EnsembleCritic,
        critic_target: EnsembleCritic,
        trust_region: TrustRegion,
        gamma: float,
        tau: float,
        target_entropy: float,
        ent_coef: str | float,
        learning_rate: float,
        device: th.device,
        buffer: ModelBuffer,
        real_ratio: float,
        hallucination_dim: int = 0,
        entropy_dims: int | None = None,
    ) -> None:
        super().__init__(name, actor, reference, trust_region, target_entropy, ent_coef, learning_rate, device, entropy_dims)
        self.buffer = buffer
        self.real_ratio = real_ratio
        self.hallucination_dim = hallucination_dim
        self.critic = critic
        self.critic_target = critic_target
        self.gamma = gamma
        self.tau = tau
        # BatchNorm running statistics are no parameters: copied to the target at each update, as SAC does.
        self.batch_norm_stats = get_parameters_by_name(critic, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(critic_target, ["running_"])

    @property
    def optimizers(self) -> list[th.optim.Optimizer]:
        """Optimizers whose learning rate follows the algorithm's schedule."""
        return [*super().optimizers, self.critic.optimizer]

    def improve(self, procedure: Procedure) -> Improvement:
        """Dyna: branched rollouts into the model buffer, then SAC updates on batches mixing real data."""
        self.buffer.resize(procedure.model_buffer_capacity)
        rollouts = self._rollouts(procedure, procedure.rollout_length, self.buffer)
        with procedure.timed(f"{self.name}_updates"):
            sample = self.batch_sampler(procedure.sample_real, procedure.batch_size)
            diverged = self.update(sample, procedure.gradient_steps, procedure.logger)
        return Improvement(diverged, rollouts.states, rollouts.disagreement, rollouts.rollout_ids)

    def forget(self) -> None:
        self.buffer.clear()

    def batch_sampler(
        self, sample_real: Callable[[int], ReplayBufferSamples], batch_size: int
    ) -> Callable[[int], Iterator[ReplayBufferSamples]]:
        """
        ``n`` training batches of ``real_ratio`` real transitions and model transitions from
        the buffer, as stacks ``[k, batch_size, ...]`` of ``k`` batches each (``k`` summing to
        ``n``): an update's batches are drawn together, with one index per field for a stack
        rather than one per batch, since the buffers do not change while the update runs.
        """
        n_real = int(round(self.real_ratio * batch_size))
        pad = self.hallucination_dim
        per_stack = max(1, STACK_ROWS // batch_size)

        def draw(k: int) -> ReplayBufferSamples:
            real = sample_real(k * n_real)
            if pad:  # real transitions happened with no hallucinated control: u = 0
                real = real._replace(actions=th.cat([real.actions, real.actions.new_zeros(k * n_real, pad)], dim=1))
            real = stacked(real, k)
            if n_real == batch_size:
                return real
            model = stacked(self.buffer.sample(k * (batch_size - n_real)), k)
            return ReplayBufferSamples(*(th.cat([r, m], dim=1) for r, m in zip(real[:5], model[:5], strict=True)))

        def sample(n: int) -> Iterator[ReplayBufferSamples]:
            for start in range(0, n, per_stack):
                yield draw(min(per_stack, n - start))

        return sample

    def evaluation_state(self) -> list[Any]:
        """The critic, its target and optimizer, and the entropy coefficient."""
        return [self.critic, self.critic_target, self.critic.optimizer, *super().evaluation_state()]

    def evaluated_networks(self) -> list[th.nn.Module]:
        """The critic, which :meth:`surrogate` evaluates."""
        return [self.critic]

    def surrogate(self, obs: th.Tensor, noise: th.Tensor) -> th.Tensor:
        """SAC's actor objective ``min_k Q_k(s, a) - alpha * log pi(a|s)`` per state, ``a = tanh(mean + std * noise)``."""
        mean, log_std, _ = self.actor.get_action_dist_params(obs)
        gaussian = mean + log_std.exp() * noise
        log_prob = squashed_log_prob(mean, log_std, gaussian, self.entropy_dims)
        q = self.critic(obs, th.tanh(gaussian)).min(dim=0).values.reshape(-1)
        return q - self.ent_coef * log_prob.reshape(-1)

    def update(self, sample: Callable[[int], Iterator[ReplayBufferSamples]], gradient_steps: int, logger: Logger) -> bool:
        """
        Take ``gradient_steps`` SAC steps on batches from ``sample`` and log their means.

        :param sample: Returns ``n`` training batches (real and model data mixed) as stacks
            (:meth:`batch_sampler`).
        :param gradient_steps: Number of updates.
        :param logger: Where ``<name>/actor_loss``, ``critic_loss``, ``ent_coef``, ``kl``, ... go.
        :return: Whether the update diverged (a non-finite loss): then every network, optimizer
            and coefficient is back at its state from before this call.
        """
        snapshot = Snapshot(self._state_objects())
        critic_params, target_params = list(self.critic.parameters()), list(self.critic_target.parameters())
        actor_losses, critic_losses, ent_coefs = [], [], []
        for stack in sample(gradient_steps):
            # The reference is frozen for the whole update: its distribution on every batch of the stack in one pass.
            with th.no_grad(), evaluating(self.reference):
                ref_mean, ref_log_std, _ = self.reference.get_action_dist_params(stack.observations.flatten(0, 1))
            ref_mean, ref_log_std = (x.unflatten(0, stack.observations.shape[:2]) for x in (ref_mean, ref_log_std))
            for i in range(stack.observations.shape[0]):
                batch = ReplayBufferSamples(*(x[i] for x in stack[:5]))
                # One actor pass gives the action, its log-probability and the trust-region KL.
                mean, log_std, _ = self.actor.get_action_dist_params(batch.observations)
                actions_pi, log_prob = sample_squashed(mean, log_std, self.entropy_dims)
                log_prob = log_prob.reshape(-1, 1)

                ent_coef = self.ent_coef
                self.update_ent_coef(log_prob)
                ent_coefs.append(ent_coef)

                with th.no_grad():
                    next_mean, next_log_std, _ = self.actor.get_action_dist_params(batch.next_observations)
                    next_actions, next_log_prob = sample_squashed(next_mean, next_log_std, self.entropy_dims)
                    next_q = self.critic_target(batch.next_observations, next_actions).amin(dim=0)
                    next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
                    target_q = batch.rewards + (1 - batch.dones) * self.gamma * next_q
                current_q = self.critic(batch.observations, batch.actions)
                # Same scale as SB3's SAC: 0.5 * sum over heads of each head's MSE.
                critic_loss = 0.5 * F.mse_loss(current_q, target_q.expand_as(current_q)) * current_q.shape[0]
                self.critic.optimizer.zero_grad()
                critic_loss.backward()
                self.critic.optimizer.step()
                critic_losses.append(critic_loss.detach())

                # The critic is a constant of the actor loss: no gradients for its weights.
                with frozen(self.critic):
                    min_q_pi = self.critic(batch.observations, actions_pi).amin(dim=0)
                kl = diag_gaussian_kl(mean, log_std, ref_mean[i], ref_log_std[i]).mean()
                actor_loss = (ent_coef * log_prob - min_q_pi).mean() + self.trust_region.penalty(kl)
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                actor_losses.append(actor_loss.detach())
                self.trust_region.update_dual(kl)

                with th.no_grad():  # Polyak averaging in one fused call per step (SB3's polyak_update loops)
                    th._foreach_lerp_(target_params, critic_params, self.tau)
                    if self.batch_norm_stats:
                        th._foreach_copy_(self.batch_norm_stats_target, self.batch_norm_stats)

        if gradient_steps == 0:
            return False
        # Checked once, not at every step: a non-finite loss (a NaN log-probability makes the
        # actor loss one) spreads to every later loss, and the whole update is undone then.
        actor_loss, critic_loss = th.stack(actor_losses), th.stack(critic_losses)
        if not all_finite(actor_loss, critic_loss):
            snapshot.restore()
            return True
        logger.record(f"{self.name}/actor_loss", float(actor_loss.mean()))
        logger.record(f"{self.name}/critic_loss", float(critic_loss.mean()))
        logger.record(f"{self.name}/ent_coef", float(th.stack(ent_coefs).mean()))
        self.trust_region.log_stats(logger)
        return False

    def _state_objects(self) -> list[Any]:
        """Everything an update changes (restored together when it diverges)."""
        return [
            self.actor,
            self.critic,
            self.critic_target,
            *self.optimizers,
            *self.entropy_state(),
            *self.trust_region.state_objects(),
        ]
