"""Training speed with every car slot through the networks (dense) against the cars in the system only (sparse).

    python docs/results/tj-sparse-speed/dense_vs_sparse.py THREADS ENV COMM N_EPOCHS GAS_PROB
    python docs/results/tj-sparse-speed/dense_vs_sparse.py 2 tj-hard tarmac 4 0.9

One model (the speed benchmark's: B=128, a rollout per episode, minibatches of 32 games with N_EPOCHS > 1),
one process, the two paths interleaved, best of 2 iterations each. GAS_PROB > 0 starts from a policy that
gasses with that probability, as trained agents mostly do, so fewer cars stay in the system.
"""

from __future__ import annotations

import math
import sys
import time

import torch as th

from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.speed import make_model

N_ENVS = 128


def main(threads: int, env_id: str, comm: str, n_epochs: int, gas_prob: float) -> None:
    set_num_threads(threads)
    model = make_model(env_id, N_ENVS, None, 8, comm, n_epochs, batch_size=N_ENVS // 4)
    if gas_prob > 0:
        with th.no_grad():
            model.policy.action_net.bias[0] += math.log(gas_prob / (1 - gas_prob))  # action 0 is GAS
    rollout = model.n_steps * N_ENVS
    model.learn(rollout)  # warm-up
    speeds: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(2):
        for dense in (True, False):
            CommActorCriticPolicy.compute_absent_agents = dense
            start = time.perf_counter()
            model.learn(rollout, reset_num_timesteps=False)
            speeds[dense].append(rollout / (time.perf_counter() - start))
    dense_speed, sparse_speed = max(speeds[True]), max(speeds[False])
    print(
        f"threads={threads} {env_id} {comm} n_epochs={n_epochs} gas_prob={gas_prob} "
        f"in play {model.rollout_buffer.alive.mean():.2f}: dense {dense_speed:.0f}, sparse {sparse_speed:.0f} "
        f"env-steps/s -> {sparse_speed / dense_speed:.2f}x"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4]), float(sys.argv[5]))
