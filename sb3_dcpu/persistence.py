"""Files written so that a crash never leaves a truncated one where the last good one was."""

import os
import pathlib
import re
from collections.abc import Callable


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
