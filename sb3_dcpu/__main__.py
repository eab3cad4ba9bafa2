"""The main job: train DCPU on a task with a progress bar, then evaluate it.

Usage: ``python -m sb3_dcpu [--env Pendulum-v1] [--timesteps 2000] [--seed 0] [--save PATH]``
"""

import argparse
import time

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_dcpu import DCPU


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m sb3_dcpu", description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1", help="Gymnasium env id (default: Pendulum-v1)")
    parser.add_argument("--timesteps", type=int, default=2000, help="real env steps to train for (default: 2000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    parser.add_argument("--eval-episodes", type=int, default=10, help="episodes of the final evaluation (default: 10)")
    parser.add_argument("--save", default=None, help="where to save the trained model (.zip), optional")
    parser.add_argument("--device", default="auto", help="torch device (default: auto)")
    parser.add_argument("--verbose", type=int, default=0, help="SB3 verbosity: 1 prints the training logs")
    args = parser.parse_args(argv)
    if args.timesteps < 1:
        parser.error(f"--timesteps={args.timesteps} must be >= 1")
    if args.eval_episodes < 1:
        parser.error(f"--eval-episodes={args.eval_episodes} must be >= 1")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    model = DCPU("MlpPolicy", args.env, seed=args.seed, device=args.device, verbose=args.verbose)
    start = time.perf_counter()
    model.learn(args.timesteps, progress_bar=True)
    seconds = time.perf_counter() - start
    if args.save:
        model.save(args.save)
        print(f"Saved the model to {args.save}")
    eval_env = gym.make(args.env)
    eval_env.reset(seed=args.seed + 10_000)
    mean_return, std_return = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
    print(
        f"DCPU on {args.env}: {args.timesteps} env steps in {seconds:.0f} s "
        f"({args.timesteps / seconds:.1f} steps/s); deterministic evaluation over "
        f"{args.eval_episodes} episodes: {mean_return:.1f} +/- {std_return:.1f}"
    )


if __name__ == "__main__":
    main()
