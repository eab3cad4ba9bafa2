"""The fit of the dynamics ensemble: what it learns, its holdout, early stopping, budget, elites and calibration."""

import copy

import numpy as np
import pytest
import torch as th

from sb3_dcpu.dynamics import trainer as trainer_module
from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.model_env import ModelEnv
from sb3_dcpu.dynamics.trainer import ModelTrainer, fit_dtype, native_bfloat16
from sb3_dcpu.ensemble_layers import EnsembleLinear


def _ensemble(**kwargs) -> DynamicsEnsemble:
    th.manual_seed(0)
    return DynamicsEnsemble(2, 1, **{"ensemble_size": 2, "hidden_sizes": (16,), **kwargs})


@pytest.mark.parametrize("dtype", [th.float32, th.bfloat16])
@pytest.mark.parametrize("model_type", ["deterministic", "probabilistic"])
@pytest.mark.parametrize("bootstrap", [True, False])
def test_a_fit_learns_a_known_smooth_function(transitions, model_type, bootstrap, dtype):
    model = _ensemble(ensemble_size=3, hidden_sizes=(64, 64), model_type=model_type)
    stats = ModelTrainer(model, max_epochs=60, patience=60, bootstrap=bootstrap, dtype=dtype).fit(*transitions(2000))
    assert bool(model.fitted)
    obs, actions, next_obs, rewards = transitions(500, seed=1)
    with th.no_grad():
        step = ModelEnv(model).step(obs, actions)
    # Errors are small relative to the spread of the targets (std of delta ~ 0.7, of reward ~ 1.9).
    assert (step.next_obs - next_obs).abs().mean() < 0.1
    assert (step.rewards - rewards).abs().mean() < 0.2
    assert stats.holdout_loss < 0.05
    # Normalizers were fitted on the data.
    assert model.input_std[0] == pytest.approx(4 / np.sqrt(12), rel=0.1)


def test_holdout_early_stopping_stops():
    model = _ensemble(hidden_sizes=(32,))
    # Pure noise targets: the holdout loss cannot keep improving, so training stops early.
    obs = th.randn(400, 2)
    stats = ModelTrainer(model, max_epochs=200, patience=3).fit(obs, th.randn(400, 1), obs + th.randn(400, 2), th.randn(400))
    assert stats.stopped_early
    assert stats.epochs < 200


def test_the_elites_are_the_members_of_lowest_holdout_error(transitions):
    model = _ensemble(ensemble_size=4, num_elites=2, hidden_sizes=(32,))
    data = transitions(500)
    holdout = th.arange(500) % 5 == 0
    ModelTrainer(model, max_epochs=5).fit(*data, holdout=holdout)
    obs, actions, next_obs, rewards = (x[holdout] for x in data)
    inputs = model.normalize_inputs(obs, actions).expand(4, -1, -1)
    errors = model.mean_squared_error(inputs, model.normalize_targets(model.targets(obs, next_obs, rewards)).expand(4, -1, -1))
    assert len(set(errors.unique().tolist())) == 4  # no ties: the two best are well defined
    assert set(model.elite_indices.tolist()) == set(th.argsort(errors)[:2].tolist())


def test_fit_with_calibration_reports_errors(transitions):
    model = _ensemble(ensemble_size=3, hidden_sizes=(32,))
    stats = ModelTrainer(model, max_epochs=5, calibrate=True).fit(*transitions(500, noise=0.3))
    assert stats.calibration_error_before is not None and stats.calibration_error_after is not None
    assert stats.calibration_error_after <= stats.calibration_error_before
    assert not th.equal(model.calibration_scale, th.ones_like(model.calibration_scale))


def test_a_fixed_holdout_is_never_trained_on(transitions):
    data = transitions(600)
    holdout = th.arange(600) % 5 == 0
    poisoned = data[2].clone()
    poisoned[holdout] += 100.0  # held-out targets that would wreck any member trained on them
    stats = []
    for next_obs in (data[2], poisoned):
        trainer = ModelTrainer(_ensemble(), max_epochs=3, patience=10)
        stats.append(trainer.fit(data[0], data[1], next_obs, data[3], holdout=holdout))
    assert stats[0].n_holdout == 120 and stats[0].n_train == 480
    # The same training batches and losses; only the holdout loss sees the poisoned targets.
    assert stats[0].train_loss == stats[1].train_loss
    assert stats[1].holdout_loss > 100 * stats[0].holdout_loss


