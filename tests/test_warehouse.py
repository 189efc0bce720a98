import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from bepal_envs import make_env, make_game, make_vec_env
from bepal_envs.registry import env_family, get_spec
from bepal_envs.subproc import SubprocGame
from bepal_envs.warehouse import TOGGLE_LOAD, teacher_actions

rware = pytest.importorskip("rware")


def rware_obs(game, i):
    """rware's own flattened observations of game ``i`` (the Python path the adapter replaces)."""
    from rware.warehouse import Warehouse

    warehouse = game.warehouses[i]
    return np.stack([Warehouse._get_default_obs(warehouse, agent) for agent in warehouse.agents])


@pytest.mark.parametrize("normalised", [False, True])
def test_batched_observations_equal_rwares_own(normalised):
    game = make_game("rware", 4, seed=0, n_workers=1, normalised_coordinates=normalised)
    rng = np.random.default_rng(0)
    for _ in range(60):
        obs = game.observe()
        for i in range(4):
            assert np.allclose(obs[i], rware_obs(game, i))
        game.step(rng.integers(0, 5, (4, 4)))


def test_sensor_range_two_and_other_sizes_match_rware():
    game = make_game("rware-small-6ag", 2, seed=1, n_workers=1, sensor_range=2, normalised_coordinates=False)
    assert game.obs_dim == 8 + 7 * 25 and game.n_agents == 6 and game.n_requests == 6
    for _ in range(20):
        for i in range(2):
            assert np.allclose(game.observe()[i], rware_obs(game, i))
        game.step(np.random.default_rng(1).integers(0, 5, (2, 6)))


def test_pettingzoo_api():
    parallel_api_test(make_env("rware", max_steps=40), num_cycles=60)


def test_time_limit_is_a_truncation():
    venv = make_vec_env("rware", 2, seed=0, max_steps=15, n_workers=1)
    venv.reset()
    for t in range(15):
        _, _, dones, infos = venv.step(np.zeros((2, 4), dtype=np.int64))
        assert dones.all() == (t == 14)
    assert all(info["TimeLimit.truncated"] for info in infos)
    assert set(infos[0]["episode"]) >= {"r", "l", "deliveries", "deliveries_per_agent"}


def test_ids_and_bad_ids():
    assert env_family("rware-large-8ag") == "rware" and env_family("pp") == "pp"
    assert get_spec("rware-medium-3ag").defaults["n_agents"] == 3
    with pytest.raises(ValueError, match=r"rware-huge-4ag.*rware-\{tiny,small,medium,large\}"):
        get_spec("rware-huge-4ag")
    with pytest.raises(ValueError, match=r"size.*'giant'.*tiny"):
        make_game("rware", 1, size="giant")


def test_belief_targets_describe_the_state():
    game = make_game("rware", 2, seed=3, n_workers=1)
    extras = game.extras()
    warehouse, N = game.warehouses[1], game.n_agents
    H, W = warehouse.grid_size
    for j, agent in enumerate(warehouse.agents):
        assert np.allclose(extras["positions"][1, j], [agent.y / (H - 1), agent.x / (W - 1)])
        assert extras["entity_features"][1, j, agent.dir.value] == 1 and extras["entity_features"][1, j, 5] == 0
    for q, shelf in enumerate(warehouse.request_queue):
        assert np.allclose(extras["positions"][1, N + q], [shelf.y / (H - 1), shelf.x / (W - 1)])
        assert extras["entity_features"][1, N + q].tolist() == [0, 0, 0, 0, 0, 1]
    assert "teacher_action" not in extras and extras["alive"].all()
    assert game.extras(teacher=True)["teacher_action"].shape == (2, N)


def test_teacher_delivers_at_least_40_shelves_per_episode():
    game = make_game("rware", 4, seed=0, n_workers=1)
    rewards = np.zeros((4, 4))
    for _ in range(500):
        rewards += game.step(teacher_actions(game))[0]
    deliveries = game.episode_metrics()["deliveries"]
    assert np.array_equal(deliveries, rewards.sum(1))  # individual reward: +1 per delivery
    assert deliveries.mean() >= 40, deliveries


