aux_coef: 1.0
batch_size: 32
bptt_len: 10
clip_range: 0.2
curriculum: null
ent_coef: 0.03
gae_lambda: 0.95
gamma: 0.99
grid_coef: 0.0
learning_rate: 0.001
max_grad_norm: 0.5
n_envs: 128
n_epochs: 4
n_steps: 80
n_timesteps: 5000000
num_threads: 1
policy_kwargs:
  comm_kwargs:
    gat_bias: true
    graph: complete
  gate: false
  hidden_size: 128
seed: 1
vector_coef: 1.0
vf_coef: 0.01
