# The Predator-Prey zoo: the four Table 1 algorithms on the paper's three Predator-Prey settings, 3 seeds,
# 2M env-steps each, with the settings of hyperparams/<algo>.yml (each BEPAL preset and its baseline share
# every setting but the belief loss). python -m bepal_zoo.campaign campaigns/pp.yml --jobs 2
# The pp-obstacles agents are also played on pp, pp-moving and pp-large (Table 3) by bepal_zoo.benchmark_table.
name: pp-zoo
log_folder: ~/bepal-runs/pp-zoo
pack_folder: docs/results/pp-zoo/runs
defaults:
  seeds: [1, 2, 3]
  n_timesteps: 2000000
  save_freq: 250000
  eval_freq: 50000
  eval_episodes: 128
  num_threads: 1
runs:
  - {algo: tarmac, env: pp}
  - {algo: bepal, env: pp}
  # the belief weights before tuning, at the full budget (is the 500k study's choice better at 2M?)
  - {algo: bepal, env: pp, label: bepal-defaults, hyperparams: {aux_coef: 1.0, vector_coef: 1.0, grid_coef: 0.05}}
  # the graph family in the MAGIC authors' Predator-Prey form (hyperparams/magic.yml, docs/results/graph-pp/)
  - {algo: magic, env: pp}
  - {algo: bepal_graph, env: pp}
  # the best trial of the graph family's RL study (magic_pp_authors, trial 10: 21.06 at 1M env-steps, still
  # falling; docs/results/graph-pp/) at the full budget against the preset above: it did not hold (all 3 seeds
  # behind every preset seed at 2M), so its BEPAL twin was not trained
  - algo: magic
    env: pp
    label: magic-tuned-rl
    hyperparams:
      learning_rate: 7.91e-4
      ent_coef: 0.0288
      vf_coef: 0.0121
      n_steps: 64
      gae_lambda: 0.98
      n_epochs: 4
      bptt_len: 5
      policy_kwargs:
        hidden_size: 64
        comm_kwargs: {encoder_heads: 8, encoder_size: 32, second_graph: true, self_loops: false, gat_bias: true, gat_hidden: 16, gat_heads: 8}
  - {algo: magic, env: pp-obstacles}
  - {algo: bepal_graph, env: pp-obstacles}
  - {algo: magic, env: pp-moving}
  - {algo: bepal_graph, env: pp-moving}
  # the graph family before it (labelled -v1: a graph attention that gave off edges no gradient, so the learned
  # graphs emptied; the schedulers on h, one graph, hidden 64), kept as trained
  - {algo: magic, env: pp, label: magic-v1}
  - {algo: bepal_graph, env: pp, label: bepal_graph-v1}
  - {algo: tarmac, env: pp-obstacles}
  - {algo: bepal, env: pp-obstacles}
  - {algo: magic, env: pp-obstacles, label: magic-v1}
  - {algo: bepal_graph, env: pp-obstacles, label: bepal_graph-v1}
  - {algo: tarmac, env: pp-moving}
  - {algo: bepal, env: pp-moving}
  - {algo: magic, env: pp-moving, label: magic-v1}
  - {algo: bepal_graph, env: pp-moving, label: bepal_graph-v1}
  # the belief-weight studies' winners (docs/results/pp-zoo/tuning/, 500k env-steps) at the full budget, against
  # the YAML's weights (bepal above): does the short study's choice hold at 2M with 3 seeds?
  - {algo: bepal, env: pp-obstacles, label: bepal-tuned, hyperparams: {aux_coef: 3.39, vector_coef: 0.164, grid_coef: 0.00134}}
  - {algo: bepal, env: pp-moving, label: bepal-tuned, hyperparams: {aux_coef: 0.0747, vector_coef: 0.263, grid_coef: 0.00134}}
  - {algo: bepal_graph, env: pp-obstacles, label: bepal_graph-tuned-v1, hyperparams: {aux_coef: 0.162, vector_coef: 5.04, grid_coef: 0.00417}}
  # extra baselines, as the budget allows
  - {algo: ic3net, env: pp}
  - {algo: commnet, env: pp}
