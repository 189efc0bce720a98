# Why MAGIC and BEPAL-GraphComm stall on pp (docs/results/graph-pp/): short seeded ablations of the magic preset
# on pp, 1M env-steps each, against the zoo's magic and tarmac runs (campaigns/pp.yml, the same seed and settings:
# their first 1M env-steps are these runs' baseline). python -m bepal_zoo.campaign campaigns/graph-pp.yml --jobs 2
name: graph-pp
log_folder: ~/bepal-runs/graph-pp
pack_folder: docs/results/graph-pp/runs
defaults:
  seeds: [1]
  n_timesteps: 1000000
  save_freq: 250000
  eval_freq: 50000
  eval_episodes: 128
  num_threads: 1
runs:
  # MAGIC's graph attention: an edge that is off keeps a gradient (the softmax over every sender, then times the
  # adjacency), the graph family's default from here on (magic-v2; the zoo's pp runs before it: magic-v1)
  - {algo: magic, env: pp, label: magic-v2, seeds: [1, 2, 3]}
  # a complete graph instead of the learned one (the scheduler is unused): what communication alone gives
  - {algo: magic, env: pp, label: magic-complete, seeds: [1, 2, 3], hyperparams: {policy_kwargs: {hidden_size: 64, comm_kwargs: {graph: complete}}}}
  # the MAGIC authors' Predator-Prey computation (a GAT encoder for the schedulers, two learned graphs, scheduled
  # self-loops, GAT biases, hidden 128), the zoo's PPO settings otherwise: does MAGIC's own form keep its graphs?
  - {algo: magic, env: pp, label: magic-authors, seeds: [1, 2, 3], hyperparams: {policy_kwargs: {hidden_size: 128, comm_kwargs: {encoder_heads: 8, encoder_size: 32, second_graph: true, self_loops: false, gat_bias: true}}}}
  # the same at the zoo's hidden size 64 (is 128 what keeps the graphs, or the machinery?)
  - {algo: magic, env: pp, label: magic-authors-h64, hyperparams: {policy_kwargs: {hidden_size: 64, comm_kwargs: {encoder_heads: 8, encoder_size: 32, second_graph: true, self_loops: false, gat_bias: true}}}}
  # MAGIC's messages into the LSTM input (TarMAC's order), on the learned graph
  - {algo: magic, env: pp, label: magic-into-lstm, hyperparams: {policy_kwargs: {hidden_size: 64, messages_into_lstm: true}}}
