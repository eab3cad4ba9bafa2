"""The benchmark code on tiny budgets: it runs, writes valid JSON, the report reads it, the plots are PNGs."""

import ast
import hashlib
import importlib
import inspect
import itertools
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl

from benchmarks import (
    carry,
    common,
    curves,
    fingerprint,
    goals,
    iteration_profile,
    main_job,
    mbrl_mbpo,
    memory,
    micro,
    per_second,
    protocol,
    report,
    resume_drift,
    sample_efficiency,
    saturation,
    step_cost,
    trust_region,
)
from benchmarks.algos import AlgoSpec, hyperparameters, system_name
from benchmarks.common import EXPERIMENTS, RESULTS, ROOT, counted
from benchmarks.headline import headline_plot, headline_table
from sb3_dcpu import DCPU
from sb3_dcpu.__main__ import hyperparameters as job_hyperparameters
from sb3_dcpu.dynamics import trainer

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
TINY_DCPU = (
    "learning_starts=50,gradient_steps=2,batch_size=16,model_kwargs={'ensemble_size':2,'max_epochs':2},rollout_batch_size=16"
)


def test_spec_parsing() -> None:
    spec = AlgoSpec.parse("greedy:gradient_steps=50,eta1=None,steps=3000")
    assert (spec.name, spec.overrides, spec.steps) == ("greedy", {"gradient_steps": 50, "eta1": None}, 3000)
    spec = AlgoSpec.parse("dcpu:policy_kwargs={'net_arch':[64, 64]},gradient_steps=(1, 2),steps=10")
    assert spec.overrides == {"policy_kwargs": {"net_arch": [64, 64]}, "gradient_steps": (1, 2)} and spec.steps == 10
    algo_class, kwargs, source = hyperparameters(AlgoSpec.parse("eta2-adaptive"), "Pendulum-v1", 1000)
    assert algo_class is DCPU and kwargs["eta2"] == "adaptive" and "dcpu.yml" in source
    _, kwargs, source = hyperparameters(AlgoSpec.parse("sac"), "Pendulum-v1", 1000)
    assert kwargs["learning_rate"] == 1e-3 and "rl-zoo3" in source  # the zoo's Pendulum entry
    _, kwargs, source = hyperparameters(AlgoSpec.parse("sac"), "InvertedPendulum-v5", 20_000)
    assert kwargs == {"learning_starts": 1000} and "no rl-zoo3 entry" in source
    for variant in ("greedy", "psrl", "ofu", "local-only", "conservative-only"):  # each builds a model
        algo_class, kwargs, _ = hyperparameters(AlgoSpec.parse(variant), "Pendulum-v1", 1000)
        algo_class("MlpPolicy", "Pendulum-v1", **kwargs, _init_setup_model=False)
    _, dcpu, _ = hyperparameters(AlgoSpec.parse("dcpu"), "Pendulum-v1", 1000)
    assert (dcpu["train_freq"], dcpu["gradient_steps"], dcpu["rollout_batch_size"]) == (50, 100, 500)  # the zoo entry's
    for variant in ("greedy", "local-only"):  # equal compute: twice DCPU's updates and rollouts per procedure
        _, kwargs, _ = hyperparameters(AlgoSpec.parse(variant), "Pendulum-v1", 1000)
        assert (kwargs["train_freq"], kwargs["gradient_steps"], kwargs["rollout_batch_size"]) == (50, 200, 1000)
    _, kwargs, _ = hyperparameters(AlgoSpec.parse("dcpu:model_kwargs={'max_epochs':50}"), "Pendulum-v1", 1000)
    entry = {"hidden_sizes": [128, 128, 128], "ensemble_size": 5, "background": False, "fit_steps": 100}
    assert kwargs["model_kwargs"] == {**entry, "max_epochs": 50}  # entry by entry
    _, kwargs, _ = hyperparameters(AlgoSpec.parse("eta2-none"), "Pendulum-v1", 1000)
    assert kwargs["gradient_steps"] == dcpu["gradient_steps"]  # two procedures, as DCPU
    _, kwargs, _ = hyperparameters(AlgoSpec.parse("mbpo-like"), "Pendulum-v1", 1000)
    assert (kwargs["exploration"], kwargs["gradient_steps"], kwargs["real_ratio"]) == ("greedy", 1000, 0.05)
    for peer, algo in (("tqc", "TQC"), ("crossq", "CrossQ")):
        algo_class, kwargs, source = hyperparameters(AlgoSpec.parse(peer), "Pendulum-v1", 1000)
        assert algo_class.__name__ == algo and f"hyperparams/{peer}.yml[Pendulum-v1]" in source
        algo_class, kwargs, source = hyperparameters(AlgoSpec.parse(peer), "InvertedPendulum-v5", 1000)
        assert kwargs == {"learning_starts": 1000} and "sb3-contrib defaults" in source
    with pytest.raises(ValueError, match="Unknown algorithm 'dcpo'"):
        AlgoSpec.parse("dcpo")
    with pytest.raises(ValueError, match="not key=value"):
        AlgoSpec.parse("dcpu:gradient_steps")


@pytest.mark.parametrize("workers", [1, 2])
def test_sample_efficiency_writes_results_the_report_reads(
    tmp_path: Path, workers: int, capfd: pytest.CaptureFixture[str]
) -> None:
    def argv(*seeds: str) -> list[str]:
        return [
            "--env",
            "Pendulum-v1",
            "--algos",
            "sac:learning_starts=50,batch_size=16",
            f"dcpu:{TINY_DCPU}",
            "--seeds",
            *seeds,
            "--steps",
            "100",
            "--eval-freq",
            "50",
            "--eval-episodes",
            "1",
            "--threshold=-1e9",
            "--out-dir",
            str(tmp_path),
            "--experiment",
            "tiny",
            "--workers",
            str(workers),
            "--threads",
            "1",
        ]

    sample_efficiency.main(argv("0", "1"))
    # Each evaluation is printed when it is measured, by the worker processes too.
    printed = capfd.readouterr().out
    for seed, steps in itertools.product((0, 1), (0, 50, 100)):
        line = rf"^{re.escape('sac:learning_starts=50,batch_size=16')} seed {seed}: return \S+ at {steps} steps, "
        assert re.search(line, printed, re.MULTILINE), printed
    result = json.loads((tmp_path / "tiny.json").read_text())
    assert result["kind"] == "sample_efficiency" and result["protocol"]["eval_seeds"] == [10_000]
    assert "--workers" in result["invocations"][0]["command"]
    assert sorted((run["label"].partition(":")[0], run["seed"]) for run in result["runs"]) == [
        ("dcpu", 0),
        ("dcpu", 1),
        ("sac", 0),
        ("sac", 1),
    ]
    for run in result["runs"]:
        assert [p["steps"] for p in run["points"]] == [0, 50, 100]
        assert all(p["train_seconds"] >= 0 for p in run["points"]) and run["torch_threads"] == 1
        if workers == 2:
            assert len(run["cpu_affinity"]) == 1  # pinned to one core
    dcpu_run = next(run for run in result["runs"] if run["algo"] == "DCPU")
    assert "model_fit" in dcpu_run["timings"]
    # Each constrained procedure's trust region, summarized per run (SAC's records have none).
    for summary in dcpu_run["trust_region"].values():
        assert summary["constrained"] == summary["iterations"] > 0 and summary["over_eta"] == 0
    assert all("trust_region" not in run for run in result["runs"] if run["algo"] == "SAC")
    assert (tmp_path / "tiny.png").read_bytes()[:8] == PNG_SIGNATURE

    table = report.report(tmp_path)
    # Every run passes a threshold of -1e9 at its first evaluation: 0 steps.
    assert "`sac:learning_starts=50,batch_size=16`" in table and "| 0 1 | 100 | 0 [0–0] |" in table
    sac_row = next(line for line in table.splitlines() if line.startswith("| `sac:"))
    assert "policies past η (local / executed)" in table and sac_row.endswith("| – | – |")
    assert "in brackets, of those the acceptance rule did not cut" in table  # the runs recorded that share

    # --append replaces a (label, seed) pair and keeps the others; this time the options are an
    # experiment file, with the seeds, the output folder and the workers given beside it.
    config = tmp_path / "tiny.yml"
    options = dict(
        env="Pendulum-v1",
        algos=["sac:learning_starts=50,batch_size=16", f"dcpu:{TINY_DCPU}"],
        seeds=[7], steps=100, eval_freq=50, eval_episodes=1, threshold=-1e9, experiment="tiny", threads=1, append=True,
    )  # fmt: skip
    config.write_text(yaml.safe_dump(options))
    sample_efficiency.main(["--config", str(config), "--seeds", "1", "--out-dir", str(tmp_path), "--workers", str(workers)])
    appended = json.loads((tmp_path / "tiny.json").read_text())
    assert len(appended["runs"]) == 4 and len(appended["invocations"]) == 2
    assert {run["invocation"] for run in appended["runs"] if run["seed"] == 1} == {1}
    assert appended["invocations"][1]["config"]["seeds"] == [7] and "--config" in appended["invocations"][1]["command"]
    assert appended["invocations"][0]["config"] is None
    assert appended["invocations"][1]["code_version"] == common.code_version()


@pytest.mark.parametrize(("longest", "unit"), [(7200.0, "seconds"), (7201.0, "hours")])
def test_the_wall_clock_axis_is_in_hours_once_a_run_takes_more_than_two(longest: float, unit: str) -> None:
    runs = [{"points": [{"train_seconds": 0.0}, {"train_seconds": seconds}]} for seconds in (10.0, longest)]
    scale, name = sample_efficiency.time_unit({"runs": runs})
    assert name == unit and longest / scale == (longest / 3600 if unit == "hours" else longest)


def test_an_experiment_file_is_the_command_line_it_names(tmp_path: Path) -> None:
    config = tmp_path / "experiment.yml"
    config.write_text(
        "env: Pendulum-v1\nalgos: [dcpu, 'sac:steps=10']\nseeds: [0, 1]\nthreshold: -200\nmax_episode_steps: null\n"
    )
    args, content = sample_efficiency.parse_args(["--config", str(config)])
    assert (args.env, args.algos, args.seeds, args.threshold) == ("Pendulum-v1", ["dcpu", "sac:steps=10"], [0, 1], -200.0)
    assert args.max_episode_steps is None and args.eval_freq == 250 and content["seeds"] == [0, 1]
    args, _ = sample_efficiency.parse_args(["--config", str(config), "--seeds", "3", "--out-dir", str(tmp_path)])
    assert args.seeds == [3] and args.out_dir == tmp_path and args.algos == ["dcpu", "sac:steps=10"]
    for text, match in (("eval-freq: 10\n", "eval-freq is not an option"), ("- dcpu\n", "not a mapping")):
        config.write_text(text)
        with pytest.raises(ValueError, match=match):
            sample_efficiency.parse_args(["--config", str(config)])


