"""The SB3 contract, as SB3's own tests check it for every algorithm."""

import csv
import json
import os
import re
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from sb3_dcpu import DCPU

ENV_ID = "Pendulum-v1"


def make_model(kwargs, env=ENV_ID, **extra):
    return DCPU("MlpPolicy", env, seed=0, **{**kwargs, **extra})


SAC_KEYS = ["local/critic_loss", "local/ent_coef", "conservative/critic_loss", "model/local_buffer_size"]
PPO_KEYS = ["local/value_loss", "local/clip_fraction", "conservative/value_loss", "conservative/clip_fraction"]
BPTT_KEYS = ["local/model_return", "local/value_loss", "local/grad_norm", "local/ent_coef", "conservative/model_return"]
MPC_KEYS = ["local/bc_loss", "conservative/bc_loss", "mpc/planner_ms_per_step", "time/conservative_planning_s"]
INNER_OPTIMIZERS = ["sac", "ppo", "bptt", "mpc"]


@pytest.mark.parametrize(
    "inner_optimizer, specific_keys", [("sac", SAC_KEYS), ("ppo", PPO_KEYS), ("bptt", BPTT_KEYS), ("mpc", MPC_KEYS)]
)
def test_learn_predict_and_logged_keys(tiny_kwargs, tiny_inner_kwargs, tmp_path, inner_optimizer, specific_keys):
    from stable_baselines3.common.logger import configure

    model = make_model(tiny_kwargs, inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer])
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(420, log_interval=1)
    obs = model.get_env().reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1, 1)
    assert model.action_space.contains(action[0])
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in [
        "model/train_loss",
        "model/holdout_loss",
        "model/omega",
        "model/rollout_length",
        "local/kl",
        "local/lambda",
        "local/eta",
        "local/actor_loss",
        "conservative/kl",
        "conservative/lambda",
        "conservative/eta",
        "conservative/actor_loss",
        "local/kl_final",
        "local/step_fraction",
        "conservative/kl_final",
        "time/fps",
        *specific_keys,
    ]:
        assert key in header, key
    # The line search hands on policies inside both trust regions (eta1 = eta2 = 0.1).
    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    finals = [float(row[key]) for row in rows for key in ("local/kl_final", "conservative/kl_final") if row[key]]
    assert finals and max(finals) <= 0.1


@pytest.mark.parametrize("inner_optimizer", INNER_OPTIMIZERS)
def test_every_back_end_binds_its_trust_region_by_default(tiny_kwargs, tiny_inner_kwargs, tmp_path, inner_optimizer):
    back_end = dict(inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer])
    model = make_model(tiny_kwargs, **back_end)
    assert model.kl_backtracks == 10
    model.save(tmp_path / "m")
    assert DCPU.load(tmp_path / "m").kl_backtracks == 10
    assert make_model(tiny_kwargs, **back_end, kl_backtracks=3).kl_backtracks == 3


@pytest.mark.parametrize("inner_optimizer", INNER_OPTIMIZERS)
def test_save_load_round_trip(tiny_kwargs, tiny_inner_kwargs, tmp_path, inner_optimizer):
    model = make_model(tiny_kwargs, inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer])
    model.learn(150)
    obs = np.stack([model.observation_space.sample() for _ in range(20)])
    actions, _ = model.predict(obs, deterministic=True)
    params = model.get_parameters()
    model.save(tmp_path / "dcpu")
    assert {"dynamics.pth", "policy.pth", "pytorch_variables.pth"} <= set(zipfile.ZipFile(tmp_path / "dcpu.zip").namelist())

    loaded = DCPU.load(tmp_path / "dcpu", env=make_vec_env(ENV_ID, seed=1))
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], actions, atol=1e-6)
    assert (loaded.model_kwargs, loaded.inner_kwargs) == (model.model_kwargs, model.inner_kwargs)
    loaded_params = loaded.get_parameters()
    assert params.keys() == loaded_params.keys()
    for name, state in params.items():
        for key, value in _flatten(state).items():
            other = _flatten(loaded_params[name])[key]
            if isinstance(value, th.Tensor):
                th.testing.assert_close(value, other, msg=f"{name}/{key}")
            else:
                assert value == other, f"{name}/{key}"
    # The ensemble with its normalizers, elites and the dual variables came back.
    th.testing.assert_close(loaded.dynamics.input_std, model.dynamics.input_std)
    assert bool(loaded.dynamics.fitted)
    assert loaded.local_trust_region.lambda_ == pytest.approx(model.local_trust_region.lambda_)
    if inner_optimizer in ("sac", "bptt"):  # their learned entropy coefficients
        assert model.conservative_learner.log_ent_coef.item() != 0.0  # it moved from its init, log(1)
        assert loaded.conservative_learner.log_ent_coef.item() == pytest.approx(model.conservative_learner.log_ent_coef.item())
        assert "conservative_learner.ent_coef_optimizer" in params
    if inner_optimizer in ("ppo", "bptt"):  # their state-value networks and optimizers
        assert "policy.value.optimizer" in params
    # Training continues.
    loaded.learn(50, reset_num_timesteps=False)
    assert loaded.num_timesteps == 200


