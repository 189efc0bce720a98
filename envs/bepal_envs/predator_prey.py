"""Predator-Prey, batched: ``n_envs`` games of N predators hunting one prey on a grid with wall segments.

Rules (the authors' cooperative mode): actions UP/RIGHT/DOWN/LEFT/STAY; a move into a wall or off the map
does nothing; predators may share cells; a predator that stands on the prey is frozen for the rest of the
episode. Every predator receives ``step_penalty`` (-0.05) per step, except that each predator on the prey
receives ``prey_reward * k`` where k predators are on it. Success: all predators on the prey; the metric
``steps_to_capture`` is the first step at which that happens (``max_steps`` if never).
Order within a step: prey, then predators, then capture.

Deliberate differences from the authors' generator, all documented in docs/envs.md:
walls are contiguous segments and the wall count is exactly ``n_obstacles``; walls keep one free cell
between them in all 8 directions so the free cells stay connected; predators never spawn on the prey.

Observations (``obs_encoding="compact"``, the default) are independent of the grid size, so an agent
trained on 12x12 plays 20x20: for each of the ``(2v+1)^2`` window cells in row-major order,
``[outside map, wall, prey, number of other predators]``, then ``[row, col] / (D - 1)`` of the agent
itself. ``obs_encoding="ic3net"`` gives the authors' one-hot vocabulary of size ``D^2 + N + 4`` per cell
(cell id or OUTSIDE = D^2+1, prey D^2+2, wall D^2+3, predator i D^2+4+i).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bepal_envs.core import (
    MOVES,
    BatchedGame,
    check_choice,
    check_fields,
    gather_windows,
    mean_pool,
    paint_cells,
    paint_marks,
    random_argmax,
)

PREY_RULES = ("mmss", "threatened")
OBS_ENCODINGS = ("compact", "ic3net")
COMPACT_CHANNELS = 4  # outside, wall, prey, other predators
STAY = 4


# the valid range of each numeric PredatorPreyConfig field (types come from its annotations)
LIMITS: dict[str, tuple[float | None, float | None]] = {
    "grid_size": (3, None),
    "n_predators": (1, None),
    "vision": (0, None),
    "n_obstacles": (0, None),
    "max_steps": (1, None),
    "belief_grid_size": (1, None),
    "recency_decay": (0.0, 1.0),
}


@dataclass
class PredatorPreyConfig:
    """Parameters of Predator-Prey; every one can be overridden through ``make_env(env_id, **overrides)``.

    :param grid_size: side D of the square grid
    :param n_predators: number of predators N (the agents)
    :param vision: window radius v of predators (and of the prey's escape rule)
    :param n_obstacles: number of wall cells, drawn as straight segments of 3 .. max(3, n_obstacles // 2)
    :param max_steps: episode length T (episodes never end early)
    :param moving_prey: the prey flees (before the predators move) until it is caught
    :param prey_rule: ``"mmss"``: the authors' escape rule; ``"threatened"``: flee only when a predator is
        within 2 * vision (Chebyshev), else stay
    :param obs_encoding: ``"compact"`` or ``"ic3net"`` (see the module docstring)
    :param belief_grid: keep the recency maps and return ``belief_grid`` from ``extras()``
    :param belief_grid_size: side G of the pooled belief grid (the kernel is D - G + 1)
    :param recency_decay: per-step decay of the explored-recency maps
    :param step_penalty: reward of a predator not on the prey
    :param prey_reward: reward per predator on the prey, to each predator on the prey
    """

    grid_size: int = 12
    n_predators: int = 5
    vision: int = 1
    n_obstacles: int = 0
    max_steps: int = 40
    moving_prey: bool = False
    prey_rule: str = "mmss"
    obs_encoding: str = "compact"
    belief_grid: bool = False
    belief_grid_size: int = 10
    recency_decay: float = 0.1
    step_penalty: float = -0.05
    prey_reward: float = 0.05

    def __post_init__(self) -> None:
        check_fields(self, LIMITS)
        check_choice("prey_rule", self.prey_rule, PREY_RULES)
        check_choice("obs_encoding", self.obs_encoding, OBS_ENCODINGS)
        if self.n_obstacles > 0 and max(3, self.n_obstacles // 2) >= self.grid_size:
            raise ValueError(f"n_obstacles={self.n_obstacles} gives walls longer than the grid ({self.grid_size})")
        if self.belief_grid and self.belief_grid_size > self.grid_size:
            raise ValueError(f"belief_grid_size={self.belief_grid_size} must be <= grid_size={self.grid_size}")


def dilate(mask: np.ndarray) -> np.ndarray:
    """8-neighbourhood dilation of ``(K, D, D)`` boolean maps."""
    padded = np.pad(mask, ((0, 0), (1, 1), (1, 1)))
    size = mask.shape[-1]
    out = np.zeros_like(mask)
    for dr in range(3):
        for dc in range(3):
            out |= padded[:, dr : dr + size, dc : dc + size]
    return out


def draw_walls(rng: np.random.Generator, n_games: int, size: int, n_obstacles: int, max_tries: int = 100) -> np.ndarray:
    """``(K, D, D)`` wall maps, each with ``n_obstacles`` cells in straight segments (vectorised over games).

    Each try proposes one segment per unfinished game and keeps it if none of its cells touches an earlier
    wall (8-neighbourhood). The last segment of a game is shortened to hit the count exactly.
    """
    walls = np.zeros((n_games, size, size), dtype=bool)
    if n_obstacles <= 0:
        return walls
    max_len = max(3, n_obstacles // 2)
    remaining = np.full(n_games, n_obstacles)
    blocked = np.zeros_like(walls)
    games = np.arange(n_games)[:, None]
    offsets = np.arange(max_len)[None, :]
    for _ in range(max_tries):
        active = remaining > 0
        if not active.any():
            break
        length = np.minimum(rng.integers(3, max_len + 1, n_games), remaining)
        horizontal = rng.random(n_games) < 0.5
        line = rng.integers(0, size, n_games)
        start = (rng.random(n_games) * (size - length + 1)).astype(np.int64)
        along = np.minimum(start[:, None] + offsets, size - 1)
        used = offsets < length[:, None]
        rows = np.where(horizontal[:, None], line[:, None], along)
        cols = np.where(horizontal[:, None], along, line[:, None])
        fits = active & ~np.any(blocked[games, rows, cols] & used, axis=1)
        place = used & fits[:, None]
        walls[np.broadcast_to(games, rows.shape)[place], rows[place], cols[place]] = True
        remaining -= length * fits
        if fits.any():
            blocked = dilate(walls)
    return walls


class PredatorPrey(BatchedGame):
    """Batched Predator-Prey (see the module docstring for rules and observation layouts)."""

    agent_name = "predator"
    noop_action = STAY
    has_belief_grid = True
    metric_names = ("success", "steps_to_capture")
    score = ("steps_to_capture", False)
    config: PredatorPreyConfig

    def __init__(self, config: PredatorPreyConfig, n_envs: int, seed: int | None = None) -> None:
        super().__init__(config, n_envs, seed)
        c = config
        self.grid_size, self.n_agents, self.vision, self.max_steps = c.grid_size, c.n_predators, c.vision, c.max_steps
        self.n_actions = len(MOVES)
        window = (2 * c.vision + 1) ** 2
        if c.obs_encoding == "compact":
            self.obs_dim = window * COMPACT_CHANNELS + 2
        else:
            self.vocab = c.grid_size**2 + c.n_predators + 4
            self.obs_dim = window * self.vocab
        B, N, D = n_envs, c.n_predators, c.grid_size
        self.walls = np.zeros((B, D, D), dtype=bool)
        self.predators = np.zeros((B, N, 2), dtype=np.int64)
        self.prey = np.zeros((B, 2), dtype=np.int64)
        self.frozen = np.zeros((B, N), dtype=bool)
        self.captured = np.zeros(B, dtype=bool)
        self.capture_step = np.full(B, c.max_steps, dtype=np.int64)
        self._alive = np.ones((B, N), dtype=bool)
        # Static part of the compact observation grid: outside + walls, padded by the vision radius.
        padded = D + 2 * c.vision
        self._static = np.zeros((B, padded, padded, COMPACT_CHANNELS), dtype=np.float32)
        self._static[:, :, :, 0] = 1.0
        self._static[:, c.vision : c.vision + D, c.vision : c.vision + D, 0] = 0.0
        if c.belief_grid:
            # [own recency, teammates' recency]: the first is tracked, the second derived on demand
            self._recency = np.zeros((2, B, N, D, D), dtype=np.float32)
            self.own_recency = self._recency[0]
            self._pooled_walls = np.zeros((B, c.belief_grid_size, c.belief_grid_size), dtype=np.float32)
        self.reset()

    # ----------------------------------------------------------------------------------------- episodes
    def _reset_games(self, idx: np.ndarray) -> None:
        c, K, D, N = self.config, len(idx), self.grid_size, self.n_agents
        walls = draw_walls(self.rng, K, D, c.n_obstacles)
        free_of_walls = ~dilate(walls).reshape(K, -1)
        prey = random_argmax(self.rng, free_of_walls)
        # Predators: N distinct random cells that are neither wall nor prey.
        keys = self.rng.random((K, D * D))
        keys[walls.reshape(K, -1)] = -1.0
        keys[np.arange(K), prey] = -1.0
        cells = np.argsort(-keys, axis=1)[:, :N]
        self.set_walls(walls, idx)
        self.prey[idx] = np.stack(np.divmod(prey, D), -1)
        self.predators[idx] = np.stack(np.divmod(cells, D), -1)
        self.frozen[idx] = False
        self.captured[idx] = False
        self.capture_step[idx] = c.max_steps
        if c.belief_grid:
            self.own_recency[idx] = 0.0
            self._mark_seen(idx)

    def set_walls(self, walls: np.ndarray, idx: np.ndarray | None = None) -> None:
        """Replace the walls of games ``idx`` (all when None) with ``(K, D, D)`` maps, e.g. for hand-built cases."""
        idx = np.arange(self.n_envs) if idx is None else idx
        D, v = self.grid_size, self.vision
        self.walls[idx] = walls
        self._static[idx, v : v + D, v : v + D, 1] = walls
        if self.config.belief_grid:
            self._pooled_walls[idx] = mean_pool(walls, self.config.belief_grid_size)

    # --------------------------------------------------------------------------------------------- rules
    def _blocked(self, targets: np.ndarray) -> np.ndarray:
        """Whether ``(B, ..., 2)`` target cells are off the map or walls."""
        D = self.grid_size
        outside = np.any((targets < 0) | (targets >= D), axis=-1)
        clipped = np.clip(targets, 0, D - 1)
        b = np.arange(self.n_envs).reshape((-1,) + (1,) * (targets.ndim - 2))
        return outside | self.walls[b, clipped[..., 0], clipped[..., 1]]

    def prey_moves(self) -> np.ndarray:
        """``(B,)`` escape move (index into MOVES) of the prey under ``config.prey_rule``.

        mmss: each predator in sight (Chebyshev <= vision) adds 1/d (Manhattan) to the directions away from it;
        a direction toward an adjacent predator gets -1000; blocked directions -inf; STAY scores 0, or -500
        when two or more directions are blocked. The first best move in the order UP, RIGHT, DOWN, LEFT, STAY
        wins, so with nobody in sight the prey drifts UP, then RIGHT, as the authors' prey does.
        threatened: the same scores over predators within 2 * vision, and STAY when there are none.
        """
        c = self.config
        radius = c.vision if c.prey_rule == "mmss" else 2 * c.vision
        delta = self.predators - self.prey[:, None, :]  # (B, N, 2)
        dr, dc = delta[..., 0], delta[..., 1]
        manhattan = np.abs(dr) + np.abs(dc)
        in_sight = (np.maximum(np.abs(dr), np.abs(dc)) <= radius) & (manhattan > 0)
        weight = np.where(in_sight, 1.0 / np.maximum(manhattan, 1), 0.0)
        scores = np.zeros((self.n_envs, 5))
        scores[:, 0] = (weight * (dr > 0)).sum(1)  # predator below -> flee UP
        scores[:, 1] = (weight * (dc < 0)).sum(1)  # predator left -> flee RIGHT
        scores[:, 2] = (weight * (dr < 0)).sum(1)  # predator above -> flee DOWN
        scores[:, 3] = (weight * (dc > 0)).sum(1)  # predator right -> flee LEFT
        adjacent = (manhattan[:, :, None] == 1) & np.all(delta[:, :, None, :] == MOVES[None, None, :4], axis=-1)
        scores[:, :4] -= 1000.0 * adjacent.any(1)
        blocked = self._blocked(self.prey[:, None, :] + MOVES[None, :4])
        scores[:, :4][blocked] = -np.inf
        scores[:, 4] = np.where(blocked.sum(1) >= 2, -500.0, 0.0)
        moves = scores.argmax(1)
        if c.prey_rule == "threatened":
            moves = np.where(in_sight.any(1), moves, STAY)
        return moves

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        actions = self.check_actions(actions)
        c = self.config
        if c.moving_prey:
            escaping = ~self.captured
            self.prey = np.where(escaping[:, None], self.prey + MOVES[self.prey_moves()], self.prey)
        targets = self.predators + MOVES[actions]
        moving = ~self.frozen & ~self._blocked(targets)
        self.predators = np.where(moving[..., None], targets, self.predators)
        on_prey = np.all(self.predators == self.prey[:, None, :], axis=-1)
        self.frozen |= on_prey
        self.captured |= on_prey.any(1)
        self.t += 1
        n_on = on_prey.sum(1, keepdims=True)
        rewards = np.where(on_prey, c.prey_reward * n_on, c.step_penalty).astype(np.float32)
        first_capture = on_prey.all(1) & (self.capture_step == c.max_steps)
        self.capture_step[first_capture] = self.t[first_capture]
        if c.belief_grid:
            self._update_recency()
        return rewards, np.zeros(self.n_envs, dtype=bool)

    def _update_recency(self) -> None:
        """Decay every explored-recency map, then mark the current windows as just seen."""
        np.subtract(self.own_recency, np.float32(self.config.recency_decay), out=self.own_recency)
        np.maximum(self.own_recency, 0.0, out=self.own_recency)
        self._mark_seen(np.arange(self.n_envs))

    def _mark_seen(self, idx: np.ndarray) -> None:
        """Set each predator's window (clipped to the map) to 1 in its own recency map, for games ``idx``."""
        D, N = self.grid_size, self.n_agents
        rows, cols = (np.clip(x, 0, D - 1) for x in self._window_cells(self.predators[idx]))
        maps = (idx[:, None] * N + np.arange(N))[:, :, None, None]
        np.put(self.own_recency, (maps * D + rows) * D + cols, 1.0)

    def team_recency(self) -> np.ndarray:
        """``(B, N, D, D)`` recency of the union of the teammates' windows.

        Recency falls with the time since a cell was last seen, so the union's recency is the max of the
        teammates' own maps: computed here (prefix and suffix maxima over agents) instead of being tracked.
        """
        own, team, N = self.own_recency, self._recency[1], self.n_agents
        team[:, 0] = 0.0
        for i in range(1, N):
            np.maximum(team[:, i - 1], own[:, i - 1], out=team[:, i])
        later = own[:, N - 1].copy()
        for i in range(N - 2, -1, -1):
            np.maximum(team[:, i], later, out=team[:, i])
            np.maximum(later, own[:, i], out=later)
        return team

    # ------------------------------------------------------------------------------------- observations
    def observe(self) -> np.ndarray:
        if self.config.obs_encoding == "ic3net":
            return self._observe_ic3net()
        B, N, D, v = self.n_envs, self.n_agents, self.grid_size, self.vision
        size = 2 * v + 1
        # outside + walls from the cached padded grid; prey and teammates placed by relative position
        windows = gather_windows(self._static, self.predators[..., 0], self.predators[..., 1], v)  # (B, N, W*W, 4)
        prey = self.prey[:, None, :] - self.predators + v  # (B, N, 2) in window coordinates
        bi, ni = np.nonzero(np.all((prey >= 0) & (prey < size), axis=-1))
        windows[bi, ni, prey[bi, ni, 0] * size + prey[bi, ni, 1], 2] = 1.0
        rel, visible = self._teammates_in_window()
        cell = (np.arange(B * N).reshape(B, N, 1) * size + rel[..., 0]) * size + rel[..., 1]
        windows[..., 3] = np.bincount(cell[visible], minlength=B * N * size * size).reshape(B, N, size * size)
        own = self.predators.astype(np.float32) / np.float32(D - 1)
        return np.concatenate([windows.reshape(B, N, -1), own], axis=-1)

    def _window_cells(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map rows ``(K, N, W, 1)`` and columns ``(K, N, 1, W)`` of each predator's window (may lie off the map)."""
        offsets = np.arange(-self.vision, self.vision + 1)
        return pos[:, :, 0, None, None] + offsets[:, None], pos[:, :, 1, None, None] + offsets[None, :]

    def _teammates_in_window(self) -> tuple[np.ndarray, np.ndarray]:
        """Predator j's cell in viewer i's window ``(B, i, j, 2)``, and whether it is inside it (j != i)."""
        size = 2 * self.vision + 1
        rel = self.predators[:, None, :, :] - self.predators[:, :, None, :] + self.vision
        visible = np.all((rel >= 0) & (rel < size), axis=-1) & ~np.eye(self.n_agents, dtype=bool)
        return rel, visible

    def _observe_ic3net(self) -> np.ndarray:
        B, N, D, v = self.n_envs, self.n_agents, self.grid_size, self.vision
        size = 2 * v + 1
        rows, cols = np.broadcast_arrays(*self._window_cells(self.predators))
        inside = (rows >= 0) & (rows < D) & (cols >= 0) & (cols < D)
        obs = np.zeros((B, N, size, size, self.vocab), dtype=np.float32)
        cell_class = np.where(inside, rows * D + cols, D * D + 1)
        np.put_along_axis(obs, cell_class[..., None], 1.0, axis=-1)
        b = np.arange(B)[:, None, None, None]
        r_in, c_in = np.clip(rows, 0, D - 1), np.clip(cols, 0, D - 1)
        obs[..., D * D + 3] += inside & self.walls[b, r_in, c_in]
        prey_here = inside & (rows == self.prey[:, None, None, None, 0]) & (cols == self.prey[:, None, None, None, 1])
        obs[..., D * D + 2] += prey_here
        rel, visible = self._teammates_in_window()
        visible |= np.eye(N, dtype=bool)  # the authors' encoding marks the viewer's own identity too
        bi, vi, ti = np.nonzero(visible)
        obs[bi, vi, rel[bi, vi, ti, 0], rel[bi, vi, ti, 1], D * D + 4 + ti] += 1.0
        return obs.reshape(B, N, -1)

    @property
    def obs_bounds(self) -> tuple[float, float]:
        # one-hot cells and positions in [0, 1]; the compact teammate channel counts the others on a cell
        return 0.0, 1.0 if self.config.obs_encoding == "ic3net" else float(max(1, self.n_agents - 1))

    def entity_visibility(self) -> np.ndarray:
        """``(B, N, E)``: entity e (every predator, then the prey) inside predator n's window."""
        entities = np.concatenate([self.predators, self.prey[:, None, :]], axis=1)
        distance = np.abs(self.predators[:, :, None, :] - entities[:, None, :, :]).max(-1)
        return distance <= self.vision

    def alive(self) -> np.ndarray:
        return self._alive

    def extras(self, belief_grid: bool = True, teacher: bool = False) -> dict[str, np.ndarray]:
        D = self.grid_size
        entities = np.concatenate([self.predators, self.prey[:, None, :]], axis=1)
        out = {
            "alive": self._alive.copy(),
            "positions": entities.astype(np.float32) / np.float32(D - 1),
        }
        if self.config.belief_grid and belief_grid:
            G = self.config.belief_grid_size
            out["belief_grid"] = np.empty((self.n_envs, self.n_agents, 3, G, G), dtype=np.float32)
            out["belief_grid"][:, :, 0] = self._pooled_walls[:, None]
            self.team_recency()
            mean_pool(self._recency, G, out=out["belief_grid"][:, :, 1:].transpose(2, 0, 1, 3, 4))
        return out

    def episode_metrics(self) -> dict[str, np.ndarray]:
        success = np.all(self.predators == self.prey[:, None, :], axis=(1, 2))
        return {"success": success.astype(np.float32), "steps_to_capture": self.capture_step.astype(np.float32)}

    # ------------------------------------------------------------------------------------------ rendering
    def render_ansi(self, index: int) -> str:
        D = self.grid_size
        cells = np.full((D, D), ".", dtype="<U1")
        cells[self.walls[index]] = "#"
        for i, (r, c) in enumerate(self.predators[index]):
            cells[r, c] = str(i % 10) if cells[r, c] in ".#" else "+"
        r, c = self.prey[index]
        cells[r, c] = "*" if self.captured[index] else "P"
        header = f"t={self.t[index]}  prey={'caught' if self.captured[index] else 'free'}"
        return "\n".join([header, *("".join(row) for row in cells)])

    def render_rgb(self, index: int) -> np.ndarray:
        colors = np.full((self.grid_size, self.grid_size, 3), 245, dtype=np.uint8)
        colors[self.walls[index]] = (60, 60, 60)
        image = paint_cells(colors)
        paint_marks(image, self.prey[index], (220, 40, 40))
        free = self.predators[index][~self.frozen[index]]
        paint_marks(image, free, (40, 90, 220))
        paint_marks(image, self.predators[index][self.frozen[index]], (40, 170, 60))
        return image
