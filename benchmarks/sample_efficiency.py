"""Learning curves against real env steps and wall-clock time: DCPU, its variants and SAC side by side.

``python -m benchmarks.sample_efficiency --env Pendulum-v1 --algos dcpu sac:steps=10000 --seeds 0 1 2``
(or ``--config benchmarks/experiments/<experiment>.yml``: the same options in a file, which
flags beside it override) runs every (algorithm, seed) pair on this machine, evaluates each
run every ``--eval-freq`` real steps with a fixed protocol, and writes
``benchmarks/results/<experiment>.json`` and ``<experiment>.png``. The protocol, fixed
before any run: the deterministic policy, ``--eval-episodes`` episodes whose resets are seeded 10_000,
10_001, ... (the same episodes for every algorithm and seed), on an env separate from the
training env. Wall-clock time is training time: the time spent in evaluations is subtracted.
A uniformly random policy is evaluated on the same episodes. A DCPU run's record also
summarizes its trust regions (:func:`benchmarks.trust_region.summarize`, per procedure): how
often the policy handed on went past eta, and how often an active trust region ended in band.

Every run is pinned to one core (``--workers 2`` runs two at a time, each on its own core; one
worker pins itself to the idlest core it may use; a worker ends when the process that started
it is killed, so that stopping a benchmark frees its cores) with ``--threads`` torch threads;
the JSON records which. ``--append`` adds runs to an existing experiment
file (a run with the same label and seed is replaced), so that an experiment can be grown;
it refuses a file whose runs are of another code version
(:func:`benchmarks.common.code_version`), so that a file's figures come from one code.

``--checkpoint-dir DIR`` saves each run every ``--checkpoint-freq`` steps (the model, its
replay buffer and the evaluation curve so far; :class:`Checkpoint`), and ``--resume``
continues every run from its checkpoint: a run longer than a sitting is stopped (or
killed) and continued later, losing at most one checkpoint interval. It refuses a
checkpoint of another code version or protocol, so that the result file's commit and
protocol are every sitting's. A resumed run restarts the episode it was in and draws new
random numbers, so it is not bit for bit the run it would have been
(``benchmarks.resume_drift`` measures by how much); its record lists the steps it was
resumed at (``resumed_at``). Saving is off the training clock, as evaluations are.
"""

import argparse
import contextlib
import copy
import functools
import hashlib
import json
import multiprocessing
import os
import shutil
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

import sb3_dcpu.envs  # noqa: F401 (registers the sb3_dcpu/ task ids)
from benchmarks.algos import AlgoSpec, hyperparameters
from benchmarks.common import (
    RESULTS,
    add_config_argument,
    add_threads_argument,
    counted,
    parse_with_config,
    pyplot,
    refuse_fresh_start,
    replace_atomically,
    run_info,
    set_threads,
    write_json,
)
from benchmarks.protocol import Curve, eval_protocol, make_env, random_return, run_record
from benchmarks.trust_region import record_handed_on
from benchmarks.trust_region import summarize as summarize_handed_on
from sb3_dcpu import DCPU


