# benchmarks/results/pendulum_wallclock_xeon.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/pendulum_wallclock_xeon.yml
experiment: pendulum_wallclock_xeon
env: Pendulum-v1
algos:
  - "sac:steps=5000"
  - "dcpu:policy_kwargs={'net_arch':[64,64]}"
  - "dcpu:model_kwargs={'max_epochs':50},policy_kwargs={'net_arch':[64,64]}"
  - "dcpu:model_kwargs={'hidden_sizes':[128,128,128]},policy_kwargs={'net_arch':[64,64]}"
steps: 2000
seeds: [0, 1, 2, 3, 4, 5]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
