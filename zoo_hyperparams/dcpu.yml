# rl-baselines3-zoo hyperparameters for DCPU (format of rl_zoo3's hyperparams/*.yml).
# Keys other than the zoo's own (n_timesteps, policy, normalize, env_wrapper, ...) are passed
# to DCPU's constructor as they are.

# Pendulum-v1: the package defaults (paper: eta1 = eta2 = 0.1, five layers of 200 Swish
# units, ensemble of 5; lr 1e-3 as the paper's Table 1), checked by tests/test_learning.py
# (seed 0 passes -400 within 5,000 steps).
Pendulum-v1:
  n_timesteps: 5000
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  eta1: 0.1
  eta2: 0.1
  ensemble_size: 5
