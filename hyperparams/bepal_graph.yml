# BEPAL-GraphComm: MAGIC graph communication + belief decoders (they read [h ; comm]); grid_coef > 0 makes
# the env keep the grid target (belief_grid: presets.belief_env_kwargs), no env_kwargs needed.

# Keyed by env id; values are read with yaml.safe_load. See bepal_zoo/presets.py for the keys.

pp: &pp
  n_timesteps: 3000000
  n_steps: 40
  n_envs: 128
  batch_size: 32
  n_epochs: 4
  learning_rate: 1.0e-3
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  # the value head shares the LSTM trunk; the authors' value_coeff 0.01 (0.5 learns several times slower)
  vf_coef: 0.01
  max_grad_norm: 0.5
  bptt_len: 10
  num_threads: 1
  # the MAGIC authors' Predator-Prey form (their train_pp_medium.sh): the schedulers read a GAT encoding
  # (8 heads of 32) of the hidden states over the complete graph, each round has its own learned graph, the
  # schedulers decide the self-edges, the attention rounds have biases, hidden 128. The zoo's earlier form
  # (schedulers on h, one graph for both rounds, hidden 64) let the learned graphs withhold the seers' messages
  # in 3 seeds of 4 even with MAGIC's gradient; this one in none of 3 (docs/results/graph-pp/)
  policy_kwargs:
    hidden_size: 128
    comm_kwargs: {encoder_heads: 8, encoder_size: 32, second_graph: true, self_loops: false, gat_bias: true}
  aux_coef: 1.0
  vector_coef: 1.0
  # the authors' 0.5 * vec (120 summed terms) vs 0.01/N * grid (1500 terms): 20:1 on mean-reduced losses
  grid_coef: 0.05
  grid_every: 8

pp-obstacles:
  <<: *pp
  n_timesteps: 5000000

pp-moving:
  <<: *pp
  n_timesteps: 5000000

pp-large:
  <<: *pp
  n_timesteps: 5000000
  n_steps: 80

tj-easy: &tj
  n_timesteps: 1000000
  n_steps: 20
  n_envs: 128
  batch_size: 32
  n_epochs: 4
  learning_rate: 1.0e-3
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  # the value loss shares the trunk: collision returns of -10s would drown the policy gradient (0.5 never learns)
  vf_coef: 0.01
  max_grad_norm: 0.5
  bptt_len: 10
  num_threads: 1
  # always talk, as IC3Net/MAGIC (and the authors' BEPAL code, master branch) fix the gate in TJ; a learned gate lost 1 seed of 3
  # MAGIC on Traffic Junction as its authors train it (train_tj_hard.sh): both rounds (4 heads of 32, then 1) on
  # the complete graph of the cars in play, with self-loops and the rounds' biases (their GraphAttention's default)
  policy_kwargs: {hidden_size: 128, gate: false, comm_kwargs: {graph: complete, gat_bias: true}}
  aux_coef: 1.0
  vector_coef: 1.0
  grid_coef: 0.0
  # IC3Net's curriculum: add_rate from 0.1 to 0.3 over the first half (evaluation always at 0.3)
  curriculum: {add_rate: [0.1, 0.3, 0.5]}

tj-medium:
  <<: *tj
  curriculum: null
  n_timesteps: 2000000
  n_steps: 40

tj-hard:
  <<: *tj
  curriculum: null
  # entropy 0.03: at 0.01 every car learns to GAS always within 250k env-steps (entropy 0.06 nats, success at the
  # always-GAS level 0.067 to 1.8M); at 0.03 the cars keep braking now and then and learn when to, at 0.05 they
  # brake at random (docs/results/tj-zoo/)
  ent_coef: 0.03
  n_timesteps: 10000000
  n_steps: 80

tj-hard-add0.1:
  <<: *tj
  curriculum: null
  ent_coef: 0.03
  n_timesteps: 10000000
  n_steps: 80

# Robotic Warehouse (also used for every rware-<size>-<n>ag id): a warm-up with the heuristic teacher for the
# first teacher_steps, then RL alone (a sharp switch).
rware:
  n_timesteps: 4000000
  n_steps: 50
  n_envs: 64
  batch_size: 16
  n_epochs: 4
  learning_rate: 1.0e-3
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  vf_coef: 0.01
  max_grad_norm: 0.5
  bptt_len: 10
  num_threads: 1
  # the graph form that learns Predator-Prey in the zoo (docs/results/graph-pp/): the MAGIC authors' PP form
  policy_kwargs:
    hidden_size: 128
    comm_kwargs: {encoder_heads: 8, encoder_size: 32, second_graph: true, self_loops: false, gat_bias: true}
  # DAgger warm-up (docs/results/rware-warmup/): the teacher acts in half of the steps, its action is imitated on
  # every step (the policy's own too), and the teacher's steps stay out of the policy gradient
  teacher_prob: 0.5
  teacher_steps: 1500000
  imitation_coef: 5.0
  imitate_own_steps: true
  teacher_policy_gradient: false
  aux_coef: 1.0
  vector_coef: 1.0
  grid_coef: 0.0

# Google Research Football academy 3 vs 1 with keeper: a goal needs a pass around the defender, which
# scoring-reward PPO did not find in 725k env-steps (docs/results/grf-scoring-reward/); the heuristic teacher
# acts (and is imitated) for the first teacher_steps, then RL goes on alone (docs/results/grf-teacher-warmup/).
# 16 games in minibatches of 8, as the learning runs; for speed, 2 torchrun workers with
# env_kwargs {n_workers: 1} (docs/speed.md).
grf-3v1:
  n_timesteps: 2000000
  n_steps: 80
  n_envs: 16
  n_eval_envs: 16
  batch_size: 8
  n_epochs: 4
  learning_rate: 1.0e-3
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  vf_coef: 0.01
  max_grad_norm: 0.5
  bptt_len: 10
  num_threads: 1
  # the MAGIC authors' GRF form (their train_grf.sh): one learned graph for both rounds, decided by schedulers
  # on a GAT encoding (8 heads of 32), self-edges left to the schedulers, attention rounds of 1 head of 128 with
  # biases, hidden 128; their message encoder and decoder layers are not part of the zoo's MAGIC
  policy_kwargs:
    hidden_size: 128
    comm_kwargs:
      {encoder_heads: 8, encoder_size: 32, second_graph: false, self_loops: false, gat_bias: true, gat_heads: 1,
       gat_hidden: 128, gat_heads_out: 1}
  aux_coef: 1.0
  vector_coef: 1.0
  grid_coef: 0.0
  teacher_prob: 1.0
  teacher_steps: 150000
  imitation_coef: 0.5