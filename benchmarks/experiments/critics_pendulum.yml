# benchmarks/results/critics_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/critics_pendulum.yml
# Each procedure's critic and entropy coefficient started from the previous procedure's
# (hand_on_critics=True, as the actors are) against each procedure keeping its own; same
# updates, rollouts, seeds and protocol as systems_pendulum.
experiment: critics_pendulum
env: Pendulum-v1
algos:
  - "dcpu"
  - "dcpu:hand_on_critics=False"
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
