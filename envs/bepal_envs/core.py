"""Base class of the batched grid simulators and the numpy helpers they share.

A :class:`BatchedGame` holds the state of ``n_envs`` independent games of one kind in numpy arrays and
advances all of them with one call; no Python loop runs over games or agents.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from functools import cache
from typing import Any, ClassVar

import numpy as np

# the settings checks live in validation.py; the games import them from here
from bepal_envs.validation import check_choice as check_choice
from bepal_envs.validation import check_fields as check_fields
from bepal_envs.validation import choice_error as choice_error

# Moves shared by the grid games, as (d_row, d_col): UP, RIGHT, DOWN, LEFT, STAY.
MOVES = np.array([[-1, 0], [0, 1], [1, 0], [0, -1], [0, 0]], dtype=np.int64)


def build_config(config_cls: type, defaults: dict[str, Any], overrides: dict[str, Any]) -> Any:
    """Make a config dataclass from defaults and user overrides, rejecting unknown keys."""
    valid = {f.name for f in dataclasses.fields(config_cls)}
    for key in overrides:
        if key not in valid:
            raise choice_error(f"override for {config_cls.__name__}:", key, valid)
    return config_cls(**{**defaults, **overrides})


def gather_windows(padded: np.ndarray, rows: np.ndarray, cols: np.ndarray, vision: int) -> np.ndarray:
    """Cut the ``(2v+1)^2`` window around every agent out of per-game padded grids.

    :param padded: ``(B, H + 2v, W + 2v, C)`` grids, padded by ``vision`` on each side
    :param rows: ``(B, N)`` agent rows in unpadded coordinates (same for ``cols``)
    :return: ``(B, N, (2v+1)^2, C)``, window cells in row-major order
    """
    n_games, height, width, channels = padded.shape
    size = 2 * vision + 1
    offsets = (np.arange(size)[:, None] * width + np.arange(size)[None, :]).ravel()
    # top-left corner of the window in padded coordinates is (row, col); np.take on flat cells is ~6x faster
    corner = (np.arange(n_games)[:, None] * height + rows) * width + cols
    return np.take(padded.reshape(-1, channels), corner[..., None] + offsets, axis=0)


@cache
def _pool_matrix(size: int, out_size: int) -> np.ndarray:
    k = size - out_size + 1
    matrix = np.zeros((out_size, size), dtype=np.float32)
    for i in range(out_size):
        matrix[i, i : i + k] = 1.0 / k
    return matrix


def mean_pool(maps: np.ndarray, out_size: int, out: np.ndarray | None = None) -> np.ndarray:
    """Average-pool the last two axes (``D x D``) with stride 1 down to ``out_size x out_size``.

    The kernel is ``D - out_size + 1`` (3x3 for a 12x12 grid pooled to 10x10). The box filter is separable,
    so it is two products with a banded ``(out_size, D)`` matrix: one large GEMM over the columns, then
    a batched product over the rows (about twice as fast as shifted slices, ten times a cumulative sum).
    """
    size = maps.shape[-1]
    if size - out_size + 1 < 1:
        raise ValueError(f"Cannot pool a {size}x{size} grid to {out_size}x{out_size}: belief_grid_size must be <= {size}")
    matrix = _pool_matrix(size, out_size)
    cols = (maps.astype(np.float32, copy=False).reshape(-1, size) @ matrix.T).reshape(*maps.shape[:-1], out_size)
    return np.matmul(matrix, cols, out=out)


def random_argmax(rng: np.random.Generator, allowed: np.ndarray) -> np.ndarray:
    """Index of a uniformly random ``True`` entry along the last axis (per leading index)."""
    keys = rng.random(allowed.shape)
    keys[~allowed] = -1.0
    return keys.argmax(-1)


class BatchedGame(ABC):
    """State and rules of ``n_envs`` games of one kind, stepped together.

    Subclasses keep every per-game quantity in arrays with a leading ``n_envs`` axis. Time limits,
    episode returns and auto-resets are the job of :class:`bepal_envs.vec_env.TeamVecEnv`.

    :param config: the game's config dataclass
    :param n_envs: number of games ``B``
    :param seed: seed of the single random generator shared by all games
    """

    #: prefix of the PettingZoo agent names
    agent_name: ClassVar[str] = "agent"
    #: action a dead agent (or one without an action) takes
    noop_action: ClassVar[int] = 0
    #: names of the per-episode metrics reported in ``info["episode"]``
    metric_names: ClassVar[tuple[str, ...]] = ()
    #: the metric that scores a team (tuning, summaries) and whether higher is better
    score: ClassVar[tuple[str, bool]] = ("r", True)
    #: layout of the vector belief target a learner builds from ``extras()`` (see bepal_zoo.common.belief)
    vector_target: ClassVar[str] = "entities"
    #: whether ``extras(teacher=True)`` returns a heuristic teacher's ``teacher_action``
    has_teacher: ClassVar[bool] = False
    #: whether a game made with ``belief_grid=True`` returns the pooled ``belief_grid`` target from ``extras()``
    has_belief_grid: ClassVar[bool] = False

    n_agents: int
    n_actions: int
    obs_dim: int
    max_steps: int

    def __init__(self, config: Any, n_envs: int, seed: int | None = None) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        self.config = config
        self.n_envs = n_envs
        self.rng = np.random.default_rng(seed)
        self.t = np.zeros(n_envs, dtype=np.int64)

    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    def set_param(self, name: str, value: Any) -> None:
        """Change a config field between steps (e.g. a curriculum on ``add_rate``); the rules read it live."""
        valid = {f.name for f in dataclasses.fields(self.config)}
        if name not in valid:
            raise choice_error(f"parameter of {type(self.config).__name__}:", name, valid)
        checked = dataclasses.replace(self.config, **{name: value})  # runs the config's checks on the new value
        setattr(self.config, name, getattr(checked, name))

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Start new episodes in the games where ``mask`` is true (all games when ``mask`` is None)."""
        mask = np.ones(self.n_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.any():
            self.t[mask] = 0
            self._reset_games(np.flatnonzero(mask))

    @abstractmethod
    def _reset_games(self, idx: np.ndarray) -> None:
        """Draw fresh episodes for the games ``idx``."""

    @abstractmethod
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance every game by one step.

        :param actions: ``(B, N)`` integer actions
        :return: rewards ``(B, N)`` float32 and terminated ``(B,)`` bool
        """

    @abstractmethod
    def observe(self) -> np.ndarray:
        """``(B, N, obs_dim)`` float32 local observations of the current state."""

    @property
    def obs_bounds(self) -> tuple[float, float]:
        """The range every observation value lies in, where the game knows one (the ParallelEnv's Box)."""
        return -np.inf, np.inf

    @abstractmethod
    def alive(self) -> np.ndarray:
        """``(B, N)`` bool: agents in play."""

    @abstractmethod
    def extras(self, belief_grid: bool = True, teacher: bool = False) -> dict[str, np.ndarray]:
        """Training-only arrays describing the current state (belief targets).

        :param belief_grid: include the (costly) pooled belief grid where the game keeps one
        :param teacher: include the teacher's ``(B, N)`` ``teacher_action`` where the game has a teacher
        """

    @abstractmethod
    def episode_metrics(self) -> dict[str, np.ndarray]:
        """``(B,)`` arrays of the metrics of the episodes in progress, named by :attr:`metric_names`."""

    @abstractmethod
    def render_ansi(self, index: int) -> str:
        """Text picture of game ``index``."""

    @abstractmethod
    def render_rgb(self, index: int) -> np.ndarray:
        """``(H, W, 3)`` uint8 picture of game ``index``."""

    def entity_visibility(self) -> np.ndarray | None:
        """``(B, N, E)``: whether entity e of ``extras()["positions"]`` is in agent n's view; None where the game
        does not say (the belief analyses then score every entity)."""
        return None

    def close(self) -> None:  # noqa: B027 - optional hook, a no-op for in-process games
        """Release what the game holds (worker processes); nothing for in-process games."""

    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        """``actions`` as int64 after checking shape, type and range (NaN or 2.5 must not step a game)."""
        actions = np.asarray(actions)
        if actions.shape != (self.n_envs, self.n_agents):
            raise ValueError(f"actions must have shape {(self.n_envs, self.n_agents)}, got {actions.shape}")
        if actions.dtype.kind not in "iu":  # floats must be whole (2.0 is 2, 2.5 and NaN are no action); no bools
            whole = np.isfinite(actions) & (actions == np.round(actions)) if actions.dtype.kind == "f" else False
            wrong = ~np.broadcast_to(whole, actions.shape)
            if wrong.any():
                bad = actions[wrong][0]
                bad = bad.item() if isinstance(bad, np.generic) else bad  # an object array holds Python values
                raise ValueError(f"actions must be integers in [0, {self.n_actions}), got {bad!r} (dtype {actions.dtype})")
        if actions.size and (actions.min() < 0 or actions.max() >= self.n_actions):
            raise ValueError(f"actions must lie in [0, {self.n_actions}), got values in [{actions.min()}, {actions.max()}]")
        return actions.astype(np.int64, copy=False)


def paint_cells(colors: np.ndarray, cell_px: int = 12) -> np.ndarray:
    """Scale a ``(H, W, 3)`` grid of cell colours to an image with a 1-pixel grid line between cells."""
    image = np.repeat(np.repeat(colors, cell_px, axis=0), cell_px, axis=1)
    image[::cell_px, :, :] = 200
    image[:, ::cell_px, :] = 200
    return image.astype(np.uint8)


def paint_marks(image: np.ndarray, cells: np.ndarray, color: tuple[int, int, int], cell_px: int = 12) -> None:
    """Draw a filled square inside each ``(row, col)`` of ``cells`` (in place)."""
    inset = cell_px // 4
    for row, col in np.asarray(cells).reshape(-1, 2):
        r0, c0 = row * cell_px + inset, col * cell_px + inset
        image[r0 : r0 + cell_px - 2 * inset, c0 : c0 + cell_px - 2 * inset] = color
