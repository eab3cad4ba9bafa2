"""Shared fixtures: a tiny DCPU configuration that runs a full iteration in well under a second."""

from collections.abc import Iterator
from typing import Any

import pytest
import torch as th

TINY: dict[str, Any] = dict(
    learning_starts=50,
    train_freq=25,
    gradient_steps=5,
    batch_size=32,
    model_kwargs=dict(ensemble_size=3, hidden_sizes=(32, 32), batch_size=32, max_epochs=3),
    model_train_freq=50,
    rollout_batch_size=32,
    policy_kwargs=dict(net_arch=[32, 32]),
)
# Each back end's small inner_kwargs (SAC and PPO run at their defaults).
TINY_INNER: dict[str, dict[str, Any]] = {
    "sac": {},
    "ppo": {},
    "bptt": dict(horizon=3),
    "mpc": dict(horizon=5, population=16, elites=4, plan_states=8),
}


@pytest.fixture
def tiny_kwargs() -> dict[str, Any]:
    return {**TINY, "policy_kwargs": dict(TINY["policy_kwargs"]), "model_kwargs": dict(TINY["model_kwargs"])}


@pytest.fixture
def tiny_inner_kwargs() -> dict[str, dict[str, Any]]:
    """:data:`TINY_INNER`, for ``inner_optimizer=name, inner_kwargs=tiny_inner_kwargs[name]``."""
    return {name: dict(entries) for name, entries in TINY_INNER.items()}


@pytest.fixture(autouse=True)
def _keep_torch_threads() -> Iterator[None]:
    """Restore torch's thread count after each test (the benchmarks' ``--threads`` sets it for the process)."""
    threads = th.get_num_threads()
    yield
    th.set_num_threads(threads)
