"""A trained team on a PettingZoo ParallelEnv (``ParallelPlayer``): the same play as the batched envs'."""

import numpy as np
import pytest
import torch as th

from bepal_envs import make_env, make_vec_env
from bepal_zoo import BEPAL
from bepal_zoo.common.evaluation import play_team_policy
from bepal_zoo.common.parallel_player import ParallelPlayer


def recording(policy):
    """``policy`` with its ``act`` recording every step's new hidden state (each agent's memory)."""
    states, act = [], policy.act

    def recorded(*args, **kwargs):
        out = act(*args, **kwargs)
        states.append(out.state[0].detach().clone())
        return out

    policy.act = recorded
    return states


def batched_episodes(model, env_id, seed, n):
    env = make_vec_env(env_id, 1)
    env.seed(seed)  # as the ParallelEnv's reset(seed=...) seeds its game
    episodes = []
    for dones, infos in play_team_policy(model.policy, env, env.reset(), deterministic=True):
        if dones[0]:
            episodes.append((infos[0]["episode"]["r"], infos[0]["episode"]["l"]))
            if len(episodes) == n:
                return episodes


@pytest.mark.parametrize("env_id, algo", [("pp", "TarMACPolicy"), ("tj-easy", "TarMACPolicy"), ("tj-easy", "MAGICPolicy")])
def test_the_player_plays_a_parallel_env_as_the_batched_env_plays(env_id, algo):
    """Greedy play of one model on one game from the same seed: the same episodes through the ParallelEnv
    (dicts, the player's kept state, Traffic Junction's cars entering and leaving) as through the batched env."""
    model = BEPAL(algo, make_vec_env(env_id, 2), seed=3, n_steps=8, batch_size=2)
    env = make_env(env_id)
    player = ParallelPlayer(model, env.possible_agents, deterministic=True)
    states = recording(model.policy)
    episodes = []
    observations, infos = env.reset(seed=11)
    for _ in range(2):
        while env.agents:
            observations, _, _, _, infos = env.step(player(observations, infos))
        episode = next(iter(infos.values()))["episode"]
        episodes.append((episode["r"], episode["l"]))
        observations, infos = env.reset()
        player.reset()
    played, states[:] = list(states), []
    expected = batched_episodes(model, env_id, 11, 2)
    assert np.allclose(episodes, expected), (episodes, expected)
    assert len(played) == len(states) and all(th.allclose(a, b, atol=1e-6) for a, b in zip(played, states, strict=True))


def test_the_player_refuses_a_team_of_another_size():
    model = BEPAL("TarMACPolicy", make_vec_env("pp", 2), n_steps=8, batch_size=2)
    with pytest.raises(ValueError, match=r"teams of 5 agents, not 2"):
        ParallelPlayer(model, ["predator_0", "predator_1"])
