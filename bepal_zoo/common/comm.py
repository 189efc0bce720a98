"""Communication blocks over a team axis: every tensor is ``(B, N, ...)``, all agents at once.

Each block maps the team's hidden states to one incoming message per agent. ``senders`` marks agents
whose message may be heard (alive and, with a gate, talking); ``receivers`` marks agents that listen
(alive). A masked sender has no effect at all on anyone's message (tested), and a masked receiver gets 0.

Given ``living`` (the flat indices into ``B x N`` of the agents in play, a superset of the senders and the
receivers), a block runs its per-agent layers on those agents only and returns their messages as rows
``(M, H)``: the same messages (to float rounding) at a fraction of the cost when most slots are empty.
Over a whole stored sequence, :meth:`sequence_messages` gives one step's messages from the rows of the
agents in play (``RowMessages``), with every mask computed once for all steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import torch as th
import torch.nn.functional as F
from torch import nn

from bepal_envs.core import choice_error

COMM_TYPES = ("tarmac", "magic", "ic3net", "commnet", "none")
#: MAGIC's communication graph: drawn by the learned scheduler, or every pair of living agents
MAGIC_GRAPHS = ("learned", "complete")


def _masked_softmax(scores: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """Softmax over the last axis restricted to ``mask``; rows without any allowed entry give zeros."""
    weights = th.softmax(scores.masked_fill(~mask, -1e9), dim=-1)
    return weights * mask


def rows_of(x: th.Tensor, living: th.Tensor) -> th.Tensor:
    """The rows ``living`` of ``x`` ``(B, N, F)`` as ``(M, F)``."""
    return x.reshape(-1, x.shape[-1]).index_select(0, living)  # index_select: its backward is a fast index_add


def scatter_rows(rows: th.Tensor, living: th.Tensor, lead: tuple[int, ...], fill: th.Tensor | None = None) -> th.Tensor:
    """``(*lead, ...)`` with ``rows`` ``(M, ...)`` at the flat indices ``living`` and ``fill`` (one row ``(1, ...)``,
    zeros by default) everywhere else; differentiable in ``rows`` and ``fill``."""
    n_rows, tail = math.prod(lead), rows.shape[1:]
    base = rows.new_zeros(n_rows, *tail) if fill is None else fill.expand(n_rows, *tail)
    return base.index_copy(0, living, rows).view(*lead, *tail)


def _no_self(mask: th.Tensor) -> th.Tensor:
    """``(..., N, N)`` sender mask without the diagonal."""
    eye = th.eye(mask.shape[-1], dtype=th.bool, device=mask.device)
    return mask & ~eye


#: ``message(t, hidden_rows)``: the messages ``(M_t, H)`` that step ``t``'s agents in play hear, given their
#: hidden states as rows ``(M_t, H)`` (in the order of the step's flat indices into ``B x N``)
RowMessages = Callable[[int, th.Tensor], th.Tensor]


@dataclass(frozen=True)
class SequenceRows:
    """The agent-steps in play of a stored ``(T, B, N)`` sequence, step-major: ``living`` their flat indices
    into ``T x B x N``, ``counts`` how many per step, ``per_step`` each step's flat indices into ``B x N``."""

    living: th.Tensor
    counts: list[int]
    per_step: tuple[th.Tensor, ...]

    @classmethod
    def of(cls, living: th.Tensor, counts: list[int], team_slots: int) -> SequenceRows:
        """From ``living`` and ``counts``; ``team_slots`` is ``B * N``."""
        return cls(living, counts, (living % team_slots).split(counts))

    def column(self, x: th.Tensor, dtype: th.dtype) -> tuple[th.Tensor, ...]:
        """``x`` ``(T, B, N)`` as one ``(M_t, 1)`` column per step, for the rows in play."""
        return x.reshape(-1).index_select(0, self.living).unsqueeze(1).to(dtype).split(self.counts)


def dense_sequence_messages(block: nn.Module, senders: th.Tensor, receivers: th.Tensor, rows: SequenceRows) -> RowMessages:
    """:data:`RowMessages` of any block from its one-step ``forward``: the rows are laid out as ``(B, N, H)``."""
    lead = senders.shape[1:]

    def message(t: int, hidden: th.Tensor) -> th.Tensor:
        living = rows.per_step[t]
        return block(scatter_rows(hidden, living, lead), senders[t], receivers[t], living)

    return message


