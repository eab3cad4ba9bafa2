# benchmarks/results/rollouts_inverted_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/rollouts_inverted_pendulum.yml
# Issue 17's rollout length on InvertedPendulum-v5: DCPU (its zoo entry, one elite member per
# imagined trajectory) with 1-, 3-, 5- and 10-step model rollouts, the same rollouts and
# updates per iteration; systems_inverted_pendulum's protocol.
experiment: rollouts_inverted_pendulum
env: InvertedPendulum-v5
algos:
  - "dcpu:rollout_length=1"
  - "dcpu:rollout_length=3"
  - "dcpu:rollout_length=5"
  - "dcpu:rollout_length=10"
steps: 4000
seeds: [0, 1, 2, 3, 4]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
