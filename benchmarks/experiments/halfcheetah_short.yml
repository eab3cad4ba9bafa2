# benchmarks/results/halfcheetah_short.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/halfcheetah_short.yml
experiment: halfcheetah_short
env: HalfCheetah-v5
algos:
  - "sac:steps=50000"
  - "dcpu:steps=10000"
seeds: [0, 1, 2]
eval_freq: 2000
eval_episodes: 5
threads: 1