class TarMACComm(nn.Module):
    """TarMAC single-round attention: query from the receiver, key and value from each sender.

    :param hidden_size: size H of hidden states and messages
    :param key_size: size of queries and keys (16 in TarMAC and the authors' code)
    :param authors_masking: reproduce the authors' code instead of masking properly: messages are
        ``h * gate`` (silent senders send zeros but still take attention weight through the biases), the
        softmax runs over all N agents including self, and dead agents are not masked
    """

    def __init__(self, hidden_size: int, key_size: int = 16, authors_masking: bool = False) -> None:
        super().__init__()
        self.query = nn.Linear(hidden_size, key_size)
        self.key = nn.Linear(hidden_size, key_size)
        self.value = nn.Linear(hidden_size, hidden_size)
        self.out = nn.Linear(hidden_size, hidden_size)
        self.scale = 1.0 / math.sqrt(hidden_size)  # sqrt(H), as in TarMAC's and the authors' code
        self.authors_masking = authors_masking

    def forward(
        self, hidden: th.Tensor, senders: th.Tensor, receivers: th.Tensor, living: th.Tensor | None = None
    ) -> th.Tensor:
        if self.authors_masking:
            messages = hidden * senders.unsqueeze(-1)
            scores = self.query(hidden) @ self.key(messages).transpose(1, 2) * self.scale
            out = self.out(th.softmax(scores, dim=-1) @ self.value(messages))
            return out if living is None else rows_of(out, living)  # every slot takes weight here
        if living is None:
            query, key, value = self.query(hidden), self.key(hidden), self.value(hidden)
        else:  # agents out of play send nothing and hear nothing, so their projections may be anything: zeros
            rows, lead = rows_of(hidden, living), hidden.shape[:2]
            query, key = scatter_rows(self.query(rows), living, lead), scatter_rows(self.key(rows), living, lead)
            value = scatter_rows(self.value(rows), living, lead)
        scores = query @ key.transpose(1, 2) * self.scale  # (B, N_recv, N_send)
        mask = _no_self(senders.unsqueeze(1).expand_as(scores))
        weights = _masked_softmax(scores, mask)
        heard = mask.any(-1, keepdim=True) & receivers.unsqueeze(-1)
        if living is None:
            return self.out(weights @ value) * heard
        return self.out(rows_of(weights @ value, living)) * rows_of(heard, living)

    def sequence_messages(self, senders: th.Tensor, receivers: th.Tensor, rows: SequenceRows) -> RowMessages:
        """:data:`RowMessages` over a stored sequence (``senders``, ``receivers`` ``(T, B, N)``; ``rows`` the
        agent-steps in play). Per step: one product for query, key and value of the rows, the attention of the
        step's games, the output of the rows; the masks are computed once for all steps."""
        if self.authors_masking:  # every slot takes weight: the dense step
            return dense_sequence_messages(self, senders, receivers, rows)
        T, B, N = senders.shape
        step_living = rows.per_step
        blocked = ~_no_self(senders.unsqueeze(-2).expand(T, B, N, N))  # (T, B, N_recv, N_send)
        heard = rows.column(~blocked.all(-1) & receivers, self.out.weight.dtype)
        # the scale is folded into the query; the three projections are one product
        weight = th.cat([self.query.weight * self.scale, self.key.weight, self.value.weight])
        bias = th.cat([self.query.bias * self.scale, self.key.bias, self.value.bias])
        K = self.query.out_features

        def message(t: int, hidden: th.Tensor) -> th.Tensor:
            projected = scatter_rows(F.linear(hidden, weight, bias), step_living[t], (B, N))
            query, key, value = projected[..., :K], projected[..., K : 2 * K], projected[..., 2 * K :]
            # a receiver no one may talk to gets uniform weights here, and 0 from ``heard``
            weights = th.softmax((query @ key.transpose(1, 2)).masked_fill(blocked[t], -1e9), dim=-1)
            return self.out(rows_of(weights @ value, step_living[t])) * heard[t]

        return message


