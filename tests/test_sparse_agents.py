"""Agents out of play (cars outside the junction) are skipped by the networks: the same outputs as the dense path.

``CommActorCriticPolicy.compute_absent_agents = True`` runs every slot through every network (the dense path,
what all-alive envs always take); the default runs them on the agents in play only and scatters back.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch as th
import torch.nn.functional as F
from gymnasium import spaces

from bepal_envs import make_vec_env
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.belief import VectorDecoder, rows_mse, vector_belief_loss
from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.type_aliases import TeamState

T, B, N, H, OBS, ACTIONS, BPTT = 12, 4, 5, 16, 7, 3, 4
VECTOR = (N, N + 4)  # the "cars" target: every slot's row

POLICIES = {
    "tarmac": {"comm": "tarmac"},
    "tarmac-gated": {"comm": "tarmac", "gate": True},
    "tarmac-authors-masking": {"comm": "tarmac", "comm_kwargs": {"authors_masking": True}},
    "ic3net": {"comm": "ic3net"},
    "commnet": {"comm": "commnet"},
    "magic": {"comm": "magic", "comm_kwargs": {"gat_hidden": 8, "gat_heads": 2}},
    "magic-complete-graph": {"comm": "magic", "comm_kwargs": {"gat_hidden": 8, "gat_heads": 2, "graph": "complete"}},
    # the Traffic Junction presets' form: the rounds' biases must not reach the cars out of play
    "magic-complete-graph-biases": {
        "comm": "magic",
        "comm_kwargs": {"gat_hidden": 8, "gat_heads": 2, "graph": "complete", "gat_bias": True},
    },
    "magic-messages-into-lstm": {
        "comm": "magic",
        "comm_kwargs": {"gat_hidden": 8, "gat_heads": 2},
        "messages_into_lstm": True,
    },
}


@pytest.fixture(autouse=True)
def sparse_by_default():
    yield
    CommActorCriticPolicy.compute_absent_agents = False


def make_policy(kwargs: dict) -> CommActorCriticPolicy:
    th.manual_seed(0)
    space = spaces.Box(-1, 1, (N, OBS))
    policy = CommActorCriticPolicy(
        space, spaces.MultiDiscrete([ACTIONS] * N), lambda _: 1e-3, hidden_size=H, vector_decoder=VECTOR, **kwargs
    )
    with th.no_grad():  # biases that start at zero (MAGIC's rounds) made non-zero, so a bias reaching a car out of play shows
        for name, param in policy.named_parameters():
            if name.endswith("bias") and not param.any():
                param.normal_()
    return policy


def traffic(continuing: bool = False) -> tuple[th.Tensor, th.Tensor]:
    """``alive`` and ``starts`` ``(T, B, N)``: cars entering and leaving inside BPTT windows, a game with no car.

    :param continuing: the sequence starts mid-rollout: only game 3 begins an episode at the first step, the
        cars already in play in the other games continue
    """
    alive = th.zeros(T, B, N, dtype=th.bool)
    alive[2:9, 0, 0] = True  # enters at 2 (inside the first window), leaves after 8 (inside the third)
    alive[0:5, 0, 1] = True
    alive[6:12, 0, 1] = True  # the slot is reused by a new car
    alive[:, 0, 2] = True
    alive[3:4, 1, 3] = True  # a car for one step
    alive[:, 3] = True  # a full game
    # game 2 never has a car
    starts = alive & ~th.cat([th.zeros(1, B, N, dtype=th.bool), alive[:-1]])
    if continuing:
        starts[0] = False
        starts[0, 3] = True
    else:
        starts[0] = True
    return alive, starts


def rollout_inputs(policy: CommActorCriticPolicy, seed: int = 1, continuing: bool = False):
    gen = th.Generator().manual_seed(seed)
    alive, starts = traffic(continuing)
    obs = th.randn(T, B, N, OBS, generator=gen) * alive.unsqueeze(-1)
    actions = th.randint(0, ACTIONS, (T, B, N), generator=gen)
    gates = th.randint(0, 2, (T, B, N), generator=gen) * alive
    th.manual_seed(seed)
    noise = th.stack([policy.sample_noise(B) for _ in range(T)]) if policy.comm_type == "magic" else None
    return obs, starts, alive, actions, gates, noise


def stored_state() -> TeamState:
    """A minibatch's initial state, as stored mid-rollout: cars already in play carry a state and a gate."""
    gen = th.Generator().manual_seed(4)
    return TeamState(
        th.randn(B, N, H, generator=gen), th.randn(B, N, H, generator=gen), th.randint(0, 2, (B, N), generator=gen).float()
    )


