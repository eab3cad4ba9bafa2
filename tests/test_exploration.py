"""The defining properties of the model-based updates: Algorithm 2's ensemble expectation per
trajectory, PSRL's Thompson sampling, HUCRL's optimism, the confidence-set width of eq. 5."""

import itertools

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution

from sb3_dcpu import DCPU
from sb3_dcpu.distributions import squashed_log_prob
from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.rollouts import ModelBuffer, ModelStepper, branched_rollouts


def _distinct_members(obs_dim: int = 3, action_dim: int = 1) -> DynamicsEnsemble:
    th.manual_seed(0)
    model = DynamicsEnsemble(obs_dim, action_dim, ensemble_size=4, hidden_sizes=(16,))
    model.fitted.fill_(True)
    return model


def _members_of_transitions(model, buffer, n):
    """For each stored transition, the member whose prediction it is (rows ordered by step, then trajectory)."""
    obs, actions, next_obs = buffer.observations[: buffer.size], buffer.actions[: buffer.size], buffer.next_observations
    predictions = th.stack([model.step(obs, actions, "member", e).next_obs for e in range(model.ensemble_size)])
    distance = (predictions - next_obs[: buffer.size]).abs().amax(dim=-1)  # [E, rows]
    assert bool((distance.min(dim=0).values < 1e-5).all()), "every transition is one member's prediction"
    return distance.argmin(dim=0).reshape(-1, n)  # [steps, trajectories]


@th.no_grad()
@pytest.mark.parametrize("per_trajectory", [True, False])
def test_ensemble_rollouts_keep_one_member_per_trajectory(per_trajectory):
    model = _distinct_members()
    n, length = 64, 4
    stepper = ModelStepper(model, mode="ensemble")
    if not per_trajectory:  # the mixture MDP: a member drawn for each step
        stepper.draw_members = lambda count: None
    buffer = ModelBuffer(n * length, 3, 1, th.device("cpu"))
    rollouts = branched_rollouts(stepper, lambda obs: th.zeros(obs.shape[0], 1), th.randn(n, 3), length, buffer)
    assert rollouts.states.shape == (n * length, 3)
    members = _members_of_transitions(model, buffer, n)
    constant = bool((members == members[0]).all())
    assert constant == per_trajectory
    assert len(th.unique(members[0])) > 1  # not one model for every trajectory


@th.no_grad()
def test_confidence_width_is_the_largest_distance_between_two_elites():
    model = _distinct_members()
    model.calibration_scale.fill_(1.5)
    obs, actions = th.randn(10, 3), th.randn(10, 1)
    mean, _ = model(model.normalize_inputs(obs, actions))
    brute = [
        max(float(th.linalg.vector_norm(1.5 * (mean[a, i] - mean[b, i]))) for a, b in itertools.combinations(range(4), 2))
        for i in range(10)
    ]
    assert float(model.step(obs, actions, "mean").disagreement) == pytest.approx(np.mean(brute), rel=1e-5)


@th.no_grad()
def test_calibration_scales_a_members_deviation_in_step_members_as_in_step():
    model = _distinct_members()
    obs, actions = th.randn(6, 3), th.randn(6, 1)
    plain, _ = model.step_members(obs.expand(4, -1, -1), actions)
    model.calibration_scale.fill_(2.0)
    scaled, _ = model.step_members(obs.expand(4, -1, -1), actions)
    center = plain.mean(dim=0)
    th.testing.assert_close(scaled - center, 2.0 * (plain - center), atol=1e-5, rtol=1e-4)
    th.testing.assert_close(scaled[1], model.step(obs, actions, "member", 1).next_obs, atol=1e-5, rtol=1e-4)


