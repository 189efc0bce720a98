"""Bring your own env: a PettingZoo ParallelEnv written elsewhere (mpe2's simple_spread) trains as a batched game."""

import numpy as np
import pytest
import torch as th

from bepal_envs import ENV_SPECS, TeamVecEnv, from_parallel_env, make_vec_env, register_parallel_env
from bepal_zoo import BEPAL

simple_spread = pytest.importorskip("mpe2.simple_spread_v4", reason="mpe2 is in the dev extra")


def spread():
    return simple_spread.parallel_env(continuous_actions=False)


class Stateless:
    """simple_spread without a global state, as many ParallelEnvs are."""

    def __init__(self):
        self.env = spread()

    def __getattr__(self, name):
        return getattr(self.env, name)

    def state(self):
        raise NotImplementedError


def test_the_env_keeps_its_rules_under_the_batched_contract():
    game = from_parallel_env(spread, n_envs=3, seed=0)
    assert (game.n_agents, game.n_actions, game.obs_dim, game.max_steps) == (3, 5, 18, 25)  # max_steps: max_cycles
    game.seed(5)
    game.reset()
    first, _ = spread().reset(seed=int(np.random.default_rng(5).integers(2**31)))  # game 0: the generator's first draw
    np.testing.assert_allclose(game.observe()[0], np.stack([first[agent] for agent in game.agent_ids]))
    venv = TeamVecEnv(game)
    obs = venv.reset()
    assert obs.shape == (3, 3, 18) and venv.alive().all()
    assert venv.get_extras()["positions"].shape == (3, 27, 2)  # the 54-value state() in rows of two
    returns = np.zeros(3)
    for step in range(25):
        obs, rewards, dones, infos = venv.step(np.full((3, 3), step % 5))  # team rewards (B,)
        returns += rewards
        assert dones.all() == (step == 24)
    assert all(info["TimeLimit.truncated"] and info["terminal_alive"].all() for info in infos)  # values bootstrap
    np.testing.assert_allclose([info["episode"]["r"] for info in infos], returns, rtol=1e-5)
    assert [info["episode"]["l"] for info in infos] == [25, 25, 25]


def test_a_registered_parallel_env_is_made_by_id_and_bad_envs_are_named(request):
    request.addfinalizer(lambda: ENV_SPECS.pop("spread", None))  # the other tests see the zoo's ids only
    register_parallel_env("spread", spread, description="mpe2 simple_spread, discrete actions")
    venv = make_vec_env("spread", n_envs=2, seed=1)
    assert venv.reset().shape == (2, 3, 18)
    ENV_SPECS.pop("spread")
    with pytest.raises(ValueError, match=r"same Discrete\(n\) action space, got Box"):
        from_parallel_env(lambda: simple_spread.parallel_env(continuous_actions=True), n_envs=1)
    with pytest.raises(ValueError, match=r"ParallelEnvConfig\.max_steps must be null or an integer >= 1, got 0"):
        from_parallel_env(spread, n_envs=1, max_steps=0)
    stateless = from_parallel_env(Stateless, n_envs=2)
    assert not stateless.has_state and set(TeamVecEnv(stateless).get_extras()) == {"alive"}
    with pytest.raises(ValueError, match="the env truncated its episode at step 25, before max_steps=30"):
        game = from_parallel_env(spread, n_envs=1, max_steps=30)
        game.reset()
        for _ in range(25):
            game.step(np.zeros((1, 3), dtype=np.int64))


def test_bepal_learns_the_state_of_an_env_from_elsewhere_and_tarmac_trains_without_it():
    bepal = BEPAL("TarMACPolicy", TeamVecEnv(from_parallel_env(spread, n_envs=4, seed=0)), n_steps=25, aux_coef=1.0, seed=0)
    assert bepal.policy.vector_shape == (27, 2)
    decoder = [p.detach().clone() for p in bepal.policy.vector_decoder.parameters()]
    bepal.learn(200)
    assert np.isfinite(bepal.logger.name_to_value["train/vector_loss"])
    assert any(not th.equal(a, b) for a, b in zip(decoder, bepal.policy.vector_decoder.parameters(), strict=True))
    tarmac = BEPAL("TarMACPolicy", TeamVecEnv(from_parallel_env(Stateless, n_envs=4, seed=0)), n_steps=25)
    tarmac.learn(200)
    assert tarmac.num_timesteps >= 200


@pytest.mark.slow
def test_tarmac_learns_simple_spread_beyond_random_play():
    """Measured with exactly this loop: random play -83.3, after 16k env-steps -115.4, then -75 .. -69 from
    128k on (-68.9 at 192k): the team return of 64 sampled-action episodes on held-out games."""
    from bepal_zoo.common.evaluation import evaluate_team_policy
    from bepal_zoo.common.threads import set_num_threads

    set_num_threads(1)
    game = from_parallel_env(spread, n_envs=16, seed=7)
    venv, rng, random_returns = TeamVecEnv(game), np.random.default_rng(), []
    venv.reset()
    while len(random_returns) < 64:
        infos = venv.step(rng.integers(0, game.n_actions, (16, game.n_agents)))[3]
        random_returns += [info["episode"]["r"] for info in infos if "episode" in info]
    model = BEPAL(
        "TarMACPolicy", TeamVecEnv(from_parallel_env(spread, n_envs=32, seed=0)), n_steps=25, batch_size=8, n_epochs=4,
        learning_rate=1e-3, ent_coef=0.01, vf_coef=0.01, gamma=0.95, seed=0, policy_kwargs={"hidden_size": 64},
    )  # fmt: skip
    evaluation = TeamVecEnv(from_parallel_env(spread, n_envs=16, seed=123))
    for _ in range(12):
        model.learn(16_000, reset_num_timesteps=False)
        trained = evaluate_team_policy(model.policy, evaluation, n_eval_episodes=64)["r"].mean()
    assert trained > np.mean(random_returns) + 6.0, (np.mean(random_returns), trained)