def _flatten(state, prefix=""):
    out = {}
    for key, value in state.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}/"))
        elif isinstance(value, list):
            out[f"{prefix}{key}"] = str(value)
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_set_parameters_rejects_unknown_and_missing_keys(tiny_kwargs):
    model = make_model(tiny_kwargs)
    params = model.get_parameters()
    with pytest.raises(ValueError):
        model.set_parameters({**params, "not_a_module": {}}, exact_match=True)
    missing = dict(params)
    missing.pop("dynamics")
    with pytest.raises(ValueError):
        model.set_parameters(missing, exact_match=True)


def test_replay_buffer_round_trip(tiny_kwargs, tmp_path):
    model = make_model(tiny_kwargs)
    model.learn(100)
    model.save_replay_buffer(tmp_path / "buffer")
    old = model.replay_buffer
    model.load_replay_buffer(tmp_path / "buffer")
    new = model.replay_buffer
    for name in ("observations", "actions", "rewards", "dones", "timeouts", "next_observations"):
        np.testing.assert_array_equal(getattr(old, name), getattr(new, name))
    assert new.pos == old.pos == 100


def _run(kwargs, seed):
    model = DCPU("MlpPolicy", ENV_ID, seed=seed, **kwargs)
    model.learn(125)
    rb = model.replay_buffer
    obs = np.random.default_rng(0).uniform(-1, 1, size=(10, 3)).astype(np.float32)
    return rb.actions[: rb.pos].copy(), rb.rewards[: rb.pos].copy(), model.predict(obs, deterministic=True)[0]


def test_same_seed_same_run(tiny_kwargs):
    np.random.seed(123)
    first = _run(tiny_kwargs, seed=3)
    np.random.seed(123)
    second = _run(tiny_kwargs, seed=3)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    other = _run(tiny_kwargs, seed=4)
    assert not np.array_equal(first[0], other[0])


@pytest.mark.parametrize("inner_optimizer", INNER_OPTIMIZERS)
def test_eval_and_checkpoint_callbacks(tiny_kwargs, tiny_inner_kwargs, tmp_path, inner_optimizer):
    model = make_model(tiny_kwargs, inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer])
    eval_callback = EvalCallback(
        make_vec_env(ENV_ID, seed=5),
        eval_freq=50,
        n_eval_episodes=1,
        log_path=str(tmp_path),
        best_model_save_path=str(tmp_path),
    )
    checkpoint = CheckpointCallback(save_freq=75, save_path=str(tmp_path), save_replay_buffer=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.learn(150, callback=[eval_callback, checkpoint])
    # The evaluation env gets the training env's finite-value check: SB3 sees the same type.
    assert not [w for w in caught if "not of the same type" in str(w.message)]
    assert len(np.load(tmp_path / "evaluations.npz")["timesteps"]) == 3
    assert (tmp_path / "best_model.zip").exists()
    assert (tmp_path / "rl_model_150_steps.zip").exists()
    assert (tmp_path / "rl_model_replay_buffer_150_steps.pkl").exists()
    DCPU.load(tmp_path / "rl_model_150_steps.zip")


def test_callback_returning_false_stops_training(tiny_kwargs):
    class Stop(BaseCallback):
        def _on_step(self) -> bool:
            return False

    stop = Stop()
    model = make_model(tiny_kwargs)
    model.learn(1000, callback=stop)
    assert stop.n_calls == 1
    assert model.num_timesteps == 1


def test_progress_bar_and_functional_callback(tiny_kwargs):
    calls = []
    model = make_model(tiny_kwargs)
    # Off-policy collection runs whole ``train_freq`` chunks (25 steps here), as in SB3.
    model.learn(75, progress_bar=True, callback=lambda _locals, _globals: calls.append(1) or True)
    assert len(calls) == 75


@pytest.mark.parametrize(
    "vec_env_cls, inner_optimizer",
    [(DummyVecEnv, "sac"), (SubprocVecEnv, "sac"), (DummyVecEnv, "ppo"), (DummyVecEnv, "bptt"), (DummyVecEnv, "mpc")],
)
def test_vec_env_with_two_envs(tiny_kwargs, tiny_inner_kwargs, vec_env_cls, inner_optimizer):
    env = make_vec_env(ENV_ID, n_envs=2, seed=0, vec_env_cls=vec_env_cls)
    model = make_model(tiny_kwargs, env=env, inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer])
    model.learn(150)
    assert model.num_timesteps == 150
    assert model.replay_buffer.pos == 75
    assert model.dynamics.fitted
    mean_return, _ = evaluate_policy(model, env, n_eval_episodes=2)
    assert np.isfinite(mean_return)
    env.close()


