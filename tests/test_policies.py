import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.type_aliases import TeamState
from bepal_zoo.common.comm import MAGICComm, MeanComm, SequenceRows, TarMACComm

B, N, H, OBS = 3, 4, 16, 7


def make_policy(comm="tarmac", **kwargs):
    th.manual_seed(0)
    return CommActorCriticPolicy(
        spaces.Box(-1, 1, (N, OBS)), spaces.MultiDiscrete([5] * N), lambda _: 1e-3, comm=comm, hidden_size=H, **kwargs
    )


@pytest.mark.parametrize("block", [TarMACComm(H), MeanComm(H)])
def test_silent_or_dead_sender_does_not_change_any_message(block):
    hidden = th.randn(B, N, H)
    senders = th.ones(B, N, dtype=th.bool)
    senders[:, 2] = False  # agent 2 is silent (or dead)
    receivers = th.ones(B, N, dtype=th.bool)
    before = block(hidden, senders, receivers)
    changed = hidden.clone()
    changed[:, 2] = th.randn(B, H) * 10
    after = block(changed, senders, receivers)
    keep = [0, 1, 3]
    assert th.allclose(before[:, keep], after[:, keep])
    senders[:, 2] = True  # when agent 2 talks, its state matters
    assert not th.allclose(block(hidden, senders, receivers)[:, keep], block(changed, senders, receivers)[:, keep])


def test_ic3net_averages_the_talkers_over_every_living_teammate():
    """IC3Net's c_i = C (sum of the gated h_j, j != i) / (alive - 1): a silent teammate is a zero message."""
    th.manual_seed(0)
    block, hidden = MeanComm(H), th.randn(1, N, H)
    alive = th.ones(1, N, dtype=th.bool)
    alive[0, 3] = False  # agent 3 is dead: agents 0-2 each have 2 living teammates
    talking = th.zeros(1, N, dtype=th.bool)
    talking[0, 0] = True  # only agent 0 talks
    out = block(hidden, talking, alive)
    assert th.allclose(out[0, 1], block.out(hidden[0, 0] / 2)) and th.allclose(out[0, 2], block.out(hidden[0, 0] / 2))
    assert th.allclose(out[0, 0], block.out.bias)  # its teammates are silent: C of a zero sum
    assert th.equal(out[0, 3], th.zeros(H))  # the dead hear nothing
    # the stored-sequence path gives the same messages
    rows = SequenceRows.of(th.arange(N - 1), [N - 1], N)
    sequence = block.sequence_messages(talking[None], alive[None], rows)(0, hidden[0, : N - 1])
    assert th.allclose(sequence, out[0, : N - 1])


def test_tarmac_authors_masking_lets_silent_senders_take_attention():
    th.manual_seed(0)
    proper, authors = TarMACComm(H), TarMACComm(H, authors_masking=True)
    authors.load_state_dict(proper.state_dict())
    hidden, receivers = th.randn(B, N, H), th.ones(B, N, dtype=th.bool)
    talking = th.ones(B, N, dtype=th.bool)
    silent = talking.clone()
    silent[:, 2] = False
    # proper masking: agent 2 going silent changes the messages; the authors' form keeps a zero message
    # from it in the softmax (bias key and value), so its messages differ from proper masking
    assert not th.allclose(proper(hidden, silent, receivers), authors(hidden, silent, receivers))
    zeroed = hidden.clone()
    zeroed[:, 2] = 0
    assert th.allclose(
        authors(hidden, silent, receivers)[:, [0, 1, 3]], authors(zeroed, talking, receivers)[:, [0, 1, 3]], atol=1e-6
    )


def test_magic_dead_sender_has_no_effect_and_dead_receiver_hears_nothing():
    block = MAGICComm(H, gat_hidden=8, gat_heads=2)
    hidden = th.randn(B, N, H)
    alive = th.ones(B, N, dtype=th.bool)
    alive[:, 1] = False
    noise = block.sample_noise(B, N, th.device("cpu"))
    before = block(hidden, alive, alive, noise)
    changed = hidden.clone()
    changed[:, 1] = th.randn(B, H) * 10
    after = block(changed, alive, alive, noise)
    assert th.allclose(before, after) and (before[:, 1] == 0).all()


