"""Per-minibatch timing of P lockstep data-parallel workers on pp-obstacles: pass compute, all-reduce + wait, rollouts.

    python docs/results/data-parallel/lockstep_timing.py WORKERS GAMES_PER_WORKER MINIBATCH_GAMES   # e.g. 2 64 16

Each worker trains 3 rollouts/updates (after one warm-up) and records, per minibatch, the time from the
previous all-reduce to the next one (the pass: forward, backward, optimizer step) and the time inside
``average_gradients`` (the all-reduce and the wait for the slower worker).
"""

import sys
import time

import numpy as np
import torch.distributed as dist
import torch.multiprocessing as mp

import bepal_zoo.bepal.bepal as bepal_module
from bepal_zoo import speed
from bepal_zoo.common import distributed
from bepal_zoo.common.threads import set_num_threads


def worker(rank: int, workers: int, port: int, n_envs: int, batch: int, out) -> None:
    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=workers)
    set_num_threads(1)
    model = speed.make_model("pp-obstacles", n_envs, None, 8, "tarmac", 4, seed=1000 * rank, batch_size=batch)
    passes, rollouts, last = [], [], [time.perf_counter()]
    average = distributed.average_gradients

    def timed_average(params) -> None:
        start = time.perf_counter()
        average(params)
        passes.append((start - last[0], time.perf_counter() - start))
        last[0] = time.perf_counter()

    bepal_module.average_gradients = timed_average
    train, collect = model.train, model.collect_rollouts

    def timed_train() -> None:
        last[0] = time.perf_counter()
        train()

    def timed_collect(*args, **kwargs):
        start = time.perf_counter()
        result = collect(*args, **kwargs)
        rollouts.append(time.perf_counter() - start)
        return result

    model.train, model.collect_rollouts = timed_train, timed_collect
    rollout = model.n_steps * model.n_envs * workers
    model.learn(rollout)  # warm-up
    passes.clear()
    rollouts.clear()
    dist.barrier()
    start = time.perf_counter()
    model.learn(3 * rollout, reset_num_timesteps=False)
    dist.barrier()
    out.put((rank, time.perf_counter() - start, passes, rollouts))
    dist.destroy_process_group()


if __name__ == "__main__":
    workers, n_envs, batch = (int(a) for a in sys.argv[1:4])
    queue = mp.get_context("spawn").SimpleQueue()
    mp.spawn(worker, args=(workers, distributed.free_local_port(), n_envs, batch, queue), nprocs=workers, join=True)
    for rank, total, passes, rollouts in sorted(queue.get() for _ in range(workers)):
        compute, reduce = np.array(passes).T
        print(
            f"rank {rank}: total {total:.2f} s, {len(compute)} passes, compute {compute.sum():.2f} s "
            f"(mean {compute.mean() * 1000:.0f} ms, sd {compute.std() * 1000:.0f}), all-reduce + wait {reduce.sum():.2f} s, "
            f"rollouts {np.round(rollouts, 3).tolist()} s"
        )