@pytest.mark.parametrize("inner_optimizer", INNER_OPTIMIZERS)
def test_float64_observations_of_mujoco_tasks(tiny_kwargs, tiny_inner_kwargs, inner_optimizer):
    env = gym.make("InvertedPendulum-v5")
    assert env.observation_space.dtype == np.float64
    model = make_model(tiny_kwargs, env=env, inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer])
    model.learn(100)
    assert model.termination_fn.__name__ == "inverted_pendulum_termination"
    assert model.dynamics.fitted
    if inner_optimizer == "sac":  # the back end that keeps model transitions
        assert model.conservative_buffer.observations.dtype == th.float32
    else:
        assert model.conservative_buffer is None


def test_set_env_checks_spaces_and_n_envs(tiny_kwargs):
    model = make_model(tiny_kwargs)
    model.set_env(make_vec_env(ENV_ID, seed=1))
    with pytest.raises(ValueError):
        model.set_env(make_vec_env("MountainCarContinuous-v0"))
    with pytest.raises(AssertionError):
        model.set_env(make_vec_env(ENV_ID, n_envs=2))


def test_tensorboard_run_folders(tiny_kwargs, tmp_path):
    model = make_model(tiny_kwargs, tensorboard_log=str(tmp_path))
    model.learn(75)
    model.learn(75, reset_num_timesteps=False)
    model.learn(75)
    assert sorted(os.listdir(tmp_path)) == ["DCPU_1", "DCPU_2"]
    assert model.num_timesteps == 75


def test_reset_num_timesteps_false_accumulates(tiny_kwargs):
    model = make_model(tiny_kwargs)
    model.learn(75)
    model.learn(75, reset_num_timesteps=False)
    assert model.num_timesteps == 150


class _DictObsEnv(gym.Env):
    observation_space = spaces.Dict({"x": spaces.Box(-1, 1, (2,))})
    action_space = spaces.Box(-1, 1, (1,))


class _ImageObsEnv(gym.Env):
    observation_space = spaces.Box(0, 255, (8, 8, 3), dtype=np.uint8)
    action_space = spaces.Box(-1, 1, (1,))


class _UnboundedActionEnv(gym.Env):
    observation_space = spaces.Box(-1, 1, (2,))
    action_space = spaces.Box(-np.inf, np.inf, (1,))


@pytest.mark.parametrize(
    "env, match",
    [
        ("CartPole-v1", "Box \\(continuous\\) action"),
        (_DictObsEnv(), "1-D Box observation"),
        (_ImageObsEnv(), "1-D Box observation"),
        (_UnboundedActionEnv(), "finite action bounds"),
    ],
)
def test_unsupported_spaces_raise_a_clear_error(env, match):
    with pytest.raises(ValueError, match=match):
        DCPU("MlpPolicy", env)


def test_a_model_without_env_is_refused_unless_it_is_not_built():
    with pytest.raises(ValueError, match="env=None is invalid here"):
        DCPU("MlpPolicy", None)
    assert DCPU("MlpPolicy", None, _init_setup_model=False).env is None  # as SB3's load builds it


