# benchmarks/results/utd_hopper.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/utd_hopper.yml
# Issue 18's update count by return per wall-clock second, on Hopper-v5 as utd_halfcheetah on
# HalfCheetah-v5: the zoo entry (100 updates per procedure every 25 steps, 8 per env step) against
# a quarter of them (2 per env step, the authors' count), 10,000 steps (5,000 random), 3 seeds.
experiment: utd_hopper
env: Hopper-v5
algos:
  - dcpu
  - "dcpu:gradient_steps=25"
steps: 10000
seeds: [0, 1, 2]
eval_freq: 1000
eval_episodes: 5
threads: 1
