import pytest
import torch as th
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution

from sb3_dcpu.distributions import diag_gaussian_kl
from sb3_dcpu.trust_regions import (
    AdaptiveTrustRegion,
    FixedTrustRegion,
    LinearTrustRegion,
    NoTrustRegion,
    ScheduleTrustRegion,
    make_trust_region,
)


def test_closed_form_kl_matches_monte_carlo_of_squashed_gaussians():
    th.manual_seed(0)
    mean_p, log_std_p = th.tensor([[0.3, -0.5]]), th.tensor([[-0.2, 0.1]])
    mean_q, log_std_q = th.tensor([[0.0, 0.2]]), th.tensor([[0.1, -0.3]])
    p, q = SquashedDiagGaussianDistribution(2), SquashedDiagGaussianDistribution(2)
    p.proba_distribution(mean_p.expand(200_000, -1), log_std_p.expand(200_000, -1))
    q.proba_distribution(mean_q.expand(200_000, -1), log_std_q.expand(200_000, -1))
    gaussian_actions = p.distribution.rsample()
    actions = th.tanh(gaussian_actions)
    # KL(p || q) = E_p[log p(a) - log q(a)] on the squashed actions.
    monte_carlo = (p.log_prob(actions, gaussian_actions) - q.log_prob(actions, gaussian_actions)).mean()
    closed_form = diag_gaussian_kl(mean_p, log_std_p, mean_q, log_std_q)
    assert closed_form.item() == pytest.approx(monte_carlo.item(), rel=0.02)
    assert diag_gaussian_kl(mean_p, log_std_p, mean_p, log_std_p).item() == pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize("kl, rises", [(0.5, True), (0.01, False)])
def test_dual_variable_rises_when_kl_exceeds_eta_and_falls_otherwise(kl, rises):
    region = FixedTrustRegion(0.1)
    region.setup("local", th.device("cpu"), dual_learning_rate=0.01)
    before = region.lambda_
    for _ in range(20):
        region.update_dual(th.tensor(kl))
    assert (region.lambda_ > before) == rises
    assert region.lambda_ != pytest.approx(before)


def test_penalty_is_lambda_times_kl_and_constant_in_lambda():
    region = FixedTrustRegion(0.1, init_lambda=2.0)
    region.setup("local", th.device("cpu"), dual_learning_rate=0.01)
    kl = th.tensor(0.3, requires_grad=True)
    penalty = region.penalty(kl)
    penalty.backward()
    assert penalty.item() == pytest.approx(0.6)
    assert kl.grad.item() == pytest.approx(2.0)
    assert region.log_lambda.grad is None


def test_unconstrained_has_no_dual_and_no_penalty():
    region = NoTrustRegion()
    region.setup("conservative", th.device("cpu"), dual_learning_rate=0.01)
    assert region.log_lambda is None and region.current_eta() is None
    assert region.penalty(th.tensor(5.0)).item() == 0.0
    region.update_dual(th.tensor(5.0))
    assert region.lambda_ == 0.0


@pytest.mark.parametrize(
    "spec, cls, eta",
    [
        (0.1, FixedTrustRegion, 0.1),
        (0, FixedTrustRegion, 0.0),
        (None, NoTrustRegion, None),
        ("lin_0.2_0.0", LinearTrustRegion, 0.2),
        (lambda progress: 0.05, ScheduleTrustRegion, 0.05),
    ],
)
def test_make_trust_region_from_hyperparameters(spec, cls, eta):
    region = make_trust_region(spec, "eta2")
    assert isinstance(region, cls)
    assert region.current_eta() == eta


def test_adaptive_threshold_is_corollary_1_through_pinsker():
    region = make_trust_region("adaptive", "eta2", alpha=2.0)
    assert isinstance(region, AdaptiveTrustRegion)
    assert region.current_eta() is None  # nothing measured yet
    region.observe_uncertainty(0.1)
    # TV <= alpha * omega = 0.2 as a KL bound: 2 * 0.2**2.
    assert region.current_eta() == pytest.approx(0.08)
    fixed = make_trust_region(0.1, "eta2")
    fixed.observe_uncertainty(5.0)
    assert fixed.current_eta() == 0.1