def test_corrupted_or_foreign_file_raises_a_clear_error(tiny_kwargs, tmp_path):
    model = make_model(tiny_kwargs)
    model.save(tmp_path / "good.zip")
    data = (tmp_path / "good.zip").read_bytes()
    (tmp_path / "truncated.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="zip"):
        DCPU.load(tmp_path / "truncated.zip")
    SAC("MlpPolicy", ENV_ID, buffer_size=100).save(tmp_path / "sac.zip")
    with pytest.raises(ValueError, match="SAC"):
        DCPU.load(tmp_path / "sac.zip")


def test_vec_normalize_is_rejected_before_training(tiny_kwargs):
    model = make_model(tiny_kwargs, env=VecNormalize(make_vec_env(ENV_ID)))
    with pytest.raises(ValueError, match="VecNormalize"):
        model.learn(10)
    assert model.num_timesteps == 0


@pytest.mark.parametrize(
    "name, value, match",
    [
        ("model_kwargs", dict(ensemble_size=0), "model_kwargs['ensemble_size']=0"),
        ("model_kwargs", dict(num_elites=9), "model_kwargs['num_elites']=9"),
        ("real_ratio", 1.5, "real_ratio=1.5"),
        ("rollout_length", 0, "rollout_length=0"),
        ("rollout_length", (10, 5, 1, 3), "rollout_length"),
        ("eta1", -1.0, "eta1=-1.0"),
        ("eta2", "strict", "eta2='strict'"),
        ("model_kwargs", dict(model_type="gp"), "model_kwargs['model_type']='gp'"),
        ("batch_size", 0, "batch_size=0"),
        ("rollout_batch_size", 0, "rollout_batch_size=0"),
        ("model_kwargs", dict(holdout_ratio=1.0), "model_kwargs['holdout_ratio']=1.0"),
        ("termination_fn", "hopper", "termination_fn='hopper'"),
        ("exploration", "ofu-ish", "exploration='ofu-ish'"),
        ("inner_optimizer", "trpo", "inner_optimizer='trpo'"),
    ],
)
def test_invalid_hyperparameters_raise_value_error(tiny_kwargs, name, value, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        make_model(tiny_kwargs, **{name: value})


@pytest.mark.parametrize(
    "eta1, eta2, model_type, rollout_length, calibrate",
    [
        (0.1, "adaptive", "deterministic", 1, True),
        (None, None, "probabilistic", (50, 100, 1, 3), True),
        ("lin_0.2_0.05", 0.05, "deterministic", 2, False),
    ],
)
def test_options_run_and_save(tiny_kwargs, tmp_path, eta1, eta2, model_type, rollout_length, calibrate):
    model_kwargs = {**tiny_kwargs.pop("model_kwargs"), "model_type": model_type, "calibrate": calibrate}
    model = make_model(tiny_kwargs, eta1=eta1, eta2=eta2, model_kwargs=model_kwargs, rollout_length=rollout_length)
    model.learn(125)
    model.save(tmp_path / "m")
    loaded = DCPU.load(tmp_path / "m")
    obs = np.stack([model.observation_space.sample() for _ in range(5)])
    np.testing.assert_allclose(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0], atol=1e-6
    )
    if eta2 == "adaptive":
        assert model.conservative_trust_region.current_eta() == pytest.approx(2 * model.rollout_disagreement**2)
    if calibrate:
        assert not th.equal(model.dynamics.calibration_scale, th.ones_like(model.dynamics.calibration_scale))
        th.testing.assert_close(loaded.dynamics.calibration_scale, model.dynamics.calibration_scale)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(local_update=False, conservative_update=False), "no policy update"),
        (dict(exploration="psrl", eta2=0.1), "eta2=0.1 has no effect with exploration='psrl'"),
        (dict(exploration="greedy", eta1=0.05), "eta1=0.05 has no effect with exploration='greedy'"),
        (dict(exploration="greedy", local_update=False), "local_update=False is an ablation"),
        (dict(local_update=False, eta1=0.2), "eta1=0.2 has no effect with local_update=False"),
        (dict(conservative_update=False, eta2="adaptive"), "eta2='adaptive' has no effect with conservative_update=False"),
        (dict(exploration="ofu", inner_optimizer="bptt"), "exploration='ofu' needs a learner"),
        (dict(exploration="ofu", inner_optimizer="mpc"), "inner_optimizer='mpc' does not"),
        (dict(inner_optimizer="ppo", inner_kwargs=dict(clip_range=0.0)), "inner_kwargs['clip_range']=0.0 is invalid"),
        (dict(inner_optimizer="mpc", inner_kwargs=dict(elites=200)), "inner_kwargs['elites']=200 is invalid"),
        (
            dict(inner_optimizer="mpc", inner_kwargs=dict(search_space="weights")),
            "inner_kwargs['search_space']='weights' is invalid",
        ),
        (
            dict(inner_optimizer="mpc", inner_kwargs=dict(init_std=0.0)),
            "inner_kwargs['init_std']=0.0 is invalid: it must be None or > 0",
        ),
    ],
)
def test_combinations_that_make_no_sense_are_rejected(tiny_kwargs, kwargs, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        make_model(tiny_kwargs, **kwargs)


UPDATE_STRUCTURES = [
    (dict(), ("local", "conservative"), 0.1, 0.1),
    (dict(local_update=False), ("conservative",), None, 0.1),
    (dict(conservative_update=False), ("local",), 0.1, None),
    (dict(exploration="greedy"), ("greedy",), None, None),
    (dict(exploration="psrl"), ("psrl",), None, None),
    (dict(exploration="ofu"), ("ofu",), None, None),
]


@pytest.mark.parametrize(
    "inner_optimizer, kwargs, prefixes, eta1, eta2",
    [
        (inner, *case)
        for inner in INNER_OPTIMIZERS
        for case in UPDATE_STRUCTURES
        # OFU's hallucinated controls need a learner that optimizes them (rejected: see above).
        if not (case[0].get("exploration") == "ofu" and inner in ("bptt", "mpc"))
    ],
)
def test_exploration_modes_and_ablations(
    tiny_kwargs, tiny_inner_kwargs, tmp_path, inner_optimizer, kwargs, prefixes, eta1, eta2
):
    from stable_baselines3.common.logger import configure

    back_end = dict(inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer])
    model = make_model(tiny_kwargs, **back_end, rollout_length=3, **kwargs)
    assert (model.eta1, model.eta2) == (eta1, eta2)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(420, log_interval=1)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    logged = {key.split("/")[0] for key in header if key.endswith("/actor_loss")}
    assert logged == set(prefixes)
    # Every system logs the confidence-set width along its last procedure's rollouts.
    assert "model/omega" in header and np.isfinite(model.rollout_disagreement)
    if model.exploration == "psrl":
        assert "psrl/member" in header
    model.save(tmp_path / "m")
    loaded = DCPU.load(tmp_path / "m")
    assert (loaded.exploration, loaded.eta1, loaded.eta2) == (model.exploration, eta1, eta2)
    obs = np.random.default_rng(0).uniform(-1, 1, size=(5, 3)).astype(np.float32)
    np.testing.assert_allclose(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0], atol=1e-6
    )


