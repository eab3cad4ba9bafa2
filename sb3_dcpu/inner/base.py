"""What every inner optimizer holds: its name, the actor it improves and that actor's trust region."""

import torch as th
from stable_baselines3.sac.policies import Actor

from sb3_dcpu.distributions import diag_gaussian_kl
from sb3_dcpu.policies import ValueNetwork
from sb3_dcpu.trust_regions import TrustRegion


class InnerOptimizer:
    """
    The common part of the inner optimizers of DCPU's two procedures.

    :param name: Logger prefix (``"local"``, ``"conservative"``, or the exploration mode).
    :param actor: The policy being optimized (a tanh-squashed Gaussian).
    :param reference: The frozen policy of the trust region.
    :param trust_region: The KL trust region and its dual variable.
    """

    def __init__(self, name: str, actor: Actor, reference: Actor, trust_region: TrustRegion) -> None:
        self.name = name
        self.actor = actor
        self.reference = reference
        self.trust_region = trust_region

    @property
    def optimizers(self) -> list[th.optim.Optimizer]:
        """Optimizers whose learning rate follows the algorithm's schedule."""
        return [self.actor.optimizer]

    @th.no_grad()
    def enforce_trust_region(self, obs: th.Tensor, max_backtracks: int) -> tuple[float, float]:
        """
        Backtrack the actor from where its updates took it towards ``reference`` (its start)
        until ``E_obs[KL(actor || reference)] <= eta``: the step is halved up to
        ``max_backtracks`` times, and dropped if the bound still fails.

        :param obs: States the KL is averaged over.
        :param max_backtracks: Halvings of the step before it is dropped.
        :return: The KL after the line search and the fraction of the step kept.
        """
        ref_mean, ref_log_std, _ = self.reference.get_action_dist_params(obs)

        def kl() -> float:
            mean, log_std, _ = self.actor.get_action_dist_params(obs)
            return float(diag_gaussian_kl(mean, log_std, ref_mean, ref_log_std).mean())

        eta = self.trust_region.current_eta()
        value = kl()
        if eta is None or value <= eta:
            return value, 1.0
        params = list(self.actor.parameters())
        start = [p.detach().clone() for p in self.reference.parameters()]
        step = [p - s for p, s in zip(params, start, strict=True)]
        fraction = 1.0
        for _ in range(max_backtracks):
            fraction /= 2
            for param, origin, delta in zip(params, start, step, strict=True):
                param.copy_(origin + fraction * delta)
            value = kl()
            if value <= eta:
                return value, fraction
        for param, origin in zip(params, start, strict=True):
            param.copy_(origin)
        return kl(), 0.0


class ValueLearner(InnerOptimizer):
    """
    An inner optimizer with a state-value network of its own (the PPO and BPTT back ends).

    :param name: Logger prefix.
    :param actor: The policy being optimized.
    :param reference: The frozen policy of the trust region.
    :param value_net: State-value network with an ``optimizer`` attribute.
    :param trust_region: The KL trust region and its dual variable.
    """

    def __init__(self, name: str, actor: Actor, reference: Actor, value_net: ValueNetwork, trust_region: TrustRegion) -> None:
        super().__init__(name, actor, reference, trust_region)
        self.value_net = value_net

    @property
    def optimizers(self) -> list[th.optim.Optimizer]:
        return [self.actor.optimizer, self.value_net.optimizer]
