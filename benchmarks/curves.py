"""What the report reads off an evaluation curve (a run's ``points``, in order of steps)."""

import math


def first_reaching(points: list[dict[str, float]], threshold: float) -> dict[str, float] | None:
    """The first evaluation at or above ``threshold``, ``None`` if there is none."""
    return next((p for p in points if p["return"] >= threshold), None)


def monotonicity(points: list[dict[str, float]], threshold: float) -> tuple[float, float]:
    """
    The paper's monotonic improvement, per run: the largest drop between consecutive
    evaluations after the first one at or above ``threshold`` (0 if none, NaN if never
    reached), and the fraction of consecutive evaluations whose return drops.
    """
    returns = [p["return"] for p in points]
    drops = [before - after for before, after in zip(returns[:-1], returns[1:], strict=True)]
    first = next((i for i, value in enumerate(returns) if value >= threshold), None)
    after = drops[first:] if first is not None else []
    largest = math.nan if first is None else max([0.0, *after])
    return largest, (sum(d > 0 for d in drops) / len(drops) if drops else 0.0)
