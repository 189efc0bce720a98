"""TeamVecEnv: a Stable-Baselines3 ``VecEnv`` in which one slot is one whole team game.

Shapes: observations ``(B, N, obs_dim)``, actions ``(B, N)``, dones ``(B,)``; rewards ``(B,)`` from
:meth:`TeamVecEnv.step`, the team reward (the sum over agents), as Stable-Baselines3's own tools
(``evaluate_policy``, ``EvalCallback``, ``VecMonitor``, ``VecNormalize``) expect, and ``(B, N)``, each
agent's, from :meth:`TeamVecEnv.step_team`, which the team learner trains on. Finished games are reset
automatically; their ``info`` holds ``terminal_observation``, ``TimeLimit.truncated`` and ``episode`` (``r`` team return, ``l``
length, plus the game's metrics). Training-only data (belief targets) travels through :meth:`get_extras`,
never through the observation.

``bepal_envs`` must not import torch, and importing Stable-Baselines3 imports torch, so this class does
not inherit from SB3's ``VecEnv``: it implements the same interface and is registered as a virtual
subclass (``isinstance(env, VecEnv)`` holds) as soon as Stable-Baselines3 has been imported.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from bepal_envs.core import BatchedGame

VecEnvIndices = None | int | Iterable[int]


def tile_images(images: Sequence[np.ndarray]) -> np.ndarray:
    """Tile equally sized ``(H, W, 3)`` images into one near-square picture."""
    n = len(images)
    cols = int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    h, w, c = images[0].shape
    canvas = np.zeros((rows * h, cols * w, c), dtype=images[0].dtype)
    for i, image in enumerate(images):
        r, col = divmod(i, cols)
        canvas[r * h : (r + 1) * h, col * w : (col + 1) * w] = image
    return canvas


class TeamVecEnv:
    """Steps ``game.n_envs`` games of a :class:`~bepal_envs.core.BatchedGame` with the team-batched contract.

    :param game: the batched simulator
    :param env_id: id the game was made from (for messages and ``get_attr``)
    :param render_mode: ``"rgb_array"``, ``"ansi"`` or None
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "ansi"]}

    def __init__(self, game: BatchedGame, env_id: str = "", render_mode: str | None = None) -> None:
        self.game = game
        self.env_id = env_id
        self.num_envs = game.n_envs
        self.n_agents = game.n_agents
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(game.n_agents, game.obs_dim), dtype=np.float32)
        self.action_space = spaces.MultiDiscrete(np.full(game.n_agents, game.n_actions))
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        self._seeds: list[int | None] = [None] * self.num_envs
        self._options: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(self.num_envs, dtype=np.float64)
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)
        register_with_sb3()

    # ------------------------------------------------------------------------------------ stepping
    def reset(self) -> np.ndarray:
        """Start new episodes in every game; a seed given to :meth:`seed` is used once, here."""
        if self._seeds[0] is not None:
            self.game.seed(self._seeds[0])
            self._seeds = [None] * self.num_envs
        self.game.reset()
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return self.game.observe()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """SB3's step: the team reward ``(B,)`` of each game (:meth:`step_wait_team` has each agent's)."""
        obs, rewards, dones, infos = self.step_wait_team()
        return obs, rewards.sum(1), dones, infos

    def step_wait_team(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """A step with each agent's reward ``(B, N)``."""
        if self._actions is None:
            raise RuntimeError("step_wait() called before step_async()")
        rewards, terminated = self.game.step(self._actions)
        self._actions = None
        self._returns += rewards.sum(1)
        self._lengths += 1
        truncated = (self.game.t >= self.game.max_steps) & ~terminated
        dones = terminated | truncated
        obs = self.game.observe()
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            metrics = self.game.episode_metrics()
            alive = self.game.alive()
            for i in np.flatnonzero(dones):
                episode = {"r": float(self._returns[i]), "l": int(self._lengths[i])}
                episode.update({name: float(values[i]) for name, values in metrics.items()})
                infos[i] = {
                    "terminal_observation": obs[i],
                    "terminal_alive": alive[i].copy(),
                    "TimeLimit.truncated": bool(truncated[i]),
                    "episode": episode,
                }
                if "success" in episode:
                    infos[i]["is_success"] = episode["success"] > 0
            self.game.reset(dones)
            self._returns[dones] = 0.0
            self._lengths[dones] = 0
            obs = self.game.observe()
        return obs, rewards, dones, infos

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Observations, team rewards ``(B,)``, dones and infos, as SB3's ``VecEnv.step``."""
        self.step_async(actions)
        return self.step_wait()

    def step_team(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Observations, each agent's rewards ``(B, N)``, dones and infos: what the team learner trains on."""
        self.step_async(actions)
        return self.step_wait_team()

    def get_extras(self, belief_grid: bool = True, teacher: bool = False) -> dict[str, np.ndarray]:
        """Training-only arrays for the state the last returned observation shows.

        Always ``alive`` ``(B, N)`` and ``positions`` ``(B, E, 2)`` (entities normalised by ``D - 1``;
        Predator-Prey: the predators then the prey; Traffic Junction: the cars, (0, 0) when outside the
        system); ``agent_starts`` ``(B, N)`` where a slot holds a new agent (a car that just entered);
        ``belief_grid`` ``(B, N, 3, G, G)`` when the game was made with ``belief_grid=True`` (pass
        ``belief_grid=False`` to skip it on steps that do not need it); Robotic Warehouse:
        ``entity_features`` ``(B, E, F)`` and, with ``teacher=True``, the teacher's ``teacher_action`` ``(B, N)``.
        """
        return self.game.extras(belief_grid, teacher)

    def alive(self) -> np.ndarray:
        """``(B, N)`` agents in play in the current state."""
        return self.game.alive().copy()

    def close(self) -> None:
        self.game.close()

    # ------------------------------------------------------------------------------------ VecEnv API
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next :meth:`reset`; the games share one generator seeded with ``seed``."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._seeds = [seed + idx for idx in range(self.num_envs)]
        return self._seeds

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        if options:
            raise ValueError(f"TeamVecEnv games take no reset options, got {options!r}")

    def _get_indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def has_attr(self, attr_name: str) -> bool:
        return hasattr(self.game, attr_name)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The game's attribute (shared by all games, e.g. ``config``), once per index."""
        if attr_name == "render_mode":
            value = self.render_mode
        else:
            value = getattr(self.game, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.game, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        result = getattr(self.game, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [self.game.render_rgb(i) for i in range(self.num_envs)]

    def render(self, mode: str | None = None) -> Any:
        """``rgb_array``: the games tiled into one image; ``ansi``: the pictures of all games as text."""
        mode = mode or self.render_mode
        if mode == "rgb_array":
            return tile_images(self.get_images())  # type: ignore[arg-type]
        if mode == "ansi":
            return "\n\n".join(self.game.render_ansi(i) for i in range(self.num_envs))
        raise ValueError(f"Unknown render mode {mode!r}; valid choices: ansi, rgb_array")

    @property
    def unwrapped(self) -> TeamVecEnv:
        return self

    def getattr_depth_check(self, name: str, already_found: bool) -> str | None:
        if hasattr(self, name) and already_found:
            return f"{type(self).__module__}.{type(self).__name__}"
        return None

    def __repr__(self) -> str:
        return f"TeamVecEnv({self.env_id!r}, n_envs={self.num_envs}, n_agents={self.n_agents})"


def register_with_sb3() -> None:
    """Make ``TeamVecEnv`` a virtual subclass of SB3's ``VecEnv`` if Stable-Baselines3 is loaded."""
    base = sys.modules.get("stable_baselines3.common.vec_env.base_vec_env")
    if base is not None and not issubclass(TeamVecEnv, base.VecEnv):
        base.VecEnv.register(TeamVecEnv)
