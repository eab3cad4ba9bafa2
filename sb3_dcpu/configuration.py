"""
DCPU's configuration step: how its settings fit together, and what ``"auto"``, ``None`` and the
entries left out of ``model_kwargs`` and ``inner_kwargs`` resolve to, in one function,
:func:`configure`, that the constructor and :meth:`~sb3_dcpu.DCPU.load` both call (once each,
after :func:`~sb3_dcpu.config.validate_hyperparameters` and before any network is built).

Also the old flat names of the settings now in ``model_kwargs`` and ``inner_kwargs``
(:data:`RENAMED`): a zip saved with them loads (:func:`from_flat_names`), and a zoo entry or a
``load`` keyword that uses them is refused with the new spelling (:func:`reject_renamed`).
"""

import os
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
from gymnasium import spaces

from sb3_dcpu.config import with_defaults
from sb3_dcpu.dynamics.reward import reward_fn_for
from sb3_dcpu.dynamics.termination import termination_fn_for
from sb3_dcpu.inner.planning import DEFAULT_INIT_STD

# DCPU's own settings (its constructor's parameters that SB3's OffPolicyAlgorithm does not take),
# stored as attributes of the same names: what configure returns.
SETTINGS = (
    "ent_coef",
    "target_entropy",
    "inner_optimizer",
    "exploration",
    "ofu_beta",
    "local_update",
    "conservative_update",
    "hand_on_critics",
    "eta1",
    "eta2",
    "eta2_alpha",
    "dual_learning_rate",
    "kl_backtracks",
    "model_kwargs",
    "model_train_freq",
    "rollout_batch_size",
    "rollout_length",
    "model_buffer_iterations",
    "real_ratio",
    "inner_kwargs",
    "max_divergences",
    "reward_fn",
    "termination_fn",
)
# eta1 and eta2 "auto" where their update runs constrained: the paper's threshold.
DEFAULT_ETA = 0.1
# kl_backtracks=None: the bisection steps of the line search.
DEFAULT_KL_BACKTRACKS = 10


class NewName(NamedTuple):
    """Where a setting of the old flat constructor went: an entry of ``model_kwargs`` or ``inner_kwargs``."""

    parameter: str
    key: str
    inner_optimizer: str | None = None
    """The back end whose ``inner_kwargs`` entry it is (``None`` for ``model_kwargs``)."""

    def __str__(self) -> str:
        where = f" (with inner_optimizer={self.inner_optimizer!r})" if self.inner_optimizer else ""
        return f"{self.parameter}[{self.key!r}]{where}"


# The old flat names, and where each setting is now.
RENAMED: dict[str, NewName] = {
    "ensemble_size": NewName("model_kwargs", "ensemble_size"),
    "num_elites": NewName("model_kwargs", "num_elites"),
    "model_hidden_sizes": NewName("model_kwargs", "hidden_sizes"),
    "model_type": NewName("model_kwargs", "model_type"),
    "model_learning_rate": NewName("model_kwargs", "learning_rate"),
    "model_weight_decay": NewName("model_kwargs", "weight_decay"),
    "model_batch_size": NewName("model_kwargs", "batch_size"),
    "model_max_epochs": NewName("model_kwargs", "max_epochs"),
    "model_fit_steps": NewName("model_kwargs", "fit_steps"),
    "model_patience": NewName("model_kwargs", "patience"),
    "model_holdout_ratio": NewName("model_kwargs", "holdout_ratio"),
    "model_bootstrap": NewName("model_kwargs", "bootstrap"),
    "calibrate": NewName("model_kwargs", "calibrate"),
    "ppo_clip_range": NewName("inner_kwargs", "clip_range", "ppo"),
    "ppo_gae_lambda": NewName("inner_kwargs", "gae_lambda", "ppo"),
    "ppo_ent_coef": NewName("inner_kwargs", "ent_coef", "ppo"),
    "ppo_vf_coef": NewName("inner_kwargs", "vf_coef", "ppo"),
    "ppo_max_grad_norm": NewName("inner_kwargs", "max_grad_norm", "ppo"),
    "bptt_horizon": NewName("inner_kwargs", "horizon", "bptt"),
    "bptt_max_grad_norm": NewName("inner_kwargs", "max_grad_norm", "bptt"),
    "mpc_horizon": NewName("inner_kwargs", "horizon", "mpc"),
    "mpc_population": NewName("inner_kwargs", "population", "mpc"),
    "mpc_elites": NewName("inner_kwargs", "elites", "mpc"),
    "mpc_iterations": NewName("inner_kwargs", "iterations", "mpc"),
    "mpc_init_std": NewName("inner_kwargs", "init_std", "mpc"),
    "mpc_search_space": NewName("inner_kwargs", "search_space", "mpc"),
    "mpc_plan_states": NewName("inner_kwargs", "plan_states", "mpc"),
    "mpc_act_with_planner": NewName("inner_kwargs", "act_with_planner", "mpc"),
}


