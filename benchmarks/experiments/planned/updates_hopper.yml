# benchmarks/results/updates_hopper.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/planned/updates_hopper.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings)
# Issue 18's update count by return per training second on Hopper-v5, as the HalfCheetah-v5
# table does it (benchmarks page, last section): the full count, 100 policy updates per procedure
# every 25 env steps (8 per env step), against the zoo entry's 25 (dcpu_hopper, same protocol:
# evaluation every 5,000 steps over 10 episodes, one core and thread per run). Only the updates
# differ; 40,000 steps take each run past dcpu_hopper's runs at 3,500 training seconds.
# About 1.2 core-hours a run on the AMD VM: --seeds N per core.
experiment: updates_hopper
env: Hopper-v5
algos:
  - "dcpu:gradient_steps=100"
steps: 40000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
