# benchmarks/results/inverted_pendulum_wallclock.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/inverted_pendulum_wallclock.yml
experiment: inverted_pendulum_wallclock
env: InvertedPendulum-v5
algos:
  - "sac:steps=16000"
  - "dcpu:steps=4000"
  - "dcpu:model_kwargs={'hidden_sizes':[128,128,128]},policy_kwargs={'net_arch':[64,64]},steps=4000"
seeds: [0, 1, 2, 3, 4, 5]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
