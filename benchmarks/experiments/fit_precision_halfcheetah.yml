# benchmarks/results/fit_precision_halfcheetah.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/fit_precision_halfcheetah.yml
# The HalfCheetah-v5 zoo entry with its model fits' matrix products in float32 and in bfloat16
# (model_kwargs["fit_precision"], named, not "auto", so that each arm is the same on every machine),
# the same seeds and protocol, to 10,000 steps (the speed issue's return goal), one core and thread a run.
experiment: fit_precision_halfcheetah
env: HalfCheetah-v5
algos:
  - "dcpu:model_kwargs={'fit_precision':'float32'}"
  - "dcpu:model_kwargs={'fit_precision':'bfloat16'}"
steps: 10000
seeds: [0, 1, 2, 3, 4]
eval_freq: 5000
eval_episodes: 10
threads: 1
