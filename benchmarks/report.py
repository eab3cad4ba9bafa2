"""The benchmark pages, generated from the result files: never edited by hand.

``python -m benchmarks.report`` writes ``benchmarks/README.md``: the protocol and the tables
of every ``benchmarks/results/*.json``, each with the commands, commits and machine that
produced it. ``--readme README.md --headline <experiment>`` also rewrites the part of the
README between ``<!-- benchmarks:begin -->`` and ``<!-- benchmarks:end -->`` with that one
experiment's table and figure; ``--headline`` with several experiments puts there instead
their combined table, one column per task and rows at each ``--budget`` (``benchmarks/headline.py``),
and its figure ``results/headline.png``. Where the README has a ``<!-- speed:begin -->`` ... ``<!-- speed:end -->``
block, ``--readme`` fills it with the speed goals' table (``benchmarks/goals.py``).

Sample-efficiency tables: per algorithm, the median over seeds (and the range) of the real
env steps and training seconds until the first evaluation at or above the threshold, the
final return, real env steps per training second and the paper's monotonic improvement. A
seed that never reaches the threshold counts as infinitely slow, so a median over seeds
that mostly failed reads "not reached".
"""

import argparse
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import EXPERIMENTS, RESULTS, ROOT
from benchmarks.curves import first_reaching, monotonicity
from benchmarks.goals import speed_goals_table
from benchmarks.headline import headline_plot, headline_table
from benchmarks.per_second import per_second_table

BEGIN, END = "<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"
SPEED_BEGIN, SPEED_END = "<!-- speed:begin -->", "<!-- speed:end -->"


def _median_range(values: list[float], fmt: str) -> str:
    finite = [v for v in values if math.isfinite(v)]
    median = float(np.median(values))
    if not math.isfinite(median):
        return f"not reached ({len(finite)}/{len(values)} seeds did)"
    spread = f" [{fmt.format(min(values))}–{fmt.format(max(values))}]" if len(values) > 1 else ""
    unreached = f", {len(values) - len(finite)} seed(s) not reached" if len(finite) < len(values) else ""
    return f"{fmt.format(median)}{spread}{unreached}"