def reject_renamed(params: Mapping[str, Any], where: str) -> None:
    """
    Refuse the old flat names in ``params``, with the new spelling.

    :param params: Settings by name (a zoo entry, ``load``'s keyword arguments).
    :param where: What holds them, for the message ("the zoo entry").
    :raises ValueError: For the first old name, naming its new spelling.
    """
    for name in params:
        if name in RENAMED:
            new = RENAMED[name]
            raise ValueError(
                f"{name} is now {new}: in {where}, move it into {new.parameter} "
                f"({new.parameter}=dict({new.key}=...); docs/changelog.md lists the renamed settings)."
            )


def from_flat_names(data: Mapping[str, Any]) -> dict[str, Any]:
    """
    A zip's stored settings in today's form: the old flat names (of zips saved before
    ``model_kwargs`` and ``inner_kwargs``) moved into the two dicts. Only the back-end settings
    of the zip's own ``inner_optimizer`` are kept: the others had no effect.

    :param data: The ``data`` member of a saved zip.
    """
    if not RENAMED.keys() & data.keys():
        return dict(data)
    stored = {name: value for name, value in data.items() if name not in RENAMED}
    moved = {name: new for name, new in RENAMED.items() if name in data}
    stored["model_kwargs"] = {new.key: data[name] for name, new in moved.items() if new.parameter == "model_kwargs"}
    stored["inner_kwargs"] = {
        new.key: data[name] for name, new in moved.items() if new.inner_optimizer == data["inner_optimizer"]
    }
    return stored


def runs_updates(exploration: str, local_update: bool, conservative_update: bool) -> tuple[bool, bool]:
    """
    Whether an iteration runs the locally greedy update and the conservative one; greedy, psrl
    and ofu run their single update through the conservative procedure's networks.
    """
    return exploration == "dcpu" and local_update, exploration != "dcpu" or conservative_update


