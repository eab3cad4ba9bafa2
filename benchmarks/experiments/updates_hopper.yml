# benchmarks/results/updates_hopper.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/updates_hopper.yml --workers 2 --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings, --append for later seeds)
# Issue 18's update count by return per training second on Hopper-v5, as the HalfCheetah-v5
# table does it (benchmarks page, last section): the zoo entry's 25 policy updates per procedure
# every 25 env steps (2 per env step) against the package default's 100 (8 per env step), the
# rest the entry's. Both in one file, each seed's pair run at the same time on the two cores of
# one machine (one core and thread a run): this project's VMs, all named "AMD EPYC", differ in
# generation (an AVX2 one, an AVX-512 one: `cpu_generation` in the file), and the same run took
# 517 s to 10,000 steps on the first and 223 s on the second.
# Evaluation every 5,000 steps over 10 episodes; each run's budget takes it past 2,000
# training seconds. About 1.5 core-hours a seed (both runs) on the AVX-512 VM.
experiment: updates_hopper
env: Hopper-v5
algos:
  - "dcpu:steps=70000"
  - "dcpu:gradient_steps=100,steps=50000"
steps: 70000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
