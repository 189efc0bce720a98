aux_coef: 1.0
batch_size: null
bootstrap_time_limits: false
bptt_len: 10
clip_range: null
ent_coef: 0.0
env_kwargs:
  belief_grid: true
  obs_encoding: ic3net
gae_lambda: 1.0
gamma: 1.0
grid_coef: 0.6
grid_every: 1
learning_rate: 0.001
max_grad_norm: null
n_envs: 13
n_epochs: 1
n_steps: 40
n_timesteps: 5000000
normalize_advantage: false
num_threads: 1
policy_kwargs:
  comm_kwargs:
    authors_masking: true
  hidden_size: 64
  optimizer_class: rmsprop
  optimizer_kwargs:
    alpha: 0.97
    eps: 1.0e-06
seed: 3
vector_coef: 12.0
vf_coef: 0.01
