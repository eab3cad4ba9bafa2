# benchmarks/results/inverted_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/inverted_pendulum.yml
experiment: inverted_pendulum
env: InvertedPendulum-v5
algos:
  - "sac:steps=16000"
  - "dcpu:steps=2500"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,steps=3000"
  - "dcpu:inner_optimizer='mpc',mpc_population=32,mpc_elites=4,mpc_iterations=2,mpc_horizon=10,mpc_plan_states=16,steps=3000"
  - "dcpu:steps=4000"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,ent_coef='auto',kl_backtracks=0,steps=3000"
seeds: [0, 1, 2]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
