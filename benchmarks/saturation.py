"""How far POPLIN-P's head perturbations move a trained actor's actions, as training goes on.

``python -m benchmarks.saturation --env Pendulum-v1 --steps 1000 --every 250`` trains DCPU
(``--algo``, a spec of ``benchmarks/algos.py``; by default POPLIN-P with a small planner) and,
every ``--every`` steps, measures on the latest ``--states`` real states the actor's pre-tanh
mean (its size, and the share of states where ``|mean| > 2``, where tanh is saturated) and,
for each ``--stds`` value, the mean change of the deterministic action (on the [-1, 1] scale)
under random head perturbations of that std, drawn as the planner draws them (bias std
``s``, weight std ``s / sqrt(latent_dim)``). Writes ``benchmarks/results/saturation.json``.
"""

import argparse
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from benchmarks.algos import dcpu_model
from benchmarks.common import RESULTS, add_threads_argument, run_info, set_threads, write_json
from sb3_dcpu import DCPU
from sb3_dcpu.inner.planning import ModelPredictiveControl

POPLIN_P = (
    "dcpu:inner_optimizer='mpc',inner_kwargs={'search_space':'parameters','population':32,'elites':4,"
    "'iterations':2,'horizon':10,'plan_states':16},policy_kwargs={'net_arch':[256,256]}"
)
EVAL_SEED = 1000


@th.no_grad()
def perturbation_effect(model: DCPU, obs: th.Tensor, stds: list[float], draws: int) -> dict[str, Any]:
    """The actor's pre-tanh means at ``obs`` and how far head perturbations of each std move its actions."""
    actor = model.actor
    mean = actor.mu(actor.latent_pi(actor.extract_features(obs, actor.features_extractor)))  # [n, action_dim]
    action_dim, latent_dim = actor.mu.weight.shape
    unperturbed = ModelPredictiveControl.head_actions(actor, obs, None)
    repeated = obs.repeat_interleave(draws, dim=0)
    changes = {}
    for std in stds:
        weights = th.randn(len(obs), draws, action_dim, latent_dim) * (std / math.sqrt(latent_dim))
        bias = th.randn(len(obs), draws, action_dim, 1) * std
        perturbation = th.cat([weights, bias], dim=-1).reshape(len(obs) * draws, action_dim, latent_dim + 1)
        actions = ModelPredictiveControl.head_actions(actor, repeated, perturbation).reshape(len(obs), draws, action_dim)
        changes[str(std)] = float((actions - unperturbed[:, None]).abs().mean())
    return {
        "mean_abs_pre_tanh": float(mean.abs().mean()),
        "saturated_share": float((mean.abs() > 2).float().mean()),
        "mean_abs_action_change": changes,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--algo", default=POPLIN_P, help="a DCPU spec (default: POPLIN-P, small planner)")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--every", type=int, default=250)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--states", type=int, default=500, help="latest real states measured on")
    parser.add_argument("--stds", type=float, nargs="+", default=[0.5, 1.5, 3.0])
    parser.add_argument("--draws", type=int, default=64, help="perturbations per state and std")
    parser.add_argument("--eval-episodes", type=int, default=3)
    add_threads_argument(parser)
    parser.add_argument("--out", type=Path, default=RESULTS / "saturation.json")
    args = parser.parse_args(argv)
    set_threads(args.threads)
    model, source = dcpu_model(args.algo, args.env, args.steps, args.seed)
    th.manual_seed(args.seed)
    points = []
    for _ in range(max(args.steps // args.every, 1)):
        model.learn(args.every, reset_num_timesteps=False)
        size = model.replay_buffer.size()
        obs = th.as_tensor(model.replay_buffer.observations[max(size - args.states, 0) : size, 0], device=model.device)
        eval_env = Monitor(gym.make(args.env))
        eval_env.reset(seed=EVAL_SEED)
        mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
        point = {"steps": model.num_timesteps, "return": float(mean_return)}
        point.update(perturbation_effect(model, obs, args.stds, args.draws))
        points.append(point)
        changes = ", ".join(f"std {std}: {change:.3f}" for std, change in point["mean_abs_action_change"].items())
        print(f"{point['steps']} steps: saturated {point['saturated_share']:.0%}, action change {changes}", flush=True)
    result = {
        "kind": "saturation",
        **run_info("benchmarks.saturation", argv),
        "env": args.env,
        "algo": args.algo,
        "seed": args.seed,
        "hyperparameter_source": source,
        "states": args.states,
        "draws": args.draws,
        "stds": args.stds,
        "points": points,
    }
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
