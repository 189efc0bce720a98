# The paper's protocol on Predator-Prey (hyperparams/paper/<algo>.yml: the authors' REINFORCE training), and
# what makes the paper's TarMAC baseline fail: bepal and tarmac, each with the authors' attention masking (the
# protocol's default) and with the project's masking (silent and dead senders masked out), plus bepal_graph
# against magic. 3 seeds, 5M env-steps each. python -m bepal_zoo.campaign campaigns/paper-protocol.yml --jobs 2
name: paper-protocol
log_folder: ~/bepal-runs/paper-protocol
pack_folder: docs/results/paper-protocol/runs
defaults:
  seeds: [1, 2, 3]
  n_timesteps: 5000000
  save_freq: 500000
  eval_freq: 100000
  eval_episodes: 128
  num_threads: 1
  protocol: paper
runs:
  - {algo: tarmac, env: pp, label: tarmac-paper}
  - {algo: bepal, env: pp, label: bepal-paper}
  # the project's masking: --hyperparams replaces the preset's policy_kwargs whole, so these repeat its entries
  # without comm_kwargs {authors_masking: true}
  - {algo: tarmac, env: pp, label: tarmac-paper-masked,
     hyperparams: {policy_kwargs: {hidden_size: 64, optimizer_class: rmsprop, optimizer_kwargs: {alpha: 0.97, eps: 1.0e-6}}}}
  - {algo: bepal, env: pp, label: bepal-paper-masked,
     hyperparams: {policy_kwargs: {hidden_size: 64, optimizer_class: rmsprop, optimizer_kwargs: {alpha: 0.97, eps: 1.0e-6}}}}
  - {algo: magic, env: pp, label: magic-paper}
  - {algo: bepal_graph, env: pp, label: bepal_graph-paper}
  # the authors' observations (one-hot cell ids, 1,377 dims on pp; the protocol keeps the project's compact 38):
  # do they make the paper's TarMAC fail? (env_kwargs merge into the preset's key by key; BEPAL's grid loss
  # adds belief_grid)
  - {algo: tarmac, env: pp, label: tarmac-paper-onehot, hyperparams: {env_kwargs: {obs_encoding: ic3net}}}
  - {algo: bepal, env: pp, label: bepal-paper-onehot, hyperparams: {env_kwargs: {obs_encoding: ic3net}}}
