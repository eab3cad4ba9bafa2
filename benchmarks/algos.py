"""The algorithms a benchmark can run, by name, each with the hyperparameters it is compared at.

A spec is a name with optional overrides: ``dcpu``, ``sac``, ``greedy:gradient_steps=50``,
``dcpu:eta2=None,steps=3000``, ``dcpu:policy_kwargs={'net_arch':[64,64]}`` (values are
Python literals; commas inside brackets belong to the value; ``model_kwargs={'max_epochs':50}``
and ``inner_kwargs`` change the entries they name, the others stay). ``steps`` is the run's budget
of real env steps (else the command's ``--steps``); ``eval_planner=True`` evaluates an
``inner_optimizer="mpc"`` model with its planner (``predict(..., use_planner=True)``)
instead of its distilled policy; every other key goes to the algorithm's constructor.

- ``sac``, ``tqc``, ``crossq``: SB3's SAC and sb3-contrib's TQC and CrossQ, each with
  rl-zoo3's hyperparameters for the env (``hyperparams/<algo>.yml``), or, for an env the zoo
  does not list, the library's defaults with ``learning_starts`` 10,000 (1,000 when the
  budget is under 100,000 steps); the JSON's ``hyperparameter_source`` says which.
- ``dcpu``: DCPU with this package's zoo entry for the env (``zoo_hyperparams/dcpu.yml``),
  or its defaults.
- the paper's other systems and DCPU's ablations, each the ``dcpu`` configuration with one
  change: ``greedy``, ``psrl``, ``ofu``, ``local-only`` (no conservative update),
  ``conservative-only`` (no locally greedy update), ``eta2-none``, ``eta2-adaptive``. They
  are compared at equal compute: DCPU's two procedures each take ``gradient_steps`` updates
  on ``rollout_batch_size`` model rollouts per iteration, so a system with one procedure takes
  twice of each.
- ``mbpo-like``: ``greedy`` at MBPO's settings (20 SAC updates and 400 model rollouts per
  real step, 5% real data per batch): written here and never run beside mbrl-lib's MBPO
  (``benchmarks/mbrl_mbpo.py``), so it is not MBPO, only like it.
"""

import ast
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_contrib import TQC, CrossQ
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_dcpu import DCPU
from sb3_dcpu.zoo import default_config_path, zoo_entry

# Keys of a zoo YAML entry that describe the run, not the algorithm's constructor.
VARIANTS: dict[str, dict[str, Any]] = {
    "dcpu": {},
    "greedy": {"exploration": "greedy"},
    "psrl": {"exploration": "psrl"},
    "ofu": {"exploration": "ofu"},
    "local-only": {"conservative_update": False},
    "conservative-only": {"local_update": False},
    "eta2-none": {"eta2": None},
    "eta2-adaptive": {"eta2": "adaptive"},
}
# The model-free peers, by spec name.
PEERS: dict[str, type[BaseAlgorithm]] = {"sac": SAC, "tqc": TQC, "crossq": CrossQ}
# The variants with a single policy procedure per iteration (DCPU runs two).
SINGLE_PROCEDURE = ("greedy", "psrl", "ofu", "local-only", "conservative-only")


@dataclass
class AlgoSpec:
    """A parsed spec: the algorithm's name, its constructor overrides and its step budget."""

    label: str
    name: str
    overrides: dict[str, Any] = field(default_factory=dict)
    steps: int | None = None
    eval_planner: bool = False

    @classmethod
    def parse(cls, spec: str) -> "AlgoSpec":
        name, _, rest = spec.partition(":")
        if name not in (*VARIANTS, *PEERS, "mbpo-like"):
            known = ", ".join((*VARIANTS, *PEERS, "mbpo-like"))
            raise ValueError(f"Unknown algorithm {name!r} in spec {spec!r}: use one of {known}.")
        overrides: dict[str, Any] = {}
        for item in filter(None, _top_level_items(rest)):
            key, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"Override {item!r} in spec {spec!r} is not key=value.")
            overrides[key.strip()] = _literal(value.strip())
        steps = overrides.pop("steps", None)
        eval_planner = bool(overrides.pop("eval_planner", False))
        return cls(spec, name, overrides, None if steps is None else int(steps), eval_planner)


def _top_level_items(text: str) -> list[str]:
    """``text`` split at the commas outside brackets, so that values can be lists or dicts."""
    items, depth, start = [], 0, 0
    for i, char in enumerate(text):
        depth += (char in "([{") - (char in ")]}")
        if char == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    return [*items, text[start:]]