class EvalEvery(Curve, BaseCallback):
    """
    SB3's callback of the :class:`~benchmarks.protocol.Curve` of a run: an evaluation every
    ``freq`` real steps, and a checkpoint every ``checkpoint.freq``.

    :param make_env: Makes the evaluation env.
    :param freq: Real steps between evaluations.
    :param episodes: Episodes per evaluation.
    :param predict_kwargs: Given to ``predict`` besides ``deterministic=True`` (the planner's flag).
    :param tag: What the printed points start with.
    :param checkpoint: Where the run is saved, if it is.

    ``handed_on`` holds a DCPU run's trust-region records (:func:`benchmarks.trust_region.record_handed_on`),
    saved with the curve so that a resumed run's summary covers all its iterations.
    """

    def __init__(
        self,
        make_env: Any,
        freq: int,
        episodes: int,
        predict_kwargs: dict[str, Any] | None = None,
        tag: str = "",
        checkpoint: "Checkpoint | None" = None,
    ) -> None:
        BaseCallback.__init__(self)
        Curve.__init__(self, make_env(), episodes, tag)
        self.predict_kwargs = predict_kwargs or {}
        self.freq = freq
        self.checkpoint = checkpoint
        self.handed_on: dict[str, list[dict[str, Any]]] | None = None

    def _on_training_start(self) -> None:
        self.start_clock()
        if not self.points:  # a resumed run has its evaluation at this step already
            self._evaluate()

    def _on_step(self) -> bool:
        if self.num_timesteps % self.freq == 0:
            self._evaluate()
        return True

    # Saved where SB3 has stored the last step's transition and taken the training step due
    # there (not in _on_step, which runs before both), so that a resumed run loses neither.
    def _on_rollout_start(self) -> None:
        self._save_if_due()

    def _on_training_end(self) -> None:
        self._save_if_due()

    def _save_if_due(self) -> None:
        if self.checkpoint is not None and self.num_timesteps >= self.checkpoint.next_save:
            self.checkpoint.save(self.model, self)

    def _evaluate(self) -> None:
        # Before the first model fit a planner has nothing to plan with: the policy acts.
        fitted = getattr(getattr(self.model, "dynamics", None), "fitted", True)
        kwargs = self.predict_kwargs if bool(fitted) else {}
        # The planner's seconds and steps while it evaluates are not the run's (its record's timings).
        accounts = {
            name: copy.deepcopy(getattr(self.model, name))
            for name in ("timings", "planner_steps")
            if hasattr(self.model, name)
        }
        self.evaluate(lambda obs: self.model.predict(obs, deterministic=True, **kwargs)[0], self.num_timesteps)
        for name, value in accounts.items():
            setattr(self.model, name, value)


# What a saved run must be resumed with (its code version too): its result file records one of each.
RESUME_SETTINGS = ("code_version", "env", "max_episode_steps", "eval_freq", "eval_episodes")


