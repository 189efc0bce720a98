"""Robotic Warehouse (the ``rware`` package, 2.0.0) as a batched game, with a BFS teacher.

Each of the ``B`` games is an ``rware.warehouse.Warehouse``; its rules (moves, collision resolution,
deliveries, new requests) are rware's own. What this adapter changes:

* rware builds every agent's observation in Python after each step (about half its step time). Here the
  warehouses skip that and the observations of all games are cut out of stacked grids at once; the layout is
  rware's flattened one (``[x, y, carrying, direction one-hot, on_highway]`` then, per window cell in
  row-major order, ``[has_agent, direction one-hot, has_shelf, requested]``; an empty cell's direction
  reads UP, as in rware).
* The 500-step limit is a truncation (rware reports it as termination): the warehouses run without a limit
  and :class:`~bepal_envs.vec_env.TeamVecEnv` cuts the episodes.
* Extras for a learner: ``positions`` of every agent then every requested shelf (row, col normalised by the
  grid size - 1), ``entity_features`` ``[direction one-hot, carrying, is_request]`` per entity, and on
  request ``teacher_action``, the BFS teacher's joint action (training-only data, never observed).

Metrics per episode: ``deliveries`` (team total) and ``deliveries_per_agent`` (the paper's "reward").

One module past ~450 lines on purpose: the adapter, its fast observations and its teacher share the
warehouses' internal state, which no other module should reach into.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from bepal_envs.core import BatchedGame, check_choice, check_fields, gather_windows, paint_cells, paint_marks

SIZES = {"tiny": (1, 3), "small": (2, 3), "medium": (2, 5), "large": (3, 5)}
REWARD_TYPES = ("individual", "global", "two_stage")
NOOP, FORWARD, LEFT, RIGHT, TOGGLE_LOAD = range(5)
# rware's Direction values: UP 0, DOWN 1, LEFT 2, RIGHT 3; (d_row, d_col) of a FORWARD move
_MOVES = np.array([[-1, 0], [1, 0], [0, -1], [0, 1]])
# clockwise order UP, RIGHT, DOWN, LEFT and the position of each direction in it
_CLOCKWISE = np.array([0, 3, 1, 2])
_CLOCK_POS = np.argsort(_CLOCKWISE)


# the valid range of each numeric WarehouseConfig field (types come from its annotations)
LIMITS: dict[str, tuple[float | None, float | None]] = {
    "n_agents": (1, None),
    "request_queue_size": (1, None),
    "sensor_range": (0, None),
    "column_height": (1, None),
    "max_steps": (1, None),
    "n_workers": (1, None),
}


@dataclass
class WarehouseConfig:
    """Parameters of Robotic Warehouse.

    :param size: ``"tiny"``, ``"small"``, ``"medium"`` or ``"large"`` (rware's shelf rows and columns)
    :param n_agents: robots
    :param request_queue_size: shelves requested at any time
    :param sensor_range: observation window radius
    :param column_height: shelves per column
    :param max_steps: episode length (a truncation)
    :param reward_type: ``"individual"`` (+1 to the deliverer), ``"global"`` or ``"two_stage"``
    :param normalised_coordinates: observe the own position in [0, 1] instead of integer cells
    :param n_workers: processes that step the games (1: in this process)
    """

    size: str = "tiny"
    n_agents: int = 4
    request_queue_size: int = 4
    sensor_range: int = 1
    column_height: int = 8
    max_steps: int = 500
    reward_type: str = "individual"
    normalised_coordinates: bool = True
    n_workers: int = 1

    def __post_init__(self) -> None:
        check_fields(self, LIMITS)
        check_choice("size", self.size, tuple(SIZES))
        check_choice("reward_type", self.reward_type, REWARD_TYPES)


def _warehouse_class() -> type:
    """A ``Warehouse`` that skips rware's per-agent Python observations (built batched here instead)."""
    try:
        from rware.warehouse import Warehouse
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError('Robotic Warehouse needs the rware package: pip install -c constraints.txt -e ".[rware]"') from error

    class _BatchedObsWarehouse(Warehouse):
        def _make_obs(self, agent: Any) -> None:
            return None

        def step(self, actions: list[int]) -> tuple[None, list[float], bool, bool, dict]:
            return _step(self, actions)

    return _BatchedObsWarehouse


def _step(self: Any, actions: list[int]) -> tuple[None, list[float], bool, bool, dict]:
    """rware 2.0.0's ``Warehouse.step`` (msg_bits=0, no time limit), with one shortcut in :func:`_failed_moves`."""
    from rware.warehouse import Action

    for agent, action in zip(self.agents, actions, strict=True):
        agent.req_action = Action(action)
    for agent in _failed_moves(self):
        agent.req_action = Action.NOOP
    rewards = np.zeros(self.n_agents)
    _apply_actions(self, rewards)
    self._recalc_grid()
    shelf_delivered = _deliver(self, rewards)
    self._cur_inactive_steps = 0 if shelf_delivered else self._cur_inactive_steps + 1
    self._cur_steps += 1
    return None, list(rewards), False, False, {}


def _failed_moves(self: Any) -> set:
    """The robots whose FORWARD rware's collision rules refuse.

    rware resolves moves with a networkx graph of every robot's (cell -> requested cell) edge. When no
    robot requests another robot's cell or the cell another robot requests, every component of that graph
    is a single robot and rware commits them all; the shortcut concludes the same without the graph (a test
    steps both versions side by side). Otherwise the graph code below is rware's, unchanged.
    """
    import networkx as nx
    from rware.warehouse import _LAYER_AGENTS, _LAYER_SHELFS, Action

    agents, grid = self.agents, self.grid
    starts, targets = [], []
    for agent in agents:
        start = agent.x, agent.y
        target = agent.req_location(self.grid_size)
        if (
            agent.carrying_shelf
            and start != target
            and grid[_LAYER_SHELFS, target[1], target[0]]
            and not (
                grid[_LAYER_AGENTS, target[1], target[0]]
                and agents[grid[_LAYER_AGENTS, target[1], target[0]] - 1].carrying_shelf
            )
        ):
            agent.req_action = Action.NOOP  # a loaded robot cannot move into a standing shelf
            target = start
        starts.append(start)
        targets.append(target)
    wanted = [t for s, t in zip(starts, targets, strict=True) if s != t]
    if not set(wanted) & set(starts) and len(set(wanted)) == len(wanted):
        return set()
    committed = set()
    G = nx.DiGraph()
    for start, target in zip(starts, targets, strict=True):
        G.add_edge(start, target)
    for comp in [G.subgraph(c).copy() for c in nx.weakly_connected_components(G)]:
        try:
            cycle = nx.algorithms.find_cycle(comp)
            if len(cycle) == 2:
                continue
            for edge in cycle:
                agent_id = grid[_LAYER_AGENTS, edge[0][1], edge[0][0]]
                if agent_id > 0:
                    committed.add(agent_id)
        except nx.NetworkXNoCycle:
            for x, y in nx.algorithms.dag_longest_path(comp):
                agent_id = grid[_LAYER_AGENTS, y, x]
                if agent_id:
                    committed.add(agent_id)
    return set(agents) - {agents[id_ - 1] for id_ in committed}


def _apply_actions(self: Any, rewards: np.ndarray) -> None:
    from rware.warehouse import _LAYER_SHELFS, Action, RewardType

    for agent in self.agents:
        agent.prev_x, agent.prev_y = agent.x, agent.y
        if agent.req_action == Action.FORWARD:
            agent.x, agent.y = agent.req_location(self.grid_size)
            if agent.carrying_shelf:
                agent.carrying_shelf.x, agent.carrying_shelf.y = agent.x, agent.y
        elif agent.req_action in [Action.LEFT, Action.RIGHT]:
            agent.dir = agent.req_direction()
        elif agent.req_action == Action.TOGGLE_LOAD and not agent.carrying_shelf:
            shelf_id = self.grid[_LAYER_SHELFS, agent.y, agent.x]
            if shelf_id:
                agent.carrying_shelf = self.shelfs[shelf_id - 1]
        elif agent.req_action == Action.TOGGLE_LOAD and agent.carrying_shelf:
            if not self._is_highway(agent.x, agent.y):
                agent.carrying_shelf = None
                if agent.has_delivered and self.reward_type == RewardType.TWO_STAGE:
                    rewards[agent.id - 1] += 0.5
                agent.has_delivered = False


def _deliver(self: Any, rewards: np.ndarray) -> bool:
    """Requested shelves on goals: reward and replace the requests (rware's rules). Whether one was delivered."""
    from rware.warehouse import _LAYER_AGENTS, _LAYER_SHELFS, RewardType

    delivered = False
    for y, x in self.goals:  # rware's naming: goals are (x, y) and the grid is indexed [layer, y, x]
        shelf_id = self.grid[_LAYER_SHELFS, x, y]
        if not shelf_id or self.shelfs[shelf_id - 1] not in self.request_queue:
            continue
        shelf = self.shelfs[shelf_id - 1]
        delivered = True
        candidates = [s for s in self.shelfs if s not in self.request_queue]
        self.request_queue[self.request_queue.index(shelf)] = self.np_random.choice(candidates)
        agent_id = self.grid[_LAYER_AGENTS, x, y]
        if self.reward_type == RewardType.GLOBAL:
            rewards += 1
        elif self.reward_type == RewardType.INDIVIDUAL:
            rewards[agent_id - 1] += 1
        elif self.reward_type == RewardType.TWO_STAGE:
            self.agents[agent_id - 1].has_delivered = True
            rewards[agent_id - 1] += 0.5
    return delivered


class RoboticWarehouse(BatchedGame):
    """``n_envs`` rware warehouses stepped in one process (see :class:`WarehouseConfig` for the settings)."""

    agent_name: ClassVar[str] = "robot"
    noop_action: ClassVar[int] = NOOP
    metric_names: ClassVar[tuple[str, ...]] = ("deliveries", "deliveries_per_agent")
    score: ClassVar[tuple[str, bool]] = ("deliveries_per_agent", True)
    vector_target: ClassVar[str] = "state"
    has_teacher: ClassVar[bool] = True
    config: WarehouseConfig

    def __init__(self, config: WarehouseConfig, n_envs: int, seed: int | None = None) -> None:
        super().__init__(config, n_envs, seed)
        from rware.warehouse import RewardType

        c = config
        shelf_rows, shelf_columns = SIZES[c.size]
        reward_type = RewardType[c.reward_type.upper()]
        cls = _warehouse_class()
        with warnings.catch_warnings():  # rware's float64 Box bounds; the adapter has its own spaces
            warnings.filterwarnings("ignore", message=".*precision lowered.*")
            self.warehouses = [
                cls(
                    shelf_columns=shelf_columns,
                    column_height=c.column_height,
                    shelf_rows=shelf_rows,
                    n_agents=c.n_agents,
                    msg_bits=0,
                    sensor_range=c.sensor_range,
                    request_queue_size=c.request_queue_size,
                    max_inactivity_steps=None,
                    max_steps=None,  # the time limit is TeamVecEnv's truncation
                    reward_type=reward_type,
                    normalised_coordinates=c.normalised_coordinates,
                )
                for _ in range(n_envs)
            ]
        first = self.warehouses[0]
        self.height, self.width = first.grid_size
        self.n_agents, self.n_actions, self.max_steps = c.n_agents, 5, c.max_steps
        self.n_requests = c.request_queue_size
        self.obs_dim = 8 + 7 * (2 * c.sensor_range + 1) ** 2
        self.highways = first.highways.astype(bool)
        self.goals = np.array([(y, x) for x, y in first.goals])  # (G, 2) as (row, col)
        B, N, Q = n_envs, c.n_agents, c.request_queue_size
        self.agent_pos = np.zeros((B, N, 2), dtype=np.int64)  # (row, col)
        self.agent_dir = np.zeros((B, N), dtype=np.int64)
        self.carrying = np.zeros((B, N), dtype=bool)
        self.carried_requested = np.zeros((B, N), dtype=bool)
        self.request_pos = np.zeros((B, Q, 2), dtype=np.int64)
        self.shelf_grid = np.zeros((B, self.height, self.width), dtype=bool)
        self.requested_grid = np.zeros((B, self.height, self.width), dtype=bool)
        self.deliveries = np.zeros((B, N), dtype=np.int64)
        self.reset()

    # ------------------------------------------------------------------------------------------ rules
    def _reset_games(self, idx: np.ndarray) -> None:
        seeds = self.rng.integers(2**31, size=len(idx))
        for i, seed in zip(idx, seeds, strict=True):
            self.warehouses[i].reset(seed=int(seed))
        self.deliveries[idx] = 0
        self._read_state(idx)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        actions = self.check_actions(actions).tolist()
        rewards = np.zeros((self.n_envs, self.n_agents), dtype=np.float32)
        for i, warehouse in enumerate(self.warehouses):
            _, reward, _, _, _ = warehouse.step(actions[i])
            rewards[i] = reward
        self.deliveries += self._delivered_by()  # counted from the state: the same for every reward type
        self._read_state(np.arange(self.n_envs))
        self.t += 1
        return rewards, np.zeros(self.n_envs, dtype=bool)

    def _delivered_by(self) -> np.ndarray:
        """``(B, N)``: 1 where an agent carrying a requested shelf stands on a goal after the step."""
        delivered = np.zeros((self.n_envs, self.n_agents), dtype=np.int64)
        for i, warehouse in enumerate(self.warehouses):
            for row, col in self.goals:
                agent_id = warehouse.grid[0, row, col]
                # the shelf was requested before the step; rware has replaced the request since
                if agent_id and self.carried_requested[i, agent_id - 1]:
                    delivered[i, agent_id - 1] = 1
        return delivered

    def _read_state(self, idx: np.ndarray) -> None:
        """Copy the state of the warehouses ``idx`` into the batched arrays."""
        for i in idx:
            warehouse = self.warehouses[i]
            requested = {shelf.id for shelf in warehouse.request_queue}
            for j, agent in enumerate(warehouse.agents):
                self.agent_pos[i, j] = agent.y, agent.x
                self.agent_dir[i, j] = agent.dir.value
                shelf = agent.carrying_shelf
                self.carrying[i, j] = shelf is not None
                self.carried_requested[i, j] = shelf is not None and shelf.id in requested
            for q, shelf in enumerate(warehouse.request_queue):
                self.request_pos[i, q] = shelf.y, shelf.x
            shelves = warehouse.grid[1]
            self.shelf_grid[i] = shelves > 0
            self.requested_grid[i] = np.isin(shelves, list(requested))

    # ---------------------------------------------------------------------------------- observations
    def observe(self) -> np.ndarray:
        B, N, H, W, r = self.n_envs, self.n_agents, self.height, self.width, self.config.sensor_range
        rows, cols = self.agent_pos[..., 0], self.agent_pos[..., 1]
        cells = np.zeros((B, H + 2 * r, W + 2 * r, 7), dtype=np.float32)
        # rware writes an empty (or outside) cell's direction as UP
        cells[..., 1] = 1.0
        inner = cells[:, r : r + H, r : r + W]
        games = np.repeat(np.arange(B), N)
        inner[games, rows.ravel(), cols.ravel(), 1] = 0.0
        inner[games, rows.ravel(), cols.ravel(), 0] = 1.0
        inner[games, rows.ravel(), cols.ravel(), 1 + self.agent_dir.ravel()] = 1.0
        inner[..., 5] = self.shelf_grid
        inner[..., 6] = self.requested_grid
        windows = gather_windows(cells, rows, cols, r).reshape(B, N, -1)
        xy = np.stack([cols, rows], -1).astype(np.float32)
        if self.config.normalised_coordinates:
            xy /= np.array([W - 1, H - 1], dtype=np.float32)
        own = [
            xy,
            self.carrying[..., None].astype(np.float32),
            np.eye(4, dtype=np.float32)[self.agent_dir],
            self.highways[rows, cols][..., None].astype(np.float32),
        ]
        return np.concatenate([*own, windows], axis=-1)

    def alive(self) -> np.ndarray:
        return np.ones((self.n_envs, self.n_agents), dtype=bool)

    def extras(self, belief_grid: bool = True, teacher: bool = False) -> dict[str, np.ndarray]:
        B, N, Q = self.n_envs, self.n_agents, self.n_requests
        scale = np.array([self.height - 1, self.width - 1], dtype=np.float32)
        features = np.zeros((B, N + Q, 6), dtype=np.float32)
        features[:, :N, :4] = np.eye(4, dtype=np.float32)[self.agent_dir]
        features[:, :N, 4] = self.carrying
        features[:, N:, 5] = 1.0
        out = {
            "alive": self.alive(),
            "positions": np.concatenate([self.agent_pos, self.request_pos], axis=1).astype(np.float32) / scale,
            "entity_features": features,
        }
        if teacher:
            out["teacher_action"] = teacher_actions(self)
        return out

    def episode_metrics(self) -> dict[str, np.ndarray]:
        total = self.deliveries.sum(1).astype(np.float32)
        return {"deliveries": total, "deliveries_per_agent": total / np.float32(self.n_agents)}

    # -------------------------------------------------------------------------------------- rendering
    def render_ansi(self, index: int) -> str:
        cells = np.where(self.highways, ".", " ").astype("<U1")
        cells[self.shelf_grid[index]] = "x"
        cells[self.requested_grid[index]] = "R"
        for row, col in self.goals:
            cells[row, col] = "G"
        for j, (row, col) in enumerate(self.agent_pos[index]):
            arrow = "^v<>"[self.agent_dir[index, j]]
            cells[row, col] = arrow if not self.carrying[index, j] else "*"
        header = f"t={self.t[index]}  deliveries={self.deliveries[index].sum()}"
        return "\n".join([header, *("".join(row) for row in cells)])

    def render_rgb(self, index: int) -> np.ndarray:
        colors = np.full((self.height, self.width, 3), 235, dtype=np.uint8)
        colors[self.shelf_grid[index]] = (72, 61, 139)
        colors[self.requested_grid[index]] = (0, 150, 136)
        for row, col in self.goals:
            colors[row, col] = (60, 60, 60)
        image = paint_cells(colors)
        paint_marks(image, self.agent_pos[index], (230, 120, 0))
        return image


# ---------------------------------------------------------------------------------------------- teacher
def _distance_fields(targets: np.ndarray, passable: np.ndarray) -> np.ndarray:
    """BFS distances to the nearest target over passable cells, for a batch of ``(K, H, W)`` maps.

    Relaxation in place on a padded copy: each sweep extends every frontier by one cell.
    """
    K, H, W = targets.shape
    padded = np.full((K, H + 2, W + 2), np.inf)
    dist = padded[:, 1:-1, 1:-1]
    dist[targets] = 0.0
    blocked = ~(passable | targets)
    best = np.empty((K, H, W))
    for _ in range(H * W):
        np.minimum(padded[:, :-2, 1:-1], padded[:, 2:, 1:-1], out=best)
        np.minimum(best, padded[:, 1:-1, :-2], out=best)
        np.minimum(best, padded[:, 1:-1, 2:], out=best)
        best += 1.0
        best[blocked] = np.inf
        improved = best < dist
        if not improved.any():
            break
        np.copyto(dist, best, where=improved)
    return dist.copy()


def _steps_towards(
    targets: np.ndarray, passable: np.ndarray, rows: np.ndarray, cols: np.ndarray, dirs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """First action of a shortest path to the targets for ``(B, N)`` robots, and whether one exists.

    The heading is the neighbour closest to a target (the current heading among equals, so no needless
    turns): FORWARD when facing it, else the shorter turn towards it.
    """
    B, N, H, W = targets.shape
    dist = _distance_fields(targets.reshape(B * N, H, W), passable.reshape(B * N, H, W)).reshape(B, N, H, W)
    padded = np.pad(dist, ((0, 0), (0, 0), (1, 1), (1, 1)), constant_values=np.inf)
    b, n = np.meshgrid(np.arange(B), np.arange(N), indexing="ij")
    around = np.stack([padded[b, n, rows + 1 + dr, cols + 1 + dc] for dr, dc in _MOVES], -1)  # (B, N, 4)
    closest = around.min(-1)
    heading = (around - 0.5 * (np.arange(4) == dirs[..., None])).argmin(-1)
    reachable = np.isfinite(closest) & (closest < dist[b, n, rows, cols])
    turn = (_CLOCK_POS[heading] - _CLOCK_POS[dirs]) % 4  # clockwise quarter turns needed
    move = np.where(turn == 0, FORWARD, np.where(turn == 3, LEFT, RIGHT))
    return np.where(reachable, move, NOOP), reachable


def _pair_greedily(robots: np.ndarray, places: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Distinct places for robots, closest (Manhattan) pair first: ``(B, N)`` place index or -1.

    :param robots: ``(B, N, 2)`` cells; ``places``: ``(B, K, 2)`` cells; ``allowed``: ``(B, N, K)``
    """
    B, N, K = allowed.shape
    gap = np.where(allowed, np.abs(places[:, None] - robots[:, :, None]).sum(-1), np.inf)
    choice = np.full((B, N), -1)
    games = np.arange(B)
    for _ in range(min(N, K)):
        flat = gap.reshape(B, -1).argmin(1)
        ok = np.isfinite(gap.reshape(B, -1)[games, flat])
        j, k = np.divmod(flat[ok], K)
        choice[ok, j] = k
        gap[ok, j, :] = np.inf
        gap[ok, :, k] = np.inf
    return choice


def teacher_actions(game: RoboticWarehouse) -> np.ndarray:
    """The heuristic teacher's ``(B, N)`` actions, planned from the simulator state.

    Per robot: an empty robot drives to the closest requested shelf that no other robot carries or heads
    for (the authors' planner let several chase one request), and lifts it; a robot carrying a requested
    shelf drives to the nearest goal; a robot carrying a delivered shelf returns it to the closest empty
    shelf cell no other returning robot heads for, and puts it down there (or on any storage cell it
    passes). Paths are BFS over the grid with the other robots as obstacles, and with the standing shelves
    too while loaded (rware cancels a loaded move into a shelf). It turns until it faces the first cell of
    the path, then moves. A robot walled in by robots plans through them and waits,
    with a random move now and then to break deadlocks.
    """
    B, N, H, W = game.n_envs, game.n_agents, game.height, game.width
    rows, cols = game.agent_pos[..., 0], game.agent_pos[..., 1]
    games = np.arange(B)[:, None]
    occupied = np.zeros((B, H, W), dtype=bool)
    occupied[games, rows, cols] = True
    here_requested = game.requested_grid[games, rows, cols]
    on_highway = game.highways[rows, cols]

    # empty robots and free requests are paired greedily, closest (Manhattan) pair first
    free = np.ones((B, game.n_requests), dtype=bool)
    for j in range(N):  # a request a robot carries is off the list
        free &= ~(game.carried_requested[:, j, None] & (game.request_pos == game.agent_pos[:, j, None]).all(-1))
    choice = _pair_greedily(game.agent_pos, game.request_pos, ~game.carrying[..., None] & free[:, None])
    has_choice = choice >= 0
    # robots returning a delivered shelf get distinct empty shelf cells (all chasing one jams a corner)
    returning = game.carrying & ~game.carried_requested
    slots = np.argwhere(~game.highways)  # (S, 2)
    slot_cells = np.broadcast_to(slots, (B, *slots.shape))
    empty = ~game.shelf_grid[:, slots[:, 0], slots[:, 1]]  # (B, S)
    slot = _pair_greedily(game.agent_pos, slot_cells, returning[..., None] & empty[:, None])

    targets = np.zeros((B, N, H, W), dtype=bool)
    for pick, where in ((game.request_pos, choice), (slot_cells, slot)):
        b_idx, j_idx = np.nonzero(where >= 0)
        cells = pick[b_idx, where[b_idx, j_idx]]
        targets[b_idx, j_idx, cells[:, 0], cells[:, 1]] = True
    delivering = game.carrying & game.carried_requested
    targets[delivering, game.goals[:, 0, None], game.goals[:, 1, None]] = True

    b, n = np.meshgrid(np.arange(B), np.arange(N), indexing="ij")
    # plan around the other robots; robots walled in by robots plan through them and wait for the way to clear
    loose = ~(game.carrying[..., None, None] & game.shelf_grid[:, None])
    loose[b, n, rows, cols] = True
    passable = loose & ~occupied[:, None]
    passable[b, n, rows, cols] = True
    actions, reachable = _steps_towards(targets, passable, rows, cols, game.agent_dir)
    stuck = np.nonzero(~reachable)
    if len(stuck[0]):
        detour, ok = _steps_towards(
            targets[stuck][None], loose[stuck][None], rows[stuck][None], cols[stuck][None], game.agent_dir[stuck][None]
        )
        # a random move now and then (as the authors' planner does when stuck) breaks symmetric waits
        jitter = game.rng.random(len(stuck[0])) < 0.1
        actions[stuck] = np.where(ok[0] & ~jitter, detour[0], game.rng.integers(0, 4, size=len(stuck[0])))

    lift = ~game.carrying & here_requested & has_choice
    lift &= (game.request_pos[b, np.maximum(choice, 0)] == game.agent_pos).all(-1)
    put_down = returning & ~on_highway  # a loaded robot never stands on someone else's shelf
    actions = np.where(lift | put_down, TOGGLE_LOAD, actions)
    return actions.astype(np.int64)
