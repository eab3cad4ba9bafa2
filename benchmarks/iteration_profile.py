"""Where one DCPU iteration's time goes: model training, rollouts and each policy procedure.

``python -m benchmarks.iteration_profile --env Pendulum-v1 --steps 1000`` trains DCPU (``--algo``, a spec
of ``benchmarks/algos.py``: by default its zoo hyperparameters for the env) and writes
``benchmarks/results/profile_<env>.json``:
the seconds per iteration of every part DCPU times itself (``DCPU.timings``; the model fit,
which runs every ``model_train_freq`` steps, is spread over the iterations), the rest
(acting in the env, SB3's bookkeeping), and the torch operators that dominate one iteration
(``torch.profiler``). The profiled steps start after the entry's ``learning_starts`` random
steps; a spec's ``learning_starts`` sets how much data the profile is taken at, e.g.
``--algo dcpu:learning_starts=100000`` for one iteration at 100,000 transitions (the fit's and
the updates' cost depends on the data's amount, not on how it was collected).
"""

import argparse
import time
from pathlib import Path
from typing import Any

from torch.profiler import ProfilerActivity, profile

from benchmarks.algos import dcpu_model
from benchmarks.common import RESULTS, add_threads_argument, run_info, set_threads, write_json


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--algo", default="dcpu", help="a DCPU spec, e.g. dcpu:gradient_steps=50")
    parser.add_argument("--steps", type=int, default=1000, help="real env steps after learning starts")
    parser.add_argument("--seed", type=int, default=0)
    add_threads_argument(parser)
    parser.add_argument("--top-ops", type=int, default=12)
    parser.add_argument("--out", type=Path, default=None, help="default: benchmarks/results/profile_<env>.json")
    args = parser.parse_args(argv)
    set_threads(args.threads)
    model, source = dcpu_model(args.algo, args.env, args.steps, args.seed)
    model.learn(model.learning_starts)  # random steps, no iteration yet
    model.timings.clear()
    updates_before = model._n_updates
    start = time.perf_counter()
    model.learn(args.steps, reset_num_timesteps=False)
    total = time.perf_counter() - start
    iterations = (model._n_updates - updates_before) // max(model.gradient_steps, 1)
    parts = {part: seconds / iterations for part, seconds in model.timings.items()}
    parts["acting and SB3 bookkeeping"] = total / iterations - sum(parts.values())

    # One more iteration under torch.profiler: which operators dominate.
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        model.train(gradient_steps=model.gradient_steps, batch_size=model.batch_size)
    ops = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)[: args.top_ops]
    result = {
        "kind": "profile",
        **run_info("benchmarks.iteration_profile", argv),
        "env": args.env,
        "algo": args.algo,
        "seed": args.seed,
        "hyperparameter_source": source,
        "steps": args.steps,
        "transitions": model.learning_starts,
        "iterations": iterations,
        "steps_per_iteration": args.steps / iterations,
        "seconds_per_iteration": total / iterations,
        "parts_per_iteration": parts,
        "top_ops": [{"op": e.key, "self_ms": e.self_cpu_time_total / 1e3, "calls": e.count} for e in ops],
    }
    out = args.out or RESULTS / f"profile_{args.env}.json"
    write_json(out, result)
    for part, seconds in parts.items():
        print(f"{part}: {seconds:.3f} s per iteration ({seconds / result['seconds_per_iteration']:.0%})")
    return result


if __name__ == "__main__":
    main()