def run_sequence(policy: CommActorCriticPolicy, dense: bool, init_state: TeamState | None = None):
    CommActorCriticPolicy.compute_absent_agents = dense
    policy.zero_grad()
    obs, starts, alive, actions, gates, noise = rollout_inputs(policy, continuing=init_state is not None)
    init_state = policy.initial_state(B) if init_state is None else init_state
    out = policy.evaluate_sequence(obs, init_state, starts, alive, actions, gates, noise=noise, bptt_len=BPTT, decode=True)
    targets = th.randn(T, B, *VECTOR, generator=th.Generator().manual_seed(2))
    mask = alive.float()
    vector = vector_belief_loss(policy.vector_decoder, out.features, targets, mask, out.living)
    loss = (out.log_probs * mask).sum() + (out.values * mask).pow(2).sum() - (out.entropy * mask).sum() + vector
    loss.backward()
    grads = {name: p.grad.clone() for name, p in policy.named_parameters() if p.grad is not None}
    return out, vector, grads


@pytest.mark.parametrize("init", ["zero", "stored"])
@pytest.mark.parametrize("name", list(POLICIES))
def test_updates_see_the_same_outputs_losses_and_gradients(name, init):
    policy = make_policy(POLICIES[name])
    init_state = stored_state() if init == "stored" else None
    dense, dense_vector, dense_grads = run_sequence(policy, dense=True, init_state=init_state)
    sparse, sparse_vector, sparse_grads = run_sequence(policy, dense=False, init_state=init_state)
    assert dense.living is None and sparse.living is not None
    assert len(sparse.living) == int(traffic()[0].sum()) and sparse.vector.shape == (len(sparse.living), *VECTOR)
    th.testing.assert_close(sparse.features, dense.features.reshape(-1, dense.features.shape[-1])[sparse.living])
    th.testing.assert_close(sparse.cells, dense.cells.reshape(-1, H)[sparse.living], rtol=1e-5, atol=1e-5)
    for field in ("values", "log_probs", "entropy", "action_log_probs"):  # every slot, in play or not
        th.testing.assert_close(getattr(sparse, field), getattr(dense, field), rtol=1e-5, atol=1e-5)
    th.testing.assert_close(sparse.vector, dense.vector.reshape(-1, *VECTOR)[sparse.living], rtol=1e-5, atol=1e-5)
    th.testing.assert_close(sparse_vector, dense_vector, rtol=1e-5, atol=1e-6)
    assert sparse_grads.keys() == dense_grads.keys()
    for key, grad in dense_grads.items():
        th.testing.assert_close(sparse_grads[key], grad, rtol=1e-4, atol=1e-5, msg=key)


