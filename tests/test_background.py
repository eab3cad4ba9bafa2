"""The model fit in a worker thread: the live ensemble changes only when the fit is collected,
and then exactly as a synchronous fit with the same data and seed would have changed it."""

import copy

import pytest
import torch as th

from sb3_dcpu import DCPU, configuration
from sb3_dcpu.dynamics.background import BackgroundFit, copy_fitted_state
from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.trainer import ModelTrainer


def _trainer() -> ModelTrainer:
    th.manual_seed(0)
    return ModelTrainer(DynamicsEnsemble(2, 1, ensemble_size=3, hidden_sizes=(16, 16)), max_epochs=3)


def _weights(ensemble: DynamicsEnsemble) -> list[th.Tensor]:
    return [t.detach().clone() for t in (*ensemble.parameters(), *ensemble.buffers())]


def _same(a: list[th.Tensor], b: list[th.Tensor]) -> bool:
    return all(th.equal(x, y) for x, y in zip(a, b, strict=True))


def test_live_ensemble_changes_only_at_collect(transitions):
    trainer = _trainer()
    data = transitions(300)
    before = _weights(trainer.model)
    background = BackgroundFit()
    background.submit(trainer, *data)
    assert background.pending
    assert _same(before, _weights(trainer.model))
    stats = background.collect(trainer)
    background.close()
    assert stats is not None and stats.steps > 0
    assert not background.pending
    assert not _same(before, _weights(trainer.model))
    assert bool(trainer.model.fitted)


def test_collected_fits_equal_synchronous_fits_with_the_same_seeds(transitions):
    # Two fits in a row, the second warm-started from the first (weights and Adam moments),
    # each on data that the caller changes right after submitting it.
    trainer, data = _trainer(), [transitions(300), transitions(400, seed=1)]
    synchronous = copy.deepcopy(trainer)
    th.manual_seed(123)
    background = BackgroundFit()
    for batch in data:
        submitted = [t.clone() for t in batch]
        background.submit(trainer, *submitted)
        for t in submitted:
            t.add_(1.0)  # the worker fits the copy it took, not these
        background.collect(trainer)
    background.close()
    th.manual_seed(123)
    for batch in data:
        seed = int(th.randint(2**62, (1,)))  # the caller's draw that seeded the worker
        synchronous.fit(*batch, generator=th.Generator().manual_seed(seed))
    assert _same(_weights(trainer.model), _weights(synchronous.model))
    # The live trainer also carries the fit's optimizer state (what a save keeps).
    ours, theirs = trainer.optimizer.state_dict()["state"], synchronous.optimizer.state_dict()["state"]
    assert ours.keys() == theirs.keys() and all(th.equal(ours[k]["exp_avg"], theirs[k]["exp_avg"]) for k in ours)


def test_the_next_fit_leaves_the_collected_state_alone(transitions):
    # The live trainer is saved while the worker runs the next fit: nothing of it may move then.
    trainer, data = _trainer(), transitions(300)
    background = BackgroundFit()
    background.submit(trainer, *data)
    background.collect(trainer)
    collected = copy.deepcopy(trainer.optimizer.state_dict()["state"])
    weights = _weights(trainer.model)
    background.submit(trainer, *data)
    background.close()  # waits for that fit
    state = trainer.optimizer.state_dict()["state"]
    assert all(th.equal(state[k][name], collected[k][name]) for k in collected for name in collected[k])
    assert _same(weights, _weights(trainer.model))


def test_failed_fit_raises_at_collect_and_leaves_the_live_ensemble(transitions):
    trainer = _trainer()
    before = _weights(trainer.model)
    background = BackgroundFit()
    obs, actions, next_obs, rewards = transitions(300)
    background.submit(trainer, obs[:0], actions[:0], next_obs[:0], rewards[:0])  # nothing to fit on
    with pytest.raises(ValueError, match="No finite transitions"):
        background.collect(trainer)
    background.close()
    assert _same(before, _weights(trainer.model))


def test_submitting_twice_without_collecting_is_an_error(transitions):
    trainer, data = _trainer(), transitions(100)
    background = BackgroundFit()
    background.submit(trainer, *data)
    with pytest.raises(RuntimeError, match="collect"):
        background.submit(trainer, *data)
    background.close()
    assert not background.pending


