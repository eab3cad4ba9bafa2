# benchmarks/results/inverted_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/inverted_pendulum.yml
experiment: inverted_pendulum
env: InvertedPendulum-v5
algos:
  - "sac:steps=16000"
  - "dcpu:steps=2500"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,steps=3000"
  - "dcpu:inner_optimizer='mpc',inner_kwargs={'population':32,'elites':4,'iterations':2,'horizon':10,'plan_states':16},steps=3000"
  - "dcpu:steps=4000"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,ent_coef='auto',kl_backtracks=0,steps=3000"
seeds: [0, 1, 2]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
