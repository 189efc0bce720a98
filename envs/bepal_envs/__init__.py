"""bepal_envs: batched multi-agent grid environments for communication-based MARL.

Depends on numpy, gymnasium, pettingzoo and threadpoolctl only (never torch, never bepal_zoo); the warehouse
and football ids also need rware and gfootball.

>>> from bepal_envs import make_env, make_vec_env, list_envs
>>> env = make_env("pp-moving")                  # PettingZoo ParallelEnv, one game
>>> venv = make_vec_env("pp-moving", n_envs=64)  # TeamVecEnv, 64 games stepped at once
"""

from __future__ import annotations

from typing import Any

from bepal_envs.core import BatchedGame
from bepal_envs.from_parallel import from_parallel_env, register_parallel_env
from bepal_envs.parallel_env import TeamParallelEnv
from bepal_envs.registry import ENV_SPECS, get_spec, list_envs, make_game, register_env
from bepal_envs.vec_env import TeamVecEnv, register_with_sb3

__version__ = "0.1.0"

__all__ = [
    "ENV_SPECS",
    "BatchedGame",
    "TeamParallelEnv",
    "TeamVecEnv",
    "from_parallel_env",
    "get_spec",
    "list_envs",
    "make_env",
    "make_game",
    "make_vec_env",
    "register_env",
    "register_parallel_env",
]


def make_env(env_id: str, render_mode: str | None = None, **overrides: Any) -> TeamParallelEnv:
    """One game of ``env_id`` as a PettingZoo ``ParallelEnv``; ``overrides`` replace config fields.

    Seed it with ``env.reset(seed=...)``.
    """
    return TeamParallelEnv(make_game(env_id, 1, **overrides), env_id, render_mode=render_mode)


def make_vec_env(
    env_id: str, n_envs: int, seed: int | None = None, render_mode: str | None = None, **overrides: Any
) -> TeamVecEnv:
    """``n_envs`` games of ``env_id`` stepped together, with the team-batched shapes of :class:`TeamVecEnv`.

    :param seed: seeds the single generator shared by the games (same seed -> same games)
    :param overrides: config fields to replace, e.g. ``belief_grid=True`` or ``n_obstacles=5``
    """
    return TeamVecEnv(make_game(env_id, n_envs, seed=seed, **overrides), env_id, render_mode=render_mode)


register_with_sb3()
