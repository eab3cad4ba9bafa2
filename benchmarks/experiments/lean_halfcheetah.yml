# benchmarks/results/lean_halfcheetah.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/lean_halfcheetah.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings)
# Issue 18's question, return per wall-clock second: a quarter of dcpu_halfcheetah's updates and
# of its model fit, with the same protocol on the same machine type; the zoo entry since e3ca052.
# 25 updates per procedure every 25 env steps are the authors' count (2 policy updates per env
# step in all, against 8); 250 minibatch steps per model fit every 250 env steps are one per
# env step (against 4). A run costs about 1.5 core-hours on the AMD VM: --seeds N per core.
experiment: lean_halfcheetah
env: HalfCheetah-v5
algos:
  - "dcpu:gradient_steps=25,model_kwargs={'fit_steps':250}"
steps: 100000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
