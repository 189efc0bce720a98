"""The graph-communication step against MAGIC's published computation (Niu, Paleja and Gombolay, AAMAS 2021,
and the authors' code: ``magic.py`` and ``gnn_layers.py`` of CORE-Robotics-Lab/MAGIC).

``magic_step`` below re-states that computation for one game at a time, agent by agent and head by head as
the authors write it, on the weights of a ``CommActorCriticPolicy``: the LSTM step first (the messages never
enter it), the hidden states masked by the alive mask, a GAT encoder over the complete graph feeding two
sub-schedulers (hard Gumbel-softmax edges, straight-through), two graph-attention sub-processors (softmax
over every sender of ``e * adj``, times ``adj``, renormalised), the outgoing messages masked again, and the
action and value heads on ``[h ; comm]``. The policy, configured as the authors' Predator-Prey script, must
give the same hidden states, messages, logits, values and gradients (the scheduler's included).
"""

from __future__ import annotations

import pytest
import torch as th
import torch.nn.functional as F
from gymnasium import spaces

from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.type_aliases import TeamState

B, N, H, OBS, ACTIONS = 3, 4, 16, 6, 5
#: the MAGIC authors' Predator-Prey settings (train_pp_medium.sh), at a small hidden size
AUTHORS = {
    "gat_hidden": 8,
    "gat_heads": 2,
    "gat_heads_out": 1,
    "encoder_heads": 3,
    "encoder_size": 8,
    "second_graph": True,
    "self_loops": False,
    "gat_bias": True,
}


def gat_layer(x, adj, proj, att_recv, att_send, bias, heads, self_loop_type, average, normalize):
    """MAGIC's ``GraphAttention.forward`` for one game: ``x`` (N, in), ``adj`` (N receivers, N senders)."""
    n = x.shape[0]
    h = (x @ proj.T).view(n, heads, -1)
    if self_loop_type == 0:
        adj = adj * (1 - th.eye(n))
    elif self_loop_type == 1:
        adj = th.eye(n) + adj * (1 - th.eye(n))
    e = []
    for head in range(heads):
        coeff_i = h[:, head, :] @ att_recv[head][:, None]  # (N, 1): the receiver's term
        coeff_j = h[:, head, :] @ att_send[head][:, None]  # the sender's term
        e.append((coeff_i.expand(n, n) + coeff_j.T.expand(n, n)).unsqueeze(-1))
    e = F.leaky_relu(th.cat(e, dim=-1), 0.2)  # (N, N, heads)
    adj3 = adj.unsqueeze(-1).expand(n, n, heads)
    attention = F.softmax(e * adj3, dim=1) * adj3
    if normalize:
        if self_loop_type != 1:
            attention = attention + 1e-15
        attention = attention / attention.sum(dim=1).unsqueeze(1).expand(n, n, heads) * adj3
    out = [attention[:, :, head] @ h[:, head, :] for head in range(heads)]
    out = th.stack(out, dim=-1).mean(-1) if average else th.cat(out, dim=-1)
    return out if bias is None else out + bias


def layer_of(layer, x, adj, **settings):
    """:func:`gat_layer` with the weights of one of the policy's ``GraphAttention`` layers."""
    return gat_layer(x, adj, layer.proj.weight, layer.att_recv, layer.att_send, layer.bias, layer.n_heads, **settings)


def sub_scheduler(x, mlp, edge, alive, noise):
    """MAGIC's ``sub_scheduler`` (directed): a hard Gumbel-softmax edge per (receiver, sender) pair."""
    n = x.shape[0]
    pairs = th.cat([x.repeat(1, n).view(n * n, -1), x.repeat(n, 1)], dim=1).view(n, n, -1)  # [x_i ; x_j]
    logits = edge(mlp(pairs))
    soft = F.softmax(logits + noise, dim=-1)  # F.gumbel_softmax(tau=1, hard=True) with the given noise
    hard = F.one_hot(soft.argmax(-1), 2).float()
    edges = (hard - soft.detach() + soft)[..., 1]
    mask = alive.view(n, 1).float()
    return edges * mask.expand(n, n) * mask.expand(n, n).T


def magic_step(policy, obs, hidden, cell, alive, noise):
    """MAGIC's ``forward`` for each game: action logits, values, new hidden and cell states, messages."""
    comm_block = policy.comm
    results = []
    for game in range(obs.shape[0]):
        mask = alive[game].view(N, 1).float()
        encoded = policy.encoder(obs[game])
        h, c = th._VF.lstm_cell(
            encoded,
            (hidden[game], cell[game]),
            policy.lstm.weight_ih,
            policy.lstm.weight_hh,
            policy.lstm.bias_ih,
            policy.lstm.bias_hh,
        )
        comm = h * mask
        complete = th.ones(N, N) * mask.expand(N, N) * mask.expand(N, N).T
        encoded_state = layer_of(comm_block.encoder, comm, complete, self_loop_type=1, average=True, normalize=False)
        adj1 = sub_scheduler(encoded_state, comm_block.scheduler, comm_block.edge, alive[game], noise[game, ..., :2])
        adj2 = sub_scheduler(encoded_state, comm_block.scheduler2, comm_block.edge2, alive[game], noise[game, ..., 2:])
        comm = F.elu(layer_of(comm_block.round1, comm, adj1, self_loop_type=2, average=False, normalize=True))
        comm = layer_of(comm_block.round2, comm, adj2, self_loop_type=2, average=True, normalize=True)
        comm = comm * mask
        features = th.cat([h, comm], dim=-1)
        results.append((policy.action_net(features), policy.value_net(features).squeeze(-1), h, c, comm))
    return [th.stack(part) for part in zip(*results, strict=True)]


