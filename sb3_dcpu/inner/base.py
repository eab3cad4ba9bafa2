"""What the inner optimizers share: one ``improve`` per procedure, the actor each improves, its trust
region and, for SAC and BPTT, the entropy bonus."""

from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any, NamedTuple

import torch as th
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.sac.policies import Actor

from sb3_dcpu.distributions import diag_gaussian_kl
from sb3_dcpu.dynamics.model_env import ModelEnv
from sb3_dcpu.guards import Snapshot, evaluating
from sb3_dcpu.rollouts import ModelBuffer, Rollouts, branched_rollouts
from sb3_dcpu.trust_regions import TrustRegion

ACCEPTANCE_Z = 1.645
"""
Standard errors by which the acceptance rule lets a step's surrogate fall short of the
reference's: a one-sided test at the 5% level. Both are estimated on the same states and
draws, so the test is on the mean of the paired per-state differences: a step is cut only on
evidence that it is worse, since cutting one whose shortfall is within the estimate's own
noise would only waste the trust region.
"""


@dataclass
class Procedure:
    """What DCPU gives a learner for one procedure of one iteration."""

    model_env: ModelEnv
    """The model in the procedure's mode (mean model, ensemble, a member, optimistic)."""
    sample_real: Callable[[int], ReplayBufferSamples]
    """``n`` real transitions, in float32."""
    rollout_batch_size: int
    rollout_length: int
    """The model rollout length now (the Dyna back ends'; BPTT and MPC have horizons of their own)."""
    model_buffer_capacity: int
    """The transitions a Dyna back end's model buffer holds now: its iterations of rollouts at this length."""
    gradient_steps: int
    batch_size: int
    logger: Logger
    timed: Callable[[str], AbstractContextManager[None]]
    """``with timed(part):`` adds the block's seconds to ``time/<part>_s``."""


