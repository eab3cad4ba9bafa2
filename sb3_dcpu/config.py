"""
Validation of DCPU's hyperparameters: one table of rules, checked by the constructor before
any work and by :meth:`~sb3_dcpu.DCPU.load` on the values stored in a zip before any
network is built; the entries of ``model_kwargs`` and ``inner_kwargs`` by tables of their own
(:data:`MODEL_RULES`, :data:`INNER_RULES`), against their defaults (:data:`MODEL_DEFAULTS`,
and each back end's next to its learner in :mod:`sb3_dcpu.inner`).

Adding a hyperparameter is one line of :data:`RULES` (or of an entry table and its defaults).
"""

import math
import numbers
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.vec_env import VecEnv

from sb3_dcpu.dynamics.ensemble import MODEL_TYPES
from sb3_dcpu.dynamics.trainer import FIT_PRECISIONS
from sb3_dcpu.inner.bptt import BPTT_DEFAULTS
from sb3_dcpu.inner.mpc import MPC_DEFAULTS
from sb3_dcpu.inner.planning import SEARCH_SPACES
from sb3_dcpu.inner.ppo import PPO_DEFAULTS
from sb3_dcpu.policies import DCPUPolicy
from sb3_dcpu.trust_regions import TrustRegion

EXPLORATION_MODES = ("dcpu", "greedy", "psrl", "ofu")
INNER_OPTIMIZERS = ("sac", "ppo", "bptt", "mpc")


class Unsupported(ValueError):
    """What SAC supports and DCPU does not: a value of SAC's hyperparameters (gSDE, ...), a policy, a space."""


@dataclass(frozen=True)
class Rule:
    """
    What one hyperparameter may be.

    :param ok: Whether a value is allowed.
    :param allowed: The allowed values, in words (completes "it must be ...").
    :param error: The exception class raised for a value that is not allowed.
    """

    ok: Callable[[Any], bool]
    allowed: str
    error: type[ValueError] = ValueError


def _is_int(value: Any) -> bool:
    # bool is an int subclass, but ensemble_size=True is a mistake, not 1.
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


def _is_finite(value: Any) -> bool:
    # Strings ("0.5") are not numbers here: a float parameter given as text is a mistake.
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_) and math.isfinite(value)


def int_at_least(low: int) -> Rule:
    return Rule(lambda v: _is_int(v) and v >= low, f"an int >= {low}")


def finite_in(low: float, high: float, low_open: bool = False, high_open: bool = False) -> Rule:
    """A finite number in the interval from ``low`` to ``high`` (open on the sides so marked)."""

    def ok(v: Any) -> bool:
        return _is_finite(v) and (v > low if low_open else v >= low) and (v < high if high_open else v <= high)

    return Rule(ok, f"a float in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}")


POSITIVE = Rule(lambda v: _is_finite(v) and v > 0, "> 0 (a finite number)")
NON_NEGATIVE = Rule(lambda v: _is_finite(v) and v >= 0, ">= 0 (a finite number)")
BOOL = Rule(lambda v: isinstance(v, bool | np.bool_), "True or False (a bool)")
DICT = Rule(lambda v: isinstance(v, dict), "a dict")
CALLABLE = Rule(callable, "a callable")


def optional(rule: Rule) -> Rule:
    return Rule(lambda v: v is None or rule.ok(v), f"None or {rule.allowed}")


def one_of(*choices: str) -> Rule:
    return Rule(lambda v: isinstance(v, str) and v in choices, f"one of {choices}")


def either(*rules: Rule) -> Rule:
    return Rule(lambda v: any(rule.ok(v) for rule in rules), " or ".join(rule.allowed for rule in rules))


def sac_default(default: Any, why: str) -> Rule:
    """One of SAC's hyperparameters that DCPU accepts only at SAC's default value."""
    return Rule(lambda v: v == default and type(v) is type(default), f"{default!r}, its SAC default ({why})", Unsupported)


def _is_auto_ent_coef(value: Any) -> bool:
    """``"auto"``, or ``"auto_<init>"`` with a finite ``init > 0`` (SB3's SAC)."""
    if not isinstance(value, str) or not value.startswith("auto"):
        return False
    if value == "auto":
        return True
    prefix, _, init = value.partition("_")
    try:
        return prefix == "auto" and POSITIVE.ok(float(init))
    except ValueError:
        return False


