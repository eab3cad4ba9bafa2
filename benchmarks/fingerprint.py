"""A fingerprint of DCPU's behaviour (what a short fixed-seed run of each back end and mode ends with), or of the simulator.

``python -m benchmarks.fingerprint --out a.json`` trains small DCPU models (one torch thread,
300 env steps, every back end and exploration mode) and writes the deterministic actions each
then takes on fixed observations. Two checkouts whose fingerprints are equal on one machine
run the same: a refactoring that must not change behaviour is checked by running this in both
and comparing the files (``--compare b.json`` does it and exits 1 on a difference).

``--env InvertedPendulum-v5 --algos dcpu psrl ...`` fingerprints benchmark specs instead
(``benchmarks/algos.py``: each at the env's zoo entry, as the benchmarks run it) on the env's
first reset observations: whether a result file's rows made at an older commit are what the
current code gives, spec by spec (``--steps`` must then pass the zoo entry's
``learning_starts``).

``--physics HalfCheetah-v5 Hopper-v5 ...`` fingerprints the simulator instead: each env's
observations and rewards along ``--steps`` steps of actions drawn from a fixed seed. A run
continued in a later sitting on another install (a newer mujoco, say) is the same experiment
where the two installs' files are equal on one machine.
"""

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from benchmarks.algos import dcpu_model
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


def spec_fingerprint(env_id: str, specs: list[str], steps: int, seed: int = 0) -> dict[str, list[float]]:
    """Each benchmark spec's deterministic actions on ``env_id``'s first four reset observations after ``steps`` env steps."""
    th.set_num_threads(1)
    env = gym.make(env_id)
    obs = np.stack([env.reset(seed=i)[0] for i in range(4)])
    prints = {}
    for spec in specs:
        model, _ = dcpu_model(spec, env_id, steps, seed)
        model.learn(steps)
        prints[spec] = model.predict(obs, deterministic=True)[0].ravel().tolist()
    return prints


def physics_fingerprint(env_ids: list[str], steps: int, seed: int = 0) -> dict[str, str]:
    """
    Each env's trajectory under uniform random actions drawn from ``seed``, every reset seeded
    too, as a SHA-256 of its observations and rewards: two installs agree only bit for bit.
    """
    prints = {}
    for env_id in env_ids:
        env = gym.make(env_id)
        actions = np.random.default_rng(seed)
        obs, _ = env.reset(seed=seed)
        digest = hashlib.sha256(obs.tobytes())
        for step in range(steps):
            obs, reward, terminated, truncated, _ = env.step(actions.uniform(env.action_space.low, env.action_space.high))
            digest.update(np.float64(reward).tobytes())
            if terminated or truncated:
                obs, _ = env.reset(seed=seed + step + 1)
            digest.update(obs.tobytes())
        prints[env_id] = digest.hexdigest()
    return prints


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--steps", type=int, default=300, help="env steps per run (100 of the small cases' are random)")
    parser.add_argument("--physics", nargs="+", default=None, help="envs whose simulation to fingerprint instead")
    parser.add_argument("--compare", type=Path, default=None, help="another checkout's fingerprint")
    parser.add_argument("--env", default=None, help="with --algos: the env the specs run on")
    parser.add_argument("--algos", nargs="+", default=None, help="benchmark specs to fingerprint instead of the small cases")
    parser.add_argument("--seed", type=int, default=0, help="with --algos: the runs' seed; with --physics: the actions' seed")
    args = parser.parse_args(argv)
    if (args.env is None) != (args.algos is None):
        parser.error("--env and --algos go together: the specs to fingerprint and the env they run on")
    if args.physics is not None and args.algos is not None:
        parser.error("--physics fingerprints the simulator, --algos benchmark specs: give one of them")
    if args.physics is not None:
        prints: dict[str, Any] = physics_fingerprint(args.physics, args.steps, args.seed)
    elif args.algos is not None:
        prints = spec_fingerprint(args.env, args.algos, args.steps, args.seed)
    else:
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