def test_random_robots_deliver_nothing():
    game = make_game("rware", 2, seed=0, n_workers=1)
    rng = np.random.default_rng(0)
    for _ in range(500):
        game.step(rng.integers(0, 5, (2, 4)))
    assert game.episode_metrics()["deliveries"].sum() == 0


def test_teacher_picks_up_a_requested_shelf_under_it_and_heads_for_it_otherwise():
    game = make_game("rware", 1, seed=5, n_workers=1)
    warehouse = game.warehouses[0]
    agent, shelf = warehouse.agents[0], warehouse.request_queue[0]
    agent.x, agent.y = shelf.x, shelf.y
    warehouse._recalc_grid()
    game._read_state(np.arange(1))
    assert teacher_actions(game)[0, 0] == TOGGLE_LOAD
    game.step(teacher_actions(game))
    assert game.carrying[0, 0] and game.carried_requested[0, 0]
    # a loaded robot drives to a goal: the distance to the nearest goal shrinks within a few steps
    goal_gap = np.abs(game.goals - game.agent_pos[0, 0]).sum(1).min()
    for _ in range(6):
        game.step(teacher_actions(game))
    assert np.abs(game.goals - game.agent_pos[0, 0]).sum(1).min() < goal_gap


def test_worker_processes_step_the_games_reproducibly():
    def run(seed):
        game = make_game("rware", 5, seed=seed, n_workers=2, max_steps=30)
        assert isinstance(game, SubprocGame) and game.sizes == [3, 2]
        rng = np.random.default_rng(0)
        trace = [game.observe()]
        for _ in range(10):
            _, terminated = game.step(rng.integers(0, 5, (5, 4)))
            trace.append(game.observe())
        assert (game.t == 10).all() and not terminated.any()
        assert game.extras(teacher=True)["teacher_action"].shape == (5, 4)
        assert "t=10" in game.render_ansi(4) and game.render_rgb(4).ndim == 3
        game.reset(np.array([True, False, False, False, True]))
        assert game.t.tolist() == [0, 10, 10, 10, 0]
        game.close()
        return np.stack(trace)

    first, again, other = run(7), run(7), run(8)
    assert np.array_equal(first, again) and not np.array_equal(first, other)


def test_worker_errors_reach_the_main_process():
    game = make_game("rware", 2, n_workers=2)
    with pytest.raises(RuntimeError, match="worker failed"):
        game._call_one(0, "render_ansi", 5)
    game.close()


def test_fast_step_keeps_rwares_rules():
    """The adapter's step (with its no-conflict shortcut) and rware's own step, side by side."""
    from rware.warehouse import RewardType, Warehouse

    game = make_game("rware", 6, seed=2, n_workers=1)
    for i, ours in enumerate(game.warehouses):
        theirs = Warehouse(3, 8, 1, 4, 0, 1, 4, None, None, RewardType.INDIVIDUAL)
        seed = 100 + i
        ours.reset(seed=seed)
        theirs.reset(seed=seed)
        game._read_state(np.array([i]))
        rng = np.random.default_rng(i)
        for t in range(400):
            # the teacher crowds robots together (conflicts), random actions cover the rest
            actions = teacher_actions(game)[i] if t % 3 else rng.integers(0, 5, 4)
            _, ours_reward, *_ = ours.step(actions.tolist())
            _, theirs_reward, *_ = theirs.step(actions.tolist())
            game._read_state(np.array([i]))
            assert ours_reward == theirs_reward
            state = [[(a.x, a.y, a.dir, a.carrying_shelf and a.carrying_shelf.id) for a in w.agents] for w in (ours, theirs)]
            assert state[0] == state[1], (i, t)
            assert [s.id for s in ours.request_queue] == [s.id for s in theirs.request_queue]
