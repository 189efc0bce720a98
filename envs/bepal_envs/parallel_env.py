"""PettingZoo ``ParallelEnv`` face of one game of a batched simulator.

Every agent stays in ``agents`` until the episode ends, including Traffic Junction cars outside the
system: they observe zeros, their actions are ignored, ``infos[agent]["alive"]`` tells whether they are in
play and ``infos[agent]["agent_start"]`` whether a new car took the slot. At the end of an episode each
agent's info carries the episode metrics under ``"episode"``, with ``r`` (the team return, the sum over
agents) and ``l`` (the length) as Stable-Baselines3's Monitor writes them, so SuperSuit's path to SB3
(``pettingzoo_env_to_vec_env_v1``) logs episodes.
"""

from __future__ import annotations

import numbers
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from bepal_envs.core import BatchedGame, choice_error


class TeamParallelEnv(ParallelEnv):
    """One game of ``game`` (which must hold a single game) as a PettingZoo parallel environment.

    :param game: a batched simulator with ``n_envs == 1``
    :param env_id: registry id, used as the environment's name
    :param render_mode: ``"human"`` (print text), ``"ansi"``, ``"rgb_array"`` or None
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "ansi", "rgb_array"],
        "name": "bepal_env",
        "is_parallelizable": True,
    }

    def __init__(self, game: BatchedGame, env_id: str = "", render_mode: str | None = None) -> None:
        if game.n_envs != 1:
            raise ValueError(f"TeamParallelEnv needs a game with n_envs=1, got {game.n_envs}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise choice_error("render_mode", render_mode, self.metadata["render_modes"])
        self.game = game
        self.render_mode = render_mode
        self.metadata = {**TeamParallelEnv.metadata, "name": env_id or type(game).__name__}  # type: ignore[misc]
        self.possible_agents = [f"{game.agent_name}_{i}" for i in range(game.n_agents)]
        self.agents: list[str] = []
        low, high = game.obs_bounds
        self._observation_spaces = {a: spaces.Box(low, high, (game.obs_dim,), np.float32) for a in self.possible_agents}
        self._action_spaces = {a: spaces.Discrete(game.n_actions) for a in self.possible_agents}
        extras = game.extras(belief_grid=False)
        state_size = int(np.prod(extras["positions"].shape[1:]))
        self._has_agent_starts = "agent_starts" in extras  # Traffic Junction: cars enter (asked once, not per step)
        self.state_space = spaces.Box(-np.inf, np.inf, (state_size,), np.float32)
        self._return, self._length = 0.0, 0

    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_spaces[agent]

    def _observations(self) -> dict[str, np.ndarray]:
        obs = self.game.observe()[0]
        return {agent: obs[i] for i, agent in enumerate(self.possible_agents)}

    def _infos(self) -> dict[str, dict[str, Any]]:
        """Whether each agent is in play, and where the game has agents that enter (Traffic Junction's cars),
        ``agent_start``: a new agent took the slot this step (a recurrent policy starts it afresh)."""
        alive = self.game.alive()[0]
        infos: dict[str, dict[str, Any]] = {agent: {"alive": bool(alive[i])} for i, agent in enumerate(self.possible_agents)}
        if self._has_agent_starts:
            starts = self.game.extras(belief_grid=False)["agent_starts"]
            for i, agent in enumerate(self.possible_agents):
                infos[agent]["agent_start"] = bool(starts[0, i])
        return infos

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self.game.seed(seed)
        self.game.reset()
        self.agents = self.possible_agents[:]
        self._return, self._length = 0.0, 0
        return self._observations(), self._infos()

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise choice_error("agent", sorted(unknown)[0], self.possible_agents)
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:  # (a car outside the system still gets one; it is ignored)
            raise ValueError(
                f"step() needs an action for every agent in env.agents; missing: {', '.join(missing)} "
                f"(the no-op action is {self.game.noop_action})"
            )
        joint = np.array([[self._action(agent, actions[agent]) for agent in self.possible_agents]])
        rewards, terminated = self.game.step(joint)
        self._return, self._length = self._return + float(rewards[0].sum()), self._length + 1
        truncated = bool(self.game.t[0] >= self.game.max_steps) and not bool(terminated[0])
        obs, infos = self._observations(), self._infos()
        if terminated[0] or truncated:
            episode = {"r": self._return, "l": self._length}
            episode.update({name: float(values[0]) for name, values in self.game.episode_metrics().items()})
            for info in infos.values():
                info["episode"] = episode
        agents = self.agents
        self.agents = [] if terminated[0] or truncated else agents
        return (
            obs,
            {agent: float(rewards[0, i]) for i, agent in enumerate(self.possible_agents)},
            {agent: bool(terminated[0]) for agent in agents},
            {agent: truncated for agent in agents},
            infos,
        )

    def _action(self, agent: str, value: Any) -> int:
        """One agent's action as an int: an integer (or whole float) in range; NaN, 2.5, True, "1" are refused."""
        scalar = value.item() if isinstance(value, np.ndarray) and value.ndim == 0 else value
        whole = isinstance(scalar, numbers.Integral) or (isinstance(scalar, numbers.Real) and float(scalar).is_integer())
        if isinstance(scalar, bool | np.bool_) or not whole or not 0 <= scalar < self.game.n_actions:
            raise ValueError(f"the action of {agent} must be an integer in [0, {self.game.n_actions}), got {value!r}")
        return int(scalar)

    def state(self) -> np.ndarray:
        """Global state: the normalised entity positions (the belief-target positions), flattened."""
        return self.game.extras(belief_grid=False)["positions"][0].ravel()

    def render(self) -> Any:
        if self.render_mode is None:
            return None
        if self.render_mode == "rgb_array":
            return self.game.render_rgb(0)
        text = self.game.render_ansi(0)
        if self.render_mode == "human":
            print(text)
            return None
        return text

    def close(self) -> None:
        pass
