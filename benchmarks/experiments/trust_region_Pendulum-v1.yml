# benchmarks/results/trust_region_Pendulum-v1.json: python -m benchmarks.trust_region --config benchmarks/experiments/trust_region_Pendulum-v1.yml
env: Pendulum-v1
algo: dcpu
steps: 2500
seeds: [0, 1, 2, 3, 4]
threads: 1
