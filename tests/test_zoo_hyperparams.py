"""Every entry of zoo_hyperparams/dcpu.yml builds a DCPU model with exactly those values."""

import gymnasium as gym
import pytest
import yaml
from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

from sb3_dcpu import DCPU
from sb3_dcpu.zoo import algorithm_kwargs, default_config_path

HYPERPARAMS = yaml.safe_load(default_config_path().read_text())


def test_the_paper_and_benchmark_tasks_have_entries():
    assert {"Pendulum-v1", "InvertedPendulum-v5", "Pusher-v5", "HalfCheetah-v5", "Hopper-v5", "Walker2d-v5"} <= set(
        HYPERPARAMS
    )


@pytest.mark.parametrize("env_id", sorted(HYPERPARAMS))
def test_zoo_entry_builds_a_model(env_id):
    entry = HYPERPARAMS[env_id]
    assert entry["n_timesteps"] > 0 and entry["policy"] == "MlpPolicy"
    assert not entry.get("normalize", False), "DCPU rejects VecNormalize"
    kwargs = algorithm_kwargs(entry)
    env = gym.make(env_id, **entry.get("env_kwargs", {}))
    model = DCPU(entry["policy"], env, **kwargs)
    for key, value in kwargs.items():
        if key in ("model_kwargs", "inner_kwargs"):  # the entries given, the others at their defaults
            stored = getattr(model, key)
            assert {entry: stored[entry] for entry in value} == {e: _as_stored(v) for e, v in value.items()}, key
        elif key == "train_freq":  # SB3 stores it as a TrainFreq
            assert model.train_freq == TrainFreq(value, TrainFrequencyUnit.STEP), key
        else:
            assert getattr(model, key) == _as_stored(value), key
    if "env_kwargs" in entry:
        assert env.spec.max_episode_steps == entry["env_kwargs"]["max_episode_steps"]


def _as_stored(value):
    """A YAML value as the model stores it: a sequence as a tuple."""
    return tuple(value) if isinstance(value, list) else value
