"""Resume an interrupted run from the checkpoints of SB3's ``CheckpointCallback``."""

import re
from pathlib import Path
from typing import Any

from stable_baselines3.common.type_aliases import GymEnv

from sb3_dcpu.dcpu import DCPU


def latest_checkpoint(folder: str | Path, name_prefix: str = "rl_model") -> tuple[Path, Path | None]:
    """
    The newest ``<name_prefix>_<N>_steps.zip`` in ``folder`` and its replay buffer
    ``<name_prefix>_replay_buffer_<N>_steps.pkl`` (``None`` if it was not saved).

    :param folder: ``CheckpointCallback``'s ``save_path``.
    :param name_prefix: ``CheckpointCallback``'s ``name_prefix``.
    """
    pattern = re.compile(rf"{re.escape(name_prefix)}_(\d+)_steps\.zip")
    found = [(int(m.group(1)), path) for path in Path(folder).glob("*.zip") if (m := pattern.fullmatch(path.name))]
    if not found:
        raise FileNotFoundError(f"No checkpoint {name_prefix}_<N>_steps.zip in {folder}: nothing to resume from.")
    steps, model_path = max(found)
    buffer_path = Path(folder) / f"{name_prefix}_replay_buffer_{steps}_steps.pkl"
    return model_path, (buffer_path if buffer_path.is_file() else None)


def resume(folder: str | Path, env: GymEnv | None = None, name_prefix: str = "rl_model", **load_kwargs: Any) -> DCPU:
    """
    Load the newest checkpoint of ``folder`` with its replay buffer, ready for
    ``learn(remaining_steps, reset_num_timesteps=False)``.

    :param folder: ``CheckpointCallback``'s ``save_path``.
    :param env: The env to continue on (as for ``DCPU.load``).
    :param name_prefix: ``CheckpointCallback``'s ``name_prefix``.
    :param load_kwargs: More arguments of ``DCPU.load``.
    """
    model_path, buffer_path = latest_checkpoint(folder, name_prefix)
    model = DCPU.load(model_path, env=env, **load_kwargs)
    if buffer_path is None:
        raise FileNotFoundError(
            f"{model_path} has no replay buffer beside it: use CheckpointCallback(save_replay_buffer=True) "
            "so that a resumed run keeps its real transitions."
        )
    model.load_replay_buffer(buffer_path)
    return model
