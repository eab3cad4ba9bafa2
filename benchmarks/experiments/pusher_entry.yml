# benchmarks/results/pusher_entry.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/pusher_entry.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings)
# Issue 18's return per env step on Pusher-v5 since the speed work: today's zoo entry with the
# protocol of `pusher` (the runs before it: 30,000 steps, the paper's horizon of 150, evaluation
# every 1,000 steps over 5 episodes, one core and thread per run), the same seeds.
# About a core-hour a run on the AMD VM (3,518 - 4,058 training seconds): --seeds N per core (--append).
experiment: pusher_entry
env: Pusher-v5
max_episode_steps: 150
algos:
  - dcpu
steps: 30000
seeds: [0, 1, 2]
eval_freq: 1000
eval_episodes: 5
threads: 1
