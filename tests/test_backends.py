"""The BPTT and MPC back ends: their math on problems with known answers, and the planner's interface."""

import numpy as np
import pytest
import torch as th

from sb3_dcpu import DCPU
from sb3_dcpu.dynamics.model_env import ModelEnv
from sb3_dcpu.inner.planning import SEARCH_SPACES, ModelPredictiveControl, cem


def test_cem_finds_the_optimum_of_a_quadratic() -> None:
    th.manual_seed(0)
    optimum = th.rand(3, 4, 2) * 1.6 - 0.8  # 3 problems, 4 x 2 coordinates each, inside [-1, 1]
    curvature = th.rand(3, 1, 4, 2) + 0.5

    def objective(candidates: th.Tensor) -> th.Tensor:  # [3, N, 4, 2] -> [3, N]
        return -(curvature * (candidates - optimum.unsqueeze(1)) ** 2).sum(dim=(2, 3))

    found = cem(objective, th.zeros(3, 4, 2), 0.5, iterations=30, population=200, elites=20)
    assert (found - optimum).abs().max() < 0.02


def test_cem_respects_the_bounds() -> None:
    # The unconstrained optimum (2.0) lies outside [-1, 1]: CEM ends on the bound.
    found = cem(lambda c: -((c - 2.0) ** 2).sum(dim=-1), th.zeros(1, 3), 0.5, iterations=20, population=100, elites=10)
    assert th.allclose(found, th.ones(1, 3), atol=1e-2)


@pytest.mark.parametrize("search_space", SEARCH_SPACES)
@pytest.mark.parametrize("mode", ["mean", "ensemble"])
def test_planner_finds_the_best_action_of_a_known_reward(tiny_kwargs, tiny_inner_kwargs, search_space, mode) -> None:
    # The reward -(a - target)^2 is known to the planner, so the best plan is the constant
    # target whatever the model predicts; the policy's own actions start far from it.
    model = DCPU(
        "MlpPolicy", "Pendulum-v1", seed=0, inner_optimizer="mpc", inner_kwargs=tiny_inner_kwargs["mpc"], **tiny_kwargs
    )
    model.learn(100)
    target = -0.6
    planner = ModelPredictiveControl(
        horizon=5, population=64, elites=8, iterations=10, init_std=0.5, gamma=1.0, search_space=search_space
    )
    model_env = ModelEnv(
        model.dynamics,
        mode,
        reward_fn=lambda obs, action, next_obs: -((action / 2.0 - target) ** 2).sum(dim=-1),  # env actions in [-2, 2]
        unscale_action=model._unscale_action,
    )
    th.manual_seed(0)
    obs = th.as_tensor(model.replay_buffer.observations[:8, 0])
    own_error = (planner.policy_sequence(model.actor, obs, model_env) - target).abs().mean()
    plan = planner.plan(model.actor, obs, model_env)
    assert plan.actions.shape == (8, 5, 1)
    assert own_error > 0.3
    assert (plan.actions - target).abs().mean() < 0.05


def test_parameter_space_planner_learns_saves_and_loads(tiny_kwargs, tiny_inner_kwargs, tmp_path) -> None:
    inner_kwargs = {**tiny_inner_kwargs["mpc"], "search_space": "parameters"}
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, inner_optimizer="mpc", inner_kwargs=inner_kwargs, **tiny_kwargs)
    model.learn(150)
    obs = np.zeros((2, 3), dtype=np.float32)
    th.manual_seed(3)
    action, _ = model.predict(obs, use_planner=True)
    model.save(tmp_path / "poplin_p")
    loaded = DCPU.load(tmp_path / "poplin_p")
    assert loaded.planner.search_space == "parameters"
    assert loaded.planner.init_std == model.planner.init_std == 3.0  # the search space's default
    th.manual_seed(3)
    np.testing.assert_allclose(loaded.predict(obs, use_planner=True)[0], action, atol=1e-5)


