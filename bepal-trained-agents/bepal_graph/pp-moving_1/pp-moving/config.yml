aux_coef: 1.0
batch_size: 32
bptt_len: 10
clip_range: 0.2
ent_coef: 0.01
env_kwargs:
  belief_grid: true
gae_lambda: 0.95
gamma: 0.99
grid_coef: 0.05
grid_every: 8
learning_rate: 0.001
max_grad_norm: 0.5
n_envs: 128
n_epochs: 4
n_steps: 40
n_timesteps: 2000000
num_threads: 1
policy_kwargs:
  comm_kwargs:
    encoder_heads: 8
    encoder_size: 32
    gat_bias: true
    second_graph: true
    self_loops: false
  hidden_size: 128
seed: 1
vector_coef: 1.0
vf_coef: 0.01
