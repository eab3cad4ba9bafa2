"""Resume an interrupted run from the checkpoints of SB3's ``CheckpointCallback``."""

import re
import warnings
from pathlib import Path
from typing import Any

from stable_baselines3.common.type_aliases import GymEnv

from sb3_dcpu.dcpu import DCPU
from sb3_dcpu.persistence import remove_stale_temporaries


def _checkpoints(folder: str | Path, name_prefix: str) -> list[tuple[int, Path]]:
    """``(N, <name_prefix>_<N>_steps.zip)`` of ``folder``, the newest first."""
    pattern = re.compile(rf"{re.escape(name_prefix)}_(\d+)_steps\.zip")
    found = [(int(m.group(1)), path) for path in Path(folder).glob("*.zip") if (m := pattern.fullmatch(path.name))]
    if not found:
        raise FileNotFoundError(f"No checkpoint {name_prefix}_<N>_steps.zip in {folder}: nothing to resume from.")
    return sorted(found, reverse=True)


def latest_checkpoint(folder: str | Path, name_prefix: str = "rl_model") -> tuple[Path, Path | None]:
    """
    The newest complete checkpoint of ``folder``: ``<name_prefix>_<N>_steps.zip`` with its replay
    buffer ``<name_prefix>_replay_buffer_<N>_steps.pkl``. ``CheckpointCallback`` writes the zip
    first, so a run killed between the two leaves a newer zip without its buffer: that one is
    skipped. If no zip has its buffer, the newest zip and ``None``.

    :param folder: ``CheckpointCallback``'s ``save_path``.
    :param name_prefix: ``CheckpointCallback``'s ``name_prefix``.
    """
    found = _checkpoints(folder, name_prefix)
    for steps, model_path in found:
        buffer_path = Path(folder) / f"{name_prefix}_replay_buffer_{steps}_steps.pkl"
        if buffer_path.is_file():
            return model_path, buffer_path
    return found[0][1], None


def resume(folder: str | Path, env: GymEnv | str | None = None, name_prefix: str = "rl_model", **load_kwargs: Any) -> DCPU:
    """
    Load the newest complete checkpoint of ``folder`` (see :func:`latest_checkpoint`) with its
    replay buffer, ready for ``learn(remaining_steps, reset_num_timesteps=False)``; the
    temporary files of saves that were killed are removed first.

    :param folder: ``CheckpointCallback``'s ``save_path``.
    :param env: The env to continue on, or its id (as for ``DCPU.load``).
    :param name_prefix: ``CheckpointCallback``'s ``name_prefix``.
    :param load_kwargs: More arguments of ``DCPU.load``.
    """
    remove_stale_temporaries(Path(folder))
    model_path, buffer_path = latest_checkpoint(folder, name_prefix)
    if buffer_path is None:
        raise FileNotFoundError(
            f"{model_path} has no replay buffer beside it: use CheckpointCallback(save_replay_buffer=True) "
            "so that a resumed run keeps its real transitions."
        )
    newest = _checkpoints(folder, name_prefix)[0][1]
    if model_path != newest:
        warnings.warn(
            f"{newest} has no replay buffer beside it (a run killed while saving it?): resuming from {model_path}, "
            "the newest checkpoint with its buffer.",
            UserWarning,
            stacklevel=2,
        )
    model = DCPU.load(model_path, env=env, **load_kwargs)
    model.load_replay_buffer(buffer_path)
    return model