def _is_trust_region(value: Any) -> bool:
    """A form of ``eta1``/``eta2`` (:func:`~sb3_dcpu.trust_regions.make_trust_region`), with finite numbers."""
    if value is None or isinstance(value, TrustRegion) or value in ("auto", "adaptive"):
        return True
    if isinstance(value, str):
        parts = value.split("_")
        try:
            return len(parts) == 3 and parts[0] == "lin" and all(NON_NEGATIVE.ok(float(p)) for p in parts[1:])
        except ValueError:
            return False
    return NON_NEGATIVE.ok(value) or (callable(value) and not isinstance(value, type))


def _is_train_freq(value: Any) -> bool:
    """An int >= 1, or ``(n, "step" | "episode")`` (a ``TrainFreq`` once set up, as stored in a zip)."""
    if isinstance(value, tuple | list) and len(value) == 2:
        frequency, unit = value
        return int_at_least(1).ok(frequency) and getattr(unit, "value", unit) in ("step", "episode")
    return int_at_least(1).ok(value)


def _is_rollout_length(value: Any) -> bool:
    """An int >= 1, or MBPO's ``(start_step, end_step, min_length, max_length)``."""
    if isinstance(value, tuple | list):
        return (
            len(value) == 4
            and all(_is_int(v) for v in value)
            and 0 <= value[0] <= value[1]
            and value[2] >= 1
            and value[3] >= 1
        )
    return int_at_least(1).ok(value)


def _is_hidden_sizes(value: Any) -> bool:
    return isinstance(value, tuple | list) and all(int_at_least(1).ok(w) for w in value)


def _is_device(value: Any) -> bool:
    if isinstance(value, th.device) or value == "auto":
        return True
    try:
        return isinstance(value, str) and th.device(value) is not None
    except RuntimeError:
        return False


