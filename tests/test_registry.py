import subprocess
import sys

import pytest

import bepal_envs
from bepal_envs import list_envs, make_env, make_vec_env

ALL_IDS = ["pp", "pp-obstacles", "pp-moving", "pp-large", "tj-easy", "tj-medium", "tj-hard", "tj-hard-add0.1"]


def test_list_envs_has_every_paper_setting():
    assert set(ALL_IDS) <= set(list_envs())


def test_unknown_id_lists_valid_ids():
    with pytest.raises(ValueError, match="pp-movng") as err:
        make_env("pp-movng")
    assert "pp-moving" in str(err.value) and "tj-hard" in str(err.value)


def test_unknown_override_names_valid_keys():
    with pytest.raises(ValueError, match="n_obstacle") as err:
        make_vec_env("pp", 2, n_obstacle=3)
    assert "n_obstacles" in str(err.value) and "vision" in str(err.value)


@pytest.mark.parametrize(
    "env_id, overrides, message",
    [
        ("pp", {"prey_rule": "flee"}, "Unknown prey_rule 'flee'; valid choices: mmss, threatened"),
        ("tj-hard", {"layout": "mega"}, "Unknown layout 'mega'; valid choices: easy, hard, medium"),
        ("pp", {"obs_encoding": "x"}, "Unknown obs_encoding 'x'; valid choices: compact, ic3net"),
    ],
)
def test_bad_override_values_name_choices(env_id, overrides, message):
    with pytest.raises(ValueError, match=message):
        make_env(env_id, **overrides)


def test_overrides_reach_the_game():
    venv = make_vec_env("pp-moving", 3, n_predators=3, grid_size=10, max_steps=7)
    assert venv.observation_space.shape[0] == 3
    assert venv.game.grid_size == 10 and venv.game.max_steps == 7


def test_bepal_envs_never_imports_torch_or_bepal_zoo():
    code = (
        "import sys, bepal_envs; bepal_envs.make_vec_env('pp', 2).reset(); "
        "print(sorted(m for m in ('torch', 'bepal_zoo', 'stable_baselines3') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_team_vec_env_is_an_sb3_vec_env():
    from stable_baselines3.common.vec_env import VecEnv

    import bepal_zoo  # noqa: F401

    assert isinstance(make_vec_env("tj-easy", 2), VecEnv)
    assert issubclass(bepal_envs.TeamVecEnv, VecEnv)


def test_capability_flags_say_what_extras_hold():
    from bepal_envs import ENV_SPECS, make_game

    for env_id, spec in ENV_SPECS.items():
        if env_id.startswith("grf"):
            continue  # needs gfootball; its flags are the base class's (no grid)
        game = make_game(env_id, 2, **({"belief_grid": True} if spec.game.has_belief_grid else {}))
        assert ("belief_grid" in game.extras()) == spec.game.has_belief_grid, env_id
        sees = game.entity_visibility()
        if sees is not None:  # Predator-Prey: a predator always sees itself
            n = game.n_agents
            assert sees.shape == (2, n, game.extras()["positions"].shape[1]) and sees[:, range(n), range(n)].all()
