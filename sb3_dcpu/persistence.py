"""Files written so that a crash never leaves a truncated one where the last good one was, and read
so that a truncated or foreign one is named before anything is built from it."""

import io
import os
import pathlib
import re
import zipfile
from collections.abc import Callable
from typing import Any

from stable_baselines3.common.save_util import json_to_data


def atomic_write(path: pathlib.Path, write: Callable[[pathlib.Path], None]) -> None:
    """
    Write ``path`` through ``write(temporary_path)`` and rename it into place, so that a
    crash during the write never leaves a truncated file where the last good one was.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path.parent)
    temporary = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        write(temporary)
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


# The temporary files of atomic_write: ".<stem>.tmp<pid><suffix>".
_TEMPORARY = re.compile(r"\..+\.tmp(\d+)(\.[^.]*)?")


def remove_stale_temporaries(folder: pathlib.Path) -> list[pathlib.Path]:
    """
    Remove the temporary files that killed ``atomic_write`` calls left in ``folder`` (those of
    processes that are no longer running; a live process may still be writing its own).

    :param folder: The folder to clean.
    :return: The files removed.
    """
    removed = []
    for path in folder.glob(".*.tmp*"):
        match = _TEMPORARY.fullmatch(path.name)
        if match and path.is_file() and not _process_alive(int(match.group(1))):
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it runs, as another user
        pass
    return True


def with_suffix(path: str | pathlib.Path, suffix: str) -> pathlib.Path:
    """The file name SB3 writes for ``path``: ``suffix`` is added when the path has none."""
    path = pathlib.Path(path)
    return path if path.suffix else path.with_suffix(suffix)


def read_model_zip(
    path: pathlib.Path | io.BufferedIOBase, custom_objects: dict[str, Any] | None, policy_base: type
) -> dict[str, Any]:
    """
    The hyperparameters stored in ``path`` (its ``data`` member), after checking that it is a
    complete SB3 model zip whose policy is a ``policy_base``; a ``ValueError`` naming the file
    otherwise. A file object is read from its current position, and left there.
    """
    if isinstance(path, pathlib.Path):
        if not path.exists() and path.with_suffix(".zip").exists():
            path = path.with_suffix(".zip")  # SB3 appends the suffix too
        if not path.exists():
            raise ValueError(f"No model file at {path}: give the path of a .zip written by DCPU.save().")
    else:
        start = path.tell()
    try:
        with zipfile.ZipFile(path) as archive:
            broken = archive.testzip()
            names = set(archive.namelist())
            missing = {"data", "policy.pth"} - names
            if broken is None and not missing:
                torch_files = sorted(name for name in names if name.endswith(".pth"))
                broken = next((name for name in torch_files if _torch_file_broken(archive, name)), None)
                text = archive.read("data")
    except (zipfile.BadZipFile, OSError, EOFError) as error:
        raise ValueError(
            f"{path} is not a readable zip file ({error}): it is truncated or corrupted. Load another copy."
        ) from error
    finally:
        if not isinstance(path, pathlib.Path):
            path.seek(start)  # for SB3's load, which reads the same file object
    if broken is not None:
        raise ValueError(
            f"{path} is corrupted: its member {broken!r} is truncated or fails its checksum (a save cut short?). "
            "Load another copy, for example an older checkpoint."
        )
    if missing:
        raise ValueError(f"{path} is not a model saved by DCPU.save(): it lacks {sorted(missing)}.")
    try:
        data = json_to_data(text.decode(), custom_objects)
    except ValueError as error:  # json's JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise ValueError(
            f"{path} is corrupted: its 'data' member (the hyperparameters) is not valid JSON ({error}), a save cut "
            "short? Load another copy, for example an older checkpoint."
        ) from error
    policy_class = data.get("policy_class")
    if not (isinstance(policy_class, type) and issubclass(policy_class, policy_base)):
        raise ValueError(
            f"{path} was saved by another algorithm (its policy is {getattr(policy_class, '__name__', policy_class)}, "
            f"not a {policy_base.__name__}): load it with that algorithm's class (for example stable_baselines3.SAC.load)."
        )
    return data


def _torch_file_broken(archive: zipfile.ZipFile, name: str) -> bool:
    """Whether member ``name`` is not a complete torch file (``torch.save`` writes a zip: a truncated one has no end)."""
    try:
        with zipfile.ZipFile(io.BytesIO(archive.read(name))) as member:
            return member.testzip() is not None
    except zipfile.BadZipFile:
        return True
