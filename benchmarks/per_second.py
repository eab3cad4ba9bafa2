"""Return per training second: configurations compared at equal wall-clock, not at equal env steps.

A configuration that does less work per env step (fewer policy updates, a shorter model fit)
gets further in the same training time; what it buys is read off the same seconds. Each cell
is, over a configuration's seeds, the return of each seed's latest evaluation at or before
that many training seconds, and the env steps it was at; a seed whose run ended sooner does
not count there (it might have gone on improving), and the cell says how many counted.
"""

from typing import Any

import numpy as np

from benchmarks.algos import system_name


def latest_by(points: list[dict[str, float]], seconds: float) -> dict[str, float] | None:
    """The last evaluation at or before ``seconds`` of training; ``None`` if the run ended sooner."""
    if points[-1]["train_seconds"] < seconds:
        return None
    return [point for point in points if point["train_seconds"] <= seconds][-1]


def _cell(points: list[dict[str, float]], seeds: int) -> str:
    if not points:
        return f"– (0 of {seeds} seeds ran this long)"
    returns = [point["return"] for point in points]
    steps = np.median([point["steps"] for point in points])
    spread = f" [{min(returns):,.0f} – {max(returns):,.0f}]" if len(points) > 1 else ""
    return f"{np.median(returns):,.0f}{spread} ({len(points)} of {seeds}) at {steps:,.0f} steps"


def per_second_table(results: list[dict[str, Any]], seconds: list[float]) -> str:
    """
    One row per configuration (each result file's systems, named as in the headline, in
    order), one column per budget in training seconds.

    :param results: Sample-efficiency result files on one env and one machine type.
    :param seconds: The budgets in training seconds.
    """
    envs = sorted({result["env"] for result in results})
    if len(envs) != 1:
        raise ValueError(f"Return per second compares configurations on one env, not {envs}: pass results of one task.")
    header = "| experiment | configuration | " + " | ".join(f"{s:,.0f} s" for s in seconds) + " |"
    lines = [
        f"**{envs[0]}**: return at equal training seconds, median [range] over the seeds that ran that long, "
        "each at its latest evaluation by then, and the median env steps it was at; "
        "a configuration is named by the settings it ran with that today's zoo entry does not have.",
        "",
        header,
        "| --- | --- |" + " --- |" * len(seconds),
    ]
    for result in results:
        names = [system_name(run, result["env"]) for run in result["runs"]]
        for name in dict.fromkeys(names):
            runs = [run for run, other in zip(result["runs"], names, strict=True) if other == name]
            cells = []
            for budget in seconds:
                points = [point for run in runs if (point := latest_by(run["points"], budget)) is not None]
                cells.append(_cell(points, len(runs)))
            lines.append(f"| `{result['experiment']}` | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
