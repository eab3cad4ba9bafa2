"""The model fit in a worker thread: the live ensemble changes only when the fit is collected,
and then exactly as a synchronous fit with the same data and seed would have changed it."""

import copy
from typing import Any

import pytest
import torch as th

from sb3_dcpu.dynamics.background import BackgroundFit, copy_fitted_state
from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble


def _ensemble() -> DynamicsEnsemble:
    th.manual_seed(0)
    return DynamicsEnsemble(3, 1, ensemble_size=3, hidden_sizes=(16, 16))


def _sgd_fit(steps: int = 5) -> Any:
    """A fit drawing its minibatches from the generator it is given, on data fixed here."""
    inputs, targets = th.randn(64, 4), th.randn(64, 4)

    def fit(ensemble: DynamicsEnsemble, generator: th.Generator) -> dict[str, Any]:
        for _ in range(steps):
            idx = th.randint(64, (3, 16), generator=generator)
            loss = ensemble._loss(inputs[idx], targets[idx])
            ensemble.optimizer.zero_grad()
            loss.sum().backward()
            ensemble.optimizer.step()
        ensemble.fitted.fill_(True)
        return {"loss": float(loss.detach().sum())}

    return fit


def _weights(ensemble: DynamicsEnsemble) -> list[th.Tensor]:
    return [t.detach().clone() for t in (*ensemble.parameters(), *ensemble.buffers())]


def test_live_ensemble_changes_only_at_collect() -> None:
    live, fit = _ensemble(), _sgd_fit()
    before = _weights(live)
    background = BackgroundFit()
    background.submit(live, fit)
    assert background.pending
    for old, new in zip(before, _weights(live), strict=True):
        assert th.equal(old, new)
    stats = background.collect(live)
    background.close()
    assert stats is not None and "loss" in stats
    assert not background.pending
    assert any(not th.equal(old, new) for old, new in zip(before, _weights(live), strict=True))
    assert bool(live.fitted)


def test_collected_fit_equals_a_synchronous_fit_with_the_same_seed() -> None:
    live, fit = _ensemble(), _sgd_fit()
    synchronous = copy.deepcopy(live)
    th.manual_seed(123)
    background = BackgroundFit()
    background.submit(live, fit)
    background.collect(live)
    background.close()
    # The seed the worker got is the caller's first draw after manual_seed(123).
    th.manual_seed(123)
    seed = int(th.randint(2**62, (1,)))
    fit(synchronous, th.Generator().manual_seed(seed))
    for ours, theirs in zip(_weights(live), _weights(synchronous), strict=True):
        assert th.equal(ours, theirs)


def test_second_fit_warm_starts_from_the_first() -> None:
    # Each fit continues from the private copy's own weights and optimizer moments.
    live, fit = _ensemble(), _sgd_fit()
    reference = copy.deepcopy(live)
    th.manual_seed(7)
    background = BackgroundFit()
    for _ in range(2):
        background.submit(live, fit)
        background.collect(live)
    background.close()
    th.manual_seed(7)
    for _ in range(2):
        fit(reference, th.Generator().manual_seed(int(th.randint(2**62, (1,)))))
    for ours, theirs in zip(_weights(live), _weights(reference), strict=True):
        assert th.equal(ours, theirs)


def test_failed_fit_raises_at_collect_and_leaves_the_live_ensemble() -> None:
    live = _ensemble()
    before = _weights(live)

    def broken(ensemble: DynamicsEnsemble, generator: th.Generator) -> dict[str, Any]:
        with th.no_grad():
            next(ensemble.parameters()).add_(1.0)
        raise RuntimeError("fit failed")

    background = BackgroundFit()
    background.submit(live, broken)
    with pytest.raises(RuntimeError, match="fit failed"):
        background.collect(live)
    background.close()
    for old, new in zip(before, _weights(live), strict=True):
        assert th.equal(old, new)


def test_submitting_twice_without_collecting_is_an_error() -> None:
    live, fit = _ensemble(), _sgd_fit()
    background = BackgroundFit()
    background.submit(live, fit)
    with pytest.raises(RuntimeError, match="collect"):
        background.submit(live, fit)
    background.close()
    assert not background.pending


def test_copy_fitted_state_copies_non_persistent_buffers() -> None:
    source, target = _ensemble(), DynamicsEnsemble(3, 1, ensemble_size=3, hidden_sizes=(16, 16))
    source.fitted.fill_(True)
    source.elite_indices.copy_(th.tensor([2, 0, 1]))
    copy_fitted_state(source, target)
    assert bool(target.fitted)
    assert target.elite_indices.tolist() == [2, 0, 1]
