"""Shared fixtures: a tiny DCPU configuration that runs a full iteration in well under a second, known transitions."""

from collections.abc import Callable, Iterator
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


def _smooth_transitions(n: int, noise: float = 0.0, seed: int = 0) -> tuple[th.Tensor, ...]:
    """``(obs, actions, next_obs, rewards)`` of a smooth 2-D system with Gaussian noise of std ``noise`` on the states."""
    gen = th.Generator().manual_seed(seed)
    obs = th.rand(n, 2, generator=gen) * 4 - 2
    actions = th.rand(n, 1, generator=gen) * 2 - 1
    delta = th.stack([th.sin(obs[:, 0]) + 0.5 * actions[:, 0], 0.3 * obs[:, 1] * obs[:, 0]], dim=1)
    next_obs = obs + delta + noise * th.randn(n, 2, generator=gen)
    rewards = -(obs**2).sum(dim=1) - 0.1 * actions[:, 0] ** 2
    return obs, actions, next_obs, rewards


@pytest.fixture
def transitions() -> Callable[..., tuple[th.Tensor, ...]]:
    """Makes transitions of a known smooth system: ``transitions(n, noise=0.0, seed=0)``."""
    return _smooth_transitions


@pytest.fixture(autouse=True)
def _keep_torch_threads() -> Iterator[None]:
    """Restore torch's thread count after each test (the benchmarks' ``--threads`` sets it for the process)."""
    threads = th.get_num_threads()
    yield
    th.set_num_threads(threads)
