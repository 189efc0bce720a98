from collections import deque

import numpy as np
import pytest
from conftest import add_wall, place

from bepal_envs import make_game, make_vec_env
from bepal_envs.predator_prey import STAY

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3


def stay(game):
    return np.full((1, game.n_agents), STAY)


def test_walls_and_edges_block_moves(pp_game):
    game = pp_game(n_predators=2)
    place(game, [[0, 0], [5, 5]], [11, 11])
    add_wall(game, 5, 6)
    game.step(np.array([[UP, RIGHT]]))
    assert game.predators[0].tolist() == [[0, 0], [5, 5]]
    game.step(np.array([[DOWN, DOWN]]))
    assert game.predators[0].tolist() == [[1, 0], [6, 5]]


def test_predators_share_cells_freeze_on_prey_and_rewards(pp_game):
    game = pp_game(n_predators=3)
    place(game, [[4, 3], [4, 3], [0, 0]], [4, 4])
    rewards, _ = game.step(np.array([[RIGHT, STAY, STAY]]))
    assert game.frozen[0].tolist() == [True, False, False]
    assert np.allclose(rewards[0], [0.05, -0.05, -0.05])
    rewards, _ = game.step(np.array([[LEFT, RIGHT, STAY]]))  # frozen predator ignores LEFT
    assert game.predators[0, 0].tolist() == [4, 4] and game.frozen[0].tolist() == [True, True, False]
    assert np.allclose(rewards[0], [0.1, 0.1, -0.05])


def test_capture_success_and_steps_to_capture(pp_game):
    game = pp_game(n_predators=2)
    place(game, [[4, 2], [4, 5]], [4, 4])
    game.step(np.array([[RIGHT, LEFT]]))
    metrics = game.episode_metrics()
    assert metrics["success"][0] == 0 and metrics["steps_to_capture"][0] == game.max_steps
    game.step(np.array([[RIGHT, STAY]]))
    metrics = game.episode_metrics()
    assert metrics["success"][0] == 1 and metrics["steps_to_capture"][0] == 2
    game.step(np.array([[LEFT, UP]]))  # both frozen: capture stays
    assert game.episode_metrics()["steps_to_capture"][0] == 2


def prey_move_after(game, predators, prey):
    place(game, predators, prey)
    before = game.prey[0].copy()
    game.step(stay(game))
    return (game.prey[0] - before).tolist()


def test_mmss_flees_from_predators_in_sight(pp_game):
    game = pp_game(n_predators=1, vision=2, moving_prey=True)
    assert prey_move_after(game, [[7, 5]], [5, 5]) == [-1, 0]  # predator below -> UP
    assert prey_move_after(game, [[5, 3]], [5, 5]) == [0, 1]  # predator left -> RIGHT
    assert prey_move_after(game, [[3, 5]], [5, 5]) == [1, 0]  # predator above -> DOWN


def test_mmss_avoids_adjacent_predators_and_walls(pp_game):
    game = pp_game(n_predators=2, vision=2, moving_prey=True)
    # predator directly above (adjacent) and one to the left: DOWN has 1 + 0; RIGHT 0.5; UP is -1000.
    assert prey_move_after(game, [[4, 5], [5, 3]], [5, 5]) == [1, 0]
    add_wall(game, 6, 5)  # DOWN now blocked -> RIGHT is best
    assert prey_move_after(game, [[4, 5], [5, 3]], [5, 5]) == [0, 1]


def test_mmss_drifts_up_then_right_when_nobody_is_in_sight(pp_game):
    game = pp_game(n_predators=1, vision=1, moving_prey=True)
    assert prey_move_after(game, [[11, 0]], [5, 5]) == [-1, 0]
    assert prey_move_after(game, [[11, 0]], [0, 5]) == [0, 1]  # UP blocked by the edge
    # corner: UP and RIGHT blocked -> STAY scores -500, DOWN (0) wins
    assert prey_move_after(game, [[11, 0]], [0, 11]) == [1, 0]


def test_threatened_rule_stays_until_a_predator_is_near(pp_game):
    game = pp_game(n_predators=1, vision=1, moving_prey=True, prey_rule="threatened")
    assert prey_move_after(game, [[5, 8]], [5, 5]) == [0, 0]  # Chebyshev 3 > 2 * vision
    assert prey_move_after(game, [[5, 7]], [5, 5]) == [0, -1]  # within 2 * vision -> flee LEFT


def test_captured_prey_stops_moving(pp_game):
    game = pp_game(n_predators=2, vision=1, moving_prey=True)
    place(game, [[5, 4], [9, 9]], [5, 5])
    game.step(np.array([[RIGHT, STAY]]))  # the prey flees RIGHT first
    assert not game.captured[0]
    place(game, [[5, 5], [9, 9]], [5, 5])
    game.captured[0] = True
    game.step(stay(game))
    assert game.prey[0].tolist() == [5, 5]


def connected_free_cells(walls):
    free = ~walls
    start = tuple(np.argwhere(free)[0])
    seen, queue = {start}, deque([start])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (r + dr, c + dc)
            if 0 <= n[0] < walls.shape[0] and 0 <= n[1] < walls.shape[1] and free[n] and n not in seen:
                seen.add(n)
                queue.append(n)
    return len(seen) == free.sum()


@pytest.mark.parametrize("env_id, n_walls", [("pp-obstacles", 10), ("pp-large", 20)])
def test_spawn_walls_exact_connected_and_entities_valid(env_id, n_walls):
    game = make_game(env_id, 64, seed=1)
    assert (game.walls.sum((1, 2)) == n_walls).all()
    for b in range(game.n_envs):
        walls = game.walls[b]
        assert connected_free_cells(walls)
        r, c = game.prey[b]
        assert not walls[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2].any()  # prey not next to a wall
        cells = {tuple(p) for p in game.predators[b]}
        assert len(cells) == game.n_agents and (r, c) not in cells
        assert not walls[game.predators[b, :, 0], game.predators[b, :, 1]].any()


