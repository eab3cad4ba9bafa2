# benchmarks/results/rollouts_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/rollouts_pendulum.yml
# Issue 17's rollout length: DCPU (its zoo entry, one elite member per imagined trajectory) with
# 1-, 3-, 5- and 10-step model rollouts, the same rollouts and updates per iteration.
experiment: rollouts_pendulum
env: Pendulum-v1
algos:
  - "dcpu:rollout_length=1"
  - "dcpu:rollout_length=3"
  - "dcpu:rollout_length=5"
  - "dcpu:rollout_length=10"
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
