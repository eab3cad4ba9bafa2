"""Every entry of zoo_hyperparams/dcpu.yml builds a DCPU model."""

from pathlib import Path

import pytest
import yaml

from sb3_dcpu import DCPU

HYPERPARAMS = yaml.safe_load((Path(__file__).parents[1] / "zoo_hyperparams" / "dcpu.yml").read_text())
# Keys the zoo consumes itself instead of passing them to the algorithm.
ZOO_KEYS = {"n_timesteps", "policy", "normalize", "env_wrapper", "env_kwargs", "frame_stack", "callback", "n_envs"}


@pytest.mark.parametrize("env_id", sorted(HYPERPARAMS))
def test_zoo_entry_builds_a_model(env_id):
    entry = HYPERPARAMS[env_id]
    assert entry["n_timesteps"] > 0
    kwargs = {key: value for key, value in entry.items() if key not in ZOO_KEYS}
    model = DCPU(entry["policy"], env_id, **kwargs)
    for key, value in kwargs.items():
        assert getattr(model, key) == value