@pytest.mark.parametrize("comm", ["tarmac", "ic3net", "commnet", "magic"])
def test_dead_teammate_state_does_not_change_outputs(comm):
    policy = make_policy(comm)
    obs = th.randn(B, N, OBS)
    alive = th.ones(B, N, dtype=th.bool)
    alive[:, 3] = False
    state = TeamState(th.randn(B, N, H), th.randn(B, N, H), th.ones(B, N))
    noise = policy.sample_noise(B)
    f1, _ = policy.core(obs, state, alive, noise)
    hidden = state.hidden.clone()
    hidden[:, 3] = 100.0
    f2, _ = policy.core(obs, TeamState(hidden, state.cell, state.gate), alive, noise)
    assert th.allclose(f1[:, :3], f2[:, :3], atol=1e-6)


def test_silent_teammate_state_does_not_change_outputs():
    policy = make_policy("tarmac")
    obs, alive = th.randn(B, N, OBS), th.ones(B, N, dtype=th.bool)
    gate = th.ones(B, N)
    gate[:, 0] = 0
    state = TeamState(th.randn(B, N, H), th.randn(B, N, H), gate)
    f1, _ = policy.core(obs, state, alive)
    hidden = state.hidden.clone()
    hidden[:, 0] = -50.0
    f2, _ = policy.core(obs, TeamState(hidden, state.cell, gate), alive)
    assert th.allclose(f1[:, 1:], f2[:, 1:], atol=1e-6)
    assert not th.allclose(f1[:, 0], f2[:, 0])  # its own memory still matters to itself


def sequence(policy, T=6):
    obs = th.randn(T, B, N, OBS)
    starts = th.zeros(T, B, N, dtype=th.bool)
    starts[0] = True
    alive = th.ones(T, B, N, dtype=th.bool)
    actions = th.randint(0, 5, (T, B, N))
    gates = th.randint(0, 2, (T, B, N))
    noise = th.stack([policy.sample_noise(B) for _ in range(T)]) if policy.comm_type == "magic" else None
    return policy.evaluate_sequence(
        obs,
        policy.initial_state(B),
        starts,
        alive,
        actions,
        gates,
        noise=noise,
        bptt_len=3,
        decode=True,
        grid_steps=np.arange(T) % 2 == 0,
    )


@pytest.mark.parametrize("comm", ["tarmac", "magic"])
def test_aux_loss_gradient_reaches_encoder_and_communication(comm):
    policy = make_policy(comm, vector_decoder=(5, 4), grid_decoder=(3, 10))
    out = sequence(policy)
    (out.vector.pow(2).mean() + out.grid.pow(2).mean()).backward()
    assert policy.encoder.weight.grad.abs().sum() > 0
    comm_grads = [p.grad for p in policy.comm.parameters() if p.grad is not None]
    assert comm_grads and sum(g.abs().sum() for g in comm_grads) > 0
    assert policy.action_net.weight.grad is None  # the heads are untouched by the aux loss


def test_decoders_exist_only_when_asked():
    bare = make_policy()
    assert bare.vector_decoder is None and bare.grid_decoder is None
    assert sequence(bare).vector is None
    full = make_policy(vector_decoder=(5, 4), grid_decoder=(3, 10))
    out = sequence(full)
    assert out.vector.shape == (6, B, N, 5, 4) and out.grid.shape == (3, B, N, 3, 10, 10)
    assert any(k.startswith("vector_decoder") for k in full.state_dict())
    assert not any(k.startswith(("vector_decoder", "grid_decoder")) for k in bare.state_dict())


def test_predict_recurrent_signature():
    policy = make_policy()
    obs = np.random.randn(B, N, OBS).astype(np.float32)
    actions, state = policy.predict(obs, None, np.ones(B, dtype=bool), deterministic=True)
    assert actions.shape == (B, N) and state[0].shape == (B, N, H)
    single, _ = policy.predict(obs[0], None, deterministic=True)
    assert single.shape == (N,) and np.array_equal(single, actions[0])
    with pytest.raises(ValueError, match="does not match"):
        policy.predict(np.zeros((B, N, OBS + 1), dtype=np.float32))


def test_bad_comm_names_choices():
    with pytest.raises(ValueError, match="tarmac"):
        make_policy("broadcast")