@pytest.mark.parametrize("mode", ["mean", "ensemble"])
def test_bptt_gradient_matches_finite_differences(tiny_kwargs, tiny_inner_kwargs, mode) -> None:
    model = DCPU(
        "MlpPolicy", "Pendulum-v1", seed=0, inner_optimizer="bptt", inner_kwargs=tiny_inner_kwargs["bptt"], **tiny_kwargs
    )
    model.learn(100)  # a fitted (tiny) model and value network
    learner = model.local_learner
    # (float32 throughout: SB3's actors cast their input to float32.)
    model.dynamics.obs_low.fill_(-np.inf)  # no clipping kink near the rollout's states
    model.dynamics.obs_high.fill_(np.inf)
    model_env = ModelEnv(model.dynamics, mode=mode)
    start = th.as_tensor(model.replay_buffer.observations[:16, 0])
    param = learner.actor.mu.bias

    def objective() -> th.Tensor:
        th.manual_seed(1)  # the same action noise and member draws on every evaluation
        return learner.objective(model_env, start)[0].mean()

    model.dynamics.requires_grad_(False)
    (grad,) = th.autograd.grad(objective(), param)
    eps = 1e-2  # float32: at 1e-3 the rounding of the returns already shows at the 1% level
    with th.no_grad():
        param += eps
        up = objective()
        param -= 2 * eps
        down = objective()
        param += eps
    finite_difference = (up - down) / (2 * eps)  # d/d(eps) of J(bias + eps * ones) = sum of the gradient
    assert grad.abs().sum() > 1e-6  # the return depends on the actor through the model
    th.testing.assert_close(grad.sum(), finite_difference, rtol=1e-2, atol=1e-4)


def test_bptt_return_is_soft_with_the_entropy_coefficient(tiny_kwargs, tiny_inner_kwargs) -> None:
    bptt = dict(inner_optimizer="bptt", inner_kwargs=tiny_inner_kwargs["bptt"])
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, ent_coef=0.5, **bptt, **tiny_kwargs)
    model.learn(100)
    learner = model.local_learner
    assert learner.log_ent_coef is None and "local_learner.ent_coef_optimizer" not in model.get_parameters()
    model_env = ModelEnv(model.dynamics, mode="mean")
    start = th.as_tensor(model.replay_buffer.observations[:16, 0])

    def objective() -> tuple[th.Tensor, ...]:
        th.manual_seed(1)  # the same actions in both evaluations
        with th.no_grad():
            return learner.objective(model_env, start)

    soft, _, _, _, log_probs = objective()
    learner.ent_coef_tensor = th.tensor(0.0)
    plain, *_ = objective()
    # Pendulum never terminates: the bonus is -alpha * sum_t gamma^t log pi(a_t|s_t).
    discounts = model.gamma ** th.arange(learner.horizon, dtype=th.float32)
    bonus = -0.5 * (discounts[:, None] * log_probs).sum(dim=0).mean()
    assert bonus.abs() > 1e-3
    th.testing.assert_close(soft.mean() - plain.mean(), bonus, rtol=1e-4, atol=1e-5)


def test_planner_errors_name_the_fix(tiny_kwargs, tiny_inner_kwargs) -> None:
    sac = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **tiny_kwargs)
    obs = np.zeros(3, dtype=np.float32)
    with pytest.raises(ValueError, match="use_planner=True needs inner_optimizer='mpc'"):
        sac.predict(obs, use_planner=True)
    mpc = DCPU("MlpPolicy", "Pendulum-v1", seed=0, inner_optimizer="mpc", inner_kwargs=tiny_inner_kwargs["mpc"], **tiny_kwargs)
    with pytest.raises(ValueError, match="needs a fitted dynamics model: call learn"):
        mpc.predict(obs, use_planner=True)
    mpc.learn(100)
    action, _ = mpc.predict(obs, use_planner=True)
    assert action.shape == (1,) and mpc.action_space.contains(action)
    # learn acted with the planner from the first model fit (step 75) on: 25 steps, then this call.
    assert mpc.planner_steps == 26 and mpc.timings["planner"] > 0
