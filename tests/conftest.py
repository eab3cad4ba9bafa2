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
    ensemble_size=3,
    model_hidden_sizes=(32, 32),
    model_batch_size=32,
    model_max_epochs=3,
    model_train_freq=50,
    rollout_batch_size=32,
    policy_kwargs=dict(net_arch=[32, 32]),
    bptt_horizon=3,
    mpc_horizon=5,
    mpc_population=16,
    mpc_elites=4,
    mpc_plan_states=8,
)


@pytest.fixture
def tiny_kwargs() -> dict[str, Any]:
    return {**TINY, "policy_kwargs": dict(TINY["policy_kwargs"])}


@pytest.fixture(autouse=True)
def _keep_torch_threads() -> Iterator[None]:
    """Restore torch's thread count after each test (the benchmarks' ``--threads`` sets it for the process)."""
    threads = th.get_num_threads()
    yield
    th.set_num_threads(threads)