def summarize(result: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per algorithm label: medians over its seeds."""
    rows = []
    threshold = result.get("threshold")
    for label in dict.fromkeys(run["label"] for run in result["runs"]):
        runs = [run for run in result["runs"] if run["label"] == label]
        row: dict[str, Any] = {
            "label": label,
            "seeds": sorted(run["seed"] for run in runs),
            "budget": int(np.median([run["steps"] for run in runs])),
            "final_return": [run["points"][-1]["return"] for run in runs],
            "steps_per_second": [run["steps"] / run["train_seconds"] for run in runs],
        }
        if threshold is not None:
            reached = [first_reaching(run["points"], threshold) for run in runs]
            row["steps_to_threshold"] = [math.inf if p is None else p["steps"] for p in reached]
            row["seconds_to_threshold"] = [math.inf if p is None else p["train_seconds"] for p in reached]
            largest, fraction = zip(*(monotonicity(run["points"], threshold) for run in runs), strict=True)
            row["largest_drop"] = [value for value in largest if not math.isnan(value)]
            row["drop_fraction"] = list(fraction)
        if all("trust_region" in run for run in runs):
            row["trust_region"] = _trust_region_cells(runs)
        rows.append(row)
    return rows


def _trust_region_cells(runs: list[dict[str, Any]]) -> tuple[str, str]:
    """
    Over a label's seeds, per procedure (the local one, then the executed one: conservative,
    or greedy/psrl/ofu): the median fraction of its active iterations that end at 0.5 eta or
    more (in brackets, of those the acceptance rule did not cut, where the runs recorded it), and
    how many policies went past eta; "–" for a procedure with no trust region.
    """
    in_band, past = [], []
    for slot in range(2):
        summaries = [list(run["trust_region"].values())[slot] for run in runs]
        if not any(summary["constrained"] for summary in summaries):
            in_band.append("–")
            past.append("–")
            continue
        fractions = [summary["active_in_band"] for summary in summaries if summary.get("active_in_band") is not None]
        uncut = [summary["active_uncut_in_band"] for summary in summaries if summary.get("active_uncut_in_band") is not None]
        cell = f"{np.median(fractions):.2f}" if fractions else "never active"
        in_band.append(f"{cell} ({np.median(uncut):.2f})" if uncut else cell)
        past.append(str(sum(summary["over_eta"] for summary in summaries if summary["constrained"])))
    return " / ".join(in_band), " / ".join(past)


def sample_efficiency_table(result: dict[str, Any]) -> str:
    rows = summarize(result)
    threshold = result.get("threshold")
    horizon = f", horizon {result['max_episode_steps']}" if result.get("max_episode_steps") else ""
    lines = [
        f"**{result['env']}**{horizon} (experiment `{result['experiment']}`): random policy {result['random_return']:.0f}; "
        f"evaluation every {result['protocol']['eval_freq']} steps, {result['protocol']['eval_episodes']} episodes.",
        "",
    ]
    header = ["algorithm", "seeds", "budget (steps)"]
    if threshold is not None:
        header += [f"steps to ≥ {threshold:g}", f"seconds to ≥ {threshold:g}"]
    baseline = next((row for row in rows if row["label"].partition(":")[0] == "sac"), None)
    if threshold is not None and baseline is not None:
        header += ["steps / SAC's (medians)"]
    header += ["final return", "env steps / s"]
    if threshold is not None:
        header += [f"largest drop after ≥ {threshold:g}", "evaluations that drop"]
    trust_regions = any("trust_region" in row for row in rows)
    if trust_regions:
        uncut = any("active_uncut" in summary for run in result["runs"] for summary in run.get("trust_region", {}).values())
        kept = "; in brackets, of those the acceptance rule did not cut" if uncut else ""
        header += [f"active trust regions ending ≥ 0.5 η (local / executed{kept})", "policies past η (local / executed)"]
    lines += ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for row in rows:
        cells = [f"`{row['label']}`", " ".join(map(str, row["seeds"])), str(row["budget"])]
        if threshold is not None:
            cells += [_median_range(row["steps_to_threshold"], "{:.0f}"), _median_range(row["seconds_to_threshold"], "{:.0f}")]
            if baseline is not None:
                ours, theirs = (float(np.median(r["steps_to_threshold"])) for r in (row, baseline))
                cells.append(f"{ours / theirs:.2f}" if math.isfinite(ours) and math.isfinite(theirs) and theirs > 0 else "–")
        cells += [_median_range(row["final_return"], "{:.0f}"), _median_range(row["steps_per_second"], "{:.1f}")]
        if threshold is not None:
            cells += [
                _median_range(row["largest_drop"], "{:.0f}") if row["largest_drop"] else "–",
                _median_range(row["drop_fraction"], "{:.2f}"),
            ]
        if trust_regions:
            cells += list(row.get("trust_region", ("–", "–")))
        lines.append("| " + " | ".join(cells) + " |")
    adaptive = adaptive_eta_lines(result)
    return "\n".join(lines + ([""] + adaptive if adaptive else []))


def adaptive_eta_lines(result: dict[str, Any]) -> list[str]:
    """What Corollary 1's threshold was in the runs of each label that set ``eta2="adaptive"``."""
    lines = []
    for label in dict.fromkeys(run["label"] for run in result["runs"]):
        runs = [run for run in result["runs"] if run["label"] == label]
        if not all(run.get("hyperparameters", {}).get("eta2") == repr("adaptive") for run in runs):
            continue
        medians = [run["trust_region"]["conservative"]["median_eta"] for run in runs]
        lines.append(f"`{label}`: η2 along a run (each run's median) {_median_range(medians, '{:.2g}')} over its seeds.")
    return lines


def micro_table(result: dict[str, Any]) -> str:
    threads = result["machine"]["torch_threads"]
    lines = [f"**Hot paths** ({threads} torch thread(s); ratio = ms / baseline ms, measured in the same run):", ""]
    lines += ["| hot path | ms | baseline | baseline ms | ratio |", "| --- | --- | --- | --- | --- |"]
    for case in result["cases"]:
        lines.append(
            f"| {case['name']} | {case['ms']:.2f} | {case['baseline']} | {case['baseline_ms']:.2f} | {case['ratio']:.2f} |"
        )
    return "\n".join(lines)


