"""The speed goals' table: each goal of the speed work beside what the result files measure.

Every figure is read from a result file in ``benchmarks/results/`` (named in the table's
footer, whose own footer on the benchmarks page gives its command): the cost of a real env
step on HalfCheetah-v5 against SAC's in the same run (``step_cost_HalfCheetah-v5.json``),
the seconds to -200 on Pendulum-v1 against SAC's beside it (:data:`WALLCLOCK`: the results
with runs of today's zoo entry and SAC side by side, each ratio shown, the goal met only if all
meet it), the main job over its seeds (``main_job_Pendulum-v1.json``) and the return per env
step that the speed settings must not lose (:data:`RETURNS`: the runs before the speed work
and since).
"""

import json
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.algos import system_name
from benchmarks.common import counted
from benchmarks.curves import first_reaching

STEPS_PER_SECOND_GOAL = 30.0
GROWTH_GOAL = 1.3
SAC_RATIO_GOAL = 3.0
MAIN_JOB_SECONDS_GOAL = 60.0
# The return per env step the speed work must not lose: (env, steps, the run of the settings
# before it, the run of the zoo entry's settings since, or None where there is none), each as
# (result file, label). HalfCheetah's entry since is lean_halfcheetah's settings (its runs
# evaluate 10 episodes, the earlier ones 5, on the same seeded starts).
RETURNS = (
    (
        "HalfCheetah-v5",
        10_000,
        ("speed_halfcheetah", "dcpu"),
        ("lean_halfcheetah", "dcpu:gradient_steps=25,model_kwargs={'fit_steps':250}"),
    ),
    ("Pusher-v5", 30_000, ("pusher", "dcpu:steps=30000"), ("pusher_entry", "dcpu")),
)

# The Pendulum-v1 results where today's zoo entry ran beside SAC on the same core.
WALLCLOCK = ("ent_coef_pendulum",)

SOURCES = {
    "step_cost": "step_cost_HalfCheetah-v5",
    **{stem: stem for stem in WALLCLOCK},
    "main_job": "main_job_Pendulum-v1",
    **{run[0]: run[0] for *_, before, since in RETURNS for run in (before, since) if run is not None},
}


def _load(results_dir: Path) -> dict[str, dict[str, Any]]:
    results = {}
    for key, stem in SOURCES.items():
        path = results_dir / f"{stem}.json"
        if not path.exists():
            raise ValueError(f"The speed goals' table reads {path}, which is missing: run its benchmark first.")
        results[key] = json.loads(path.read_text())
    return results


def _yes(met: bool) -> str:
    return "yes" if met else "**no**"


def _cost(result: dict[str, Any], label: str, transitions: int) -> float:
    return next(c["ms_per_step"] for c in result["cases"] if c["label"] == label and c["transitions"] == transitions)


def _seconds_to(result: dict[str, Any], system: str) -> float:
    """
    The median over seeds of ``system``'s training seconds to its first evaluation at the
    threshold (inf: never); ``"DCPU"`` is the runs of the env's zoo entry today
    (:func:`benchmarks.algos.system_name`).
    """
    seconds = []
    for run in result["runs"]:
        if system_name(run, result["env"]) == system:
            first = first_reaching(run["points"], result["threshold"])
            seconds.append(np.inf if first is None else first["train_seconds"])
    if not seconds:
        raise ValueError(f"{result['experiment']}.json has no run of {system}: rerun it at today's zoo entry.")
    return float(np.median(seconds))


def _return_at(result: dict[str, Any], label: str, steps: int) -> float:
    """The median over the seeds of ``label`` of the return at ``steps``."""
    returns = [p["return"] for run in result["runs"] if run["label"] == label for p in run["points"] if p["steps"] == steps]
    if not returns:
        raise ValueError(f"{result['experiment']}.json has no return of {label!r} at {steps} steps.")
    return float(np.median(returns))


def _fit_precision(machine: dict[str, Any]) -> str:
    """What the entry's ``fit_precision="auto"`` turned into on the step costs' CPU, where it was recorded."""
    native = machine.get("native_bfloat16")
    if native is None:
        return ""
    return " (bfloat16 model fits: a CPU with native bfloat16)" if native else " (float32 model fits: no native bfloat16)"