def test_reset_starts_the_next_fit_from_the_live_weights(transitions):
    trainer, data = _trainer(), transitions(300)
    background = BackgroundFit()
    background.submit(trainer, *data)
    background.reset()  # e.g. load() gave the live ensemble other weights
    assert not background.pending
    loaded = copy.deepcopy(trainer)
    with th.no_grad():
        for param in loaded.model.parameters():
            param.mul_(0.5)
    copy_fitted_state(loaded.model, trainer.model)
    th.manual_seed(5)
    background.submit(trainer, *data)
    background.collect(trainer)
    background.close()
    th.manual_seed(5)
    loaded.fit(*data, generator=th.Generator().manual_seed(int(th.randint(2**62, (1,)))))
    assert _same(_weights(trainer.model), _weights(loaded.model))


def test_copy_fitted_state_copies_non_persistent_buffers():
    source, target = _trainer().model, DynamicsEnsemble(2, 1, ensemble_size=3, hidden_sizes=(16, 16))
    source.fitted.fill_(True)
    source.elite_indices.copy_(th.tensor([2, 0, 1]))
    copy_fitted_state(source, target)
    assert bool(target.fitted)
    assert target.elite_indices.tolist() == [2, 0, 1]


# ---------------------------------------------------------------- in DCPU


def _dcpu(tiny_kwargs, background, seed=0):
    tiny_kwargs["model_kwargs"].update(background=background)
    return DCPU("MlpPolicy", "Pendulum-v1", seed=seed, **tiny_kwargs)


def _fits(model, monkeypatch):
    """Record, for each fit DCPU logs, the step it is logged at and the data it was fitted on."""
    fits = []
    log_fit = model._log_fit
    monkeypatch.setattr(model, "_log_fit", lambda stats: (fits.append((model.num_timesteps, stats.n_train)), log_fit(stats)))
    return fits


def test_dcpu_in_background_is_one_refit_behind(tiny_kwargs, monkeypatch):
    # TINY: the first iteration at step 75 (learning starts after 50, train_freq 25), a refit every 50 steps.
    model = _dcpu(tiny_kwargs, background=True)
    fits = _fits(model, monkeypatch)
    model.learn(250)
    holdout = model.model_trainer.indexed_holdout
    trained_on = {steps: steps - int(holdout(steps).sum()) for steps in range(0, 251, 25)}
    # The first fit (at 75) runs at once; from then on a refit puts in the fit started at the
    # refit before (none at 125), on the data of that step.
    assert fits == [(75, trained_on[75]), (175, trained_on[125]), (225, trained_on[175])]
    assert model._background_fit.pending


def test_dcpu_in_background_same_seed_same_run(tiny_kwargs):
    runs = []
    for _ in range(2):
        model = _dcpu(dict(tiny_kwargs, model_kwargs=dict(tiny_kwargs["model_kwargs"])), background=True)
        model.learn(200)
        runs.append([p.detach().clone() for p in (*model.actor.parameters(), *model.dynamics.parameters())])
    assert all(th.equal(a, b) for a, b in zip(*runs, strict=True))
    synchronous = _dcpu(tiny_kwargs, background=False)
    synchronous.learn(200)
    assert not th.equal(next(synchronous.dynamics.parameters()), runs[0][len(list(synchronous.actor.parameters()))])


def test_dcpu_in_background_saves_and_loads(tiny_kwargs, tmp_path):
    model = _dcpu(tiny_kwargs, background=True)
    model.learn(150)
    model.save(tmp_path / "model")
    loaded = DCPU.load(tmp_path / "model", env="Pendulum-v1")
    assert loaded.model_kwargs["background"] is True and not loaded._background_fit.pending
    for ours, theirs in zip(model.dynamics.parameters(), loaded.dynamics.parameters(), strict=True):
        assert th.equal(ours, theirs)
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded._background_fit.pending


@pytest.mark.parametrize("cores, expected", [(1, False), (2, True), (16, True)])
def test_background_auto_is_decided_where_the_model_runs(tiny_kwargs, monkeypatch, tmp_path, cores, expected):
    # Saved with "auto" (the default) on whatever machine runs the tests, loaded on one with `cores`.
    DCPU("MlpPolicy", "Pendulum-v1", seed=0, **tiny_kwargs).save(tmp_path / "model")
    monkeypatch.setattr(configuration, "available_cores", lambda: cores)
    loaded = DCPU.load(tmp_path / "model", env="Pendulum-v1")
    assert loaded.model_kwargs["background"] == "auto"
    loaded.learn(150)  # the first fit at step 75 runs at once, the refit at 125 is the first that may be deferred
    assert loaded._background_fit.pending is expected