def test_adaptive_trust_region_constrains_every_iteration_from_the_first(tiny_kwargs):
    from benchmarks.trust_region import record_handed_on
    from sb3_dcpu import DCPU

    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, eta2="adaptive", **tiny_kwargs)
    records = record_handed_on(model)
    model.learn(150)
    rows = records["conservative"]
    # Omega is measured on the procedure's own rollouts before its updates, so eta exists at once.
    assert len(rows) == 4 and rows[0]["step"] == 75
    assert all(row["eta"] is not None and row["eta"] > 0 for row in rows)
    assert all(row["kl"] <= row["eta"] * (1 + 1e-6) for row in rows)


@pytest.mark.parametrize("spec", [-0.1, "fast", "lin_a_b", True, [0.1]])
def test_bad_trust_region_values_are_rejected(spec):
    with pytest.raises(ValueError, match="eta1="):
        make_trust_region(spec, "eta1")


def test_linear_schedule_follows_training_progress(tiny_kwargs):
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_dcpu import DCPU

    class RecordEta(BaseCallback):
        etas: list[float] = []

        def _on_rollout_start(self) -> None:
            self.etas.append(self.model.conservative_trust_region.current_eta())

        def _on_step(self) -> bool:
            return True

    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, eta2="lin_0.2_0.0", **tiny_kwargs)
    assert model.conservative_trust_region.current_eta() == pytest.approx(0.2)
    recorder = RecordEta()
    model.learn(200, callback=recorder)
    # Set by the hooks: 0.2 at the start, then 0.2 * (1 - steps / 200) after each 25-step collection.
    assert recorder.etas == pytest.approx([0.2 * (1 - k * 25 / 200) for k in range(8)])
    assert model.conservative_trust_region.current_eta() == pytest.approx(0.0)


def test_gae_of_a_known_trajectory():
    from sb3_dcpu.inner.ppo import ConstrainedPPO
    from sb3_dcpu.rollouts import Trajectories

    class ZeroValue(th.nn.Module):
        def forward(self, obs):
            return th.zeros(len(obs), 1)

    learner = ConstrainedPPO("local", None, None, ZeroValue(), NoTrustRegion(), 0.9, 0.5, 0.2, 0.0, 0.5, 0.5)
    # One rollout of 3 steps with rewards 1, 2, 3 that terminates at the second step.
    rewards = th.tensor([[1.0], [2.0], [3.0]])
    dones = th.tensor([[0.0], [1.0], [0.0]])
    trajectories = Trajectories(
        th.zeros(3, 1, 2),
        th.zeros(3, 1, 1),
        th.zeros(3, 1),
        rewards,
        dones,
        th.tensor([[True], [True], [False]]),
        th.zeros(1, 2),
        0.0,
    )
    advantages, returns = learner.advantages(trajectories)
    # With V = 0: A_1 = 2 (terminal), A_0 = 1 + 0.9 * 0.5 * 2 = 1.9.
    assert advantages[0, 0].item() == pytest.approx(1.9)
    assert advantages[1, 0].item() == pytest.approx(2.0)
    th.testing.assert_close(returns, advantages)


def _perturbed_learner(tiny_kwargs, exploration="dcpu"):
    """A learner whose actor was moved far from its reference, and states to measure the KL on."""
    from sb3_dcpu import DCPU

    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, exploration=exploration, **tiny_kwargs)
    learner = model.conservative_learner
    learner.actor.load_state_dict(learner.reference.state_dict())
    generator = th.Generator().manual_seed(0)
    with th.no_grad():
        for param in learner.actor.parameters():
            param.add_(0.5 * th.randn(param.shape, generator=generator))
    obs = th.randn(256, 3, generator=generator)
    return learner, obs


@th.no_grad()
def _kl(learner, obs):
    mean, log_std, _ = learner.actor.get_action_dist_params(obs)
    ref_mean, ref_log_std, _ = learner.reference.get_action_dist_params(obs)
    return float(diag_gaussian_kl(mean, log_std, ref_mean, ref_log_std).mean())


def _without_surrogate(learner):
    learner.surrogate = lambda obs, noise: None  # the bisection alone, no acceptance rule
    return learner