def components(mask):
    """8-connected components of a boolean map, as lists of cells."""
    left, found = {tuple(c) for c in np.argwhere(mask)}, []
    while left:
        queue, part = deque([left.pop()]), []
        while queue:
            r, c = queue.popleft()
            part.append((r, c))
            for n in [(r + dr, c + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)]:
                if n in left:
                    left.remove(n)
                    queue.append(n)
        found.append(np.array(part))
    return found


def test_wall_segments_are_straight_and_short():
    game = make_game("pp-obstacles", 32, seed=2)
    for walls in game.walls:
        for cells in components(walls):
            assert len(set(cells[:, 0])) == 1 or len(set(cells[:, 1])) == 1
            assert len(cells) <= 5


def test_observation_ignores_entities_outside_vision(pp_game):
    game = pp_game(n_predators=2, vision=1)
    place(game, [[2, 2], [8, 8]], [10, 10])
    before = game.observe()[0, 0].copy()
    place(game, [[2, 2], [8, 9]], [10, 11])  # teammate and prey move, both far from predator 0
    assert np.array_equal(game.observe()[0, 0], before)
    place(game, [[2, 2], [3, 3]], [10, 11])  # teammate steps into the window
    assert not np.array_equal(game.observe()[0, 0], before)


def test_compact_observation_layout(pp_game):
    game = pp_game(n_predators=2, vision=1)
    place(game, [[0, 0], [1, 1]], [0, 1])
    add_wall(game, 1, 0)
    cells = game.observe()[0, 0, :36].reshape(3, 3, 4)
    assert cells[0, :, 0].tolist() == [1, 1, 1] and cells[:, 0, 0].tolist() == [1, 1, 1]  # outside the map
    assert cells[2, 1, 1] == 1  # wall below
    assert cells[1, 2, 2] == 1  # prey to the right
    assert cells[2, 2, 3] == 1 and cells[1, 1, 3] == 0  # teammate diagonal, self not counted
    assert np.allclose(game.observe()[0, 1, -2:], [1 / 11, 1 / 11])


def test_compact_observation_size_does_not_depend_on_grid_size():
    small, large = make_vec_env("pp-obstacles", 2), make_vec_env("pp-large", 2)
    assert small.observation_space.shape[1] == large.observation_space.shape[1]


@pytest.mark.parametrize("vision, dim", [(1, 1377), (2, 3825)])
def test_ic3net_encoding(pp_game, vision, dim):
    game = pp_game(vision=vision, obs_encoding="ic3net")
    assert game.obs_dim == dim
    place(game, [[0, 0], [0, 1], [5, 5], [5, 5], [9, 9]], [6, 5])
    obs = game.observe()[0].reshape(5, 2 * vision + 1, 2 * vision + 1, 153)
    D2 = 144
    assert (obs[..., : D2 + 2].sum(-1) == 1).all()  # each cell: exactly one of cell id / OUTSIDE
    assert obs[0, vision, vision, 0] == 1 and obs[0, vision - 1, vision, D2 + 1] == 1  # own cell id; outside above
    assert obs[2, vision, vision, D2 + 4 + 2] == 1 and obs[2, vision, vision, D2 + 4 + 3] == 1  # both identities
    assert obs[2, vision + 1, vision, D2 + 2] == 1  # prey below predator 2


def test_belief_grid_recency_maps(pp_game):
    game = pp_game(n_predators=2, vision=1, belief_grid=True, belief_grid_size=12)  # no pooling: cell-exact
    place(game, [[1, 1], [8, 8]], [11, 11])
    game.own_recency[:] = 0
    add_wall(game, 5, 5)
    game.step(np.array([[RIGHT, STAY]]))
    grid = game.extras()["belief_grid"][0]  # (N, 3, G, G)
    assert grid.shape == (2, 3, 12, 12)
    assert grid[0, 0, 5, 5] == 1 and grid[1, 0, 5, 5] == 1 and grid[0, 0].sum() == 1
    assert grid[0, 1, 0:3, 1:4].min() == 1 and grid[0, 1].sum() == 9  # own window around (1, 2)
    assert grid[0, 2, 7:10, 7:10].min() == 1 and grid[0, 2].sum() == 9  # teammate's window
    game.step(np.array([[DOWN, STAY]]))
    grid = game.extras()["belief_grid"][0]
    assert np.isclose(grid[0, 1, 0, 1], 0.9) and grid[0, 1, 1:4, 1:4].min() == 1


def test_belief_grid_pooled_to_ten_and_only_when_asked():
    venv = make_vec_env("pp-obstacles", 4, seed=0, belief_grid=True)
    venv.reset()
    grid = venv.get_extras()["belief_grid"]
    assert grid.shape == (4, 5, 3, 10, 10) and grid.dtype == np.float32
    raw = np.stack([venv.game.walls[0], venv.game.own_recency[0, 0], venv.game.team_recency()[0, 0]]).astype(np.float32)
    manual = np.array([[[raw[k, r : r + 3, c : c + 3].mean() for c in range(10)] for r in range(10)] for k in range(3)])
    assert np.allclose(grid[0, 0], manual, atol=1e-6)
    assert "belief_grid" not in make_vec_env("pp-obstacles", 2).get_extras()


def test_positions_are_normalised_predators_then_prey(pp_game):
    game = pp_game(n_predators=2)
    place(game, [[0, 11], [11, 0]], [5, 6])
    pos = game.extras()["positions"][0]
    assert np.allclose(pos, [[0, 1], [1, 0], [5 / 11, 6 / 11]])
