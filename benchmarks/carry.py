"""
Carry the checkpoints of runs longer than a sitting to the next machine, through git.

``--checkpoint-dir`` lies outside git, and the next sitting may start on a new machine with
nothing but a clone of ``main``: a 100,000-step run that needs three sittings would never end.

    python -m benchmarks.carry pack CKPT      # at the end of a sitting, then commit benchmarks/sittings/
    python -m benchmarks.carry unpack CKPT    # at the start of the next, then --resume as before

``pack`` (once the runs have stopped: a run saving meanwhile deletes the save being read)
copies the newest save of every run under ``CKPT`` (each folder with a ``curve.json``) into
``benchmarks/sittings/``, in the same folders, small enough to commit. A run of
:class:`benchmarks.sample_efficiency.Checkpoint` (its ``curve.json`` names the save's
``step_<N>`` folder; a run of a checkout older than those folders is its own save, as the
peers' result files were made and are appended to) is copied as its model and its replay
buffer without the unfilled rows and without the next observations that are the following
row's observation, compressed (``replay_buffer.xz``); the buffer it writes is read back and
compared with the saved one, array for array, before it replaces the older copy. A run of
:class:`benchmarks.mbrl_mbpo.Checkpoint` (``"layout": "state.pt"``) is one pickle of
mbrl-lib's objects, which this venv cannot unpickle: it is compressed whole
(``state.pt.xz``) and read back byte for byte. ``unpack`` writes the files back as
``--resume`` reads them, equal to the saved ones; a run whose save under
``CKPT`` is as new or newer is left alone, as ``pack`` leaves a copy as new or newer. A
``curve.json`` whose save's files are gone (a machine restored without them) counts as no
save, so the copy is written over it. A finished run's copy is deleted with
``git rm -r``, once its record is in ``benchmarks/results/``.
"""

import argparse
import json
import lzma
import pickle
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl

from benchmarks.common import replace_atomically

SITTINGS = Path(__file__).parent / "sittings"
# The files of a whole save, by the layout its curve.json names: under --checkpoint-dir, and as
# pack_run copies them. "sb3": benchmarks.sample_efficiency's runs; "state.pt": benchmarks.mbrl_mbpo's.
LAYOUTS = {
    "sb3": {"save": ("model.zip", "replay_buffer.pkl"), "copy": ("model.zip", "replay_buffer.xz")},
    "state.pt": {"save": ("state.pt",), "copy": ("state.pt.xz",)},
}


def _rows(buffer: ReplayBuffer) -> int:
    return buffer.buffer_size if buffer.full else buffer.pos


def _bytes(value: np.ndarray, per: int) -> np.ndarray:
    """``value``'s bytes, ``per`` bytes a row: equal rows are equal bit for bit (-0.0 is not 0.0, NaN is NaN)."""
    return np.ascontiguousarray(value).view(np.uint8).reshape(-1, per)


def compact(buffer: ReplayBuffer) -> dict[str, Any]:
    """
    ``buffer``'s state without what :func:`expand` can restore bit for bit: the rows past the
    filled ones where they all hold one value (as allocated), and each next observation equal
    to the observation of the row after it (all but an episode's last, in a buffer of one env).

    :param buffer: The replay buffer (array observations; other attributes are kept whole).
    """
    state = dict(vars(buffer))
    rows, trimmed = _rows(buffer), {}
    for name, value in state.items():
        if isinstance(value, np.ndarray) and value.shape[:1] == (buffer.buffer_size,):
            tail = _bytes(value[rows:], value.itemsize)
            if tail.size == 0 or (tail == tail[0]).all():
                trimmed[name] = value[rows:].flat[0] if tail.size else None
                state[name] = value[:rows].copy()
    successors = None
    if {"observations", "next_observations"} <= trimmed.keys() and rows > 1:
        obs, nxt = state["observations"], state["next_observations"]
        row = obs[0].nbytes
        successors = np.flatnonzero(np.all(_bytes(nxt[:-1], row) == _bytes(obs[1:], row), axis=1))
        state["next_observations"] = np.delete(nxt, successors, axis=0)
    return {"class": type(buffer), "state": state, "trimmed": trimmed, "successors": successors}


