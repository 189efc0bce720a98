batch_size: 32
bptt_len: 5
clip_range: 0.2
ent_coef: 0.0288
gae_lambda: 0.98
gamma: 0.99
learning_rate: 0.000791
max_grad_norm: 0.5
n_envs: 128
n_epochs: 4
n_steps: 64
n_timesteps: 2000000
num_threads: 1
policy_kwargs:
  comm_kwargs:
    encoder_heads: 8
    encoder_size: 32
    gat_bias: true
    gat_heads: 8
    gat_hidden: 16
    second_graph: true
    self_loops: false
  hidden_size: 64
seed: 2
vf_coef: 0.0121
