# benchmarks/results/lean_halfcheetah_bfloat16.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/lean_halfcheetah_bfloat16.yml --checkpoint-dir CKPT --checkpoint-freq 5000 (then --resume in later sittings, --append for later seeds)
# lean_halfcheetah's runs again (the HalfCheetah-v5 zoo entry, its seeds and protocol) with the
# model fits' matrix products in bfloat16 (model_kwargs["fit_precision"], named, not "auto", so
# the runs are the same on every machine): the rate and the return per env step over a whole
# 100,000-step run, beside lean_halfcheetah's float32 fits. About 55 minutes a run on a CPU with
# native bfloat16 (the AMD VM): --seeds N per core.
experiment: lean_halfcheetah_bfloat16
env: HalfCheetah-v5
algos:
  - "dcpu:model_kwargs={'fit_precision':'bfloat16'}"
steps: 100000
seeds: [0, 1, 2]
eval_freq: 5000
eval_episodes: 10
threads: 1
