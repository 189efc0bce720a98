# The Traffic Junction zoo (Table 1, TJ columns): the four Table 1 algorithms on tj-hard and tj-hard-add0.1,
# 3 seeds each, at the YAML's 10M env-steps. The costliest column; the networks run on the cars in the system
# only (docs/results/tj-sparse-speed/: 2.09x the PPO training speed of every car slot on tj-hard).
# python -m bepal_zoo.campaign campaigns/tj.yml --jobs 2
name: tj-zoo
log_folder: ~/bepal-runs/tj-zoo
pack_folder: docs/results/tj-zoo/runs
defaults:
  seeds: [1, 2, 3]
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
