"""Process-parallel stepping: the games of a batched simulator split over worker processes.

Games whose rules run in Python per game (Robotic Warehouse wraps the ``rware`` package) use one core
each however they are batched; :class:`SubprocGame` splits the ``B`` games into ``n_workers`` chunks, each
a game of the same class in its own process, and concatenates what they return. Every call goes to all
workers at once, so the workers step in parallel.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import traceback
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from bepal_envs.core import BatchedGame


def _worker(remote: Connection, parent: Connection, game_cls: type[BatchedGame], config: Any, n_envs: int, seed: Any) -> None:
    parent.close()
    threadpool_limits(limits=1, user_api="blas")  # a worker has one core; BLAS's spinning threads would take others'
    game = game_cls(config, n_envs, seed)
    while True:
        method, args, kwargs = remote.recv()
        if method == "close":
            remote.close()
            return
        try:
            result = getattr(game, method)(*args, **kwargs)
            if method in ("step", "reset", "seed", "set_param"):
                result = (result, game.t)
            remote.send(("ok", result))
        except Exception:  # the main process re-raises it with the worker's traceback
            remote.send(("error", traceback.format_exc()))


def _concat(parts: list[Any]) -> Any:
    first = parts[0]
    if isinstance(first, np.ndarray):
        return np.concatenate(parts)
    if isinstance(first, dict):
        return {key: _concat([part[key] for part in parts]) for key in first}
    if isinstance(first, tuple):
        return tuple(_concat(list(items)) for items in zip(*parts, strict=True))
    return first


class SubprocGame(BatchedGame):
    """``n_envs`` games of ``game_cls`` stepped by ``n_workers`` processes (``config.n_workers`` of them).

    :param game_cls: the batched simulator class
    :param config: its config; each worker gets a copy with ``n_workers=1``
    :param n_envs: games in all (split as evenly as possible)
    :param seed: seeds the workers' generators (one independent stream per worker)
    """

    def __init__(self, game_cls: type[BatchedGame], config: Any, n_envs: int, seed: int | None = None) -> None:
        super().__init__(config, n_envs, seed)
        n_workers = min(config.n_workers, n_envs)
        self.sizes = [len(chunk) for chunk in np.array_split(np.arange(n_envs), n_workers)]
        self.offsets = np.cumsum([0, *self.sizes])
        for name in ("agent_name", "noop_action", "metric_names", "score", "vector_target", "has_teacher", "has_belief_grid"):
            setattr(self, name, getattr(game_cls, name))
        worker_config = dataclasses.replace(config, n_workers=1)
        context = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
        self.remotes, self.processes = [], []
        for size, worker_seed in zip(self.sizes, self._worker_seeds(seed), strict=True):
            remote, work_remote = context.Pipe()
            process = context.Process(  # type: ignore[attr-defined]
                target=_worker, args=(work_remote, remote, game_cls, worker_config, size, worker_seed), daemon=True
            )
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        self.closed = False
        for name in ("n_agents", "n_actions", "obs_dim", "max_steps"):
            setattr(self, name, self._call_one(0, "__getattribute__", name))

    def _worker_seeds(self, seed: int | None) -> list[Any]:
        if seed is None:
            return [None] * len(self.sizes)
        return list(np.random.SeedSequence(seed).spawn(len(self.sizes)))

    # ------------------------------------------------------------------------------------------ calls
    def _receive(self, remote: Connection) -> Any:
        status, result = remote.recv()
        if status == "error":
            raise RuntimeError(f"An environment worker failed:\n{result}")
        return result

    def _call(self, method: str, per_worker: list[tuple] | None = None, **kwargs: Any) -> list[Any]:
        for i, remote in enumerate(self.remotes):
            remote.send((method, per_worker[i] if per_worker else (), kwargs))
        return [self._receive(remote) for remote in self.remotes]

    def _call_one(self, worker: int, method: str, *args: Any) -> Any:
        self.remotes[worker].send((method, args, {}))
        return self._receive(self.remotes[worker])

    def _split(self, array: np.ndarray) -> list[tuple]:
        return [(array[a:b],) for a, b in zip(self.offsets[:-1], self.offsets[1:], strict=True)]

    def _with_time(self, results: list[Any]) -> list[Any]:
        self.t = np.concatenate([t for _, t in results])
        return [value for value, _ in results]

    # -------------------------------------------------------------------------------- BatchedGame API
    def seed(self, seed: int | None) -> None:
        self._with_time(self._call("seed", [(s,) for s in self._worker_seeds(seed)]))

    def set_param(self, name: str, value: Any) -> None:
        super().set_param(name, value)
        self._with_time(self._call("set_param", [(name, value)] * len(self.remotes)))

    def reset(self, mask: np.ndarray | None = None) -> None:
        mask = np.ones(self.n_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self._with_time(self._call("reset", self._split(mask)))

    def _reset_games(self, idx: np.ndarray) -> None:  # pragma: no cover - reset() is forwarded whole
        raise NotImplementedError

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        actions = self.check_actions(actions)
        return _concat(self._with_time(self._call("step", self._split(actions))))

    def observe(self) -> np.ndarray:
        return _concat(self._call("observe"))

    def alive(self) -> np.ndarray:
        return _concat(self._call("alive"))

    def extras(self, belief_grid: bool = True, teacher: bool = False) -> dict[str, np.ndarray]:
        return _concat(self._call("extras", belief_grid=belief_grid, teacher=teacher))

    def episode_metrics(self) -> dict[str, np.ndarray]:
        return _concat(self._call("episode_metrics"))

    def _locate(self, index: int) -> tuple[int, int]:
        worker = int(np.searchsorted(self.offsets, index, side="right") - 1)
        return worker, index - int(self.offsets[worker])

    def render_ansi(self, index: int) -> str:
        worker, local = self._locate(index)
        return self._call_one(worker, "render_ansi", local)

    def render_rgb(self, index: int) -> np.ndarray:
        worker, local = self._locate(index)
        return self._call_one(worker, "render_rgb", local)

    def close(self) -> None:
        if self.closed:
            return
        for remote in self.remotes:
            remote.send(("close", (), {}))
        for process in self.processes:
            process.join(timeout=5)
        self.closed = True

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # the pipes may already be gone at interpreter exit
            pass