class MeanComm(nn.Module):
    """IC3Net/CommNet: the sum of the talking teammates' hidden states over the number of living teammates
    (IC3Net's average: a silent teammate counts as a zero message), then a linear map. With everyone talking
    (CommNet) it is their mean. ``receivers`` are the living agents (every caller passes ``alive``): they are
    the teammates counted."""

    def __init__(self, hidden_size: int) -> None:
        super().__init__()
        self.out = nn.Linear(hidden_size, hidden_size)

    def forward(
        self, hidden: th.Tensor, senders: th.Tensor, receivers: th.Tensor, living: th.Tensor | None = None
    ) -> th.Tensor:
        N = senders.shape[1]
        mask = _no_self(senders.unsqueeze(1).expand(-1, N, -1)).float()
        count = _no_self(receivers.unsqueeze(1).expand(-1, N, -1)).sum(-1, keepdim=True).float()  # living teammates
        mean = (mask @ hidden) / count.clamp(min=1.0)
        heard = (count > 0) & receivers.unsqueeze(-1)
        if living is None:
            return self.out(mean) * heard
        return self.out(rows_of(mean, living)) * rows_of(heard, living)

    def sequence_messages(self, senders: th.Tensor, receivers: th.Tensor, rows: SequenceRows) -> RowMessages:
        """:data:`RowMessages` over a stored sequence (see :meth:`TarMACComm.sequence_messages`): the averaging
        weights of every step are computed once."""
        T, B, N = senders.shape
        step_living = rows.per_step
        mask = _no_self(senders.unsqueeze(-2).expand(T, B, N, N)).to(self.out.weight.dtype)
        count = _no_self(receivers.unsqueeze(-2).expand(T, B, N, N)).sum(-1, keepdim=True).to(mask.dtype)
        share = mask / count.clamp(min=1.0)
        heard = rows.column((count.squeeze(-1) > 0) & receivers, self.out.weight.dtype)

        def message(t: int, hidden: th.Tensor) -> th.Tensor:
            mean = share[t] @ scatter_rows(hidden, step_living[t], (B, N))
            return self.out(rows_of(mean, step_living[t])) * heard[t]

        return message


class GraphAttention(nn.Module):
    """Dense multi-head graph attention (GAT) over a given ``(B, N, N)`` adjacency (receiver, sender), as MAGIC's.

    :param concat: concatenate the heads (else average them)
    :param normalize: renormalise the weights over the edges after multiplying them by the adjacency (MAGIC's
        ``*_gat_normalize``; without it a receiver's weights sum to less than 1 where senders are off)
    :param bias: add a learned bias to the output (MAGIC's layers have one, zero at the start)
    """

    def __init__(
        self, in_size: int, out_size: int, n_heads: int, concat: bool, normalize: bool = True, bias: bool = False
    ) -> None:
        super().__init__()
        self.n_heads, self.out_size, self.concat, self.normalize = n_heads, out_size, concat, normalize
        self.proj = nn.Linear(in_size, n_heads * out_size, bias=False)
        self.att_recv = nn.Parameter(th.empty(n_heads, out_size))
        self.att_send = nn.Parameter(th.empty(n_heads, out_size))
        nn.init.xavier_uniform_(self.att_recv)
        nn.init.xavier_uniform_(self.att_send)
        self.bias = nn.Parameter(th.zeros(out_size if not concat else n_heads * out_size)) if bias else None

    def forward(self, x: th.Tensor, adjacency: th.Tensor, living: th.Tensor | None = None) -> th.Tensor:
        """:param living: agents in play; the others' ``x`` is zero, and so their projection (no bias)"""
        B, N, _ = x.shape
        projected = self.proj(x) if living is None else scatter_rows(self.proj(rows_of(x, living)), living, (B, N))
        h = projected.view(B, N, self.n_heads, self.out_size).transpose(1, 2)  # (B, heads, N, out)
        logits = (h * self.att_recv[:, None]).sum(-1, keepdim=True) + (h * self.att_send[:, None]).sum(-1).unsqueeze(-2)
        logits = F.leaky_relu(logits, 0.2)  # (B, heads, N_recv, N_send)
        adjacency = adjacency.unsqueeze(1)
        # MAGIC's order: the softmax runs over every sender, edge or not (a non-edge's logit is 0), then the
        # weights are multiplied by the adjacency and (normalize) renormalised over the edges. The values are
        # the softmax over the edges alone, but an edge that is off keeps a gradient through the
        # straight-through adjacency, so the scheduler can learn to switch it on (a softmax masked to the
        # edges gives it none, and the learned graphs then emptied: docs/results/graph-pp/)
        weights = th.softmax(logits * adjacency, dim=-1) * adjacency
        if self.normalize:
            weights = weights + 1e-15  # a receiver without any edge: 0 / 0 would be NaN
            weights = weights / weights.sum(-1, keepdim=True) * adjacency
        out = weights @ h
        out = out.transpose(1, 2).reshape(B, N, -1) if self.concat else out.mean(1)
        return out if self.bias is None else out + self.bias


