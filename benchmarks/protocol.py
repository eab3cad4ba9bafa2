"""The evaluation protocol every sample-efficiency result shares, whichever venv runs it.

Only the standard library, numpy and gymnasium: mbrl-lib's runner (``benchmarks.mbrl_mbpo``)
imports it from a venv without this project's packages.
"""

import os
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

EVAL_SEED = 10_000
"""Evaluation episode ``i`` is reset with seed ``EVAL_SEED + i``, for every algorithm."""


def make_env(env_id: str, max_episode_steps: int | None = None) -> gym.Env:
    """The task, with ``max_episode_steps`` as its horizon where one is given."""
    return gym.make(env_id, max_episode_steps=max_episode_steps) if max_episode_steps else gym.make(env_id)


def evaluate(policy: Callable[[Any], Any], env: gym.Env, episodes: int) -> list[float]:
    """Undiscounted returns of ``policy(obs) -> action`` on the protocol's seeded episodes."""
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + episode)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return returns


def eval_protocol(eval_freq: int, eval_episodes: int) -> dict[str, Any]:
    """A result file's ``protocol``: ``--append`` and the report compare it key for key."""
    return {
        "eval_freq": eval_freq,
        "eval_episodes": eval_episodes,
        "eval_seeds": [EVAL_SEED + i for i in range(eval_episodes)],
        "deterministic": True,
    }


def run_record(
    label: str,
    algo: str,
    seed: int,
    points: list[dict[str, float]],
    hyperparameters: dict[str, Any],
    source: str,
    torch_threads: int,
) -> dict[str, Any]:
    """One run of a sample-efficiency result: its curve ``points`` (the last at the end of the budget) and provenance."""
    return {
        "label": label,
        "algo": algo,
        "seed": seed,
        "steps": int(points[-1]["steps"]),
        "hyperparameters": {key: repr(value) for key, value in hyperparameters.items()},
        "hyperparameter_source": source,
        "torch_threads": torch_threads,
        "cpu_affinity": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "train_seconds": points[-1]["train_seconds"],
        "points": points,
    }


def random_return(env_id: str, max_episode_steps: int | None, episodes: int) -> float:
    """The uniformly random policy's mean return on the protocol's episodes."""
    env = make_env(env_id, max_episode_steps)
    env.action_space.seed(EVAL_SEED)
    return float(np.mean(evaluate(lambda _: env.action_space.sample(), env, episodes)))


class Curve:
    """
    One run's evaluation curve: a point per evaluation (steps, mean return, its std, training
    seconds so far), with the clock counting training only: evaluations and checkpoint saves
    (:meth:`exclude`) are left off it. Each point is printed as it is
    measured (after ``tag``), so that a run of hours shows its progress and one that is
    interrupted leaves its curve in the log.

    :param env: The evaluation env, apart from the training env.
    :param episodes: Episodes per evaluation.
    :param tag: What the printed points start with.
    """

    def __init__(self, env: gym.Env, episodes: int, tag: str = "") -> None:
        self.env = env
        self.episodes = episodes
        self.tag = tag
        self.points: list[dict[str, float]] = []
        self.untimed_seconds = 0.0  # evaluations and saves of this sitting
        self.earlier_seconds = 0.0  # training seconds of the sittings before this one
        self.start = time.perf_counter()

    def start_clock(self) -> None:
        """Training (or this sitting of it) starts now."""
        self.start = time.perf_counter() - self.earlier_seconds

    def train_seconds(self) -> float:
        return time.perf_counter() - self.start - self.untimed_seconds

    def exclude(self, seconds: float) -> None:
        """Leave ``seconds`` spent on something other than training (a checkpoint's save) off the clock."""
        self.untimed_seconds += seconds

    def curve_state(self) -> dict[str, Any]:
        """The points and the seconds so far, for a checkpoint: :meth:`restore_curve` continues from them."""
        return {"points": self.points, "train_seconds": self.train_seconds(), "untimed_seconds": self.untimed_seconds}

    def restore_curve(self, state: dict[str, Any]) -> None:
        """
        Continue from a :meth:`curve_state`: its points, and the clock at its training seconds
        once :meth:`start_clock` starts this sitting.

        :param state: What :meth:`curve_state` returned in an earlier sitting.
        """
        self.points = list(state["points"])
        self.earlier_seconds = state["train_seconds"]
        self.untimed_seconds = 0.0  # the earlier sittings' are out of earlier_seconds already

    def evaluate(self, policy: Callable[[Any], Any], steps: int) -> None:
        """Add the point of ``policy`` after ``steps`` real steps; its seconds are not training's."""
        started = time.perf_counter()
        returns = evaluate(policy, self.env, self.episodes)
        point = {
            "steps": int(steps),
            "return": float(np.mean(returns)),
            "return_std": float(np.std(returns)),
            "train_seconds": started - self.start - self.untimed_seconds,
        }
        self.exclude(time.perf_counter() - started)
        self.points.append(point)
        print(f"{self.tag}: return {point['return']:.1f} at {steps} steps, {point['train_seconds']:.0f} s", flush=True)
