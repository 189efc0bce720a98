"""Rollout buffer that keeps whole team trajectories ``(T, B, N, ...)`` for recurrent communicating agents."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch as th

from bepal_zoo.common.type_aliases import TeamState


class TeamRolloutSamples(NamedTuple):
    """A minibatch of whole games: every tensor keeps the time axis first, ``(T, b, ...)``."""

    observations: th.Tensor
    actions: th.Tensor
    gates: th.Tensor
    old_log_probs: th.Tensor
    old_values: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    alive: th.Tensor
    starts: th.Tensor
    init_state: TeamState
    noise: th.Tensor | None
    vector_targets: th.Tensor | None
    grid_targets: th.Tensor | None
    teacher_actions: th.Tensor | None
    teacher_mask: th.Tensor | None


class TeamRolloutBuffer:
    """Stores ``n_steps`` steps of ``n_envs`` team games, with initial recurrent states and belief targets.

    ``starts[t, b, i]`` marks agents whose memory restarts at step t (a new episode, or a Traffic Junction
    car entering); ``dones[t, b]`` marks games whose episode ended with step t.

    :param grid_every: keep the grid belief target on every ``grid_every``-th step only (the grid decoder is
        the costly part of the update, so its loss is subsampled in time, with a random phase per rollout)
    """

    def __init__(
        self,
        n_steps: int,
        n_envs: int,
        n_agents: int,
        obs_dim: int,
        device: th.device,
        gamma: float,
        gae_lambda: float,
        grid_every: int = 8,
    ) -> None:
        self.n_steps, self.n_envs, self.n_agents, self.obs_dim = n_steps, n_envs, n_agents, obs_dim
        self.device, self.gamma, self.gae_lambda, self.grid_every = device, gamma, gae_lambda, grid_every
        T, B, N = n_steps, n_envs, n_agents
        self.observations = np.zeros((T, B, N, obs_dim), dtype=np.float32)
        self.actions = np.zeros((T, B, N), dtype=np.int64)
        self.gates = np.zeros((T, B, N), dtype=np.int64)
        self.rewards = np.zeros((T, B, N), dtype=np.float32)
        self.values = np.zeros((T, B, N), dtype=np.float32)
        self.log_probs = np.zeros((T, B, N), dtype=np.float32)
        self.alive = np.zeros((T, B, N), dtype=bool)
        self.starts = np.zeros((T, B, N), dtype=bool)
        self.episode_starts = np.zeros((T, B), dtype=bool)
        self.dones = np.zeros((T, B), dtype=bool)
        self.advantages = np.zeros((T, B, N), dtype=np.float32)
        self.returns = np.zeros((T, B, N), dtype=np.float32)
        self.grid_steps = np.arange(T) % grid_every == 0
        self.positions: np.ndarray | None = None
        self.entity_features: np.ndarray | None = None
        self.grids: np.ndarray | None = None
        self.noise: np.ndarray | None = None
        self.teacher_actions: np.ndarray | None = None
        self.teacher_mask: np.ndarray | None = None
        self.vector_targets: np.ndarray | None = None
        self.init_state: TeamState | None = None
        self.pos = 0

    def reset(self, init_state: TeamState, grid_phase: int = 0) -> None:
        """Start a new rollout from ``init_state``; grid targets are kept where ``(t + grid_phase) % grid_every == 0``.

        Drawing ``grid_phase`` at random per rollout lets every time step be supervised over training.
        """
        self.pos = 0
        self.init_state = TeamState(*(s.clone() for s in init_state))
        self.teacher_actions = self.teacher_mask = None  # a rollout without the teacher keeps none
        self.grid_steps = (np.arange(self.n_steps) + grid_phase) % self.grid_every == 0

    def _lazy(self, name: str, shape: tuple[int, ...], dtype: type) -> np.ndarray:
        array = getattr(self, name)
        if array is None or array.shape != shape:
            array = np.zeros(shape, dtype=dtype)
            setattr(self, name, array)
        return array

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        gates: np.ndarray,
        rewards: np.ndarray,
        values: np.ndarray,
        log_probs: np.ndarray,
        alive: np.ndarray,
        starts: np.ndarray,
        episode_starts: np.ndarray,
        dones: np.ndarray,
        extras: dict[str, np.ndarray],
        noise: np.ndarray | None = None,
        teacher: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        t = self.pos
        self.observations[t] = obs
        self.actions[t], self.gates[t], self.rewards[t] = actions, gates, rewards
        self.values[t], self.log_probs[t] = values, log_probs
        self.alive[t], self.starts[t], self.episode_starts[t], self.dones[t] = alive, starts, episode_starts, dones
        T = self.n_steps
        if "positions" in extras:
            self._lazy("positions", (T, *extras["positions"].shape), np.float32)[t] = extras["positions"]
        if "entity_features" in extras:
            self._lazy("entity_features", (T, *extras["entity_features"].shape), np.float32)[t] = extras["entity_features"]
        if "belief_grid" in extras and self.grid_steps[t]:
            k = int(self.grid_steps[:t].sum())
            self._lazy("grids", (int(self.grid_steps.sum()), *extras["belief_grid"].shape), np.float32)[k] = extras[
                "belief_grid"
            ]
        if noise is not None:
            self._lazy("noise", (T, *noise.shape), np.float32)[t] = noise
        if teacher is not None:
            self._lazy("teacher_actions", (T, *actions.shape), np.int64)[t] = teacher[0]
            self._lazy("teacher_mask", (T, self.n_envs), bool)[t] = teacher[1]
        self.pos += 1

    @property
    def full(self) -> bool:
        return self.pos == self.n_steps

    def compute_returns_and_advantage(self, last_values: np.ndarray, last_alive: np.ndarray, last_starts: np.ndarray) -> None:
        """Per-agent GAE(lambda). An agent's return stops when its game ends or when it leaves the game.

        Time limits are bootstrapped by the caller, who adds ``gamma * V(terminal observation)`` to the last
        reward. ``gae_lambda=1`` gives Monte-Carlo returns minus a baseline, ``gae_lambda=0`` TD(0).
        """
        advantage = np.zeros((self.n_envs, self.n_agents), dtype=np.float32)
        for t in reversed(range(self.n_steps)):
            if t == self.n_steps - 1:
                next_values, next_alive, next_starts = last_values, last_alive, last_starts
            else:
                next_values, next_alive, next_starts = self.values[t + 1], self.alive[t + 1], self.starts[t + 1]
            non_terminal = (~self.dones[t])[:, None] & next_alive & ~next_starts
            delta = self.rewards[t] + self.gamma * next_values * non_terminal - self.values[t]
            advantage = delta + self.gamma * self.gae_lambda * non_terminal * advantage
            advantage *= self.alive[t]
            self.advantages[t] = advantage
        self.returns = self.advantages + self.values

    def samples(self, games: np.ndarray) -> TeamRolloutSamples:
        """Whole trajectories of the games ``games``."""

        def tensor(array: np.ndarray) -> th.Tensor:
            return th.as_tensor(np.take(array, games, axis=1), device=self.device)

        def optional(array: np.ndarray | None) -> th.Tensor | None:
            return None if array is None else tensor(array)

        assert self.init_state is not None
        idx = th.as_tensor(games, device=self.device)
        return TeamRolloutSamples(
            observations=tensor(self.observations),
            actions=tensor(self.actions),
            gates=tensor(self.gates),
            old_log_probs=tensor(self.log_probs),
            old_values=tensor(self.values),
            advantages=tensor(self.advantages),
            returns=tensor(self.returns),
            alive=tensor(self.alive),
            starts=tensor(self.starts),
            init_state=TeamState(*(s[idx] for s in self.init_state)),
            noise=optional(self.noise),
            vector_targets=optional(self.vector_targets),
            grid_targets=optional(self.grids),
            teacher_actions=optional(self.teacher_actions),
            teacher_mask=optional(self.teacher_mask),
        )