def _configured(result: dict) -> bool:
    """Written by a benchmark that takes ``--config``: mbrl-lib's MBPO runs in a venv of its own and takes none."""
    runners = {invocation["command"].split()[2] for invocation in result.get("invocations", [])}
    return result["kind"] in report.CONFIGURED and runners != {"benchmarks.mbrl_mbpo"}


def test_every_result_file_a_benchmark_can_rerun_has_its_experiment_file() -> None:
    results = {path.stem: json.loads(path.read_text()) for path in RESULTS.glob("*.json")}
    rerunnable = {stem for stem, result in results.items() if _configured(result)}
    assert rerunnable and rerunnable == {path.stem for path in EXPERIMENTS.glob("*.yml")}


@pytest.mark.parametrize("config", sorted(EXPERIMENTS.glob("*.yml")), ids=lambda path: path.stem)
def test_each_experiment_file_reruns_its_table(config: Path) -> None:
    result = json.loads((RESULTS / f"{config.stem}.json").read_text())
    args, _ = importlib.import_module(report.CONFIGURED[result["kind"]]).parse_args(["--config", str(config)])
    assert args.env == result["env"] and args.threads == 1
    if result["kind"] == "sample_efficiency":
        protocol = (args.eval_freq, args.eval_episodes, args.threshold, args.max_episode_steps, args.experiment)
        expected = (result["protocol"]["eval_freq"], result["protocol"]["eval_episodes"], result["threshold"])
        assert protocol == (*expected, result["max_episode_steps"], config.stem)
        assert {run["seed"] for run in result["runs"]} <= set(args.seeds)
        specs, horizon = args.algos, args.max_episode_steps
    else:
        assert (args.algo, args.steps, args.seeds) == (result["algo"], result["steps"], result["seeds"])
        specs, horizon = [args.algo], None
    _build_each(specs, args.env, horizon, args.steps)


@pytest.mark.parametrize("config", sorted((EXPERIMENTS / "planned").glob("*.yml")), ids=lambda path: path.stem)
def test_each_planned_experiment_file_is_runnable_and_has_no_result_yet(config: Path) -> None:
    args, _ = sample_efficiency.parse_args(["--config", str(config)])
    assert args.experiment == config.stem and args.threads == 1
    # Once its first runs land, the file moves up beside the others (and the test above takes it).
    assert not (RESULTS / f"{config.stem}.json").exists()
    _build_each(args.algos, args.env, args.max_episode_steps, args.steps)


def _build_each(specs: list[str], env_id: str, horizon: int | None, steps: int) -> None:
    """Build each spec's model with the code as it is (no networks), as a run of the experiment would."""
    env = gym.make(env_id, max_episode_steps=horizon) if horizon else gym.make(env_id)
    for spec in specs:
        parsed = AlgoSpec.parse(spec)
        algo_class, kwargs, _ = hyperparameters(parsed, env_id, parsed.steps or steps)
        algo_class("MlpPolicy", env, **kwargs, _init_setup_model=False)


@pytest.mark.parametrize("change", ["protocol", "horizon", "code version", "code version not recorded"])
def test_append_refuses_another_protocol_or_code_version(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, change: str) -> None:
    argv = ["--algos", f"dcpu:{TINY_DCPU}", "--seeds", "0", "--steps", "50", "--eval-freq", "50"]
    argv += ["--eval-episodes", "1", "--out-dir", str(tmp_path), "--experiment", "x"]
    sample_efficiency.main(argv)
    path = tmp_path / "x.json"
    if change == "protocol":
        argv[argv.index("--eval-episodes") + 1] = "2"
        match = "another env or eval protocol"
    elif change == "horizon":
        argv += ["--max-episode-steps", "100"]
        match = "with --max-episode-steps None, not 100"
    else:
        result = json.loads(path.read_text())
        recorded = "0" * 40 if change == "code version" else None
        result["invocations"][0]["code_version"] = recorded
        path.write_text(json.dumps(result))
        match = f"code version {recorded or 'not recorded'}, this checkout is code version {common.code_version()}: "
        match += ".* new --experiment name, or delete"

    def run_one(job: dict) -> dict:
        raise AssertionError("the refusal comes before any run")

    monkeypatch.setattr(sample_efficiency, "run_one", run_one)
    with pytest.raises(ValueError, match=match):
        sample_efficiency.main([*argv, "--append"])


@pytest.mark.parametrize(
    "returns, largest, fraction",
    [
        ([-900, -300, -150, -400, -120, -130], 250, 0.4),  # drops after -150 (the first >= -200): 250 and 10
        ([-900, -950, -150, -100], 0, 1 / 3),  # the drop before the threshold counts in the fraction only
        ([-900, -950, -800], math.nan, 0.5),  # never reached
    ],
)
def test_monotonicity_is_the_largest_drop_after_the_threshold_and_the_fraction_that_drop(
    returns: list[float], largest: float, fraction: float
) -> None:
    points = [{"steps": 250 * i, "return": float(value)} for i, value in enumerate(returns)]
    got_largest, got_fraction = curves.monotonicity(points, -200)
    assert (math.isnan(got_largest) and math.isnan(largest)) or got_largest == largest
    assert got_fraction == pytest.approx(fraction)
    first = curves.first_reaching(points, -200)
    assert first is None if math.isnan(largest) else (first["steps"], first["return"]) == (500, -150.0)


def _curve(seconds_per_eval: float, returns: list[float]) -> list[dict[str, float]]:
    return [{"steps": 1000 * i, "return": r, "train_seconds": seconds_per_eval * i} for i, r in enumerate(returns)]


@pytest.mark.parametrize(("seconds", "expected"), [(0, 0), (250, 200), (299, 200), (300, 300), (400, 400), (401, None)])
def test_return_per_second_takes_the_latest_evaluation_by_then_and_no_run_that_ended_sooner(
    seconds: float, expected: float | None
) -> None:
    point = per_second.latest_by(_curve(100, [0, 100, 200, 300, 400]), seconds)
    assert (point is None) if expected is None else point["return"] == expected


def test_the_per_second_table_compares_configurations_at_the_same_seconds() -> None:
    def result(experiment: str, label: str, curves: list[list[dict[str, float]]]) -> dict[str, Any]:
        runs = [{"label": label, "algo": "DCPU", "seed": seed, "points": points} for seed, points in enumerate(curves)]
        return {"experiment": experiment, "env": "HalfCheetah-v5", "runs": runs}

    slow = result("zoo", "dcpu", [_curve(400, [0, 1000, 2000, 3000]), _curve(400, [0, 1200, 2400, 3600])])
    fast = result("lean", "dcpu:gradient_steps=25", [_curve(100, [0, 300, 600, 900, 1000]), _curve(100, [0, 500, 700])])
    table = per_second.per_second_table([slow, fast], [400, 1000])
    rows = {line.split(" | ")[0]: line for line in table.splitlines() if line.startswith("| `")}
    # At 400 s the slow configuration has one evaluation per seed, the fast one four (its second seed ended at 200 s).
    assert "| 1,100 [1,000 – 1,200] (2 of 2) at 1,000 steps |" in rows["| `zoo`"]
    assert "| 1,000 (1 of 2) at 4,000 steps |" in rows["| `lean`"]
    assert rows["| `zoo`"].endswith("| 2,200 [2,000 – 2,400] (2 of 2) at 2,000 steps |")
    assert rows["| `lean`"].endswith("| – (0 of 2 seeds ran this long) |")
    assert [row.split(" | ")[1] for row in rows.values()] == ["DCPU", "DCPU (gradient_steps=25)"]  # named as in the headline
    with pytest.raises(ValueError, match="one env"):
        per_second.per_second_table([slow, {**fast, "env": "Hopper-v5"}], [400])


def test_the_trust_region_summary_judges_the_bisection_on_the_steps_the_acceptance_rule_kept() -> None:
    def row(kl: float, active: bool, cut: int) -> dict[str, Any]:
        return {"eta": 0.1, "kl": kl, "active": active, "acceptance_steps": cut, "fraction": 1.0, "improvement": 0.0}

    # Four active iterations: two kept on the boundary, one kept far inside, one cut by the acceptance rule.
    rows = [row(0.1, True, 0), row(0.099, True, 0), row(0.02, True, 0), row(0.01, True, 3), row(0.03, False, 0)]
    summary = trust_region.summarize(rows)
    assert (summary["active"], summary["active_in_band"], summary["cut_by_acceptance"]) == (4, 0.5, 1)
    assert (summary["active_uncut"], summary["active_uncut_in_band"]) == (3, pytest.approx(2 / 3))
    table = report.trust_region_table(
        {"algo": "dcpu", "env": "Pendulum-v1", "steps": 100, "seeds": [0], "summary": {"local": summary}}
    )
    assert "| local | 5 | 0 | 4 | 50.0% | 66.7% of 3 |" in table
    old = {key: value for key, value in summary.items() if not key.startswith("active_uncut")}
    assert "| 50.0% | not recorded |" in report.trust_region_table(
        {**{"algo": "dcpu", "env": "e", "steps": 1, "seeds": [0]}, "summary": {"local": old}}
    )
    conservative = {"constrained": 0}
    assert (
        report._trust_region_cells([{"trust_region": {"local": summary, "conservative": conservative}}])[0]
        == "0.50 (0.67) / –"
    )
    assert report._trust_region_cells([{"trust_region": {"local": old, "conservative": conservative}}])[0] == "0.50 / –"


def test_the_table_says_what_the_adaptive_eta2_was_along_its_runs() -> None:
    def run(label: str, seed: int, eta2: str, median_eta: float) -> dict[str, Any]:
        summary = {"constrained": 4, "over_eta": 0, "active_in_band": 1.0, "median_eta": median_eta}
        points = [{"steps": n, "return": value, "train_seconds": n / 10} for n, value in ((0, -900.0), (100, -150.0))]
        return {
            "label": label, "seed": seed, "steps": 100, "train_seconds": 10.0, "points": points,
            "hyperparameters": {"eta2": repr(eta2)}, "trust_region": {"local": summary, "conservative": summary},
        }  # fmt: skip

    runs = [run("fixed", seed, 0.1, 0.1) for seed in (0, 1)]
    runs += [run("adaptive", seed, "adaptive", eta) for seed, eta in ((0, 0.004), (1, 0.0115), (2, 0.007))]
    result = {"env": "Pendulum-v1", "experiment": "t", "random_return": -1000.0, "threshold": -200, "runs": runs}
    result["protocol"] = {"eval_freq": 100, "eval_episodes": 1}
    table = report.sample_efficiency_table(result)
    assert "in brackets" not in table  # these runs did not record the share the acceptance rule kept
    line = "`adaptive`: η2 along a run (each run's median) 0.007 [0.004–0.011] over its seeds."
    assert table.endswith(line) and "`fixed`:" not in table


