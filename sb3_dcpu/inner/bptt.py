"""The BPTT inner optimizer: policy gradients back-propagated through the learned model."""

from collections.abc import Callable
from typing import Any

import torch as th
from stable_baselines3.common.logger import Logger
from stable_baselines3.sac.policies import Actor
from torch import nn
from torch.nn import functional as F

from sb3_dcpu.distributions import diag_gaussian_kl
from sb3_dcpu.dynamics.model_env import ModelEnv
from sb3_dcpu.guards import Snapshot, all_finite, frozen
from sb3_dcpu.inner.base import EntropyRegularized, Improvement, Procedure
from sb3_dcpu.policies import ValueNetwork
from sb3_dcpu.trust_regions import TrustRegion

# The ``inner_kwargs`` of ``inner_optimizer="bptt"``, ConstrainedBPTT's keyword arguments below, and their defaults.
BPTT_DEFAULTS: dict[str, Any] = {"horizon": 5, "max_grad_norm": 1.0}


class ConstrainedBPTT(EntropyRegularized):
    """
    Model-based back-propagation through time (paper, Algorithm 3) inside a KL trust region.

    The actor's objective from real start states ``s_0`` is the soft return
    ``J = E[sum_{t<H} gamma^t (r_t - alpha * log pi(a_t|s_t)) + gamma^H V(s_H)]`` over an
    ``H``-step rollout through the differentiable model, with reparameterized actions (and
    reparameterized next states for probabilistic members); the loss
    ``-J + lambda * E_s[KL(actor || reference)]`` is differentiated through the model into the
    actor, the model's own weights frozen. The terminal value ``V`` is fitted to the
    rollouts' ``H - t``-step soft returns. The entropy bonus (SAC's, as in SVG and Dreamer)
    keeps the policy's spread: without it the std shrinks until every move of the mean
    costs the KL budget, and the trust region stalls the updates (measured on Pendulum-v1).

    :param name: Logger prefix.
    :param actor: The policy being optimized (a tanh-squashed Gaussian).
    :param reference: The frozen policy of the trust region.
    :param value_net: State-value network with an ``optimizer`` attribute.
    :param trust_region: The KL trust region and its dual variable.
    :param gamma: Discount factor.
    :param horizon: Rollout length H.
    :param max_grad_norm: Gradient-norm clipping of the actor and value updates.
    :param target_entropy: Target entropy of the entropy-coefficient update.
    :param ent_coef: ``"auto"``/``"auto_<init>"`` to learn it, or a fixed float (``0`` for
        the plain return of Algorithm 3).
    :param learning_rate: Learning rate of the entropy coefficient.
    :param device: Torch device.
    """

    def __init__(
        self,
        name: str,
        actor: Actor,
        reference: Actor,
        value_net: ValueNetwork,
        trust_region: TrustRegion,
        gamma: float,
        horizon: int,
        max_grad_norm: float,
        target_entropy: float,
        ent_coef: str | float,
        learning_rate: float,
        device: th.device,
    ) -> None:
        super().__init__(name, actor, reference, trust_region, target_entropy, ent_coef, learning_rate, device)
        self.value_net = value_net
        self.gamma = gamma
        self.horizon = horizon
        self.max_grad_norm = max_grad_norm
        # The model the last procedure rolled out through and its batch of start states, :meth:`surrogate`'s.
        self.last_model_env: ModelEnv | None = None
        self.last_batch_size = 0

    @property
    def optimizers(self) -> list[th.optim.Optimizer]:
        """Optimizers whose learning rate follows the algorithm's schedule."""
        return [*super().optimizers, self.value_net.optimizer]

    def evaluation_state(self) -> list[Any]:
        """The value network, its optimizer and the entropy coefficient."""
        return [self.value_net, self.value_net.optimizer, *super().evaluation_state()]

    def improve(self, procedure: Procedure) -> Improvement:
        """Its own states from a rollout of the actor, then gradient steps through the model, each from fresh real states."""
        rollouts = self._rollouts(procedure, self.horizon)
        self.last_model_env, self.last_batch_size = procedure.model_env, procedure.batch_size
        with procedure.timed(f"{self.name}_updates"):
            diverged = self.update(
                procedure.model_env,
                lambda: procedure.sample_real(procedure.batch_size).observations,
                procedure.gradient_steps,
                procedure.logger,
            )
        return Improvement(diverged, rollouts.states, rollouts.disagreement, rollouts.rollout_ids)

    def objective(
        self, model_env: ModelEnv, start_obs: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        """
        The differentiable H-step soft return from every start state.

        :param model_env: The model rolled out through.
        :param start_obs: ``[n, obs_dim]`` real start states.

        :return: ``J`` from each start state ``[n]``, the mean KL to the reference along the
            rollout, for the value fit the visited states ``[H, n, obs_dim]`` with their
            detached ``H - t``-step soft returns ``[H, n]``, and the actions' detached
            log-probabilities ``[H, n]`` (for the entropy coefficient).
        """
        ent_coef = self.ent_coef
        obs = start_obs
        members = model_env.draw_members(obs.shape[0])  # one model per trajectory (Algorithm 2)
        alive = th.ones(obs.shape[0], device=obs.device)
        states, rewards, log_probs, kls = [], [], [], []
        for _ in range(self.horizon):
            mean, log_std, _ = self.actor.get_action_dist_params(obs)
            with th.no_grad():
                ref_mean, ref_log_std, _ = self.reference.get_action_dist_params(obs)
            kls.append(diag_gaussian_kl(mean, log_std, ref_mean, ref_log_std))
            actions, log_prob = self.actor.action_dist.log_prob_from_params(mean, log_std)  # reparameterized
            transition = model_env.step(obs, actions, members)
            states.append(obs.detach())
            rewards.append((transition.rewards - ent_coef * log_prob) * alive)
            log_probs.append(log_prob.detach())
            alive = alive * (transition.finite & ~transition.dones).float()
            obs = transition.next_obs
        terminal = self.value_net(obs).reshape(-1) * alive
        discounts = self.gamma ** th.arange(self.horizon + 1, dtype=obs.dtype, device=obs.device)
        reward_matrix = th.stack(rewards)  # [H, n]
        ret = (discounts[:-1, None] * reward_matrix).sum(dim=0) + discounts[-1] * terminal
        with th.no_grad():
            # Value targets: the return from step t on, bootstrapped with V(s_H).
            targets = th.empty_like(reward_matrix)
            running = terminal.detach()
            for t in reversed(range(self.horizon)):
                running = reward_matrix[t].detach() + self.gamma * running
                targets[t] = running
        return ret, th.stack(kls).mean(), th.stack(states), targets, th.stack(log_probs)

    def evaluated_networks(self) -> list[th.nn.Module]:
        """The terminal value network, which :meth:`surrogate` evaluates."""
        return [self.value_net]

    def surrogate_states(self, obs: th.Tensor, rollout_ids: th.Tensor | None) -> tuple[th.Tensor, th.Tensor | None]:
        """
        The rollouts' real start states (the first block of ``obs``), at most a batch of them as
        an update draws, each its own rollout: a return from every visited state would cost
        ``H`` model steps for each of them in every evaluation of the line search.
        """
        starts = len(obs) if rollout_ids is None else int(rollout_ids.max()) + 1
        return obs[: min(starts, self.last_batch_size)], None

    def surrogate_draws(self, ref_mean: th.Tensor) -> th.Tensor:
        """A seed for all the draws of :meth:`surrogate`'s rollouts (actions, members, model noise)."""
        return th.randint(2**62, (), dtype=th.int64)

    def surrogate(self, obs: th.Tensor, noise: th.Tensor) -> th.Tensor:
        """
        The procedure's own objective, the ``H``-step soft return :meth:`objective`, from each
        state of ``obs``, through the model of the last procedure; every policy compared is
        rolled out on the same draws: the random generators seeded with ``noise``, then put back.
        """
        assert self.last_model_env is not None, "a surrogate needs the model of a procedure"
        with th.random.fork_rng():
            th.manual_seed(int(noise))
            return self.objective(self.last_model_env, obs)[0]

    def update(self, model_env: ModelEnv, sample_start: Callable[[], th.Tensor], gradient_steps: int, logger: Logger) -> bool:
        """
        Take ``gradient_steps`` actor and value steps, each on fresh rollouts from ``sample_start()``.

        :param model_env: The model rolled out through.
        :param sample_start: Draws a batch of real start states.
        :param gradient_steps: Actor and value steps.
        :param logger: Where the update's statistics go.

        :return: Whether the update diverged (then the networks, optimizers and dual are back
            at their state from before this call).
        """
        snapshot = Snapshot(
            [self.actor, self.value_net, *self.optimizers, *self.entropy_state(), *self.trust_region.state_objects()]
        )
        model = model_env.dynamics
        model.requires_grad_(False)  # gradients flow through the model, not into it
        returns, actor_losses, value_losses, grad_norms, ent_coefs = [], [], [], [], []
        try:
            for _ in range(gradient_steps):
                with frozen(self.value_net):
                    ret, kl, states, targets, log_probs = self.objective(model_env, sample_start())
                loss = -ret.mean() + self.trust_region.penalty(kl)
                if not all_finite(loss):
                    snapshot.restore()
                    return True
                self.actor.optimizer.zero_grad()
                loss.backward()
                grad_norms.append(nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm))
                self.actor.optimizer.step()
                self.trust_region.update_dual(kl.detach())
                ent_coefs.append(self.ent_coef)
                self.update_ent_coef(log_probs)

                value_loss = F.mse_loss(self.value_net(states.reshape(-1, states.shape[-1])).reshape(-1), targets.reshape(-1))
                if not all_finite(value_loss):
                    snapshot.restore()
                    return True
                self.value_net.optimizer.zero_grad()
                value_loss.backward()
                nn.utils.clip_grad_norm_(self.value_net.parameters(), self.max_grad_norm)
                self.value_net.optimizer.step()
                returns.append(ret.mean().detach())
                actor_losses.append(loss.detach())
                value_losses.append(value_loss.detach())
        finally:
            model.requires_grad_(True)
        if gradient_steps == 0:
            return False
        logger.record(f"{self.name}/actor_loss", float(th.stack(actor_losses).mean()))
        logger.record(f"{self.name}/model_return", float(th.stack(returns).mean()))
        logger.record(f"{self.name}/value_loss", float(th.stack(value_losses).mean()))
        logger.record(f"{self.name}/grad_norm", float(th.stack(grad_norms).mean()))
        logger.record(f"{self.name}/ent_coef", float(th.stack(ent_coefs).mean()))
        self.trust_region.log_stats(logger)
        return False
