"""
How far a stopped and resumed run ends from the same run left alone.

For each seed, three processes run one algorithm spec with ``benchmarks.sample_efficiency``'s
protocol: the whole budget in one sitting; the first ``--stop-at`` steps with a checkpoint at
the end (the sitting that is stopped); and a fresh process that resumes that checkpoint and
runs the rest (``--resume``). The resumed run restarts the episode it was in and draws new
random numbers from its loaded state, so from the stop on it is another run; this measures how
far the evaluation curve moves because of that, beside the spread over seeds.

    python -m benchmarks.resume_drift --env Pendulum-v1 --seeds 0 1 2 --steps 2000 --stop-at 1000

writes ``benchmarks/results/resume_drift_<env>.json`` (kind ``resume_drift``).
"""

import argparse
import multiprocessing
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from benchmarks.algos import AlgoSpec
from benchmarks.common import RESULTS, add_threads_argument, run_info, write_json
from benchmarks.protocol import eval_protocol
from benchmarks.sample_efficiency import run_one


def _in_a_fresh_process(job: dict[str, Any]) -> dict[str, Any]:
    # A process of its own, as a later sitting would be: nothing carries over in memory.
    with ProcessPoolExecutor(1, multiprocessing.get_context("spawn")) as pool:
        return pool.submit(run_one, job).result()


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--algo", default="dcpu", help="one spec, see benchmarks/algos.py")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=2000, help="real env steps of each run")
    parser.add_argument("--stop-at", type=int, default=1000, help="the step the first sitting stops at")
    parser.add_argument("--eval-freq", type=int, default=250)
    parser.add_argument("--eval-episodes", type=int, default=5)
    add_threads_argument(parser, per=" per run")
    parser.add_argument("--out", type=Path, default=None, help="default: benchmarks/results/resume_drift_<env>.json")
    args = parser.parse_args(argv)
    if AlgoSpec.parse(args.algo).steps is not None:
        parser.error(f"--algo={args.algo!r} sets steps=: give the budget as --steps, the sittings split it")
    if not 0 < args.stop_at < args.steps or args.stop_at % args.eval_freq:
        parser.error(
            f"--stop-at={args.stop_at} must lie inside the run (0 < stop-at < --steps={args.steps}) and be a "
            f"multiple of --eval-freq={args.eval_freq}, so that the checkpoint holds the curve up to it"
        )
    return args


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    invocation = {**run_info("benchmarks.resume_drift", argv), "threads": args.threads}
    runs = []
    with tempfile.TemporaryDirectory() as checkpoints:
        for seed in args.seeds:
            job = {
                "spec": args.algo,
                "seed": seed,
                "env": args.env,
                "steps": args.steps,
                "eval_freq": args.eval_freq,
                "eval_episodes": args.eval_episodes,
                "max_episode_steps": None,
                "threads": args.threads,
                "checkpoint_dir": None,
                "checkpoint_freq": args.stop_at,
                "resume": False,
                "code_version": invocation["code_version"],
            }
            whole = _in_a_fresh_process(job)
            sitting = {**job, "checkpoint_dir": checkpoints, "steps": args.stop_at}
            first = _in_a_fresh_process(sitting)
            resumed = _in_a_fresh_process({**sitting, "steps": args.steps, "resume": True})
            runs.append(
                {
                    "seed": seed,
                    "uninterrupted": whole["points"],
                    "first_sitting": first["points"],
                    "resumed": resumed["points"],
                }
            )
    result = {
        "kind": "resume_drift",
        "env": args.env,
        "algo": args.algo,
        "steps": args.steps,
        "stop_at": args.stop_at,
        "protocol": eval_protocol(args.eval_freq, args.eval_episodes),
        "invocations": [invocation],
        "runs": runs,
    }
    out = args.out or RESULTS / f"resume_drift_{args.env}.json"
    write_json(out, result)
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()