@pytest.mark.parametrize(
    "changed, kept",
    [
        ("sb3_dcpu/dcpu.py", False),
        ("zoo_hyperparams/dcpu.yml", False),
        ("benchmarks/algos.py", False),
        ("sb3_dcpu/new_module.py", False),  # not yet committed, still code
        ("benchmarks/report.py", True),
        ("benchmarks/goals.py", True),
        ("benchmarks/curves.py", True),
        ("benchmarks/README.md", True),
        ("docs/index.md", True),
        ("sb3_dcpu/__pycache__/dcpu.pyc", True),  # ignored
    ],
)
def test_the_code_version_follows_the_code_only(
    tmp_path: Path, tmp_path_factory: pytest.TempPathFactory, changed: str, kept: bool
) -> None:
    files = ["sb3_dcpu/dcpu.py", "zoo_hyperparams/dcpu.yml", "benchmarks/algos.py", "benchmarks/report.py"]
    files += ["benchmarks/README.md", "docs/index.md", ".gitignore"]
    for name in files:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("__pycache__/\n" if name == ".gitignore" else f"{name}\n")
    (tmp_path / "sb3_dcpu" / "zoo").mkdir()
    (tmp_path / "sb3_dcpu" / "zoo" / "dcpu.yml").symlink_to("../../zoo_hyperparams/dcpu.yml")
    git = ["git", "-C", str(tmp_path), "-c", "user.name=test", "-c", "user.email=test@example.com"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "code"], check=True)
    before = common.code_version(tmp_path)
    # A clean checkout's version is its commit's: computed from `git ls-tree -r` as the docstring says.
    tree = subprocess.run(
        [*git, "ls-tree", "-r", "HEAD", "--", "sb3_dcpu", "zoo_hyperparams", "benchmarks/algos.py"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    entries = sorted((path, meta.split()[2]) for meta, path in (line.split("\t") for line in tree.splitlines()))
    assert before == hashlib.sha1("".join(f"{blob} {path}\n" for path, blob in entries).encode()).hexdigest()
    (tmp_path / changed).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / changed).write_text("changed\n")
    assert (common.code_version(tmp_path) == before) == kept
    assert common.code_version(tmp_path_factory.mktemp("not_a_checkout")) is None


def test_step_cost_repeats_each_case_with_the_specs_in_turn_and_reports_the_medians(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = []
    costs = iter([10.0, 30.0, 14.0, 20.0, 12.0, 25.0])  # SAC, DCPU, SAC, DCPU, ...

    def measured(spec: str, env_id: str, transitions: int, steps: int, seed: int) -> dict:
        calls.append(spec)
        ms = next(costs)
        parts = {"model_fit": ms / 2, "acting and SB3 bookkeeping": ms / 2} if spec == "dcpu" else {}
        return {"label": spec, "algo": spec.upper(), "hyperparameter_source": "test", "transitions": transitions,
                "steps": steps, "ms_per_step": ms, "parts_ms_per_step": parts, "load_average": ms / 10}  # fmt: skip

    monkeypatch.setattr(step_cost, "measure", measured)
    out = tmp_path / "step_cost_Pendulum-v1.json"
    result = step_cost.main(["--algos", "sac", "dcpu", "--transitions", "100", "--repeats", "3", "--out", str(out)])
    assert calls == ["sac", "dcpu"] * 3  # in turn, so that a slow spell falls on both
    sac, dcpu = result["cases"]
    assert (sac["ms_per_step"], dcpu["ms_per_step"]) == (12.0, 25.0) and dcpu["ratio"] == pytest.approx(25.0 / 12.0)
    # The median fit (of 15, 10, 12.5) and the rest of the median step.
    assert dcpu["parts_ms_per_step"] == {"model_fit": 12.5, "acting and SB3 bookkeeping": 12.5}
    assert [r["ms_per_step"] for r in dcpu["repeats"]] == [30.0, 20.0, 25.0] and dcpu["load_average"] == 3.0
    assert result["repeats"] == 3 and json.loads(out.read_text())["cases"] == result["cases"]
    table = report.step_cost_table(result)
    assert (
        "the median [range] of 3 measurements a case" in table and "| `dcpu` | 100 | 1000 | 25.0 [20.0–30.0] | 2.08 |" in table
    )
    with pytest.raises(SystemExit):
        step_cost.main(["--repeats", "0", "--out", str(out)])


def test_step_cost_times_each_spec_at_each_amount_of_data(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "step_cost_Pendulum-v1.json"
    monkeypatch.setattr(os, "getloadavg", lambda: (1.25, 0.5, 0.25))  # recorded as it is, the 1-minute one
    step_cost.main(
        ["--env", "Pendulum-v1", "--algos", "sac:batch_size=16", f"dcpu:{TINY_DCPU},model_train_freq=25"]
        + ["--transitions", "60", "120", "--steps", "50", "--threads", "1", "--out", str(out)]
    )
    result = json.loads(out.read_text())
    assert [(case["algo"], case["transitions"]) for case in result["cases"]] == [
        ("SAC", 60), ("DCPU", 60), ("SAC", 120), ("DCPU", 120)
    ]  # fmt: skip
    sac, dcpu = result["cases"][:2]
    assert sac["ratio"] == 1.0 and dcpu["ratio"] == pytest.approx(dcpu["ms_per_step"] / sac["ms_per_step"])
    # Two refits fall in DCPU's 50 timed steps: the model fit is part of its cost.
    assert dcpu["parts_ms_per_step"]["model_fit"] > 0 and sac["parts_ms_per_step"] == {}
    assert sum(dcpu["parts_ms_per_step"].values()) == pytest.approx(dcpu["ms_per_step"])
    assert [case["load_average"] for case in result["cases"]] == [1.25] * 4
    table = report.report(tmp_path)
    assert "**What a real env step costs** (Pendulum-v1" in table and "| `sac:batch_size=16` | 120 | 50 |" in table
    with pytest.raises(SystemExit):
        step_cost.main(["--steps", "0", "--out", str(out)])


def test_main_job_benchmark_runs_the_job_per_seed_and_counts_the_seeds_at_the_threshold(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    loads = iter([(1.5, 1.0, 1.0), (0.25, 1.0, 1.0)])
    monkeypatch.setattr(main_job.os, "getloadavg", lambda: next(loads))
    out = tmp_path / "main_job_Pendulum-v1.json"
    result = main_job.main(["--timesteps", "60", "--seeds", "0", "1", "--threshold=-1e9", "--out", str(out)])
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert [run["seed"] for run in result["runs"]] == [0, 1] and result["timesteps"] == 60
    assert all(run["job_seconds"] >= run["train_seconds"] > 0 for run in result["runs"])
    assert result["runs"][0]["mean_return"] != result["runs"][1]["mean_return"]  # each seed its own run
    assert [run["load_average"] for run in result["runs"]] == [1.5, 0.25]  # the 1-minute load as each seed starts
    entry = job_hyperparameters("Pendulum-v1")[0]
    assert all(run["hyperparameters"] == entry for run in result["runs"])
    table = report.report(tmp_path)
    assert "**The main job** (`python -m sb3_dcpu`, Pendulum-v1, at most 60 env steps, stopping at a 20-episode check ≥ -200" in table
    assert "| 0 1 | 100 [100–100] |" in table and "| 2 of 2 |" in table  # no check: each to its 50-step iteration's end
    assert f"Hyperparameters (its zoo entry): `policy_kwargs={entry['policy_kwargs']!r}`" in table
    assert "| 0.9 [0.2–1.5] |" in table  # the load averages' median and range
    # A result written before the job recorded them says so rather than guessing.
    for run in result["runs"]:
        del run["hyperparameters"], run["load_average"], run["steps"], run["stop_at"]
    table = report.main_job_table(result)
    assert "| not recorded |" in table and "Hyperparameters: not recorded in this result" in table
    assert "Pendulum-v1, 60 env steps," in table and "| 0 1 | 60 [60–60] |" in table  # older jobs trained for all


def test_micro_and_profile_results_and_readme_block(tmp_path: Path) -> None:
    micro.main(
        ["--envs", "Pendulum-v1", "--number", "1", "--repeats", "1", "--batch", "32"]
        + ["--rollout-batch", "32", "--out", str(tmp_path / "micro.json")]
    )
    cases = json.loads((tmp_path / "micro.json").read_text())["cases"]
    assert len(cases) == 5 and all(case["ms"] > 0 and case["ratio"] > 0 for case in cases)
    iteration_profile.main(
        ["--env", "Pendulum-v1", "--algo", f"dcpu:{TINY_DCPU}", "--steps", "100"] + ["--out", str(tmp_path / "profile.json")]
    )
    profile = json.loads((tmp_path / "profile.json").read_text())
    assert profile["iterations"] == 2  # 100 steps / the entry's train_freq of 50
    assert profile["transitions"] == 50  # the spec's learning_starts: the data the profile is taken at
    parts = profile["parts_per_iteration"]
    assert {"model_fit", "local_rollouts", "local_updates", "local_trust_region", "conservative_updates"} <= set(parts)
    assert sum(parts.values()) == pytest.approx(profile["seconds_per_iteration"])
    assert profile["top_ops"]

    saturation.main(
        [
            "--algo",
            f"dcpu:inner_optimizer='mpc',inner_kwargs={{'search_space':'parameters','population':8,'elites':2}},{TINY_DCPU}",
        ]
        + ["--steps", "100", "--every", "50", "--states", "20", "--draws", "4", "--stds", "0.5", "3.0"]
        + ["--eval-episodes", "1", "--out", str(tmp_path / "saturation.json")]
    )
    with pytest.raises(ValueError, match="'sac' is not a DCPU configuration"):
        saturation.main(["--algo", "sac", "--out", str(tmp_path / "refused.json")])
    points = json.loads((tmp_path / "saturation.json").read_text())["points"]
    assert [point["steps"] for point in points] == [50, 100]
    for point in points:
        assert 0 <= point["saturated_share"] <= 1 and point["mean_abs_pre_tanh"] >= 0
        change = point["mean_abs_action_change"]
        assert set(change) == {"0.5", "3.0"} and 0 < change["0.5"] < 2 and 0 < change["3.0"] < 2

    memory.main(
        [
            "--env",
            "Pendulum-v1",
            "--steps",
            "100",
            "--buffer-size",
            "50",
            "--every",
            "25",
            "--out",
            str(tmp_path / "memory.json"),
        ]
    )
    assert (tmp_path / "memory.png").read_bytes()[:8] == PNG_SIGNATURE

    readme, page = tmp_path / "README.md", tmp_path / "page.md"
    readme.write_text(f"intro\n{report.BEGIN}\nold\n{report.END}\noutro\n")
    report.main(["--results", str(tmp_path), "--out", str(page), "--readme", str(readme), "--headline", "profile"])
    text = readme.read_text()
    assert "old" not in text and "| **total** |" in text and "| model training step" not in text
    assert "real steps after 50 random transitions" in text
    assert text.startswith("intro\n") and text.endswith("outro\n")
    generated = page.read_text()
    assert generated.startswith(report.PAGE_HEAD)
    assert "| model training step" in generated and "| **total** |" in generated and "action change, std 3.0" in generated
    assert "| replay buffer full | 50 |" in generated and "![Pendulum-v1: resident memory" in generated
    readme.write_text("no markers")
    with pytest.raises(ValueError, match="no <!-- benchmarks:begin -->"):
        report.main(["--results", str(tmp_path), "--out", str(page), "--readme", str(readme)])


def test_the_committed_benchmark_page_is_what_the_report_generates(tmp_path: Path) -> None:
    committed = report.RESULTS.parent / "README.md"
    regenerated = tmp_path / "README.md"
    report.main(["--out", str(regenerated)])
    assert regenerated.read_text() == committed.read_text(), (
        "benchmarks/README.md is not what `python -m benchmarks.report` writes: regenerate it."
    )


def test_the_committed_readme_block_is_what_the_report_generates(tmp_path: Path) -> None:
    readme = ROOT / "README.md"
    block = readme.read_text().split(report.BEGIN, 1)[1].split(report.END, 1)[0]
    stems = re.findall(r"`(\w+)\.json`", block.split("<sub>", 1)[1].split("</sub>", 1)[0])
    if len(stems) == 1:
        expected, options = report.report(RESULTS, ROOT, only=stems[0]), ""
    else:  # the combined table: its budgets are the rows'; its figure is drawn in a copy of the results folder
        budgets = list(
            dict.fromkeys(
                int(row.split(" | ")[1].replace(",", "")) for row in block.splitlines() if re.match(r"\| .+ \| [\d,]+ \|", row)
            )
        )
        copy = tmp_path / RESULTS.relative_to(ROOT)
        copy.mkdir(parents=True)
        for stem in stems:
            shutil.copy(RESULTS / f"{stem}.json", copy)
        expected = report.combined_headline(copy, stems, report.headline_results(copy, stems), budgets, tmp_path)
        options = " --budget " + " ".join(map(str, budgets))
    assert block == f"\n{expected}\n", (
        "README.md's benchmarks block is not what `python -m benchmarks.report --readme README.md "
        f"--headline {' '.join(stems)}{options}` writes: regenerate it."
    )


def test_the_committed_speed_block_is_the_goals_table_of_the_results(tmp_path: Path) -> None:
    block = (ROOT / "README.md").read_text().split(report.SPEED_BEGIN, 1)[1].split(report.SPEED_END, 1)[0]
    assert block == f"\n{goals.speed_goals_table(RESULTS)}\n", (
        "regenerate it: python -m benchmarks.report --readme README.md ..."
    )
    # Each goal is judged from its figures: a main job with every seed at -200 and under a minute meets its goal.
    for stem in goals.SOURCES.values():
        (tmp_path / f"{stem}.json").write_text((RESULTS / f"{stem}.json").read_text())
    job = json.loads((tmp_path / "main_job_Pendulum-v1.json").read_text())
    for run in job["runs"]:
        run["mean_return"], run["train_seconds"], run["job_seconds"] = -150.0, 30.0, 59.0
    (tmp_path / "main_job_Pendulum-v1.json").write_text(json.dumps(job))
    row = next(line for line in goals.speed_goals_table(tmp_path).splitlines() if line.startswith("| main job"))
    seeds = len(job["runs"])
    assert row.endswith(f"| 59 [59–59]; {seeds} of {seeds} | < 60; every seed | yes |")  # the whole job's seconds
    job["runs"][0]["job_seconds"] = 61.0  # one seed's job over a minute, though it trained in 30 s
    (tmp_path / "main_job_Pendulum-v1.json").write_text(json.dumps(job))
    row = next(line for line in goals.speed_goals_table(tmp_path).splitlines() if line.startswith("| main job"))
    assert row.endswith(f"| 59 [59–61]; {seeds} of {seeds} | < 60; every seed | **no** |")

    # The step costs say what the entry's fit_precision="auto" fitted in on their CPU, where it was recorded.
    cost = json.loads((tmp_path / "step_cost_HalfCheetah-v5.json").read_text())
    cost["repeats"] = 1
    for native, says in ((True, "(bfloat16 model fits: a CPU with native bfloat16)"), (False, "(float32 model fits")):
        cost["machine"]["native_bfloat16"] = native
        (tmp_path / "step_cost_HalfCheetah-v5.json").write_text(json.dumps(cost))
        assert f"Step costs of seed {cost['seed']} {says}" in goals.speed_goals_table(tmp_path)
    del cost["machine"]["native_bfloat16"]
    (tmp_path / "step_cost_HalfCheetah-v5.json").write_text(json.dumps(cost))
    assert f"Step costs of seed {cost['seed']}, the rest" in goals.speed_goals_table(tmp_path)
    cost["repeats"] = 3
    (tmp_path / "step_cost_HalfCheetah-v5.json").write_text(json.dumps(cost))
    assert f"Step costs of seed {cost['seed']}, medians of 3 measurements, the rest" in goals.speed_goals_table(tmp_path)

    # The wall-clock goal is met only where the entry beat SAC in every side-by-side result.
    def wallclock_row(seconds: dict[str, float]) -> str:
        for stem, value in seconds.items():
            wall = json.loads((RESULTS / f"{stem}.json").read_text())
            for run in wall["runs"]:
                for point in run["points"] if system_name(run, wall["env"]) == "DCPU" else []:
                    point["train_seconds"] = value
            (tmp_path / f"{stem}.json").write_text(json.dumps(wall))
        return next(line for line in goals.speed_goals_table(tmp_path).splitlines() if "seconds to -200" in line)

    assert wallclock_row(dict.fromkeys(goals.WALLCLOCK, 1.0)).endswith("| yes |")
    slow_in_one = {**dict.fromkeys(goals.WALLCLOCK, 1.0), goals.WALLCLOCK[0]: 1e6}
    assert wallclock_row(slow_in_one).endswith("| **no** |")
    # A result with no run of today's entry cannot stand for it.
    wall = json.loads((RESULTS / f"{goals.WALLCLOCK[0]}.json").read_text())
    wall["runs"] = [run for run in wall["runs"] if system_name(run, wall["env"]) != "DCPU"]
    (tmp_path / f"{goals.WALLCLOCK[0]}.json").write_text(json.dumps(wall))
    with pytest.raises(ValueError, match="has no run of DCPU"):
        goals.speed_goals_table(tmp_path)
    # One defect at a time: the wall-clock result whole again, then the Pusher result missing.
    shutil.copy(RESULTS / f"{goals.WALLCLOCK[0]}.json", tmp_path)
    (tmp_path / "pusher.json").unlink()
    with pytest.raises(ValueError, match="pusher.json, which is missing"):
        goals.speed_goals_table(tmp_path)


def test_a_stopped_run_resumes_from_its_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    argv = ["--env", "Pendulum-v1", "--algos", f"dcpu:{TINY_DCPU}", "sac:learning_starts=50,batch_size=16"]
    argv += ["--seeds", "0", "--steps", "150", "--eval-freq", "50", "--eval-episodes", "1", "--out-dir", str(tmp_path)]
    argv += ["--experiment", "stopped", "--checkpoint-dir", str(tmp_path / "ckpt"), "--checkpoint-freq", "50"]
    original = sample_efficiency.EvalEvery._on_step

    def killed_at_125(self):
        original(self)
        if self.num_timesteps == 125:
            raise KeyboardInterrupt  # the sitting ends between two checkpoints
        return True

    monkeypatch.setattr(sample_efficiency.EvalEvery, "_on_step", killed_at_125)
    with pytest.raises(KeyboardInterrupt):
        sample_efficiency.main(argv)
    # The checkpoint at 100 steps holds all 100 transitions (the 100th is stored after _on_step).
    (saved,) = (tmp_path / "ckpt" / "stopped").glob("*_seed0/step_*/replay_buffer.pkl")  # DCPU's: SAC's run comes after
    assert load_from_pkl(saved).size() == 100 and saved.parent.name == "step_100"  # the older saves are gone
    monkeypatch.setattr(sample_efficiency.EvalEvery, "_on_step", original)
    result = sample_efficiency.main([*argv, "--resume"])
    run = next(run for run in result["runs"] if run["algo"] == "DCPU")
    # It trains as often as the run left alone: the iteration due at the checkpoint is not skipped.
    whole = sample_efficiency.main([*argv[:-4], "--experiment", "whole"])
    alone = next(run for run in whole["runs"] if run["algo"] == "DCPU")
    for procedure in ("local", "conservative"):
        assert run["trust_region"][procedure]["iterations"] == alone["trust_region"][procedure]["iterations"] > 0
    # The first sitting's curve up to its last checkpoint (100 steps), then the resumed steps: no point twice.
    assert [p["steps"] for p in run["points"]] == [0, 50, 100, 150] and run["steps"] == 150
    assert run["resumed_at"] == [100] and "resumed_at" not in alone
    times = [p["train_seconds"] for p in run["points"]]
    assert times == sorted(times)
    # A run already at its budget is not trained again.
    again = sample_efficiency.main([*argv, "--resume"])
    assert [r["points"] for r in again["runs"]] == [r["points"] for r in result["runs"]]
    # Nor another protocol or horizon: the result file would claim the new one for the old curve.
    for flag, value in (("--eval-episodes", "2"), ("--max-episode-steps", "100")):
        changed = [*argv, flag, value, "--resume"]
        monkeypatch.setattr(sample_efficiency, "run_one", lambda job: pytest.fail("a run started"))
        with pytest.raises(ValueError, match=f"saved with other {flag[2:].replace('-', '_')}"):
            sample_efficiency.main(changed)
        monkeypatch.undo()
    # Another version of the code does not continue these runs: refused before any run starts.
    info = sample_efficiency.run_info
    monkeypatch.setattr(sample_efficiency, "run_info", lambda *a: {**info(*a), "code_version": "another"})
    monkeypatch.setattr(sample_efficiency, "run_one", lambda job: pytest.fail("a run started"))
    with pytest.raises(ValueError, match="this checkout is code version another"):
        sample_efficiency.main([*argv, "--resume"])


def test_a_run_killed_while_it_saves_resumes_from_its_previous_save(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    argv = ["--env", "Pendulum-v1", "--algos", f"dcpu:{TINY_DCPU}", "--seeds", "0", "--steps", "150"]
    argv += ["--eval-freq", "50", "--eval-episodes", "1", "--out-dir", str(tmp_path), "--experiment", "killed"]
    argv += ["--checkpoint-dir", str(tmp_path / "ckpt"), "--checkpoint-freq", "50"]
    original = DCPU.save_replay_buffer

    def killed_at_100(self, path):
        if self.num_timesteps == 100:  # the model of step 100 is written, its replay buffer half of it
            Path(path).write_bytes(b"half a pickle")
            raise KeyboardInterrupt
        original(self, path)

    monkeypatch.setattr(DCPU, "save_replay_buffer", killed_at_100)
    with pytest.raises(KeyboardInterrupt):
        sample_efficiency.main(argv)
    monkeypatch.setattr(DCPU, "save_replay_buffer", original)
    (run_folder,) = (tmp_path / "ckpt" / "killed").iterdir()
    assert json.loads((run_folder / "curve.json").read_text())["folder"] == "step_50"
    (run,) = sample_efficiency.main([*argv, "--resume"])["runs"]
    assert run["resumed_at"] == [50] and [p["steps"] for p in run["points"]] == [0, 50, 100, 150]
    # The half-written save is gone with the older ones once the run saves whole again (at its end).
    assert sorted(path.name for path in run_folder.glob("step_*")) == ["step_150"]
    # Starting afresh over a saved run would lose it: refused before any run, --resume named.
    with pytest.raises(ValueError, match="holds a saved run: pass --resume"):
        sample_efficiency.main(argv)


def _filled_buffer(filled: int, n_envs: int = 1, **kwargs: Any) -> ReplayBuffer:
    """A replay buffer of 10 rows, ``filled`` transitions added (episodes of 4 steps)."""
    obs_space, action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float64), gym.spaces.Box(-1.0, 1.0, (2,))
    buffer = ReplayBuffer(10, obs_space, action_space, n_envs=n_envs, **kwargs)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(n_envs, 3))
    for step in range(filled):
        done = np.arange(n_envs) + step % 4 == 3  # an episode's last row: its next observation is not the next row's
        nxt = rng.normal(size=(n_envs, 3))
        infos = [{"TimeLimit.truncated": d} for d in done]
        buffer.add(obs, nxt, rng.uniform(-1, 1, (n_envs, 2)), np.full(n_envs, step), done, infos)
        obs = np.where(done[:, None], rng.normal(size=(n_envs, 3)), nxt)
    return buffer


@pytest.mark.parametrize("filled", [7, 10, 23])  # part-filled, just full, wrapped around
@pytest.mark.parametrize("n_envs", [1, 2])
@pytest.mark.parametrize("optimize_memory_usage", [False, True])
def test_a_compact_replay_buffer_expands_to_the_saved_one(filled: int, n_envs: int, optimize_memory_usage: bool) -> None:
    # SB3 takes no timeouts with optimize_memory_usage.
    kwargs = {"optimize_memory_usage": True, "handle_timeout_termination": False} if optimize_memory_usage else {}
    buffer = _filled_buffer(filled, n_envs, **kwargs)
    packed = carry.compact(buffer)
    assert carry._differences(buffer, carry.expand(packed)) == []
    rows = min(filled, buffer.buffer_size)  # (rows of n_envs transitions)
    assert len(packed["state"]["actions"]) == rows
    if not optimize_memory_usage:  # (with it, the row past the filled ones holds the newest next observation)
        assert len(packed["state"]["observations"]) == rows
        # Only the episodes' last rows and the newest row (its successor is not stored) keep theirs.
        newest = (buffer.pos - 1) % buffer.buffer_size
        expected = [i for i in range(rows - 1) if not buffer.dones[i].any() and i != newest]
        assert packed["successors"].tolist() == expected
        assert len(packed["state"]["next_observations"]) == rows - len(expected) < rows


def _set_first(name: str, value: float) -> Callable[[ReplayBuffer], None]:
    return lambda buffer: getattr(buffer, name).flat.__setitem__(0, value)


@pytest.mark.parametrize(
    "change",
    [
        lambda buffer: setattr(buffer, "observations", buffer.observations.astype(np.float32)),
        _set_first("rewards", 0.5),
        lambda buffer: buffer.actions.__setitem__((9, 0, 0), -0.0),  # an unfilled row, 0.0 as allocated
        lambda buffer: setattr(buffer, "pos", buffer.pos + 1),
        lambda buffer: delattr(buffer, "timeouts"),
    ],
    ids=["dtype", "value", "signed zero", "pos", "attribute"],
)
def test_a_changed_replay_buffer_is_told_from_the_saved_one(change: Callable[[ReplayBuffer], None]) -> None:
    saved, other = _filled_buffer(7), _filled_buffer(7)
    change(other)
    assert carry._differences(saved, other) != []


def test_a_compact_copy_keeps_what_compares_equal_but_is_another_value() -> None:
    buffer = _filled_buffer(7)
    buffer.next_observations[0, 0, 0], buffer.observations[1, 0, 0] = -0.0, 0.0  # equal, not the same bits
    buffer.rewards[2, 0] = np.nan  # not equal to itself, the same bits
    buffer.dones[9, 0] = 1.0  # an unfilled row that is not as allocated
    restored = carry.expand(carry.compact(buffer))
    assert carry._differences(buffer, restored) == []
    assert np.signbit(restored.next_observations[0, 0, 0]) and np.isnan(restored.rewards[2, 0])
    assert len(carry.compact(buffer)["state"]["dones"]) == 10  # kept whole


def test_a_run_carried_through_git_resumes_as_from_its_own_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    argv = ["--env", "Pendulum-v1", "--algos", f"dcpu:{TINY_DCPU}", "--seeds", "0", "--steps", "150"]
    argv += ["--eval-freq", "50", "--eval-episodes", "1", "--experiment", "carried", "--checkpoint-freq", "50"]
    original = sample_efficiency.EvalEvery._on_step

    def killed_at_125(self):
        original(self)
        if self.num_timesteps == 125:
            raise KeyboardInterrupt
        return True

    monkeypatch.setattr(sample_efficiency.EvalEvery, "_on_step", killed_at_125)
    with pytest.raises(KeyboardInterrupt):
        sample_efficiency.main([*argv, "--out-dir", str(tmp_path), "--checkpoint-dir", str(tmp_path / "here")])
    monkeypatch.setattr(sample_efficiency.EvalEvery, "_on_step", original)
    sittings = tmp_path / "sittings"
    (packed,) = carry.main(["pack", str(tmp_path / "here"), "--sittings", str(sittings)])
    assert sorted(p.name for p in packed.rglob("*") if p.is_file()) == ["curve.json", "model.zip", "replay_buffer.xz"]
    shutil.copytree(sittings, tmp_path / "sittings_at_100")
    # The next machine has the copy only.
    (unpacked,) = carry.main(["unpack", str(tmp_path / "there"), "--sittings", str(sittings)])
    assert carry.main(["unpack", str(tmp_path / "there"), "--sittings", str(sittings)]) == []  # as new: left alone
    resumed = {}
    for machine in ("here", "there"):
        out = ["--out-dir", str(tmp_path / machine), "--checkpoint-dir", str(tmp_path / machine), "--resume"]
        (run,) = sample_efficiency.main([*argv, *out])["runs"]
        resumed[machine] = [(p["steps"], p["return"]) for p in run["points"]], run["resumed_at"]
    assert resumed["there"] == resumed["here"] and resumed["here"][1] == [100]
    # A machine that missed the newer copy does not pack its older save over it.
    assert carry.main(["pack", str(tmp_path / "here"), "--sittings", str(sittings)]) == [packed]
    carry.main(["unpack", str(tmp_path / "stale"), "--sittings", str(tmp_path / "sittings_at_100")])
    assert carry.main(["pack", str(tmp_path / "stale"), "--sittings", str(sittings)]) == []
    assert json.loads((packed / "curve.json").read_text())["steps"] == 150
    # A copy that would not restore the buffer is refused before anything is written.
    compact = carry.compact
    monkeypatch.setattr(carry, "compact", lambda buffer: {**compact(buffer), "trimmed": {}})
    with pytest.raises(ValueError, match="compact copy differs in"):
        carry.main(["pack", str(tmp_path / "here"), "--sittings", str(tmp_path / "fresh")])
    assert not (tmp_path / "fresh").exists()


def test_a_run_of_the_older_checkpoint_layout_is_carried_as_its_own_save(tmp_path: Path) -> None:
    # The peers' result files were made at a checkout whose Checkpoint saved into the run's folder
    # itself (no step_<N>, no "folder" in curve.json); their later seeds are appended from it.
    run = tmp_path / "ckpt" / "peers" / "abc_seed1"
    run.mkdir(parents=True)
    buffer = _filled_buffer(7)
    save_to_pkl(run / "replay_buffer.pkl", buffer)
    (run / "model.zip").write_bytes(b"a model")
    (run / "curve.json").write_text(json.dumps({"steps": 5000, "code_version": "v", "points": []}))
    sittings = tmp_path / "sittings"
    (packed,) = carry.main(["pack", str(tmp_path / "ckpt"), "--sittings", str(sittings)])
    assert sorted(p.name for p in packed.iterdir()) == ["curve.json", "model.zip", "replay_buffer.xz"]
    (unpacked,) = carry.main(["unpack", str(tmp_path / "there"), "--sittings", str(sittings)])
    assert unpacked == tmp_path / "there" / "peers" / "abc_seed1"
    assert sorted(p.name for p in unpacked.iterdir()) == ["curve.json", "model.zip", "replay_buffer.pkl"]
    assert (unpacked / "model.zip").read_bytes() == b"a model"
    assert (unpacked / "curve.json").read_text() == (run / "curve.json").read_text()
    assert carry._differences(buffer, load_from_pkl(unpacked / "replay_buffer.pkl")) == []


def _saved_run(run: Path, steps: int, buffer: ReplayBuffer) -> None:
    """A run folder of the current layout with a whole save at ``steps``."""
    save = run / f"step_{steps}"
    save.mkdir(parents=True)
    save_to_pkl(save / "replay_buffer.pkl", buffer)
    (save / "model.zip").write_bytes(f"a model at {steps}".encode())
    (run / "curve.json").write_text(json.dumps({"steps": steps, "folder": save.name, "points": []}))


def test_a_curve_whose_save_is_gone_counts_as_no_save(tmp_path: Path) -> None:
    # A machine restored with its checkpoint folders' curve.json files but not their saves.
    buffer = _filled_buffer(7)
    _saved_run(tmp_path / "ckpt" / "exp" / "abc_seed2", 10_000, buffer)
    sittings = tmp_path / "sittings"
    (packed,) = carry.main(["pack", str(tmp_path / "ckpt"), "--sittings", str(sittings)])
    stale = tmp_path / "there" / "exp" / "abc_seed2"
    stale.mkdir(parents=True)
    (stale / "curve.json").write_text(json.dumps({"steps": 25_000, "folder": "step_25000", "points": []}))
    assert carry.main(["unpack", str(tmp_path / "there"), "--sittings", str(sittings)]) == [stale]
    assert json.loads((stale / "curve.json").read_text())["steps"] == 10_000
    assert (stale / "step_10000" / "model.zip").read_bytes() == b"a model at 10000"
    assert carry._differences(buffer, load_from_pkl(stale / "step_10000" / "replay_buffer.pkl")) == []
    # Packing such a run is refused before any run is copied; the older copy stays.
    _saved_run(tmp_path / "ckpt" / "exp" / "abc_seed3", 5_000, buffer)
    shutil.rmtree(tmp_path / "ckpt" / "exp" / "abc_seed2" / "step_10000")
    (tmp_path / "ckpt" / "exp" / "abc_seed2" / "curve.json").write_text(
        json.dumps({"steps": 25_000, "folder": "step_25000", "points": []})
    )
    with pytest.raises(ValueError, match=r"abc_seed2: curve.json names a save without model.zip or replay_buffer.pkl"):
        carry.main(["pack", str(tmp_path / "ckpt"), "--sittings", str(sittings)])
    assert sorted(p.name for p in sittings.glob("*/*")) == ["abc_seed2"]
    assert json.loads((packed / "curve.json").read_text())["steps"] == 10_000
    # A copy in the sittings whose files are gone is packed over by a whole save.
    shutil.rmtree(tmp_path / "ckpt" / "exp" / "abc_seed2")
    _saved_run(tmp_path / "ckpt" / "exp" / "abc_seed2", 5_000, buffer)
    shutil.rmtree(packed / "step_10000")
    repacked = carry.main(["pack", str(tmp_path / "ckpt"), "--sittings", str(sittings)])
    assert repacked == [packed, sittings / "exp" / "abc_seed3"]
    assert (packed / "step_5000" / "model.zip").read_bytes() == b"a model at 5000"


def test_a_run_that_ended_past_its_budget_resumes_without_training(tmp_path: Path) -> None:
    # Iterations of 40 steps end the 150-step budget at 160: saved there, then given its last point.
    argv = ["--env", "Pendulum-v1", "--algos", f"dcpu:{TINY_DCPU},train_freq=40", "--seeds", "0", "--steps", "150"]
    argv += ["--eval-freq", "50", "--eval-episodes", "1", "--out-dir", str(tmp_path), "--experiment", "past"]
    argv += ["--checkpoint-dir", str(tmp_path / "ckpt"), "--checkpoint-freq", "50"]
    (first,) = sample_efficiency.main(argv)["runs"]
    (again,) = sample_efficiency.main([*argv, "--resume"])["runs"]
    assert [p["steps"] for p in first["points"]] == [p["steps"] for p in again["points"]] == [0, 50, 100, 150, 160]
    assert again["resumed_at"] == [160] and again["points"][:-1] == first["points"][:-1]


def test_a_planner_evaluation_leaves_the_runs_planner_timings_alone(tiny_kwargs, tiny_inner_kwargs) -> None:
    model = DCPU("MlpPolicy", "Pendulum-v1", inner_optimizer="mpc", inner_kwargs=tiny_inner_kwargs["mpc"], **tiny_kwargs)
    model.learn(120)
    before = (dict(model.timings), model.planner_steps)
    assert before[1] > 0  # the planner acted in training
    make = lambda: sample_efficiency.make_env("Pendulum-v1", 20)  # noqa: E731
    evaluator = sample_efficiency.EvalEvery(make, 50, 1, {"use_planner": True})
    evaluator.init_callback(model)
    evaluator._evaluate()
    assert evaluator.points and (model.timings, model.planner_steps) == before


def test_the_training_clock_leaves_out_evaluations_and_saves(monkeypatch: pytest.MonkeyPatch) -> None:
    env = gym.make("Pendulum-v1")
    clock = iter([0.0, 10.0, 30.0, 32.0, 40.0, 40.0])  # start, an evaluation from 10 to 30 s, then read at 32 and 40 s
    monkeypatch.setattr(protocol, "time", types.SimpleNamespace(perf_counter=lambda: next(clock)))
    monkeypatch.setattr(protocol, "evaluate", lambda policy, env, episodes: [0.0])
    curve = protocol.Curve(env, episodes=1)
    curve.evaluate(None, 0)
    assert curve.points[0]["train_seconds"] == 10.0
    assert curve.train_seconds() == 12.0  # 32 s less the 20 s evaluation
    curve.exclude(3.0)  # a save of 3 s
    assert curve.train_seconds() == 17.0 and curve.curve_state()["untimed_seconds"] == 23.0


def test_one_worker_takes_the_idlest_core(monkeypatch: pytest.MonkeyPatch) -> None:
    # /proc/stat's user, nice, system, idle and iowait ticks, read twice: core 0 busy in between, core 1 idle.
    snapshots = iter(
        [
            "cpu 0 0 0 0 0\ncpu0 100 0 0 100 0\ncpu1 100 0 0 100 0\ncpu2 0 0 0 0 0\n",
            "cpu 0 0 0 0 0\ncpu0 190 0 0 110 0\ncpu1 105 0 0 195 0\ncpu2 0 0 0 900 0\n",
        ]
    )
    monkeypatch.setattr(sample_efficiency, "Path", lambda path: types.SimpleNamespace(read_text=lambda: next(snapshots)))
    monkeypatch.setattr(sample_efficiency.time, "sleep", lambda seconds: None)
    assert sample_efficiency.idlest_core({0, 1}, seconds=0.0) == 1  # core 2 is idlest, but not this process's


def test_a_checkpoint_save_is_off_the_training_clock(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    now = [0.0]
    clock = types.SimpleNamespace(perf_counter=lambda: now[0], sleep=lambda seconds: None)
    evaluator = sample_efficiency.EvalEvery(lambda: gym.make("Pendulum-v1"), 50, 1)
    monkeypatch.setattr(protocol, "time", clock)
    monkeypatch.setattr(sample_efficiency, "time", clock)
    evaluator.start_clock()
    now[0] = 10.0  # ten seconds of training, then a save of five

    class Model:
        num_timesteps = 50

        def save(self, path: Path) -> None:
            now[0] += 5.0
            Path(path).write_text("model")

        def save_replay_buffer(self, path: Path) -> None:
            Path(path).write_text("buffer")

    settings = dict.fromkeys(sample_efficiency.RESUME_SETTINGS)
    sample_efficiency.Checkpoint(tmp_path / "run", 50, settings).save(Model(), evaluator)
    assert json.loads((tmp_path / "run" / "curve.json").read_text())["train_seconds"] == 10.0
    assert evaluator.train_seconds() == 10.0


def test_resume_drift_compares_a_resumed_run_with_the_same_seed_left_alone(tmp_path: Path) -> None:
    out = tmp_path / "drift.json"
    argv = ["--algo", f"dcpu:{TINY_DCPU}", "--seeds", "0", "--steps", "150", "--stop-at", "100"]
    result = resume_drift.main([*argv, "--eval-freq", "50", "--eval-episodes", "1", "--out", str(out)])
    (run,) = result["runs"]
    curves = {name: [(p["steps"], p["return"]) for p in points] for name, points in run.items() if name != "seed"}
    # Each sitting is a process of its own: the first reproduces the uninterrupted run up to the stop.
    assert curves["first_sitting"] == curves["uninterrupted"][:3] == curves["resumed"][:3]
    assert [steps for steps, _ in curves["resumed"]] == [steps for steps, _ in curves["uninterrupted"]] == [0, 50, 100, 150]
    table = report.resume_drift_table(json.loads(out.read_text()))
    assert "| 0 | identical |" in table


@pytest.mark.parametrize("bad", [["--stop-at", "150"], ["--stop-at", "75"], ["--algo", "dcpu:steps=100"]])
def test_resume_drift_refuses_a_stop_the_checkpoint_cannot_hold(bad: list[str]) -> None:
    with pytest.raises(SystemExit):
        resume_drift.parse_args(["--steps", "150", "--eval-freq", "50", *bad])


def test_fingerprints_compare_two_checkouts(tmp_path: Path) -> None:
    first = fingerprint.main(["--out", str(tmp_path / "a.json"), "--steps", "110"])
    assert len(first) == len(fingerprint.CASES) and all(len(actions) == 4 for actions in first.values())
    # The same checkout gives the same fingerprint; a different one is reported and fails.
    fingerprint.main(["--out", str(tmp_path / "b.json"), "--steps", "110", "--compare", str(tmp_path / "a.json")])
    changed = {**first, next(iter(first)): [0.0, 0.0, 0.0, 0.0]}
    (tmp_path / "changed.json").write_text(json.dumps(changed))
    with pytest.raises(SystemExit):
        fingerprint.main(["--out", str(tmp_path / "c.json"), "--steps", "110", "--compare", str(tmp_path / "changed.json")])


def test_spec_fingerprints_tell_the_specs_apart_and_repeat(tmp_path: Path) -> None:
    specs = ["dcpu:learning_starts=50,gradient_steps=5", "psrl:learning_starts=50,gradient_steps=5"]
    options = ["--env", "Pendulum-v1", "--algos", *specs, "--steps", "100"]
    first = fingerprint.main(["--out", str(tmp_path / "a.json"), *options])
    assert list(first) == specs and all(len(actions) == 4 for actions in first.values())
    assert first[specs[0]] != first[specs[1]]
    fingerprint.main(["--out", str(tmp_path / "b.json"), *options, "--compare", str(tmp_path / "a.json")])
    with pytest.raises(SystemExit):
        fingerprint.main(["--out", str(tmp_path / "c.json"), "--algos", specs[0]])


def test_physics_fingerprints_repeat_and_tell_envs_and_action_seeds_apart(tmp_path: Path) -> None:
    # InvertedPendulum-v5 falls within the steps under random actions: the resets are in the trajectory.
    options = ["--physics", "Pendulum-v1", "InvertedPendulum-v5", "--steps", "60"]
    first = fingerprint.main(["--out", str(tmp_path / "a.json"), *options])
    assert list(first) == ["Pendulum-v1", "InvertedPendulum-v5"] and first["Pendulum-v1"] != first["InvertedPendulum-v5"]
    fingerprint.main(["--out", str(tmp_path / "b.json"), *options, "--compare", str(tmp_path / "a.json")])
    with pytest.raises(SystemExit):
        fingerprint.main(["--out", str(tmp_path / "c.json"), *options, "--seed", "1", "--compare", str(tmp_path / "a.json")])
    with pytest.raises(SystemExit):
        fingerprint.main(["--out", str(tmp_path / "d.json"), *options, "--env", "Pendulum-v1", "--algos", "dcpu"])


def test_mbrl_mbpo_evaluates_and_records_as_sample_efficiency_does(tmp_path: Path) -> None:
    """mbrl-lib's MBPO runs in its own venv: its protocol and JSON are checked here, without mbrl."""
    # That venv has torch, yaml, numpy and gymnasium, not this project's packages: none may be imported.
    probe = "import sys, benchmarks.mbrl_mbpo; print(sorted({m.split('.')[0] for m in sys.modules}))"
    loaded = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, check=True)
    assert not set(ast.literal_eval(loaded.stdout)) & {"sb3_dcpu", "stable_baselines3", "sb3_contrib", "mbrl"}

    def policy(obs):  # a fixed, deterministic feedback policy
        return -obs[:1].clip(-2, 2)

    # The evaluator's points: at 0, every eval_freq real steps, and at the end of the budget.
    evaluator = mbrl_mbpo.Evaluator(policy, gym.make("Pendulum-v1"), freq=2, episodes=1, tag="test")
    evaluator.start_clock()
    for steps in range(1, 6):
        evaluator.step(steps)
    evaluator.finish(5)
    assert [p["steps"] for p in evaluator.points] == [0, 2, 4, 5]
    assert len({p["return"] for p in evaluator.points}) == 1  # the same fixed policy on the same episodes
    assert all(p["train_seconds"] >= 0 for p in evaluator.points)

    run = mbrl_mbpo.run_record(
        mbrl_mbpo.LABEL, mbrl_mbpo.ALGO, 0, evaluator.points, {"overrides.num_elites": 5}, "mbrl-lib's files", 1
    )
    assert set(run) == {
        "label", "algo", "seed", "steps", "hyperparameters", "hyperparameter_source", "torch_threads", "cpu_affinity",
        "train_seconds", "points",
    }  # fmt: skip
    invocation = common.run_info("benchmarks.mbrl_mbpo", ["--env", "Pendulum-v1"], mbrl_mbpo.PACKAGES)
    assert invocation["versions"]["mbrl"] == "not installed"  # this venv has no mbrl: recorded, not guessed
    protocol = mbrl_mbpo.eval_protocol(2, 1)
    result = mbrl_mbpo.result_file("mbpo", "Pendulum-v1", protocol, -1000.0, invocation, [run], threshold=-1e9)
    common.write_json(tmp_path / "mbpo.json", result)
    table = report.report(tmp_path)
    # One seed: reached at step 0, after 0 s.
    assert "| `mbpo-mbrl-lib` | 0 | 5 | 0 | 0 |" in table
    assert "python -m benchmarks.mbrl_mbpo --env Pendulum-v1" in table


def test_mbrl_mbpo_checkpoint_options_are_validated() -> None:
    with pytest.raises(SystemExit):
        mbrl_mbpo.parse_args(["--resume"])  # nothing to resume from
    assert mbrl_mbpo.checkpoint_epochs(None, 100) == 1  # the default: every epoch
    assert mbrl_mbpo.checkpoint_epochs(300, 100) == 3
    for bad in (250, 0, -100):
        with pytest.raises(ValueError, match=rf"--checkpoint-freq={bad} .* Give a multiple of 100"):
            mbrl_mbpo.checkpoint_epochs(bad, 100)


def test_mbrl_mbpo_keeps_a_finished_run_for_its_own_settings_only(tmp_path: Path) -> None:
    settings = {"overrides.rollout_schedule": (20, 150, 1, 1), "eval_freq": 1000}
    checkpoint = mbrl_mbpo.Checkpoint.for_seed(tmp_path, "exp", 3, 1, settings)
    assert checkpoint.folder == tmp_path / "exp" / "mbpo-mbrl-lib_seed3"
    assert checkpoint.finished() is None
    record = {"seed": 3, "points": [{"steps": 0, "return": -1.0}]}
    checkpoint.finish(record)
    # A later invocation with the same settings finds it (the tuple read back as a list is the same setting).
    assert mbrl_mbpo.Checkpoint.for_seed(tmp_path, "exp", 3, 1, settings).finished() == record
    other = mbrl_mbpo.Checkpoint.for_seed(tmp_path, "exp", 3, 1, {**settings, "eval_freq": 500})
    with pytest.raises(ValueError, match=r"\(eval_freq differ\)"):
        other.finished()


@pytest.mark.parametrize("saved", ["state.pt", "run.json"])
def test_mbrl_mbpo_refuses_a_fresh_start_over_a_saved_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, saved: str) -> None:
    folder = mbrl_mbpo.Checkpoint.folder_for(tmp_path, "exp", 3)
    folder.mkdir(parents=True)
    (folder / saved).write_text("a sitting's save")

    def run_one(*args: object) -> dict:
        raise AssertionError("the refusal comes before any run")

    monkeypatch.setattr(mbrl_mbpo, "run_one", run_one)
    argv = ["--seeds", "2", "3", "--experiment", "exp", "--checkpoint-dir", str(tmp_path), "--out-dir", str(tmp_path)]
    with pytest.raises(ValueError, match=r"mbpo-mbrl-lib_seed3 holds a saved run: pass --resume"):
        mbrl_mbpo.main(argv)
    assert (folder / saved).read_text() == "a sitting's save"


def test_mbrl_mbpo_curve_continues_from_a_checkpoint(tmp_path: Path) -> None:
    def policy(obs):
        return -obs[:1].clip(-2, 2)

    def evaluator():
        return mbrl_mbpo.Evaluator(policy, gym.make("Pendulum-v1"), freq=2, episodes=1)

    first = evaluator()
    first.start_clock()
    for steps in range(1, 5):
        first.step(steps)
    checkpoint = mbrl_mbpo.Checkpoint(tmp_path / "run", 1, {"eval_freq": 2})
    saved = first.curve_state()
    checkpoint.save({"curve": saved, "counters": {"real_steps": 4}})
    assert sorted(path.name for path in checkpoint.folder.iterdir()) == ["curve.json", "state.pt"]  # no temporary file left
    assert json.loads((checkpoint.folder / "curve.json").read_text()) == {"layout": "state.pt", "steps": 4, **saved}
    resumed = evaluator()
    resumed.restore_curve(checkpoint.load()["curve"])
    resumed.start_clock()  # no second point at step 0
    for steps in range(5, 7):
        resumed.step(steps)
    resumed.finish(6)  # the last point is at 6 already
    assert [p["steps"] for p in resumed.points] == [0, 2, 4, 6]
    times = [p["train_seconds"] for p in resumed.points]
    assert times == sorted(times) and times[-1] >= saved["train_seconds"]  # the clock goes on from the saved seconds
    with pytest.raises(ValueError, match="other settings"):
        mbrl_mbpo.Checkpoint(tmp_path / "run", 1, {"eval_freq": 4}).load()


def test_an_mbrl_mbpo_run_is_carried_through_git_byte_for_byte(tmp_path: Path) -> None:
    settings = {"eval_freq": 1000}
    here = mbrl_mbpo.Checkpoint.for_seed(tmp_path / "here", "mbpo", 1, 1, settings)
    # A pickle that this venv could not unpickle if it held mbrl-lib's objects: carry never unpickles it.
    state = {"curve": {"points": [{"steps": 0, "return": -1.0}], "train_seconds": 2.0, "untimed_seconds": 0.0}}
    here.save({**state, "counters": {"real_steps": 6000}, "buffer": torch.arange(1000.0)})
    sittings = tmp_path / "sittings"
    (packed,) = carry.main(["pack", str(tmp_path / "here"), "--sittings", str(sittings)])
    assert sorted(p.name for p in packed.iterdir()) == ["curve.json", "state.pt.xz"]
    (unpacked,) = carry.main(["unpack", str(tmp_path / "there"), "--sittings", str(sittings)])
    assert unpacked == tmp_path / "there" / "mbpo" / "mbpo-mbrl-lib_seed1"
    assert (unpacked / "state.pt").read_bytes() == (here.folder / "state.pt").read_bytes()
    there = mbrl_mbpo.Checkpoint.for_seed(tmp_path / "there", "mbpo", 1, 1, settings)
    assert torch.equal(there.load()["buffer"], torch.arange(1000.0))
    assert carry.main(["pack", str(tmp_path / "here"), "--sittings", str(sittings)]) == []  # as new: left alone
    here.save({**state, "counters": {"real_steps": 7000}})
    assert carry.main(["pack", str(tmp_path / "here"), "--sittings", str(sittings)]) == [packed]
    (here.folder / "state.pt").unlink()  # a machine restored without its save
    with pytest.raises(ValueError, match=r"mbpo-mbrl-lib_seed1: curve.json names a save without state.pt"):
        carry.main(["pack", str(tmp_path / "here"), "--sittings", str(tmp_path / "fresh")])
    assert not (tmp_path / "fresh").exists()


def test_mbrl_mbpo_puts_every_generator_back() -> None:
    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    generator = torch.Generator().manual_seed(0)

    def draws():
        return (
            np.random.random(),
            torch.rand(1).item(),
            torch.rand(1, generator=generator).item(),
            env.reset()[0].tolist(),
            env.action_space.sample().tolist(),
            env.observation_space.sample().tolist(),
        )

    states = mbrl_mbpo.rng_states(env, generator)
    expected = draws()
    mbrl_mbpo.restore_rng_states(states, env, generator)
    assert draws() == expected


def _curve_result(env: str, runs: list[tuple[str, int, list[float], float]]) -> dict:
    """A sample-efficiency result of ``(algo, seed, returns every 100 steps, seconds per step)`` runs."""
    return {
        "kind": "sample_efficiency",
        "env": env,
        "experiment": env.lower(),
        "random_return": 0.0,
        "protocol": {"eval_freq": 100, "eval_episodes": 1},
        "invocations": [{"command": "cmd", "commit": "a" * 40, "machine": {"cpu": "cpu", "logical_cpus": 2}}],
        "runs": [
            {
                "algo": algo,
                "label": algo.lower(),
                "seed": seed,
                "steps": 100 * (len(returns) - 1),
                "train_seconds": 100 * (len(returns) - 1) * per_step,
                "invocation": 0,
                "points": [
                    {"steps": 100 * i, "return": value, "train_seconds": 100 * i * per_step} for i, value in enumerate(returns)
                ],
            }
            for algo, seed, returns, per_step in runs
        ],
    }


def test_the_combined_headline_takes_each_seed_once_and_only_runs_that_reached_the_budget(tmp_path: Path) -> None:
    cheetah_short = _curve_result(
        "Cheetah", [("SAC", 0, [0, 5, 10], 0.01), ("SAC", 1, [0, 6, 12], 0.01), ("DCPU", 0, [0, 9], 0.1)]
    )
    # SAC's seed 0 again, run on to 400 steps: it replaces the 200-step run, and gives the 400-step row alone.
    cheetah_long = _curve_result("Cheetah", [("SAC", 0, [0, 5, 10, 20, 40], 0.02)])
    hopper = _curve_result("Hopper", [("DCPU", 0, [0, 1, 30], 0.1), ("DCPU", 1, [0, 2, 50], 0.1), ("DCPU", 0, [0, 0, 7], 0.1)])
    hopper["runs"][2]["label"] = "dcpu:eta2=None"  # an ablation is a system of its own
    # DCPU's variants run the class DCPU too: each is a system of its own, named by its spec.
    variants = _curve_result("Hopper", [("DCPU", 0, [0, 3, 60], 0.1), ("DCPU", 0, [0, 4, 70], 0.1)])
    variants["runs"][0]["label"], variants["runs"][1]["label"] = "greedy", "mbpo-like"
    table = headline_table([cheetah_short, cheetah_long, hopper, variants], budgets=[200])
    rows = {tuple(cell.strip() for cell in line.split("|")[1:3]): line.split("|")[3:-1] for line in table.splitlines()[4:]}
    assert table.splitlines()[2] == "| system | budget (steps) | Cheetah | Hopper |"
    assert [cell.strip() for cell in rows["SAC", "200"]] == ["11 [10 – 12] (2), 75.0/s", "–"]
    assert [cell.strip() for cell in rows["SAC", "400"]] == ["40 (1), 50.0/s", "–"]
    # DCPU's Cheetah run stopped at 100 steps: it has no return at the budget.
    assert [cell.strip() for cell in rows["DCPU", "200"]] == ["–", "40 [30 – 50] (2), 10.0/s"]
    assert [cell.strip() for cell in rows["DCPU (eta2=None)", "200"]] == ["–", "7 (1), 10.0/s"]
    assert [cell.strip() for cell in rows["greedy", "200"]] == ["–", "60 (1), 10.0/s"]
    assert [cell.strip() for cell in rows["mbpo-like", "200"]] == ["–", "70 (1), 10.0/s"]
    assert len(rows) == 6
    # A system that stopped short of the budget (mbrl-lib's MBPO) has a row at an earlier budget
    # alone, beside every system that evaluated there; rows go by budget, then by system.
    mbpo = _curve_result("Cheetah", [("MBPO", 0, [0, 8], 0.5), ("MBPO", 1, [0, 6], 0.5)])
    short_budgets = headline_table([cheetah_short, mbpo], budgets=[100, 200])
    assert [tuple(cell.strip() for cell in line.split("|")[1:4]) for line in short_budgets.splitlines()[4:]] == [
        ("SAC", "100", "6 [5 – 6] (2), 100.0/s"),
        ("DCPU", "100", "9 (1), 10.0/s"),
        ("MBPO", "100", "7 [6 – 8] (2), 2.0/s"),
        ("SAC", "200", "11 [10 – 12] (2), 100.0/s"),
    ]
    figure = headline_plot([cheetah_short, cheetah_long, hopper, variants], tmp_path / "headline.png")
    assert figure.read_bytes()[:8] == PNG_SIGNATURE

    for stem, result in (("short", cheetah_short), ("long", cheetah_long), ("hopper", hopper), ("variants", variants)):
        (tmp_path / f"{stem}.json").write_text(json.dumps(result))
    readme, page = tmp_path / "README.md", tmp_path / "page.md"
    readme.write_text(f"intro\n{report.BEGIN}\nold\n{report.END}\n")
    argv = ["--results", str(tmp_path), "--out", str(page), "--readme", str(readme), "--budget", "200", "--headline"]
    report.main([*argv, "short", "long", "hopper", "variants"])
    block = readme.read_text().split(report.BEGIN)[1]
    assert table in block and "`short.json` (at commit aaaaaaa)" in block and "](headline.png)" in block
    (tmp_path / "profile.json").write_text(json.dumps({"kind": "profile"}))
    page.unlink()
    for stems, message in (
        (["short", "profile"], "sample-efficiency results only, not 'profile'"),
        (["short", "nope"], "no .*nope.json"),
    ):
        with pytest.raises(ValueError, match=message):
            report.main([*argv, *stems])
        assert not page.exists()  # refused before the page was written


@pytest.mark.parametrize(("n", "expected"), [(0, "0 seeds"), (1, "1 seed"), (3, "3 seeds")])
def test_a_count_is_singular_only_for_one(n: int, expected: str) -> None:
    assert counted(n, "seed") == expected


def test_a_dcpu_run_is_named_by_how_it_differs_from_the_zoo_entry_of_today() -> None:
    env_id = "HalfCheetah-v5"
    entry = hyperparameters(AlgoSpec.parse("dcpu"), env_id, 100_000)[1]
    recorded = {key: repr(value) for key, value in entry.items()}
    older = {**recorded, "model_kwargs": repr({**entry["model_kwargs"], "fit_steps": 4 * entry["model_kwargs"]["fit_steps"]})}
    del older["gradient_steps"]  # the package default then
    runs = {
        # an override the entry has since taken is the entry
        "override taken": {"label": f"dcpu:gradient_steps={entry['gradient_steps']}", "hyperparameters": recorded},
        "older entry": {"label": "dcpu", "hyperparameters": older},
        "ablation": {"label": "dcpu:eta2=None", "hyperparameters": {**recorded, "eta2": "None"}},
        "peer": {"label": "sac:learning_starts=5000", "algo": "SAC", "hyperparameters": {}},
    }
    names = {case: system_name({"algo": run.get("algo", "DCPU"), **run}, env_id) for case, run in runs.items()}
    default = inspect.signature(DCPU.__init__).parameters["gradient_steps"].default
    assert names == {
        "override taken": "DCPU",
        "older entry": f"DCPU (model_kwargs={older['model_kwargs']}, gradient_steps={default})",
        "ablation": "DCPU (eta2=None)",
        "peer": "SAC (learning_starts=5000)",
    }


def test_a_run_in_a_worker_process_is_the_run_in_process(tmp_path: Path) -> None:
    returns = {}
    for workers in (1, 2):
        argv = ["--env", "Pendulum-v1", "--algos", f"dcpu:{TINY_DCPU}", "--seeds", "0", "1", "--steps", "100"]
        argv += ["--eval-freq", "50", "--eval-episodes", "1", "--out-dir", str(tmp_path / str(workers))]
        result = sample_efficiency.main([*argv, "--experiment", "x", "--workers", str(workers), "--threads", "1"])
        returns[workers] = [[point["return"] for point in run["points"]] for run in result["runs"]]
    assert returns[1] == returns[2] and returns[1][0] != returns[1][1]


POOL_OF_ONE_SLEEPING_WORKER = """
import multiprocessing, os, time
from concurrent.futures import ProcessPoolExecutor
from benchmarks import sample_efficiency

if __name__ == "__main__":
    context = multiprocessing.get_context("spawn")
    cores = context.Manager().Queue()
    cores.put(sorted(os.sched_getaffinity(0))[0])
    with ProcessPoolExecutor(1, context, initializer=sample_efficiency._pin_to_core, initargs=(cores,)) as pool:
        print(pool.submit(os.getpid).result(), flush=True)
        pool.submit(time.sleep, 600).result()
"""


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="the workers' pinning needs Linux's sched_setaffinity")
def test_a_worker_ends_when_the_benchmark_is_killed() -> None:
    command = [sys.executable, "-c", POOL_OF_ONE_SLEEPING_WORKER]
    parent = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        worker = int(parent.stdout.readline())
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 30
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _alive(worker)
    finally:
        os.killpg(parent.pid, signal.SIGKILL)  # the pool's queue manager, and the worker if the test failed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"


def test_two_generations_under_one_cpu_name_are_told_apart(tmp_path: Path) -> None:
    result = _curve_result("Pendulum-v1", [("SAC", 0, [0, 5], 0.01), ("SAC", 1, [0, 6], 0.01)])
    zen5 = {"cpu": "AMD EPYC", "cpu_generation": "family 26 model 2, AVX512", "logical_cpus": 2}
    result["invocations"][0]["machine"] = dict(zen5, cpu_generation="family 23 model 49, AVX2")
    result["invocations"].append({"command": "cmd --append", "commit": "b" * 40, "machine": zen5})
    result["runs"][1]["invocation"] = 1
    (tmp_path / "grown.json").write_text(json.dumps(result))
    page = report.report(tmp_path, experiments=tmp_path)
    assert "on AMD EPYC (family 23 model 49, AVX2; 2 CPUs) and AMD EPYC (family 26 model 2, AVX512; 2 CPUs)." in page
    recorded = common.run_info("benchmarks.main_job", [])["machine"]["cpu_generation"]
    assert recorded.endswith(torch.backends.cpu.get_cpu_capability())


@pytest.mark.parametrize("native", [True, False])
def test_the_machine_records_and_names_whether_it_multiplies_bfloat16_natively(
    monkeypatch: pytest.MonkeyPatch, native: bool
) -> None:
    # fit_precision="auto" follows this probe: two machines' figures of one command differ by it.
    monkeypatch.setattr(trainer, "native_bfloat16", lambda device: native and device.type == "cpu")
    machine = common.run_info("benchmarks.step_cost", [])["machine"]
    assert machine["native_bfloat16"] is native
    named = report.machine_name(dict(machine, cpu="AMD EPYC", cpu_generation="family 26 model 2, AVX512", logical_cpus=2))
    support = "native bfloat16" if native else "no native bfloat16"
    assert named == f"AMD EPYC (family 26 model 2, AVX512; {support}; 2 CPUs)"
    # mbrl-lib's venv has no sb3_dcpu to ask, and results recorded before the probe have no field.
    assert "native_bfloat16" not in common.run_info("benchmarks.mbrl_mbpo", [], mbrl_mbpo.PACKAGES)["machine"]
    assert report.machine_name({"cpu": "cpu", "logical_cpus": 2}) == "cpu (2 CPUs)"


def test_a_result_grown_on_two_machines_names_both(tmp_path: Path) -> None:
    result = _curve_result("Pendulum-v1", [("SAC", 0, [0, 5], 0.01), ("SAC", 1, [0, 6], 0.01), ("SAC", 2, [0, 7], 0.01)])
    other = {"command": "cmd --append", "commit": "b" * 40, "machine": {"cpu": "other cpu", "logical_cpus": 4}}
    result["invocations"].append(other)
    result["invocations"].append(dict(other, command="cmd --append --seeds 2"))
    result["runs"][1]["invocation"], result["runs"][2]["invocation"] = 1, 2
    (tmp_path / "grown.json").write_text(json.dumps(result))
    page = report.report(tmp_path, experiments=tmp_path)
    assert "on cpu (2 CPUs) and other cpu (4 CPUs)." in page
    result["runs"] = result["runs"][1:]  # the first machine's runs replaced: only the other is named
    (tmp_path / "grown.json").write_text(json.dumps(result))
    assert "on other cpu (4 CPUs)." in report.report(tmp_path, experiments=tmp_path)