class _ActionShapeGuard(gym.Wrapper):
    """Fails the test if anything but a real action reaches the env."""

    def step(self, action):
        assert np.shape(action) == self.action_space.shape, f"action of shape {np.shape(action)} reached the env"
        assert self.action_space.contains(np.asarray(action, dtype=np.float32))
        return self.env.step(action)


def test_hallucinated_controls_never_reach_the_env(tiny_kwargs, tmp_path):
    env = make_vec_env(ENV_ID, seed=0, wrapper_class=_ActionShapeGuard)
    model = make_model(tiny_kwargs, env=env, exploration="ofu")
    assert model.policy.hallucination_dim == 3
    assert model.actor.action_dist.action_dim == 4  # (a, u): 1 real + 3 hallucinated
    model.learn(150)
    assert model.replay_buffer.actions.shape[-1] == 1
    assert model.conservative_buffer.actions.shape[-1] == 4
    assert model.predict(env.reset(), deterministic=True)[0].shape == (1, 1)
    assert np.isfinite(evaluate_policy(model, env, n_eval_episodes=1)[0])
    model.save(tmp_path / "ofu")
    assert DCPU.load(tmp_path / "ofu", env=env).policy.hallucination_dim == 3


def test_optimistic_step_moves_inside_the_confidence_set():
    from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
    from sb3_dcpu.dynamics.model_env import ModelEnv
    from sb3_dcpu.dynamics.trainer import ModelTrainer

    th.manual_seed(0)
    model = DynamicsEnsemble(2, 1, ensemble_size=3, hidden_sizes=(16,))
    obs, actions = th.randn(300, 2), th.rand(300, 1) * 2 - 1
    ModelTrainer(model, max_epochs=3).fit(obs, actions, obs + th.randn(300, 2) * 0.1, th.randn(300))
    model_env = ModelEnv(model, mode="optimistic", hallucination_dim=2, beta=2.0)
    with th.no_grad():
        center, std = model.predictive(model.normalize_inputs(obs[:8], actions[:8]))
        low = model_env.step(obs[:8], th.cat([actions[:8], -th.ones(8, 2)], dim=1))
        high = model_env.step(obs[:8], th.cat([actions[:8], th.ones(8, 2)], dim=1))
    delta = ((high.next_obs - low.next_obs) / model.target_std[:2]).clamp_min(0)
    unclipped = (high.next_obs < model.obs_high) & (low.next_obs > model.obs_low)
    th.testing.assert_close(delta[unclipped], (4.0 * std[:, :2])[unclipped], rtol=1e-4, atol=1e-5)
    th.testing.assert_close(high.rewards, low.rewards)  # the reward is the mean prediction's