def _repeats(cost: dict[str, Any]) -> str:
    repeats = cost.get("repeats", 1)
    return f", medians of {repeats} measurements" if repeats > 1 else ""


def speed_goals_table(results_dir: Path) -> str:
    """The table, one row per goal (measured, goal, met), and its footer naming the result files."""
    r = _load(results_dir)
    cost = r["step_cost"]
    low, high = min(c["transitions"] for c in cost["cases"]), max(c["transitions"] for c in cost["cases"])
    dcpu = {n: _cost(cost, "dcpu", n) for n in (low, high)}
    sac = {n: _cost(cost, "sac", n) for n in (low, high)}
    rate = {n: 1000.0 / dcpu[n] for n in (low, high)}
    growth = dcpu[high] / dcpu[low]
    ratios = {n: dcpu[n] / sac[n] for n in (low, high)}
    walls = []
    for stem in WALLCLOCK:
        sac = next(system_name(run, r[stem]["env"]) for run in r[stem]["runs"] if run["algo"] == "SAC")
        walls.append((stem, _seconds_to(r[stem], "DCPU"), _seconds_to(r[stem], sac)))
    wall = r[WALLCLOCK[0]]
    job = r["main_job"]
    job_s = [run["job_seconds"] for run in job["runs"]]  # the whole job: "finishes in under a minute"
    reached = sum(run["mean_return"] >= job["threshold"] for run in job["runs"])
    rows = [
        (
            f"{cost['env']} (zoo entry): env steps/s",
            f"{rate[low]:.1f} at {low:,} transitions, {rate[high]:.1f} at {high:,}",
            f"≥ {STEPS_PER_SECOND_GOAL:g}",
            _yes(min(rate.values()) >= STEPS_PER_SECOND_GOAL),
        ),
        (
            f"step cost at {high:,} / at {low:,}",
            f"{growth:.2f}×",
            f"≤ {GROWTH_GOAL:g}×",
            _yes(growth <= GROWTH_GOAL),
        ),
        (
            "step cost / SAC's, same run",
            f"{ratios[low]:.1f}× at {low:,}, {ratios[high]:.1f}× at {high:,}",
            f"≤ {SAC_RATIO_GOAL:g}×",
            _yes(max(ratios.values()) <= SAC_RATIO_GOAL),
        ),
        (
            f"{wall['env']}: seconds to {wall['threshold']:g} / SAC's",
            "; ".join(f"{dcpu_s:.0f} / {sac_s:.0f} = {dcpu_s / sac_s:.2f}× (`{stem}`)" for stem, dcpu_s, sac_s in walls),
            "< 1×",
            _yes(all(dcpu_s < sac_s for _, dcpu_s, sac_s in walls)),
        ),
        (
            f"main job ({counted(job['cores'], 'core')}), seeds {job['seeds'][0]}-{job['seeds'][-1]}: "
            f"seconds; seeds ≥ {job['threshold']:g}",
            f"{np.median(job_s):.0f} [{min(job_s):.0f}–{max(job_s):.0f}]; {reached} of {len(job_s)}",
            f"< {MAIN_JOB_SECONDS_GOAL:g}; every seed",
            _yes(max(job_s) < MAIN_JOB_SECONDS_GOAL and reached == len(job_s)),
        ),
    ]
    for env, steps, (before_stem, before_label), since in RETURNS:
        before = _return_at(r[before_stem], before_label, steps)
        goal = f"{env}: return at {steps:,} steps, now / before"
        if since is None:
            rows.append((goal, f"not rerun / {before:,.0f}", "no lower", "not measured"))
            continue
        now = _return_at(r[since[0]], since[1], steps)
        rows.append((goal, f"{now:,.0f} / {before:,.0f}", "no lower", _yes(now >= before)))
    lines = ["| goal | measured | target | met |", "| --- | --- | --- | --- |"]
    lines += [f"| {' | '.join(row)} |" for row in rows]
    files = ", ".join(f"`{stem}`" for stem in SOURCES.values())
    lines += [
        "",
        f"<sub>Step costs of seed {cost['seed']}{_repeats(cost)}{_fit_precision(cost['machine'])}, the rest medians "
        "over seeds, "
        f"from {files} ([benchmarks](benchmarks/README.md): commands, commits).</sub>",
    ]
    return "\n".join(lines)
