# benchmarks/results/utd_halfcheetah.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/utd_halfcheetah.yml
experiment: utd_halfcheetah
env: HalfCheetah-v5
algos:
  - dcpu
  - "dcpu:gradient_steps=25"
steps: 10000
seeds: [0, 1, 2]
eval_freq: 1000
eval_episodes: 5
threads: 1