class Improvement(NamedTuple):
    """What one procedure did."""

    diverged: bool
    """A non-finite loss: the learner is back at its state from before the procedure."""
    states: th.Tensor
    """The procedure's own model states, visited by the policy it started from: where its trust region is measured."""
    omega: float
    """The width of the ensemble's confidence set along those rollouts (eq. 5)."""
    rollout_ids: th.Tensor | None = None
    """The model rollout each state belongs to (``None``: the states are independent draws)."""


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

    def improve(self, procedure: Procedure) -> Improvement:
        """
        One procedure: generate this back end's data from the model with the actor as it starts
        (the trust region's reference), tell the trust region the uncertainty along it, then
        take ``procedure.gradient_steps`` updates.
        """
        raise NotImplementedError

    def forget(self) -> None:
        """Drop the model data kept from earlier iterations (PSRL, when it draws a new member)."""

    def evaluation_state(self) -> list[Any]:
        """
        What this learner has learned about its actor's value besides the actor itself: its
        value networks, their optimizers and the entropy coefficient (none for MPC distillation).
        """
        return []

    def continue_from(self, previous: "InnerOptimizer") -> None:
        """
        Start this procedure's evaluation where ``previous``'s is, as its actor starts where the
        previous procedure's actor is (``DCPU(hand_on_critics=True)``): q_t starts from pi_{t-1}
        and is first valued with pi_{t-1}'s critic, pi_t starts from q_t and its critic from q_t's.
        Each critic is still trained on its own procedure's model data before the actor uses it.

        :param previous: The learner of the procedure that ran before this one, of the same back end.
        """
        Snapshot(previous.evaluation_state()).restore(into=self.evaluation_state())

    def _start_states(self, procedure: Procedure, length: int) -> th.Tensor:
        """``rollout_batch_size`` real states to start the procedure's ``length``-step model rollouts from."""
        procedure.logger.record("model/rollout_length", length)
        return procedure.sample_real(procedure.rollout_batch_size).observations

    def _rollouts(self, procedure: Procedure, length: int, buffer: ModelBuffer | None = None) -> Rollouts:
        """Branched rollouts of the actor from real states, timed as ``<name>_rollouts``."""
        start_obs = self._start_states(procedure, length)
        with procedure.timed(f"{self.name}_rollouts"):
            rollouts = branched_rollouts(
                procedure.model_env, lambda obs: self.actor(obs, deterministic=False), start_obs, length, buffer
            )
        self.trust_region.observe_uncertainty(rollouts.disagreement)
        return rollouts

    def surrogate(self, obs: th.Tensor, noise: th.Tensor) -> th.Tensor | None:
        """
        The procedure's own objective of the current actor at each state of ``obs``, to be
        maximized in the mean, with the draws ``noise`` (:meth:`surrogate_draws`) fixed (common
        random numbers, so that two policies are compared on the same draws); ``None`` where
        the learner has no objective to evaluate a policy with.
        """
        return None

    def surrogate_states(self, obs: th.Tensor, rollout_ids: th.Tensor | None) -> tuple[th.Tensor, th.Tensor | None]:
        """The states :meth:`surrogate` scores, of the procedure's states ``obs``, and their rollouts: all of them."""
        return obs, rollout_ids

    def surrogate_draws(self, ref_mean: th.Tensor) -> th.Tensor:
        """The random draws of :meth:`surrogate`: a standard Gaussian per state and action dimension of ``ref_mean``."""
        return th.randn_like(ref_mean)

    @th.no_grad()
    def enforce_trust_region(self, obs: th.Tensor, bisections: int, rollout_ids: th.Tensor | None = None) -> "TrustRegionStep":
        """The line search of :meth:`_line_search`, its networks in evaluation mode (no batch-norm updates)."""
        with evaluating(self.actor, self.reference, *self.evaluated_networks()):
            return self._line_search(obs, bisections, rollout_ids)

    def evaluated_networks(self) -> list[th.nn.Module]:
        """The networks :meth:`surrogate` evaluates besides the actor."""
        return []

    def _line_search(self, obs: th.Tensor, bisections: int, rollout_ids: th.Tensor | None = None) -> "TrustRegionStep":
        """
        Hand on a policy inside the trust region ``E_obs[KL(actor || reference)] <= eta`` that is
        no worse than the reference on :meth:`surrogate` (TRPO's acceptance rule).

        The actor's parameters move along the line from ``reference`` (where the procedure
        started) to where its updates took them. If the full step leaves the trust region, a
        bisection of ``bisections`` steps finds the largest fraction of it whose KL is at most
        eta, so the policy handed on sits on the boundary, not far inside it. A step whose mean
        surrogate falls short of the reference's by more than :data:`ACCEPTANCE_Z` standard
        errors of the paired per-state differences (clustered by rollout: the states of one
        model rollout are not independent) fails TRPO's acceptance rule; then a second
        bisection, between the reference (which passes: it is the baseline) and that step,
        finds the largest fraction that passes, so a cut step too ends as far out as the rule
        allows rather than on a grid of backtracks.

        :param obs: The procedure's own states (its model rollouts), the KL is averaged over.
        :param bisections: Steps of each of the two bisections.
        :param rollout_ids: The rollout each state of ``obs`` belongs to (``None``: each its own).
        """
        ref_mean, ref_log_std, _ = self.reference.get_action_dist_params(obs)
        noise = self.surrogate_draws(ref_mean)  # the same for every policy compared

        def kl() -> float:
            mean, log_std, _ = self.actor.get_action_dist_params(obs)
            return float(diag_gaussian_kl(mean, log_std, ref_mean, ref_log_std).mean())

        params = list(self.actor.parameters())
        start = [p.detach().clone() for p in self.reference.parameters()]
        step = [p.detach() - s for p, s in zip(params, start, strict=True)]

        def move(fraction: float) -> None:
            for param, origin, delta in zip(params, start, step, strict=True):
                param.copy_(origin + fraction * delta)

        try:
            return self._search(obs, noise, bisections, kl, move, rollout_ids)
        except BaseException:
            move(1.0)  # an interrupt (Ctrl-C) leaves the updates' policy whole, not layers at different fractions
            raise

    def _search(
        self,
        obs: th.Tensor,
        noise: th.Tensor,
        bisections: int,
        kl: Callable[[], float],
        move: Callable[[float], None],
        rollout_ids: th.Tensor | None,
    ) -> "TrustRegionStep":
        """The KL bisection and the acceptance rule's bisection of :meth:`_line_search` along ``move``'s line."""
        eta = self.trust_region.current_eta()
        value = kl()
        if eta is None:  # an unconstrained update (greedy, psrl, ofu) is handed on as it is
            return TrustRegionStep(value, 1.0, False, 0.0, 0.0, 0)
        scored, clusters = self.surrogate_states(obs, rollout_ids)
        move(0.0)
        baseline = self.surrogate(scored, noise)
        move(1.0)
        fraction, active = 1.0, value > eta
        if active:
            low, high = 0.0, 1.0  # KL(low) <= eta < KL(high)
            for _ in range(bisections):
                middle = 0.5 * (low + high)
                move(middle)
                low, high = (middle, high) if kl() <= eta else (low, middle)
            fraction = low
            move(fraction)
        improvement, standard_error, steps = 0.0, 0.0, 0
        if baseline is not None:

            def test(at: float) -> tuple[bool, float, float]:
                move(at)
                mean, error = paired_difference(self.surrogate(scored, noise), baseline, clusters)  # type: ignore[arg-type]
                return mean >= -ACCEPTANCE_Z * error, mean, error

            passed, improvement, standard_error = test(fraction)
            if not passed:
                # passes(low), fails(high); the reference itself passes with a difference of 0.
                low, high, improvement, standard_error = 0.0, fraction, 0.0, 0.0
                for steps in range(1, bisections + 1):  # noqa: B007 (read after the loop)
                    middle = 0.5 * (low + high)
                    passed, mean, error = test(middle)
                    if passed:
                        low, improvement, standard_error = middle, mean, error
                    else:
                        high = middle
                fraction = low
                move(fraction)
        return TrustRegionStep(kl(), fraction, active, improvement, standard_error, steps)


