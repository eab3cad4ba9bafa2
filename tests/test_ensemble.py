"""The dynamics ensemble as a model: its batched members, normalizers, predictive distribution and calibration."""

import pytest
import torch as th

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.trainer import ModelTrainer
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


def test_unknown_model_type_is_rejected():
    with pytest.raises(ValueError, match="model_type='gp'"):
        DynamicsEnsemble(2, 1, model_type="gp")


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
def test_recalibrated_intervals_cover_the_stated_fraction(transitions, confidence):
    th.manual_seed(0)
    model_type = "deterministic" if confidence == "over" else "probabilistic"
    model = DynamicsEnsemble(2, 1, ensemble_size=5, hidden_sizes=(64, 64), model_type=model_type)
    ModelTrainer(model, max_epochs=40, patience=10).fit(*transitions(3000, noise=0.3, seed=0))
    if confidence == "under":
        # Inflate every predicted variance on purpose: log-variance at least log(9) above the fit.
        with th.no_grad():
            model.min_logvar.fill_(1.5)
            model.max_logvar.fill_(3.0)
    calibration_data, test_data = transitions(2000, noise=0.3, seed=1), transitions(2000, noise=0.3, seed=2)
    before = _coverage(model, test_data)
    # Deterministic members agree far more than the noise warrants: over-confident intervals.
    assert before < 0.7 if confidence == "over" else before > 0.99
    error_before, error_after = model.calibrate(*_holdout_tensors(model, calibration_data))
    assert error_after < error_before
    assert 0.85 <= _coverage(model, test_data) <= 0.95


@pytest.mark.parametrize("learn_reward", [True, False])
def test_the_reward_head_is_there_when_the_reward_is_learned(learn_reward):
    model = DynamicsEnsemble(2, 1, ensemble_size=2, hidden_sizes=(16,), learn_reward=learn_reward)
    obs = th.randn(3, 2)
    targets = model.targets(obs, obs + 1, th.arange(3.0))
    assert targets.shape == (3, 3 if learn_reward else 2)
    with th.no_grad():
        mean, _ = model(model.normalize_inputs(obs, th.zeros(3, 1)))
        next_obs, rewards = model.decode(obs, mean[0])
    assert mean.shape == (2, 3, targets.shape[1]) and next_obs.shape == (3, 2)
    assert (rewards is None) != learn_reward
    # decode inverts the target normalization.
    model.target_mean.fill_(0.5)
    model.target_std.fill_(2.0)
    next_obs, rewards = model.decode(obs, model.normalize_targets(targets))
    th.testing.assert_close(next_obs, obs + 1)
    if learn_reward:
        th.testing.assert_close(rewards, th.arange(3.0))