def test_local_only_ablation_executes_q(tiny_kwargs):
    model = make_model(tiny_kwargs, conservative_update=False)
    model.learn(100)
    for p, q in zip(model.policy.actor.parameters(), model.policy.actor_q.parameters(), strict=True):
        th.testing.assert_close(p, q)


def test_known_reward_and_termination_functions_are_used(tiny_kwargs):
    seen = {"reward": 0, "termination": 0}

    def reward_fn(obs, action, next_obs):
        seen["reward"] += 1
        assert (action.abs() <= 2.0).all()  # env-scale actions of Pendulum
        cos, sin, velocity = obs.T
        return -(th.atan2(sin, cos) ** 2 + 0.1 * velocity**2 + 0.001 * action[:, 0] ** 2)

    def termination_fn(obs, action, next_obs):
        seen["termination"] += 1
        return th.zeros(len(obs), dtype=th.bool)

    model = make_model(tiny_kwargs, reward_fn=reward_fn, termination_fn=termination_fn)
    assert not model.dynamics.learn_reward
    model.learn(100)
    assert seen["reward"] > 0 and seen["termination"] > 0


@pytest.mark.parametrize("env_id, expected", [("Hopper-v5", "hopper_termination"), ("Pendulum-v1", None)])
def test_termination_fn_is_chosen_from_the_env_id(tiny_kwargs, env_id, expected):
    model = make_model(tiny_kwargs, env=env_id)
    assert getattr(model.termination_fn, "__name__", None) == expected


def test_the_model_buffers_hold_their_iterations_of_rollouts_at_the_scheduled_length(tiny_kwargs):
    # Iterations at steps 75, 100, ..., 200 roll out 1, 1, 2, 2, 2, 2 steps from 32 states each.
    schedule = (0, 1000, 1, 5)
    model = make_model(tiny_kwargs, rollout_length=schedule, model_buffer_iterations=2)
    model.learn(200)
    rows = tiny_kwargs["rollout_batch_size"] * 2  # Pendulum never terminates: every rollout runs its 2 steps
    for buffer in (model.local_buffer, model.conservative_buffer):
        assert (buffer.capacity, buffer.size) == (rows * 2, rows * 2)  # two iterations, not two of the longest


def test_learning_from_step_zero_again_refits_a_loaded_model(tiny_kwargs, tmp_path):
    model = make_model(tiny_kwargs)
    model.learn(150)
    model.save(tmp_path / "model")
    loaded = DCPU.load(tmp_path / "model", env=ENV_ID)
    fits = []
    fit = loaded._fit_dynamics
    loaded._fit_dynamics = lambda **kwargs: (fits.append(loaded.num_timesteps), fit(**kwargs))
    loaded.learn(150, reset_num_timesteps=True)  # rl_zoo3's --trained-agent continues this way
    assert fits and fits[0] <= 100  # the fit made at step 150 of the first run is not taken as recent


