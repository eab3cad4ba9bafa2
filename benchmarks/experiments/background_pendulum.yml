# benchmarks/results/background_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/background_pendulum.yml
experiment: background_pendulum
env: Pendulum-v1
algos:
  - "dcpu:model_kwargs={'background':True}"
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
