"""Every hyperparameter is checked, at construction before any work and on ``load`` before any network."""

import json
import math
import re
import zipfile

import numpy as np
import pytest
from stable_baselines3.common.noise import NormalActionNoise

from sb3_dcpu import DCPU
from sb3_dcpu.config import INNER_DEFAULTS, INNER_RULES, MODEL_DEFAULTS, MODEL_RULES, RULES, Unsupported

ENV_ID = "Pendulum-v1"
INF, NAN = math.inf, math.nan

# Values of a zip's data member that DCPU.load took, or failed on deep inside (model_kwargs: its entries).
FOUND_IN_ZIPS = [
    ("model_kwargs", {"ensemble_size": -3}),
    ("model_kwargs", {"ensemble_size": 2.5}),
    ("model_kwargs", {"hidden_sizes": [-5, 0]}),
    ("rollout_length", -4),
    ("model_kwargs", {"num_elites": 99}),
    ("real_ratio", 7),
    ("batch_size", 0),
    ("gamma", -1),
    ("exploration", "bogus"),
]
# (parameter, bad value): non-finite numbers first (they pass a plain comparison), then at least one per parameter.
BAD_VALUES = [
    ("eta1", INF),
    ("learning_rate", INF),
    ("ent_coef", NAN),
    ("target_entropy", NAN),
    ("dual_learning_rate", INF),
    ("eta2_alpha", INF),
    ("ent_coef", -1),
    ("ent_coef", "auto_-1"),
    ("buffer_size", 0),
    ("train_freq", 0),
    ("local_update", "no"),
    ("real_ratio", "0.5"),
    *[(name, value) for name, value in FOUND_IN_ZIPS if name != "model_kwargs"],
    ("policy", "CnnPolicy"),
    ("policy", dict),
    ("env", 3),
    ("learning_rate", -1e-3),
    ("learning_rate", NAN),
    ("learning_rate", "1e-3"),
    ("buffer_size", 1.5e6),
    ("learning_starts", -1),
    ("learning_starts", None),
    ("batch_size", 32.0),
    ("tau", -0.1),
    ("tau", 1.5),
    ("tau", NAN),
    ("gamma", 1.01),
    ("gamma", NAN),
    ("train_freq", (0, "step")),
    ("train_freq", (1, "epoch")),
    ("train_freq", 2.5),
    ("gradient_steps", -2),
    ("gradient_steps", 1.0),
    ("action_noise", 0.1),
    ("replay_buffer_class", dict),
    ("replay_buffer_kwargs", [("handle_timeout_termination", False)]),
    ("optimize_memory_usage", True),
    ("optimize_memory_usage", "False"),
    ("n_steps", 3),
    ("ent_coef", INF),
    ("ent_coef", "automatic"),
    ("ent_coef", "auto_nan"),
    ("target_update_interval", 2),
    ("target_entropy", INF),
    ("target_entropy", "-1"),
    ("use_sde", True),
    ("sde_sample_freq", 4),
    ("use_sde_at_warmup", True),
    ("inner_optimizer", "trpo"),
    ("inner_optimizer", None),
    ("exploration", "DCPU"),
    ("ofu_beta", 0.0),
    ("ofu_beta", INF),
    ("local_update", 1),
    ("conservative_update", "yes"),
    ("hand_on_critics", "yes"),
    ("eta1", -0.5),
    ("eta1", "lin_inf_0.1"),
    ("eta1", True),
    ("eta2", NAN),
    ("eta2", "strict"),
    ("eta2", [0.1]),
    ("eta2_alpha", 0.0),
    ("dual_learning_rate", -1e-3),
    ("kl_backtracks", -1),
    ("kl_backtracks", 2.0),
    ("model_kwargs", [("hidden_sizes", (32,))]),
    ("model_kwargs", "hidden_sizes=(32,)"),
    ("model_train_freq", 0),
    ("rollout_batch_size", 0),
    ("rollout_length", (10, 5, 1, 3)),
    ("rollout_length", (0, 10, 1)),
    ("rollout_length", 1.5),
    ("model_buffer_iterations", 0),
    ("real_ratio", -0.1),
    ("real_ratio", NAN),
    ("inner_kwargs", {"horizon"}),
    ("inner_kwargs", "horizon=3"),
    ("max_divergences", 0),
    ("max_divergences", INF),
    ("reward_fn", "pendulum"),
    ("termination_fn", "hopper"),
    ("stats_window_size", 0),
    ("tensorboard_log", 1),
    ("policy_kwargs", "net_arch=[64]"),
    ("verbose", -1),
    ("verbose", "2"),
    ("seed", 1.5),
    ("seed", "0"),
    ("device", "gpu"),
    ("device", 0.5),
    ("_init_setup_model", "no"),
]