@pytest.mark.parametrize("name", list(POLICIES))
def test_rollouts_sample_the_same_actions_with_the_same_seed(name):
    policy = make_policy(POLICIES[name])
    obs, starts, alive, *_ = rollout_inputs(policy)
    runs = []
    for dense in (True, False):
        CommActorCriticPolicy.compute_absent_agents = dense
        th.manual_seed(3)
        state, steps = policy.initial_state(B), []
        for t in range(T):
            out = policy.act(obs[t], state, starts[t], alive[t])
            steps.append(out)
            state = out.state
        runs.append(steps)
    for dense_step, sparse_step in zip(*runs, strict=True):
        assert th.equal(sparse_step.actions, dense_step.actions) and th.equal(sparse_step.gates, dense_step.gates)
        for field in ("values", "log_probs"):
            th.testing.assert_close(getattr(sparse_step, field), getattr(dense_step, field), rtol=1e-5, atol=1e-5)
        for got, want in zip(sparse_step.state, dense_step.state, strict=True):
            th.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
    assert th.equal(runs[1][-1].state.hidden[2], th.zeros(N, H))  # game 2 never had a car


@pytest.mark.parametrize("dense", [True, False], ids=["dense", "sparse"])
@pytest.mark.parametrize("name", list(POLICIES))
def test_the_update_replays_what_the_rollout_computed_step_by_step(name, dense):
    """The sequence pass (MAGIC's messages to the heads for all steps at once) gives the log-probabilities and
    values that ``act`` gave one step at a time, with the rollout's actions, gates and Gumbel noise."""
    policy = make_policy(POLICIES[name])
    obs, starts, alive, *_ = rollout_inputs(policy)
    CommActorCriticPolicy.compute_absent_agents = dense
    th.manual_seed(5)
    state, steps = policy.initial_state(B), []
    for t in range(T):
        steps.append(policy.act(obs[t], state, starts[t], alive[t]))
        state = steps[-1].state
    stack = lambda field: th.stack([getattr(step, field) for step in steps])  # noqa: E731
    noise = stack("noise") if policy.comm_type == "magic" else None
    out = policy.evaluate_sequence(
        obs, policy.initial_state(B), starts, alive, stack("actions"), stack("gates"), noise=noise, bptt_len=BPTT
    )
    for field in ("values", "log_probs"):
        th.testing.assert_close(getattr(out, field)[alive], stack(field)[alive], rtol=1e-5, atol=1e-5)


def test_a_step_without_any_car_gives_the_outputs_of_zero_features():
    policy = make_policy(POLICIES["tarmac"])
    obs, alive = th.zeros(B, N, OBS), th.zeros(B, N, dtype=th.bool)
    state = policy.initial_state(B)
    starts = th.zeros(B, N, dtype=th.bool)
    out = policy.act(obs, state, starts, alive)
    assert th.equal(out.state.hidden, th.zeros(B, N, H)) and th.equal(out.gates, th.zeros(B, N, dtype=out.gates.dtype))
    th.testing.assert_close(out.values, policy.value_net.bias.expand(B, N).detach())


def test_all_alive_envs_keep_the_dense_path():
    policy = make_policy(POLICIES["tarmac"])
    assert policy.living_index(th.ones(T, B, N, dtype=th.bool)) is None
    assert policy.living_index(traffic()[0]) is not None


def test_one_bepal_update_on_traffic_junction_matches_the_dense_update():
    """BEPAL's whole update (PPO, 2 epochs of 2 minibatches, the car belief loss) on one stored tj-hard rollout.

    With SGD: Adam divides by the root of tiny second moments, which turns float rounding into full steps.
    """
    env = make_vec_env("tj-hard", 4, seed=0)
    model = BEPAL(
        "TarMACPolicy",
        env,
        n_steps=30,
        batch_size=2,
        n_epochs=2,
        aux_coef=1.0,
        vector_coef=1.0,
        policy_kwargs={"hidden_size": 16, "optimizer_class": th.optim.SGD},
        seed=0,
    )
    model.learn(120)  # fills the buffer with cars entering and leaving
    buffer = model.rollout_buffer
    assert 0 < buffer.alive.mean() < 1
    start = copy.deepcopy(model.policy.state_dict()), copy.deepcopy(model.policy.optimizer.state_dict())
    results, losses = [], []
    for dense in (True, False):
        CommActorCriticPolicy.compute_absent_agents = dense
        model.policy.load_state_dict(start[0])
        model.policy.optimizer.load_state_dict(start[1])
        np.random.seed(0)
        model.train()
        results.append({k: v.clone() for k, v in model.policy.state_dict().items()})
        losses.append({k: v for k, v in model.logger.name_to_value.items() if k.endswith("loss")})
    assert set(losses[0]) >= {"train/vector_loss", "train/policy_gradient_loss", "train/value_loss", "train/entropy_loss"}
    for key, value in losses[0].items():
        assert losses[1][key] == pytest.approx(value, rel=1e-5, abs=1e-7), key
    for key, value in results[0].items():
        th.testing.assert_close(results[1][key], value, rtol=1e-4, atol=1e-5, msg=key)
    assert any(not th.equal(results[0][k], start[0][k]) for k in start[0])  # the update did change the weights
    env.close()


