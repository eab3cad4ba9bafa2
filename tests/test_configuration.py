"""One configuration step: model_kwargs and inner_kwargs completed, "auto" resolved, old flat names."""

import inspect
import json
import pathlib
import re
import zipfile

import numpy as np
import pytest
import yaml
from gymnasium import spaces

from sb3_dcpu import DCPU
from sb3_dcpu.config import INNER_DEFAULTS, MODEL_DEFAULTS, validate_hyperparameters
from sb3_dcpu.configuration import RENAMED, SETTINGS, configure, from_flat_names
from sb3_dcpu.dynamics.reward import reward_fn_for
from sb3_dcpu.inner.bptt import ConstrainedBPTT
from sb3_dcpu.inner.planning import ModelPredictiveControl
from sb3_dcpu.inner.ppo import ConstrainedPPO
from sb3_dcpu.zoo import algorithm_kwargs, zoo_entry

ENV_ID = "Pendulum-v1"
# Saved by the code of commit 4575818 (flat names), with
# DCPU("MlpPolicy", "Pendulum-v1", seed=0, inner_optimizer="bptt", bptt_horizon=3, mpc_horizon=7, ensemble_size=2,
#      model_hidden_sizes=(8,), model_max_epochs=2, policy_kwargs=dict(net_arch=[8]), learning_starts=50,
#      train_freq=25, gradient_steps=2, batch_size=16, rollout_batch_size=16, buffer_size=100).learn(75)
FLAT_NAMES_ZIP = pathlib.Path(__file__).parent / "data" / "flat_names_4575818.zip"
# Its deterministic actions on FLAT_NAMES_OBS, as that commit predicted them.
FLAT_NAMES_OBS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -1.0]], dtype=np.float32)
FLAT_NAMES_ACTIONS = [0.09448599815368652, -0.7585731744766235]


@pytest.mark.parametrize("inner_optimizer", sorted(INNER_DEFAULTS))
def test_the_dicts_are_completed_with_the_defaults_and_saved(tiny_kwargs, tmp_path, inner_optimizer):
    given = {"mpc": {"horizon": 4}, "bptt": {"max_grad_norm": 2.0}, "ppo": {"gae_lambda": 0.9}, "sac": {}}[inner_optimizer]
    model = DCPU(
        "MlpPolicy", ENV_ID, inner_optimizer=inner_optimizer, inner_kwargs=given, model_kwargs={"patience": 2}, seed=0
    )
    expected_inner = {**INNER_DEFAULTS[inner_optimizer], **given}
    if inner_optimizer == "mpc":
        expected_inner["init_std"] = 0.5  # None: the search space's default
    assert model.inner_kwargs == expected_inner
    assert model.model_kwargs == {**MODEL_DEFAULTS, "patience": 2}
    model.save(tmp_path / "m")
    with zipfile.ZipFile(tmp_path / "m.zip") as archive:
        data = json.loads(archive.read("data"))
    assert data["inner_kwargs"] == expected_inner and data["model_kwargs"]["patience"] == 2
    assert not RENAMED.keys() & data.keys()


def test_the_learners_take_their_back_ends_entries():
    """The ppo and bptt entries are their learners' keyword arguments, the mpc ones the planner's but two."""
    for learner, back_end in ((ConstrainedPPO, "ppo"), (ConstrainedBPTT, "bptt")):
        assert set(INNER_DEFAULTS[back_end]) <= set(inspect.signature(learner).parameters)
    planner = set(inspect.signature(ModelPredictiveControl).parameters)
    assert set(INNER_DEFAULTS["mpc"]) - planner == {"plan_states", "act_with_planner"}


@pytest.mark.parametrize(
    "parameter, inner_optimizer, key, match",
    [
        ("model_kwargs", "sac", "hidden", "model_kwargs['hidden'] is not a setting of the dynamics model"),
        ("model_kwargs", "sac", "model_hidden_sizes", "model_kwargs takes ensemble_size, num_elites, hidden_sizes"),
        ("inner_kwargs", "sac", "horizon", "inner_optimizer='sac', which takes no entries"),
        ("inner_kwargs", "sac", "horizon", "('horizon' is a setting of inner_optimizer='bptt' or 'mpc')"),
        ("inner_kwargs", "ppo", "population", "which takes clip_range, gae_lambda, ent_coef, vf_coef, max_grad_norm"),
        ("inner_kwargs", "bptt", "clip_range", "('clip_range' is a setting of inner_optimizer='ppo')"),
        ("inner_kwargs", "mpc", "bogus", "inner_kwargs['bogus'] is not a setting of inner_optimizer='mpc', which takes"),
    ],
)
def test_an_entry_the_dict_does_not_take_names_the_entries_it_takes(parameter, inner_optimizer, key, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        DCPU("MlpPolicy", "NoSuchEnv-v0", inner_optimizer=inner_optimizer, **{parameter: {key: 1}})


def test_configure_returns_every_setting_and_its_output_configures_to_itself():
    params = _defaults()
    params.update(inner_optimizer="mpc", exploration="greedy", kl_backtracks=None, rollout_length=[1, 2, 1, 3])
    box = spaces.Box(-1, 1, (2,))
    settings = configure(params, "Pendulum", box)
    assert set(settings) == set(SETTINGS) and set(SETTINGS) <= set(params)
    assert (settings["eta1"], settings["eta2"], settings["kl_backtracks"], settings["target_entropy"]) == (
        None,
        None,
        10,
        -2.0,
    )
    assert settings["reward_fn"] is None and settings["rollout_length"] == (1, 2, 1, 3)  # reward_fn's default is None
    validate_hyperparameters({**params, **settings})
    assert configure({**params, **settings}, "Pendulum", box) == settings


@pytest.mark.parametrize("name", ["reward_fn", "termination_fn"])
def test_auto_with_no_env_resolves_when_the_env_arrives_at_load(tiny_kwargs, tmp_path, name):
    # Built with Pendulum's exact reward, saved with reward_fn/termination_fn "auto" as a model
    # built without an env would hold them: load resolves them for the env it is given.
    DCPU("MlpPolicy", ENV_ID, seed=0, reward_fn="auto", **tiny_kwargs).save(tmp_path / "m")
    assert configure({**_defaults(), name: "auto"}, None, None)[name] is None  # no env: no known function
    edited = tmp_path / "auto.zip"
    _rewrite_data(tmp_path / "m.zip", edited, lambda data: {**data, name: "auto"})
    loaded = DCPU.load(edited, env=ENV_ID)
    expected = {"reward_fn": reward_fn_for("Pendulum"), "termination_fn": None}[name]
    assert getattr(loaded, name) is expected
    assert not loaded.dynamics.learn_reward  # the exact reward: the ensemble learns the dynamics alone


def test_load_kwargs_change_the_entries_they_name(tiny_kwargs, tmp_path):
    DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs).save(tmp_path / "m")
    loaded = DCPU.load(tmp_path / "m", model_kwargs={"fit_steps": 7})
    assert loaded.model_kwargs == {**MODEL_DEFAULTS, **tiny_kwargs["model_kwargs"], "hidden_sizes": (32, 32), "fit_steps": 7}
    with pytest.raises(ValueError, match=re.escape("model_max_epochs is now model_kwargs['max_epochs']")):
        DCPU.load(tmp_path / "m", model_max_epochs=3)


