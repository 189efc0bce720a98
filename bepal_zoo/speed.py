"""Training speed: env-steps/s of the env alone, of rollouts (env + policy) and of full training.

    python -m bepal_zoo.speed                                  # pp-obstacles and tj-hard
    python -m bepal_zoo.speed --envs pp-moving --n-envs 128 --num-threads 1
    python -m bepal_zoo.speed --envs rware --n-envs 64 --n-steps 50 --teacher   # the warm-up phase
    python -m bepal_zoo.speed --envs grf-3v1 --n-envs 16 --n-epochs 4 --batch-size 8 --num-threads 1 --repeats 3
    python -m bepal_zoo.speed --envs pp-obstacles --n-envs 128 --n-epochs 4 --num-threads 1 --workers 1 2
    python -m bepal_zoo.speed --envs grf-3v1 --n-envs 32 --n-steps 80 --n-epochs 4 --batch-size 16 \
        --num-threads 1 --workers 2 --env-kwargs n_workers:1   # each worker steps its engines in-process

Full training is ``BEPAL.learn`` (rollout + update) with TarMAC and every belief decoder the env supports
(vector, and the grid on Predator-Prey, its loss on every ``--grid-every``-th step), one update per
rollout by default (the authors' REINFORCE form; ``--n-epochs 4`` times PPO with 4 minibatches, or minibatches
of ``--batch-size`` games). Hidden size: 64 on
Predator-Prey and Robotic Warehouse, 128 on Traffic Junction unless ``--hidden-size`` is given. ``--teacher``
lets the env's teacher act in every game and adds the imitation loss (the warm-up phase of Robotic Warehouse).
``--repeats R`` measures the three R times, interleaved, and prints the medians and training / env only (for
engine-bound envs like GRF, how close training comes to what the engine alone can do; timings on a shared
machine drift, and interleaving spreads the drift over all three).
``--profile-update ROWS`` prints, per env, torch.profiler's ROWS op kinds that took most of one update's time.
``--workers 1 2`` then times full training with that many data-parallel workers (``torch.distributed``, gloo
on loopback, ``--num-threads`` each), the games and minibatches of ``--n-envs`` / ``--batch-size`` split
over them as ``torchrun ... bepal_zoo.train`` does (``--scaling weak``: each worker gets ``--n-envs`` games, the
global batch grows with the workers), and prints the global env-steps/s and the speed-up.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch.distributed as dist
import torch.multiprocessing as mp

from bepal_envs import get_spec, list_envs, make_vec_env
from bepal_envs.traffic_junction import TrafficJunction
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common import distributed
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.cli_args import env_id_type, parse_key_values, positive_int, run_command
from bepal_zoo.cli import command_name
from bepal_zoo.presets import belief_env_kwargs


def make_model(
    env_id: str,
    n_envs: int,
    hidden_size: int | None,
    grid_every: int,
    comm: str,
    n_epochs: int = 1,
    seed: int = 0,
    n_steps: int | None = None,
    teacher: bool = False,
    batch_size: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    comm_kwargs: dict[str, Any] | None = None,
) -> BEPAL:
    game = get_spec(env_id).game
    hidden = hidden_size or (128 if game is TrafficJunction else 64)
    if teacher and not game.has_teacher:
        raise ValueError(f"--teacher: {env_id} has no teacher (Robotic Warehouse ids have one)")
    kwargs: dict[str, Any] = {
        "teacher_prob": 1.0 if teacher else 0.0,
        "imitation_coef": 0.5 if teacher else 0.0,
        "aux_coef": 1.0,
        "vector_coef": 1.0,
        "grid_coef": 1.0 if game.has_belief_grid else 0.0,
        "grid_every": grid_every,
        "n_epochs": n_epochs,
        "batch_size": None if n_epochs == 1 else batch_size or max(n_envs // 4, 1),
        "clip_range": None if n_epochs == 1 else 0.2,
        "policy_kwargs": {"hidden_size": hidden, "comm": comm, "comm_kwargs": comm_kwargs or {}},
    }
    env = make_vec_env(env_id, n_envs, seed=seed, **belief_env_kwargs(env_id, env_kwargs or {}, kwargs))
    return BEPAL("TarMACPolicy", env, n_steps=n_steps or env.game.max_steps, seed=seed, **kwargs)


def env_speed(model: BEPAL, steps: int) -> float:
    env: Any = model.get_env()
    n_envs, n_agents, n_actions = env.num_envs, model.policy.n_agents, model.policy.n_actions
    actions = np.random.default_rng(0).integers(0, n_actions, size=(steps, n_envs, n_agents))
    env.reset()
    start = time.perf_counter()
    teacher = model.teacher_prob != 0
    for t in range(steps):
        env.step(actions[t])
        env.get_extras(teacher=teacher)
    return steps * n_envs / (time.perf_counter() - start)


def rollout_speed(model: BEPAL, iterations: int) -> float:
    model.learn(1)  # sets up the logger, env and recurrent state
    buffer = model.rollout_buffer
    start = time.perf_counter()
    for _ in range(iterations):
        model.collect_rollouts(model.env, model._init_callback(None), buffer, model.n_steps)  # type: ignore[arg-type]
    return iterations * model.n_steps * model.n_envs / (time.perf_counter() - start)


def training_speed(model: BEPAL, iterations: int) -> float:
    """Env-steps/s of ``BEPAL.learn``; with data-parallel workers, of all of them together (call it on each)."""
    rollout = model.n_steps * model.n_envs * distributed.world_size()  # learn counts every worker's steps
    model.learn(rollout)  # warm-up iteration
    distributed.barrier()
    start = time.perf_counter()
    model.learn(iterations * rollout, reset_num_timesteps=False)
    distributed.barrier()
    return iterations * rollout / (time.perf_counter() - start)


def profile_update(model: BEPAL, rows: int) -> str:
    """torch.profiler's table of the ``rows`` op kinds that took the most time (self CPU) in one update of
    ``model`` (after a rollout), and the update's wall time."""
    from torch.profiler import ProfilerActivity, profile

    model.learn(model.n_steps * model.n_envs)  # a rollout in the buffer and the logger set up
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        start = time.perf_counter()
        model.train()
        seconds = time.perf_counter() - start
    table = prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=rows, max_name_column_width=44)
    return (
        f"one update ({model.n_steps * model.n_envs:,} env-steps, {model.n_epochs} epochs): {seconds:.2f} s profiled\n{table}"
    )