class Checkpoint:
    """
    Where one run is saved. Each save writes ``model.zip`` and ``replay_buffer.pkl`` into a
    folder of its own (``step_<N>/``), then ``curve.json`` (the points, the seconds so far,
    the settings and which folder holds the run), atomically, then deletes the older folders:
    a kill at any moment leaves ``curve.json`` naming a whole save, so a run loses at most one
    interval.

    A run resumes only at the code version and with the settings that saved it (env, episode
    horizon, evaluation protocol), since the result file records one of each.

    :param folder: The run's own folder.
    :param freq: Real steps between saves.
    :param settings: What the run must be resumed with: the code version
        (:func:`benchmarks.common.code_version`) and the protocol's options.
    """

    def __init__(self, folder: Path, freq: int, settings: dict[str, Any]) -> None:
        self.folder = folder
        self.freq = freq
        self.settings = settings
        self.saved_at = 0
        self.resumed_at: list[int] = []
        """The steps this run was resumed at, over every sitting."""

    @property
    def next_save(self) -> int:
        """The first step of the next interval: a rollout can end past a multiple of ``freq``."""
        return (self.saved_at // self.freq + 1) * self.freq

    @classmethod
    def for_job(cls, job: dict[str, Any]) -> "Checkpoint | None":
        if job.get("checkpoint_dir") is None:
            return None
        # A spec can hold any character: the folder is named by its digest.
        digest = hashlib.sha1(job["spec"].encode()).hexdigest()[:12]
        settings = {key: job[key] for key in RESUME_SETTINGS}
        return cls(Path(job["checkpoint_dir"]) / f"{digest}_seed{job['seed']}", job["checkpoint_freq"], settings)

    def refuse_to_overwrite(self) -> None:
        """Refuse to start afresh where a run is saved (:func:`benchmarks.common.refuse_fresh_start`)."""
        refuse_fresh_start(self.folder, ("curve.json",))

    def check(self) -> None:
        """Refuse a saved run of another code version (or of one not recorded), or of other settings."""
        path = self.folder / "curve.json"
        if not path.exists():
            return
        curve = json.loads(path.read_text())
        if "settings" not in curve:
            raise ValueError(
                f"{self.folder} is a checkpoint of an earlier layout (code version {curve.get('code_version')}): "
                "resume it from the checkout that started it, or delete the folder to start that run afresh."
            )
        saved = curve["settings"]
        version, saved_version = self.settings["code_version"], saved.get("code_version")
        if saved_version is None or saved_version != version:
            raise ValueError(
                f"{self.folder} was saved by code version {saved_version or 'not recorded'}, this checkout is code version "
                f"{version or 'unknown (not a git checkout)'}: resume it from the checkout that started it "
                f"(git worktree add --detach DIR <its commit>), or delete the folder to start that run afresh."
            )
        changed = sorted(key for key in RESUME_SETTINGS if saved.get(key) != self.settings[key])
        if changed:
            raise ValueError(
                f"{self.folder} was saved with other {', '.join(changed)} ("
                + ", ".join(f"{key}={saved.get(key)!r}" for key in changed)
                + "): resume it with the options it was started with, or delete the folder to start that run afresh."
            )

    def save(self, model: BaseAlgorithm, evaluator: "EvalEvery") -> None:
        started = time.perf_counter()
        steps = int(model.num_timesteps)
        folder = self.folder / f"step_{steps}"
        folder.mkdir(parents=True, exist_ok=True)
        model.save(folder / "model.zip")
        model.save_replay_buffer(folder / "replay_buffer.pkl")
        evaluator.exclude(time.perf_counter() - started)
        curve = {
            "steps": steps,
            "folder": folder.name,
            "settings": self.settings,
            "resumed_at": self.resumed_at,
            **evaluator.curve_state(),
            "handed_on": evaluator.handed_on,
        }
        replace_atomically(self.folder / "curve.json", lambda tmp: tmp.write_text(json.dumps(curve)))
        for old in self.folder.glob("step_*"):
            if old != folder:
                shutil.rmtree(old)
        self.saved_at = steps

    def restore(self, algo_class: type[BaseAlgorithm], env: gym.Env, evaluator: "EvalEvery") -> BaseAlgorithm | None:
        """The saved model with its replay buffer, the evaluator back at its saved curve; ``None`` if nothing is saved."""
        path = self.folder / "curve.json"
        if not path.exists():
            return None
        self.check()
        curve = json.loads(path.read_text())
        folder = self.folder / curve["folder"]
        model = algo_class.load(folder / "model.zip", env=env)
        model.load_replay_buffer(folder / "replay_buffer.pkl")
        if model.num_timesteps != curve["steps"]:
            raise ValueError(f"{folder}: the model is at {model.num_timesteps} steps, its curve at {curve['steps']}.")
        evaluator.restore_curve(curve)
        self.saved_at = curve["steps"]
        self.resumed_at = [*curve["resumed_at"], curve["steps"]]
        evaluator.handed_on = curve.get("handed_on")
        return model


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """Train one (algorithm, seed) pair with periodic evaluations; return its record."""
    set_threads(job["threads"])
    spec = AlgoSpec.parse(job["spec"])
    budget = spec.steps or job["steps"]
    algo_class, kwargs, source = hyperparameters(spec, job["env"], budget)
    make = functools.partial(make_env, job["env"], job["max_episode_steps"])
    checkpoint = Checkpoint.for_job(job)
    evaluator = EvalEvery(
        make,
        job["eval_freq"],
        job["eval_episodes"],
        {"use_planner": True} if spec.eval_planner else None,
        tag=f"{spec.label} seed {job['seed']}",
        checkpoint=checkpoint,
    )
    model = checkpoint.restore(algo_class, make(), evaluator) if checkpoint and job.get("resume") else None
    if model is None:
        model = algo_class("MlpPolicy", make(), seed=job["seed"], **kwargs)
    else:
        print(f"{spec.label} seed {job['seed']}: resumed at {model.num_timesteps} steps", flush=True)
    if isinstance(model, DCPU):
        earlier = evaluator.handed_on or {}
        evaluator.handed_on = record_handed_on(model)
        for name, rows in evaluator.handed_on.items():
            rows[:0] = earlier.get(name, [])
    remaining = budget - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=evaluator, reset_num_timesteps=False)
    else:  # restored at its budget: the callback is not SB3's here, and the clock resumes for a last point
        evaluator.init_callback(model)
        evaluator.num_timesteps = model.num_timesteps
        evaluator.start_clock()
    if evaluator.points[-1]["steps"] != model.num_timesteps:  # the last point at the end of the budget
        evaluator._evaluate()
    record = run_record(spec.label, algo_class.__name__, job["seed"], evaluator.points, kwargs, source, th.get_num_threads())
    if checkpoint is not None:
        record["resumed_at"] = checkpoint.resumed_at
    timings = getattr(model, "timings", None)
    if timings:
        record["timings"] = dict(timings)
    if evaluator.handed_on is not None:
        record["trust_region"] = {name: summarize_handed_on(rows) for name, rows in evaluator.handed_on.items()}
    last = evaluator.points[-1]
    print(
        f"{spec.label} seed {job['seed']}: return {last['return']:.1f} after {last['steps']} steps, "
        f"{record['train_seconds']:.0f} s",
        flush=True,
    )
    return record