@pytest.mark.parametrize("bisections", [5, 20])
def test_line_search_hands_on_a_policy_on_the_trust_region_boundary(tiny_kwargs, bisections):
    learner, obs = _perturbed_learner(tiny_kwargs)
    _without_surrogate(learner)
    start = [p.detach().clone() for p in learner.reference.parameters()]
    moved = [p.detach().clone() for p in learner.actor.parameters()]
    eta = learner.trust_region.current_eta()
    assert _kl(learner, obs) > eta
    step = learner.enforce_trust_region(obs, bisections=bisections)
    assert step.active and 0.0 < step.fraction < 1.0
    assert step.kl == pytest.approx(_kl(learner, obs)) and step.kl <= eta
    # It binds: a fraction 2**-bisections longer leaves the trust region.
    assert step.kl >= 0.5 * eta
    # The policy handed on lies on the segment from the reference to where the updates went.
    for param, origin, end in zip(learner.actor.parameters(), start, moved, strict=True):
        th.testing.assert_close(param, origin + step.fraction * (end - origin))
    with th.no_grad():
        for param, origin, end in zip(learner.actor.parameters(), start, moved, strict=True):
            param.copy_(origin + (step.fraction + 2.0**-bisections) * (end - origin))
    assert _kl(learner, obs) > eta


def test_line_search_drops_a_step_it_cannot_fit(tiny_kwargs):
    learner, obs = _perturbed_learner(tiny_kwargs)
    _without_surrogate(learner)
    step = learner.enforce_trust_region(obs, bisections=0)
    assert step.fraction == 0.0 and step.kl == pytest.approx(0.0, abs=1e-6)
    for param, ref in zip(learner.actor.parameters(), learner.reference.parameters(), strict=True):
        th.testing.assert_close(param, ref)


def _distance_to_reference(learner):
    return sum(
        float(((p - r).detach() ** 2).sum())
        for p, r in zip(learner.actor.parameters(), learner.reference.parameters(), strict=True)
    )


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_line_search_accepts_only_a_step_that_improves_the_surrogate(tiny_kwargs, sign):
    learner, obs = _perturbed_learner(tiny_kwargs)
    # A surrogate that rises (sign 1) or falls (sign -1) with the distance from the reference.
    learner.surrogate = lambda obs, noise: th.tensor(sign * _distance_to_reference(learner))
    step = learner.enforce_trust_region(obs, bisections=10)
    assert step.kl <= learner.trust_region.current_eta()
    if sign > 0:
        assert step.fraction > 0.0 and step.improvement > 0.0 and step.kl >= 0.5 * learner.trust_region.current_eta()
    else:  # no fraction of this step improves: the reference is handed on
        assert step.fraction == 0.0 and step.improvement == 0.0 and _distance_to_reference(learner) == 0.0


def _learner_with_its_boundary(tiny_kwargs):
    """A perturbed learner, the step the bisection alone hands on and its squared distance, the actor back at its updates."""
    learner, obs = _perturbed_learner(tiny_kwargs)
    moved = [p.detach().clone() for p in learner.actor.parameters()]
    boundary = _without_surrogate(learner).enforce_trust_region(obs, bisections=10)
    boundary_distance = _distance_to_reference(learner)
    with th.no_grad():
        for param, end in zip(learner.actor.parameters(), moved, strict=True):
            param.copy_(end)
    return learner, obs, boundary, boundary_distance


def test_acceptance_rule_hands_on_the_largest_step_that_passes_it(tiny_kwargs):
    """A surrogate that improves only up to 0.75 of the boundary's squared distance: the bisection finds that point."""
    learner, obs, boundary, boundary_distance = _learner_with_its_boundary(tiny_kwargs)

    def surrogate(obs, noise):
        distance = _distance_to_reference(learner)
        return th.tensor(distance * (0.75 * boundary_distance - distance))

    learner.surrogate = surrogate
    step = learner.enforce_trust_region(obs, bisections=10)
    assert step.acceptance_steps == 10 and step.improvement > 0.0
    # The squared distance grows as the square of the fraction: the surrogate rises up to sqrt(0.75) of the boundary's.
    assert 0.75**0.5 * boundary.fraction - boundary.fraction / 2**10 <= step.fraction < 0.75**0.5 * boundary.fraction
    # The KL grows about as the square of the step too: about 0.75 eta, in band.
    assert 0.5 * learner.trust_region.current_eta() <= step.kl < boundary.kl


