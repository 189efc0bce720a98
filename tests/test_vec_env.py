import numpy as np
import pytest

from bepal_envs import make_vec_env


def random_actions(venv, rng):
    return rng.integers(0, venv.action_space.nvec[0], size=(venv.num_envs, venv.n_agents))


@pytest.mark.parametrize("env_id, n_agents", [("pp-moving", 5), ("tj-hard", 20)])
def test_team_batched_shapes(env_id, n_agents):
    venv = make_vec_env(env_id, 8, seed=0)
    obs = venv.reset()
    assert obs.shape == (8, n_agents, venv.observation_space.shape[1]) and obs.dtype == np.float32
    actions = random_actions(venv, np.random.default_rng(0))
    obs, rewards, dones, infos = venv.step_team(actions)  # each agent's reward: what the learner trains on
    assert rewards.shape == (8, n_agents) and rewards.dtype == np.float32
    assert dones.shape == (8,) and len(infos) == 8
    again = make_vec_env(env_id, 8, seed=0)
    again.reset()
    _, team_rewards, team_dones, _ = again.step(actions)  # SB3's step: the team reward of each game
    assert team_rewards.shape == (8,) and team_rewards.dtype == np.float32
    np.testing.assert_allclose(team_rewards, rewards.sum(1), rtol=1e-6)
    np.testing.assert_array_equal(team_dones, dones)
    extras = venv.get_extras()
    assert extras["alive"].shape == (8, n_agents) and extras["positions"].shape[0] == 8


def test_auto_reset_episode_info_and_truncation():
    venv = make_vec_env("pp", 4, seed=0)
    venv.reset()
    rng = np.random.default_rng(0)
    total = np.zeros(4)
    for step in range(40):
        obs, rewards, dones, infos = venv.step(random_actions(venv, rng))
        total += rewards
        assert dones.all() == (step == 39)
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == obs.shape[1:]
        assert np.isclose(info["episode"]["r"], total[i]) and info["episode"]["l"] == 40
        assert {"success", "steps_to_capture"} <= set(info["episode"])
    assert (venv.game.t == 0).all()  # reset games


def test_extras_describe_the_returned_observation_after_reset():
    venv = make_vec_env("pp", 2, seed=0, max_steps=1)
    venv.reset()
    obs, *_ = venv.step(np.full((2, 5), 4))
    pos = venv.get_extras()["positions"]
    own = obs[:, :, -2:]  # compact layout ends with the agent's own normalised (row, col)
    assert np.allclose(own, pos[:, :5])


def test_seeding_same_seed_same_run_different_seed_differs():
    def run(seed):
        venv = make_vec_env("pp-moving", 4)
        venv.seed(seed)
        frames = [venv.reset()]
        rng = np.random.default_rng(0)
        for _ in range(50):
            frames.append(venv.step(random_actions(venv, rng))[0])
        return np.stack(frames)

    assert np.array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))
    assert np.array_equal(make_vec_env("tj-hard", 3, seed=5).reset(), make_vec_env("tj-hard", 3, seed=5).reset())


def test_bad_actions_are_rejected():
    venv = make_vec_env("pp", 2)
    venv.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 5\)"):
        venv.step(np.zeros((2, 4), dtype=int))
    with pytest.raises(ValueError, match="must lie in"):
        venv.step(np.full((2, 5), 7))


def test_render_and_vec_env_methods():
    venv = make_vec_env("tj-easy", 4, seed=0)
    venv.reset()
    image = venv.render("rgb_array")
    assert image.shape == (2 * 7 * 12, 2 * 7 * 12, 3)
    assert venv.render("ansi").count("t=0") == 4
    assert venv.get_attr("max_steps") == [20] * 4 and venv.env_is_wrapped(object) == [False] * 4
    with pytest.raises(ValueError, match="rgb_array"):
        venv.render("window")


def test_a_bad_game_count_or_action_array_is_one_clear_error():
    for n_envs in (1.5, True, 0):
        with pytest.raises(ValueError, match=rf"n_envs must be an integer >= 1, got {n_envs!r}"):
            make_vec_env("pp", n_envs)
    venv = make_vec_env("pp", 2)
    venv.reset()
    with pytest.raises(ValueError, match=r"actions must be integers in \[0, 5\), got None \(dtype object\)"):
        venv.step(np.array([[None] * 5] * 2, dtype=object))
