"""The defining properties of the model-based updates: PSRL's Thompson sampling, HUCRL's
optimism, the confidence-set width of eq. 5 (Algorithm 2's one member per trajectory is in
test_model_env.py)."""

import itertools

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution

from sb3_dcpu import DCPU
from sb3_dcpu.distributions import squashed_log_prob
from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.model_env import ModelEnv


def _distinct_members(obs_dim: int = 3, action_dim: int = 1) -> DynamicsEnsemble:
    th.manual_seed(0)
    model = DynamicsEnsemble(obs_dim, action_dim, ensemble_size=4, hidden_sizes=(16,))
    model.fitted.fill_(True)
    return model


@th.no_grad()
def test_confidence_width_is_the_largest_distance_between_two_elites_next_states():
    model = _distinct_members()
    assert model.out_dim == 4  # the next state's 3 dimensions and the learned reward, which eq. 5 leaves out
    model.calibration_scale.fill_(1.5)
    obs, actions = th.randn(10, 3), th.randn(10, 1)
    mean, _ = model(model.normalize_inputs(obs, actions))
    state = 1.5 * mean[..., :3]
    brute = [
        max(float(th.linalg.vector_norm(state[a, i] - state[b, i])) for a, b in itertools.combinations(range(4), 2))
        for i in range(10)
    ]
    assert float(ModelEnv(model).step(obs, actions).disagreement) == pytest.approx(np.mean(brute), rel=1e-5)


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


def test_ofu_entropy_of_the_ppo_back_end_covers_the_real_action_only(tiny_kwargs):
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, exploration="ofu", inner_optimizer="ppo", **tiny_kwargs)
    learner = model.conservative_learner
    assert learner.entropy_dims == 1
    th.manual_seed(0)
    mean, log_std = th.randn(8, 4), 0.3 * th.randn(8, 4)
    gaussian = mean + log_std.exp() * th.randn(8, 4)
    real = th.distributions.Normal(mean[:, 0], log_std[:, 0].exp()).log_prob(gaussian[:, 0])
    th.testing.assert_close(learner.entropy_log_prob(mean, log_std, gaussian), real)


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


@pytest.mark.parametrize(
    "kwargs, modes",
    [
        (dict(), [("local", "mean"), ("conservative", "ensemble")]),  # eq. 8 then eq. 9 (Algorithm 2)
        (dict(local_update=False), [("conservative", "ensemble")]),
        (dict(conservative_update=False), [("local", "mean")]),
        (dict(exploration="greedy"), [("greedy", "mixture")]),  # MBPO: a member per transition and step
        (dict(exploration="psrl"), [("psrl", "member")]),  # Thompson sampling: one member's MDP
        (dict(exploration="ofu"), [("ofu", "optimistic")]),  # HUCRL: the next state chosen in the confidence set
    ],
)
def test_each_system_rolls_out_in_its_own_model(tiny_kwargs, kwargs, modes):
    """Each system's procedures step the model as its definition says (the modes themselves: test_model_env.py)."""
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **kwargs, **tiny_kwargs)
    model.learn(100)
    stepped = []
    improve = model._improve

    def spy(learner, mode, *args, **kwargs):
        stepped.append((learner.name, mode))
        return improve(learner, mode, *args, **kwargs)

    model._improve = spy
    model.learn(tiny_kwargs["train_freq"], reset_num_timesteps=False)
    assert stepped == modes


def _evaluation_state(learner) -> tuple[list[th.Tensor], list[th.Tensor]]:
    """A learner's critic, target and alpha, and its critic's Adam moments (none before its first update)."""
    tensors = [*learner.critic.parameters(), *learner.critic_target.parameters(), learner.log_ent_coef]
    moments = learner.critic.optimizer.state_dict()["state"]
    return [t.detach().clone() for t in tensors], [moments[k]["exp_avg"].clone() for k in sorted(moments)]


