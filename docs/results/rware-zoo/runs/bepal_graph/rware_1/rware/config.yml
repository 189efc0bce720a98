aux_coef: 1.0
batch_size: 16
bptt_len: 10
clip_range: 0.2
ent_coef: 0.01
env_kwargs:
  n_workers: 1
gae_lambda: 0.95
gamma: 0.99
grid_coef: 0.0
imitate_own_steps: true
imitation_coef: 5.0
learning_rate: 0.001
max_grad_norm: 0.5
n_envs: 64
n_epochs: 4
n_steps: 50
n_timesteps: 4000000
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
teacher_policy_gradient: false
teacher_prob: 0.5
teacher_steps: 1500000
vector_coef: 1.0
vf_coef: 0.01
