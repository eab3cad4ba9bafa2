# benchmarks/results/fit_cost_halfcheetah.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/fit_cost_halfcheetah.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings)
# Issue 18's 30 env steps per second: the model fit is 55% of a HalfCheetah-v5 step at the zoo
# entry (profile_HalfCheetah-v5_100000). Two cheaper fits, against lean_halfcheetah (the entry,
# same protocol) per env step and per training second: half its 250 minibatch steps per fit,
# and four hidden layers per member instead of five (MBPO's model). Same updates and rollouts
# per iteration in every row. About 1 core-hour a run on the AMD VM (6 runs): --seeds N per core.
experiment: fit_cost_halfcheetah
env: HalfCheetah-v5
algos:
  - "dcpu:model_kwargs={'fit_steps':125}"
  - "dcpu:model_kwargs={'hidden_sizes':[200,200,200,200]}"
steps: 100000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
