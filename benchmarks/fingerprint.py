"""A fingerprint of DCPU's behaviour: what a short fixed-seed run of each back end and mode ends with.

``python -m benchmarks.fingerprint --out a.json`` trains small DCPU models (one torch thread,
300 env steps, every back end and exploration mode) and writes the deterministic actions each
then takes on fixed observations. Two checkouts whose fingerprints are equal on one machine
run the same: a refactoring that must not change behaviour is checked by running this in both
and comparing the files (``--compare b.json`` does it and exits 1 on a difference).
"""

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_dcpu import DCPU

SMALL: dict[str, Any] = dict(
    policy_kwargs=dict(net_arch=[32, 32]),
    model_kwargs=dict(hidden_sizes=[32, 32], ensemble_size=3, max_epochs=5),
    learning_starts=100,
    gradient_steps=10,
    rollout_batch_size=64,
)
# Each back end's small settings (sac and ppo at their defaults).
SMALL_INNER: dict[str, dict[str, Any]] = {
    "sac": {},
    "ppo": {},
    "bptt": dict(horizon=3),
    "mpc": dict(population=16, elites=4, horizon=5, plan_states=8),
}
CASES: list[dict[str, Any]] = [
    {},
    {"inner_optimizer": "ppo", "rollout_length": 3},
    {"inner_optimizer": "bptt"},
    {"inner_optimizer": "mpc"},
    {"exploration": "psrl"},
    {"exploration": "ofu"},
    {"exploration": "greedy", "rollout_length": 3},
    {"eta2": "adaptive"},
    {"local_update": False},
]


def fingerprint(steps: int = 300, seed: int = 3) -> dict[str, list[float]]:
    """Each case's deterministic actions on four fixed observations after ``steps`` env steps."""
    th.set_num_threads(1)
    obs = np.random.default_rng(0).uniform(-1, 1, (4, 3)).astype(np.float32)
    prints = {}
    for case in CASES:
        inner_kwargs = SMALL_INNER[case.get("inner_optimizer", "sac")]
        model = DCPU("MlpPolicy", "Pendulum-v1", seed=seed, inner_kwargs=inner_kwargs, **{**SMALL, **case})
        model.learn(steps)
        prints[json.dumps(case, sort_keys=True)] = model.predict(obs, deterministic=True)[0].ravel().tolist()
    return prints


def main(argv: list[str] | None = None) -> dict[str, list[float]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--steps", type=int, default=300, help="env steps per run (100 are random)")
    parser.add_argument("--compare", type=Path, default=None, help="another checkout's fingerprint")
    args = parser.parse_args(argv)
    prints = fingerprint(args.steps)
    args.out.write_text(json.dumps(prints, indent=1))
    if args.compare is not None:
        other = json.loads(args.compare.read_text())
        differ = [case for case in prints if other.get(case) != prints[case]]
        print("the same run in every case" if not differ else f"different runs: {differ}")
        if differ:
            sys.exit(1)
    return prints


if __name__ == "__main__":
    main()
