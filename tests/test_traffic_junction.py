import numpy as np
import pytest

from bepal_envs import make_game, make_vec_env
from bepal_envs.traffic_junction import BRAKE, GAS, HEADINGS, build_network


def lane_direction(layout, D, cell, move):
    """Whether a move out of a non-junction road cell follows right-hand traffic."""
    from bepal_envs.traffic_junction import _layout

    rows, cols, *_ = _layout(layout, D)
    r, c = cell
    if r in rows and c in cols:
        return True  # inside a junction any move is a turn
    if r in rows:
        return tuple(move) == rows[r]
    return tuple(move) == cols[c]


@pytest.mark.parametrize("layout, D, per_arrival", [("easy", 7, [1, 1]), ("medium", 14, [3] * 4), ("hard", 18, [7] * 8)])
def test_routes_follow_lanes_and_leave_at_the_border(layout, D, per_arrival):
    net = build_network(layout, D)
    assert net.arrival_count.tolist() == per_arrival
    for path, length in zip(net.paths, net.lengths, strict=True):
        cells = path[:length]
        moves = np.diff(cells, axis=0)
        assert (np.abs(moves).sum(1) == 1).all()
        assert net.road[cells[:, 0], cells[:, 1]].all()
        assert len({tuple(c) for c in cells}) == length  # no cell twice
        for cell, move in zip(cells[:-1], moves, strict=True):
            assert lane_direction(layout, D, cell, move)
        for end in (cells[0], cells[-1]):
            assert end.min() == 0 or end.max() == D - 1


def test_hard_network_matches_ic3net():
    net = build_network("hard", 18)
    assert len(net.lengths) == 56 and net.lengths.min() == 9 and net.lengths.max() == 27
    assert net.n_cell_ids == 144
    # from the TOP-left arrival: straight-straight, straight-right, ..., right, ... (IC3Net order)
    first = net.paths[: net.arrival_count[0]]
    assert first[3][net.lengths[3] - 1].tolist() == [4, 0]  # right turn at the first junction exits LEFT-top
    assert first[0][net.lengths[0] - 1].tolist() == [17, 4]  # straight twice exits at the bottom


def one_car_game(**overrides):
    game = make_game("tj-hard", 1, seed=0, add_rate=0.0, **overrides)
    game._alive[0, 0] = True
    game.route[0, 0] = 3  # the 9-cell right turn
    return game


def test_route_completion_after_the_last_cell():
    game = one_car_game()
    actions = np.full((1, 20), GAS)
    for step in range(8):
        rewards, _ = game.step(actions)
        assert game._alive[0, 0]
        assert np.isclose(rewards[0, 0], -0.01 * (step + 1))
    assert game.positions[0, 0].tolist() == [4, 0]
    rewards, _ = game.step(actions)  # GAS on the last cell: out of the system
    assert not game._alive[0, 0] and rewards[0, 0] == 0
    assert (game.observe()[0, 0] == 0).all()


def test_brake_keeps_the_car_and_its_penalty_grows():
    game = one_car_game()
    for _step in range(3):
        rewards, _ = game.step(np.full((1, 20), BRAKE))
    assert game.progress[0, 0] == 0 and np.isclose(rewards[0, 0], -0.03)
    assert game.observe()[0, 0, 18] == BRAKE  # last action in the compact layout


def test_collisions_are_counted_and_penalised():
    game = one_car_game()
    game._alive[0, 1] = True
    game.route[0, 1] = 3
    game.progress[0, 0] = 1
    rewards, _ = game.step(np.array([[BRAKE, GAS] + [BRAKE] * 18]))  # car 1 drives into car 0
    assert game.crashed[0, :2].all()
    assert np.allclose(rewards[0, :2], -10 - 0.01)
    rewards, _ = game.step(np.array([[BRAKE, BRAKE] + [BRAKE] * 18]))
    metrics = game.episode_metrics()
    assert metrics["collisions"][0] == 2 and metrics["success"][0] == 0
    game.reset()
    assert game.episode_metrics()["success"][0] == 1


def test_add_rate_statistics_and_alive_masks():
    game = make_game("tj-hard", 64, seed=0, n_cars=200, add_rate=0.1)
    for _ in range(20):
        game.step(np.full((64, 200), BRAKE))
    per_step = game.cars_added / (20 * 8)  # 8 arrival points
    assert abs(per_step.mean() - 0.1) < 0.01
    assert (game._alive.sum(1) == game.cars_added).all()  # braking cars never leave
    obs = game.observe()
    assert (obs[~game._alive] == 0).all() and (np.abs(obs[game._alive]).sum(-1) > 0).all()


def test_system_never_holds_more_than_n_cars():
    game = make_game("tj-hard", 16, seed=0, add_rate=1.0)
    for _ in range(10):
        game.step(np.full((16, 20), BRAKE))
        assert (game._alive.sum(1) <= 20).all()
    assert (game._alive.sum(1) == 20).all()


def test_observation_ignores_cars_outside_vision():
    game = one_car_game()
    game._alive[0, 1] = True
    game.route[0, 1] = 0
    game.progress[0, 1] = 10
    before = game.observe()[0, 0].copy()
    game.progress[0, 1] = 11
    assert np.array_equal(game.observe()[0, 0], before)
    game.route[0, 1] = 3
    game.progress[0, 1] = 1  # right next to car 0
    assert not np.array_equal(game.observe()[0, 0], before)


def test_compact_heading_and_ic3net_dims():
    game = one_car_game()
    heading = game.observe()[0, 0, -4:]
    assert np.argmax(heading) == 2 and np.array_equal(HEADINGS[2], [1, 0])  # southbound at the start
    assert make_vec_env("tj-hard", 1, obs_encoding="ic3net").observation_space.shape == (20, 1325)


def test_dead_cars_actions_are_ignored_and_extras_mark_presence():
    game = one_car_game()
    game.step(np.full((1, 20), GAS))
    extras = game.extras()
    assert extras["alive"][0].tolist() == [True] + [False] * 19
    assert np.allclose(extras["positions"][0, 0], np.array([1, 4]) / 17) and (extras["positions"][0, 1:] == 0).all()


def test_grid_size_must_fit_layout():
    with pytest.raises(ValueError, match="multiple of 3"):
        make_vec_env("tj-hard", 1, grid_size=16)
