"""Faults survived and bad input rejected: kill and resume, Ctrl-C, divergence, NaN input, bad files."""

import io
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_dcpu import DCPU
from sb3_dcpu.checkpoints import latest_checkpoint, resume
from sb3_dcpu.envs.finite import VecCheckFinite

ENV_ID = "Pendulum-v1"
OBS = np.random.default_rng(0).uniform(-1, 1, size=(8, 3)).astype(np.float32)


def _all_finite(model: DCPU) -> bool:
    return all(bool(th.isfinite(p).all()) for p in [*model.policy.parameters(), *model.dynamics.parameters()])


def test_kill_and_resume_loses_nothing(tmp_path):
    """A training process killed with SIGKILL resumes from its last checkpoint and finishes."""
    script = tmp_path / "train.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import time
            from stable_baselines3.common.callbacks import CheckpointCallback, CallbackList, BaseCallback
            from sb3_dcpu import DCPU

            class Slow(BaseCallback):
                def _on_step(self):
                    time.sleep(0.01)
                    return True

            kwargs = dict(learning_starts=50, train_freq=25, gradient_steps=5, batch_size=32,
                          model_kwargs=dict(ensemble_size=3, hidden_sizes=(32, 32), max_epochs=5), rollout_batch_size=32,
                          policy_kwargs=dict(net_arch=[32, 32]))
            model = DCPU("MlpPolicy", "{ENV_ID}", seed=0, **kwargs)
            checkpoints = CheckpointCallback(save_freq=100, save_path=r"{tmp_path / "ckpt"}", save_replay_buffer=True)
            model.learn(100_000, callback=CallbackList([checkpoints, Slow()]))
            """
        )
    )
    process = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while time.time() < deadline:
        try:
            model_path, buffer_path = latest_checkpoint(tmp_path / "ckpt")
            if "300" in model_path.name and buffer_path is not None:
                break
        except FileNotFoundError:
            pass
        assert process.poll() is None, process.stderr.read().decode()[-2000:]
        time.sleep(0.2)
    else:
        pytest.fail("no checkpoint at 300 steps within 300 s")
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL

    model_path, buffer_path = latest_checkpoint(tmp_path / "ckpt")
    steps = int(model_path.stem.split("_")[-2])
    checkpoint = DCPU.load(model_path)
    resumed = resume(tmp_path / "ckpt", env=make_vec_env(ENV_ID, seed=1))
    # Atomic writes: a save the kill cut short left at most a temporary file, which resume removed.
    assert not [p for p in (tmp_path / "ckpt").iterdir() if p.name.startswith(".")]
    assert resumed.num_timesteps == steps
    # Every real transition the checkpoint held: SB3 calls the callback before it stores the
    # step's own transition, so a checkpoint at N steps holds N - 1.
    assert resumed.replay_buffer.pos == steps - 1
    assert bool(resumed.dynamics.fitted)
    th.testing.assert_close(resumed.dynamics.input_mean, checkpoint.dynamics.input_mean)
    assert resumed.local_trust_region.lambda_ == pytest.approx(checkpoint.local_trust_region.lambda_)
    assert resumed.conservative_trust_region.lambda_ == pytest.approx(checkpoint.conservative_trust_region.lambda_)
    for copy in ("actor", "actor_q", "actor_prev", "critic", "critic_q"):
        for a, b in zip(
            getattr(resumed.policy, copy).parameters(), getattr(checkpoint.policy, copy).parameters(), strict=True
        ):
            th.testing.assert_close(a, b)
    # The policy is the checkpoint's, not a fresh one.
    np.testing.assert_allclose(resumed.predict(OBS, deterministic=True)[0], checkpoint.predict(OBS, deterministic=True)[0])
    old_obs = resumed.replay_buffer.observations[: steps - 1].copy()
    resumed.learn(100, reset_num_timesteps=False)
    assert resumed.num_timesteps == steps + 100
    np.testing.assert_array_equal(resumed.replay_buffer.observations[: steps - 1], old_obs)


def test_atomic_save_keeps_the_last_good_file(tmp_path, monkeypatch):
    model = DCPU("MlpPolicy", ENV_ID, seed=0, learning_starts=10)
    model.save(tmp_path / "model")
    good = (tmp_path / "model.zip").read_bytes()

    def crash(*args, **kwargs):
        raise KeyboardInterrupt  # killed mid-write

    monkeypatch.setattr("stable_baselines3.common.base_class.save_to_zip_file", crash)
    with pytest.raises(KeyboardInterrupt):
        model.save(tmp_path / "model")
    assert (tmp_path / "model.zip").read_bytes() == good
    assert [p.name for p in tmp_path.iterdir()] == ["model.zip"]


@pytest.mark.parametrize("where", ["callback", "policy update"])
def test_ctrl_c_leaves_a_model_that_saves_loads_and_trains(tiny_kwargs, tmp_path, where):
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == 120:
                raise KeyboardInterrupt
            return True

    if where == "policy update":
        original = model.conservative_learner.update
        calls = []

        def interrupted(*args, **kwargs):
            calls.append(1)
            if len(calls) == 3:
                raise KeyboardInterrupt
            return original(*args, **kwargs)

        model.conservative_learner.update = interrupted
    with pytest.raises(KeyboardInterrupt):
        model.learn(1000, callback=Interrupt() if where == "callback" else None)
    assert _all_finite(model)
    model.save(tmp_path / "interrupted")
    loaded = DCPU.load(tmp_path / "interrupted", env=make_vec_env(ENV_ID, seed=1))
    np.testing.assert_allclose(
        loaded.predict(OBS, deterministic=True)[0], model.predict(OBS, deterministic=True)[0], atol=1e-6
    )
    loaded.learn(50, reset_num_timesteps=False)


def test_a_transient_divergence_restores_the_last_good_weights(tiny_kwargs):
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)
    original = model.local_learner.batch_sampler
    poisoned = []

    def sampler(sample_real, batch_size):
        sample = original(sample_real, batch_size)
        if poisoned:
            return sample
        poisoned.append(1)

        def poisoned_sample(n):  # one batch with a NaN reward
            stacks = list(sample(n))
            rewards = stacks[0].rewards.clone()
            rewards[0, 0] = float("nan")
            return [stacks[0]._replace(rewards=rewards), *stacks[1:]]

        return poisoned_sample

    model.local_learner.batch_sampler = sampler
    model.learn(150)
    assert model.divergences == 1
    assert model.num_timesteps == 150
    assert _all_finite(model)


def test_a_persistent_divergence_raises_a_clear_error(tiny_kwargs):
    model = DCPU("MlpPolicy", ENV_ID, seed=0, real_ratio=1.0, max_divergences=2, **tiny_kwargs)
    model.learn(75)
    model.replay_buffer.rewards[: model.replay_buffer.pos : 2] = np.nan  # poison the real data
    with pytest.raises(RuntimeError, match="diverged 2 times in a row"):
        model.learn(100, reset_num_timesteps=False)
    assert _all_finite(model)


def test_model_fit_leaves_out_non_finite_transitions():
    from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
    from sb3_dcpu.dynamics.trainer import ModelTrainer

    model = DynamicsEnsemble(2, 1, ensemble_size=2, hidden_sizes=(16,))
    obs, actions, next_obs, rewards = th.randn(200, 2), th.rand(200, 1), th.randn(200, 2), th.randn(200)
    rewards[::10] = float("inf")
    next_obs[5, 1] = float("nan")
    stats = ModelTrainer(model, max_epochs=3).fit(obs, actions, next_obs, rewards)
    assert stats.dropped_nonfinite == 21
    assert not stats.diverged
    assert all(bool(th.isfinite(t).all()) for t in [*model.parameters(), *model.buffers()])


class _NanOnce(gym.Wrapper):
    def __init__(self, env, at_step):
        super().__init__(env)
        self.at_step, self.steps = at_step, 0

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        if self.steps == self.at_step:
            obs = obs.copy()
            obs[0] = np.nan
        return obs, reward, terminated, truncated, info


def test_an_env_returning_nan_is_rejected_naming_the_step(tiny_kwargs, tmp_path):
    env = make_vec_env(ENV_ID, seed=0, wrapper_class=_NanOnce, wrapper_kwargs=dict(at_step=60))
    model = DCPU("MlpPolicy", env, seed=0, **tiny_kwargs)
    with pytest.raises(ValueError, match="non-finite observation at step 60"):
        model.learn(200)
    # Nothing corrupt reached the replay buffer, and the model is still usable.
    assert np.isfinite(model.replay_buffer.observations[: model.replay_buffer.pos]).all()
    assert _all_finite(model)
    model.save(tmp_path / "m")


def test_a_replay_buffer_of_another_shape_is_rejected(tiny_kwargs, tmp_path):
    other = DCPU("MlpPolicy", "MountainCarContinuous-v0", seed=0, **tiny_kwargs)
    other.learn(60)
    other.save_replay_buffer(tmp_path / "other")
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)
    model.learn(60)
    before = model.replay_buffer
    with pytest.raises(ValueError, match=r"observation shape \(2,\) != \(3,\)"):
        model.load_replay_buffer(tmp_path / "other.pkl")
    assert model.replay_buffer is before
    (tmp_path / "broken.pkl").write_bytes((tmp_path / "other.pkl").read_bytes()[:100])
    with pytest.raises(ValueError, match="not a readable replay buffer"):
        model.load_replay_buffer(tmp_path / "broken.pkl")
    assert model.replay_buffer is before


def test_a_zip_whose_spaces_do_not_match_the_env_is_rejected(tiny_kwargs, tmp_path):
    DCPU("MlpPolicy", ENV_ID, **tiny_kwargs).save(tmp_path / "pendulum")
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        DCPU.load(tmp_path / "pendulum", env=make_vec_env("MountainCarContinuous-v0"))


def test_predict_with_a_wrong_observation_shape_raises(tiny_kwargs):
    model = DCPU("MlpPolicy", ENV_ID, **tiny_kwargs)
    with pytest.raises(ValueError, match="Unexpected observation shape"):
        model.predict(np.zeros(5, dtype=np.float32))


def test_resume_falls_back_to_the_newest_complete_checkpoint(tiny_kwargs, tmp_path):
    """A kill between the zip and its replay buffer, as CheckpointCallback writes them, and its temporary file."""
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)
    model.learn(100)
    model.save(tmp_path / "rl_model_100_steps")
    model.save_replay_buffer(tmp_path / "rl_model_replay_buffer_100_steps")
    model.learn(100, reset_num_timesteps=False)
    model.save(tmp_path / "rl_model_200_steps")
    dead_pid = 2**31 - 1  # above any pid_max: no such process
    stale = tmp_path / f".rl_model_replay_buffer_200_steps.tmp{dead_pid}.pkl"
    stale.write_bytes(b"half a buffer")
    writing = tmp_path / f".rl_model_300_steps.tmp{os.getpid()}.zip"  # a live process's save in progress
    writing.write_bytes(b"")
    with pytest.warns(UserWarning, match="rl_model_200_steps.zip has no replay buffer"):
        resumed = resume(tmp_path, env=ENV_ID)
    assert resumed.num_timesteps == 100 and resumed.replay_buffer.pos == 100
    assert not stale.exists() and writing.exists()


def test_the_next_save_removes_stale_temporaries(tmp_path):
    stale = tmp_path / ".model.tmp2147483647.zip"
    stale.write_bytes(b"half a model")
    DCPU("MlpPolicy", ENV_ID, learning_starts=10).save(tmp_path / "other")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.zip"]


def run_documented_snippet(page: str, marker: str, edits: dict[str, str], tiny_kwargs, tmp_path, monkeypatch) -> dict:
    """Run the Python block of ``page`` that contains ``marker``, with ``edits`` (budgets, tiny networks) its only changes."""
    text = (pathlib.Path(__file__).parents[1] / page).read_text()
    snippet = next(block for block in text.split("```python")[1:] if marker in block).split("```")[0]
    for old, new in edits.items():
        assert old in snippet, f"the snippet of {page} changed: {old!r} not found"
        snippet = snippet.replace(old, new)
    monkeypatch.chdir(tmp_path)
    namespace = {"TINY": tiny_kwargs}
    exec(textwrap.dedent(snippet), namespace)
    return namespace


def test_the_resume_snippet_runs_as_written(tiny_kwargs, tmp_path, monkeypatch):
    edits = {"seed=0)": "seed=0, **TINY)", "20_000": "300", "CheckpointCallback(1_000,": "CheckpointCallback(100,"}
    namespace = run_documented_snippet("docs/reliability.md", "resume(", edits, tiny_kwargs, tmp_path, monkeypatch)
    assert namespace["model"].num_timesteps == 300


def test_the_readme_quick_start_runs_as_written(tiny_kwargs, tmp_path, monkeypatch):
    tiny = {key: value for key, value in tiny_kwargs.items() if key != "policy_kwargs"}
    edits = {"seed=0,": "seed=0, **TINY,", "learn(2_000,": "learn(100,", "learn(1_000,": "learn(50,"}
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # as written, it runs without a warning from SB3
        namespace = run_documented_snippet("README.md", "DCPU.load(", edits, tiny, tmp_path, monkeypatch)
    assert namespace["model"].num_timesteps == 150


def test_a_policy_that_never_updates_is_caught_whatever_the_model_fit_does(tiny_kwargs):
    # Every policy batch has a NaN reward, while the model fits (every iteration) succeed.
    model = DCPU("MlpPolicy", ENV_ID, seed=0, max_divergences=3, **{**tiny_kwargs, "model_train_freq": 25})
    for learner in (model.local_learner, model.conservative_learner):

        def poisoned_sampler(sample_real, batch_size, original=learner.batch_sampler):
            sample = original(sample_real, batch_size)

            def poisoned(n):
                return [stack._replace(rewards=stack.rewards * np.nan) for stack in sample(n)]

            return poisoned

        learner.batch_sampler = poisoned_sampler
    with pytest.raises(RuntimeError, match="3 times in a row in the local policy update"):
        model.learn(500)
    assert model.num_timesteps < 200
    assert _all_finite(model)


@pytest.mark.parametrize("inner_optimizer, frozen_net", [("sac", "critic"), ("sac", "critic_q"), ("bptt", "value")])
def test_ctrl_c_while_a_network_is_frozen_restores_it(tiny_kwargs, tiny_inner_kwargs, inner_optimizer, frozen_net):
    back_end = dict(inner_optimizer=inner_optimizer, inner_kwargs=tiny_inner_kwargs[inner_optimizer])
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **back_end, **tiny_kwargs)
    net = getattr(model.policy, frozen_net)
    forward = net.forward

    def interrupted_while_frozen(*args, **kwargs):
        if not any(p.requires_grad for p in net.parameters()):
            raise KeyboardInterrupt
        return forward(*args, **kwargs)

    net.forward = interrupted_while_frozen
    with pytest.raises(KeyboardInterrupt):
        model.learn(100)
    assert all(p.requires_grad for p in net.parameters())
    del net.forward
    model.learn(100, reset_num_timesteps=False)


def test_set_parameters_with_a_mismatched_file_changes_nothing(tiny_kwargs, tmp_path):
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)
    other_model = {**tiny_kwargs["model_kwargs"], "hidden_sizes": (16,)}
    other = DCPU("MlpPolicy", ENV_ID, seed=1, **{**tiny_kwargs, "model_kwargs": other_model})
    other.save(tmp_path / "other")  # its policy fits this model, its dynamics model does not
    before = {
        name: {k: v.clone() for k, v in state.items() if isinstance(v, th.Tensor)}
        for name, state in model.get_parameters().items()
    }
    with pytest.raises(RuntimeError, match="DynamicsEnsemble"):
        model.set_parameters(str(tmp_path / "other.zip"))
    after = model.get_parameters()
    for name, state in before.items():
        for key, value in state.items():
            th.testing.assert_close(after[name][key], value, msg=f"{name}/{key}")


def test_parameters_are_float_state_and_the_integer_state_round_trips(tiny_kwargs, tmp_path):
    """SB3's test_save_load randomizes every tensor of get_parameters() but the optimizers'."""
    tiny_kwargs["model_kwargs"].update(ensemble_size=5, num_elites=2)
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)
    model.learn(100)
    for name, state in model.get_parameters().items():
        if "optim" not in name:
            assert all(value.is_floating_point() for value in state.values()), name
    model.save(tmp_path / "m")
    loaded = DCPU.load(tmp_path / "m")
    assert th.equal(loaded.dynamics.elite_indices, model.dynamics.elite_indices)
    assert loaded.dynamics.elite_indices.dtype == th.int64 and bool(loaded.dynamics.fitted)


def test_a_zip_of_version_0_1_0_loads(tiny_kwargs, tmp_path):
    """Zips of sb3-dcpu 0.1.0 kept elite_indices and fitted in dynamics.pth, and the model's
    optimizer as dynamics.optimizer.pth (it was the ensemble's)."""
    tiny_kwargs["model_kwargs"].update(ensemble_size=5, num_elites=2)
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)
    model.learn(100)
    model.save(tmp_path / "new")
    with zipfile.ZipFile(tmp_path / "new.zip") as new, zipfile.ZipFile(tmp_path / "old.zip", "w") as old:
        assert "dynamics.optimizer.pth" not in new.namelist()
        for item in new.infolist():
            content = new.read(item.filename)
            if item.filename in ("dynamics.pth", "pytorch_variables.pth"):
                state = th.load(io.BytesIO(content), weights_only=True)
                if item.filename == "dynamics.pth":
                    state.update(elite_indices=model.dynamics.elite_indices, fitted=model.dynamics.fitted)
                else:
                    del state["dynamics.elite_indices"], state["dynamics.fitted"]
                buffer = io.BytesIO()
                th.save(state, buffer)
                content = buffer.getvalue()
            if item.filename == "model_trainer.optimizer.pth":
                item.filename = "dynamics.optimizer.pth"
            old.writestr(item, content)
    saved = model.model_trainer.optimizer.state_dict()["state"]
    fresh = DCPU("MlpPolicy", ENV_ID, seed=1, **tiny_kwargs)
    fresh.set_parameters(str(tmp_path / "old.zip"))  # a path: read and converted alike
    for loaded in (DCPU.load(tmp_path / "old.zip"), fresh):
        assert th.equal(loaded.dynamics.elite_indices, model.dynamics.elite_indices) and bool(loaded.dynamics.fitted)
        state = loaded.model_trainer.optimizer.state_dict()["state"]
        assert saved and state.keys() == saved.keys()
        for key in saved:
            th.testing.assert_close(state[key]["exp_avg"], saved[key]["exp_avg"])


