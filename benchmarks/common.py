"""What every benchmark records beside its figures: the command, the machine, the versions."""

import argparse
import datetime
import json
import os
import platform
import shlex
import subprocess
import sys
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import torch as th

RESULTS = Path(__file__).parent / "results"
_PACKAGES = ("sb3-dcpu", "stable-baselines3", "sb3-contrib", "torch", "gymnasium", "mujoco", "numpy")


def add_threads_argument(parser: argparse.ArgumentParser, per: str = "") -> None:
    """The ``--threads`` option every benchmark takes (0: torch's default)."""
    parser.add_argument("--threads", type=int, default=0, help=f"torch threads{per} (0: torch's default)")


def set_threads(threads: int) -> None:
    """Use ``threads`` torch threads; 0 keeps torch's default (the number of physical cores)."""
    if threads:
        th.set_num_threads(threads)


def cpu_model() -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``), else what ``platform`` says."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def versions() -> dict[str, str]:
    found = {}
    for name in _PACKAGES:
        try:
            found[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


def run_info(module: str, argv: list[str] | None = None) -> dict[str, Any]:
    """The exact command (``python -m <module>`` and ``argv``, else this process's arguments), the machine, the versions."""
    arguments = sys.argv[1:] if argv is None else argv
    return {
        "command": " ".join(["python -m", module, *(shlex.quote(a) for a in arguments)]),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "platform": platform.platform(),
            "cpu": cpu_model(),
            "logical_cpus": os.cpu_count(),
            "torch_threads": th.get_num_threads(),
            "python": platform.python_version(),
        },
        "versions": versions(),
        "commit": git_commit(),
    }


def git_commit() -> str | None:
    """
    The checkout's commit, with ``+dirty`` when the code differs from it (``None`` outside a
    git checkout); results and the README, which benchmarks write, do not count.
    """
    root = Path(__file__).resolve().parent.parent
    code = ["sb3_dcpu", "benchmarks/*.py", "zoo_hyperparams", "pyproject.toml", "setup.cfg"]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        status = subprocess.run(
            ["git", "status", "--porcelain", "--", *code], cwd=root, capture_output=True, text=True, check=True
        )
    except (OSError, subprocess.CalledProcessError):
        return None
    return commit.stdout.strip() + ("+dirty" if status.stdout.strip() else "")


def write_json(path: Path, data: dict[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)  # a crash mid-write leaves the previous file, not half a JSON
    return path


def pyplot() -> Any:
    """matplotlib's pyplot on the file-only Agg backend (benchmarks run headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