def expand(packed: dict[str, Any]) -> ReplayBuffer:
    """The replay buffer :func:`compact` was given."""
    state = dict(packed["state"])
    successors = packed["successors"]
    if successors is not None:
        obs, kept = state["observations"], state["next_observations"]
        nxt = np.empty_like(obs)
        others = np.setdiff1d(np.arange(len(obs)), successors, assume_unique=True)
        nxt[successors], nxt[others] = obs[successors + 1], kept
        state["next_observations"] = nxt
    for name, fill in packed["trimmed"].items():
        value = state[name]
        full = np.full((state["buffer_size"], *value.shape[1:]), 0 if fill is None else fill, dtype=value.dtype)
        full[: len(value)] = value
        state[name] = full
    buffer = packed["class"].__new__(packed["class"])
    buffer.__dict__.update(state)
    return buffer


def _differences(saved: ReplayBuffer, restored: ReplayBuffer) -> list[str]:
    names = set(vars(saved)) | set(vars(restored))
    differ = []
    for name in sorted(names):
        a, b = getattr(saved, name, None), getattr(restored, name, None)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            same = (
                isinstance(a, np.ndarray)
                and isinstance(b, np.ndarray)
                and (a.shape, a.dtype) == (b.shape, b.dtype)
                and a.tobytes() == b.tobytes()
            )
        else:
            same = type(a) is type(b) and (a == b or repr(a) == repr(b))
        if not same:
            differ.append(name)
    return differ


def _runs(root: Path) -> list[Path]:
    """The run folders under ``root``: those with a ``curve.json``."""
    # A pack killed midway leaves its new copy or the old one beside the run's folder: not runs.
    return sorted(path.parent for path in root.rglob("curve.json") if path.parent.suffix not in (".tmp", ".old"))


def _steps(run: Path) -> int:
    return json.loads((run / "curve.json").read_text())["steps"]


def _save(curve: dict[str, Any]) -> str:
    """The folder of the run's save, relative to the run's: ``step_<N>``, or the run's own (``""``) in the older layout."""
    return curve.get("folder", "")


def _layout(curve: dict[str, Any]) -> str:
    """The layout of the save ``curve`` names, a key of :data:`LAYOUTS` (sample_efficiency's runs name none)."""
    return curve.get("layout", "sb3")


def _files(curve: dict[str, Any], side: str) -> tuple[str, ...]:
    """The files of the save ``curve`` names: under ``--checkpoint-dir`` (``side="save"``) or as copied (``"copy"``)."""
    return LAYOUTS[_layout(curve)][side]


def _held_steps(run: Path, side: str) -> int | None:
    """
    The steps of the save ``run`` holds, ``None`` if it holds none: no ``curve.json``, or one
    whose save lacks any of its files.

    :param run: A run folder, under ``--checkpoint-dir`` or ``benchmarks/sittings/``.
    :param side: ``"save"`` (under ``--checkpoint-dir``) or ``"copy"`` (as :func:`pack_run` writes it).
    """
    if not (run / "curve.json").exists():
        return None
    curve = json.loads((run / "curve.json").read_text())
    save = run / _save(curve)
    return curve["steps"] if all((save / name).exists() for name in _files(curve, side)) else None


def _compressed_buffer(save: Path) -> bytes:
    """``save``'s replay buffer as ``replay_buffer.xz`` holds it, once it is checked to expand to the saved one."""
    buffer = load_from_pkl(save / "replay_buffer.pkl")
    data = lzma.compress(pickle.dumps(compact(buffer), protocol=pickle.HIGHEST_PROTOCOL), preset=6)
    differ = _differences(buffer, expand(pickle.loads(lzma.decompress(data))))
    if differ:
        raise ValueError(f"{save}: its replay buffer's compact copy differs in {', '.join(differ)}; nothing was written.")
    return data


def _compressed_state(save: Path) -> bytes:
    """``save``'s ``state.pt`` as ``state.pt.xz`` holds it, once it is checked to decompress to the same bytes."""
    saved = (save / "state.pt").read_bytes()
    data = lzma.compress(saved, preset=6)
    if lzma.decompress(data) != saved:
        raise ValueError(f"{save}: its state.pt's compressed copy does not read back as it; nothing was written.")
    return data


