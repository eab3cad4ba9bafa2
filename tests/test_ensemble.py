import numpy as np
import pytest
import torch as th

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.ensemble_layers import EnsembleMLP


def test_batched_ensemble_equals_per_member_loop():
    th.manual_seed(0)
    net = EnsembleMLP(4, 5, 3, [16, 16])
    x = th.randn(4, 10, 5)
    batched = net(x)
    for e in range(4):
        h = x[e]
        for layer in net.net:
            h = h @ layer.weight[e] + layer.bias[e] if hasattr(layer, "weight") else layer(h)
        th.testing.assert_close(batched[e], h)
    # A 2-D input is fed to every member.
    th.testing.assert_close(net(x[0]), th.stack([net(x[0].expand(4, -1, -1))[e] for e in range(4)]))


def _smooth_data(n: int, noise: float = 0.0, seed: int = 0):
    gen = th.Generator().manual_seed(seed)
    obs = th.rand(n, 2, generator=gen) * 4 - 2
    actions = th.rand(n, 1, generator=gen) * 2 - 1
    delta = th.stack([th.sin(obs[:, 0]) + 0.5 * actions[:, 0], 0.3 * obs[:, 1] * obs[:, 0]], dim=1)
    next_obs = obs + delta + noise * th.randn(n, 2, generator=gen)
    rewards = -(obs**2).sum(dim=1) - 0.1 * actions[:, 0] ** 2
    return obs, actions, next_obs, rewards


@pytest.mark.parametrize("model_type", ["deterministic", "probabilistic"])
@pytest.mark.parametrize("bootstrap", [True, False])
def test_ensemble_fits_a_known_smooth_function(model_type, bootstrap):
    th.manual_seed(0)
    model = DynamicsEnsemble(2, 1, ensemble_size=3, hidden_sizes=(64, 64), model_type=model_type)
    data = _smooth_data(2000)
    stats = model.fit(*data, max_epochs=60, patience=60, bootstrap=bootstrap)
    assert bool(model.fitted)
    obs, actions, next_obs, rewards = _smooth_data(500, seed=1)
    with th.no_grad():
        step = model.step(obs, actions, mode="mean")
    # Errors are small relative to the spread of the targets (std of delta ~ 0.7, of reward ~ 1.9).
    assert (step.next_obs - next_obs).abs().mean() < 0.1
    assert (step.reward - rewards).abs().mean() < 0.2
    assert stats["holdout_loss"] < 0.05
    # Normalizers were fitted on the data.
    assert model.input_std[0] == pytest.approx(4 / np.sqrt(12), rel=0.1)


def test_holdout_early_stopping_stops():
    th.manual_seed(0)
    model = DynamicsEnsemble(2, 1, ensemble_size=2, hidden_sizes=(32,))
    # Pure noise targets: the holdout loss cannot keep improving, so training stops early.
    obs = th.randn(400, 2)
    stats = model.fit(obs, th.randn(400, 1), obs + th.randn(400, 2), th.randn(400), max_epochs=200, patience=3)
    assert stats["stopped_early"]
    assert stats["epochs"] < 200


def test_elites_are_the_best_members_and_used_for_prediction():
    th.manual_seed(0)
    model = DynamicsEnsemble(2, 1, ensemble_size=4, num_elites=2, hidden_sizes=(32,))
    model.fit(*_smooth_data(500), max_epochs=5)
    assert model.elite_indices.shape == (2,)
    assert len(set(model.elite_indices.tolist())) == 2
    obs, actions, _, _ = _smooth_data(64, seed=2)
    with th.no_grad():
        for mode in ("mean", "ensemble"):
            step = model.step(obs, actions, mode=mode)
            assert step.next_obs.shape == (64, 2) and step.reward.shape == (64,)
        member = model.step(obs, actions, mode="member", member=3)
        assert member.next_obs.shape == (64, 2)
    with pytest.raises(ValueError, match="member=7"):
        model.step(obs, actions, mode="member", member=7)
    with pytest.raises(ValueError, match="mode='best'"):
        model.step(obs, actions, mode="best")


def test_predicted_states_are_clipped_to_the_real_range():
    th.manual_seed(0)
    model = DynamicsEnsemble(2, 1, ensemble_size=2, hidden_sizes=(16,))
    obs, actions, next_obs, rewards = _smooth_data(200)
    model.fit(obs, actions, next_obs, rewards, max_epochs=1)
    with th.no_grad():
        step = model.step(obs * 100, actions, mode="mean")
    assert (step.next_obs >= model.obs_low).all() and (step.next_obs <= model.obs_high).all()


def test_no_reward_head_with_known_reward():
    model = DynamicsEnsemble(2, 1, ensemble_size=2, hidden_sizes=(16,), learn_reward=False)
    model.fit(*_smooth_data(100), max_epochs=1)
    with th.no_grad():
        assert model.step(th.zeros(3, 2), th.zeros(3, 1)).reward is None


