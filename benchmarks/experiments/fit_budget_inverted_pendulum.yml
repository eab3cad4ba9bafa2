# benchmarks/results/fit_budget_inverted_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/fit_budget_inverted_pendulum.yml
# A budget of 300 minibatch steps per model fit (about the authors' 20 epochs at 4,000 transitions) against fits to early stopping.
experiment: fit_budget_inverted_pendulum
env: InvertedPendulum-v5
algos:
  - "dcpu"
  - "dcpu:model_kwargs={'fit_steps':300}"
steps: 4000
seeds: [0, 1, 2]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