def test_a_member_no_epoch_improves_ends_the_fit_as_it_began(transitions):
    data = transitions(600)
    holdout = th.arange(600) % 5 == 0
    trainer = ModelTrainer(_ensemble(), max_epochs=3, patience=2)
    trainer.fit(*data, holdout=holdout)
    warm = {name: param.detach().clone() for name, param in trainer.model.named_parameters()}
    poisoned = data[2].clone()
    poisoned[holdout] += 100.0  # no training on the clean rows moves this holdout's error by 1%
    stats = trainer.fit(data[0], data[1], poisoned, data[3], holdout=holdout)
    assert stats.stopped_early and stats.steps > 0
    assert all(th.equal(param, warm[name]) for name, param in trainer.model.named_parameters())


def test_held_out_transitions_past_the_cap_are_trained_on(transitions):
    data = transitions(600)
    holdout = th.arange(600) % 5 == 0  # 120 held out, capped at 50
    stats = ModelTrainer(_ensemble(), max_epochs=1, max_holdout=50).fit(*data, holdout=holdout)
    assert (stats.n_holdout, stats.n_train) == (50, 550)
    train_idx, holdout_idx = ModelTrainer(_ensemble(), max_holdout=50)._split(600, holdout, th.device("cpu"), None)
    held = th.nonzero(holdout).reshape(-1)
    assert th.equal(holdout_idx, held[:50])  # the first held rows stay the holdout, fit after fit
    assert th.equal(th.sort(th.cat([train_idx, holdout_idx])).values, th.arange(600))  # every row is used once


@pytest.mark.parametrize("n", [1000, 8000])
def test_a_fit_budget_bounds_its_steps_whatever_the_data(transitions, n):
    stats = ModelTrainer(_ensemble(), batch_size=64, max_steps=50, patience=1000).fit(*transitions(n))
    assert stats.steps == 50
    assert stats.epochs == (4 if n == 1000 else 1)  # 15 minibatches per epoch at n=1000, 113 at 8000


def test_the_indexed_holdout_keeps_each_transition_in_its_split():
    trainer = ModelTrainer(_ensemble(), holdout_ratio=0.1)
    early, later = trainer.indexed_holdout(300), trainer.indexed_holdout(5000)
    assert th.equal(later[:300], early)
    assert 0.08 < float(later.float().mean()) < 0.12
    assert not bool(ModelTrainer(_ensemble(), holdout_ratio=0.0).indexed_holdout(100).any())


def test_dcpu_fits_with_the_indexed_holdout(tiny_kwargs):
    from sb3_dcpu import DCPU

    # Synchronous, so that the spy sees every fit (in the background a copy of the trainer fits,
    # as test_background.py checks).
    tiny_kwargs["model_kwargs"].update(background=False)
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **tiny_kwargs)
    trainer, holdouts = model.model_trainer, []
    fit = trainer.fit

    def spy(*transitions, holdout):
        holdouts.append(holdout)
        return fit(*transitions, holdout=holdout)

    trainer.fit = spy
    model.learn(200)
    assert len(holdouts) >= 3
    for holdout in holdouts:
        assert th.equal(holdout, trainer.indexed_holdout(len(holdout)))
    assert [len(h) for h in holdouts] == sorted({len(h) for h in holdouts})  # one fit per size, as the data grows


def test_a_copy_of_the_trainer_fits_a_copy_of_the_ensemble(transitions):
    trainer = ModelTrainer(_ensemble(), max_epochs=2)
    trainer.fit(*transitions(300))
    before = copy.deepcopy(trainer.model.state_dict())
    other = copy.deepcopy(trainer)
    assert {id(p) for p in other.optimizer.param_groups[0]["params"]} == {id(p) for p in other.model.parameters()}
    other.fit(*transitions(300, seed=1))
    for name, value in trainer.model.state_dict().items():
        assert th.equal(value, before[name]), name
    assert not th.equal(other.model.net.net[0].weight, trainer.model.net.net[0].weight)


