# The paper protocol: the authors' own training (IC3Net's trainer as BEPAL's code runs it), converted to
# this project's keys. python -m bepal_zoo.train --algo bepal_graph --env pp --protocol paper
# - REINFORCE with a learned baseline: one update per rollout of whole episodes (n_epochs 1, no minibatches,
#   no clipping), per-agent Monte-Carlo returns (gamma 1, gae_lambda 1, no time-limit bootstrap), advantages
#   not normalised, no entropy bonus, no gradient clipping, value weight 0.01, RMSprop(alpha 0.97, eps 1e-6).
# - ~520 env-steps per update on Predator-Prey (13 games x 40 steps), 8,960 on Traffic Junction (16 processes
#   x 7 episodes x 80 steps), one 500-step episode on RWARE; n_timesteps is the authors' epoch budget
#   (PP 4000 epochs = 20.8M, TJ 2000 = 179M, RWARE 8001 = 40M).
# - Belief weights: the authors sum their losses (PP: 0.5 * vector + 0.01/N * grid; TJ: vector / (N(N+2));
#   RWARE: 0.01 * vector), ours are means over the target's elements: 0.5 x 24 = 12 and 0.002 x 300 = 0.6 on PP,
#   480/440 = 1.09 on TJ, 0.01 x 64 = 0.64 on RWARE. The grid loss on every step (grid_every 1), as theirs.
# - Not reproduced: RWARE's learning rate halving every 4000 epochs (constant 3e-3 here); float64; GRF, which
#   the authors' code does not hold (no grf-3v1 entry: use the zoo's hyperparams/<algo>.yml).
# - What else stays the project's (observations, decoders, targets): docs/cli.md, "The paper protocol".

pp: &pp
  n_timesteps: 20800000
  n_steps: 40
  n_envs: 13
  batch_size: null
  n_epochs: 1
  learning_rate: 1.0e-3
  clip_range: null
  gamma: 1.0
  gae_lambda: 1.0
  bootstrap_time_limits: false
  normalize_advantage: false
  ent_coef: 0.0
  vf_coef: 0.01
  max_grad_norm: null
  bptt_len: 10
  num_threads: 1
  policy_kwargs: {hidden_size: 64, optimizer_class: rmsprop, optimizer_kwargs: {alpha: 0.97, eps: 1.0e-6}}
  aux_coef: 1.0
  vector_coef: 12.0
  grid_coef: 0.6
  grid_every: 1

pp-obstacles:
  <<: *pp

pp-moving:
  <<: *pp

tj-hard: &tj
  <<: *pp
  n_timesteps: 179000000
  n_steps: 80
  n_envs: 112
  # no gate to set: only TarMAC and IC3Net gate their messages
  policy_kwargs: {hidden_size: 128, optimizer_class: rmsprop, optimizer_kwargs: {alpha: 0.97, eps: 1.0e-6}}
  # 1/440 per element summed (authors) = 480/440 on the mean of our 20 x 24 car targets (with the in-system flag)
  vector_coef: 1.09
  grid_coef: 0.0
  env_kwargs: {}

tj-hard-add0.1:
  <<: *tj

rware:
  <<: *pp
  n_timesteps: 40000000
  n_steps: 500
  n_envs: 1
  learning_rate: 3.0e-3
  gamma: 0.99
  policy_kwargs: {hidden_size: 64, optimizer_class: rmsprop, optimizer_kwargs: {alpha: 0.97, eps: 1.0e-6}}
  # the teacher acts with probability 1 / (1 + exp(epoch - 6000)) of 8001 epochs, and is imitated throughout
  teacher_prob: {sigmoid: [0.75, 1.25e-4]}
  imitation_coef: 0.5
  # 0.01 per element summed (authors) = 0.64 on the mean of our 8 x 8 targets; ours are normalised positions and
  # one-hot directions, theirs raw cells (0-10) and dir+1, so their loss is larger at the same weight
  vector_coef: 0.64
  grid_coef: 0.0
  env_kwargs: {}
