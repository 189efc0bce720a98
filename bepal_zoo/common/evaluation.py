"""Evaluation of team policies on a TeamVecEnv: team return, length and the env's episode metrics."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import torch as th

from bepal_zoo.bepal.policies import CommActorCriticPolicy


def play_team_policy(
    policy: CommActorCriticPolicy, env: Any, obs: np.ndarray, deterministic: bool = False
) -> Iterator[tuple[np.ndarray, list[dict[str, Any]]]]:
    """Play ``policy`` on ``env`` from the freshly reset observation ``obs``, one step per iteration, forever.

    :param obs: what ``env.reset()`` returned (the caller resets, so it can look at the first state)
    :return: an iterator of ``(dones (B,), infos)`` after every step; finished games' ``infos[i]["episode"]``
        holds the episode's ``r``, ``l`` and metrics (the env resets them at once)
    """
    policy.set_training_mode(False)
    device = policy.device
    state = policy.initial_state(env.num_envs)
    starts = np.ones((env.num_envs, policy.n_agents), dtype=bool)
    extras = env.get_extras(belief_grid=False)
    while True:
        out = policy.act(
            th.as_tensor(obs, dtype=th.float32, device=device),
            state,
            th.as_tensor(starts, device=device),
            th.as_tensor(extras["alive"], device=device),
            deterministic=deterministic,
        )
        obs, _, dones, infos = env.step(out.actions.cpu().numpy())
        extras = env.get_extras(belief_grid=False)
        state = out.state
        starts = dones[:, None] | extras.get("agent_starts", np.zeros_like(extras["alive"]))
        yield dones, infos


def evaluate_team_policy(
    policy: CommActorCriticPolicy, env: Any, n_eval_episodes: int = 64, deterministic: bool = False
) -> dict[str, np.ndarray]:
    """Play ``n_eval_episodes`` episodes (all games of ``env`` in parallel) and report per-episode results.

    Every game plays its share of the episodes (``n_eval_episodes / num_envs``, as SB3's ``evaluate_policy``):
    counting the first episodes to finish, whichever game they come from, would favour short episodes.

    :return: ``{"r": team returns, "l": lengths, <metric>: values}``, each of length ``n_eval_episodes``,
        taken in the order the episodes finished
    """
    if n_eval_episodes < 1:
        raise ValueError(f"n_eval_episodes must be >= 1, got {n_eval_episodes}")
    n_envs = env.num_envs
    targets = np.array([(n_eval_episodes + i) // n_envs for i in range(n_envs)])
    counts = np.zeros(n_envs, dtype=int)
    results: dict[str, list[float]] = {}
    for dones, infos in play_team_policy(policy, env, env.reset(), deterministic):
        for i in np.flatnonzero(dones & (counts < targets)):
            for key, value in infos[i]["episode"].items():
                results.setdefault(key, []).append(value)
            counts[i] += 1
        if (counts >= targets).all():
            break
    return {key: np.asarray(values, dtype=np.float64) for key, values in results.items()}
