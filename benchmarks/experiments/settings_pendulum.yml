# benchmarks/results/settings_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/settings_pendulum.yml
experiment: settings_pendulum
env: Pendulum-v1
algos:
  - "dcpu:rollout_length=5"
  - "dcpu:reward_fn='auto'"
steps: 2000
seeds: [0, 1, 2]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
