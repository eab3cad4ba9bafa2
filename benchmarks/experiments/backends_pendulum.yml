# benchmarks/results/backends_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/backends_pendulum.yml
experiment: backends_pendulum
env: Pendulum-v1
algos:
  - "sac:steps=10000"
  - "dcpu"
  - "dcpu:policy_kwargs={'net_arch':[256,256]}"
  - "dcpu:inner_optimizer='ppo'"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,ent_coef='auto'"
  - "dcpu:inner_optimizer='mpc',inner_kwargs={'population':32,'elites':4,'iterations':2,'horizon':10,'plan_states':16},eval_planner=True,steps=1500"
  - "dcpu:inner_optimizer='mpc',inner_kwargs={'search_space':'parameters','population':32,'elites':4,'iterations':2,'horizon':10,'plan_states':16},eval_planner=True,steps=1500"
steps: 2000
seeds: [0, 1, 2]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