TRUST_REGION = Rule(
    _is_trust_region,
    "'auto', a float >= 0 (finite), 'adaptive', 'lin_<start>_<end>' (finite, >= 0), a callable of the progress "
    "remaining, a TrustRegion, or None",
)
AUTO_OR_CALLABLE = Rule(lambda v: v in ("auto", None) or callable(v), "'auto', None or a callable")
# Every parameter of DCPU.__init__ (SB3's included), by name.
RULES: dict[str, Rule] = {
    "policy": Rule(
        lambda v: v == "MlpPolicy" or (isinstance(v, type) and issubclass(v, DCPUPolicy)),
        "'MlpPolicy' or a DCPUPolicy subclass",
        Unsupported,
    ),
    "env": Rule(lambda v: v is None or isinstance(v, str | gym.Env | VecEnv), "a Gymnasium env, a VecEnv or an env id"),
    # 0 is how SB3 and rl_zoo3 load a model for inference only (custom_objects={"learning_rate": 0.0}).
    "learning_rate": Rule(lambda v: NON_NEGATIVE.ok(v) or CALLABLE.ok(v), ">= 0 (a finite number) or a schedule"),
    "buffer_size": int_at_least(1),
    "learning_starts": int_at_least(0),
    "batch_size": int_at_least(1),
    "tau": finite_in(0.0, 1.0),
    "gamma": finite_in(0.0, 1.0),
    "train_freq": Rule(_is_train_freq, "an int >= 1 or (n >= 1, 'step' | 'episode')"),
    "gradient_steps": int_at_least(-1),
    "action_noise": optional(Rule(lambda v: isinstance(v, ActionNoise), "an ActionNoise")),
    "replay_buffer_class": optional(
        Rule(lambda v: isinstance(v, type) and issubclass(v, ReplayBuffer), "a ReplayBuffer subclass")
    ),
    "replay_buffer_kwargs": optional(DICT),
    "optimize_memory_usage": sac_default(False, "DCPU's model fits need the stored next observations"),
    "n_steps": sac_default(1, "DCPU's critics learn from 1-step targets"),
    "ent_coef": Rule(
        lambda v: NON_NEGATIVE.ok(v) or _is_auto_ent_coef(v), "a float >= 0 (finite), 'auto' or 'auto_<init > 0>'"
    ),
    "target_update_interval": sac_default(1, "DCPU updates its target critics at every gradient step"),
    "target_entropy": Rule(lambda v: v == "auto" or _is_finite(v), "'auto' or a finite float"),
    "use_sde": sac_default(False, "gSDE is not supported: DCPU's trust regions need Gaussian actors"),
    "sde_sample_freq": sac_default(-1, "gSDE is not supported"),
    "use_sde_at_warmup": sac_default(False, "gSDE is not supported"),
    "inner_optimizer": one_of(*INNER_OPTIMIZERS),
    "exploration": one_of(*EXPLORATION_MODES),
    "ofu_beta": POSITIVE,
    "local_update": BOOL,
    "conservative_update": BOOL,
    "hand_on_critics": BOOL,
    "eta1": TRUST_REGION,
    "eta2": TRUST_REGION,
    "eta2_alpha": POSITIVE,
    "dual_learning_rate": POSITIVE,
    "kl_backtracks": optional(int_at_least(0)),
    "model_kwargs": optional(DICT),
    "model_train_freq": int_at_least(1),
    "rollout_batch_size": int_at_least(1),
    "rollout_length": Rule(
        _is_rollout_length,
        "an int >= 1 or (start_step, end_step, min_length, max_length) of ints with 0 <= start_step <= end_step "
        "and lengths >= 1",
    ),
    "model_buffer_iterations": int_at_least(1),
    "real_ratio": finite_in(0.0, 1.0),
    "inner_kwargs": optional(DICT),
    "max_divergences": int_at_least(1),
    "reward_fn": AUTO_OR_CALLABLE,
    "termination_fn": AUTO_OR_CALLABLE,
    "stats_window_size": int_at_least(1),
    "tensorboard_log": optional(Rule(lambda v: isinstance(v, str | os.PathLike), "a path")),
    "policy_kwargs": optional(DICT),
    "verbose": int_at_least(0),
    "seed": optional(Rule(_is_int, "an int")),
    "device": Rule(_is_device, "'auto', a torch.device or a device name such as 'cpu' or 'cuda'"),
    "_init_setup_model": BOOL,
}
# The settings of the dynamics ensemble and its fits (model_kwargs), with their defaults.
MODEL_DEFAULTS: dict[str, Any] = {
    "ensemble_size": 5,
    "num_elites": None,
    "hidden_sizes": (200, 200, 200, 200, 200),
    "model_type": "deterministic",
    "learning_rate": 1e-3,
    "weight_decay": 1e-4,
    "batch_size": 256,
    "max_epochs": None,
    "fit_steps": None,
    "patience": 5,
    "holdout_ratio": 0.1,
    "bootstrap": True,
    "calibrate": False,
    "background": "auto",
    "fit_precision": "auto",
}
MODEL_RULES: dict[str, Rule] = {
    "ensemble_size": int_at_least(1),
    "num_elites": optional(int_at_least(1)),
    "hidden_sizes": Rule(_is_hidden_sizes, "a sequence of ints >= 1"),
    "model_type": one_of(*MODEL_TYPES),
    "learning_rate": POSITIVE,
    "weight_decay": NON_NEGATIVE,
    "batch_size": int_at_least(1),
    "max_epochs": optional(int_at_least(1)),
    "fit_steps": optional(int_at_least(1)),
    "patience": int_at_least(1),
    "holdout_ratio": finite_in(0.0, 1.0, high_open=True),
    "bootstrap": BOOL,
    "calibrate": BOOL,
    "background": either(BOOL, one_of("auto")),
    "fit_precision": one_of(*FIT_PRECISIONS),
}
# Each back end's settings (inner_kwargs), with their defaults. SAC has none of its own: real_ratio
# and the model buffer's size are DCPU's parameters (model_buffer_iterations, rollout_*).
INNER_DEFAULTS: dict[str, dict[str, Any]] = {"sac": {}, "ppo": PPO_DEFAULTS, "bptt": BPTT_DEFAULTS, "mpc": MPC_DEFAULTS}
INNER_RULES: dict[str, dict[str, Rule]] = {
    "sac": {},
    "ppo": {
        "clip_range": finite_in(0.0, 1.0, low_open=True, high_open=True),
        "gae_lambda": finite_in(0.0, 1.0),
        "ent_coef": NON_NEGATIVE,
        "vf_coef": NON_NEGATIVE,
        "max_grad_norm": POSITIVE,
    },
    "bptt": {"horizon": int_at_least(1), "max_grad_norm": POSITIVE},
    "mpc": {
        "horizon": int_at_least(1),
        "population": int_at_least(1),
        "elites": int_at_least(1),
        "iterations": int_at_least(1),
        "init_std": optional(POSITIVE),
        "search_space": one_of(*SEARCH_SPACES),
        "plan_states": int_at_least(1),
        "act_with_planner": BOOL,
    },
}
# Entries bounded by another entry of the same dict: value <= entries[bound].
UPPER_BOUNDS: dict[str, str] = {"num_elites": "ensemble_size", "elites": "population"}