def pack_run(run: Path, to: Path) -> bool:
    """
    Copy ``run``'s newest save into ``to`` (compacted and compressed), replacing what ``to``
    held, unless ``to`` holds a copy as new or newer; ``True`` if it was written.

    :param run: A run folder of ``--checkpoint-dir``.
    :param to: The folder its copy goes to.
    """
    held = _held_steps(to, "copy")
    if held is not None and held >= _steps(run):
        return False
    curve = json.loads((run / "curve.json").read_text())
    folder = _save(curve)
    save = run / folder
    if _layout(curve) == "sb3":
        copied = {"model.zip": (save / "model.zip").read_bytes(), "replay_buffer.xz": _compressed_buffer(save)}
    else:
        copied = {"state.pt.xz": _compressed_state(save)}
    staging, old = to.with_name(to.name + ".tmp"), to.with_name(to.name + ".old")
    shutil.rmtree(staging, ignore_errors=True)
    (staging / folder).mkdir(parents=True)
    for name, data in copied.items():
        (staging / folder / name).write_bytes(data)
    shutil.copy2(run / "curve.json", staging / "curve.json")
    # Renames only, so that a kill at any moment leaves a whole copy, old or new, under a name _runs reads.
    shutil.rmtree(old, ignore_errors=True)
    if to.exists():
        to.rename(old)
    staging.rename(to)
    shutil.rmtree(old, ignore_errors=True)
    return True


def unpack_run(copy: Path, run: Path) -> bool:
    """
    Write ``copy`` (from :func:`pack_run`) back into ``run`` as ``--resume`` reads it, unless
    ``run`` holds a save as new or newer; ``True`` if it was written.

    :param copy: A run's folder under ``benchmarks/sittings/``.
    :param run: The run's folder under ``--checkpoint-dir``.
    """
    held = _held_steps(run, "save")
    if held is not None and held >= _steps(copy):
        return False
    curve = json.loads((copy / "curve.json").read_text())
    folder = _save(curve)
    save = run / folder
    save.mkdir(parents=True, exist_ok=True)
    if _layout(curve) == "sb3":
        shutil.copy2(copy / folder / "model.zip", save / "model.zip")
        buffer = expand(pickle.loads(lzma.decompress((copy / folder / "replay_buffer.xz").read_bytes())))
        save_to_pkl(save / "replay_buffer.pkl", buffer)
    else:
        state = lzma.decompress((copy / folder / "state.pt.xz").read_bytes())
        replace_atomically(save / "state.pt", lambda tmp: tmp.write_bytes(state))
    # curve.json last, as both Checkpoints write it: it names a whole save or none.
    replace_atomically(run / "curve.json", lambda tmp: shutil.copy2(copy / "curve.json", tmp))
    return True


def main(argv: list[str] | None = None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.strip().split("\n\n")[0])
    parser.add_argument("action", choices=("pack", "unpack"))
    parser.add_argument("checkpoint_dir", type=Path, help="the runs' --checkpoint-dir")
    parser.add_argument("--sittings", type=Path, default=SITTINGS, help="where the copies are (default: %(default)s)")
    args = parser.parse_args(argv)
    source, target, copy_run, side = {
        "pack": (args.checkpoint_dir, args.sittings, pack_run, "save"),
        "unpack": (args.sittings, args.checkpoint_dir, unpack_run, "copy"),
    }[args.action]
    runs = _runs(source)
    if not runs:
        parser.error(f"{source} holds no run (no curve.json under it): nothing to {args.action}")
    lost = {run: _files(json.loads((run / "curve.json").read_text()), side) for run in runs if _held_steps(run, side) is None}
    if lost:  # refused before anything is copied
        raise ValueError(
            "; ".join(f"{run}: curve.json names a save without {' or '.join(files)}" for run, files in lost.items())
            + f". Nothing was {args.action}ed. Move those runs' folders aside (their saves are lost) and {args.action} again."
        )
    done = [target / run.relative_to(source) for run in runs if copy_run(run, target / run.relative_to(source))]
    for path in done:
        print(f"{args.action}ed {path} at {_steps(path)} steps")
    if len(done) < len(runs):
        print(f"{len(runs) - len(done)} run(s) left alone: {target} holds copies as new or newer")
    return done


if __name__ == "__main__":
    main()