def _transitions(result: dict[str, Any]) -> str:
    """What a profile's steps followed: its random transitions, where the file records them."""
    return f"{result['transitions']:,} random transitions" if "transitions" in result else "learning starts"


def profile_table(result: dict[str, Any]) -> str:
    total = result["seconds_per_iteration"]
    lines = [
        f"**One DCPU iteration** (`{result.get('algo', 'dcpu')}` on {result['env']}, {result['iterations']} iterations of "
        f"{result['steps_per_iteration']:.0f} real steps after {_transitions(result)}; the model fits that fell in them "
        "are spread over them):",
        "",
        "| part of one iteration | seconds | share |",
        "| --- | --- | --- |",
    ]
    for part, seconds in result["parts_per_iteration"].items():
        lines.append(f"| {part} | {seconds:.3f} | {seconds / total:.0%} |")
    lines.append(f"| **total** | {total:.3f} | 100% |")
    return "\n".join(lines)


def saturation_table(result: dict[str, Any]) -> str:
    stds = [str(std) for std in result["stds"]]
    lines = [
        f"**POPLIN-P's perturbations against a saturating actor** (`{result['algo']}` on {result['env']}, seed "
        f"{result['seed']}; the latest {result['states']} real states, {result['draws']} perturbations per state and std):",
        "",
        "| steps | eval return (the policy, no planner) | mean abs pre-tanh mean | share with abs > 2 | "
        + " | ".join(f"action change, std {std}" for std in stds)
        + " |",
        "| --- | --- | --- | --- | " + " | ".join("---" for _ in stds) + " |",
    ]
    for point in result["points"]:
        changes = " | ".join(f"{point['mean_abs_action_change'][std]:.3f}" for std in stds)
        lines.append(
            f"| {point['steps']} | {point['return']:.0f} | {point['mean_abs_pre_tanh']:.2f} | "
            f"{point['saturated_share']:.2f} | {changes} |"
        )
    return "\n".join(lines)