@pytest.mark.parametrize("hand_on_critics", [True, False])
@pytest.mark.parametrize("local_update", [True, False])
def test_each_procedure_starts_from_the_previous_procedures_critic(tiny_kwargs, hand_on_critics, local_update):
    """q_t's critic starts from pi_{t-1}'s and pi_t's from q_t's (weights, target, Adam moments, alpha), when both run."""
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, hand_on_critics=hand_on_critics, local_update=local_update, **tiny_kwargs)
    model.learn(100)
    starts = []
    improve = model._improve

    def spy(learner, *args, **kwargs):
        other = model.conservative_learner if learner is model.local_learner else model.local_learner
        starts.append((learner.name, _evaluation_state(learner), _evaluation_state(other)))
        return improve(learner, *args, **kwargs)

    model._improve = spy
    model.learn(50, reset_num_timesteps=False)
    expected = ["local", "conservative"] * 2 if local_update else ["conservative"] * 2
    assert [name for name, _, _ in starts] == expected
    handed_on = hand_on_critics and local_update
    for _, (own, own_moments), (other, other_moments) in starts:
        same = [th.equal(a, b) for a, b in zip(own, other, strict=True)]
        if handed_on:
            assert all(same) and own_moments and len(own_moments) == len(other_moments)
            assert all(th.equal(a, b) for a, b in zip(own_moments, other_moments, strict=True))
        else:
            assert not any(same)
    if handed_on:  # copies, not shared tensors: the next updates move one critic only
        local, conservative = model.local_learner, model.conservative_learner
        pairs = zip(local.critic.parameters(), conservative.critic.parameters(), strict=True)
        assert not any(a.data_ptr() == b.data_ptr() for a, b in pairs)
        assert not th.equal(next(local.critic.parameters()), next(conservative.critic.parameters()))


@pytest.mark.parametrize("inner_optimizer", ["ppo", "bptt"])
def test_each_procedure_starts_from_the_previous_procedures_value_network(tiny_kwargs, tiny_inner_kwargs, inner_optimizer):
    """With the ppo and bptt back ends the value network is what is handed on."""
    model = DCPU(
        "MlpPolicy", "Pendulum-v1", seed=0, inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer],
        **tiny_kwargs,
    )  # fmt: skip
    model.learn(100)
    starts = []
    improve = model._improve

    def spy(learner, *args, **kwargs):
        other = model.conservative_learner if learner is model.local_learner else model.local_learner
        own, theirs = (list(map(th.clone, one.value_net.parameters())) for one in (learner, other))
        starts.append(all(th.equal(a, b) for a, b in zip(own, theirs, strict=True)))
        return improve(learner, *args, **kwargs)

    model._improve = spy
    model.learn(50, reset_num_timesteps=False)
    assert starts == [True] * 4
    local, conservative = model.local_learner.value_net, model.conservative_learner.value_net
    assert not th.equal(next(local.parameters()), next(conservative.parameters()))


@th.no_grad()
def test_ofu_sigma_is_the_elites_spread_not_their_aleatoric_std():
    th.manual_seed(0)
    model = DynamicsEnsemble(3, 1, ensemble_size=4, hidden_sizes=(16,), model_type="probabilistic")
    model.fitted.fill_(True)
    obs, actions, u = th.randn(6, 3), th.randn(6, 1), th.ones(6, 3)
    center = ModelEnv(model).step(obs, actions).next_obs
    mean, logvar = model(model.normalize_inputs(obs, actions))
    spread = mean.std(dim=0, unbiased=False)[:, :3] * model.target_std[:3]  # HUCRL's epistemic sigma
    optimistic = dict(mode="optimistic", hallucination_dim=3, beta=2.0)
    epistemic = ModelEnv(model, **optimistic).step(obs, th.cat([actions, u], dim=1)).next_obs
    th.testing.assert_close(epistemic - center, 2.0 * spread, atol=1e-5, rtol=1e-4)
    # Probabilistic members: the aleatoric variance is large enough here to tell the two apart.
    total = (mean.var(dim=0, unbiased=False) + logvar.exp().mean(dim=0)).sqrt()[:, :3] * model.target_std[:3]
    assert not th.allclose(epistemic - center, 2.0 * total, atol=1e-3)
