# benchmarks/results/speed_halfcheetah.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/speed_halfcheetah.yml --workers 2
# What the policy's width and a model-fit budget cost in return on HalfCheetah-v5: the zoo entry
# (256-unit actors and critics, fits to early stopping), 128-unit ones, and 128-unit ones with
# 300 or 1,000 minibatch steps per model fit. Same updates and rollouts per iteration in every row.
experiment: speed_halfcheetah
env: HalfCheetah-v5
algos:
  - "dcpu"
  - "dcpu:policy_kwargs={'net_arch':[128,128]}"
  - "dcpu:policy_kwargs={'net_arch':[128,128]},model_kwargs={'fit_steps':300}"
  - "dcpu:policy_kwargs={'net_arch':[128,128]},model_kwargs={'fit_steps':1000}"
steps: 10000
seeds: [0, 1, 2]
eval_freq: 1000
eval_episodes: 5
threads: 1
