# benchmarks/results/peers_hopper.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/peers_hopper.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings)
# Issue 19's peers on Hopper-v5, with peers_halfcheetah's protocol: SB3's SAC first (rl-zoo3's
# hyperparameters where it has them, SB3's defaults otherwise), 100,000 steps, evaluation
# every 5,000 steps over 10 episodes; TQC and CrossQ in planned/peers_hopper_tqc_crossq.yml.
experiment: peers_hopper
env: Hopper-v5
algos:
  - sac
steps: 100000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
