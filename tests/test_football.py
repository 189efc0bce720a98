import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from bepal_envs import make_env, make_game, make_vec_env
from bepal_envs.football import (
    ACTIONS,
    BALL_FEATURES,
    MOTION_SCALE,
    OWN_FEATURES,
    PLAYER_FEATURES,
    SHOT,
    MatchState,
    belief_targets,
    local_observations,
    teacher_actions,
)
from bepal_envs.subproc import SubprocGame

pytest.importorskip("gfootball.env", reason="gfootball is not installed (scripts/install_football.sh builds it)")


def hand_built_state() -> MatchState:
    """One 3 vs 1 match: left keeper + 3 attackers, right keeper + defender; attacker 1 holds the ball."""
    state = MatchState(1, 4, 2, 3)
    state.left[0] = [[-1.0, 0.0], [0.5, 0.0], [0.7, 0.3], [-0.2, 0.0]]
    state.left_dir[0] = [[0.0, 0.0], [0.01, 0.0], [0.0, -0.01], [0.02, 0.0]]
    state.right[0] = [[1.0, 0.0], [0.6, 0.1]]
    state.right_dir[0] = [[0.0, 0.0], [-0.01, 0.0]]
    state.ball[0] = [0.52, 0.0, 0.1]
    state.ball_dir[0] = [0.01, 0.0, 0.0]
    state.owned_team[0], state.owned_player[0] = 0, 1
    state.game_mode[0] = 0
    state.sticky[0, 0, 8] = 1.0  # attacker 1 sprints
    return state


def test_vision_hides_entities_outside_the_radius():
    state = hand_built_state()
    obs = local_observations(state, np.array([1, 2, 3]), vision_radius=0.5)
    assert obs.shape == (1, 3, OWN_FEATURES + 5 * PLAYER_FEATURES + BALL_FEATURES)
    own = obs[0, 0, :OWN_FEATURES]
    assert np.allclose(own[:5], [0.5, 0.0, 0.01 * MOTION_SCALE, 0.0, 1.0])  # position, motion, has the ball
    assert own[5 + 8] == 1.0 and own[5 + 10] == 1.0  # sprint sticky, game mode 0 one-hot
    # agent 0 (x=0.5): others are left keeper, attacker 2, attacker 3, right keeper, defender
    players = obs[0, 0, OWN_FEATURES : OWN_FEATURES + 5 * PLAYER_FEATURES].reshape(5, PLAYER_FEATURES)
    distances = [1.5, np.hypot(0.2, 0.3), 0.7, 0.5, np.hypot(0.1, 0.1)]
    for row, distance in zip(players, distances, strict=True):
        if distance <= 0.5:
            assert row[0] == 1.0
        else:
            assert np.all(row == 0.0), "a hidden entity must be all zeros with visible = 0"
    assert np.allclose(players[1], [1.0, 0.2, 0.3, 0.0, -0.01 * MOTION_SCALE, 0.0])  # attacker 2, relative
    assert np.allclose(players[4], [1.0, 0.1, 0.1, -0.01 * MOTION_SCALE, 0.0, 0.0])  # the defender
    ball = obs[0, 0, -BALL_FEATURES:]
    assert np.allclose(ball, [1.0, 0.02, 0.0, 0.1, 0.01 * MOTION_SCALE, 0.0, 0.0, 0.0, 1.0, 0.0])
    # attacker 3 (x=-0.2) sees nobody and not the ball, but knows its own state
    far = obs[0, 2]
    assert np.all(far[OWN_FEATURES:] == 0.0)
    assert np.allclose(far[:5], [-0.2, 0.0, 0.02 * MOTION_SCALE, 0.0, 0.0])
    # a wider radius reveals everything
    wide = local_observations(state, np.array([1, 2, 3]), vision_radius=3.0)
    assert np.all(wide[0, :, OWN_FEATURES:-BALL_FEATURES].reshape(3, 5, PLAYER_FEATURES)[..., 0] == 1.0)


def test_belief_target_layout():
    state = hand_built_state()
    targets = belief_targets(state)
    positions, features = targets["positions"], targets["entity_features"]
    assert positions.shape == (1, 7, 2) and features.shape == (1, 7, 12)
    assert np.allclose(positions[0, :4], state.left[0]) and np.allclose(positions[0, 4:6], state.right[0])
    assert np.allclose(positions[0, 6], state.ball[0, :2])
    assert np.allclose(features[0, :, :7], np.eye(7))  # identity one-hot
    assert np.allclose(features[0, 6, 7:11], [0.1, 0.01 * MOTION_SCALE, 0.0, 0.0])  # ball z and motion
    assert np.allclose(features[0, 5, 8:10], state.right_dir[0, 1] * MOTION_SCALE)
    assert np.all(features[0, :6, 7] == 0.0)  # players have no height
    assert features[0, :, 11].tolist() == [0, 1, 0, 0, 0, 0, 1]  # attacker 1 owns the ball; the ball is owned
    state.owned_team[0], state.owned_player[0] = 1, 1
    assert belief_targets(state)["entity_features"][0, :, 11].tolist() == [0, 0, 0, 0, 0, 1, 1]


