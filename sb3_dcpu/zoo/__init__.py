"""rl-baselines3-zoo integration: DCPU in rl_zoo3's registries, its hyperparameter file and sampler."""

from sb3_dcpu.zoo.registry import (
    algorithm_kwargs,
    default_config_path,
    register_with_zoo,
    run_zoo_script,
    zoo_entry,
    zoo_env_kwargs,
)

__all__ = ["algorithm_kwargs", "default_config_path", "register_with_zoo", "run_zoo_script", "zoo_entry", "zoo_env_kwargs"]