def authors_policy(**overrides) -> CommActorCriticPolicy:
    th.manual_seed(0)
    kwargs = {"comm": "magic", "hidden_size": H, "comm_kwargs": {**AUTHORS, **overrides}}
    policy = CommActorCriticPolicy(spaces.Box(-1, 1, (N, OBS)), spaces.MultiDiscrete([ACTIONS] * N), lambda _: 1e-3, **kwargs)
    for p in policy.parameters():  # the GAT biases start at zero: set every weight, so each one is checked
        p.data.normal_(0.0, 0.5, generator=th.Generator().manual_seed(p.numel()))
    return policy


def inputs(dead: bool):
    gen = th.Generator().manual_seed(7)
    obs = th.randn(B, N, OBS, generator=gen)
    state = TeamState(th.randn(B, N, H, generator=gen), th.randn(B, N, H, generator=gen), th.ones(B, N))
    alive = th.ones(B, N, dtype=th.bool)
    if dead:
        alive[0, 1] = alive[2, 3] = alive[2, 0] = False
    noise = -th.log(-th.log(th.rand(B, N, N, 4, generator=gen).clamp(1e-10, 1 - 1e-10)))
    return obs, state, alive, noise


def loss_of(logits, values, alive):
    weights = th.arange(1.0, ACTIONS + 1)
    return ((th.log_softmax(logits, -1) * weights).sum(-1) * alive).sum() + (values.pow(2) * alive).sum()


def gradients(policy, loss):
    policy.zero_grad()
    loss.backward()
    return {name: p.grad.clone() for name, p in policy.named_parameters() if p.grad is not None}


@pytest.mark.parametrize(
    ("dead", "sparse"), [(False, False), (True, False), (True, True)], ids=["all-alive", "dead-dense", "dead-sparse"]
)
def test_magic_step_matches_the_authors_computation(dead, sparse):
    policy = authors_policy()
    obs, state, alive, noise = inputs(dead)
    live = alive.float()
    ref_logits, ref_values, ref_h, ref_c, ref_comm = magic_step(policy, obs, state.hidden, state.cell, alive, noise)
    ref_grads = gradients(policy, loss_of(ref_logits, ref_values, live))

    living = alive.reshape(-1).nonzero().squeeze(1) if sparse else None  # the rows of the agents in play
    features, new_state = policy.core(obs, state, alive, noise, living)
    logits, _, values = policy.team_heads(features, living, alive.shape)
    grads = gradients(policy, loss_of(logits, values, live))

    on = alive.unsqueeze(-1)
    th.testing.assert_close(new_state.hidden * on, ref_h * on)  # the LSTM step reads no message
    th.testing.assert_close(new_state.cell * on, ref_c * on)
    comm = features[:, H:] if sparse else features[..., H:]
    th.testing.assert_close(comm, ref_comm[alive] if sparse else ref_comm * on, rtol=1e-5, atol=1e-6)
    th.testing.assert_close(logits[alive], ref_logits[alive], rtol=1e-5, atol=1e-5)
    th.testing.assert_close(values[alive], ref_values[alive], rtol=1e-5, atol=1e-5)
    assert grads.keys() == ref_grads.keys()
    for name in ("comm.scheduler.0.weight", "comm.edge.weight", "comm.edge2.weight", "comm.encoder.proj.weight"):
        assert ref_grads[name].abs().sum() > 0, f"no gradient reaches {name}: the check would be vacuous"
    for name, grad in ref_grads.items():
        th.testing.assert_close(grads[name], grad, rtol=1e-4, atol=1e-5, msg=name)


def test_an_edge_that_is_off_still_gets_a_gradient():
    """MAGIC's sub-processors let the scheduler learn to switch an edge on: the loss has a gradient through the
    straight-through adjacency of every pair, off or on (a softmax masked to the edges gives off edges none)."""
    policy = authors_policy(second_graph=False, encoder_heads=0)
    obs, state, alive, noise = inputs(dead=False)
    drawn = []
    draw = policy.comm.adjacency

    def keeping_the_graph(*args, **kwargs):
        graphs = draw(*args, **kwargs)
        graphs[0].retain_grad()
        drawn.append(graphs[0])
        return graphs

    policy.comm.adjacency = keeping_the_graph
    features, _ = policy.core(obs, state, alive, noise)
    logits, _, values = policy.heads(features)
    loss_of(logits, values, alive.float()).backward()
    adjacency = drawn[0]
    off = (adjacency.detach() < 0.5) & ~th.eye(N, dtype=th.bool)
    assert off.any() and (adjacency.detach() > 0.5).any()
    assert (adjacency.grad[off] != 0).float().mean() > 0.9  # off edges (of living pairs) carry a gradient
