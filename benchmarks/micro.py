"""Micro-benchmarks of DCPU's hot paths, each as a ratio to a baseline measured in the same run.

``python -m benchmarks.micro`` writes ``benchmarks/results/micro.json``. A ratio, not a time,
is what to compare across machines and commits: a regression shows as a ratio that grows.

- the dynamics-model training step (forward, loss, backward, Adam) against the bare batched
  matmuls of the same shapes (forward, and the input and weight gradients of backward), and
  the same step with its matrix products in bfloat16 (``fit_precision``) against float32;
- one model prediction for a batch of rollout states against the bare forward matmuls;
- one constrained SAC update (both critics, the KL and the dual) against one update of
  SB3's own SAC with the same network sizes and batch;
- the batched two-head critic against SB3's critic (two separate MLPs);
- with ``--compile``, the constrained SAC update with its actor and critic compiled by
  ``torch.compile`` against the same update in eager mode (and the seconds the compilation
  took, which a run pays once).
"""

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger

from benchmarks.common import RESULTS, add_threads_argument, run_info, set_threads, write_json
from sb3_dcpu import DCPU
from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.model_env import ModelEnv
from sb3_dcpu.dynamics.trainer import ModelTrainer


def milliseconds(fn: Callable[[], Any], number: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time of ``number`` calls, after one warm-up round."""
    for _ in range(number):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - start) / number)
    return 1e3 * statistics.median(times)


def layer_shapes(model: DynamicsEnsemble) -> list[tuple[int, int]]:
    return [(layer.in_features, layer.out_features) for layer in model.net.net if hasattr(layer, "in_features")]


def bare_matmuls(ensemble: int, batch: int, shapes: list[tuple[int, int]], backward: bool) -> Callable[[], None]:
    """The batched matmuls of an ensemble MLP's forward (and backward) pass, nothing else."""
    xs = [th.randn(ensemble, batch, n_in) for n_in, _ in shapes]
    ws = [th.randn(ensemble, n_in, n_out) for n_in, n_out in shapes]
    grads = [th.randn(ensemble, batch, n_out) for _, n_out in shapes]

    def run() -> None:
        for i, (x, w) in enumerate(zip(xs, ws, strict=True)):
            th.bmm(x, w)
            if backward:
                th.bmm(x.transpose(1, 2), grads[i])  # weight gradient
                if i > 0:  # the input gradient (the data itself needs none)
                    th.bmm(grads[i], w.transpose(1, 2))

    return run


def model_cases(env_id: str, number: int, repeats: int, batch: int, rollout_batch: int) -> list[dict[str, Any]]:
    env = gym.make(env_id)
    obs_dim, action_dim = env.observation_space.shape[0], env.action_space.shape[0]  # type: ignore[index]
    model = DynamicsEnsemble(obs_dim, action_dim)  # DCPU's default ensemble: 5 x (5 x 200)
    optimizer = ModelTrainer(model).optimizer
    E = model.ensemble_size
    inputs = th.randn(E, batch, obs_dim + action_dim)
    targets = th.randn(E, batch, model.out_dim)

    def train_step(dtype: th.dtype = th.float32) -> None:
        with th.autocast("cpu", dtype=dtype, enabled=dtype != th.float32):  # as ModelTrainer.fit's steps
            loss = model.loss(inputs, targets)
        optimizer.zero_grad(set_to_none=True)
        loss.sum().backward()
        optimizer.step()

    obs = th.randn(rollout_batch, obs_dim)
    actions = th.rand(rollout_batch, action_dim) * 2 - 1
    model_env = ModelEnv(model, mode="ensemble")

    @th.inference_mode()
    def predict() -> None:
        model_env.step(obs, actions)

    shapes = layer_shapes(model)
    train_ms = milliseconds(train_step, number, repeats)
    bfloat16_ms = milliseconds(lambda: train_step(th.bfloat16), number, repeats)
    bound_ms = milliseconds(bare_matmuls(E, batch, shapes, backward=True), number, repeats)
    predict_ms = milliseconds(predict, number, repeats)
    forward_ms = milliseconds(bare_matmuls(E, rollout_batch, shapes, backward=False), number, repeats)
    arch = f"{E} members x {len(shapes) - 1}x{shapes[0][1]}, {env_id}"
    return [
        {
            "name": f"model training step ({arch}, batch {batch} per member)",
            "ms": train_ms,
            "baseline": "bare bmm forward + backward, same shapes",
            "baseline_ms": bound_ms,
        },
        {
            "name": f"model training step in bfloat16 ({arch}, batch {batch} per member, fit_precision='bfloat16')",
            "ms": bfloat16_ms,
            "baseline": "the same step in float32",
            "baseline_ms": train_ms,
        },
        {
            "name": f"model prediction ({arch}, {rollout_batch} states, ensemble mode)",
            "ms": predict_ms,
            "baseline": "bare bmm forward, same shapes",
            "baseline_ms": forward_ms,
        },
    ]


def _learned_dcpu(env_id: str, batch: int) -> DCPU:
    """DCPU after its model's first fit, with model rollouts in its buffers."""
    dcpu = DCPU("MlpPolicy", env_id, batch_size=batch, learning_starts=batch, seed=0)
    dcpu.learn(2 * batch)
    return dcpu


def policy_cases(env_id: str, number: int, repeats: int, batch: int) -> list[dict[str, Any]]:
    sac = SAC("MlpPolicy", env_id, batch_size=batch, learning_starts=0, seed=0)
    sac.learn(2 * batch)
    sac.set_logger(Logger(None, []))
    dcpu = _learned_dcpu(env_id, batch)
    learner = dcpu.local_learner
    sampler = learner.batch_sampler(dcpu._sample_real, batch)
    logger = Logger(None, [])
    # Ten updates per call, as both run several per call in training (DCPU snapshots its state once per call).
    sac_ms = milliseconds(lambda: sac.train(gradient_steps=10, batch_size=batch), number, repeats) / 10
    dcpu_ms = milliseconds(lambda: learner.update(sampler, 10, logger), number, repeats) / 10
    observations = next(sampler(1)).observations[0]
    actions = th.rand(batch, dcpu.action_space.shape[0]) * 2 - 1  # type: ignore[index]

    @th.no_grad()
    def ours() -> None:
        dcpu.policy.critic(observations, actions)

    @th.no_grad()
    def sb3s() -> None:
        sac.policy.critic(observations, actions)

    return [
        {
            "name": f"constrained SAC update (256x256, batch {batch}, {env_id})",
            "ms": dcpu_ms,
            "baseline": "one update of SB3's SAC, same sizes",
            "baseline_ms": sac_ms,
        },
        {
            "name": f"two-head critic forward (batch {batch})",
            "ms": milliseconds(ours, number, repeats),
            "baseline": "SB3's critic (two MLPs)",
            "baseline_ms": milliseconds(sb3s, number, repeats),
        },
    ]


def compiled_update_case(env_id: str, number: int, repeats: int, batch: int) -> dict[str, Any]:
    """The constrained SAC update with ``torch.compile``'d actor and critics against the eager one."""
    eager, compiled = _learned_dcpu(env_id, batch), _learned_dcpu(env_id, batch)
    policy = compiled.policy
    for actor in (policy.actor, policy.actor_prev, policy.actor_q):
        actor.get_action_dist_params = th.compile(actor.get_action_dist_params)  # type: ignore[method-assign]
    for critic in (policy.critic, policy.critic_target, policy.critic_q, policy.critic_q_target):
        critic.forward = th.compile(critic.forward)  # type: ignore[method-assign]
    logger = Logger(None, [])
    updates = []
    for model in (eager, compiled):
        learner = model.local_learner
        sampler = learner.batch_sampler(model._sample_real, batch)
        updates.append(lambda learner=learner, sampler=sampler: learner.update(sampler, 10, logger))
    start = time.perf_counter()
    updates[1]()  # the first calls compile (forward and backward graphs)
    updates[1]()
    compile_seconds = time.perf_counter() - start
    return {
        "name": f"constrained SAC update, torch.compile'd actor and critics (batch {batch}, {env_id})",
        "ms": milliseconds(updates[1], number, repeats) / 10,
        "baseline": "the same update in eager mode",
        "baseline_ms": milliseconds(updates[0], number, repeats) / 10,
        "compile_seconds": compile_seconds,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["Pendulum-v1", "HalfCheetah-v5"])
    parser.add_argument("--number", type=int, default=20, help="calls per timing")
    parser.add_argument("--repeats", type=int, default=5, help="timings; the median is kept")
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--rollout-batch", type=int, default=1000)
    parser.add_argument("--compile", action="store_true", help="also time the update with torch.compile")
    add_threads_argument(parser)
    parser.add_argument("--out", type=Path, default=RESULTS / "micro.json")
    args = parser.parse_args(argv)
    set_threads(args.threads)
    th.manual_seed(0)
    cases = []
    for env_id in args.envs:
        cases += model_cases(env_id, args.number, args.repeats, args.batch, args.rollout_batch)
    cases += policy_cases(args.envs[0], args.number, args.repeats, args.batch)
    if args.compile:
        cases.append(compiled_update_case(args.envs[-1], args.number, args.repeats, args.batch))
    for case in cases:
        case["ratio"] = case["ms"] / case["baseline_ms"]
    result = {"kind": "micro", **run_info("benchmarks.micro", argv), "cases": cases}
    write_json(args.out, result)
    for case in cases:
        print(f"{case['name']}: {case['ms']:.2f} ms, {case['ratio']:.2f}x {case['baseline']} ({case['baseline_ms']:.2f} ms)")
    return result


if __name__ == "__main__":
    main()
