# benchmarks/results/updates_walker2d.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/planned/updates_walker2d.yml --workers 2 --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings, --append for later seeds)
# Issue 19's Walker2d-v5 shortfall (dcpu_walker2d: 381 [375 - 541] at 100,000 steps, flat from
# 30,000 on, where MBPO's published runs take 20 policy updates per env step): is it the update
# count? The zoo entry's 25 policy updates per procedure every 25 env steps (2 per env step)
# against the package default's 100 (8 per env step), the rest the entry's, as updates_hopper
# asks it on Hopper-v5. Each seed's pair at the same time on the two cores of one machine (one
# core and thread a run), evaluation every 5,000 steps over 10 episodes. About 2 core-hours a
# seed (both runs) on the AVX-512 VM: over two sittings.
experiment: updates_walker2d
env: Walker2d-v5
algos:
  - dcpu
  - "dcpu:gradient_steps=100"
steps: 50000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