def test_load_replay_buffer_after_it_was_dropped(tiny_kwargs, tmp_path):
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)
    model.learn(60)
    model.save_replay_buffer(tmp_path / "buffer")
    stored = model.replay_buffer.pos
    model.replay_buffer = None  # SB3 supports freeing it
    model.load_replay_buffer(tmp_path / "buffer.pkl")
    assert model.replay_buffer.pos == stored > 0


def test_target_critics_copy_batch_norm_statistics(tiny_kwargs):
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class BatchNormExtractor(BaseFeaturesExtractor):
        def __init__(self, observation_space):
            super().__init__(observation_space, features_dim=observation_space.shape[0])
            self.batch_norm = th.nn.BatchNorm1d(self.features_dim)

        def forward(self, obs):
            return self.batch_norm(obs)

    policy_kwargs = dict(net_arch=[32], features_extractor_class=BatchNormExtractor)
    model = DCPU("MlpPolicy", ENV_ID, seed=0, tau=0.0, **{**tiny_kwargs, "policy_kwargs": policy_kwargs})
    model.learn(100)
    policy = model.policy
    for critic, target in ((policy.critic, policy.critic_target), (policy.critic_q, policy.critic_q_target)):
        running_mean = critic.features_extractor.batch_norm.running_mean
        assert not th.equal(running_mean, th.zeros_like(running_mean))
        th.testing.assert_close(target.features_extractor.batch_norm.running_mean, running_mean)


