import os
import zipfile

import numpy as np
import pytest

from bepal_envs import get_spec, make_vec_env
from bepal_zoo.common.evaluation import EpisodeQuota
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
def test_shipped_agent_carries_no_optimizer_state(algo, env_id):
    """The zoo's README promises it (and it is two thirds of a model file): ``--ship`` compacts every model."""
    with zipfile.ZipFile(os.path.join(ZOO, algo, f"{env_id}_1", f"{env_id}.zip")) as model:
        assert "policy.optimizer.pth" not in model.namelist()
        assert "policy.pth" in model.namelist()


def reference_scores(env_id: str, n_episodes: int) -> np.ndarray:
    """What a team without skill scores on ``env_id``: Traffic Junction's cars always GAS (the harder bar of
    the two easy plays: every car drives on, and crashes where routes cross), elsewhere uniformly random
    actions (random predators never catch the prey: the time limit in every episode)."""
    env = make_vec_env(env_id, 64, seed=3, **({"n_workers": 1} if env_id.startswith("rware") else {}))
    rng = np.random.default_rng(3)
    quota = EpisodeQuota(n_episodes, env.num_envs)
    env.reset()
    while not quota.full:
        if env_id.startswith("tj"):
            actions = np.zeros((env.num_envs, env.n_agents), dtype=np.int64)  # 0 is GAS
        else:
            actions = rng.integers(0, env.game.n_actions, size=(env.num_envs, env.n_agents))
        _, _, dones, infos = env.step(actions)
        quota.add(dones, infos)
    env.close()
    return quota.results()[get_spec(env_id).game.score[0]]


@pytest.mark.parametrize(("algo", "env_id"), SHIPPED)
def test_shipped_agent_loads_and_beats_play_without_skill(algo, env_id):
    """A trained team must beat play without skill (:func:`reference_scores`) clearly: its mean lies more than
    3 standard errors of the difference (and at least a tenth of the reference's scale) on the good side."""
    argv = ["--algo", algo, "--env", env_id, "-f", ZOO, "--n-episodes", "64", "--n-envs", "64", "--no-render", "--seed", "3"]
    results = enjoy(argv)
    metric, higher_is_better = get_spec(env_id).game.score
    scores, reference = results[metric], reference_scores(env_id, 64)
    assert len(scores) == 64
    gain = (scores.mean() - reference.mean()) * (1 if higher_is_better else -1)
    margin = 3 * (scores.var(ddof=1) / len(scores) + reference.var(ddof=1) / len(reference)) ** 0.5
    floor = 0.1 * max(abs(reference.mean()), 1.0 if higher_is_better else 10.0)
    assert gain > max(margin, floor), f"{algo} on {env_id}: {metric} {scores.mean():.3f} against {reference.mean():.3f}"