@contextlib.contextmanager
def one_core() -> Iterator[None]:
    """
    This process on one core, as a worker is on its own (no second core for a background fit):
    the idlest of the cores it may use, so that two invocations started side by side do not
    share one.
    """
    if not hasattr(os, "sched_setaffinity"):
        yield
        return
    allowed = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {idlest_core(allowed)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, allowed)


def idlest_core(cores: set[int], seconds: float = 0.5) -> int:
    """The core of ``cores`` that was busy least over ``seconds`` (Linux's ``/proc/stat``; else the lowest)."""

    def busy_and_total() -> dict[int, tuple[int, int]]:
        counters = {}
        for line in Path("/proc/stat").read_text().splitlines():
            name, *fields = line.split()
            if name.startswith("cpu") and name[3:].isdigit() and int(name[3:]) in cores:
                ticks = [int(value) for value in fields]
                idle = ticks[3] + (ticks[4] if len(ticks) > 4 else 0)  # idle and iowait
                counters[int(name[3:])] = (sum(ticks) - idle, sum(ticks))
        return counters

    try:
        before = busy_and_total()
        time.sleep(seconds)
        after = busy_and_total()
    except (OSError, ValueError, IndexError):
        return min(cores)
    load = {
        core: (after[core][0] - before[core][0]) / max(after[core][1] - before[core][1], 1) for core in after if core in before
    }
    return min(sorted(load), key=load.__getitem__) if load else min(cores)


def _pin_to_core(cores: Any) -> None:
    # Each worker takes one core of its own, so that parallel runs do not share one.
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cores.get()})
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()


def _exit_with_parent(parent: int, poll_seconds: float = 1.0) -> None:
    """
    End this worker once ``parent`` is gone: a pool's workers outlive a killed parent, and
    would go on taking the cores of the next runs. Its last checkpoint is whole (saves are
    atomic), so ``--resume`` continues it.
    """
    while os.getppid() == parent:
        time.sleep(poll_seconds)
    os._exit(1)


def time_unit(result: dict[str, Any]) -> tuple[float, str]:
    """Seconds per unit and the unit name of the wall-clock axis: hours once a run takes more than two."""
    longest = max(run["points"][-1]["train_seconds"] for run in result["runs"])
    return (3600.0, "hours") if longest > 7200 else (1.0, "seconds")


