# benchmarks/results/pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/pendulum.yml
experiment: pendulum
env: Pendulum-v1
algos:
  - "sac:steps=10000"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,steps=2000"
  - "dcpu:gradient_steps=50,steps=2500"
  - "dcpu:steps=2500"
  - "dcpu:policy_kwargs={'net_arch':[64,64]},steps=2500"
  - "dcpu:inner_optimizer='mpc',inner_kwargs={'population':32,'elites':4,'iterations':2,'horizon':10,'plan_states':16},eval_planner=True,steps=1500"
  - "dcpu:inner_optimizer='mpc',inner_kwargs={'search_space':'parameters','population':32,'elites':4,'iterations':2,'horizon':10,'plan_states':16},eval_planner=True,steps=1500"
  - "dcpu:inner_optimizer='bptt',gradient_steps=5,policy_kwargs={'net_arch':[64,64]},steps=2000"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,ent_coef='auto',policy_kwargs={'net_arch':[64,64]},steps=2000"
  - "dcpu:inner_optimizer='mpc',inner_kwargs={'search_space':'parameters','init_std':3.0,'population':32,'elites':4,'iterations':2,'horizon':10,'plan_states':16},eval_planner=True,policy_kwargs={'net_arch':[256,256]},steps=1500"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,ent_coef='auto',kl_backtracks=0,policy_kwargs={'net_arch':[64,64]},steps=2000"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,ent_coef='auto',kl_backtracks=0,policy_kwargs={'net_arch':[256,256]},steps=2000"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,ent_coef='auto',kl_backtracks=10,policy_kwargs={'net_arch':[256,256]},steps=2000"
  - "dcpu:inner_optimizer='mpc',inner_kwargs={'population':32,'elites':4,'iterations':2,'horizon':10,'plan_states':16},eval_planner=True,policy_kwargs={'net_arch':[256,256]},steps=1500"
seeds: [0, 1, 2]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