def test_a_zip_saved_with_the_flat_names_loads_as_the_same_model(tmp_path):
    loaded = DCPU.load(FLAT_NAMES_ZIP)
    assert loaded.inner_kwargs == {"horizon": 3, "max_grad_norm": 1.0}  # mpc_horizon=7 dropped: not its back end
    assert loaded.model_kwargs == {**MODEL_DEFAULTS, "ensemble_size": 2, "hidden_sizes": (8,), "max_epochs": 2}
    assert loaded.local_learner.horizon == 3 and loaded.dynamics.ensemble_size == 2
    assert not RENAMED.keys() & vars(loaded).keys()
    np.testing.assert_allclose(loaded.predict(FLAT_NAMES_OBS, deterministic=True)[0].ravel(), FLAT_NAMES_ACTIONS, atol=1e-6)
    with FLAT_NAMES_ZIP.open("rb") as file:  # a file object too
        assert DCPU.load(file).inner_kwargs == loaded.inner_kwargs
    loaded.save(tmp_path / "again")  # saved anew with the dicts alone
    again = DCPU.load(tmp_path / "again", env=ENV_ID)
    assert (again.model_kwargs, again.inner_kwargs) == (loaded.model_kwargs, loaded.inner_kwargs)
    again.learn(25, reset_num_timesteps=False)


def test_flat_names_of_other_back_ends_are_dropped():
    data = {"inner_optimizer": "mpc", "mpc_population": 8, "bptt_horizon": 2, "ppo_vf_coef": 1.0, "calibrate": True, "seed": 1}
    assert from_flat_names(data) == {
        "inner_optimizer": "mpc",
        "seed": 1,
        "model_kwargs": {"calibrate": True},
        "inner_kwargs": {"population": 8},
    }
    assert from_flat_names({"inner_optimizer": "sac", "model_kwargs": {}}) == {"inner_optimizer": "sac", "model_kwargs": {}}


@pytest.mark.parametrize(
    "old, value, match",
    [
        ("model_hidden_sizes", [64], "model_hidden_sizes is now model_kwargs['hidden_sizes']"),
        ("ensemble_size", 5, "ensemble_size is now model_kwargs['ensemble_size']"),
        ("mpc_horizon", 10, "mpc_horizon is now inner_kwargs['horizon'] (with inner_optimizer='mpc')"),
        ("ppo_clip_range", 0.1, "ppo_clip_range is now inner_kwargs['clip_range'] (with inner_optimizer='ppo')"),
    ],
)
def test_a_zoo_entry_with_an_old_name_gives_the_new_spelling(tmp_path, old, value, match):
    entry = {"n_timesteps": 1000, "policy": "MlpPolicy", "learning_rate": 1e-3, old: value}
    with pytest.raises(ValueError, match=re.escape(match)):
        algorithm_kwargs(entry)
    config = tmp_path / "dcpu.yml"
    config.write_text(yaml.safe_dump({ENV_ID: entry}))
    with pytest.raises(ValueError, match=re.escape(f"{match}: in the zoo entry, move it into")):
        zoo_entry(config, ENV_ID)


def _defaults() -> dict:
    """The constructor's default arguments."""
    parameters = inspect.signature(DCPU.__init__).parameters.values()
    return {parameter.name: parameter.default for parameter in parameters if parameter.default is not parameter.empty}


def _rewrite_data(source: pathlib.Path, target: pathlib.Path, edit) -> None:
    """Copy the zip ``source`` to ``target`` with its ``data`` member passed through ``edit`` (as JSON)."""
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w") as copy:
        for item in original.infolist():
            content = original.read(item.filename)
            copy.writestr(item, json.dumps(edit(json.loads(content))) if item.filename == "data" else content)
