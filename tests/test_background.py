"""The model fit in a worker thread: the live ensemble changes only when the fit is collected,
and then exactly as a synchronous fit with the same data and seed would have changed it."""

import copy

import pytest
import torch as th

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
    stats = background.collect(trainer.model)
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
        background.collect(trainer.model)
    background.close()
    th.manual_seed(123)
    for batch in data:
        seed = int(th.randint(2**62, (1,)))  # the caller's draw that seeded the worker
        synchronous.fit(*batch, generator=th.Generator().manual_seed(seed))
    assert _same(_weights(trainer.model), _weights(synchronous.model))


def test_failed_fit_raises_at_collect_and_leaves_the_live_ensemble(transitions):
    trainer = _trainer()
    before = _weights(trainer.model)
    background = BackgroundFit()
    obs, actions, next_obs, rewards = transitions(300)
    background.submit(trainer, obs[:0], actions[:0], next_obs[:0], rewards[:0])  # nothing to fit on
    with pytest.raises(ValueError, match="No finite transitions"):
        background.collect(trainer.model)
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
    background.collect(trainer.model)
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