def configure(params: Mapping[str, Any], env_name: str | None, action_space: spaces.Space | None) -> dict[str, Any]:
    """
    DCPU's own settings as it runs with them: checked together, with ``"auto"`` and ``None``
    resolved and the entries left out of ``model_kwargs`` and ``inner_kwargs`` at their defaults.
    Resolved values are valid inputs that resolve to themselves, so a loaded zip configures the same.

    :param params: The settings by name, each already valid alone (the constructor's arguments, or
        a zip's data with ``load``'s keyword arguments); names other than :data:`SETTINGS` are ignored.
    :param env_name: The task's ``EnvSpec.name`` (``None`` without env or spec): ``"auto"`` reward and
        termination functions are that task's known ones, where it has them.
    :param action_space: The action space; ``"auto"`` target entropy is ``-dim(A)`` (kept ``"auto"``
        while there is no space, as in SB3's load before the stored one is set).
    :return: Every name of :data:`SETTINGS` with its value.
    :raises ValueError: For settings that do not fit together, saying which and what to change.
    """
    settings = {name: _plain(params[name]) for name in SETTINGS}
    exploration, inner_optimizer = settings["exploration"], settings["inner_optimizer"]
    if exploration == "ofu" and inner_optimizer in ("bptt", "mpc"):
        raise ValueError(
            f"exploration='ofu' needs a learner that optimizes the hallucinated controls, which "
            f"inner_optimizer={inner_optimizer!r} does not: use inner_optimizer='sac' or 'ppo'."
        )
    _check_ablations(exploration, settings["local_update"], settings["conservative_update"])
    runs = runs_updates(exploration, settings["local_update"], settings["conservative_update"])
    for name, ablation, update_runs in (("eta1", "local_update", runs[0]), ("eta2", "conservative_update", runs[1])):
        settings[name] = _trust_region(name, settings[name], exploration, update_runs, ablation)
    if settings["kl_backtracks"] is None:
        settings["kl_backtracks"] = DEFAULT_KL_BACKTRACKS
    if settings["target_entropy"] != "auto":
        settings["target_entropy"] = float(settings["target_entropy"])
    elif action_space is not None:
        # OFU's learners act in (a, u); the entropy (bonus and target) covers the real action
        # alone, so that it does not dilute the optimism in u.
        settings["target_entropy"] = -float(action_space.shape[0])  # type: ignore[index]
    for name, known in (("reward_fn", reward_fn_for), ("termination_fn", termination_fn_for)):
        if isinstance(settings[name], str):  # "auto"
            settings[name] = known(env_name)
    if not isinstance(settings["rollout_length"], int):
        settings["rollout_length"] = tuple(settings["rollout_length"])
    model, inner = (
        {key: _plain(value) for key, value in with_defaults(name, settings[name], inner_optimizer).items()}
        for name in ("model_kwargs", "inner_kwargs")
    )
    settings["model_kwargs"] = {**model, "hidden_sizes": tuple(_plain(width) for width in model["hidden_sizes"])}
    if inner_optimizer == "mpc" and inner["init_std"] is None:
        inner["init_std"] = DEFAULT_INIT_STD[inner["search_space"]]
    settings["inner_kwargs"] = inner
    return settings


def _plain(value: Any) -> Any:
    """A NumPy scalar as the Python number or bool it holds (the checks accept both; the code that runs tests ``int``)."""
    return value.item() if isinstance(value, np.generic) else value


def fits_in_background(background: bool | str) -> bool:
    """
    Whether model fits run in the worker thread. ``"auto"`` is resolved on the machine that runs
    the model, not stored resolved: a zip saved on two cores loads synchronous on one.
    """
    return available_cores() >= 2 if background == "auto" else bool(background)


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity where the OS tells it)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _check_ablations(exploration: str, local_update: bool, conservative_update: bool) -> None:
    """Refuse ablation flags outside ``exploration="dcpu"``, and DCPU with both its updates off."""
    if exploration != "dcpu":
        for name, value in (("local_update", local_update), ("conservative_update", conservative_update)):
            if not value:
                raise ValueError(
                    f"{name}=False is an ablation of exploration='dcpu'; exploration={exploration!r} "
                    "has a single policy update. Use exploration='dcpu' or leave it True."
                )
    elif not (local_update or conservative_update):
        raise ValueError(
            "local_update=False and conservative_update=False leave DCPU no policy update: keep at least one, "
            "or use exploration='greedy' for an unconstrained update."
        )


def _trust_region(name: str, value: Any, exploration: str, runs: bool, ablation: str) -> Any:
    """
    ``eta1``/``eta2`` resolved: ``"auto"`` is :data:`DEFAULT_ETA` where the update runs
    constrained, else ``None``; a threshold where it has no effect is refused (``None`` asks
    for no constraint, which holds anywhere).
    """
    if isinstance(value, str) and value == "auto":
        return DEFAULT_ETA if runs and exploration == "dcpu" else None
    if value is not None and exploration != "dcpu":
        raise ValueError(
            f"{name}={value!r} has no effect with exploration={exploration!r}, whose policy update is "
            "unconstrained (paper, Algorithms 5-7): leave it unset, or use exploration='dcpu'."
        )
    if value is not None and not runs:
        raise ValueError(f"{name}={value!r} has no effect with {ablation}=False: leave it unset.")
    return value