# (entry, bad value) of model_kwargs: at least one per entry.
BAD_MODEL_ENTRIES = [
    ("ensemble_size", True),
    ("ensemble_size", 0),
    *[(key, value) for name, entries in FOUND_IN_ZIPS if name == "model_kwargs" for key, value in entries.items()],
    ("num_elites", 0),
    ("num_elites", 2.0),
    ("hidden_sizes", 200),
    ("hidden_sizes", (200, 0)),
    ("model_type", "gp"),
    ("learning_rate", INF),
    ("learning_rate", 0.0),
    ("weight_decay", INF),
    ("weight_decay", -1e-4),
    ("batch_size", 0),
    ("max_epochs", 0),
    ("max_epochs", 2.5),
    ("fit_steps", 0),
    ("fit_steps", True),
    ("patience", 0),
    ("holdout_ratio", 1.0),
    ("holdout_ratio", -0.1),
    ("bootstrap", "True"),
    ("calibrate", 0),
    ("background", "yes"),
    ("background", 1),
    ("fit_precision", "float16"),
    ("fit_precision", True),
]
# (back end, entry, bad value) of inner_kwargs: at least one per entry of each back end.
BAD_INNER_ENTRIES = [
    ("ppo", "clip_range", 0.0),
    ("ppo", "clip_range", 1.0),
    ("ppo", "gae_lambda", 1.5),
    ("ppo", "ent_coef", -0.01),
    ("ppo", "vf_coef", INF),
    ("ppo", "max_grad_norm", 0.0),
    ("bptt", "horizon", 0),
    ("bptt", "max_grad_norm", -1.0),
    ("mpc", "horizon", 0),
    ("mpc", "population", 0),
    ("mpc", "elites", 0),
    ("mpc", "elites", 200),
    ("mpc", "iterations", 0),
    ("mpc", "init_std", 0.0),
    ("mpc", "init_std", INF),
    ("mpc", "search_space", "weights"),
    ("mpc", "plan_states", 0),
    ("mpc", "act_with_planner", "no"),
]


def test_every_parameter_and_entry_has_a_rule_and_a_bad_value():
    import inspect

    parameters = set(inspect.signature(DCPU.__init__).parameters) - {"self"}
    assert parameters == set(RULES)
    assert set(RULES) == {name for name, _ in BAD_VALUES}
    assert set(MODEL_RULES) == set(MODEL_DEFAULTS) == {key for key, _ in BAD_MODEL_ENTRIES}
    assert set(INNER_RULES) == set(INNER_DEFAULTS)
    for back_end, rules in INNER_RULES.items():
        assert set(rules) == set(INNER_DEFAULTS[back_end]) == {key for end, key, _ in BAD_INNER_ENTRIES if end == back_end}
    assert len(BAD_VALUES) + len(BAD_MODEL_ENTRIES) + len(BAD_INNER_ENTRIES) >= 135


@pytest.mark.parametrize("name, value", BAD_VALUES)
def test_a_bad_value_is_a_value_error_before_any_work(name, value):
    # An env id that does not exist: the error is the parameter's, raised before the env is made.
    params = {"policy": "MlpPolicy", "env": "NoSuchEnv-v0", name: value}
    with pytest.raises(ValueError, match="is invalid: it must be") as error:
        DCPU(**params)
    assert str(error.value).startswith(f"{name}={value!r} is invalid")


@pytest.mark.parametrize(
    "inner_optimizer, parameter, key, value",
    [("sac", "model_kwargs", key, value) for key, value in BAD_MODEL_ENTRIES]
    + [(back_end, "inner_kwargs", key, value) for back_end, key, value in BAD_INNER_ENTRIES],
)
def test_a_bad_entry_is_a_value_error_naming_the_entry_before_any_work(inner_optimizer, parameter, key, value):
    params = {"policy": "MlpPolicy", "env": "NoSuchEnv-v0", "inner_optimizer": inner_optimizer, parameter: {key: value}}
    with pytest.raises(ValueError, match="is invalid: it must be") as error:
        DCPU(**params)
    assert str(error.value).startswith(f"{parameter}[{key!r}]={value!r} is invalid")


