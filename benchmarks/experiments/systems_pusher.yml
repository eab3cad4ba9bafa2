# benchmarks/results/systems_pusher.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/systems_pusher.yml --checkpoint-dir CKPT --checkpoint-freq 1000 (then --resume in later sittings)
# Issue 17's systems table on Pusher-v5 at HUCRL's budget: horizon 150, 15,000 steps, 3 seeds,
# every system at the zoo entry's updates and rollouts per iteration. About 30 minutes a run on
# one core of the 2-core Xeon (24 runs, 12 core-hours), so it is grown one system and seed at a
# time with --algos, --seeds and --append.
experiment: systems_pusher
env: Pusher-v5
max_episode_steps: 150
algos:
  - dcpu
  - greedy
  - psrl
  - ofu
  - local-only
  - conservative-only
  - eta2-none
  - eta2-adaptive
steps: 15000
seeds: [0, 1, 2]
eval_freq: 1000
eval_episodes: 5
threshold: -60
threads: 1
