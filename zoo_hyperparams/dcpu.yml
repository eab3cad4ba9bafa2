# rl-baselines3-zoo hyperparameters for DCPU (the format of rl_zoo3's hyperparams/*.yml).
# `python -m sb3_dcpu.train --algo dcpu --env ENV` reads this file unless -conf names another.
# Keys other than the zoo's own (n_timesteps, policy, normalize, env_kwargs, ...) are passed to
# DCPU's constructor as they are; eta1/eta2 also take "lin_<start>_<end>" schedules and
# rollout_length MBPO's [start_step, end_step, min_length, max_length] schedule. The dynamics
# ensemble's settings are entries of model_kwargs, the back end's of inner_kwargs.
#
# Shared by every entry unless it says otherwise: the paper's Table 1 and Appendix E
# (eta1 = eta2 = 0.1, an ensemble of 5 deterministic members of five 200-unit Swish layers,
# Adam with lr 1e-3); normalize is false because DCPU normalizes its model's inputs itself.

# Pendulum-v1: 64-unit actors and critics, three 128-unit layers per member (benchmarks/README.md, `backends_pendulum`, `pendulum_wallclock_xeon`),
# 10-step model rollouts, one elite member each (`rollouts_pendulum`: the fewest failed seeds and drops of 1, 3, 5 and 10),
# 2 updates per procedure and env step, half the default's: as many seeds at -200 in the main job in 0.7x the time (`main_job_Pendulum-v1` at 3ac31ba).
# A model fit every 100 steps, not 250: 9 of 10 main-job seeds at -200 against 7, in 1.16x the seconds side by side
# (`main_job_fit_every_*_side_by_side`), within the machine's noise run alone (`main_job_fit_every_100`, `main_job_fit_every_250`).
# The model fits synchronously: on two cores, the fit in a worker thread (one refit behind) gave 6 of 10 main-job seeds
# at -200 in 102 [72-120] s, the synchronous fit 8 of 10 in 127 [105-152] s (`main_job_background_2cores`, `main_job_synchronous_2cores`).
# A budget of 100 minibatch steps per model fit and 500 model rollouts per procedure, against fits to early stopping
# and 1,000: seconds to -200 51 [28-65] against 74 [37-98], SAC's 60 [46-71] in the same invocation; 4 of 5 seeds at -200
# by 2,000 steps, against 5 (`lean_pendulum`; `fit_budget_pendulum`: the budget alone lost the same seed).
# SAC's entropy coefficient learned from 0.1, not 1.0, and 100 updates per procedure every 50 steps, not 50 every 25 (as many
# per step, half the iterations' rollouts and line searches): 9 of 10 main-job seeds at -200 in 65 [58-79] s a job, against 7 of 10
# in 79 [73-91] s at the entry of before, the coefficient from 0.1 alone 9 of 10 in 83 [78-87] s (`main_job_screen_*`: one
# after another on one core beside a Walker2d run on the other); 500 random steps, not 250: 7 of 10 in 73 [61-82] s.
# The main job at this entry, stopping at its first 20-episode check at -200 (every 500 steps, 3,000 at most): 20 of 20 seeds
# at -200 after 1,500 [1,000-2,500] steps, 42 [20-75] s a job; with 10-episode checks, side by side, 20 of 20 in 42 [20-77] s
# (`main_job_Pendulum-v1`, `main_job_check_10_episodes_side_by_side`; with one episode at a time instead of side by side, a
# 10-episode check let seed 8 stop at 1,000 steps with a policy that scored -447 on 10 other episodes: `main_job_stacks_side_by_side`,
# beside `main_job_before_stacks_side_by_side`); trained for 2,000 steps with no check, 17 of 20 (seeds 4, 11 and 16 spin the
# pendulum) in 50 [40-60] s (`main_job_no_check_2000_steps`: one core, beside a SAC run).
# Half of each batch real, not a tenth (`real_ratio=0.5`): 8 of 10 in 64 [60-74] s beside a Walker2d run (`main_job_screen_real_ratio`).
Pendulum-v1:
  n_timesteps: 5000
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[64, 64])"
  train_freq: 50
  gradient_steps: 100
  model_train_freq: 100
  model_kwargs:
    hidden_sizes: [128, 128, 128]
    ensemble_size: 5
    background: false
    fit_steps: 100
  learning_rate: 1.0e-3
  eta1: 0.1
  eta2: 0.1
  rollout_length: 10
  rollout_batch_size: 500
  ent_coef: 'auto_0.1'

# MuJoCo tasks: MBPO's settings for the model-based loop (5,000 random steps before learning,
# a model fit every 250 steps, 1-step rollouts except Hopper's schedule), the paper's Table 1
# for the rest. InvertedPendulum is tuned by benchmark runs of ours; the others take
# 128-unit actors and critics and a fixed number of minibatch steps per model fit, measured on
# HalfCheetah only (`speed_halfcheetah`: a higher return at 10,000 steps in 0.6x the time).

# InvertedPendulum-v5: 64-unit actors and critics, three 128-unit layers per member (benchmarks/README.md, `inverted_pendulum_wallclock`).
# 1-step model rollouts: 3, 5 and 10 steps reach 1,000 as soon, in more time per step (`rollouts_inverted_pendulum`).
InvertedPendulum-v5:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[64, 64])"
  model_kwargs:
    hidden_sizes: [128, 128, 128]
    ensemble_size: 5
  normalize: false
  learning_starts: 1000
  learning_rate: 1.0e-3
  model_train_freq: 250
  rollout_length: 1

# Pusher with the paper's horizon of 150 (gymnasium's default is 100) and control cost 0.1.
Pusher-v5:
  n_timesteps: 30000
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[128, 128])"
  normalize: false
  env_kwargs:
    max_episode_steps: 150
  learning_starts: 5000
  learning_rate: 1.0e-3
  model_kwargs:
    ensemble_size: 5
    fit_steps: 1000
  model_train_freq: 250
  rollout_length: 1

# The locomotion entries take 25 policy updates per procedure every 25 env steps (the authors'
# 2 per env step in all, against the default's 8) and 250 minibatch steps per model fit (one per
# env step, against Pusher's 4): on HalfCheetah-v5 the full counts' return at 100,000 steps in a
# quarter of the wall-clock, behind per step before that (`lean_halfcheetah` against
# `dcpu_halfcheetah`); on Hopper-v5, side by side, 940 [757-2,908] against 501 [311-1,026] after 2,000 training
# seconds, ranges overlapping, and 1,222 [1,020-2,726] at 70,000 steps against 334 [326-481] at 50,000 (`updates_hopper`).
HalfCheetah-v5:
  n_timesteps: 100000
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[128, 128])"
  normalize: false
  learning_starts: 5000
  learning_rate: 1.0e-3
  model_kwargs:
    ensemble_size: 5
    fit_steps: 250
  model_train_freq: 250
  gradient_steps: 25
  rollout_length: 1

# Hopper and Walker2d terminate: DCPU picks their termination functions from the env id.
Hopper-v5:
  n_timesteps: 100000
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[128, 128])"
  normalize: false
  learning_starts: 5000
  learning_rate: 1.0e-3
  model_kwargs:
    ensemble_size: 5
    fit_steps: 250
  model_train_freq: 250
  gradient_steps: 25
  rollout_length: [20000, 100000, 1, 15]

Walker2d-v5:
  n_timesteps: 100000
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[128, 128])"
  normalize: false
  learning_starts: 5000
  learning_rate: 1.0e-3
  model_kwargs:
    ensemble_size: 5
    fit_steps: 250
  model_train_freq: 250
  gradient_steps: 25
  rollout_length: 1
