# benchmarks/results/eta_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/eta_pendulum.yml
experiment: eta_pendulum
env: Pendulum-v1
algos:
  - "dcpu:eta1=0.3,eta2=0.3"
  - "dcpu:eta1=1.0,eta2=1.0"
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
