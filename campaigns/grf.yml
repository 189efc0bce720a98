# The Google Research Football zoo (Table 1, GRF column): academy 3-vs-1 with the YAML's teacher warm-up,
# 3 seeds, 2M env-steps (PPO trains at ~0.3-0.4k env-steps/s here against ~3k on Predator-Prey, docs/speed.md;
# one job per core steps its games in-process). Needs gfootball (scripts/install_football.sh). Then bepal and
# tarmac in the paper's setting, without the teacher (their own rows: the page pairs them by the label suffix).
# python -m bepal_zoo.campaign campaigns/grf.yml --jobs 2
name: grf-zoo
log_folder: ~/bepal-runs/grf-zoo
pack_folder: docs/results/grf-zoo/runs
defaults:
  seeds: [1, 2, 3]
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
