"""Dense (every car slot) against sparse (cars in the system) training speed, in one process, interleaved."""

import math, sys, time
from bepal_zoo.common.threads import set_num_threads

threads, env, comm, epochs, gas = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4]), float(sys.argv[5])
set_num_threads(threads)
import torch as th
from bepal_zoo.speed import make_model
from bepal_zoo.common.policies import CommActorCriticPolicy

model = make_model(env, 128, None, 8, comm, epochs, batch_size=32)
if gas > 0:  # a policy that gases with probability `gas` (a trained one mostly does): fewer cars in the system
    with th.no_grad():
        model.policy.action_net.bias[0] += math.log(gas / (1 - gas))
r = model.n_steps * 128
model.learn(r)
out = {True: [], False: []}
for rep in range(2):
    for dense in (True, False):
        CommActorCriticPolicy.compute_absent_agents = dense
        t = time.perf_counter()
        model.learn(r, reset_num_timesteps=False)
        out[dense].append(r / (time.perf_counter() - t))
alive = model.rollout_buffer.alive.mean()
d, s = max(out[True]), max(out[False])
print(
    f"threads={threads} {env} {comm} n_epochs={epochs} gas_bias={gas} in play {alive:.2f}: dense {d:.0f} sparse {s:.0f} env-steps/s (best of 2) -> {s / d:.2f}x",
    flush=True,
)
