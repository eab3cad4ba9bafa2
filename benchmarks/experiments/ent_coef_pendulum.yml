# benchmarks/results/ent_coef_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/ent_coef_pendulum.yml
# Issue 18's Pendulum goals (seconds to -200 below SAC's, the main job under a minute) at the zoo
# entry since `main_job_Pendulum-v1`'s screens: the entropy coefficient learned from 0.1 and 100
# updates per procedure every 50 steps, against the entry of before (from 1.0, 50 every 25: the
# same updates per env step), SB3's SAC in the same invocation on the same core.
experiment: ent_coef_pendulum
env: Pendulum-v1
algos:
  - "sac:steps=5000"
  - "dcpu:ent_coef='auto',train_freq=25,gradient_steps=50"
  - dcpu
steps: 2000
seeds: [0, 1, 2, 3, 4]
eval_freq: 250
eval_episodes: 5
threshold: -200
threads: 1
