# benchmarks/results/dcpu_halfcheetah.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/dcpu_halfcheetah.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings)
# DCPU on HalfCheetah-v5 at the zoo entry's full counts until e3ca052 (100 updates per procedure
# every 25 env steps, 1,000 minibatch steps per model fit), spelled out here so that a rerun
# measures those settings; the entry since is lean_halfcheetah's. peers_halfcheetah's protocol:
# 100,000 steps, evaluation every 5,000 steps over 10 episodes, one core and thread per run.
# A run costs 4-5 core-hours, longer than a session: one seed per invocation (--seeds N
# --append), resumed from its checkpoint in the next sitting.
experiment: dcpu_halfcheetah
env: HalfCheetah-v5
algos:
  - "dcpu:gradient_steps=100,model_kwargs={'fit_steps':1000}"
steps: 100000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
