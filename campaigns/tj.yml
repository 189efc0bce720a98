# The Traffic Junction zoo (Table 1, TJ columns): the four Table 1 algorithms on tj-hard and tj-hard-add0.1,
# 3 seeds each, first to 5M env-steps (24 runs of ~5 h each on one core beside another run, magic and bepal_graph
# ~6.5 h: about 120 core-hours), then the cells whose
# curves still rise extended towards the YAML's 10M by raising n_timesteps here (a finished run continues from
# its last checkpoint). The costliest column; the networks run on the cars in the system only
# (docs/results/tj-sparse-speed/: 2.09x the PPO training speed of every car slot on tj-hard).
# Then the cheap extras: bepal and tarmac on tj-easy and tj-medium at the YAML's budgets (1M and 2M; 12 runs,
# a few hours on 2 cores).
# python -m bepal_zoo.campaign campaigns/tj.yml --jobs 2
name: tj-zoo
log_folder: ~/bepal-runs/tj-zoo
pack_folder: docs/results/tj-zoo/runs
defaults:
  seeds: [1, 2, 3]
  n_timesteps: 5000000
  save_freq: 500000
  eval_freq: 250000
  eval_episodes: 128
  num_threads: 1
runs:
  - {algo: tarmac, env: tj-hard}
  - {algo: bepal, env: tj-hard}
  - {algo: magic, env: tj-hard}
  - {algo: bepal_graph, env: tj-hard}
  - {algo: tarmac, env: tj-hard-add0.1}
  - {algo: bepal, env: tj-hard-add0.1}
  - {algo: magic, env: tj-hard-add0.1}
  - {algo: bepal_graph, env: tj-hard-add0.1}
  - {algo: tarmac, env: tj-easy, n_timesteps: 1000000, eval_freq: 50000}
  - {algo: bepal, env: tj-easy, n_timesteps: 1000000, eval_freq: 50000}
  - {algo: tarmac, env: tj-medium, n_timesteps: 2000000, eval_freq: 100000}
  - {algo: bepal, env: tj-medium, n_timesteps: 2000000, eval_freq: 100000}
