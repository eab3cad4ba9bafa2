"""What every benchmark records beside its figures: the command, the machine, the versions."""

import argparse
import datetime
import hashlib
import json
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Callable
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import torch as th
import yaml

RESULTS = Path(__file__).parent / "results"
# One experiment, one file of a benchmark's options: benchmarks/experiments/<result file's stem>.yml.
EXPERIMENTS = Path(__file__).parent / "experiments"
ROOT = Path(__file__).resolve().parent.parent
# The code that determines the figures (git pathspecs): the report only reads them.
# The report and the tables and curve readings it builds from result files change no figure.
CODE = (
    "sb3_dcpu",
    "zoo_hyperparams",
    "benchmarks/*.py",
    *(f":(exclude)benchmarks/{name}.py" for name in ("report", "headline", "goals", "curves", "carry")),
)
_PACKAGES = ("sb3-dcpu", "stable-baselines3", "sb3-contrib", "torch", "gymnasium", "mujoco", "numpy")


def add_threads_argument(parser: argparse.ArgumentParser, per: str = "") -> None:
    """The ``--threads`` option every benchmark takes (0: torch's default)."""
    parser.add_argument("--threads", type=int, default=0, help=f"torch threads{per} (0: torch's default)")


def add_config_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--config`` option of the benchmarks whose experiments are files (:func:`parse_with_config`)."""
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="a YAML file of this command's options by their names (eval_freq: 250), e.g. benchmarks/experiments/*.yml; "
        "flags given beside it override its values",
    )


def parse_with_config(
    parser: argparse.ArgumentParser, argv: list[str] | None
) -> tuple[argparse.Namespace, dict[str, Any] | None]:
    """
    The parsed arguments, and the options of the ``--config`` file if there is one: they are
    read as the flags they name, put before the command line's own, which override them.

    :param parser: The benchmark's parser, with :func:`add_config_argument`.
    :param argv: The command line (default: this process's arguments).
    """
    arguments = sys.argv[1:] if argv is None else list(argv)
    path = parser.parse_known_args(arguments)[0].config
    if path is None:
        return parser.parse_args(arguments), None
    config = yaml.safe_load(path.read_text())
    options = set(vars(parser.parse_args([]))) - {"config"}
    unknown = sorted(set(config) - options) if isinstance(config, dict) else ["(not a mapping of options)"]
    if unknown:
        raise ValueError(f"{path}: {', '.join(unknown)} is not an option of this command: use {', '.join(sorted(options))}.")
    flags = []
    for name, value in config.items():
        flag = "--" + name.replace("_", "-")
        if isinstance(value, bool):  # a switch: true sets it
            flags += [flag] if value else []
        elif isinstance(value, list):
            flags += [flag, *map(str, value)]
        elif value is not None:  # null: the option's default
            flags.append(f"{flag}={value}")  # one token: a negative value is not read as a flag
    return parser.parse_args([*flags, *arguments]), config


def set_threads(threads: int) -> None:
    """Use ``threads`` torch threads; 0 keeps torch's default (the number of physical cores)."""
    if threads:
        th.set_num_threads(threads)


def _cpuinfo() -> dict[str, str]:
    """The first CPU's fields in Linux ``/proc/cpuinfo`` (empty elsewhere)."""
    cpuinfo = Path("/proc/cpuinfo")
    fields: dict[str, str] = {}
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
    return fields


def cpu_model() -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``), else what ``platform`` says."""
    return _cpuinfo().get("model name") or platform.processor() or "unknown"


def cpu_generation() -> str:
    """
    The CPU's family and model numbers (Linux ``/proc/cpuinfo``) and the vector instructions
    torch's kernels use: a VM can name two generations alike ("AMD EPYC"), and they differ
    in speed and, through their kernels, in the floats a seed gives.
    """
    fields = _cpuinfo()
    numbers = f"family {fields['cpu family']} model {fields['model']}, " if {"cpu family", "model"} <= fields.keys() else ""
    return f"{numbers}{th.backends.cpu.get_cpu_capability()}"


def versions(packages: tuple[str, ...] = _PACKAGES) -> dict[str, str]:
    """The installed versions of ``packages`` (``"not installed"`` for one that is not)."""
    found = {}
    for name in packages:
        try:
            found[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


def run_info(module: str, argv: list[str] | None = None, packages: tuple[str, ...] = _PACKAGES) -> dict[str, Any]:
    """
    The exact command (``python -m <module>`` and ``argv``, else this process's arguments), the
    machine, the versions of ``packages``, the commit and the code version.
    """
    arguments = sys.argv[1:] if argv is None else argv
    return {
        "command": " ".join(["python -m", module, *(shlex.quote(a) for a in arguments)]),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "platform": platform.platform(),
            "cpu": cpu_model(),
            "cpu_generation": cpu_generation(),
            "logical_cpus": os.cpu_count(),
            "torch_threads": th.get_num_threads(),
            "python": platform.python_version(),
            **_bfloat16_support(packages),
        },
        "versions": versions(packages),
        "commit": git_commit(),
        "code_version": code_version(),
    }


def _bfloat16_support(packages: tuple[str, ...]) -> dict[str, bool]:
    """
    Whether this CPU multiplies bfloat16 natively, for runs of sb3_dcpu: its model fits'
    ``fit_precision="auto"`` turns on it, so two machines' figures differ by it. mbrl-lib's venv
    has no sb3_dcpu to ask.
    """
    if "sb3-dcpu" not in packages:
        return {}
    from sb3_dcpu.dynamics.trainer import native_bfloat16

    return {"native_bfloat16": native_bfloat16(th.device("cpu"))}


def git_commit() -> str | None:
    """
    The checkout's commit, with ``+dirty`` when the code differs from it (``None`` outside a
    git checkout); results and the README, which benchmarks write, do not count.
    """
    code = ["sb3_dcpu", "benchmarks/*.py", "zoo_hyperparams", "pyproject.toml", "setup.cfg"]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True)
        status = subprocess.run(
            ["git", "status", "--porcelain", "--", *code], cwd=ROOT, capture_output=True, text=True, check=True
        )
    except (OSError, subprocess.CalledProcessError):
        return None
    return commit.stdout.strip() + ("+dirty" if status.stdout.strip() else "")


def code_version(root: Path = ROOT) -> str | None:
    """
    The version of the code that determines the figures: a SHA-1 over the git blob ids and
    paths of the files :data:`CODE` names in the working tree, tracked or new (ignored ones do
    not count). A commit that changes only the docs, the tests or the report keeps it; an
    uncommitted change to the code changes it. A clean checkout's version is that of its
    commit's ``git ls-tree -r`` entries. ``None`` outside a git checkout.

    :param root: The checkout.
    """
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard", "--", *CODE],
            cwd=root,
            capture_output=True,
            check=True,
        )
    except (OSError, subprocess.CalledProcessError):
        return None
    digest = hashlib.sha1()
    for name in sorted(set(listed.stdout.decode().split("\0")) - {""}):
        path = root / name
        if not (path.is_file() or path.is_symlink()):  # deleted, not yet committed
            continue
        # git stores a link as its target: hash what git would.
        data = os.readlink(path).encode() if path.is_symlink() else path.read_bytes()
        blob = hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()
        digest.update(f"{blob} {name}\n".encode())
    return digest.hexdigest()


def replace_atomically(path: Path, write: Callable[[Path], Any]) -> Path:
    """
    Write ``path`` through ``write(temporary_path)`` and rename it into place: a crash or a
    kill mid-write leaves the previous file, not half of a new one.

    :param path: The file to write.
    :param write: Writes the whole file to the path it is given.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)
    return path


def refuse_fresh_start(folder: Path, saved: tuple[str, ...]) -> None:
    """
    Refuse to start a run afresh in ``folder`` where it holds one of the files ``saved`` of an
    earlier run: its sittings would be lost, or a later ``--resume`` would return the old run's
    record as this one's.

    :param folder: The run's checkpoint folder.
    :param saved: The names of the files a saved run leaves there.
    """
    if any((folder / name).exists() for name in saved):
        raise ValueError(f"{folder} holds a saved run: pass --resume to continue it, or delete the folder to start it afresh.")


def counted(n: int, noun: str) -> str:
    """``n`` and the noun, plural unless ``n`` is 1: ``counted(1, "seed")`` is ``"1 seed"``."""
    return f"{n} {noun}{'s' * (n != 1)}"


def write_json(path: Path, data: dict[str, Any]) -> Path:
    return replace_atomically(path, lambda tmp: tmp.write_text(json.dumps(data, indent=2)))


def pyplot() -> Any:
    """matplotlib's pyplot on the file-only Agg backend (benchmarks run headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
