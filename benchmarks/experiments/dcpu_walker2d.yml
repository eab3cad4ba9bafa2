# benchmarks/results/dcpu_walker2d.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/dcpu_walker2d.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings)
# Issue 19's headline run of DCPU on Walker2d-v5 (its zoo entry), with peers_walker2d's protocol:
# 100,000 steps, evaluation every 5,000 steps over 10 episodes, one core and thread per run.
# A run costs about 1.3-1.5 core-hours on the AMD VM (seeds 0, 1: 4,554, 5,249 training seconds): one seed per
# invocation (--seeds N --append), resumed from its checkpoint in the next sitting.
experiment: dcpu_walker2d
env: Walker2d-v5
algos:
  - dcpu
steps: 100000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