def test_main_entry_point(capsys):
    from sb3_dcpu.__main__ import main

    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # the evaluation env is wrapped in Monitor: SB3 does not warn
        figures = main(["--timesteps", "75", "--eval-episodes", "1"])
    out = capsys.readouterr().out
    assert (figures["env"], figures["timesteps"], figures["seed"]) == ("Pendulum-v1", 75, 0)
    assert f"{figures['mean_return']:.1f} +/- {figures['std_return']:.1f}" in out
    assert "DCPU on Pendulum-v1 (its zoo entry)" in out and "deterministic evaluation over 1 other episodes" in out
    assert th.get_num_threads() == 1
    # No check in 75 steps, so the job trains to the end of the entry's 50-step iteration; -200 is Pendulum's solved return.
    assert (figures["steps"], figures["stop_at"]) == (100, -200.0) and "100 env steps in" in out


@pytest.mark.parametrize(
    ("stop_at", "steps", "said"),
    [("-1e9", 50, "stopped at a check >= -1e+09"), ("1e9", 150, "no check reached 1e+09"), ("none", 150, "steps/s);")],
)
def test_main_job_stops_at_the_first_check_that_reaches_its_return(capsys, stop_at, steps, said):
    from sb3_dcpu.__main__ import main

    argv = [
        "--timesteps",
        "150",
        "--check-freq",
        "50",
        f"--stop-at={stop_at}",
        "--check-episodes",
        "1",
        "--eval-episodes",
        "1",
    ]
    figures = main(argv)
    out = capsys.readouterr().out
    assert figures["steps"] == steps and f"{steps} env steps in" in out and said in out
    assert figures["stop_at"] == (None if stop_at == "none" else float(stop_at))


def test_main_job_checks_and_evaluates_its_episodes_side_by_side(monkeypatch):
    import sb3_dcpu.__main__ as job

    checks = []

    class Recording(job.EvalCallback):
        def __init__(self, eval_env, **kwargs):
            checks.append((eval_env.num_envs, kwargs["n_eval_episodes"]))
            super().__init__(eval_env, **kwargs)

    def evaluate(model, env, n_eval_episodes, deterministic):
        evaluated.append((env.num_envs, n_eval_episodes))
        return 0.0, 0.0

    evaluated: list[tuple[int, int]] = []
    monkeypatch.setattr(job, "EvalCallback", Recording)
    monkeypatch.setattr(job, "evaluate_policy", evaluate)
    figures = job.main(["--timesteps", "1", "--check-episodes", "3", "--eval-episodes", "2"])
    assert checks == [(3, 3)] and evaluated == [(2, 2)] and figures["check_episodes"] == 3  # one env an episode
    env = job.episodes_env("Pendulum-v1", 2, seed=5)
    assert [type(e).__name__ for e in env.envs] == ["Monitor", "Monitor"]
    assert not np.allclose(*env.reset())  # each copy starts from its own state


@pytest.mark.parametrize(("flag", "value"), [("--stop-at", "fast"), ("--check-freq", "0"), ("--check-episodes", "0")])
def test_main_job_refuses_a_bad_option(capsys, flag, value):
    from sb3_dcpu.__main__ import main

    with pytest.raises(SystemExit):
        main([f"{flag}={value}"])
    assert f"{flag}={value}" in capsys.readouterr().err


def test_main_job_reads_sacs_steps_from_the_suite(tmp_path):
    from sb3_dcpu.__main__ import sac_steps_to

    def run(algo, returns):
        return {"algo": algo, "steps": 300, "points": [{"steps": 100 * i, "return": r} for i, r in enumerate(returns)]}

    runs = [run("SAC", [-900, -300, -150, -140]), run("SAC", [-900, -800, -190, -100]), run("DCPU", [-900, -100, -100, -100])]
    (tmp_path / "x.json").write_text(json.dumps({"kind": "sample_efficiency", "env": "Pendulum-v1", "runs": runs}))
    assert "a median of 200 env steps (2 runs" in sac_steps_to("Pendulum-v1", -200, tmp_path)
    assert "had not reached it" in sac_steps_to("Pendulum-v1", -120, tmp_path)
    assert "before any training" in sac_steps_to("Pendulum-v1", -950, tmp_path)
    assert sac_steps_to("Hopper-v5", -200, tmp_path) is None
