# benchmarks/results/backends_inverted_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/backends_inverted_pendulum.yml
experiment: backends_inverted_pendulum
env: InvertedPendulum-v5
algos:
  - "sac:steps=16000"
  - "dcpu"
  - "dcpu:inner_optimizer='ppo'"
  - "dcpu:inner_optimizer='bptt',gradient_steps=20,ent_coef='auto'"
  - "dcpu:inner_optimizer='mpc',inner_kwargs={'population':32,'elites':4,'iterations':2,'horizon':10,'plan_states':16}"
steps: 4000
seeds: [0, 1, 2]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