class TrustRegionStep(NamedTuple):
    """What :meth:`InnerOptimizer.enforce_trust_region` handed on."""

    kl: float
    """``E_obs[KL(actor || reference)]`` of the policy handed on."""
    fraction: float
    """The fraction of the procedure's step kept."""
    active: bool
    """Whether the trust region was active: the procedure's full step went past eta."""
    improvement: float
    """Mean surrogate of the policy handed on minus the reference's (0 without a surrogate)."""
    improvement_se: float
    """The standard error of ``improvement`` over the states (0 without a surrogate)."""
    acceptance_steps: int
    """Steps of the acceptance rule's bisection (0: the step the KL bisection gave passed the rule)."""


def paired_difference(values: th.Tensor, baseline: th.Tensor, clusters: th.Tensor | None = None) -> tuple[float, float]:
    """
    The mean of ``values - baseline`` and its standard error, the two estimated at the same
    states; a single value (a 0-d tensor) has no spread, so its error is 0. With ``clusters``
    the error is the cluster-robust one of a mean (Liang and Zeger 1986, with the small-sample
    factor ``k / (k - 1)`` for ``k`` clusters): states of one rollout vary together, and
    treating them as independent would understate the error by up to the square root of the
    rollout length.

    :param values: One policy's surrogate per state.
    :param baseline: The other policy's, at the same states and draws.
    :param clusters: ``[n]`` integer labels of the states' clusters (``None``: each its own).
    """
    difference = (values - baseline).reshape(-1).double()
    mean = difference.mean()
    n = difference.numel()
    # Each state its own cluster: the formula is then the usual std / sqrt(n).
    labels = th.arange(n, device=difference.device) if clusters is None else th.unique(clusters, return_inverse=True)[1]
    k = int(labels.max()) + 1
    if k < 2:
        return float(mean), 0.0
    residual_sums = th.zeros(k, dtype=difference.dtype, device=difference.device).index_add_(0, labels, difference - mean)
    return float(mean), float((k / (k - 1) * (residual_sums**2).sum()) ** 0.5 / n)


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
    :param entropy_dims: The leading action dimensions the entropy covers (``None``: all;
        OFU's real action, without the hallucinated control).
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
        entropy_dims: int | None = None,
    ) -> None:
        super().__init__(name, actor, reference, trust_region)
        self.target_entropy = target_entropy
        self.entropy_dims = entropy_dims
        self.log_ent_coef: th.Tensor | None = None
        self.ent_coef_optimizer: th.optim.Adam | None = None
        if isinstance(ent_coef, str) and ent_coef.startswith("auto"):
            init_value = float(ent_coef.split("_")[1]) if "_" in ent_coef else 1.0
            self.log_ent_coef = th.log(th.full((1,), init_value, device=device)).requires_grad_(True)
            # One tensor: the plain loop steps it in half the time of the foreach kernels.
            self.ent_coef_optimizer = th.optim.Adam([self.log_ent_coef], lr=learning_rate, foreach=False)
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

    def evaluation_state(self) -> list[Any]:
        """The learned entropy coefficient and its optimizer, if it is learned."""
        if self.log_ent_coef is None:
            return []
        return [self.log_ent_coef, self.ent_coef_optimizer]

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
