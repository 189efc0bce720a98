# The Google Research Football zoo (Table 1, GRF column): academy 3-vs-1 with the YAML's teacher warm-up,
# 3 seeds, first to 1M env-steps, then the cells whose curves still rise extended towards the YAML's 2M by raising
# n_timesteps here (a finished run continues from its last checkpoint). PPO trains at 0.13-0.4k env-steps/s per
# run, by machine, against ~3k on Predator-Prey (docs/results/grf-speed/: one job per core, its games stepped
# in-process, is the fastest use of two cores): 1M is 0.7-2.2 h per run, the 18 runs 6-20 h on 2 cores. Needs
# gfootball (scripts/install_football.sh). Then bepal and tarmac in the paper's setting, without the teacher (their
# own rows: the page pairs them by the label suffix).
# python -m bepal_zoo.campaign campaigns/grf.yml --jobs 2
name: grf-zoo
log_folder: ~/bepal-runs/grf-zoo
pack_folder: docs/results/grf-zoo/runs
defaults:
  seeds: [1, 2, 3]
  n_timesteps: 1000000
  save_freq: 50000
  eval_freq: 25000
  eval_episodes: 48
  num_threads: 1
  hyperparams: {env_kwargs: {n_workers: 1}}
runs:
  - {algo: tarmac, env: grf-3v1}
  - {algo: bepal, env: grf-3v1}
  - {algo: magic, env: grf-3v1}
  - {algo: bepal_graph, env: grf-3v1}
  - {algo: tarmac, env: grf-3v1, label: tarmac-noteacher, hyperparams: {teacher_prob: 0.0}}
  - {algo: bepal, env: grf-3v1, label: bepal-noteacher, hyperparams: {teacher_prob: 0.0}}
