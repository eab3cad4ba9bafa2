"""The main job: train DCPU on a task with a progress bar, then evaluate it.

Usage: ``python -m sb3_dcpu [--env Pendulum-v1] [--timesteps 3000] [--stop-at -200] [--seed 0] [--save PATH]``
(``--help`` lists the rest)

DCPU runs with the zoo entry for the env (``zoo_hyperparams/dcpu.yml``) where there is one,
on the env made with the entry's ``env_kwargs`` (as rl_zoo3 makes it), and with one torch
thread, so that a seed gives the same run on a machine whatever else it is doing. Training
stops once the deterministic policy reaches the task's return on a check of its own episodes
(SB3's ``EvalCallback`` with ``StopTrainingOnRewardThreshold``), ``--timesteps`` steps at the
most; the final evaluation runs on other episodes, so its figure is not the one that stopped
the run. Where the benchmark suite has measured SAC on the env, the result line says how many
env steps SAC needed to first reach the same return.
"""

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.callbacks import EvalCallback, StopTrainingOnRewardThreshold
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_dcpu import DCPU
from sb3_dcpu.zoo import default_config_path, zoo_entry, zoo_env_kwargs

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
# Pendulum-v1's spec has no reward_threshold; -200 is the return this project's benchmarks
# count it solved at. Other tasks stop at their spec's reward_threshold, where it has one.
SOLVED_AT = {"Pendulum-v1": -200.0}
# The checks' episodes start from other states than the final evaluation's.
CHECK_SEED_OFFSET, EVAL_SEED_OFFSET = 20_000, 10_000


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m sb3_dcpu", description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1", help="Gymnasium env id (default: Pendulum-v1)")
    parser.add_argument("--timesteps", type=int, default=3000, help="most real env steps to train for (default: 3000)")
    parser.add_argument(
        "--stop-at",
        default="auto",
        help="stop once a check reaches this return; 'none': never (default: -200 on Pendulum-v1, else the spec's threshold)",
    )
    parser.add_argument("--check-freq", type=int, default=500, help="env steps between two checks (default: 500)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    parser.add_argument("--check-episodes", type=int, default=20, help="episodes of each check (default: 20)")
    parser.add_argument("--eval-episodes", type=int, default=10, help="episodes of the final evaluation (default: 10)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default: 1, reproducible)")
    parser.add_argument("--save", default=None, help="where to save the trained model (.zip), optional")
    parser.add_argument("--device", default="auto", help="torch device (default: auto)")
    parser.add_argument("--verbose", type=int, default=0, help="SB3 verbosity: 1 prints the training logs")
    args = parser.parse_args(argv)
    for name in ("timesteps", "check_episodes", "eval_episodes", "threads", "check_freq"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')}={getattr(args, name)} must be >= 1")
    if args.stop_at.lower() == "none":
        args.stop_at = None
    elif args.stop_at == "auto":
        args.stop_at = solved_at(args.env)
    else:
        try:
            args.stop_at = float(args.stop_at)
        except ValueError:
            parser.error(f"--stop-at={args.stop_at} is neither a return nor 'none' (or 'auto', the task's)")
    return args


def hyperparameters(env_id: str) -> tuple[dict[str, Any], str]:
    """The zoo entry's keyword arguments for ``env_id`` and a phrase saying where they come from."""
    try:
        entry = zoo_entry(default_config_path(), env_id)
    except FileNotFoundError:
        entry = None
    return (entry, "its zoo entry") if entry is not None else ({}, "DCPU's defaults")


def solved_at(env_id: str) -> float | None:
    """The return the job stops at by default: :data:`SOLVED_AT`, else the spec's ``reward_threshold``."""
    return SOLVED_AT.get(env_id, gym.spec(env_id).reward_threshold)


def make_env(env_id: str) -> gym.Env:
    """``env_id`` as rl_zoo3 makes it for the zoo entry: with the entry's ``env_kwargs`` (Pusher-v5's horizon of 150)."""
    try:
        env_kwargs = zoo_env_kwargs(default_config_path(), env_id)
    except FileNotFoundError:
        env_kwargs = {}
    return gym.make(env_id, **env_kwargs)


def episodes_env(env_id: str, episodes: int, seed: int) -> DummyVecEnv:
    """
    ``episodes`` copies of the env, each in ``Monitor``, seeded ``seed``, ``seed + 1``, ...: an
    evaluation of as many episodes runs one on each, side by side, so that the policy acts on
    all of them in one call a step rather than one call per episode's step.
    """
    env = DummyVecEnv([lambda: Monitor(make_env(env_id))] * episodes)
    env.seed(seed)
    return env


def sac_steps_to(env_id: str, target: float, results: Path = RESULTS) -> str | None:
    """
    How many env steps SAC needed to first reach ``target`` in the benchmark suite's runs on
    ``env_id`` (the median over all of them), as a phrase; ``None`` where the suite has none.
    """
    runs = []
    for path in sorted(results.glob("*.json")) if results.is_dir() else []:
        result = json.loads(path.read_text())
        if result.get("kind") == "sample_efficiency" and result.get("env") == env_id:
            runs += [run for run in result["runs"] if run["algo"] == "SAC"]
    if not runs:
        return None
    median = float(np.median([next((p["steps"] for p in run["points"] if p["return"] >= target), np.inf) for run in runs]))
    where = f"{len(runs)} runs in benchmarks/results/"
    if median == 0:
        return f"SAC's policy before any training already did as well ({where})"
    if np.isfinite(median):
        return f"SAC first reached it after a median of {median:,.0f} env steps ({where})"
    budget = max(run["steps"] for run in runs)
    return f"most SAC runs had not reached it by the end of their budgets of up to {budget:,} steps ({where})"


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """
    Run the job and return its figures: ``env``, ``timesteps`` (the most it trains for),
    ``steps`` (what it trained for), ``stop_at``, ``seed``, ``hyperparameters`` (the keyword
    arguments DCPU ran with) and where they came from, ``train_seconds``, ``mean_return`` and
    ``std_return``.

    :param argv: The command line (default: this process's arguments).
    """
    args = parse_args(argv)
    th.set_num_threads(args.threads)
    kwargs, source = hyperparameters(args.env)
    model = DCPU("MlpPolicy", make_env(args.env), seed=args.seed, device=args.device, verbose=args.verbose, **kwargs)
    callback: EvalCallback | None = None
    if args.stop_at is not None:
        callback = EvalCallback(
            episodes_env(args.env, args.check_episodes, args.seed + CHECK_SEED_OFFSET),
            callback_on_new_best=StopTrainingOnRewardThreshold(args.stop_at),
            n_eval_episodes=args.check_episodes,
            eval_freq=args.check_freq,
            verbose=0,
        )
    start = time.perf_counter()
    model.learn(args.timesteps, callback=callback, progress_bar=True)
    seconds = time.perf_counter() - start
    steps = model.num_timesteps
    if args.save:
        model.save(args.save)
        print(f"Saved the model to {args.save}")
    eval_env = episodes_env(args.env, args.eval_episodes, args.seed + EVAL_SEED_OFFSET)
    mean_return, std_return = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
    if callback is None:
        stopped = ""
    elif callback.best_mean_reward >= args.stop_at:
        stopped = f", stopped at a check >= {args.stop_at:g}"
    else:
        stopped = f", no check reached {args.stop_at:g}"
    print(
        f"DCPU on {args.env} ({source}): {steps} env steps in {seconds:.0f} s ({steps / seconds:.1f} steps/s{stopped}); "
        f"deterministic evaluation over {args.eval_episodes} other episodes: {mean_return:.1f} +/- {std_return:.1f}"
    )
    sac = sac_steps_to(args.env, mean_return)
    if sac is not None:
        print(f"For this return, {sac}.")
    return {
        "env": args.env,
        "timesteps": args.timesteps,
        "steps": steps,
        "stop_at": args.stop_at,
        "check_episodes": args.check_episodes,
        "seed": args.seed,
        "hyperparameters": kwargs,
        "hyperparameters_from": source,
        "train_seconds": seconds,
        "mean_return": float(mean_return),
        "std_return": float(std_return),
    }


if __name__ == "__main__":
    main()