def plot(result: dict[str, Any], path: Path) -> Path:
    """Mean and min-max band over seeds, against real env steps and against training time (hours past two)."""
    plt = pyplot()
    labels = list(dict.fromkeys(run["label"] for run in result["runs"]))
    # The legend goes below both plots, one line per curve: the specs are too long to sit beside them.
    legend_height = 0.16 * (len(labels) + 1)
    fig, (by_steps, by_time) = plt.subplots(1, 2, figsize=(11, 4 + legend_height))
    colors = plt.get_cmap("tab10" if len(labels) <= 10 else "tab20")
    scale, unit = time_unit(result)
    for index, label in enumerate(labels):
        runs = [run for run in result["runs"] if run["label"] == label]
        n = min(len(run["points"]) for run in runs)
        returns = np.array([[p["return"] for p in run["points"][:n]] for run in runs])
        steps = np.array([p["steps"] for p in runs[0]["points"][:n]])
        seconds = np.array([[p["train_seconds"] for p in run["points"][:n]] for run in runs]).mean(axis=0) / scale
        name = f"{label} ({counted(len(runs), 'seed')})"
        for ax, x in ((by_steps, steps), (by_time, seconds)):
            color = colors(index)
            ax.plot(x, returns.mean(axis=0), label=name, color=color)
            ax.fill_between(x, returns.min(axis=0), returns.max(axis=0), color=color, alpha=0.2)
    for ax, xlabel in ((by_steps, "real env steps"), (by_time, f"training wall-clock {unit} (mean over seeds)")):
        if result.get("threshold") is not None:
            ax.axhline(result["threshold"], color="gray", linestyle="--", linewidth=1)
        ax.axhline(result["random_return"], color="black", linestyle=":", linewidth=1, label="random policy")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"eval return ({result['protocol']['eval_episodes']} episodes)")
    fig.legend(*by_steps.get_legend_handles_labels(), loc="lower left", fontsize=7, frameon=False)
    fig.suptitle(f"{result['env']}: mean and min-max over seeds")
    fig.tight_layout(rect=(0, (legend_height + 0.1) / (4 + legend_height), 1, 1))
    fig.savefig(path, dpi=90, bbox_inches="tight")  # the longest spec may reach past the figure
    plt.close(fig)
    return path