def trust_region_table(result: dict[str, Any]) -> str:
    lines = [
        f"**How the trust regions bind** (`{result['algo']}` on {result['env']}, {result['steps']} steps, seeds "
        f"{' '.join(map(str, result['seeds']))}; every iteration's handed-on policy):",
        "",
        "| procedure | iterations | KL above η | active (full step past η) | active ending at ≥ 0.5 η "
        "| active and not cut by the acceptance rule: ending at ≥ 0.5 η "
        "| median KL/η when active | cut by the acceptance rule | median η |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, summary in result["summary"].items():
        if not summary.get("constrained"):
            continue
        in_band = "–" if summary["active_in_band"] is None else f"{summary['active_in_band']:.1%}"
        if "active_uncut" not in summary:
            uncut_in_band = "not recorded"
        elif summary["active_uncut_in_band"] is None:
            uncut_in_band = "–"
        else:
            uncut_in_band = f"{summary['active_uncut_in_band']:.1%} of {summary['active_uncut']}"
        median = "–" if summary["active_median_kl_over_eta"] is None else f"{summary['active_median_kl_over_eta']:.3f}"
        lines.append(
            f"| {name} | {summary['constrained']} | {summary['over_eta']} | {summary['active']} | {in_band} "
            f"| {uncut_in_band} | {median} | {summary['cut_by_acceptance']} | {summary['median_eta']:.3g} |"
        )
    return "\n".join(lines)


def memory_table(result: dict[str, Any]) -> str:
    points = result["points"]
    full = next((p for p in points if p["steps"] >= result["buffer_size"]), points[-1])
    lines = [
        f"**Resident memory of a long DCPU run** (DCPU on {result['env']}, {result['steps']} steps, a replay buffer of "
        f"{result['buffer_size']} transitions, {result['gradient_steps']} gradient steps per procedure and iteration, "
        f"seed {result['seed']}): growth over the second half {result['growth_second_half']:+.1%}.",
        "",
        "| when | env steps | resident memory (MiB) |",
        "| --- | --- | --- |",
    ]
    for when, point in (("first record", points[0]), ("replay buffer full", full), ("end", points[-1])):
        lines.append(f"| {when} | {point['steps']} | {point['rss_mib']:.0f} |")
    return "\n".join(lines)


def step_cost_table(result: dict[str, Any]) -> str:
    threads = result["machine"]["torch_threads"]
    repeats = result.get("repeats", 1)
    each = f"the median [range] of {repeats} measurements" if repeats > 1 else "one measurement"
    lines = [
        f"**What a real env step costs** ({result['env']}, seed {result['seed']}, {threads} torch thread(s); after a "
        f"replay buffer of random-action transitions; {each} a case; ratio to the first row at the same data, "
        "measured in the same run):",
        "",
        "| algorithm | transitions | timed steps | ms per env step | ratio | model fit on the critical path (ms/step) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for case in result["cases"]:
        fit = case["parts_ms_per_step"].get("model_fit")
        cost = f"{case['ms_per_step']:.1f}"
        if repeats > 1:
            costs = [r["ms_per_step"] for r in case["repeats"]]
            cost += f" [{min(costs):.1f}–{max(costs):.1f}]"
        lines.append(
            f"| `{case['label']}` | {case['transitions']} | {case['steps']} | {cost} | "
            f"{case['ratio']:.2f} | {'–' if fit is None else f'{fit:.1f}'} |"
        )
    return "\n".join(lines)


def resume_drift_table(result: dict[str, Any]) -> str:
    stop = result["stop_at"]
    lines = [
        f"**A run stopped at {stop} steps and resumed in a new process** ({result['env']}, `{result['algo']}`, "
        f"{result['steps']} steps; evaluation every {result['protocol']['eval_freq']} steps, "
        f"{result['protocol']['eval_episodes']} episodes), beside the same seed left alone:",
        "",
        "| seed | curve up to the stop | final return, uninterrupted | final return, resumed | difference | "
        "largest difference after the stop |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for run in result["runs"]:
        whole, resumed = run["uninterrupted"], run["resumed"]
        before = [p["return"] for p in whole if p["steps"] <= stop]
        same = before == [p["return"] for p in run["first_sitting"] if p["steps"] <= stop]
        after = [abs(a["return"] - b["return"]) for a, b in zip(whole, resumed, strict=True) if a["steps"] > stop]
        lines.append(
            f"| {run['seed']} | {'identical' if same else 'differs'} | {whole[-1]['return']:.1f} | "
            f"{resumed[-1]['return']:.1f} | {resumed[-1]['return'] - whole[-1]['return']:+.1f} | {max(after):.1f} |"
        )
    finals = [run["uninterrupted"][-1]["return"] for run in result["runs"]]
    lines += ["", f"Range of the uninterrupted final returns over seeds: {min(finals):.1f} to {max(finals):.1f}."]
    return "\n".join(lines)


def main_job_table(result: dict[str, Any]) -> str:
    runs = result["runs"]
    seconds = _median_range([run["train_seconds"] for run in runs], "{:,.0f}")
    job_seconds = _median_range([run["job_seconds"] for run in runs], "{:,.0f}")
    returns = _median_range([run["mean_return"] for run in runs], "{:,.0f}")
    # Older jobs trained for all their timesteps and recorded no stopping return.
    steps = _median_range([run.get("steps", result["timesteps"]) for run in runs], "{:,.0f}")
    stop_at = runs[0].get("stop_at")
    budget = f"{result['timesteps']:,} env steps"
    if stop_at is not None:
        # Older jobs recorded no check size: they checked on 10 episodes, one at a time.
        check = f"{runs[0].get('check_episodes', 10)}-episode check"
        budget = f"at most {budget}, stopping at a {check} ≥ {stop_at:g}"
    # Older results did not record the load or the hyperparameters: their cells say so.
    loads = [run["load_average"] for run in runs if "load_average" in run]
    load = _median_range(loads, "{:.1f}") if len(loads) == len(runs) else "not recorded"
    kwargs = runs[0].get("hyperparameters")
    if kwargs is None:
        ran_with = "Hyperparameters: not recorded in this result (the zoo entry at its commit)."
    else:
        settings = ", ".join(f"`{key}={value!r}`" for key, value in kwargs.items()) or "none"
        ran_with = f"Hyperparameters ({runs[0]['hyperparameters_from']}): {settings}."
    lines = [
        f"**The main job** (`python -m sb3_dcpu`, {result['env']}, {budget}, its zoo entry and "
        f"one torch thread, on {result['cores']} core(s); deterministic evaluation over 10 episodes):",
        "",
        f"| seeds | env steps | training seconds | whole job's seconds | load average at each start | final return | "
        f"seeds ≥ {result['threshold']:g} |",
        "| --- | --- | --- | --- | --- | --- | --- |",
        f"| {' '.join(str(run['seed']) for run in runs)} | {steps} | {seconds} | {job_seconds} | {load} | {returns} | "
        f"{sum(run['mean_return'] >= result['threshold'] for run in runs)} of {len(runs)} |",
        "",
        ran_with,
    ]
    return "\n".join(lines)


TABLES = {
    "sample_efficiency": sample_efficiency_table,
    "micro": micro_table,
    "profile": profile_table,
    "saturation": saturation_table,
    "trust_region": trust_region_table,
    "memory": memory_table,
    "step_cost": step_cost_table,
    "resume_drift": resume_drift_table,
    "main_job": main_job_table,
}
# The benchmarks whose experiments are option files (benchmarks/experiments/<result file's stem>.yml).
CONFIGURED = {"sample_efficiency": "benchmarks.sample_efficiency", "trust_region": "benchmarks.trust_region"}
# Configurations compared at equal training seconds (benchmarks/per_second.py): the result
# files of one task and machine type, and the budgets in training seconds.
PER_SECOND = (
    (("dcpu_halfcheetah", "lean_halfcheetah", "lean_halfcheetah_bfloat16", "fit_cost_halfcheetah"), (1_000, 2_000, 3_500)),
    (("updates_hopper",), (500, 1_000, 2_000)),
)
# The plot beside a result file, by kind: its alt text.
PLOTS = {
    "sample_efficiency": "{env}: return against env steps and seconds",
    "memory": "{env}: resident memory against env steps",
}


def report(
    results_dir: Path, relative_to: Path | None = None, only: str | None = None, experiments: Path = EXPERIMENTS
) -> str:
    """
    The tables of every result file in ``results_dir``, each with its command lines, commits and
    machine, the command that reruns its experiment file, and the plots linked relative to
    ``relative_to``; with ``only``, the table of ``<only>.json`` alone with its commits and
    machine (its commands are on the page).

    :param results_dir: The result files.
    :param relative_to: The folder the page is in (default: the working directory).
    :param only: The stem of the one result file to report.
    :param experiments: The experiment files (``<result file's stem>.yml``).
    """
    sections = []
    paths = sorted(results_dir.glob("*.json")) if only is None else [results_dir / f"{only}.json"]
    for path in paths:
        result = json.loads(path.read_text())
        table = TABLES.get(result.get("kind", ""))
        if table is None:
            continue
        invocations, where = _provenance(result)
        if only is None:
            how = "; ".join(sorted({f"`{inv['command']}` {_at_commit(inv)}" for inv in invocations}))
        else:
            how = f"{len(invocations)} command(s) {', '.join(sorted({_at_commit(inv) for inv in invocations}))}"
        config = experiments / f"{path.stem}.yml"
        rerun = ""
        if result["kind"] in CONFIGURED and config.exists():
            rerun = f" Rerun: `python -m {CONFIGURED[result['kind']]} --config {os.path.relpath(config, ROOT)}`."
        section = f"{table(result)}\n\n<sub>`{path.name}`, from {how} on {where}.{rerun}</sub>"
        plot = path.with_suffix(".png")
        if result["kind"] in PLOTS and plot.exists():
            link = os.path.relpath(plot, relative_to or Path.cwd())
            section += f"\n\n![{PLOTS[result['kind']].format(env=result['env'])}]({link})"
        sections.append(section)
    return "\n\n".join(sections)


def per_second_sections(results_dir: Path) -> str:
    """The tables of :data:`PER_SECOND` whose result files are all in ``results_dir``."""
    sections = []
    for stems, seconds in PER_SECOND:
        paths = [results_dir / f"{stem}.json" for stem in stems]
        if all(path.exists() for path in paths):
            files = ", ".join(f"`{path.name}`" for path in paths)
            table = per_second_table([json.loads(path.read_text()) for path in paths], list(seconds))
            sections.append(f"{table}\n\n<sub>From {files} (their commands are above).</sub>")
    if not sections:
        return ""
    return "## Return per training second\n\n" + "\n\n".join(sections)


def _provenance(result: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
    """The invocations whose runs are still in the result file, and the machines they ran on."""
    invocations = result.get("invocations", [result])
    used = {run.get("invocation") for run in result.get("runs", [])}
    if used and None not in used:
        invocations = [invocations[i] for i in sorted(used)]
    # Seeds grown in sittings can run on different machines: each is named, in order of use.
    machines = [machine_name(inv["machine"]) for inv in invocations]
    return invocations, " and ".join(dict.fromkeys(machines))


def machine_name(machine: dict[str, Any]) -> str:
    """
    A result's machine as the pages name it: its CPU, the generation and whether it multiplies
    bfloat16 natively where they were recorded, and its logical CPUs.
    """
    bfloat16 = {True: "native bfloat16", False: "no native bfloat16"}.get(machine.get("native_bfloat16"))
    details = [detail for detail in (machine.get("cpu_generation"), bfloat16) if detail]
    details.append(f"{machine['logical_cpus']} CPUs")
    return f"{machine['cpu']} ({'; '.join(details)})"


def _at_commit(invocation: dict[str, Any]) -> str:
    commit = invocation.get("commit")
    return f"(at commit {commit[:7]}{'+dirty' if commit.endswith('+dirty') else ''})" if commit else "(commit not recorded)"


def replace_between_markers(text: str, body: str, begin: str = BEGIN, end: str = END) -> str:
    if begin not in text or end not in text:
        raise ValueError(f"The README has no {begin} ... {end} block to fill: add the two markers where the tables go.")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{body}\n{end}{tail}"


PAGE_HEAD = """# Benchmarks

<!-- Generated by `python -m benchmarks.report` from benchmarks/results/: do not edit. -->

Every figure is measured by a script in `benchmarks/` on this project's machines (2-core
VMs, 24 GiB, no GPU, torch's CPU build); each table's footer gives the command, the commit
and the CPU. Compare figures within one machine only. Each learning run is pinned to one
core (each run's record says which) with one torch thread; the other core ran other work, so
wall-clock figures carry that noise.

**Protocol, fixed before the runs** (`benchmarks/sample_efficiency.py`): every
`--eval-freq` real steps the deterministic policy plays `--eval-episodes` episodes (each
table's header says how many) on a separate env whose resets are seeded 10000, 10001, ...
(the same episodes for every algorithm and seed); the time axis is training time (evaluation
time subtracted, and in the runs whose record has `resumed_at` checkpoint saves too). The
evaluation at step k comes before the training step due at k: DCPU's policy there has
trained on the data up to its previous iteration (`train_freq` steps earlier), SAC's up to
step k-1. "Steps to ≥ X" is the first evaluation
at or above X; medians over seeds, with the range in brackets; a seed that never gets there
counts as infinitely slow. "Largest drop after ≥ X" is the paper's monotonic improvement:
the largest fall between consecutive evaluations once a run has reached X, and "evaluations
that drop" the share of consecutive evaluations whose return falls. SAC runs with rl-zoo3's
hyperparameters for the env, or the library's defaults where the zoo has none (with
`learning_starts` 10,000, or 1,000 for a budget under 100,000 steps); DCPU with
`zoo_hyperparams/dcpu.yml`'s entry at the run's commit. The paper's other systems and
DCPU's ablations are DCPU's configuration with one change (`benchmarks/algos.py`), at equal
compute: a system with one policy procedure takes twice the updates and model rollouts per
iteration of each of DCPU's two.

**Peers.** SB3's SAC and sb3-contrib's TQC and CrossQ run through
`benchmarks/sample_efficiency.py`. mbrl-lib's MBPO runs in a venv of its own
(`bash benchmarks/mbrl_env.sh` makes `.venv-mbrl`: mbrl 0.2.0 without its pins, with the
project's gymnasium and MuJoCo and a Hydra that imports on Python 3.11), with mbrl-lib's own
configs for HalfCheetah, Hopper and Walker2d on the v5 tasks, evaluated by the same protocol
(`benchmarks/protocol.py`): `.venv-mbrl/bin/python -m benchmarks.mbrl_mbpo --env
HalfCheetah-v5 --seeds 0 1 2 --steps 20000`. Its budget counts every real env step, its
5,000 random exploration steps included. `mbpo-like` is `greedy` (DCPU's configuration with
MBPO's sampler) at MBPO's settings, a stand-in named for what it is.

**An experiment is a file** of the benchmark's options in `benchmarks/experiments/`, named
for its result file; each footer gives the command that reruns it. Runs are added to a
result file (`--append`) only at the code version its runs were made at: a digest of
`sb3_dcpu/`, `zoo_hyperparams/` and the benchmark scripts, recorded beside the commit.
Files written before that rule may mix the commits their footers list.
Experiments whose results are still to come (runs longer than a sitting, grown a seed at a
time) wait in `benchmarks/experiments/planned/`, and move up beside the others when their
first runs land. Their checkpoints cross from one sitting's machine to the next in git:
`python -m benchmarks.carry pack CKPT` copies each run's newest save into
`benchmarks/sittings/` (compacted, checked to restore), `unpack CKPT` writes it back for
`--resume`; `benchmarks.mbrl_mbpo`'s saves (`state.pt`) too, compressed whole.

"""


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=RESULTS)
    parser.add_argument("--out", type=Path, default=RESULTS.parent / "README.md", help="the generated page")
    parser.add_argument("--readme", type=Path, default=None, help="also rewrite this file's benchmarks block")
    parser.add_argument(
        "--headline",
        nargs="+",
        default=None,
        help="with --readme: the experiment whose table goes there, or several to combine",
    )
    parser.add_argument(
        "--budget",
        type=int,
        nargs="+",
        default=[100_000],
        help="the combined table's budgets in env steps (default: 100000)",
    )
    args = parser.parse_args(argv)
    combined = len(args.headline or []) > 1
    # Checked before any file is written: a wrong stem must not leave a half-regenerated page.
    results = headline_results(args.results, args.headline) if combined else []
    # The page lives beside its results folder (benchmarks/README.md): its links are relative to that.
    sections = (report(args.results, args.results.parent), per_second_sections(args.results))
    page = PAGE_HEAD + "\n\n".join(filter(None, sections)) + "\n"
    args.out.write_text(page)
    if args.readme is not None:
        if combined:
            body = combined_headline(args.results, args.headline, results, args.budget, args.readme.parent)
        else:
            body = report(args.results, args.readme.parent, only=args.headline[0] if args.headline else None)
        text = replace_between_markers(args.readme.read_text(), body)
        if SPEED_BEGIN in text:  # the speed goals' table, where the README has its block
            text = replace_between_markers(text, speed_goals_table(args.results), SPEED_BEGIN, SPEED_END)
        args.readme.write_text(text)
    return page


def headline_results(results_dir: Path, stems: list[str]) -> list[dict[str, Any]]:
    """The result files to combine, each checked to be a sample-efficiency result."""
    results = []
    for stem in stems:
        path = results_dir / f"{stem}.json"
        if not path.exists():
            raise ValueError(f"--headline {stem}: there is no {path}; name result files by their stem.")
        results.append(json.loads(path.read_text()))
        if results[-1].get("kind") != "sample_efficiency":
            raise ValueError(f"--headline {stem}: combines sample-efficiency results only, not {results[-1].get('kind')!r}.")
    return results


def combined_headline(
    results_dir: Path, stems: list[str], results: list[dict[str, Any]], budgets: list[int], relative_to: Path
) -> str:
    """The combined table of several experiments' result files, its footer and its figure (written beside them)."""
    footers = []
    for stem, result in zip(stems, results, strict=True):
        invocations, where = _provenance(result)
        footers.append(f"`{stem}.json` {', '.join(sorted({_at_commit(inv) for inv in invocations}))} on {where}")
    link = os.path.relpath(headline_plot(results, results_dir / "headline.png"), relative_to)
    return (
        f"{headline_table(results, budgets)}\n\n<sub>From {'; '.join(footers)}; the commands are on the benchmarks page.</sub>"
        f"\n\n![Return against env steps and training hours, per task]({link})"
    )


if __name__ == "__main__":
    main()
