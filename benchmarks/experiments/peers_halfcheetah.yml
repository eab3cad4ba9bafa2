# benchmarks/results/peers_halfcheetah.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/peers_halfcheetah.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings)
# Issue 19's peers on HalfCheetah-v5: SB3's SAC and sb3-contrib's TQC and CrossQ (rl-zoo3's
# hyperparameters where it has them, SB3's defaults otherwise), 100,000 steps, evaluation
# every 5,000 steps over 10 episodes. Their code is SB3's: DCPU's runs at its final commit go
# in a file of their own, with this one's protocol.
experiment: peers_halfcheetah
env: HalfCheetah-v5
algos:
  - sac
  - tqc
  - crossq
steps: 100000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
