# benchmarks/results/peers_hopper_tqc_crossq.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/peers_hopper_tqc_crossq.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings, --append for later seeds)
# Issue 19's other peers on Hopper-v5, with peers_hopper's protocol (100,000 steps, evaluation
# every 5,000 steps over 10 episodes, one core and thread a run): sb3-contrib's TQC and CrossQ,
# rl-zoo3's hyperparameters where it has them, SB3's defaults otherwise. A file of its own
# because peers_hopper's SAC runs are of an older code version. A TQC run took about 2,500
# training seconds on the AVX-512 AMD VM (beside another run); a CrossQ run should take 2-4
# core-hours (its HalfCheetah-v5 speed): one seed a sitting, appended from a checkout whose code
# version is the TQC runs' (the JSON's `code_version`; `--append` refuses another).
experiment: peers_hopper_tqc_crossq
env: Hopper-v5
algos:
  - tqc
  - crossq
steps: 100000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
