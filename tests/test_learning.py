"""Fixed-seed learning runs: DCPU and its exploration modes must actually learn, not only run."""

import gymnasium as gym
import pytest
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_dcpu import DCPU

# A uniformly random policy scores about -1,200 on Pendulum-v1.
RANDOM_PENDULUM_RETURN = -1200


def _train_and_evaluate(steps: int, **kwargs) -> float:
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, **kwargs)
    model.learn(steps)
    eval_env = gym.make("Pendulum-v1")
    eval_env.reset(seed=1000)
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    return float(mean_return)


@pytest.mark.slow
def test_dcpu_learns_pendulum_within_5000_steps():
    # 2,000 steps (the issue allows 5,000): SB3's SAC with the zoo's settings needs about
    # 6,000 to pass -200 on this machine; the default DCPU passes -400 well before 2,000.
    mean_return = _train_and_evaluate(2000)
    assert mean_return > -400, f"DCPU's return {mean_return:.0f} after 2000 steps is not above -400"


@pytest.mark.slow
@pytest.mark.parametrize("exploration", ["greedy", "psrl", "ofu"])
def test_other_exploration_modes_learn_pendulum(exploration):
    mean_return = _train_and_evaluate(2000, exploration=exploration)
    assert mean_return > RANDOM_PENDULUM_RETURN + 600, f"{exploration}: return {mean_return:.0f} after 2000 steps"
