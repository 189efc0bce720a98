import os

import pytest

from bepal_envs import get_spec, make_game
from bepal_zoo.enjoy import enjoy

ZOO = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bepal-trained-agents")
SHIPPED = sorted(
    (algo, run.rsplit("_", 1)[0])
    for algo in (os.listdir(ZOO) if os.path.isdir(ZOO) else [])
    if os.path.isdir(os.path.join(ZOO, algo))
    for run in os.listdir(os.path.join(ZOO, algo))
)


def test_every_predator_prey_id_has_a_shipped_agent():
    assert {env for _, env in SHIPPED} >= {"pp", "pp-obstacles", "pp-moving", "pp-large"}


@pytest.mark.parametrize(("algo", "env_id"), SHIPPED)
def test_shipped_agent_loads_and_beats_the_time_limit(algo, env_id):
    """Random predators never catch the prey (steps_to_capture = the time limit in every episode, measured on
    256 episodes of each id); a trained team must, clearly: its mean lies 3 standard errors below the limit."""
    argv = ["--algo", algo, "--env", env_id, "-f", ZOO, "--n-episodes", "64", "--n-envs", "64", "--no-render", "--seed", "3"]
    results = enjoy(argv)
    metric, _ = get_spec(env_id).game.score
    limit = make_game(env_id, 1).max_steps
    assert len(results[metric]) == 64
    scores = results[metric]
    margin = 3 * scores.std(ddof=1) / len(scores) ** 0.5
    assert scores.mean() < limit - max(margin, 1.0), f"{algo} on {env_id}: {scores.mean():.1f} steps to capture"
