"""Fixed-seed learning runs: DCPU must actually learn, not only run."""

import gymnasium as gym
import pytest
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_dcpu import DCPU

# A uniformly random policy scores about -1,200 on Pendulum-v1.
RANDOM_PENDULUM_RETURN = -1200


@pytest.mark.slow
def test_dcpu_learns_pendulum_within_5000_steps():
    # 2,000 steps (the issue allows 5,000): SB3's SAC with the zoo's settings needs about
    # 6,000 to pass -200 on this machine; the default DCPU passes -400 well before 2,000.
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0)
    model.learn(2000)
    eval_env = gym.make("Pendulum-v1")
    eval_env.reset(seed=1000)
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    assert mean_return > -400, f"DCPU's return {mean_return:.0f} after 2000 steps is not above -400"
    assert mean_return > RANDOM_PENDULUM_RETURN + 800