@pytest.mark.parametrize("shortfall_in_se", [0.5, 2.0])
def test_acceptance_rule_tolerates_a_shortfall_within_its_standard_errors(tiny_kwargs, shortfall_in_se):
    """Per-state differences of mean -shortfall_in_se * ACCEPTANCE_Z standard errors at the boundary, a rise closer in."""
    from sb3_dcpu.inner.base import ACCEPTANCE_Z

    learner, obs, boundary, boundary_distance = _learner_with_its_boundary(tiny_kwargs)
    n = obs.shape[0]
    spread = th.linspace(-1.0, 1.0, n)
    spread = spread / spread.std()  # per-state noise of standard deviation 1: a standard error of n ** -0.5
    shortfall = shortfall_in_se * ACCEPTANCE_Z / n**0.5

    def surrogate(obs, noise):
        distance = _distance_to_reference(learner)
        if distance == 0.0:
            return th.zeros(n)
        if distance > 0.9 * boundary_distance:  # about the boundary: worse in the mean by the shortfall
            return spread - shortfall
        return th.full((n,), 1.0)

    learner.surrogate = surrogate
    step = learner.enforce_trust_region(obs, bisections=10)
    assert step.kl <= learner.trust_region.current_eta()
    if shortfall_in_se < 1.0:  # within the noise: the boundary step is kept
        assert step.acceptance_steps == 0 and step.fraction == pytest.approx(boundary.fraction)
        assert step.improvement == pytest.approx(-shortfall, abs=1e-5)
        assert step.improvement_se == pytest.approx(n**-0.5, rel=1e-3)
    else:  # beyond it: cut back to the edge of the region where the surrogate rises
        assert step.acceptance_steps == 10
        assert 0.9**0.5 * boundary.fraction - boundary.fraction / 2**10 <= step.fraction <= 0.9**0.5 * boundary.fraction
        assert step.improvement == pytest.approx(1.0) and step.improvement_se == pytest.approx(0.0, abs=1e-6)


def test_paired_difference_clusters_the_states_of_one_rollout():
    """k rollouts of m identical states carry the information of k states, not k * m."""
    from sb3_dcpu.inner.base import paired_difference

    k, m = 50, 10
    per_rollout = th.randn(k, generator=th.Generator().manual_seed(0))
    values, clusters = per_rollout.repeat_interleave(m), th.arange(k).repeat_interleave(m)
    mean, naive = paired_difference(values, th.zeros(k * m))
    clustered_mean, clustered = paired_difference(values, th.zeros(k * m), clusters)
    assert mean == pytest.approx(float(per_rollout.mean()), abs=1e-6) and clustered_mean == pytest.approx(mean)
    assert clustered == pytest.approx(float(per_rollout.std()) / k**0.5, rel=1e-5)  # the error of k independent draws
    assert naive < 0.4 * clustered  # about m ** -0.5 of it
    assert paired_difference(values, th.zeros(k * m), th.zeros(k * m, dtype=th.long))[1] == 0.0  # one rollout: no spread


def test_sac_surrogate_compares_policies_on_the_same_draws(tiny_kwargs):
    learner, obs = _perturbed_learner(tiny_kwargs)
    noise = th.randn(obs.shape[0], 1)
    with th.no_grad():
        first, second = learner.surrogate(obs, noise), learner.surrogate(obs, noise)
        other = learner.surrogate(obs, th.randn(obs.shape[0], 1))
    assert first.shape == (obs.shape[0],)  # one value per state: the acceptance rule's paired test needs them
    assert th.equal(first, second) and not th.equal(first, other)


def test_bptt_surrogate_is_its_objective_on_common_random_numbers(tiny_kwargs, tiny_inner_kwargs):
    from sb3_dcpu import DCPU

    bptt = dict(inner_optimizer="bptt", inner_kwargs=tiny_inner_kwargs["bptt"])
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **bptt, **tiny_kwargs)
    model.learn(100)
    learner = model.conservative_learner
    obs = th.as_tensor(model.replay_buffer.observations[:16, 0])
    seed = learner.surrogate_draws(th.zeros(16, 1))
    state = th.get_rng_state()
    with th.no_grad():
        first, second, other = (learner.surrogate(obs, draws) for draws in (seed, seed, seed + 1))
    assert th.equal(th.get_rng_state(), state)  # the run's own random numbers are left as they were
    assert first.shape == (16,) and th.equal(first, second) and not th.equal(first, other)
    th.manual_seed(int(seed))
    with th.no_grad():  # the H-step soft return from each state, through the procedure's own model
        th.testing.assert_close(first, learner.objective(learner.last_model_env, obs)[0])
    # It scores the rollouts' start states (the first block of their states), at most a batch of them.
    assert learner.last_batch_size == model.batch_size
    states, ids = th.randn(10, 3), th.tensor([0, 1, 2, 3, 0, 1, 2, 0, 1, 0])
    for batch, kept in ((100, 4), (3, 3)):
        learner.last_batch_size = batch
        scored, clusters = learner.surrogate_states(states, ids)
        assert th.equal(scored, states[:kept]) and clusters is None


