"""Resident memory of a long DCPU run: flat once the buffers are full?

``python -m benchmarks.memory --env InvertedPendulum-v5 --steps 30000 --buffer-size 5000 --seed 0``
writes ``benchmarks/results/memory.json`` (``--out``: the RSS curve, the machine, the package
versions, the exact command) and ``memory.png`` beside it. The policy-update settings are
cut down (``--gradient-steps``) so that the run is short; the buffers, rollouts and model
fits are DCPU's own, and those are what could grow.
"""

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from benchmarks.common import RESULTS, pyplot, run_info, write_json
from sb3_dcpu import DCPU


def rss_mib() -> float:
    """Resident set size of this process (Linux ``/proc``)."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * 4096 / 2**20


class RecordRSS(BaseCallback):
    def __init__(self, every: int) -> None:
        super().__init__()
        self.every = every
        self.points: list[tuple[int, float, float]] = []
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            self.points.append((self.num_timesteps, rss_mib(), time.perf_counter() - self.start))
        return True


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="InvertedPendulum-v5")
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--buffer-size", type=int, default=5_000)
    parser.add_argument("--gradient-steps", type=int, default=10)
    parser.add_argument("--every", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS / "memory.json", help="the result file; the plot goes beside it")
    args = parser.parse_args(argv)
    info = run_info("benchmarks.memory", argv)  # before the run: the code it ran is the checkout's now

    model = DCPU(
        "MlpPolicy",
        args.env,
        seed=args.seed,
        buffer_size=args.buffer_size,
        learning_starts=1000,
        gradient_steps=args.gradient_steps,
        model_kwargs=dict(max_epochs=5),
    )
    recorder = RecordRSS(args.every)
    model.learn(args.steps, callback=recorder)
    steps, rss, seconds = (np.array(column) for column in zip(*recorder.points, strict=True))
    half = steps >= args.steps / 2
    growth = float((rss[half][-1] - rss[half][0]) / rss[half][0])
    result = {
        "kind": "memory",
        **info,
        "env": args.env,
        "steps": args.steps,
        "buffer_size": args.buffer_size,
        "gradient_steps": args.gradient_steps,
        "seed": args.seed,
        "points": [
            {"steps": int(s), "rss_mib": float(r), "seconds": float(t)} for s, r, t in zip(steps, rss, seconds, strict=True)
        ],
        "growth_second_half": growth,
    }
    write_json(args.out, result)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(steps, rss)
    ax.axvline(args.buffer_size, color="gray", linestyle="--", label=f"replay buffer full ({args.buffer_size})")
    ax.set_xlabel("real env steps")
    ax.set_ylabel("resident memory (MiB)")
    ax.set_title(f"DCPU on {args.env}: growth over the second half {growth:+.1%}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out.with_suffix(".png"), dpi=100)
    plt.close(fig)
    print(f"RSS growth over the second half: {growth:+.2%} ({rss[half][0]:.0f} -> {rss[half][-1]:.0f} MiB)")
    return result


if __name__ == "__main__":
    main()
