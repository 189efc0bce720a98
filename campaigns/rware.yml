# The Robotic Warehouse zoo (Table 1, RWARE column): a DAgger teacher warm-up (1.5M) then RL, as hyperparams/<algo>.yml,
# 3 seeds, 4M env-steps. One job per core with its games stepped in-process (n_workers 1, as campaigns/grf.yml):
# beside another training run, 1.2x the training speed of the preset's two game processes per run, which share
# the run's core with its update (docs/results/rware-zoo/). python -m bepal_zoo.campaign campaigns/rware.yml --jobs 2
name: rware-zoo
log_folder: ~/bepal-runs/rware-zoo
pack_folder: docs/results/rware-zoo/runs
defaults:
  seeds: [1, 2, 3]
  save_freq: 250000
  eval_freq: 100000
  eval_episodes: 64
  num_threads: 1
  hyperparams: {env_kwargs: {n_workers: 1}}
runs:
  - {algo: tarmac, env: rware}
  - {algo: bepal, env: rware}
  - {algo: magic, env: rware}
  - {algo: bepal_graph, env: rware}
