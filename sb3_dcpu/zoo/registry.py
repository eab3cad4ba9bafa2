"""Register DCPU in rl_zoo3's registries and run rl_zoo3's own scripts with it."""

import runpy
import sys
from importlib import resources
from typing import Any

from sb3_dcpu.configuration import reject_renamed
from sb3_dcpu.dcpu import DCPU

if sys.version_info >= (3, 11):
    from importlib.resources.abc import Traversable
else:
    from importlib.abc import Traversable

ALGO_NAME = "dcpu"
# Keys of a zoo entry that rl_zoo3 consumes itself instead of passing them to the algorithm.
ZOO_ONLY_KEYS = ("n_timesteps", "policy", "normalize", "env_wrapper", "env_kwargs", "frame_stack", "callback", "n_envs")


class InferenceDCPU(DCPU):
    """DCPU whose ``load`` allocates a one-transition replay buffer (for enjoy and record_video)."""

    @classmethod
    def load(
        cls, path: Any, env: Any = None, device: Any = "auto", custom_objects: Any = None, *args: Any, **kwargs: Any
    ) -> Any:
        # rl_zoo3 shrinks the buffer only for its own list of off-policy algorithms.
        kwargs.setdefault("buffer_size", 1)
        return DCPU.load(path, env, device, custom_objects, *args, **kwargs)


def default_config_path() -> Traversable:
    """
    The hyperparameter file ``zoo_hyperparams/dcpu.yml`` as the package resource
    ``sb3_dcpu/zoo/dcpu.yml``: a link to it in a source checkout, a copy of it in a wheel.
    Read it with ``read_text()``; :func:`importlib.resources.as_file` gives a filesystem path.
    """
    return resources.files("sb3_dcpu.zoo") / "dcpu.yml"


def algorithm_kwargs(entry: dict[str, Any]) -> dict[str, Any]:
    """
    The keyword arguments rl_zoo3 passes to the algorithm for one hyperparameter entry: the
    entry without the zoo's own keys, with a ``policy_kwargs`` string evaluated as rl_zoo3 does.

    :param entry: One environment's entry of a zoo YAML file.
    :raises ValueError: For a setting under its old flat name (``model_hidden_sizes``), naming its new spelling.
    """
    reject_renamed(entry, "the zoo entry")
    kwargs = {key: value for key, value in entry.items() if key not in ZOO_ONLY_KEYS}
    if isinstance(kwargs.get("policy_kwargs"), str):  # the zoo writes them as Python source
        kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], {"dict": dict})  # noqa: S307 (a trusted YAML file)
    return kwargs


def _entries(path: Traversable) -> dict[str, Any]:
    import yaml

    return yaml.safe_load(path.read_text())


def zoo_entry(path: Traversable, env_id: str) -> dict[str, Any] | None:
    """The algorithm's keyword arguments a zoo YAML file gives for ``env_id`` (``None`` if it has no entry)."""
    entries = _entries(path)
    return algorithm_kwargs(entries[env_id]) if env_id in entries else None


def zoo_env_kwargs(path: Traversable, env_id: str) -> dict[str, Any]:
    """The keyword arguments of ``gym.make`` a zoo YAML file gives for ``env_id`` (its ``env_kwargs``; ``{}`` if none)."""
    return dict(_entries(path).get(env_id, {}).get("env_kwargs") or {})


def register_with_zoo(inference: bool = False) -> None:
    """
    Put DCPU into ``rl_zoo3``'s algorithm, sampler and converter registries (the algorithm
    list of ``--algo`` is read from them, so this must run before rl_zoo3 parses arguments).

    :param inference: Register :class:`InferenceDCPU` (small replay buffer on load).
    """
    from rl_zoo3 import hyperparams_opt, utils

    from sb3_dcpu.zoo.hyperparams_opt import convert_dcpu_params, sample_dcpu_params

    utils.ALGOS[ALGO_NAME] = InferenceDCPU if inference else DCPU
    hyperparams_opt.HYPERPARAMS_SAMPLER[ALGO_NAME] = sample_dcpu_params
    hyperparams_opt.HYPERPARAMS_CONVERTER[ALGO_NAME] = convert_dcpu_params


def _uses_dcpu(argv: list[str]) -> bool:
    for i, arg in enumerate(argv):
        if arg == "--algo" and i + 1 < len(argv):
            return argv[i + 1] == ALGO_NAME
        if arg.startswith("--algo="):
            return arg.split("=", 1)[1] == ALGO_NAME
    return False


def run_zoo_script(module: str, inference: bool = False, argv: list[str] | None = None) -> None:
    """
    Run one of rl_zoo3's scripts (``train``, ``enjoy``, ``record_video``) with DCPU registered,
    taking all of its arguments; with ``--algo dcpu`` and no ``-conf``, ``train`` reads
    ``zoo_hyperparams/dcpu.yml``.

    :param module: The script's name in ``rl_zoo3``.
    :param inference: Load models with a one-transition replay buffer.
    :param argv: Arguments (default: ``sys.argv[1:]``).
    """
    args = list(sys.argv[1:] if argv is None else argv)
    register_with_zoo(inference=inference)
    # as_file: rl_zoo3 opens the file by path, which a zipped install would not have.
    with resources.as_file(default_config_path()) as config:
        if module == "train" and _uses_dcpu(args) and not ({"-conf", "--conf-file"} & set(args)):
            args += ["--conf-file", str(config)]
        # sb3_dcpu's task ids (sb3_dcpu/...) are registered already: importing this module imported the package.
        saved_argv = sys.argv
        sys.argv = [f"rl_zoo3.{module}", *args]
        try:
            runpy.run_module(f"rl_zoo3.{module}", run_name="__main__", alter_sys=True)
        finally:
            sys.argv = saved_argv
