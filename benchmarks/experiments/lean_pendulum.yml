# benchmarks/results/lean_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/lean_pendulum.yml
# Issue 18's Pendulum goals (seconds to -200 below SAC's, the main job under a minute): the
# zoo entry of before (fits to early stopping, 1,000 model rollouts per procedure) against a
# budget of 100 minibatch steps per model fit and half the rollouts at the same policy updates,
# SB3's SAC in the same invocation on the same core; the zoo entry since.
experiment: lean_pendulum
env: Pendulum-v1
algos:
  - "sac:steps=5000"
  - "dcpu:model_kwargs={'fit_steps':None},rollout_batch_size=1000"
  - "dcpu:model_kwargs={'fit_steps':100},rollout_batch_size=500"
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