def _literal(text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text  # a bare word such as adaptive or lin_0.1_0.01


def peer_hyperparameters(name: str, env_id: str, budget: int) -> tuple[dict[str, Any], str]:
    """A model-free peer's hyperparameters for ``env_id`` and where they come from."""
    import rl_zoo3

    path = Path(rl_zoo3.__file__).parent / "hyperparams" / f"{name}.yml"
    entry = zoo_entry(path, env_id)
    if entry is not None:
        return entry, f"rl-zoo3 {rl_zoo3.__version__} hyperparams/{name}.yml[{env_id}]"
    learning_starts = 10_000 if budget >= 100_000 else 1_000
    library = "SB3" if name == "sac" else "sb3-contrib"
    return {"learning_starts": learning_starts}, f"{library} defaults, learning_starts={learning_starts} (no rl-zoo3 entry)"


def dcpu_hyperparameters(env_id: str) -> tuple[dict[str, Any], str]:
    """DCPU's hyperparameters for ``env_id`` and where they come from."""
    path = default_config_path()
    entry = zoo_entry(path, env_id)
    if entry is not None:
        return entry, f"zoo_hyperparams/dcpu.yml[{env_id}]"
    return {}, "DCPU defaults (no zoo_hyperparams/dcpu.yml entry)"


def hyperparameters(spec: AlgoSpec, env_id: str, budget: int) -> tuple[type[BaseAlgorithm], dict[str, Any], str]:
    """The class, constructor keywords and their source for one spec on one env."""
    if spec.name in PEERS:
        kwargs, source = peer_hyperparameters(spec.name, env_id, budget)
        return PEERS[spec.name], {**kwargs, **spec.overrides}, source
    kwargs, source = dcpu_hyperparameters(env_id)
    if spec.name == "mbpo-like":
        train_freq = int(kwargs.get("train_freq", 25))
        variant = {
            "exploration": "greedy",
            "gradient_steps": 20 * train_freq,
            "rollout_batch_size": 400 * train_freq,
            "real_ratio": 0.05,
        }
        source += " with MBPO's settings"
    else:
        variant = dict(VARIANTS[spec.name])
        if spec.name in SINGLE_PROCEDURE:  # equal compute: the updates and rollouts of DCPU's two procedures
            for key in ("gradient_steps", "rollout_batch_size"):
                variant[key] = 2 * int(kwargs.get(key, dcpu_default(key)))
        if variant:
            source += f" with {variant}"
    if spec.name != "dcpu":
        # The entry's trust regions are DCPU's; a variant gets the defaults ("auto": 0.1
        # where its update is constrained, none where it is not).
        kwargs = {key: value for key, value in kwargs.items() if key not in ("eta1", "eta2")}
    return DCPU, _merged(kwargs, variant, spec.overrides), source


def _merged(*layers: dict[str, Any]) -> dict[str, Any]:
    """Keyword arguments, each layer over the ones before it; ``model_kwargs`` and ``inner_kwargs`` entry by entry."""
    merged: dict[str, Any] = {}
    for layer in layers:
        for key, value in layer.items():
            entries = key in ("model_kwargs", "inner_kwargs") and isinstance(merged.get(key), dict)
            merged[key] = {**merged[key], **value} if entries else value
    return merged


def dcpu_model(spec: str, env_id: str, budget: int, seed: int) -> tuple[DCPU, str]:
    """
    A DCPU model built from a spec (for the benchmarks that read DCPU's own state) and where
    its hyperparameters come from; a SAC spec is refused.
    """
    algo_class, kwargs, source = hyperparameters(AlgoSpec.parse(spec), env_id, budget)
    if algo_class is not DCPU:
        raise ValueError(f"--algo {spec!r} is not a DCPU configuration: this benchmark reads DCPU's own state.")
    return DCPU("MlpPolicy", env_id, seed=seed, **kwargs), source


def dcpu_default(name: str) -> Any:
    """A DCPU constructor argument's default."""
    return inspect.signature(DCPU.__init__).parameters[name].default


def system_name(run: dict[str, Any], env_id: str) -> str:
    """
    A result's run named for the tables and figures that set systems side by side: its
    algorithm with its settings (other than ``steps``), so that a changed setting is another
    system. DCPU's variants (``greedy``, ``mbpo-like``, ...) all run the class DCPU:
    they are named by their spec, DCPU itself and the peers by their class. A run of DCPU's
    zoo entry is named by the settings it ran with that the env's entry does not have today,
    so that an override the entry has since taken is the entry, and a run of an older entry
    is not taken for the current one.
    """
    try:
        spec = AlgoSpec.parse(run["label"])
    except ValueError:  # a runner of its own (mbrl-lib's MBPO) labels its runs by its own name
        return run["algo"]
    name = run["algo"] if spec.name in ("dcpu", *PEERS) else spec.name
    if spec.name == "dcpu" and "hyperparameters" in run:
        settings = _off_entry(run["hyperparameters"], env_id)
    else:
        settings = {key: repr(value) for key, value in spec.overrides.items()}
    if spec.eval_planner:
        settings["eval_planner"] = repr(True)
    listed = ", ".join(f"{key}={value}" for key, value in settings.items())
    return f"{name} ({listed})" if listed else name


def _off_entry(recorded: dict[str, str], env_id: str) -> dict[str, str]:
    """The settings (as a run records them, ``repr``) of a DCPU run that differ from ``env_id``'s zoo entry today."""
    entry = {key: repr(value) for key, value in dcpu_hyperparameters(env_id)[0].items()}

    def value(settings: dict[str, str], key: str) -> str:
        return settings[key] if key in settings else repr(dcpu_default(key))

    keys = [*recorded, *(key for key in entry if key not in recorded)]
    return {key: value(recorded, key) for key in keys if value(recorded, key) != value(entry, key)}