def test_agents_stay_on_their_players_and_see_their_own_state():
    game = make_game("grf-3v1", 2, seed=0, n_workers=1)
    assert (game.n_agents, game.n_actions, game.obs_dim) == (3, 19, 62)
    assert game.players.tolist() == [1, 2, 3]
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs = game.observe()
        assert np.allclose(obs[..., :2], game.state.left[:, 1:])
        for i, core in enumerate(game.cores):
            assert list(core.observation()["left_agent_controlled_player"]) == [0, 1, 2, 3]
            assert np.allclose(core.observation()["left_team"], game.state.left[i])
        _, terminated = game.step(rng.integers(0, 19, (2, 3)))
        game.reset(terminated)
    game.close()


def test_episodes_end_on_goal_out_of_play_or_possession_change():
    game = make_game("grf-3v1", 4, seed=3, n_workers=1)
    rng = np.random.default_rng(3)
    owner = np.full(4, -1)  # the team that last held the ball
    reasons = set()
    ends = 0
    while ends < 12:
        rewards, terminated = game.step(rng.integers(0, 19, (4, 3)))
        s = game.state
        for i in np.flatnonzero(terminated):
            ends += 1
            scored = rewards[i, 0] != 0
            out_of_play = s.game_mode[i] != 0
            switched = s.owned_team[i] not in (-1, owner[i]) and owner[i] != -1
            assert scored or out_of_play or switched, f"episode {ends} ended without a reason"
            assert game.episode_metrics()["success"][i] == float(rewards[i, 0] > 0)
            reasons.add("goal" if scored else "out of play" if out_of_play else "possession")
        owner = np.where(s.owned_team >= 0, s.owned_team, owner)
        owner[terminated] = -1
        game.reset(terminated)
    assert len(reasons) >= 2
    game.close()


def test_time_limit_is_a_truncation():
    env = make_vec_env("grf-3v1", 2, seed=0, n_workers=1, max_steps=3)
    env.reset()
    idle = np.zeros((2, 3), dtype=np.int64)
    for _ in range(2):
        env.step(idle)
    _, _, dones, infos = env.step(idle)
    assert dones.all()  # idle players: neither game ends before its time limit
    assert all(info["episode"]["l"] == 3 and info["TimeLimit.truncated"] for info in infos)
    assert env.game.t.tolist() == [0, 0]
    env.close()
    with pytest.raises(ValueError, match="game duration"):
        make_game("grf-3v1", 1, n_workers=1, max_steps=500)


def test_a_goal_pays_every_agent_and_counts_as_success():
    env = make_vec_env("grf-3v1", 2, seed=0, n_workers=1, scenario="academy_empty_goal_close")
    assert env.n_agents == 1
    env.reset()
    for _ in range(40):
        _, rewards, dones, infos = env.step_team(np.full((2, 1), SHOT))  # each agent's reward
        if dones.all():
            break
    assert dones.all()
    assert rewards.tolist() == [[1.0], [1.0]]
    assert [info["episode"]["success"] for info in infos] == [1.0, 1.0]
    env.close()


def test_same_seed_same_match_other_seed_other_match():
    def trajectory(seed):
        env = make_vec_env("grf-3v1", 2, seed=seed, n_workers=1)
        rng = np.random.default_rng(0)
        frames = [env.reset()]
        for _ in range(25):
            frames.append(env.step(rng.integers(0, 19, (2, 3)))[0])
        env.close()
        return np.stack(frames)

    first = trajectory(5)
    assert np.array_equal(first, trajectory(5))
    assert not np.array_equal(first, trajectory(6))


def test_checkpoint_rewards_match_gfootballs_wrapper():
    import gfootball.env as football

    game = make_game("grf-3v1", 1, seed=2, n_workers=1, rewards="scoring,checkpoints")
    seed = game.cores[0]._config["game_engine_random_seed"]
    reference = football.create_environment(
        env_name="academy_3_vs_1_with_keeper",
        representation="raw",
        rewards="scoring,checkpoints",
        number_of_left_players_agent_controls=4,
        dump_frequency=0,
        other_config_options={"action_set": "v2", "game_engine_random_seed": int(seed)},
    )
    reference.reset()
    rng = np.random.default_rng(2)
    total = 0.0
    for _ in range(60):
        actions = rng.choice([5, 5, 5, 4, 6, 13, 12], size=(1, 3))  # mostly forward, so checkpoints happen
        rewards, _ = game.step(actions)
        _, expected, done, _ = reference.step([19, *actions[0].tolist()])
        assert np.allclose(rewards[0], expected[1:]), "per-agent checkpoint rewards differ from gfootball's"
        total += rewards.sum()
        if done:
            break
    assert total > 0
    game.close()
    reference.close()