def test_ppo_surrogate_is_trpos_importance_weighted_advantage(tiny_kwargs, monkeypatch):
    from sb3_dcpu import DCPU

    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, inner_optimizer="ppo", **tiny_kwargs)
    learner = model.conservative_learner
    searched = []

    def spy(obs, *args, original=learner.enforce_trust_region):
        searched.append(obs)
        return original(obs, *args)

    monkeypatch.setattr(learner, "enforce_trust_region", spy)
    model.learn(100)
    obs = searched[-1]
    gaussian_actions, advantages = learner.surrogate_batch
    assert len(gaussian_actions) == len(advantages) == len(obs)

    def log_prob(policy):
        mean, log_std, _ = policy.get_action_dist_params(obs)
        return th.distributions.Normal(mean, log_std.exp()).log_prob(gaussian_actions).sum(dim=-1)

    with th.no_grad():
        ratio = th.exp(log_prob(learner.actor) - log_prob(learner.reference))
        assert not th.allclose(ratio, th.ones_like(ratio))  # the policy handed on is not the reference
        th.testing.assert_close(learner.surrogate(obs, None), ratio * advantages)
        learner.actor.load_state_dict(learner.reference.state_dict())
        th.testing.assert_close(learner.surrogate(obs, None), advantages)  # the reference scores the advantage itself


def test_line_search_leaves_an_unconstrained_update_alone(tiny_kwargs):
    learner, obs = _perturbed_learner(tiny_kwargs, exploration="greedy")  # eta2 is None
    before = _kl(learner, obs)
    step = learner.enforce_trust_region(obs, bisections=10)
    assert step.fraction == 1.0 and not step.active and step.kl == pytest.approx(before)


def test_each_trust_region_is_enforced_on_the_states_of_its_own_procedures_rollouts(tiny_kwargs, monkeypatch):
    from sb3_dcpu import DCPU
    from sb3_dcpu.inner import base

    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **tiny_kwargs)
    rolled, enforced = [], []
    branched_rollouts = base.branched_rollouts

    def spy_rollouts(model_env, *args, **kwargs):
        rollouts = branched_rollouts(model_env, *args, **kwargs)
        rolled.append((model_env.mode, rollouts.states))
        return rollouts

    monkeypatch.setattr(base, "branched_rollouts", spy_rollouts)
    for learner in (model.local_learner, model.conservative_learner):

        def spy(obs, *args, original=learner.enforce_trust_region, name=learner.name):
            enforced.append((name, obs))
            return original(obs, *args)

        monkeypatch.setattr(learner, "enforce_trust_region", spy)
    model.learn(125)
    # Eq. 8's KL on the states pi_{t-1} visits under the mean model, eq. 9's on q_t's under the ensemble.
    assert [name for name, _ in enforced] == ["local", "conservative"] * 3
    assert [mode for mode, _ in rolled] == ["mean", "ensemble"] * 3
    assert all(th.equal(obs, states) for (_, obs), (_, states) in zip(enforced, rolled, strict=True))


@pytest.mark.parametrize("inner_optimizer", ["sac", "bptt"])
def test_handed_on_policies_stay_inside_and_bind_on_a_fixed_seed_run(tiny_kwargs, tiny_inner_kwargs, inner_optimizer):
    from benchmarks.trust_region import record_handed_on
    from sb3_dcpu import DCPU

    kwargs = {**tiny_kwargs, "gradient_steps": 20, "inner_kwargs": tiny_inner_kwargs[inner_optimizer]}
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, inner_optimizer=inner_optimizer, eta1=0.001, eta2=0.001, **kwargs)
    records = record_handed_on(model)
    model.learn(400)
    for name in ("local", "conservative"):
        rows = records[name]
        assert len(rows) == 14 and all(row["eta"] == 0.001 for row in rows)
        assert all(row["kl"] <= 0.001 * (1 + 1e-6) for row in rows)
        active = [row for row in rows if row["active"]]
        assert len(active) >= 3  # the run exercises the bound
        # The bisection ends on the boundary, unless the acceptance rule then cut a step that
        # lowered the surrogate (the benchmark counts how often that happens).
        assert all(row["kl"] >= 0.9 * 0.001 for row in active if row["acceptance_steps"] == 0)
        assert sum(row["acceptance_steps"] == 0 for row in active) >= 3
