# benchmarks/results/pusher.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/pusher.yml
experiment: pusher
env: Pusher-v5
max_episode_steps: 150
algos:
  - "sac:steps=120000"
  - "dcpu:steps=30000"
seeds: [0, 1, 2]
eval_freq: 1000
eval_episodes: 5
threads: 1
