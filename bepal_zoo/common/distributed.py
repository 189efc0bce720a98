"""Data-parallel training with ``torch.distributed``: worker identity, parameter sync, gradient averaging.

``torchrun --nproc-per-node P [--nnodes M --rdzv-endpoint HOST:PORT] -m bepal_zoo.train ...`` starts P x M
workers. Each steps its own games, computes the update on its own rollout, and the gradients of every
minibatch are averaged with one all-reduce, so all workers hold identical parameters after each update
(the workers start from rank 0's parameters and apply the same averaged gradients with the same optimizer).

The batch settings keep their meaning: ``n_envs`` and ``batch_size`` count the games of all workers
together and are split evenly, so P workers make the same updates per env step as one process. (IC3Net's
``--nprocesses`` instead runs ``batch_size`` steps per process, so its update grows with the processes; on
``pp-obstacles`` that kind of scaling, 128 games per worker, learned clearly slower per env step:
``docs/results/data-parallel``.) Rank 0 alone writes the run folder.

Outside ``torchrun`` (no ``WORLD_SIZE`` in the environment) every function here is a cheap no-op.
"""

from __future__ import annotations

import datetime
import os
import socket
from collections.abc import Iterable
from typing import Any

import torch as th
import torch.distributed as dist

# Rank r plays with seed + SEED_STRIDE * r: distinct games per worker, and rank 0 plays as a single process.
SEED_STRIDE = 1_000


def launched_by_torchrun() -> bool:
    return int(os.environ.get("WORLD_SIZE", "1")) > 1


def init_distributed(timeout_minutes: float = 60.0) -> bool:
    """Join the process group ``torchrun`` describes (env://); gloo on CPU, nccl where CUDA exists.

    The timeout covers rank 0's evaluations and checkpoints, during which the other workers wait at their
    next all-reduce. Returns whether this call created the group (the caller then shuts it down).
    """
    if dist.is_initialized() or not launched_by_torchrun():
        return False
    backend = "nccl" if th.cuda.is_available() else "gloo"
    dist.init_process_group(backend, timeout=datetime.timedelta(minutes=timeout_minutes))
    return True


def free_local_port() -> int:
    """A free TCP port on loopback, for a process group of local workers (benchmarks, tests)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def barrier() -> None:
    if dist.is_initialized():
        dist.barrier()


def shutdown_distributed() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()


def world_size() -> int:
    return dist.get_world_size() if dist.is_initialized() else 1


def rank() -> int:
    return dist.get_rank() if dist.is_initialized() else 0


def is_main_process() -> bool:
    return rank() == 0


def worker_seed(seed: int | None) -> int | None:
    return None if seed is None else seed + SEED_STRIDE * rank()


def split_over_workers(total: int, name: str) -> int:
    """This worker's share of a global count (games, minibatch games); it must divide evenly."""
    workers = world_size()
    if total % workers:
        raise ValueError(f"{name}={total} does not split over {workers} workers: use a multiple of {workers}")
    return total // workers


def broadcast_parameters(module: th.nn.Module) -> None:
    """Every worker takes rank 0's parameters and buffers (a fresh model starts from one initialisation)."""
    if world_size() == 1:
        return
    with th.no_grad():
        for tensor in [*module.parameters(), *module.buffers()]:
            dist.broadcast(tensor.data, src=0)


def average_gradients(parameters: Iterable[th.nn.Parameter]) -> None:
    """Replace each gradient by its mean over the workers, in one all-reduce of a flat buffer.

    Parameters without a gradient on this worker (e.g. a decoder on steps without its target) take part as
    zeros, so every worker sends the same layout.
    """
    workers = world_size()
    if workers == 1:
        return
    params = [p for p in parameters if p.requires_grad]
    grads = [p.grad if p.grad is not None else th.zeros_like(p) for p in params]
    flat = th.cat([g.reshape(-1) for g in grads])
    dist.all_reduce(flat)
    flat /= workers
    offset = 0
    for param, grad in zip(params, grads, strict=True):
        n = grad.numel()
        param.grad = flat[offset : offset + n].view_as(grad)
        offset += n


def broadcast_object(value: Any = None) -> Any:
    """Rank 0's ``value`` on every worker (others pass anything); unchanged in a single process."""
    if world_size() == 1:
        return value
    box = [value if is_main_process() else None]
    dist.broadcast_object_list(box, src=0)
    return box[0]
