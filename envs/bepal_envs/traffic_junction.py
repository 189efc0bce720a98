"""Traffic Junction, batched: cars enter a road network, follow fixed routes, and must not collide.

Rules (as in IC3Net/MAGIC): at reset every car is outside the system. After the actions of
a step, each arrival point adds one car with probability ``add_rate`` while fewer than N cars are in the
system (a random car id outside the system, a uniformly random route of that arrival point, placed on the
route's first cell). Actions: 0 GAS (advance one cell along the route), 1 BRAKE. GAS on the route's last cell
takes the car out of the system. Reward per car in the system: ``time_penalty * tau`` (tau = steps since it
entered) plus ``collision_penalty`` for every step it shares a cell with another car. Success: no collision
during the episode. Episodes always last ``max_steps``. Traffic drives on the right.

Layouts: ``easy`` two one-way roads crossing (2 routes), ``medium`` two two-way roads (4 arrival points x 3
routes), ``hard`` four two-way roads and four junctions (8 arrival points x 7 routes; a car chooses
straight/right/left at its first two junctions and goes straight afterwards).

Observations (``obs_encoding="compact"``): for each of the ``(2v+1)^2`` window cells, ``[road, number of
other cars]``, then ``[last action, route id / (routes - 1), row / (D-1), col / (D-1)]`` and the one-hot
heading of the car's next move (N, E, S, W). ``obs_encoding="ic3net"``: ``[last action, route id / (routes-1)]``
then the window cells one-hot over IC3Net's vocabulary (road-cell id, OUTSIDE, CAR count). Cars outside the
system observe all zeros.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

import numpy as np

from bepal_envs.core import BatchedGame, check_choice, check_fields, gather_windows, paint_cells, random_argmax

LAYOUTS = ("easy", "medium", "hard")
OBS_ENCODINGS = ("compact", "ic3net")
GAS, BRAKE = 0, 1
HEADINGS = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=np.int64)  # N, E, S, W
SOUTH, NORTH, EAST, WEST = (1, 0), (-1, 0), (0, 1), (0, -1)


# the valid range of each numeric TrafficJunctionConfig field (types come from its annotations)
LIMITS: dict[str, tuple[float | None, float | None]] = {
    "grid_size": (3, None),
    "n_cars": (1, None),
    "add_rate": (0.0, 1.0),
    "vision": (0, None),
    "max_steps": (1, None),
}


@dataclass
class TrafficJunctionConfig:
    """Parameters of Traffic Junction; every one can be overridden.

    :param grid_size: side D of the grid (easy: odd; medium: even; hard: a multiple of 3, >= 9)
    :param layout: ``"easy"``, ``"medium"`` or ``"hard"``
    :param n_cars: maximum number of cars N in the system (the agents)
    :param add_rate: probability per step and arrival point that a car enters
    :param vision: window radius
    :param max_steps: episode length
    :param obs_encoding: ``"compact"`` or ``"ic3net"``
    :param time_penalty: reward per car per step, multiplied by the steps since the car entered
    :param collision_penalty: reward of a car for each step it shares a cell with another car
    """

    grid_size: int = 18
    layout: str = "hard"
    n_cars: int = 20
    add_rate: float = 0.05
    vision: int = 1
    max_steps: int = 80
    obs_encoding: str = "compact"
    time_penalty: float = -0.01
    collision_penalty: float = -10.0

    def __post_init__(self) -> None:
        check_fields(self, LIMITS)
        check_choice("layout", self.layout, LAYOUTS)
        check_choice("obs_encoding", self.obs_encoding, OBS_ENCODINGS)
        D = self.grid_size
        rules = {"easy": D % 2 == 1 and D >= 3, "medium": D % 2 == 0 and D >= 6, "hard": D % 3 == 0 and D >= 9}
        if not rules[self.layout]:
            raise ValueError(
                f"grid_size={D} does not fit layout {self.layout!r} "
                "(easy: odd >= 3, medium: even >= 6, hard: multiple of 3 >= 9)"
            )


class Network(NamedTuple):
    """The road network of a layout, with every route spelled out cell by cell."""

    road: np.ndarray  # (D, D) bool
    paths: np.ndarray  # (P, L_max, 2) int, padded with the last cell
    headings: np.ndarray  # (P, L_max) index into HEADINGS of the move out of each cell
    lengths: np.ndarray  # (P,)
    arrival_start: np.ndarray  # (A,) first route id of each arrival point
    arrival_count: np.ndarray  # (A,) routes per arrival point
    cell_ids: np.ndarray  # (D, D) IC3Net road-cell ids (-1 off road)
    n_cell_ids: int


def _layout(layout: str, D: int) -> tuple[dict[int, tuple[int, int]], dict[int, tuple[int, int]], list, int, list]:
    """Rows and columns of the roads with their driving direction, arrival points, decisions, id blocks."""
    if layout == "easy":
        m = D // 2
        rows, cols = {m: EAST}, {m: SOUTH}
        arrivals = [((0, m), SOUTH), ((m, 0), EAST)]
        return rows, cols, arrivals, 0, [np.s_[m, :], np.s_[:, m]]
    if layout == "medium":
        m = D // 2
        rows, cols = {m - 1: WEST, m: EAST}, {m - 1: SOUTH, m: NORTH}
        arrivals = [((0, m - 1), SOUTH), ((D - 1, m), NORTH), ((m, 0), EAST), ((m - 1, D - 1), WEST)]
        return rows, cols, arrivals, 1, [np.s_[m - 1 : m + 1, :], np.s_[:, m - 1 : m + 1]]
    a, b = D // 3, 2 * D // 3
    rows = {a - 2: WEST, a - 1: EAST, b: WEST, b + 1: EAST}
    cols = {a - 2: SOUTH, a - 1: NORTH, b: SOUTH, b + 1: NORTH}
    arrivals = [
        ((0, a - 2), SOUTH),
        ((0, b), SOUTH),
        ((a - 1, 0), EAST),
        ((b + 1, 0), EAST),
        ((D - 1, a - 1), NORTH),
        ((D - 1, b + 1), NORTH),
        ((a - 2, D - 1), WEST),
        ((b, D - 1), WEST),
    ]
    blocks = [np.s_[a - 2 : a, :], np.s_[b : b + 2, :], np.s_[:, a - 2 : a], np.s_[:, b : b + 2]]
    return rows, cols, arrivals, 2, blocks


def _turn_right(h: tuple[int, int]) -> tuple[int, int]:
    return (h[1], -h[0])


def _turn_left(h: tuple[int, int]) -> tuple[int, int]:
    return (-h[1], h[0])


@cache
def build_network(layout: str, D: int) -> Network:
    """Trace every route of ``layout`` on a ``D x D`` grid (in IC3Net's order: straight, right, left)."""
    rows, cols, arrivals, decisions, blocks = _layout(layout, D)
    road = np.zeros((D, D), dtype=bool)
    for r in rows:
        road[r, :] = True
    for c in cols:
        road[:, c] = True
    junction = np.zeros((D, D), dtype=bool)
    junction[np.ix_(list(rows), list(cols))] = True

    def add(p: tuple[int, int], h: tuple[int, int]) -> tuple[int, int]:
        return (p[0] + h[0], p[1] + h[1])

    def inside(p: tuple[int, int]) -> bool:
        return 0 <= p[0] < D and 0 <= p[1] < D

    def walk(path: list, heading: tuple[int, int], left: int) -> list[list]:
        """All routes continuing ``path`` (whose last cell is the car's) in direction ``heading``."""
        while True:
            cell = path[-1]
            nxt = add(cell, heading)
            if not inside(nxt):
                return [path]
            if left > 0 and junction[nxt] and not junction[cell]:
                ahead = add(nxt, heading)
                return [
                    *walk([*path, nxt, ahead], heading, left - 1),
                    *walk([*path, nxt], _turn_right(heading), left - 1),
                    *walk([*path, nxt, ahead, add(ahead, _turn_left(heading))], _turn_left(heading), left - 1),
                ]
            path = [*path, nxt]

    routes: list[list] = []
    starts, counts = [], []
    for cell, heading in arrivals:
        found = walk([cell], heading, decisions)
        starts.append(len(routes))
        counts.append(len(found))
        routes.extend(found)
    lengths = np.array([len(r) for r in routes])
    paths = np.zeros((len(routes), lengths.max(), 2), dtype=np.int64)
    headings = np.zeros((len(routes), lengths.max()), dtype=np.int64)
    for i, route in enumerate(routes):
        cells = np.array(route)
        paths[i, : len(route)] = cells
        paths[i, len(route) :] = cells[-1]
        moves = np.diff(cells, axis=0)
        moves = np.concatenate([moves, moves[-1:]])  # the last cell leaves the map the way it came
        headings[i, : len(route)] = np.argmax(np.all(moves[:, None, :] == HEADINGS[None], axis=-1), axis=1)
    cell_ids = np.full((D, D), -1, dtype=np.int64)
    start = 0
    for block in blocks:
        size = cell_ids[block].size
        cell_ids[block] = np.arange(start, start + size).reshape(cell_ids[block].shape)
        start += size
    return Network(road, paths, headings, lengths, np.array(starts), np.array(counts), cell_ids, start)


class TrafficJunction(BatchedGame):
    """Batched Traffic Junction (see the module docstring for rules and observation layouts)."""

    agent_name = "car"
    noop_action = BRAKE
    metric_names = ("success", "collisions")
    score = ("success", True)
    vector_target = "cars"
    config: TrafficJunctionConfig

    def __init__(self, config: TrafficJunctionConfig, n_envs: int, seed: int | None = None) -> None:
        super().__init__(config, n_envs, seed)
        c = config
        self.grid_size, self.n_agents, self.vision, self.max_steps = c.grid_size, c.n_cars, c.vision, c.max_steps
        self.n_actions = 2
        self.net = build_network(c.layout, c.grid_size)
        self.n_routes = len(self.net.lengths)
        window = (2 * c.vision + 1) ** 2
        D, v, B, N = c.grid_size, c.vision, n_envs, c.n_cars
        padded = D + 2 * v
        if c.obs_encoding == "compact":
            self.obs_dim = window * 2 + 8
            self._static = np.zeros((padded, padded, 2), dtype=np.float32)
            self._static[v : v + D, v : v + D, 0] = self.net.road
        else:
            # vocabulary: road-cell ids, OUTSIDE, (unused), CAR
            self.vocab = self.net.n_cell_ids + 3
            self.obs_dim = 2 + window * self.vocab
            cell_class = np.full((padded, padded), self.net.n_cell_ids, dtype=np.int64)
            cell_class[v : v + D, v : v + D] = np.where(self.net.cell_ids >= 0, self.net.cell_ids, self.net.n_cell_ids)
            self._static = np.zeros((padded, padded, self.vocab), dtype=np.float32)
            np.put_along_axis(self._static, cell_class[..., None], 1.0, axis=-1)
        self._alive = np.zeros((B, N), dtype=bool)
        self.route = np.zeros((B, N), dtype=np.int64)
        self.progress = np.zeros((B, N), dtype=np.int64)
        self.wait = np.zeros((B, N), dtype=np.int64)
        self.last_action = np.zeros((B, N), dtype=np.int64)
        self.crashed = np.zeros((B, N), dtype=bool)
        self.entered = np.zeros((B, N), dtype=bool)
        self.collisions = np.zeros(B, dtype=np.int64)
        self.cars_added = np.zeros(B, dtype=np.int64)
        self.reset()

    def _reset_games(self, idx: np.ndarray) -> None:
        for array in (self._alive, self.route, self.progress, self.wait, self.last_action, self.crashed, self.entered):
            array[idx] = 0
        self.collisions[idx] = 0
        self.cars_added[idx] = 0

    @property
    def positions(self) -> np.ndarray:
        """``(B, N, 2)`` cells of the cars; cars outside the system sit at (0, 0)."""
        cells = self.net.paths[self.route, self.progress]
        return np.where(self._alive[..., None], cells, 0)

    def _add_cars(self) -> None:
        """Each arrival point, in turn, adds a car with probability add_rate while the system has room."""
        net, B = self.net, self.n_envs
        for start, count in zip(net.arrival_start, net.arrival_count, strict=True):
            room = self._alive.sum(1) < self.n_agents
            adding = room & (self.rng.random(B) <= self.config.add_rate)
            car = random_argmax(self.rng, ~self._alive)
            route = start + (self.rng.random(B) * count).astype(np.int64)
            games = np.flatnonzero(adding)
            cars = car[games]
            self._alive[games, cars] = True
            self.route[games, cars] = route[games]
            self.progress[games, cars] = 0
            self.wait[games, cars] = 0
            self.last_action[games, cars] = GAS
            self.entered[games, cars] = True
            self.cars_added[games] += 1

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        actions = self.check_actions(actions)
        c, B, D = self.config, self.n_envs, self.grid_size
        alive = self._alive
        self.wait += alive
        self.last_action = np.where(alive, actions, self.last_action)
        gas = alive & (actions == GAS)
        self.progress += gas
        done = gas & (self.progress >= self.net.lengths[self.route])
        alive &= ~done
        self.progress[done] = 0
        self.wait[done] = 0
        self.entered[:] = False
        self._add_cars()
        pos = self.positions
        cell = (np.arange(B)[:, None] * D + pos[..., 0]) * D + pos[..., 1]
        counts = np.bincount(cell[alive], minlength=B * D * D)
        self.crashed = alive & (counts[cell] >= 2)
        self.collisions += (counts.reshape(B, -1) >= 2).sum(1)
        self.t += 1
        rewards = c.time_penalty * self.wait + c.collision_penalty * self.crashed
        return (rewards * alive).astype(np.float32), np.zeros(B, dtype=bool)

    def observe(self) -> np.ndarray:
        B, N, D, v = self.n_envs, self.n_agents, self.grid_size, self.vision
        pos, alive = self.positions, self._alive
        padded = D + 2 * v
        car_channel = 1 if self.config.obs_encoding == "compact" else self.vocab - 1
        grid = np.broadcast_to(self._static, (B, *self._static.shape)).copy()
        flat = (np.arange(B)[:, None] * padded + pos[..., 0] + v) * padded + pos[..., 1] + v
        grid[..., car_channel] = np.bincount(flat[alive], minlength=B * padded * padded).reshape(B, padded, padded)
        windows = gather_windows(grid, pos[..., 0], pos[..., 1], v)  # (B, N, W*W, C)
        route_id = self.route.astype(np.float32) / np.float32(max(self.n_routes - 1, 1))
        own = [self.last_action.astype(np.float32), route_id]
        if self.config.obs_encoding == "compact":
            windows[:, :, (2 * v + 1) ** 2 // 2, 1] -= 1.0  # other cars only
            heading = np.eye(4, dtype=np.float32)[self.net.headings[self.route, self.progress]]
            scale = np.float32(D - 1)
            own += [pos[..., 0] / scale, pos[..., 1] / scale]
            obs = np.concatenate([windows.reshape(B, N, -1), np.stack(own, -1), heading], axis=-1)
        else:
            obs = np.concatenate([np.stack(own, -1), windows.reshape(B, N, -1)], axis=-1)
        obs[~alive] = 0.0
        return obs.astype(np.float32, copy=False)

    @property
    def obs_bounds(self) -> tuple[float, float]:
        # flags, one-hots and normalised positions in [0, 1]; car channels count the cars on a cell
        return 0.0, float(max(1, self.n_agents))

    def alive(self) -> np.ndarray:
        return self._alive

    def extras(self, belief_grid: bool = True, teacher: bool = False) -> dict[str, np.ndarray]:
        return {
            "alive": self._alive.copy(),
            "agent_starts": self.entered.copy(),
            "positions": self.positions.astype(np.float32) / np.float32(self.grid_size - 1),
        }

    def episode_metrics(self) -> dict[str, np.ndarray]:
        return {"success": (self.collisions == 0).astype(np.float32), "collisions": self.collisions.astype(np.float32)}

    def render_ansi(self, index: int) -> str:
        D = self.grid_size
        cells = np.where(self.net.road, ".", " ").astype("<U1")
        pos, alive = self.positions[index], self._alive[index]
        for i in np.flatnonzero(alive):
            r, c = pos[i]
            heading = self.net.headings[self.route[index, i], self.progress[index, i]]
            cells[r, c] = "X" if self.crashed[index, i] else "^>v<"[heading]
        header = f"t={self.t[index]}  cars={alive.sum()}  collisions={self.collisions[index]}"
        return "\n".join([header, *("".join(row) for row in cells[:D])])

    def render_rgb(self, index: int) -> np.ndarray:
        colors = np.where(self.net.road[..., None], 235, 90).astype(np.uint8).repeat(3, -1)
        pos, alive = self.positions[index], self._alive[index]
        crashed = self.crashed[index]
        colors[pos[alive & ~crashed, 0], pos[alive & ~crashed, 1]] = (40, 90, 220)
        colors[pos[alive & crashed, 0], pos[alive & crashed, 1]] = (220, 40, 40)
        return paint_cells(colors)
