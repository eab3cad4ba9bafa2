# benchmarks/results/fit_budget_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/fit_budget_pendulum.yml --workers 2
# Budgets of 100 and 200 minibatch steps per model fit (the authors' 20 epochs are about 160 at
# 2,000 transitions) against fits to early stopping; SB3's SAC beside them for the wall-clock
# to -200, as in `systems_pendulum`.
experiment: fit_budget_pendulum
env: Pendulum-v1
algos:
  - "sac:steps=5000"
  - dcpu
  - "dcpu:model_kwargs={'fit_steps':100}"
  - "dcpu:model_kwargs={'fit_steps':200}"
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
