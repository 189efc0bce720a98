"""Evaluation of team policies on a TeamVecEnv: team return, length and the env's episode metrics."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch as th

from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.type_aliases import StepOutput


#: settings of the training run that the eval envs keep: they fix the observation the model reads
SENSOR_FIELDS = ("vision", "obs_encoding")
#: how reports name the two results every env has beside its own metrics
METRIC_NAMES = {"r": "r (team return)", "l": "l (length)"}


def check_obs(model: Any, env: Any, label: str, eval_env: str, hint: str = "") -> None:
    """Fail unless ``env``'s observation ``(N, obs_dim)`` is the model's input, naming both sizes; ``hint``
    ends the message (how the caller's command sets the env's fields)."""
    expected, got = tuple(model.observation_space.shape or ()), tuple(env.observation_space.shape)
    if expected != got:
        config = env.game.config
        sensor = ", ".join(f"{key} {getattr(config, key)!r}" for key in SENSOR_FIELDS if hasattr(config, key))
        raise ValueError(
            f"{label} reads observations of {expected[0]} agents x {expected[1]} dims, but {eval_env} "
            f"({sensor}) gives {got[0]} agents x {got[1]} dims: the sizes must match (obs_encoding 'compact' "
            f"does not depend on the grid{hint})"
        )


def play_team_policy(
    policy: CommActorCriticPolicy,
    env: Any,
    obs: np.ndarray,
    deterministic: bool = False,
    before_step: Callable[[np.ndarray, StepOutput, dict[str, Any], np.ndarray], None] | None = None,
) -> Iterator[tuple[np.ndarray, list[dict[str, Any]]]]:
    """Play ``policy`` on ``env`` from the freshly reset observation ``obs``, one step per iteration, forever:
    the one play loop (evaluations, ``enjoy``, the belief analyses).

    :param obs: what ``env.reset()`` returned (the caller resets, so it can look at the first state)
    :param before_step: called with ``(obs, out, extras, starts)`` once the policy has acted and before the env
        steps, while ``env`` still shows the state the actions were chosen in (what the analyses record)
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
        if before_step is not None:
            before_step(obs, out, extras, starts)
        obs, _, dones, infos = env.step(out.actions.cpu().numpy())
        extras = env.get_extras(belief_grid=False)
        state = out.state
        starts = dones[:, None] | extras.get("agent_starts", np.zeros_like(extras["alive"]))
        yield dones, infos


class EpisodeQuota:
    """Collects ``n_episodes`` finished episodes, each game its share (``n_episodes / n_envs``, as SB3's
    ``evaluate_policy``): taking the first episodes to finish, whichever game they come from, would favour
    short episodes."""

    def __init__(self, n_episodes: int, n_envs: int) -> None:
        if n_episodes < 1:
            raise ValueError(f"n_eval_episodes must be >= 1, got {n_episodes}")
        self.targets = np.array([(n_episodes + i) // n_envs for i in range(n_envs)])
        self.counts = np.zeros(n_envs, dtype=int)
        self.values: dict[str, list[float]] = {}

    def add(self, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
        for i in np.flatnonzero(dones & (self.counts < self.targets)):
            for key, value in infos[i]["episode"].items():
                self.values.setdefault(key, []).append(value)
            self.counts[i] += 1

    @property
    def finished(self) -> int:
        return int(self.counts.sum())

    @property
    def full(self) -> bool:
        return bool((self.counts >= self.targets).all())

    def results(self) -> dict[str, np.ndarray]:
        """``{"r": team returns, "l": lengths, <metric>: values}``, in the order the episodes finished."""
        return {key: np.asarray(values, dtype=np.float64) for key, values in self.values.items()}


def evaluate_team_policy(
    policy: CommActorCriticPolicy, env: Any, n_eval_episodes: int = 64, deterministic: bool = False
) -> dict[str, np.ndarray]:
    """Play ``n_eval_episodes`` episodes (all games of ``env`` in parallel, each its share: :class:`EpisodeQuota`).

    :return: ``{"r": team returns, "l": lengths, <metric>: values}``, each of length ``n_eval_episodes``,
        taken in the order the episodes finished
    """
    quota = EpisodeQuota(n_eval_episodes, env.num_envs)
    for dones, infos in play_team_policy(policy, env, env.reset(), deterministic):
        quota.add(dones, infos)
        if quota.full:
            break
    return quota.results()
