"""Any PettingZoo ``ParallelEnv`` with discrete actions as a batched game the trainer accepts.

>>> from mpe2 import simple_spread_v4
>>> from bepal_envs import from_parallel_env, TeamVecEnv
>>> game = from_parallel_env(lambda: simple_spread_v4.parallel_env(continuous_actions=False), n_envs=16, seed=0)
>>> venv = TeamVecEnv(game)  # BEPAL("TarMACPolicy", venv, aux_coef=0.0).learn(...)

``register_parallel_env("spread", factory)`` names it for the commands (``--env-packages MODULE``).

What the adapter makes of the env:

* agents are the env's ``possible_agents``, in that order; an agent the env has removed is dead (``alive``
  false, observation zeros, no action sent, reward 0);
* every agent must have the same ``Discrete(n)`` action space and observation shape (flattened);
* an episode ends when the env has no agent left: terminated if any agent terminated; the time limit
  ``max_steps`` (the env's ``max_cycles`` when it has one) is a truncation, so values bootstrap there;
* the belief target is the env's global ``state()`` when it has one (the ``"state"`` vector target, the state
  vector in rows of two values); without it, train the baselines (``aux_coef`` 0).

The copies are stepped one after the other in Python, so a simulator written for batches (``bepal_envs``'
own) is much faster; this path is for trying the learners on an env that exists already.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from bepal_envs.core import BatchedGame, check_fields
from bepal_envs.registry import register_env


@dataclass
class ParallelEnvConfig:
    """What builds the env copies.

    :param factory: called with no argument, returns a new PettingZoo ``ParallelEnv``
    :param max_steps: episode time limit (None: the env's ``max_cycles``)
    """

    factory: Callable[[], Any]
    max_steps: int | None = None

    def __post_init__(self) -> None:
        if not callable(self.factory):
            raise ValueError(f"ParallelEnvConfig.factory must be callable (it makes one env), got {self.factory!r}")
        check_fields(self, {"max_steps": (1, None)})


class ParallelEnvGame(BatchedGame):
    """``n_envs`` copies of a PettingZoo ``ParallelEnv``, stepped with the :class:`BatchedGame` contract."""

    vector_target = "state"

    def __init__(self, config: ParallelEnvConfig, n_envs: int, seed: int | None = None) -> None:
        super().__init__(config, n_envs, seed)
        self.envs = [config.factory() for _ in range(n_envs)]
        first = self.envs[0]
        self.agent_ids = list(first.possible_agents)
        self.n_agents = len(self.agent_ids)
        action_spaces = {str(first.action_space(agent)) for agent in self.agent_ids}
        space = first.action_space(self.agent_ids[0])
        if len(action_spaces) != 1 or not isinstance(space, spaces.Discrete) or space.start != 0:
            raise ValueError(f"every agent needs the same Discrete(n) action space, got {', '.join(sorted(action_spaces))}")
        self.n_actions = int(space.n)
        shapes = {first.observation_space(agent).shape for agent in self.agent_ids}
        if len(shapes) != 1:
            raise ValueError(f"every agent needs the same observation shape, got {sorted(shapes)}")
        self.obs_dim = math.prod(shapes.pop())
        max_steps = config.max_steps or getattr(first.unwrapped, "max_cycles", None)
        if max_steps is None:
            raise ValueError("the env has no max_cycles: give its time limit as max_steps")
        self.max_steps = int(max_steps)
        self._obs = np.zeros((n_envs, self.n_agents, self.obs_dim), dtype=np.float32)
        self._alive = np.zeros((n_envs, self.n_agents), dtype=bool)
        self.reset()  # the games start in play, as the other batched games do (and state() needs a reset env)
        try:
            first.state()
            self.has_state = True
        except NotImplementedError:  # PettingZoo's default: the env has no global state
            self.has_state = False

    def _store(self, i: int, observations: dict[str, Any], alive: set[str]) -> None:
        self._obs[i] = 0.0
        for j, agent in enumerate(self.agent_ids):
            if agent in observations:
                self._obs[i, j] = np.asarray(observations[agent], dtype=np.float32).ravel()
        self._alive[i] = [agent in alive for agent in self.agent_ids]

    def _reset_games(self, idx: np.ndarray) -> None:
        for i in idx:
            observations, _ = self.envs[i].reset(seed=int(self.rng.integers(2**31)))
            self._store(i, observations, set(self.envs[i].agents))

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        actions = self.check_actions(actions)
        rewards = np.zeros((self.n_envs, self.n_agents), dtype=np.float32)
        terminated = np.zeros(self.n_envs, dtype=bool)
        self.t += 1
        for i, env in enumerate(self.envs):
            live = set(env.agents)
            joint = {agent: int(actions[i, j]) for j, agent in enumerate(self.agent_ids) if agent in live}
            observations, reward, terminations, truncations, _ = env.step(joint)
            rewards[i] = [reward.get(agent, 0.0) for agent in self.agent_ids]
            # an agent cut off by the time limit is still in play in the last state: its value bootstraps there
            cut = {agent for agent, value in truncations.items() if value and not terminations.get(agent, False)}
            self._store(i, observations, set(env.agents) | cut)
            if not env.agents:  # the episode is over
                terminated[i] = any(terminations.values())
                if not terminated[i] and self.t[i] < self.max_steps:
                    raise ValueError(
                        f"the env truncated its episode at step {self.t[i]}, before max_steps={self.max_steps}: "
                        "give its time limit as max_steps"
                    )
        return rewards, terminated

    def observe(self) -> np.ndarray:
        return self._obs.copy()

    def alive(self) -> np.ndarray:
        return self._alive.copy()

    def extras(self, belief_grid: bool = True, teacher: bool = False) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"alive": self._alive.copy()}
        if self.has_state:
            states = np.stack([np.asarray(env.state(), dtype=np.float32).ravel() for env in self.envs])
            if states.shape[1] % 2:
                states = np.pad(states, ((0, 0), (0, 1)))
            out["positions"] = states.reshape(self.n_envs, -1, 2)
            out["entity_features"] = np.zeros((self.n_envs, out["positions"].shape[1], 0), dtype=np.float32)
        return out

    def episode_metrics(self) -> dict[str, np.ndarray]:
        return {}

    def render_ansi(self, index: int) -> str:
        return f"game {index}, step {self.t[index]}: agents {', '.join(self.envs[index].agents)}"

    def render_rgb(self, index: int) -> np.ndarray:
        image = self.envs[index].render()
        if not isinstance(image, np.ndarray):
            raise ValueError("make the env with render_mode='rgb_array' in the factory to render it")
        return image

    def close(self) -> None:
        for env in self.envs:
            env.close()


def from_parallel_env(
    factory: Callable[[], Any], n_envs: int, seed: int | None = None, max_steps: int | None = None
) -> ParallelEnvGame:
    """``n_envs`` copies of the ParallelEnv ``factory()`` makes, as one batched game (see the module docstring)."""
    return ParallelEnvGame(ParallelEnvConfig(factory, max_steps), n_envs, seed)


def register_parallel_env(
    env_id: str, factory: Callable[[], Any], max_steps: int | None = None, description: str = ""
) -> None:
    """Name a ParallelEnv for ``make_vec_env`` and the commands (a module calling this goes to ``--env-packages``)."""
    register_env(env_id, ParallelEnvGame, ParallelEnvConfig, {"factory": factory, "max_steps": max_steps}, description)
