"""The headline comparison: several tasks' sample-efficiency results in one table and one figure.

Each system (a run's algorithm, with its settings other than ``steps``) gets a row at
each headline budget where it has a return (mbrl-lib's MBPO at 20,000 steps, beside every
other system there), and another at each longer budget runs went to (SAC at 500,000 steps,
say); rows go by budget, so that systems at equal env steps are side by side; each task is a
column. A cell is the median return over seeds at that budget, its range and the number of
seeds, and the median real env steps per training second up to it. A seed counts once per
system and task (its longest run), and only runs that reached the budget count for it, so a
cell never mixes budgets.
"""

from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.algos import system_name
from benchmarks.common import counted, pyplot


def _grouped(results: list[dict[str, Any]]) -> tuple[list[str], list[str], dict[tuple[str, str], list[dict[str, Any]]]]:
    """The envs and systems in the order they come, and per (system, env) its longest run of each seed, by seed."""
    longest: dict[tuple[str, str, int], dict[str, Any]] = {}
    for result in results:
        for run in result["runs"]:
            key = (system_name(run, result["env"]), result["env"], run["seed"])
            if key not in longest or run["steps"] > longest[key]["steps"]:
                longest[key] = run
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for (system, env, _), run in sorted(longest.items()):
        groups.setdefault((system, env), []).append(run)
    envs = list(dict.fromkeys(result["env"] for result in results))
    return envs, list(dict.fromkeys(system for system, _, _ in longest)), groups


def _point_at(run: dict[str, Any], steps: int) -> dict[str, Any] | None:
    return next((point for point in run["points"] if point["steps"] == steps), None)


def _cell(points: list[dict[str, Any]]) -> str:
    if not points:
        return "–"
    returns = [point["return"] for point in points]
    speed = np.median([point["steps"] / point["train_seconds"] for point in points])
    spread = f" [{min(returns):,.0f} – {max(returns):,.0f}]" if len(points) > 1 else ""
    return f"{np.median(returns):,.0f}{spread} ({len(points)}), {speed:.1f}/s"


def headline_table(results: list[dict[str, Any]], budgets: list[int]) -> str:
    """
    The table: one row per budget and system with a return there (each of ``budgets``, then each
    longer one runs reached), one column per env.

    :param results: Sample-efficiency result files (``kind`` ``"sample_efficiency"``).
    :param budgets: The headline budgets in real env steps; each run must have evaluated there to count.
    """
    envs, systems, groups = _grouped(results)
    lines = [
        f"Return of the deterministic policy at each budget: median [range] (seeds), and real env steps per "
        f"training second up to it. Evaluation every {_eval_freqs(results)} steps.",
        "",
        "| system | budget (steps) | " + " | ".join(envs) + " |",
        "| --- | --- |" + " --- |" * len(envs),
    ]
    longer = {run["steps"] for runs in groups.values() for run in runs if run["steps"] > max(budgets)}
    for steps in sorted({*budgets, *longer}):
        for system in systems:
            points = [
                [point for run in groups.get((system, env), []) if (point := _point_at(run, steps)) is not None]
                for env in envs
            ]
            if any(points):
                lines.append(f"| {system} | {steps:,} | " + " | ".join(map(_cell, points)) + " |")
    return "\n".join(lines)


def _eval_freqs(results: list[dict[str, Any]]) -> str:
    return " or ".join(f"{freq:,}" for freq in sorted({result["protocol"]["eval_freq"] for result in results}))


def headline_plot(results: list[dict[str, Any]], path: Path) -> Path:
    """Per env, median and min-max band over seeds against real env steps (top) and training hours (bottom)."""
    plt = pyplot()
    envs, systems, groups = _grouped(results)
    colors = plt.get_cmap("tab10")
    fig, axes = plt.subplots(2, len(envs), figsize=(4.5 * len(envs), 7), squeeze=False)
    for column, env in enumerate(envs):
        for index, system in enumerate(systems):
            seeds = groups.get((system, env), [])
            if not seeds:
                continue
            # The steps every seed evaluated at, matched by step (not by position in the curve).
            common = sorted(set.intersection(*({point["steps"] for point in run["points"]} for run in seeds)))
            at = [[_point_at(run, step) for step in common] for run in seeds]
            returns = np.array([[point["return"] for point in points] for points in at])
            steps = np.array(common)
            hours = np.median([[point["train_seconds"] / 3600 for point in points] for points in at], axis=0)
            label = f"{system} ({counted(len(seeds), 'seed')})"
            for row, x in enumerate((steps, hours)):
                ax = axes[row][column]
                ax.plot(x, np.median(returns, axis=0), color=colors(index), label=label)
                ax.fill_between(x, returns.min(axis=0), returns.max(axis=0), color=colors(index), alpha=0.2)
        axes[0][column].set_title(env)
        axes[0][column].set_xlabel("real env steps")
        axes[1][column].set_xlabel("training wall-clock hours (median over seeds)")
        axes[0][column].legend(fontsize=7, frameon=False)
    for row in axes:
        row[0].set_ylabel("eval return (median, min-max band)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
