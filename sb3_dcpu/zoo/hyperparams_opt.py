"""Optuna search space of DCPU for ``rl_zoo3`` (``-optimize``)."""

from typing import Any

import optuna

# The search space's parameters that are DCPU's own keyword arguments.
_TOP_LEVEL = ("rollout_length", "real_ratio", "gradient_steps", "eta1", "eta2", "learning_rate")
# Those that are model_kwargs entries, by trial name (stored studies keep the names).
_MODEL_ENTRIES = {"ensemble_size": "ensemble_size", "model_learning_rate": "learning_rate"}


def sample_dcpu_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """
    The few hyperparameters that matter most for DCPU: model rollout length, real-data ratio,
    updates per iteration, both trust-region thresholds, ensemble size and learning rates.

    :param trial: The Optuna trial.
    :param n_actions: Action size (unused: the search space does not depend on it).
    :param n_envs: Number of envs (unused).
    :param additional_args: rl_zoo3's extra arguments (unused).
    :return: DCPU keyword arguments (:func:`convert_dcpu_params` of the trial's parameters).
    """
    trial.suggest_int("rollout_length", 1, 5)
    trial.suggest_float("real_ratio", 0.05, 0.5, log=True)
    trial.suggest_categorical("gradient_steps", [25, 50, 100, 200])
    trial.suggest_float("eta1", 0.01, 1.0, log=True)
    trial.suggest_float("eta2", 0.01, 1.0, log=True)
    trial.suggest_categorical("ensemble_size", [3, 5, 7])
    trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True)
    trial.suggest_float("model_learning_rate", 1e-4, 3e-3, log=True)
    return convert_dcpu_params(trial.params)


def convert_dcpu_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    A trial's parameters as DCPU keyword arguments (``--trial-id`` replays a stored trial's):
    the ensemble's two go into ``model_kwargs``, which, as rl_zoo3 does with ``policy_kwargs``,
    replaces the entry's (the trial's other model settings are DCPU's defaults).
    """
    unknown = set(sampled_params) - set(_TOP_LEVEL) - set(_MODEL_ENTRIES)
    if unknown:
        raise ValueError(f"The trial holds parameters DCPU's search space does not define: {sorted(unknown)}.")
    kwargs = {name: value for name, value in sampled_params.items() if name in _TOP_LEVEL}
    model_kwargs = {_MODEL_ENTRIES[name]: value for name, value in sampled_params.items() if name in _MODEL_ENTRIES}
    return {**kwargs, "model_kwargs": model_kwargs} if model_kwargs else kwargs
