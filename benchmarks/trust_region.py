"""How DCPU's trust regions bind: the KL of every policy handed on, against its threshold.

``python -m benchmarks.trust_region --env Pendulum-v1 --steps 2500 --seeds 0 1 2`` (or
``--config benchmarks/experiments/trust_region_<env>.yml``, the same options in a file) trains DCPU
(``--algo``: a spec of ``benchmarks/algos.py``, by default the zoo entry) and records, for each
constrained procedure and iteration, what :meth:`~sb3_dcpu.inner.base.InnerOptimizer.enforce_trust_region`
handed on: its KL to the reference on the procedure's own model states, eta, whether the trust
region was active (the full step went past eta), the fraction of the step kept and the
surrogate improvement. Written to ``benchmarks/results/trust_region_<env>.json`` with, per
procedure, the fraction of iterations whose KL exceeds eta (the bound), and among the active
ones the fraction that ends at 0.5 eta or more (the bound binds).
"""

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.algos import dcpu_model
from benchmarks.common import (
    RESULTS,
    add_config_argument,
    add_threads_argument,
    parse_with_config,
    run_info,
    set_threads,
    write_json,
)


def record_handed_on(model: Any) -> dict[str, list[dict[str, float]]]:
    """Wrap each learner's ``enforce_trust_region`` so that every policy it hands on is recorded."""
    records: dict[str, list[dict[str, float]]] = {}
    for learner in (model.local_learner, model.conservative_learner):
        rows = records.setdefault(learner.name, [])
        original = learner.enforce_trust_region

        def spy(
            obs: Any,
            bisections: int,
            rollout_ids: Any = None,
            original: Any = original,
            learner: Any = learner,
            rows: list = rows,
        ) -> Any:
            step = original(obs, bisections, rollout_ids)
            eta = learner.trust_region.current_eta()
            rows.append({"step": model.num_timesteps, "eta": eta, **step._asdict()})
            return step

        learner.enforce_trust_region = spy
    return records


def _in_band_share(ratios: list[float]) -> float | None:
    """The share of KL/eta ratios at 0.5 or more (``None`` for none)."""
    return sum(ratio >= 0.5 for ratio in ratios) / len(ratios) if ratios else None


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The bound (KL <= eta), how often it was active, and how close to eta the active iterations end."""
    constrained = [row for row in rows if row["eta"] is not None]
    if not constrained:
        return {"iterations": len(rows), "constrained": 0}
    active = [row for row in constrained if row["active"]]
    ratios = [row["kl"] / row["eta"] for row in active if row["eta"] > 0]
    # The acceptance rule cuts a step that lowers the surrogate, inside the band or not: the
    # bisection alone is judged on the active iterations it did not cut.
    uncut = [row["kl"] / row["eta"] for row in active if row["eta"] > 0 and row["acceptance_steps"] == 0]
    return {
        "iterations": len(rows),
        "constrained": len(constrained),
        "over_eta": sum(row["kl"] > row["eta"] * (1 + 1e-6) for row in constrained),
        "max_kl_over_eta": max(row["kl"] / row["eta"] for row in constrained if row["eta"] > 0),
        "active": len(active),
        "active_in_band": _in_band_share(ratios),
        "active_median_kl_over_eta": float(np.median(ratios)) if ratios else None,
        "active_uncut": len(uncut),
        "active_uncut_in_band": _in_band_share(uncut),
        "dropped": sum(row["fraction"] == 0.0 for row in constrained),
        # Steps the acceptance rule cut because they lowered the surrogate.
        "cut_by_acceptance": sum(row["acceptance_steps"] > 0 for row in constrained),
        "median_improvement": float(np.median([row["improvement"] for row in constrained])),
        "median_eta": float(np.median([row["eta"] for row in constrained])),
    }


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, dict[str, Any] | None]:
    """
    The command's options and, with ``--config``, that file's content.

    :param argv: The command line (default: this process's arguments).
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_config_argument(parser)
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--algo", default="dcpu", help="a DCPU spec, e.g. dcpu:eta2='adaptive'")
    parser.add_argument("--steps", type=int, default=2500, help="real env steps, random ones included")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    add_threads_argument(parser)
    parser.add_argument("--out", type=Path, default=None, help="default: benchmarks/results/trust_region_<env>.json")
    return parse_with_config(parser, argv)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args, config = parse_args(argv)
    # Before the runs: the code they ran is the checkout's now.
    info = {**run_info("benchmarks.trust_region", argv), "config": config}
    set_threads(args.threads)
    runs = []
    for seed in args.seeds:
        model, source = dcpu_model(args.algo, args.env, args.steps, seed)
        records = record_handed_on(model)
        model.learn(args.steps)
        runs.append({"seed": seed, "summary": {name: summarize(rows) for name, rows in records.items()}, "records": records})
        print(f"seed {seed}: " + "; ".join(f"{name} {summary}" for name, summary in runs[-1]["summary"].items()), flush=True)
    pooled = {name: summarize([row for run in runs for row in run["records"][name]]) for name in runs[0]["records"]}
    result = {
        "kind": "trust_region",
        "env": args.env,
        "algo": args.algo,
        "hyperparameters": source,
        "steps": args.steps,
        "seeds": args.seeds,
        "summary": pooled,
        "runs": runs,
        **info,
    }
    write_json(args.out or RESULTS / f"trust_region_{args.env}.json", result)
    return result


if __name__ == "__main__":
    main()
