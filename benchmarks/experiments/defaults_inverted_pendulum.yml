# benchmarks/results/defaults_inverted_pendulum.json: python -m benchmarks.sample_efficiency --config benchmarks/experiments/defaults_inverted_pendulum.yml --workers 2
# Issue 18's last condition, that the package's defaults be the counts that serve return per
# training second: InvertedPendulum-v5's zoo entry takes the package's update count and fits
# (100 policy updates per procedure every 25 env steps, fits to early stopping) against the
# locomotion entries' counts (25 updates, 250 minibatch steps per fit: one per env step), the
# rest the entry's. Two runs at a time with --workers 2, one core and thread each, on one
# machine (per-second figures differ between the project's VM generations).
experiment: defaults_inverted_pendulum
env: InvertedPendulum-v5
algos:
  - "dcpu"
  - "dcpu:gradient_steps=25,model_kwargs={'fit_steps':250}"
steps: 4000
seeds: [0, 1, 2, 3, 4]
eval_freq: 500
eval_episodes: 5
threshold: 1000
threads: 1
