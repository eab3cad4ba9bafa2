# benchmarks/results/sac_halfcheetah_500k.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/sac_halfcheetah_500k.yml --workers 2 --checkpoint-dir CKPT --checkpoint-freq 10000 (then --resume in later sittings, --append for later seeds)
# Issue 19's long budget: SB3's SAC on HalfCheetah-v5 to 500,000 steps, five times DCPU's
# 100,000 (the paper's claim that DCPU at 100,000 steps matches SAC at 500,000), with
# peers_halfcheetah's protocol and SAC's hyperparameters there: evaluation every 5,000 steps over
# 10 episodes, one core and thread per run. About 1.6 core-hours a run on the AVX-512 VM.
experiment: sac_halfcheetah_500k
env: HalfCheetah-v5
algos:
  - sac
steps: 500000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
