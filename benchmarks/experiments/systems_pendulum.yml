# benchmarks/results/systems_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/systems_pendulum.yml
experiment: systems_pendulum
env: Pendulum-v1
# SB3's SAC (rl-zoo3's entry) beside them for the wall-clock to -200: a peer, not one of the
# systems, so not at their compute; 5,000 steps, as it needs more than 2,000 to get there.
algos:
  - "sac:steps=5000"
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
