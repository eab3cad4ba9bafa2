# benchmarks/results/critics_inverted_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/critics_inverted_pendulum.yml --workers 2
# Each procedure's critic and entropy coefficient started from the previous procedure's
# (hand_on_critics=True) against each procedure keeping its own; same protocol as systems_inverted_pendulum.
experiment: critics_inverted_pendulum
env: InvertedPendulum-v5
algos:
  - "dcpu"
  - "dcpu:hand_on_critics=False"
steps: 4000
seeds: [0, 1, 2, 3, 4]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
