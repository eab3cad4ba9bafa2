# benchmarks/results/rewards_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/rewards_pendulum.yml
# The learned reward (the members' reward head, the default) against Pendulum-v1's known one
# (reward_fn='auto', exact: tests/test_reward.py), at the zoo entry, with systems_pendulum's protocol.
experiment: rewards_pendulum
env: Pendulum-v1
algos:
  - dcpu
  - "dcpu:reward_fn='auto'"
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
