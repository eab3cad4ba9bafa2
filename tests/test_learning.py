"""Fixed-seed learning runs: DCPU and its exploration modes must actually learn, not only run."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_dcpu import DCPU

EVAL_SEED = 1000


def _evaluate(model) -> float:
    eval_env = Monitor(gym.make("Pendulum-v1"))
    eval_env.reset(seed=EVAL_SEED)
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    return float(mean_return)


class _RandomPolicy:
    """A uniformly random policy, evaluated on the same episodes as the trained ones."""

    def __init__(self) -> None:
        self.action_space = gym.make("Pendulum-v1").action_space
        self.action_space.seed(0)

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        return np.stack([self.action_space.sample() for _ in range(len(obs))]), None


@pytest.fixture(autouse=True)
def _one_torch_thread() -> None:
    # A fixed-seed run's course depends on the thread count: one thread makes it depend on
    # the CPU alone, whatever the machine's core count (conftest restores it afterwards).
    th.set_num_threads(1)


@pytest.fixture(scope="module")
def random_return() -> float:
    return _evaluate(_RandomPolicy())


def _train_and_evaluate(steps: int, **kwargs) -> float:
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **kwargs)
    model.learn(steps)
    return _evaluate(model)


@pytest.mark.slow
def test_dcpu_learns_pendulum_within_3000_steps(random_return):
    # 3,000 steps keep the test to a few minutes on 2 cores.
    # (With one thread on the Xeon this seed is near -500 from 1,500 to 2,500 steps, -117 from 2,750.)
    mean_return = _train_and_evaluate(3000)
    assert mean_return > -400, f"DCPU's return {mean_return:.0f} after 3000 steps is not above -400"
    assert mean_return > random_return + 800, f"DCPU {mean_return:.0f} vs random {random_return:.0f}"


@pytest.mark.slow
@pytest.mark.parametrize("exploration", ["greedy", "psrl", "ofu"])
def test_other_exploration_modes_learn_pendulum(exploration, random_return):
    mean_return = _train_and_evaluate(2000, exploration=exploration)
    assert mean_return > random_return + 500, f"{exploration}: {mean_return:.0f} vs random {random_return:.0f}"


@pytest.mark.slow
def test_bptt_back_end_learns_pendulum(random_return):
    # 20 gradient steps per procedure (the authors' figure): each one is a 5-step rollout
    # through the model and back, so the default 100 would take five times longer. The
    # back end's defaults otherwise: the entropy bonus and the binding trust regions, with
    # which this seed is at -863 after 1,500 steps and -310 after 2,000 (one torch thread).
    mean_return = _train_and_evaluate(2000, inner_optimizer="bptt", gradient_steps=20)
    assert mean_return > random_return + 500, f"bptt: {mean_return:.0f} vs random {random_return:.0f}"


class _Planner:
    """``evaluate_policy``'s view of an mpc model that acts with its planner."""

    def __init__(self, model: DCPU) -> None:
        self.model = model

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        return self.model.predict(obs, use_planner=True)


@pytest.mark.slow
@pytest.mark.parametrize("search_space", ["actions", "parameters"])
def test_mpc_back_end_learns_pendulum(random_return, search_space):
    # A small planner (32 candidates, 2 CEM rounds, horizon 10) keeps the test short: each
    # planned step costs tens of milliseconds. After 500 steps (250 of them random) the
    # planner already swings the pendulum up part of the way; the distilled policy lags.
    model = DCPU(
        "MlpPolicy",
        "Pendulum-v1",
        seed=0,
        inner_optimizer="mpc",
        inner_kwargs=dict(population=32, elites=4, iterations=2, horizon=10, plan_states=16, search_space=search_space),
    )
    model.learn(500)
    eval_env = Monitor(gym.make("Pendulum-v1"))
    eval_env.reset(seed=EVAL_SEED)
    mean_return, _ = evaluate_policy(_Planner(model), eval_env, n_eval_episodes=3)
    assert mean_return > random_return + 300, f"mpc ({search_space}): {mean_return:.0f} vs random {random_return:.0f}"
