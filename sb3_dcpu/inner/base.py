"""What the inner optimizers share: the actor each improves, its trust region and, for SAC and BPTT, the entropy bonus."""

import torch as th
from stable_baselines3.sac.policies import Actor

from sb3_dcpu.distributions import diag_gaussian_kl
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


class EntropyRegularized(InnerOptimizer):
    """
    An inner optimizer whose objective has SAC's entropy bonus ``-alpha * log pi(a|s)``, with
    ``alpha`` fixed or learned towards a target entropy (SB3's ``ent_coef="auto"``).

    :param name: Logger prefix.
    :param actor: The policy being optimized.
    :param reference: The frozen policy of the trust region.
    :param trust_region: The KL trust region and its dual variable.
    :param target_entropy: Target entropy of the entropy-coefficient update.
    :param ent_coef: ``"auto"``/``"auto_<init>"`` to learn it, or a fixed float.
    :param learning_rate: Learning rate of the entropy coefficient.
    :param device: Torch device.
    """

    def __init__(
        self,
        name: str,
        actor: Actor,
        reference: Actor,
        trust_region: TrustRegion,
        target_entropy: float,
        ent_coef: str | float,
        learning_rate: float,
        device: th.device,
    ) -> None:
        super().__init__(name, actor, reference, trust_region)
        self.target_entropy = target_entropy
        self.log_ent_coef: th.Tensor | None = None
        self.ent_coef_optimizer: th.optim.Adam | None = None
        if isinstance(ent_coef, str) and ent_coef.startswith("auto"):
            init_value = float(ent_coef.split("_")[1]) if "_" in ent_coef else 1.0
            self.log_ent_coef = th.log(th.full((1,), init_value, device=device)).requires_grad_(True)
            self.ent_coef_optimizer = th.optim.Adam([self.log_ent_coef], lr=learning_rate)
            self.ent_coef_tensor = None
        else:
            self.ent_coef_tensor = th.tensor(float(ent_coef), device=device)

    @property
    def optimizers(self) -> list[th.optim.Optimizer]:
        """Optimizers whose learning rate follows the algorithm's schedule."""
        return super().optimizers + ([self.ent_coef_optimizer] if self.ent_coef_optimizer is not None else [])

    def entropy_state(self) -> list[th.Tensor]:
        """The learned coefficient, if any (restored with the networks when an update diverges)."""
        return [] if self.log_ent_coef is None else [self.log_ent_coef]

    @property
    def ent_coef(self) -> th.Tensor:
        """The entropy coefficient's current value (a constant of the actor loss)."""
        if self.log_ent_coef is None:
            assert self.ent_coef_tensor is not None
            return self.ent_coef_tensor
        return th.exp(self.log_ent_coef.detach())

    def update_ent_coef(self, log_prob: th.Tensor) -> None:
        """
        One step of the learned coefficient towards the target entropy (nothing if it is fixed).

        :param log_prob: Log-probabilities of the actor's current actions (detached here).
        """
        if self.log_ent_coef is None or self.ent_coef_optimizer is None:
            return
        # d/d(log alpha) of SAC's loss -log_alpha * (log_prob + target), set by hand:
        # cheaper than a backward pass through a one-parameter graph.
        self.log_ent_coef.grad = -(log_prob.detach() + self.target_entropy).mean().reshape(1)
        self.ent_coef_optimizer.step()