def test_unknown_model_type_is_rejected():
    with pytest.raises(ValueError, match="model_type='gp'"):
        DynamicsEnsemble(2, 1, model_type="gp")


def _noisy_data(n: int, seed: int, noise: float = 0.3):
    return _smooth_data(n, noise=noise, seed=seed)


def _coverage(model: DynamicsEnsemble, data, level_z: float = 1.6449) -> float:
    """Fraction of held-out normalized targets inside the central 90% predictive interval."""
    obs, actions, next_obs, rewards = data
    targets = th.cat([next_obs - obs, rewards.reshape(-1, 1)], dim=1)
    targets = (targets - model.target_mean) / model.target_std
    with th.no_grad():
        center, std = model.predictive(model.normalize_inputs(obs, actions))
    # The two state dimensions carry the known noise; the reward is noise-free.
    inside = ((targets - center).abs() <= level_z * std)[:, :2]
    return float(inside.float().mean())


def _holdout_tensors(model: DynamicsEnsemble, data):
    obs, actions, next_obs, rewards = data
    targets = th.cat([next_obs - obs, rewards.reshape(-1, 1)], dim=1)
    return model.normalize_inputs(obs, actions), (targets - model.target_mean) / model.target_std


@pytest.mark.parametrize("confidence", ["over", "under"])
def test_recalibrated_intervals_cover_the_stated_fraction(confidence):
    th.manual_seed(0)
    model_type = "deterministic" if confidence == "over" else "probabilistic"
    model = DynamicsEnsemble(2, 1, ensemble_size=5, hidden_sizes=(64, 64), model_type=model_type)
    model.fit(*_noisy_data(3000, seed=0), max_epochs=40, patience=10)
    if confidence == "under":
        # Inflate every predicted variance on purpose: log-variance at least log(9) above the fit.
        with th.no_grad():
            model.min_logvar.fill_(1.5)
            model.max_logvar.fill_(3.0)
    calibration_data, test_data = _noisy_data(2000, seed=1), _noisy_data(2000, seed=2)
    before = _coverage(model, test_data)
    # Deterministic members agree far more than the noise warrants: over-confident intervals.
    assert before < 0.7 if confidence == "over" else before > 0.99
    error_before, error_after = model.calibrate(*_holdout_tensors(model, calibration_data))
    assert error_after < error_before
    assert 0.85 <= _coverage(model, test_data) <= 0.95


def test_fit_with_calibration_reports_errors():
    th.manual_seed(0)
    model = DynamicsEnsemble(2, 1, ensemble_size=3, hidden_sizes=(32,))
    stats = model.fit(*_noisy_data(500, seed=0), max_epochs=5, calibrate=True)
    assert stats["calibration_error_after"] <= stats["calibration_error_before"]
    assert not th.equal(model.calibration_scale, th.ones_like(model.calibration_scale))


def test_a_fixed_holdout_is_never_trained_on():
    data = _smooth_data(600)
    holdout = th.arange(600) % 5 == 0
    poisoned = data[2].clone()
    poisoned[holdout] += 100.0  # held-out targets that would wreck any member trained on them
    stats = []
    for next_obs in (data[2], poisoned):
        th.manual_seed(0)
        model = DynamicsEnsemble(2, 1, ensemble_size=2, hidden_sizes=(16,))
        stats.append(model.fit(data[0], data[1], next_obs, data[3], max_epochs=3, patience=10, holdout=holdout))
    assert stats[0]["n_holdout"] == 120 and stats[0]["n_train"] == 480
    # The same training batches and losses; only the holdout loss sees the poisoned targets.
    assert stats[0]["train_loss"] == stats[1]["train_loss"]
    assert stats[1]["holdout_loss"] > 100 * stats[0]["holdout_loss"]


@pytest.mark.parametrize("n", [1000, 8000])
def test_a_fit_budget_bounds_its_steps_whatever_the_data(n):
    th.manual_seed(0)
    model = DynamicsEnsemble(2, 1, ensemble_size=2, hidden_sizes=(16,))
    stats = model.fit(*_smooth_data(n), batch_size=64, max_steps=50, patience=1000)
    assert stats["steps"] == 50
    assert stats["epochs"] == (4 if n == 1000 else 1)  # 15 minibatches per epoch at n=1000, 113 at 8000


def test_dcpu_holds_out_the_same_transitions_as_data_grows(tiny_kwargs):
    from sb3_dcpu import DCPU

    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **tiny_kwargs)
    model.learn(60)
    early = model._holdout_mask()
    model.learn(200, reset_num_timesteps=False)
    later = model._holdout_mask()
    assert len(later) > len(early) and th.equal(later[: len(early)], early)
    assert 0.05 < float(later.float().mean()) < 0.2
