# Which teacher warm-up the GRF zoo (campaigns/grf.yml) should use: the DAgger form of the RWARE presets
# (docs/results/rware-warmup/: the teacher acts in half of the steps, its action is imitated on every step, the
# teacher's steps stay out of the policy gradient) against the grf-3v1 presets' form (the teacher in every step,
# docs/results/grf-teacher-warmup/, 2 seeds per preset at 300k). Same 150k warm-up, same 300k budget.
# python -m bepal_zoo.campaign campaigns/grf-warmup.yml --jobs 1
name: grf-warmup
log_folder: ~/bepal-runs/grf-dagger-probe
pack_folder: docs/results/grf-dagger-warmup/runs
defaults:
  seeds: [1, 2]
  n_timesteps: 300000
  save_freq: 25000
  eval_freq: 25000
  eval_episodes: 48
  num_threads: 1
  hyperparams:
    n_envs: 16
    batch_size: 8
    teacher_prob: 0.5
    teacher_steps: 150000
    imitation_coef: 5.0
    imitate_own_steps: true
    teacher_policy_gradient: false
    env_kwargs: {n_workers: 1}
runs:
  - {algo: bepal, env: grf-3v1}
