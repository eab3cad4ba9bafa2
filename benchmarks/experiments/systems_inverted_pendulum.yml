# benchmarks/results/systems_inverted_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/systems_inverted_pendulum.yml
experiment: systems_inverted_pendulum
env: InvertedPendulum-v5
algos:
  - dcpu
  - greedy
  - psrl
  - ofu
  - local-only
  - conservative-only
  - eta2-none
  - eta2-adaptive
steps: 4000
seeds: [0, 1, 2, 3, 4]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