def test_progress_reward_pays_the_balls_net_advance_to_every_agent():
    game = make_game("grf-3v1", 1, seed=3, n_workers=1, rewards="scoring,progress", scenario="academy_empty_goal_close")

    def distance():
        return float(np.hypot(game.state.ball[0, 0] - 1.0, game.state.ball[0, 1]))

    left = ACTIONS.index("left")
    for _ in range(3):  # take the ball
        game.step(np.full((1, 1), left))
    assert game.state.owned_team[0] == 0
    start, total = distance(), 0.0
    for _ in range(10):  # carry it away from the goal
        rewards, _ = game.step(np.full((1, 1), left))
        total += float(rewards.sum())
    assert total < -0.05
    assert total == pytest.approx(start - distance(), abs=1e-5)
    for _ in range(40):  # shoot: the flight counts, and a goal completes the advance and pays +1 on top
        rewards, terminated = game.step(np.full((1, 1), SHOT))
        total += float(rewards.sum())
        if terminated[0]:
            break
    assert terminated[0] and game.scored[0]
    assert total == pytest.approx(1.0 + start, abs=1e-5)  # the engine puts the ball back on the spot: not counted
    game.close()

    team = make_game("grf-3v1", 1, seed=3, n_workers=1, rewards="scoring,progress")
    rng = np.random.default_rng(0)
    for _ in range(20):
        rewards, _ = team.step(rng.integers(0, 19, (1, 3)))
        assert np.all(rewards == rewards[:, :1]), "the progress reward is the team's: every agent gets the same"
    team.close()


def test_teacher_runs_at_goal_passes_under_pressure_and_shoots():
    state = hand_built_state()  # attacker 1 holds the ball at x 0.5, the defender 0.14 away at (0.6, 0.1)
    agents = np.array([1, 2, 3])
    RIGHT, LEFT = ACTIONS.index("right"), ACTIONS.index("left")
    # pressed: it turns to the teammate farthest from the defender (attacker 3, at (-0.2, 0)) ...
    assert teacher_actions(state, agents)[0, 0] == LEFT
    # ... and passes once it moves that way (sticky direction 0 = left)
    state.sticky[0, 0, LEFT - 1] = 1.0
    assert teacher_actions(state, agents)[0, 0] == ACTIONS.index("short_pass")
    # unpressed, it runs at the goal; past the shooting line it shoots; the others run on
    state.right[0, 1] = [-0.5, 0.0]
    actions = teacher_actions(state, agents)
    assert actions[0, 0] == RIGHT and actions[0, 2] == RIGHT
    state.left[0, 1] = [0.9, 0.0]
    assert teacher_actions(state, agents)[0, 0] == SHOT


def test_teacher_scores_far_more_often_than_random_play():
    env = make_vec_env("grf-3v1", 8, seed=0, n_workers=1)
    env.reset()
    successes = []
    while len(successes) < 24:
        _, _, dones, infos = env.step(env.get_extras(teacher=True)["teacher_action"])
        successes += [infos[i]["episode"]["success"] for i in np.flatnonzero(dones)]
    env.close()
    assert np.mean(successes) > 0.25  # about 0.65 over 128 episodes; random play scores about 0.014


def test_pettingzoo_face_and_worker_processes():
    env = make_env("grf-3v1")
    parallel_api_test(env, num_cycles=30)
    env.close()
    venv = make_vec_env("grf-3v1", 4, seed=0)  # two worker processes by default
    assert isinstance(venv.game, SubprocGame) and len(venv.game.processes) == 2
    obs = venv.reset()
    assert obs.shape == (4, 3, 62)
    for _ in range(5):
        obs, *_ = venv.step(np.random.default_rng(0).integers(0, 19, (4, 3)))
    extras = venv.get_extras()
    assert extras["positions"].shape == (4, 7, 2) and extras["entity_features"].shape == (4, 7, 12)
    assert venv.render(mode="rgb_array").ndim == 3
    venv.close()


def test_bepal_trains_on_grf_end_to_end(tmp_path):
    import os

    from bepal_zoo import BEPAL
    from bepal_zoo.train import train

    argv = ["--algo", "bepal", "--env", "grf-3v1", "-f", str(tmp_path), "--seed", "0", "--verbose", "0"]
    argv += ["-n", "160", "--eval-freq", "80", "--eval-episodes", "2", "--n-eval-envs", "2"]
    folder = train([*argv, "--hyperparams", "n_envs:2", "n_steps:40", "batch_size:2", "env_kwargs:{n_workers: 1}"])
    evaluations = np.load(os.path.join(folder, "evaluations.npz"))
    assert evaluations["success"].shape == (2, 2)
    env = make_vec_env("grf-3v1", 1, n_workers=1)
    model = BEPAL.load(os.path.join(folder, "grf-3v1.zip"), env=env)
    assert model.policy.vector_shape == (7, 2 + 12) and model.num_timesteps >= 160  # players + ball, "state" rows
    env.close()
