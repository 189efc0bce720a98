import importlib

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from bepal_envs import ENV_SPECS, make_env


def football_importable() -> bool:
    """Whether gfootball imports (a broken build is found by importing, not by finding the package)."""
    try:
        importlib.import_module("gfootball.env")
    except ImportError:
        return False
    return True


NO_FOOTBALL = pytest.mark.skipif(
    not football_importable(), reason="gfootball is not installed (scripts/install_football.sh builds it)"
)


@pytest.mark.parametrize("env_id", [pytest.param(e, marks=NO_FOOTBALL) if e.startswith("grf") else e for e in ENV_SPECS])
def test_parallel_api(env_id):
    parallel_api_test(make_env(env_id), num_cycles=100)


@pytest.mark.parametrize(
    "env_id, overrides",
    [("pp-moving", {}), ("tj-hard", {}), ("pp", {"obs_encoding": "ic3net"}), ("rware", {"max_steps": 30})],
)
def test_parallel_seed(env_id, overrides):
    parallel_seed_test(lambda: make_env(env_id, **overrides), num_cycles=50)


@pytest.mark.parametrize("env_id", ["pp-moving", "tj-medium"])
def test_same_seed_same_game_different_seed_differs(env_id):
    def rollout(seed):
        env = make_env(env_id)
        obs, _ = env.reset(seed=seed)
        frames = [np.stack(list(obs.values()))]
        rng = np.random.default_rng(0)
        while env.agents:
            obs, *_ = env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})
            frames.append(np.stack(list(obs.values())))
        return np.stack(frames)

    assert np.array_equal(rollout(3), rollout(3))
    assert not np.array_equal(rollout(3), rollout(4))


@pytest.mark.parametrize("env_id", ["pp-obstacles", "tj-hard"])
def test_render_modes(env_id, capsys):
    env = make_env(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    size = env.game.grid_size * 12
    assert frame.dtype == np.uint8 and frame.shape == (size, size, 3)
    text_env = make_env(env_id, render_mode="ansi")
    text_env.reset(seed=0)
    text = text_env.render()
    assert text.count("\n") == env.game.grid_size  # header + D rows
    human = make_env(env_id, render_mode="human")
    human.reset(seed=0)
    assert human.render() is None and "t=0" in capsys.readouterr().out


def test_bad_render_mode_names_choices():
    with pytest.raises(ValueError, match="rgb_array"):
        make_env("pp", render_mode="window")


def test_a_step_without_every_agents_action_names_the_missing_ones():
    env = make_env("tj-easy")  # cars outside the system are agents too: their actions are ignored, not optional
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"an action for every agent in env.agents; missing: car_1, car_4 \(the no-op"):
        env.step({a: 0 for a in env.agents if a not in ("car_1", "car_4")})
    with pytest.raises(ValueError, match=r"agent 'car_9'"):
        env.step({**{a: 0 for a in env.agents}, "car_9": 0})
    env.step({a: 0 for a in env.agents})


def test_episode_metrics_in_final_infos():
    env = make_env("pp", max_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, _, truncations, infos = env.step({a: 4 for a in env.agents})
    assert all(truncations.values()) and env.agents == []
    episode = infos["predator_0"]["episode"]
    assert set(episode) == {"r", "l", "success", "steps_to_capture"}
    assert episode["l"] == 3 and episode["success"] in (0, 1) and 1 <= episode["steps_to_capture"] <= 3


def test_supersuit_turns_the_parallel_env_into_an_sb3_vec_env():
    import supersuit as ss

    venv = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(make_env("pp")), 2, num_cpus=0, base_class="stable_baselines3"
    )
    obs = venv.reset()
    assert obs.shape == (10, 38)  # one slot per agent: 2 games x 5 predators
    _, rewards, dones, _ = venv.step(np.full(10, 4))
    assert rewards.shape == (10,) and dones.shape == (10,)


@pytest.mark.parametrize(
    "env_id, overrides",
    [("pp", {}), ("pp-moving", {"obs_encoding": "ic3net"}), ("tj-hard-add0.1", {}), ("tj-easy", {"obs_encoding": "ic3net"})],
)
def test_declared_observation_bounds_hold_in_play_and_supersuit_can_normalise(env_id, overrides):
    import supersuit as ss

    from bepal_envs import make_vec_env

    env = make_env(env_id, **overrides)
    space = env.observation_space(env.possible_agents[0])
    assert np.isfinite(space.low).all() and np.isfinite(space.high).all()
    venv = make_vec_env(env_id, n_envs=32, seed=0, **overrides)
    rng = np.random.default_rng(0)
    highest = -np.inf
    for obs in [venv.reset()] + [
        venv.step(rng.integers(0, 5 if env_id.startswith("pp") else 2, (32, venv.n_agents)))[0] for _ in range(200)
    ]:
        assert (obs >= space.low).all() and (obs <= space.high).all()
        highest = max(highest, obs.max())
    assert highest >= 1.0  # the bound is not vacuous: values reach 1
    normalised = ss.normalize_obs_v0(env)  # refuses infinite bounds
    observations, _ = normalised.reset(seed=0)
    assert all((0.0 <= o).all() and (o <= 1.0).all() for o in observations.values())