class _Scaled(gym.ObservationWrapper):
    def __init__(self, env, scale):
        super().__init__(env)
        self.scale = scale

    def observation(self, obs):
        return obs * self.scale


@pytest.mark.parametrize("scale, warned", [(1.0, False), (100.0, True)])
def test_observations_far_outside_the_box_warn_once(scale, warned):
    env = VecCheckFinite(make_vec_env(ENV_ID, n_envs=2, seed=0, wrapper_class=_Scaled, wrapper_kwargs=dict(scale=scale)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env.reset()
        for _ in range(5):
            env.step(np.zeros((2, 1), dtype=np.float32))
    messages = [str(w.message) for w in caught if "far outside its observation space" in str(w.message)]
    assert len(messages) == (1 if warned else 0)
    if warned:
        assert "at reset, env index 0" in messages[0] and "the bounds are [-1, 1]" in messages[0]


class _PoisonedAtStep2(gym.Env):
    """Finite everywhere, but for ``what`` at the second step."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def __init__(self, what: str | None) -> None:
        self.what, self.steps = what, 0

    def reset(self, seed=None, options=None):
        return np.zeros(3, dtype=np.float32), {}

    def step(self, action):
        self.steps += 1
        poisoned = self.steps == 2
        obs = np.full(3, np.nan if poisoned and self.what in ("observation", "terminal observation") else 0.0, np.float32)
        reward = np.nan if poisoned and self.what == "reward" else 0.0
        return obs, reward, poisoned and self.what == "terminal observation", False, {}


@pytest.mark.parametrize("what", ["observation", "reward", "terminal observation", "action"])
def test_the_finite_check_names_the_value_the_step_and_the_env(what):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan

    env = VecCheckFinite(DummyVecEnv([lambda: _PoisonedAtStep2(None), lambda: _PoisonedAtStep2(what)]))
    assert isinstance(env, VecCheckNan)
    env.reset()
    env.step(np.zeros((2, 1), dtype=np.float32))
    actions = np.array([[0.0], [np.nan if what == "action" else 0.0]], dtype=np.float32)
    source = "was given a non-finite action" if what == "action" else f"returned a non-finite {what}"
    with pytest.raises(ValueError, match=f"{source} at step 2 .*, env index 1: .* stay clean: "):
        env.step(actions)


def test_ctrl_c_inside_the_line_search_leaves_the_updated_policy_whole(tiny_kwargs):
    model = DCPU("MlpPolicy", ENV_ID, seed=0, **tiny_kwargs)
    learner = model.conservative_learner
    learner.actor.load_state_dict(learner.reference.state_dict())
    with th.no_grad():
        for param in learner.actor.parameters():
            param.add_(0.5)
    updated = [param.detach().clone() for param in learner.actor.parameters()]
    calls = []

    def interrupted(obs, noise):
        calls.append(1)
        if len(calls) == 2:  # inside the search, with the actor somewhere on the line
            raise KeyboardInterrupt
        return th.tensor(0.0)

    learner.surrogate = interrupted
    with pytest.raises(KeyboardInterrupt):
        learner.enforce_trust_region(th.randn(64, 3), bisections=10)
    for param, before in zip(learner.actor.parameters(), updated, strict=True):
        th.testing.assert_close(param, before)
    assert learner.actor.training  # evaluation mode was left too