@pytest.mark.parametrize(
    "setting",
    [
        dict(batch_size=0),
        dict(patience=0),
        dict(max_epochs=0),
        dict(max_steps=0),
        dict(holdout_ratio=1.0),
        dict(max_holdout=0),
    ],
)
def test_bad_settings_are_rejected(setting):
    (name, value), *_ = setting.items()
    with pytest.raises(ValueError, match=f"{name}={value}"):
        ModelTrainer(_ensemble(), **setting)


def test_a_bfloat16_fit_multiplies_in_bfloat16_and_keeps_float32_weights_and_predictions(transitions):
    model = _ensemble(hidden_sizes=(32, 32))
    products: list[tuple[bool, th.dtype]] = []
    for layer in model.modules():
        if isinstance(layer, EnsembleLinear):
            layer.register_forward_hook(lambda module, args, out: products.append((th.is_grad_enabled(), out.dtype)))
    ModelTrainer(model, max_epochs=3, dtype=th.bfloat16).fit(*transitions(500))
    assert {dtype for training, dtype in products if training} == {th.bfloat16}
    assert {dtype for training, dtype in products if not training} == {th.float32}  # the holdout evaluations
    assert {param.dtype for param in model.parameters()} == {th.float32}
    obs, actions, _, _ = transitions(10, seed=1)
    with th.no_grad():
        step = ModelEnv(model).step(obs, actions)
    assert step.next_obs.dtype == step.rewards.dtype == th.float32


def test_a_bfloat16_fit_ends_as_close_to_the_data_as_a_float32_fit(transitions):
    losses = {}
    for dtype in (th.float32, th.bfloat16):
        model = _ensemble(ensemble_size=3, hidden_sizes=(64, 64))
        trainer = ModelTrainer(model, max_epochs=30, patience=30, dtype=dtype)
        losses[dtype] = trainer.fit(*transitions(2000), generator=th.Generator().manual_seed(0)).holdout_loss
    assert losses[th.bfloat16] == pytest.approx(losses[th.float32], rel=0.25)


@pytest.mark.parametrize("native", [True, False])
def test_the_fit_precision_auto_is_bfloat16_where_the_device_multiplies_it_natively(monkeypatch, native):
    monkeypatch.setattr(trainer_module, "native_bfloat16", lambda device: native)
    assert fit_dtype("auto", th.device("cpu")) == (th.bfloat16 if native else th.float32)
    assert fit_dtype("float32", th.device("cpu")) == th.float32
    assert fit_dtype("bfloat16", th.device("cpu")) == th.bfloat16


def test_native_bfloat16_is_what_torch_reports_of_the_cpu():
    probes = [getattr(th.cpu, name, lambda: False)() for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")]
    assert native_bfloat16(th.device("cpu")) == (th.backends.mkldnn.is_available() and any(probes))
    assert not native_bfloat16(th.device("meta"))


def test_dcpu_resolves_the_fit_precision_where_the_model_runs(tiny_kwargs, tmp_path, monkeypatch):
    from sb3_dcpu import DCPU

    monkeypatch.setattr(trainer_module, "native_bfloat16", lambda device: True)
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **tiny_kwargs)
    assert model.model_trainer.dtype == th.bfloat16
    model.save(tmp_path / "model")
    monkeypatch.setattr(trainer_module, "native_bfloat16", lambda device: False)
    loaded = DCPU.load(tmp_path / "model")
    assert loaded.model_kwargs["fit_precision"] == "auto" and loaded.model_trainer.dtype == th.float32
    tiny_kwargs["model_kwargs"].update(fit_precision="bfloat16")
    assert DCPU("MlpPolicy", "Pendulum-v1", **tiny_kwargs).model_trainer.dtype == th.bfloat16