def test_sparse_state_scatter_keeps_absent_agents_at_zero():
    policy = make_policy(POLICIES["ic3net"])
    alive = traffic()[0][5]
    state = TeamState(th.randn(B, N, H), th.randn(B, N, H), th.ones(B, N))
    _, new = policy.core(th.randn(B, N, OBS), state, alive, living=policy.living_index(alive))
    assert th.equal(new.hidden[~alive], th.zeros(int((~alive).sum()), H))
    assert th.equal(new.cell[~alive], th.zeros(int((~alive).sum()), H))


def test_the_rows_loss_is_the_mse_of_the_decoded_rows_without_decoding_them():
    """``rows_mse`` never builds the (M, E, F) predictions, yet gives their MSE against each viewer's game-step
    target, and the same gradients, including game-steps with one viewer and game-steps with none."""
    th.manual_seed(0)
    decoder = VectorDecoder(12, 10, 6, 5)
    game_steps = th.tensor([0, 0, 0, 2, 3, 3, 7, 7, 7, 7])  # viewers of 4 of the 8 game-steps
    features = th.randn(len(game_steps), 12, requires_grad=True)
    targets = th.rand(8, 6, 5)
    losses, grads = [], []
    for fast in (True, False):
        decoder.zero_grad()
        features.grad = None
        if fast:
            loss = rows_mse(decoder, features, targets, game_steps)
        else:
            loss = F.mse_loss(decoder(features), targets[game_steps])
        loss.backward()
        losses.append(loss)
        grads.append([features.grad.clone()] + [p.grad.clone() for p in decoder.parameters()])
    th.testing.assert_close(losses[0], losses[1], rtol=1e-5, atol=1e-6)
    for fast_grad, slow_grad in zip(*grads, strict=True):
        th.testing.assert_close(fast_grad, slow_grad, rtol=1e-4, atol=1e-6)
    assert rows_mse(decoder, features[:0], targets, game_steps[:0]).item() == 0.0


def test_the_grid_decoder_reads_the_same_features_and_cells_on_both_paths():
    th.manual_seed(0)
    space = spaces.Box(-1, 1, (N, OBS))
    policy = CommActorCriticPolicy(
        space, spaces.MultiDiscrete([ACTIONS] * N), lambda _: 1e-3, hidden_size=H, grid_decoder=(2, 4)
    )
    obs, starts, alive, actions, gates, _ = rollout_inputs(policy)
    grid_steps = np.zeros(T, dtype=bool)
    grid_steps[[1, 5, 11]] = True
    grids = []
    for dense in (True, False):
        CommActorCriticPolicy.compute_absent_agents = dense
        out = policy.evaluate_sequence(
            obs, policy.initial_state(B), starts, alive, actions, gates, bptt_len=BPTT, decode=True, grid_steps=grid_steps
        )
        assert (out.living is None) == dense
        grids.append(out.grid)
    assert grids[0].shape == (3, B, N, 2, 4, 4)
    th.testing.assert_close(grids[1], grids[0], rtol=1e-5, atol=1e-6)