def with_defaults(parameter: str, given: Mapping[str, Any] | None, inner_optimizer: str) -> dict[str, Any]:
    """
    The entries of ``parameter``: the ``given`` ones, and the defaults of the others.

    :param parameter: ``"model_kwargs"`` or ``"inner_kwargs"``.
    :param given: The entries given (``None``: none).
    :param inner_optimizer: The back end, whose entries ``inner_kwargs`` takes.
    """
    defaults = MODEL_DEFAULTS if parameter == "model_kwargs" else INNER_DEFAULTS[inner_optimizer]
    return {**defaults, **(given or {})}


def validate_hyperparameters(params: Mapping[str, Any]) -> None:
    """
    Check every hyperparameter of :data:`RULES` found in ``params`` (others are ignored), and the
    entries of ``model_kwargs`` and ``inner_kwargs`` (those of ``params["inner_optimizer"]``).

    :param params: Hyperparameters by name: the constructor's arguments, or the ``data`` stored
        in a saved zip (then values are as set up: ``train_freq`` a ``TrainFreq``, tuples as lists).
    :raises ValueError: For the first value that is not allowed, naming the parameter (or the entry,
        ``model_kwargs['hidden_sizes']``), its value and what is allowed (:class:`Unsupported` for
        SAC features DCPU does not have); for an entry that ``model_kwargs`` or the back end does not
        take, naming the entries it takes.
    """
    for name, rule in RULES.items():
        if name in params and not rule.ok(params[name]):
            raise rule.error(f"{name}={params[name]!r} is invalid: it must be {rule.allowed}.")
    for parameter in ("model_kwargs", "inner_kwargs"):
        if params.get(parameter) is not None:
            _validate_entries(parameter, params[parameter], params["inner_optimizer"])


def _validate_entries(parameter: str, given: Mapping[str, Any], inner_optimizer: str) -> None:
    rules = MODEL_RULES if parameter == "model_kwargs" else INNER_RULES[inner_optimizer]
    for key in given:
        if key not in rules:
            raise ValueError(_unknown_entry(parameter, key, inner_optimizer))
    entries = with_defaults(parameter, given, inner_optimizer)
    for key, rule in rules.items():
        if not rule.ok(entries[key]):
            raise rule.error(f"{parameter}[{key!r}]={entries[key]!r} is invalid: it must be {rule.allowed}.")
    for key, bound in UPPER_BOUNDS.items():
        value, limit = entries.get(key), entries.get(bound)
        if value is not None and limit is not None and value > limit:
            raise ValueError(
                f"{parameter}[{key!r}]={value!r} is invalid: it must be an int in [1, {parameter}[{bound!r}]={limit}]."
            )


def _unknown_entry(parameter: str, key: Any, inner_optimizer: str) -> str:
    """The error for an entry ``key`` that ``parameter`` does not take: what it takes, and where ``key`` belongs."""
    if parameter == "model_kwargs":
        return f"model_kwargs[{key!r}] is not a setting of the dynamics model: model_kwargs takes {', '.join(MODEL_RULES)}."
    takes = ", ".join(INNER_RULES[inner_optimizer]) or "no entries (inner_kwargs={})"
    owners = [name for name, rules in INNER_RULES.items() if key in rules]
    elsewhere = f" ({key!r} is a setting of inner_optimizer={' or '.join(map(repr, owners))})" if owners else ""
    return f"inner_kwargs[{key!r}] is not a setting of inner_optimizer={inner_optimizer!r}, which takes {takes}{elsewhere}."
