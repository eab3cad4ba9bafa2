"""The README's main job, ``python -m sb3_dcpu``, over several seeds: its training time and final return.

``python -m benchmarks.main_job --seeds 0 1 2 3 4`` (``--env``, ``--timesteps``, ``--stop-at``,
``--check-episodes``: as the job's)
runs the job once per seed in this process, exactly as a user's command does (its zoo entry,
its one torch thread, its evaluation), and writes ``benchmarks/results/main_job_<env>.json``
with the hyperparameters the job ran with and each seed's training seconds, evaluation and
wall-clock seconds of the whole job; the report gives the medians and ranges, and how many
seeds reach ``--threshold``. Whether the model fits in a background thread depends on the
cores the process may use, and its seconds on what else the machine is running, so the result
records both: the cores, and the load average when each seed starts.
"""

import argparse
import os
import time
from pathlib import Path
from typing import Any

from benchmarks.common import RESULTS, add_config_argument, parse_with_config, run_info, write_json
from benchmarks.report import main_job_table
from sb3_dcpu.__main__ import main as main_job


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, dict[str, Any] | None]:
    """
    The command's options and, with ``--config``, that file's content.

    :param argv: The command line (default: this process's arguments).
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_config_argument(parser)
    parser.add_argument("--env", default=None, help="the job's --env (default: the job's)")
    parser.add_argument("--timesteps", type=int, default=None, help="the job's --timesteps (default: the job's)")
    parser.add_argument("--stop-at", default=None, help="the job's --stop-at (default: the job's)")
    parser.add_argument("--check-episodes", type=int, default=None, help="the job's --check-episodes (default: the job's)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--threshold", type=float, default=-200.0, help="the return the table counts seeds at or above")
    parser.add_argument("--out", type=Path, default=None, help="default: benchmarks/results/main_job_<env>.json")
    return parse_with_config(parser, argv)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args, config = parse_args(argv)
    info = {**run_info("benchmarks.main_job", argv), "config": config}  # before the runs: the code they ran
    chosen = {
        "--env": args.env,
        "--timesteps": args.timesteps,
        "--stop-at": args.stop_at,
        "--check-episodes": args.check_episodes,
    }
    options = [f"{flag}={value}" for flag, value in chosen.items() if value is not None]
    runs = []
    for seed in args.seeds:
        load = os.getloadavg()[0]  # the processes beside this one, which share its cores
        start = time.perf_counter()
        run = main_job([*options, "--seed", str(seed)])
        runs.append({**run, "job_seconds": time.perf_counter() - start, "load_average": load})
    env = runs[0]["env"]
    result = {
        "kind": "main_job",
        "env": env,
        "timesteps": runs[0]["timesteps"],
        "seeds": args.seeds,
        "threshold": args.threshold,
        "cores": len(os.sched_getaffinity(0)),
        "runs": runs,
        **info,
    }
    write_json(args.out or RESULTS / f"main_job_{env}.json", result)
    print(main_job_table(result))
    return result


if __name__ == "__main__":
    main()