@pytest.mark.parametrize(
    "name, value",
    [
        ("tau", 0.0),
        ("ent_coef", "auto_0.1"),
        ("ent_coef", 0),
        ("train_freq", (1, "episode")),
        ("train_freq", [25, "step"]),
        ("batch_size", np.int64(32)),
        ("rollout_length", np.int64(2)),
        ("eta1", np.float32(0.1)),
        ("model_kwargs", dict(ensemble_size=np.int64(3), hidden_sizes=(np.int64(32),), max_epochs=np.int64(3))),
        ("learning_rate", lambda progress: 1e-3 * progress),
        ("eta1", "lin_0.2_0.05"),
        ("action_noise", NormalActionNoise(np.zeros(1), 0.1 * np.ones(1))),
        ("optimize_memory_usage", False),
        ("n_steps", 1),
        ("target_update_interval", 1),
        ("use_sde", False),
        ("sde_sample_freq", -1),
        ("use_sde_at_warmup", False),
        ("device", "cpu"),
    ],
)
def test_good_values_are_accepted(tiny_kwargs, name, value):
    model = DCPU("MlpPolicy", ENV_ID, **{**tiny_kwargs, name: value})
    model.learn(60)


@pytest.mark.parametrize("name, value", [("use_sde", True), ("optimize_memory_usage", True), ("target_update_interval", 2)])
def test_sac_features_dcpu_lacks_say_why(name, value):
    with pytest.raises(Unsupported, match="its SAC default"):
        DCPU("MlpPolicy", ENV_ID, **{name: value})


def _rewrite_member(source, target, member, transform):
    """Copy the zip ``source`` to ``target`` with ``member``'s bytes passed through ``transform``."""
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w") as copy:
        for item in original.infolist():
            content = original.read(item.filename)
            copy.writestr(item, transform(content) if item.filename == member else content)


@pytest.fixture
def saved_model(tiny_kwargs, tmp_path):
    DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs).save(tmp_path / "model")
    return tmp_path / "model.zip"


@pytest.mark.parametrize("name, value", [*FOUND_IN_ZIPS, ("learning_rate", INF)])
def test_load_validates_the_stored_hyperparameters_before_building_networks(saved_model, monkeypatch, name, value):
    edited = saved_model.with_name("edited.zip")

    def edit(data: bytes) -> bytes:
        stored = json.loads(data)
        return json.dumps({**stored, name: {**stored[name], **value} if isinstance(value, dict) else value}).encode()

    _rewrite_member(saved_model, edited, "data", edit)

    def no_networks(self):
        raise AssertionError("networks built before the hyperparameters were checked")

    monkeypatch.setattr(DCPU, "_setup_model", no_networks)
    (key, entry), *_ = value.items() if isinstance(value, dict) else [(None, value)]
    with pytest.raises(ValueError) as error:
        DCPU.load(edited)
    named = f"{name}={value!r}" if key is None else f"{name}[{key!r}]={entry!r}"
    assert str(error.value).startswith(f"{named} is invalid")


@pytest.mark.parametrize("member, match", [("policy.pth", "'policy.pth' is truncated"), ("data", "'data' member")])
def test_a_half_written_member_of_a_valid_zip_is_a_clear_error(saved_model, member, match):
    broken = saved_model.with_name("broken.zip")
    _rewrite_member(saved_model, broken, member, lambda content: content[: len(content) // 2])
    with pytest.raises(ValueError, match=match) as error:
        DCPU.load(broken)
    assert str(broken) in str(error.value) and "Load another copy" in str(error.value)


def test_load_kwargs_are_validated_too(saved_model):
    with pytest.raises(ValueError, match="learning_starts=-5"):
        DCPU.load(saved_model, learning_starts=-5)


@pytest.mark.parametrize("name, value", [("device", "gpu"), ("env", 3)])
def test_loads_own_env_and_device_are_validated_as_the_constructors(saved_model, name, value):
    with pytest.raises(ValueError, match=re.escape(f"{name}={value!r} is invalid")):
        DCPU.load(saved_model, **{name: value})
    with pytest.raises(ValueError, match=re.escape(f"{name}={value!r} is invalid")):
        DCPU(**{"policy": "MlpPolicy", "env": "Pendulum-v1", name: value})


def test_load_for_inference_with_a_zero_learning_rate(saved_model):
    # SB3's and rl_zoo3's way of loading a model only to act.
    model = DCPU.load(saved_model, custom_objects={"learning_rate": 0.0, "lr_schedule": lambda _: 0.0})
    assert model.learning_rate == 0.0