def appendable(
    path: Path, env_id: str, max_episode_steps: int | None, protocol: dict[str, Any], version: str | None
) -> dict[str, Any] | None:
    """
    The result file at ``path`` to add runs to (``None`` if there is none yet), refused unless
    its runs share the new runs' env, episode horizon, evaluation protocol and code version:
    one file holds one experiment at one version of the code.

    :param path: The result file.
    :param env_id: The new runs' env.
    :param max_episode_steps: Their episode horizon (``None``: the env's own).
    :param protocol: The new runs' evaluation protocol.
    :param version: The code version of this checkout (:func:`benchmarks.common.code_version`).
    """
    if not path.exists():
        return None
    previous = json.loads(path.read_text())
    if previous["env"] != env_id or previous["protocol"] != protocol:
        raise ValueError(f"{path} holds another env or eval protocol: use another --experiment name.")
    if previous.get("max_episode_steps") != max_episode_steps:
        raise ValueError(
            f"{path} holds runs with --max-episode-steps {previous.get('max_episode_steps')}, not {max_episode_steps}: "
            "use that horizon, or another --experiment name."
        )
    versions = sorted({invocation.get("code_version") or "not recorded" for invocation in previous["invocations"]})
    if version is None or versions != [version]:
        raise ValueError(
            f"{path} holds runs of code version {', '.join(versions)}, this checkout is code version "
            f"{version or 'unknown (not a git checkout)'}: one file holds one version's runs. Use a new --experiment "
            f"name, or delete {path} to run the experiment afresh at this version."
        )
    return previous


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, dict[str, Any] | None]:
    """
    The command's options and, with ``--config``, that file's content.

    :param argv: The command line (default: this process's arguments).
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_config_argument(parser)
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--algos", nargs="+", default=["dcpu", "sac"], help="specs, see benchmarks/algos.py")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=3000, help="real env steps per run unless a spec sets steps=")
    parser.add_argument("--eval-freq", type=int, default=250)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--max-episode-steps", type=int, default=None, help="horizon (Pusher-v5: 150 as in the paper)")
    parser.add_argument("--threshold", type=float, default=None, help="return the report counts steps and seconds to")
    parser.add_argument("--experiment", default=None, help="result file name (default: the env id)")
    parser.add_argument("--workers", type=int, default=1, help="runs at a time, each pinned to one core")
    add_threads_argument(parser, per=" per run")
    parser.add_argument("--append", action="store_true", help="add the runs to an existing result file")
    parser.add_argument("--out-dir", type=Path, default=RESULTS)
    parser.add_argument("--checkpoint-dir", type=Path, default=None, help="save every run here, for --resume")
    parser.add_argument("--checkpoint-freq", type=int, default=5000, help="real steps between saves")
    parser.add_argument("--resume", action="store_true", help="continue each run from its checkpoint")
    args, config = parse_with_config(parser, argv)
    if args.resume and args.checkpoint_dir is None:
        parser.error("--resume needs --checkpoint-dir, the folder the runs were saved in")
    if args.checkpoint_dir is not None and (args.checkpoint_freq < 1 or args.checkpoint_freq % args.eval_freq):
        parser.error(f"--checkpoint-freq={args.checkpoint_freq} must be a positive multiple of --eval-freq={args.eval_freq}")
    return args, config


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args, config = parse_args(argv)
    # Taken before the runs: the code they ran is the checkout's at this moment.
    invocation = {
        **run_info("benchmarks.sample_efficiency", argv),
        "config": config,
        "workers": args.workers,
        "threads": args.threads,
    }
    for spec in args.algos:
        AlgoSpec.parse(spec)  # a typo fails here, before hours of runs
    experiment = args.experiment or args.env
    path = args.out_dir / f"{experiment}.json"
    protocol = eval_protocol(args.eval_freq, args.eval_episodes)
    if args.append:  # refused here, not after hours of runs
        appendable(path, args.env, args.max_episode_steps, protocol, invocation["code_version"])
    jobs = [
        {
            "spec": spec,
            "seed": seed,
            "env": args.env,
            "steps": args.steps,
            "eval_freq": args.eval_freq,
            "eval_episodes": args.eval_episodes,
            "max_episode_steps": args.max_episode_steps,
            "threads": args.threads,
            "checkpoint_dir": None if args.checkpoint_dir is None else str(args.checkpoint_dir / experiment),
            "checkpoint_freq": args.checkpoint_freq,
            "resume": args.resume,
            "code_version": invocation["code_version"],
        }
        for seed in args.seeds
        for spec in args.algos
    ]
    for job in jobs:  # refused here, not after hours of other runs
        checkpoint = Checkpoint.for_job(job)
        if checkpoint is not None and args.resume:
            checkpoint.check()
        elif checkpoint is not None:
            checkpoint.refuse_to_overwrite()
    if args.workers > 1:
        context = multiprocessing.get_context("spawn")
        cores = context.Manager().Queue()
        available = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(args.workers))
        for worker in range(args.workers):  # more workers than cores share them round-robin
            cores.put(available[worker % len(available)])
        with ProcessPoolExecutor(args.workers, context, initializer=_pin_to_core, initargs=(cores,)) as pool:
            runs = list(pool.map(run_one, jobs))
    else:
        with one_core():
            runs = [run_one(job) for job in jobs]

    result: dict[str, Any] = {
        "kind": "sample_efficiency",
        "experiment": experiment,
        "env": args.env,
        "max_episode_steps": args.max_episode_steps,
        "threshold": args.threshold,
        "protocol": protocol,
        "random_return": random_return(args.env, args.max_episode_steps, args.eval_episodes),
        "invocations": [],
        "runs": [],
    }
    # Read again: another sitting may have added runs meanwhile.
    previous = (
        appendable(path, args.env, args.max_episode_steps, protocol, invocation["code_version"]) if args.append else None
    )
    if previous is not None:
        new = {(run["label"], run["seed"]) for run in runs}
        result["invocations"] = previous["invocations"]
        result["runs"] = [run for run in previous["runs"] if (run["label"], run["seed"]) not in new]
        result["threshold"] = args.threshold if args.threshold is not None else previous["threshold"]
    result["invocations"].append(invocation)
    for run in runs:
        run["invocation"] = len(result["invocations"]) - 1
    result["runs"] += runs
    write_json(path, result)
    plot(result, path.with_suffix(".png"))
    print(f"wrote {path} and {path.with_suffix('.png')}")
    return result


if __name__ == "__main__":
    main()