def _scheduler(in_size: int) -> tuple[nn.Sequential, nn.Linear]:
    """One MAGIC sub-scheduler: the MLP that reads ``[x_i ; x_j]`` of a pair, and its 2-way edge logits."""
    width = in_size // 2
    return nn.Sequential(nn.Linear(2 * in_size, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU()), nn.Linear(width, 2)


class MAGICComm(nn.Module):
    """MAGIC: a scheduler draws a directed hard graph, two graph-attention rounds carry the messages.

    A sub-scheduler scores every ordered pair from ``[h_i ; h_j]`` (or from a GAT encoding of the hidden states
    over the complete graph, ``encoder_heads``) and samples a hard Gumbel-softmax edge (straight-through). The
    Gumbel noise is an input, so an update can replay the rollout's graphs. The defaults are the zoo's graph
    family; ``encoder_heads=8, encoder_size=32, second_graph=True, self_loops=False, gat_bias=True`` (with
    ``hidden_size=128``) is the computation of the MAGIC authors' Predator-Prey script.

    :param gat_hidden: size per head of the first round
    :param gat_heads: heads of the first round (concatenated)
    :param gat_heads_out: heads of the second round (averaged)
    :param self_loops: always let an agent hear itself, so no receiver is left without a neighbour (MAGIC's
        ``self_loop_type`` 1); False: the scheduler decides the self-edge too (type 2)
    :param graph: ``"learned"`` (the scheduler's graph) or ``"complete"`` (every living pair: the schedulers are
        kept but unused, for ablations)
    :param encoder_heads: heads of the GAT encoder the schedulers read (0: they read the hidden states)
    :param encoder_size: its output size
    :param second_graph: a second sub-scheduler draws the second round's graph (else both rounds share one)
    :param gat_bias: the graph-attention rounds add a learned bias

    The last first-round graph drawn is kept, detached, as ``last_adjacency`` ``(B, N, N)`` (receiver,
    sender), so rollouts can log how dense the scheduled graphs are.
    """

    def __init__(
        self,
        hidden_size: int,
        gat_hidden: int = 32,
        gat_heads: int = 4,
        gat_heads_out: int = 1,
        self_loops: bool = True,
        graph: str = "learned",
        encoder_heads: int = 0,
        encoder_size: int = 32,
        second_graph: bool = False,
        gat_bias: bool = False,
    ) -> None:
        super().__init__()
        if graph not in MAGIC_GRAPHS:
            raise choice_error("graph", graph, MAGIC_GRAPHS)
        self.encoder = (
            GraphAttention(hidden_size, encoder_size, encoder_heads, concat=False, normalize=False, bias=gat_bias)
            if encoder_heads
            else None
        )
        scheduler_in = encoder_size if encoder_heads else hidden_size
        self.scheduler, self.edge = _scheduler(scheduler_in)
        # (runs in progress fingerprint this module's syntax tree: typed by comment, not by annotation)
        self.scheduler2, self.edge2 = _scheduler(scheduler_in) if second_graph else (None, None)  # type: ignore[var-annotated]
        self.round1 = GraphAttention(hidden_size, gat_hidden, gat_heads, concat=True, bias=gat_bias)
        self.round2 = GraphAttention(gat_hidden * gat_heads, hidden_size, gat_heads_out, concat=False, bias=gat_bias)
        self.self_loops, self.graph = self_loops, graph
        self.last_adjacency: th.Tensor | None = None

    def scheduler_parameters(self) -> list[nn.Parameter]:
        """The parameters that only the graphs' drawing reads (the sub-schedulers and their encoder)."""
        parts = [self.encoder, self.scheduler, self.edge, self.scheduler2, self.edge2]
        return [p for part in parts if part is not None for p in part.parameters()]

    @property
    def n_graphs(self) -> int:
        return 1 if self.scheduler2 is None else 2

    def noise_shape(self, n_envs: int, n_agents: int) -> tuple[int, ...]:
        return (n_envs, n_agents, n_agents, 2 * self.n_graphs)

    def sample_noise(self, n_envs: int, n_agents: int, device: th.device) -> th.Tensor:
        uniform = th.rand(self.noise_shape(n_envs, n_agents), device=device).clamp(1e-10, 1.0 - 1e-10)
        return -th.log(-th.log(uniform))

    def edge_logits(self, x: th.Tensor, mask: th.Tensor, living: th.Tensor | None = None, second: bool = False) -> th.Tensor:
        """``(B, N, N, 2)`` edge logits of every (receiver, sender) pair from ``[x_i ; x_j]`` (the second
        sub-scheduler's with ``second``); with ``living``, of the pairs in ``mask`` only (the others are masked
        out of the graph, and are left 0).

        The first layer on ``[x_i ; x_j]`` is ``W_recv x_i + W_send x_j + b``: it is computed per agent (with
        ``living``, per agent in play) and summed per pair, N times fewer products than on the concatenated pairs.
        """
        scheduler, edge = (self.scheduler2, self.edge2) if second else (self.scheduler, self.edge)
        assert scheduler is not None and edge is not None
        B, N, H = x.shape
        first = cast(nn.Linear, scheduler[0])
        if living is None:  # the first layer per agent, summed per pair
            as_recv, as_send = F.linear(x, first.weight[:, :H], first.bias), F.linear(x, first.weight[:, H:])
            return edge(scheduler[1:](as_recv.unsqueeze(2) + as_send.unsqueeze(1)))
        rows = rows_of(x, living)
        slot = th.full((B * N,), -1, dtype=th.long, device=x.device)
        slot[living] = th.arange(len(living), device=x.device)  # flat agent -> its row
        pair = mask.reshape(-1).nonzero().squeeze(1)  # flat (b, i, j)
        game, recv, send = pair // (N * N), pair // N % N, pair % N
        as_recv = F.linear(rows, first.weight[:, :H], first.bias)
        as_send = F.linear(rows, first.weight[:, H:])
        logits = edge(scheduler[1:](as_recv[slot[game * N + recv]] + as_send[slot[game * N + send]]))
        return scatter_rows(logits, pair, (B, N, N))

    def _draw(
        self, x: th.Tensor, mask: th.Tensor, receivers: th.Tensor, noise: th.Tensor, living: th.Tensor | None, second: bool
    ) -> th.Tensor:
        """One hard Gumbel-softmax graph ``(B, N, N)`` over the pairs in ``mask``, straight-through."""
        N = x.shape[1]
        if self.graph == "complete":
            adjacency = mask.float()
        else:
            soft = th.softmax(self.edge_logits(x, mask, living, second) + noise, dim=-1)[..., 1]
            hard = (soft > 0.5).float()
            adjacency = (hard + soft - soft.detach()) * mask.float()  # straight-through
        if self.self_loops:
            eye = th.eye(N, device=x.device)
            adjacency = adjacency * (1 - eye) + eye * receivers.unsqueeze(-1).float()
        return adjacency

    def adjacency(
        self, hidden: th.Tensor, senders: th.Tensor, receivers: th.Tensor, noise: th.Tensor, living: th.Tensor | None = None
    ) -> tuple[th.Tensor, th.Tensor]:
        """The two rounds' graphs ``(B, N, N)`` (the same one twice without ``second_graph``) from the senders'
        hidden states (zero for the others)."""
        mask = receivers.unsqueeze(-1) & senders.unsqueeze(1)
        x = hidden if self.encoder is None else self.encoder(hidden, mask.float(), living)
        first = self._draw(x, mask, receivers, noise[..., :2], living, second=False)
        self.last_adjacency = first.detach()
        if self.scheduler2 is None:
            return first, first
        return first, self._draw(x, mask, receivers, noise[..., 2:4], living, second=True)

    def forward(
        self, hidden: th.Tensor, senders: th.Tensor, receivers: th.Tensor, noise: th.Tensor, living: th.Tensor | None = None
    ) -> th.Tensor:
        hidden = hidden * senders.unsqueeze(-1)
        first, second = self.adjacency(hidden, senders, receivers, noise, living)
        x = F.elu(self.round1(hidden, first, living))
        if living is None:
            return self.round2(x, second) * receivers.unsqueeze(-1)
        return rows_of(self.round2(x, second, living), living) * rows_of(receivers.unsqueeze(-1), living)
