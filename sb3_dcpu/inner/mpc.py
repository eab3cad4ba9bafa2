"""The MPC inner optimizer: the policy distilled from the planner's actions inside a KL trust region."""

from typing import Any

import torch as th
from stable_baselines3.common.logger import Logger
from stable_baselines3.sac.policies import Actor

from sb3_dcpu.distributions import diag_gaussian_kl, gaussian_log_prob
from sb3_dcpu.guards import Snapshot, all_finite
from sb3_dcpu.inner.base import Improvement, InnerOptimizer, Procedure
from sb3_dcpu.inner.planning import ModelPredictiveControl, Plan
from sb3_dcpu.trust_regions import TrustRegion

# The ``inner_kwargs`` of ``inner_optimizer="mpc"`` and their defaults: the planner's (ModelPredictiveControl's
# keyword arguments; ``init_std=None`` is DEFAULT_INIT_STD of the search space), the distillation's plan_states,
# and whether DCPU's real env steps come from the planner.
MPC_DEFAULTS: dict[str, Any] = {
    "horizon": 15,
    "population": 100,
    "elites": 10,
    "iterations": 3,
    "init_std": None,
    "search_space": "actions",
    "plan_states": 32,
    "act_with_planner": True,
}
# Planned actions on the bounds would have an infinite pre-tanh value.
_TANH_BOUND = 1.0 - 1e-4


class ConstrainedDistillation(InnerOptimizer):
    """
    Behaviour cloning of the planner (paper, Algorithm 4; POPLIN-A): the actor maximizes the
    likelihood of the planned actions at the states the model visits along the plan, with
    the trust-region term: ``loss = -E[log actor(a* | s)] + lambda * E_s[KL(actor || reference)]``.

    :param name: Logger prefix.
    :param actor: The policy being distilled (a tanh-squashed Gaussian).
    :param reference: The frozen policy of the trust region.
    :param trust_region: The KL trust region and its dual variable.
    :param planner: The planner it distils.
    :param plan_states: Real states planned from per procedure.
    """

    def __init__(
        self,
        name: str,
        actor: Actor,
        reference: Actor,
        trust_region: TrustRegion,
        planner: ModelPredictiveControl,
        plan_states: int,
    ) -> None:
        super().__init__(name, actor, reference, trust_region)
        self.planner = planner
        self.plan_states = plan_states

    def improve(self, procedure: Procedure) -> Improvement:
        """Its own states from a rollout of the actor, plans from real states in its model, then distillation."""
        rollouts = self._rollouts(procedure, self.planner.horizon)
        with procedure.timed(f"{self.name}_planning"):
            plan = self.planner.plan(self.actor, procedure.sample_real(self.plan_states).observations, procedure.model_env)
        with procedure.timed(f"{self.name}_updates"):
            diverged = self.update(plan, procedure.gradient_steps, procedure.batch_size, procedure.logger)
        return Improvement(diverged, rollouts.states, rollouts.disagreement, rollouts.rollout_ids)

    def update(self, plan: Plan, gradient_steps: int, batch_size: int, logger: Logger) -> bool:
        """
        Take ``gradient_steps`` minibatch steps on the (state, planned action) pairs of ``plan``.

        :return: Whether the update diverged (then actor, optimizer and dual are restored).
        """
        particles, _, horizon, obs_dim = plan.states.shape
        actions = plan.actions.unsqueeze(0).expand(particles, -1, -1, -1)
        valid = plan.valid.reshape(-1)
        states = plan.states.reshape(-1, obs_dim)[valid]
        targets = th.atanh(actions.reshape(-1, actions.shape[-1])[valid].clamp(-_TANH_BOUND, _TANH_BOUND))
        if len(states) == 0 or gradient_steps == 0:
            return False
        snapshot = Snapshot([self.actor, *self.optimizers, *self.trust_region.state_objects()])
        bc_losses, losses = [], []
        for _ in range(gradient_steps):
            idx = th.randint(len(states), (min(batch_size, len(states)),), device=states.device)
            mean, log_std, _ = self.actor.get_action_dist_params(states[idx])
            with th.no_grad():
                ref_mean, ref_log_std, _ = self.reference.get_action_dist_params(states[idx])
            kl = diag_gaussian_kl(mean, log_std, ref_mean, ref_log_std).mean()
            bc_loss = -gaussian_log_prob(mean, log_std, targets[idx]).mean()
            loss = bc_loss + self.trust_region.penalty(kl)
            if not all_finite(loss):
                snapshot.restore()
                return True
            self.actor.optimizer.zero_grad()
            loss.backward()
            self.actor.optimizer.step()
            self.trust_region.update_dual(kl.detach())
            bc_losses.append(bc_loss.detach())
            losses.append(loss.detach())
        logger.record(f"{self.name}/actor_loss", float(th.stack(losses).mean()))
        logger.record(f"{self.name}/bc_loss", float(th.stack(bc_losses).mean()))
        self.trust_region.log_stats(logger)
        return False
