# benchmarks/results/systems_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/systems_pendulum.yml
experiment: systems_pendulum
env: Pendulum-v1
algos:
  - dcpu
  - greedy
  - psrl
  - ofu
  - local-only
  - conservative-only
  - eta2-none
  - eta2-adaptive
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
