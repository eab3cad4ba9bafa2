"""The model env: the ensemble stepped with the mean model, a member, a member per row or per
trajectory, every member's particles, optimistically; the known reward and termination."""

import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.sac.policies import Actor

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.model_env import ModelEnv
from sb3_dcpu.dynamics.trainer import ModelTrainer
from sb3_dcpu.rollouts import ModelBuffer, branched_rollouts, imagined_trajectories


def _distinct_members(obs_dim: int = 3, num_elites: int | None = None, **kwargs) -> DynamicsEnsemble:
    """An unfitted ensemble of 4 members whose (random) predictions differ from each other."""
    th.manual_seed(0)
    model = DynamicsEnsemble(obs_dim, 1, ensemble_size=4, num_elites=num_elites, hidden_sizes=(16,), **kwargs)
    model.fitted.fill_(True)
    return model


def _member_predictions(model: DynamicsEnsemble, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """``[E, n, obs_dim]``: every member's next states."""
    return th.stack([ModelEnv(model, "member", e).step(obs, actions).next_obs for e in range(model.ensemble_size)])


@th.no_grad()
def test_mean_member_and_per_row_steps():
    model = _distinct_members(num_elites=2)
    model.elite_indices.copy_(th.tensor([1, 3]))
    obs, actions = th.randn(64, 3), th.randn(64, 1)
    members = _member_predictions(model, obs, actions)
    # One member: its own prediction, s + Δs of its mean.
    mean, _ = model(model.normalize_inputs(obs, actions))
    th.testing.assert_close(members[2], obs + (mean[2] * model.target_std + model.target_mean)[:, :3])
    # The mean model: the mean of the elites' predictions (the others do not count).
    th.testing.assert_close(ModelEnv(model, "mean").step(obs, actions).next_obs, members[[1, 3]].mean(dim=0))
    # Given members per row: row i from member i's prediction.
    chosen = th.arange(64) % 4
    given = ModelEnv(model, "ensemble").step(obs, actions, chosen).next_obs
    th.testing.assert_close(given, members[chosen, th.arange(64)])
    # Drawn members per row: each row from one elite, both elites drawn.
    drawn = ModelEnv(model, "ensemble").step(obs, actions).next_obs
    distance = (members - drawn).abs().amax(dim=-1)  # [E, rows]
    assert bool((distance.min(dim=0).values < 1e-5).all())
    assert set(distance.argmin(dim=0).tolist()) == {1, 3}


def _actor() -> Actor:
    observation_space, action_space = spaces.Box(-1, 1, (3,)), spaces.Box(-1, 1, (1,))
    extractor = FlattenExtractor(observation_space)
    return Actor(observation_space, action_space, [8], extractor, features_dim=3)


def _rollout_members(model: DynamicsEnsemble, model_env: ModelEnv, rollout: str, n: int, length: int) -> th.Tensor:
    """``[steps, trajectories]``: the member whose prediction each step of each rollout is."""
    start = th.randn(n, 3)
    if rollout == "branched":
        buffer = ModelBuffer(n * length, 3, 1, th.device("cpu"))
        rollouts = branched_rollouts(model_env, lambda obs: th.rand(obs.shape[0], 1) * 2 - 1, start, length, buffer)
        assert rollouts.states.shape == (n * length, 3)
        obs, actions, next_obs = (x[: buffer.size] for x in (buffer.observations, buffer.actions, buffer.next_observations))
    else:
        trajectories = imagined_trajectories(model_env, _actor(), start, length)
        obs, actions = trajectories.observations, th.tanh(trajectories.gaussian_actions)
        next_obs = th.cat([obs[1:], trajectories.last_observations.unsqueeze(0)])
        obs, actions, next_obs = (x.reshape(n * length, -1) for x in (obs, actions, next_obs))
    distance = (_member_predictions(model, obs, actions) - next_obs).abs().amax(dim=-1)  # [E, rows]
    assert bool((distance.min(dim=0).values < 1e-5).all()), "every transition is one member's prediction"
    return distance.argmin(dim=0).reshape(length, n)


@th.no_grad()
@pytest.mark.parametrize("rollout", ["branched", "imagined"])
@pytest.mark.parametrize("mode", ["ensemble", "mixture"])
def test_ensemble_rollouts_keep_one_member_per_trajectory_and_mixture_ones_draw_one_per_step(rollout, mode):
    model = _distinct_members()
    members = _rollout_members(model, ModelEnv(model, mode), rollout, 64, 4)
    per_trajectory = mode == "ensemble"
    assert bool((members == members[0]).all()) == per_trajectory
    if not per_trajectory:  # MBPO's sampler: most trajectories change member along the way
        assert float((members != members[0]).any(dim=0).float().mean()) > 0.5
    assert len(th.unique(members[0])) > 1  # not one model for every trajectory


@th.no_grad()
def test_branched_rollouts_label_each_state_with_its_rollout():
    """Each visited state carries the index of the start state its rollout branched from, terminated ones included."""
    model = _distinct_members()
    model_env = ModelEnv(model, "mean", termination_fn=lambda obs, action, next_obs: next_obs[:, 0] > 0.5)
    n, length = 32, 4
    start = th.randn(n, 3, generator=th.Generator().manual_seed(0))
    rollouts = branched_rollouts(model_env, lambda obs: th.zeros(obs.shape[0], 1), start, length)
    assert rollouts.rollout_ids.shape == (rollouts.states.shape[0],)
    assert n < rollouts.states.shape[0] < n * length  # some rollouts ended early, after their first state
    # Replay each rollout on its own: the states labelled i are those of the rollout from start i, in order.
    for i in range(n):
        obs, expected = start[i : i + 1], []
        for _ in range(length):
            expected.append(obs)
            transition = model_env.step(obs, th.zeros(1, 1))
            if bool(transition.dones[0]):
                break
            obs = transition.next_obs
        th.testing.assert_close(rollouts.states[rollouts.rollout_ids == i], th.cat(expected))


@th.no_grad()
@pytest.mark.parametrize("rollout", ["branched", "imagined"])
@pytest.mark.parametrize("mode, member", [("mean", None), ("member", 2)])
def test_rollouts_step_the_mode_of_their_model_env(rollout, mode, member):
    model = _distinct_members()
    model_env = ModelEnv(model, mode, member)
    n, length = 16, 3
    start = th.randn(n, 3)
    if rollout == "branched":
        buffer = ModelBuffer(n * length, 3, 1, th.device("cpu"))
        branched_rollouts(model_env, lambda obs: th.rand(obs.shape[0], 1) * 2 - 1, start, length, buffer)
        obs, actions, next_obs = buffer.observations, buffer.actions, buffer.next_observations
    else:
        trajectories = imagined_trajectories(model_env, _actor(), start, length)
        obs, actions = trajectories.observations[-1], th.tanh(trajectories.gaussian_actions[-1])
        next_obs = trajectories.last_observations
    th.testing.assert_close(next_obs, ModelEnv(model, mode, member).step(obs, actions).next_obs)


@th.no_grad()
@pytest.mark.parametrize("calibrated", [False, True])
def test_every_elite_steps_its_own_particles(calibrated):
    model = _distinct_members(num_elites=3)
    model.elite_indices.copy_(th.tensor([0, 2, 3]))
    if calibrated:  # then each deviation from the elites' mean is scaled
        model.calibration_scale.fill_(2.0)
    obs, actions = th.randn(6, 3), th.randn(6, 1)
    model_env = ModelEnv(model, "ensemble")
    particles = model_env.start_particles(obs)
    assert particles.shape == (3, 6, 3)
    particles = particles + th.randn(3, 6, 3)  # each elite at its own states
    step = model_env.step_particles(particles, actions)
    for p, member in enumerate(model.elite_indices.tolist()):
        alone = ModelEnv(model, "member", member).step(particles[p], actions).next_obs
        th.testing.assert_close(step.next_obs[p], alone, atol=1e-5, rtol=1e-4)
    # One particle in the other modes, stepped as by step().
    mean_env = ModelEnv(model, "mean")
    th.testing.assert_close(
        mean_env.step_particles(mean_env.start_particles(obs), actions).next_obs[0], mean_env.step(obs, actions).next_obs
    )


@th.no_grad()
def test_calibration_scales_each_members_deviation_from_the_elites_mean():
    model = _distinct_members()
    obs, actions = th.randn(6, 3), th.randn(6, 1)
    model_env = ModelEnv(model, "ensemble")
    plain = model_env.step_particles(model_env.start_particles(obs), actions).next_obs
    model.calibration_scale.fill_(2.0)
    scaled = model_env.step_particles(model_env.start_particles(obs), actions).next_obs
    center = ModelEnv(model, "mean").step(obs, actions).next_obs
    th.testing.assert_close(scaled - center, 2.0 * (plain - center), atol=1e-5, rtol=1e-4)
    # Alike in the per-row steps.
    th.testing.assert_close(scaled[1], model_env.step(obs, actions, th.ones(6, dtype=th.long)).next_obs, atol=1e-5, rtol=1e-4)


@th.no_grad()
def test_known_reward_and_termination_see_env_actions_and_non_finite_predictions_are_flagged():
    model = _distinct_members(learn_reward=False)
    calls = []

    def reward_fn(obs, action, next_obs):
        calls.append(action)
        return next_obs[:, 0]

    model_env = ModelEnv(
        model,
        "mean",
        reward_fn=reward_fn,
        termination_fn=lambda obs, action, next_obs: next_obs[:, 1] > 0,
        unscale_action=lambda a: 2.0 * a,
    )
    obs, actions = th.randn(8, 3), th.rand(8, 1)
    obs[3] = float("nan")
    step = model_env.step(obs, actions)
    th.testing.assert_close(calls[0], 2.0 * actions)
    finite = th.arange(8) != 3
    assert th.equal(step.finite, finite) and model_env.nonfinite == 1
    assert bool(th.isfinite(step.next_obs).all())
    th.testing.assert_close(step.rewards[finite], step.next_obs[finite, 0])
    assert th.equal(step.dones[finite], step.next_obs[finite, 1] > 0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mode="best"), "mode='best'"),
        (dict(mode="member", member=7), "member=7"),
        (dict(mode="member"), "member=None"),
        (dict(mode="optimistic"), "hallucination_dim=0"),
    ],
)
def test_bad_modes_are_rejected_at_construction(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ModelEnv(_distinct_members(), **kwargs)


def test_a_model_without_reward_needs_a_reward_fn():
    with pytest.raises(ValueError, match="reward_fn"):
        ModelEnv(_distinct_members(learn_reward=False))


def test_members_per_row_must_fit_the_batch():
    with pytest.raises(ValueError, match="one member per row"):
        ModelEnv(_distinct_members(), "ensemble").step(th.randn(5, 3), th.randn(5, 1), th.zeros(4, dtype=th.long))


def test_predicted_states_are_clipped_to_the_real_range():
    th.manual_seed(0)
    model = DynamicsEnsemble(2, 1, ensemble_size=2, hidden_sizes=(16,))
    obs = th.randn(200, 2)
    ModelTrainer(model, max_epochs=1).fit(obs, th.rand(200, 1), obs + 0.1, th.randn(200))
    with th.no_grad():
        step = ModelEnv(model).step(obs * 100, th.rand(200, 1))
    assert (step.next_obs >= model.obs_low).all() and (step.next_obs <= model.obs_high).all()


def _held(buffer: ModelBuffer) -> th.Tensor:
    """The observations a buffer holds, oldest first."""
    return buffer.observations[(buffer.pos - buffer.size + th.arange(buffer.size)) % buffer.capacity, 0]


@pytest.mark.parametrize("added", [5, 12])  # before and after the ring wraps
@pytest.mark.parametrize("capacity", [3, 8, 20])  # fewer than held, as many as before, more
def test_a_resized_model_buffer_keeps_its_newest_transitions(added, capacity):
    buffer = ModelBuffer(8, 1, 1, th.device("cpu"))

    def add(i: int) -> None:
        value = th.full((1, 1), float(i))
        buffer.add(value, value, value, value, th.zeros(1))

    for i in range(added):
        add(i)
    buffer.resize(capacity)
    held = min(added, 8, capacity)
    assert buffer.capacity == capacity
    assert th.equal(_held(buffer), th.arange(added - held, added, dtype=th.float32))
    for i in range(added, added + capacity):  # then it fills and overwrites as a buffer of that capacity
        add(i)
    assert th.equal(_held(buffer), th.arange(added, added + capacity, dtype=th.float32))
