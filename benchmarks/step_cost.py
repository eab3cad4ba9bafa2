"""What one real env step costs, DCPU and its peers side by side, at a given amount of data.

``python -m benchmarks.step_cost --env HalfCheetah-v5 --algos sac dcpu --transitions 10000 100000``
writes ``benchmarks/results/step_cost_<env>.json``. For each number of transitions and each spec
(``benchmarks/algos.py``), in this process one after the other: the replay buffer is filled with
that many steps of uniformly random actions (``learning_starts``), the first iteration runs
(DCPU's first model fit, from scratch, is not a cost that recurs), then ``--steps`` learning steps
are timed as ``learn`` runs them (model refits, policy updates, acting). The cost is milliseconds
per env step and its ratio to the first spec's at the same data, measured minutes apart on the
same machine, with the 1-minute load average at the end of each (about 1 with the other cores
idle). ``--repeats N`` measures every case N times, the specs taking turns, and reports the median
beside each repeat's figure: one measurement of 500 steps moves by a fifth between hours on the
same machine. The data are random-action transitions, so this measures cost, not learning.
"""

import argparse
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.algos import AlgoSpec, hyperparameters
from benchmarks.common import RESULTS, add_threads_argument, run_info, set_threads, write_json
from sb3_dcpu import DCPU

# The part of a DCPU step its timings leave: acting in the env and SB3's own work.
REST = "acting and SB3 bookkeeping"


def measure(spec: str, env_id: str, transitions: int, steps: int, seed: int) -> dict[str, Any]:
    """Milliseconds per env step of ``steps`` learning steps after ``transitions`` random ones."""
    algo_class, kwargs, source = hyperparameters(AlgoSpec.parse(spec), env_id, transitions + steps)
    model = algo_class("MlpPolicy", env_id, seed=seed, **{**kwargs, "learning_starts": transitions})
    train_freq = model.train_freq.frequency
    model.learn(transitions + train_freq)  # the random steps and the first iteration
    timings: dict[str, float] = getattr(model, "timings", {})
    timings.clear()
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    seconds = time.perf_counter() - start
    # A busy second core slows the step (shared caches and clocks): the JSON says whether one was.
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    parts = {part: 1e3 * value / steps for part, value in timings.items()}
    if isinstance(model, DCPU):
        parts[REST] = 1e3 * seconds / steps - sum(parts.values())
    return {
        "label": spec,
        "algo": algo_class.__name__,
        "hyperparameter_source": source,
        "transitions": transitions,
        "steps": steps,
        "ms_per_step": 1e3 * seconds / steps,
        "parts_ms_per_step": parts,
        "load_average": load,
    }


def median_case(repeats: list[dict[str, Any]]) -> dict[str, Any]:
    """
    One case from its repeats: the median cost and the median of each timed part, the rest of
    the step what the parts leave (so the parts still add up to the cost), the highest load
    average, and each repeat's own figures under ``"repeats"``.
    """
    first = repeats[0]
    total = float(np.median([r["ms_per_step"] for r in repeats]))
    timed = [part for part in first["parts_ms_per_step"] if part != REST]
    parts = {part: float(np.median([r["parts_ms_per_step"][part] for r in repeats])) for part in timed}
    if REST in first["parts_ms_per_step"]:
        parts[REST] = total - sum(parts.values())
    loads = [r["load_average"] for r in repeats if r["load_average"] is not None]
    return {
        **first,
        "ms_per_step": total,
        "parts_ms_per_step": parts,
        "load_average": max(loads) if loads else None,
        "repeats": [{key: r[key] for key in ("ms_per_step", "parts_ms_per_step", "load_average")} for r in repeats],
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="HalfCheetah-v5")
    parser.add_argument("--algos", nargs="+", default=["sac", "dcpu"], help="specs; ratios are to the first")
    parser.add_argument("--transitions", type=int, nargs="+", default=[10_000], help="random steps before the timed ones")
    parser.add_argument("--steps", type=int, default=1000, help="timed learning steps")
    parser.add_argument("--repeats", type=int, default=1, help="measurements of each case, the median reported")
    parser.add_argument("--seed", type=int, default=0)
    add_threads_argument(parser)
    parser.add_argument("--out", type=Path, default=None, help="default: benchmarks/results/step_cost_<env>.json")
    args = parser.parse_args(argv)
    for name in ("steps", "transitions", "repeats"):
        values = getattr(args, name)
        if min(values if isinstance(values, list) else [values]) < 1:
            parser.error(f"--{name}={values} must be >= 1")
    set_threads(args.threads)
    cases = []
    for transitions in args.transitions:
        # The specs take turns within each repeat, so that a slow spell of the machine falls on all of them.
        repeats: list[list[dict[str, Any]]] = [[] for _ in args.algos]
        for _ in range(args.repeats):
            for spec, measured in zip(args.algos, repeats, strict=True):
                measured.append(measure(spec, args.env, transitions, args.steps, args.seed))
        baseline = None
        for spec, measured in zip(args.algos, repeats, strict=True):
            case = median_case(measured)
            baseline = baseline or case["ms_per_step"]
            case["ratio"] = case["ms_per_step"] / baseline
            cases.append(case)
            print(f"{spec} at {transitions} transitions: {case['ms_per_step']:.1f} ms per step ({case['ratio']:.2f}x)")
    result = {
        "kind": "step_cost",
        **run_info("benchmarks.step_cost", argv),
        "env": args.env,
        "seed": args.seed,
        "repeats": args.repeats,
        "cases": cases,
    }
    write_json(args.out or RESULTS / f"step_cost_{args.env}.json", result)
    return result


if __name__ == "__main__":
    main()
