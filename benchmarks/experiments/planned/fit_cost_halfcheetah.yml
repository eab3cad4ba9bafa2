# benchmarks/results/fit_cost_halfcheetah.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/planned/fit_cost_halfcheetah.yml --checkpoint-dir CKPT --checkpoint-freq 2000 (then --resume in later sittings)
# Issue 18's two cheaper model fits on HalfCheetah-v5, against the zoo entry in the same run:
# half its 1,000 minibatch steps per fit, and four hidden layers per member instead of five
# (MBPO's HalfCheetah model). Same updates and rollouts per iteration in every row. About
# 20 minutes a run on one core of the 2-core Xeon (9 runs, 3 core-hours): --seeds N per core.
experiment: fit_cost_halfcheetah
env: HalfCheetah-v5
algos:
  - dcpu
  - "dcpu:model_kwargs={'fit_steps':500}"
  - "dcpu:model_kwargs={'hidden_sizes':[200,200,200,200]}"
steps: 10000
seeds: [0, 1, 2]
eval_freq: 1000
eval_episodes: 5
threads: 1
