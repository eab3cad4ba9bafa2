"""What every inner optimizer holds: its name, the actor it improves and that actor's trust region."""

import torch as th
from stable_baselines3.sac.policies import Actor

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