def _training_worker(rank: int, workers: int, port: int, args: argparse.Namespace, env_id: str, queue: Any) -> None:
    """One data-parallel worker: its share of the games, the same model, timed over the same updates."""
    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=workers)
    try:
        set_num_threads(args.num_threads)
        n_envs, batch_size = args.n_envs, args.batch_size
        if args.scaling == "strong":  # the global batch of one process, split as bepal_zoo.train splits it
            n_envs = distributed.split_over_workers(n_envs, "--n-envs")
            batch_size = None if batch_size is None else distributed.split_over_workers(batch_size, "--batch-size")
        model = make_model(
            env_id,
            n_envs,
            args.hidden_size,
            args.grid_every,
            args.comm,
            args.n_epochs,
            seed=distributed.SEED_STRIDE * rank,
            n_steps=args.n_steps,
            batch_size=batch_size,
            env_kwargs=args.env_kwargs,
            comm_kwargs=args.comm_kwargs,
        )
        speed = training_speed(model, args.iterations)
        if rank == 0:
            queue.put(speed)
        model.get_env().close()  # type: ignore[union-attr]
    finally:
        dist.destroy_process_group()


def distributed_training_speed(args: argparse.Namespace, env_id: str, workers: int) -> float:
    """Global env-steps/s of ``workers`` data-parallel worker processes training together."""
    queue = mp.get_context("spawn").SimpleQueue()
    port = distributed.free_local_port()
    mp.spawn(_training_worker, args=(workers, port, args, env_id, queue), nprocs=workers, join=True)
    return float(queue.get())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--envs", nargs="+", type=env_id_type, default=["pp-obstacles", "tj-hard"], metavar="ID", help=", ".join(list_envs())
    )
    parser.add_argument("--n-envs", type=positive_int, default=256, help="games per batch")
    parser.add_argument("--num-threads", type=positive_int, default=2, help="torch and BLAS threads")
    parser.add_argument("--hidden-size", type=int, default=None)
    parser.add_argument("--grid-every", type=int, default=8, help="grid belief loss on every k-th step")
    parser.add_argument("--comm", default="tarmac", choices=["tarmac", "magic", "ic3net", "commnet", "none"])
    parser.add_argument("--n-epochs", type=int, default=1, help="1: one update per rollout (A2C form); >1: PPO, 4 minibatches")
    parser.add_argument("--batch-size", type=int, default=None, help="games per PPO minibatch (default: a quarter)")
    parser.add_argument("--iterations", type=positive_int, default=3, help="rollout/update iterations to time")
    parser.add_argument("--n-steps", type=int, default=None, help="steps per rollout (default: the episode length)")
    parser.add_argument("--teacher", action="store_true", help="the env's teacher acts and is imitated (warm-up)")
    parser.add_argument("--repeats", type=positive_int, default=1, help="interleaved measurements; medians are printed")
    parser.add_argument(
        "--comm-kwargs",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="communication block settings (graph:complete for MAGIC)",
    )
    parser.add_argument(
        "--profile-update", type=int, default=0, metavar="ROWS", help="also print the ROWS costliest op kinds of one update"
    )
    parser.add_argument(
        "--workers", type=positive_int, nargs="+", default=[], metavar="P", help="also time P data-parallel workers"
    )
    parser.add_argument(
        "--scaling",
        default="strong",
        choices=["strong", "weak"],
        help="--workers: split --n-envs/--batch-size over the workers (strong) or give each worker that many (weak)",
    )
    parser.add_argument(
        "--env-kwargs", nargs="+", default=[], metavar="KEY:VALUE", help="env parameters (e.g. n_workers:1 for GRF)"
    )
    args = parser.parse_args(argv)
    args.env_kwargs = parse_key_values(args.env_kwargs, "--env-kwargs")
    args.comm_kwargs = parse_key_values(args.comm_kwargs, "--comm-kwargs")
    set_num_threads(args.num_threads)
    print(
        f"B={args.n_envs} threads={args.num_threads} comm={args.comm} grid_every={args.grid_every} "
        f"n_epochs={args.n_epochs} teacher={args.teacher}"
    )
    print(f"{'env':<16}{'env only':>12}{'rollout':>12}{'training':>12}{'train/env':>11}   (env-steps/s)")
    for env_id in args.envs:
        model = make_model(
            env_id,
            args.n_envs,
            args.hidden_size,
            args.grid_every,
            args.comm,
            args.n_epochs,
            n_steps=args.n_steps,
            teacher=args.teacher,
            batch_size=args.batch_size,
            env_kwargs=args.env_kwargs,
            comm_kwargs=args.comm_kwargs,
        )
        runs = []
        for _ in range(args.repeats):
            runs.append(
                (
                    env_speed(model, model.n_steps * args.iterations),
                    rollout_speed(model, args.iterations),
                    training_speed(model, args.iterations),
                )
            )
        env_only, rollout, training = np.median(np.array(runs), axis=0)
        ratio = np.median([run[2] / run[0] for run in runs])
        print(f"{env_id:<16}{env_only:>12,.0f}{rollout:>12,.0f}{training:>12,.0f}{ratio:>11.2f}", flush=True)
        if args.profile_update:
            print(profile_update(model, args.profile_update), flush=True)
        model.get_env().close()  # type: ignore[union-attr]
    if args.workers:
        print(f"\n{'env':<16}{'workers':>8}{'training':>12}{'speed-up':>10}   (global env-steps/s, medians)")
    for env_id in args.envs if args.workers else []:
        speeds: dict[int, list[float]] = {p: [] for p in args.workers}
        for _ in range(args.repeats):  # interleaved, like the table above
            for workers in args.workers:
                speeds[workers].append(distributed_training_speed(args, env_id, workers))
        base = np.median(speeds[args.workers[0]])
        for workers, values in speeds.items():
            speed = np.median(values)
            print(f"{env_id:<16}{workers:>8}{speed:>12,.0f}{speed / base:>9.2f}x", flush=True)


if __name__ == "__main__":
    run_command(main)
