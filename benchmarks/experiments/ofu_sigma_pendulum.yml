# benchmarks/results/ofu_sigma_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/ofu_sigma_pendulum.yml
# OFU's sigma as HUCRL's (the elites' spread, the default) against the total predictive std,
# on probabilistic members (with deterministic ones the two are the same), with
# systems_pendulum's protocol: whether ofu_sigma="total" earns its place as an option.
experiment: ofu_sigma_pendulum
env: Pendulum-v1
algos:
  - "ofu:model_kwargs={'model_type':'probabilistic'}"
  - "ofu:model_kwargs={'model_type':'probabilistic'},ofu_sigma='total'"
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