def test_psrl_draws_one_member_per_episode_and_learns_from_its_data_alone(tiny_kwargs):
    tiny_kwargs["model_kwargs"]["ensemble_size"] = 5
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, exploration="psrl", **tiny_kwargs)
    draws = []
    original = model._psrl_draw

    def spy():
        member = original()
        draws.append((model.num_timesteps, member, model.conservative_buffer.size))
        return member

    model._psrl_draw = spy
    original_improve = model._improve
    sizes = []

    def improve(*args, **kwargs):
        omega = original_improve(*args, **kwargs)
        sizes.append(model.conservative_buffer.size)
        return omega

    model._improve = improve
    model.learn(1000)  # Pendulum's episodes are 200 steps long
    episodes = {}
    for (steps, member, _), size in zip(draws, sizes, strict=True):
        # The iteration after an episode's last step (a multiple of 200) acts in the next one.
        episodes.setdefault(steps // 200, []).append((member, size))
    assert sorted(episodes) == [0, 1, 2, 3, 4, 5]
    for iterations in episodes.values():
        assert len({member for member, _ in iterations}) == 1  # constant within the episode
        # The buffer was emptied at the draw: the first iteration holds its own rollouts only.
        assert iterations[0][1] == model.rollout_batch_size
    assert len({iterations[0][0] for iterations in episodes.values()}) > 1  # and drawn anew per episode


def test_ofu_entropy_covers_the_real_action_only(tiny_kwargs):
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, exploration="ofu", **tiny_kwargs)
    assert model.policy.hallucination_dim == 3
    assert model.target_entropy == -1.0
    assert model.conservative_learner.entropy_dims == 1
    th.manual_seed(0)
    mean, log_std = th.randn(8, 4), 0.3 * th.randn(8, 4)
    gaussian = mean + log_std.exp() * th.randn(8, 4)
    sb3 = SquashedDiagGaussianDistribution(1).proba_distribution(mean[:, :1], log_std[:, :1])
    first = gaussian[:, :1]
    th.testing.assert_close(squashed_log_prob(mean, log_std, gaussian, 1), sb3.log_prob(th.tanh(first), first))
    full = SquashedDiagGaussianDistribution(4).proba_distribution(mean, log_std)
    th.testing.assert_close(squashed_log_prob(mean, log_std, gaussian), full.log_prob(th.tanh(gaussian), gaussian))


def test_procedures_hand_on_weights_and_adam_moments(tiny_kwargs):
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **tiny_kwargs)
    model.learn(100)
    policy = model.policy
    policy.hand_on(policy.actor, policy.actor_q)
    source, target = policy.actor.optimizer.state_dict()["state"], policy.actor_q.optimizer.state_dict()["state"]
    assert source and source.keys() == target.keys()
    for key in source:
        th.testing.assert_close(source[key]["exp_avg"], target[key]["exp_avg"])
    for a, b in zip(policy.actor.parameters(), policy.actor_q.parameters(), strict=True):
        th.testing.assert_close(a, b)


@th.no_grad()
def test_ofu_sigma_is_the_elites_spread_or_the_total_std():
    th.manual_seed(0)
    model = DynamicsEnsemble(3, 1, ensemble_size=4, hidden_sizes=(16,), model_type="probabilistic")
    model.fitted.fill_(True)
    obs, actions, u = th.randn(6, 3), th.randn(6, 1), th.ones(6, 3)
    center = model.step(obs, actions, "mean").next_obs
    mean, logvar = model(model.normalize_inputs(obs, actions))
    spread = mean.std(dim=0, unbiased=False)[:, :3] * model.target_std[:3]  # HUCRL's epistemic sigma
    total = (mean.var(dim=0, unbiased=False) + logvar.exp().mean(dim=0)).sqrt()[:, :3] * model.target_std[:3]
    epistemic = model.step(obs, actions, "optimistic", hallucination=u, beta=2.0).next_obs
    both = model.step(obs, actions, "optimistic", hallucination=u, beta=2.0, epistemic=False).next_obs
    th.testing.assert_close(epistemic - center, 2.0 * spread, atol=1e-5, rtol=1e-4)
    th.testing.assert_close(both - center, 2.0 * total, atol=1e-5, rtol=1e-4)
