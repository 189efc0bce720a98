"""The communicating recurrent actor-critic shared by all agents, and one class per communication type.

Per step, for all ``B x N`` agents at once::

    TarMAC / IC3Net / CommNet:  e = Enc(o);  m = Comm(h_prev, gates_prev, alive);  h, c = LSTM(e + m, (h_prev, c_prev))
    MAGIC:                      e = Enc(o);  h, c = LSTM(e, (h_prev, c_prev));    m = Comm(h, alive)
    MAGIC, messages_into_lstm:  e = Enc(o);  m = Comm(h_prev, alive);          h, c = LSTM(e + m, (h_prev, c_prev))
    heads on f = h (or [h ; m] for MAGIC's own order): action logits, talk/silent gate logits, value

Belief decoders read f (vector) and ``[f ; c]`` (grid); they exist only when asked for and only the
training loss calls them: ``predict()`` and rollouts never do (shipped agents keep them, so their beliefs can
be decoded).

One module past ~450 lines on purpose: it is learning code (``learning_code.LEARNING_CODE``), and moving code
between learning modules changes the fingerprint every run in progress checks; the base class and its
four small subclasses read best side by side.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import Schedule
from torch import nn
from torch.distributions import Categorical

from bepal_envs.core import choice_error
from bepal_zoo.common.belief import GridDecoder, VectorDecoder
from bepal_zoo.common.comm import (
    COMM_TYPES,
    MAGICComm,
    MeanComm,
    RowMessages,
    SequenceRows,
    TarMACComm,
    rows_of,
    scatter_rows,
)
from bepal_zoo.common.type_aliases import SequenceOutput, StepOutput, TeamState


class CommActorCriticPolicy(BasePolicy):
    """Recurrent communicating actor-critic with one parameter set for all agents.

    :param observation_space: ``Box`` of shape ``(N, obs_dim)`` (one team)
    :param action_space: ``MultiDiscrete`` with N equal entries
    :param lr_schedule: learning-rate schedule (for the optimizer)
    :param comm: ``"tarmac"``, ``"magic"``, ``"ic3net"``, ``"commnet"`` or ``"none"``
    :param hidden_size: LSTM size H
    :param gate: learn the IC3Net talk/silent gate (False: everyone always talks; ignored by MAGIC)
    :param comm_kwargs: extra arguments of the communication block
    :param messages_into_lstm: MAGIC only: compute the messages from the previous hidden states and add them to
        the LSTM input, in TarMAC's order, so what a teammate said is remembered; the heads then read ``h``
        (MAGIC's own order, the default, feeds the messages to the heads only, beside ``h``)
    :param vector_decoder: ``(n_entities, n_features)`` of the vector belief decoder, or None
    :param grid_decoder: ``(channels, grid_size)`` of the grid belief decoder, or None
    :param optimizer_class: optimizer (Adam by default)
    :param optimizer_kwargs: its arguments
    """

    #: run every agent slot through the networks, in play or not (the dense path; for tests and timings)
    compute_absent_agents: bool = False

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.MultiDiscrete,
        lr_schedule: Schedule,
        comm: str = "tarmac",
        hidden_size: int = 64,
        gate: bool = True,
        comm_kwargs: dict[str, Any] | None = None,
        messages_into_lstm: bool = False,
        vector_decoder: tuple[int, int] | None = None,
        grid_decoder: tuple[int, int] | None = None,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        use_sde: bool = False,
    ) -> None:
        if comm not in COMM_TYPES:
            raise choice_error("comm", comm, COMM_TYPES)
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 2:
            raise ValueError(f"observation_space must be a Box of shape (n_agents, obs_dim), got {observation_space}")
        if not isinstance(action_space, spaces.MultiDiscrete) or len(set(action_space.nvec.tolist())) != 1:
            raise ValueError(f"action_space must be a MultiDiscrete with one entry per agent, got {action_space}")
        super().__init__(observation_space, action_space, optimizer_class=optimizer_class, optimizer_kwargs=optimizer_kwargs)
        self.n_agents, obs_dim = observation_space.shape
        self.n_actions = int(action_space.nvec[0])
        self.comm_type, self.hidden_size = comm, hidden_size
        self.gated = gate and comm in ("tarmac", "ic3net")
        self.comm_kwargs = comm_kwargs or {}
        if messages_into_lstm and comm != "magic":
            raise ValueError(f"messages_into_lstm is an option of comm='magic' only, got comm={comm!r}")
        self.messages_into_lstm = messages_into_lstm
        #: the heads read ``[h ; m]``: MAGIC's own order
        self.heads_read_messages = comm == "magic" and not messages_into_lstm
        self.vector_shape = tuple(vector_decoder) if vector_decoder else None
        self.grid_shape = tuple(grid_decoder) if grid_decoder else None
        H = hidden_size
        self.encoder = nn.Linear(obs_dim, H)
        self.lstm = nn.LSTMCell(H, H)
        self.comm: nn.Module | None = {
            "tarmac": lambda: TarMACComm(H, **self.comm_kwargs),
            "magic": lambda: MAGICComm(H, **self.comm_kwargs),
            "ic3net": lambda: MeanComm(H),
            "commnet": lambda: MeanComm(H),
            "none": lambda: None,
        }[comm]()
        self.features_size = 2 * H if comm == "magic" and not messages_into_lstm else H
        self.action_net = nn.Linear(self.features_size, self.n_actions)
        self.gate_net = nn.Linear(self.features_size, 2) if self.gated else None
        self.value_net = nn.Linear(self.features_size, 1)
        self.vector_decoder = VectorDecoder(self.features_size, H, *self.vector_shape) if self.vector_shape else None
        self.grid_decoder = GridDecoder(self.features_size + H, *self.grid_shape) if self.grid_shape else None
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            comm=self.comm_type,
            hidden_size=self.hidden_size,
            gate=self.gated,
            comm_kwargs=self.comm_kwargs,
            messages_into_lstm=self.messages_into_lstm,
            vector_decoder=self.vector_shape,
            grid_decoder=self.grid_shape,
            lr_schedule=self._dummy_schedule,
        )
        return data

    # ------------------------------------------------------------------------------------------ core step
    def initial_state(self, n_envs: int) -> TeamState:
        zeros = th.zeros(n_envs, self.n_agents, self.hidden_size, device=self.device)
        return TeamState(zeros, zeros.clone(), th.zeros(n_envs, self.n_agents, device=self.device))

    @staticmethod
    def reset_state(state: TeamState, starts: th.Tensor) -> TeamState:
        """Zero the state of agents where ``starts`` ``(B, N)`` is true (new episode or new agent)."""
        keep = (~starts).float()
        return TeamState(state.hidden * keep.unsqueeze(-1), state.cell * keep.unsqueeze(-1), state.gate * keep)

    def sample_noise(self, n_envs: int) -> th.Tensor | None:
        if isinstance(self.comm, MAGICComm):
            return self.comm.sample_noise(n_envs, self.n_agents, self.device)
        return None

    def living_index(self, alive: th.Tensor) -> th.Tensor | None:
        """Flat indices of the agents in play (``alive`` of any shape), or None when all are (the dense path)."""
        if self.compute_absent_agents or bool(alive.all()):
            return None
        return alive.reshape(-1).nonzero().squeeze(1)

    def core(
        self,
        obs: th.Tensor,
        state: TeamState,
        alive: th.Tensor,
        noise: th.Tensor | None = None,
        living: th.Tensor | None = None,
        heads_messages: bool = True,
    ) -> tuple[th.Tensor, TeamState]:
        """One step of the team: belief features and the new state (gate left unchanged).

        ``heads_messages=False`` leaves MAGIC's messages to the heads out of the features (then ``h`` alone):
        they do not enter the recurrence, so a sequence pass computes them for all steps at once.

        Agents out of play have zero features and state. Given ``living`` (:meth:`living_index` of ``alive``),
        every per-agent network runs on the agents in play only, and the features are their rows ``(M, F)``;
        else all ``(B, N, F)``.
        """
        B, N, _ = obs.shape
        hidden, cell = state.hidden, state.cell
        message = None
        if self.comm_type in ("tarmac", "ic3net", "commnet"):
            assert self.comm is not None
            senders = alive & (state.gate > 0.5) if self.gated else alive
            message = self.comm(hidden, senders, alive, living)
        elif self.messages_into_lstm:
            assert isinstance(self.comm, MAGICComm) and noise is not None
            message = self.comm(hidden, alive, alive, noise, living)
        if living is None:
            encoded = self.encoder(obs)
            if message is not None:
                encoded = encoded + message
            hidden, cell = self.lstm(encoded.reshape(B * N, -1), (hidden.reshape(B * N, -1), cell.reshape(B * N, -1)))
            live = alive.unsqueeze(-1).float()
            hidden, cell = hidden.view(B, N, -1) * live, cell.view(B, N, -1) * live
            features = hidden
        else:
            encoded = self.encoder(rows_of(obs, living))
            if message is not None:
                encoded = encoded + message
            features, cell_rows = self.lstm(encoded, (rows_of(hidden, living), rows_of(cell, living)))
            hidden, cell = scatter_rows(features, living, (B, N)), scatter_rows(cell_rows, living, (B, N))
        if self.heads_read_messages and heads_messages:
            if living is None:
                features = self.head_features(hidden, alive, noise)
            else:
                assert isinstance(self.comm, MAGICComm) and noise is not None
                features = th.cat([features, self.comm(hidden, alive, alive, noise, living)], dim=-1)
        return features, TeamState(hidden, cell, state.gate)

    def head_features(self, hidden: th.Tensor, alive: th.Tensor, noise: th.Tensor | None) -> th.Tensor:
        """What the heads (and the belief decoders) read at one step, from the new hidden states ``(B, N, H)``:
        ``h``, or MAGIC's ``[h ; messages]``, ``noise`` being the step's (``StepOutput.noise``)."""
        if not self.heads_read_messages:
            return hidden
        assert isinstance(self.comm, MAGICComm) and noise is not None
        return th.cat([hidden, self.comm(hidden, alive, alive, noise)], dim=-1)

    def heads(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor | None, th.Tensor]:
        gate_logits = self.gate_net(features) if self.gate_net is not None else None
        return self.action_net(features), gate_logits, self.value_net(features).squeeze(-1)

    def team_heads(
        self, features: th.Tensor, living: th.Tensor | None, lead: tuple[int, ...]
    ) -> tuple[th.Tensor, th.Tensor | None, th.Tensor]:
        """:meth:`heads` laid out as ``(*lead, ...)``: of the rows ``living`` of the features (given as rows), and
        for every other agent the heads of zero features, as the dense path computes them."""
        if living is None:
            return self.heads(features)
        (logits, gate_logits, values), at_zero = self.heads(features), self.heads(features.new_zeros(1, features.shape[-1]))
        return (
            scatter_rows(logits, living, lead, at_zero[0]),
            None if gate_logits is None else scatter_rows(gate_logits, living, lead, at_zero[1]),
            scatter_rows(values, living, lead, at_zero[2]),
        )

    # ------------------------------------------------------------------------------------------ acting
    @th.no_grad()
    def act(
        self,
        obs: th.Tensor,
        state: TeamState,
        starts: th.Tensor,
        alive: th.Tensor,
        deterministic: bool = False,
        forced: tuple[th.Tensor, th.Tensor] | None = None,
    ) -> StepOutput:
        """Sample actions and gates for one step of every team (rollouts and ``predict``).

        :param forced: ``(actions (B, N), games (B,))``: in those games the given actions (a teacher's) are
            executed instead, and the log-probabilities are the policy's for them; gates are always sampled
        """
        state = self.reset_state(state, starts)
        noise = self.sample_noise(obs.shape[0])
        living = self.living_index(alive)
        features, state = self.core(obs, state, alive, noise, living)
        logits, gate_logits, values = self.team_heads(features, living, alive.shape)
        dist = Categorical(logits=logits, validate_args=False)
        actions = logits.argmax(-1) if deterministic else dist.sample()
        if forced is not None:
            actions = th.where(forced[1][:, None], forced[0], actions)
        log_probs = dist.log_prob(actions)
        if gate_logits is not None:
            gate_dist = Categorical(logits=gate_logits, validate_args=False)
            gates = gate_logits.argmax(-1) if deterministic else gate_dist.sample()
            log_probs = log_probs + gate_dist.log_prob(gates)
        else:
            gates = th.ones_like(actions)
        gates = gates * alive
        return StepOutput(actions, gates, values, log_probs, TeamState(state.hidden, state.cell, gates.float()), noise)

    @th.no_grad()
    def value_of(self, obs: th.Tensor, state: TeamState, alive: th.Tensor) -> th.Tensor:
        """Values ``(B, N)`` of the observations reached from ``state`` (to bootstrap time limits)."""
        living = self.living_index(alive)
        features, _ = self.core(obs, state, alive, self.sample_noise(obs.shape[0]), living)
        return self.team_heads(features, living, alive.shape)[2]

    def evaluate_sequence(
        self,
        obs: th.Tensor,
        init_state: TeamState,
        starts: th.Tensor,
        alive: th.Tensor,
        actions: th.Tensor,
        gates: th.Tensor,
        noise: th.Tensor | None = None,
        bptt_len: int = 10,
        decode: bool = False,
        grid_steps: np.ndarray | None = None,
    ) -> SequenceOutput:
        """Re-run stored team trajectories with gradients (truncated BPTT every ``bptt_len`` steps).

        :param obs: ``(T, B, N, obs_dim)``; ``starts``, ``alive``, ``actions``, ``gates`` ``(T, B, N)``
        :param noise: MAGIC's stored Gumbel noise ``(T, B, N, N, 2)``, so updates see the rollout's graphs
        :param decode: also run the belief decoders (vector on every step, grid on ``grid_steps``)
        """
        # sparse when some agent is ever out of play: the features are then the rows of the agent-steps in play
        living = self.living_index(alive)
        if living is None:
            feats, cells = self._dense_sequence(obs, init_state, starts, alive, gates, noise, bptt_len)
        else:
            feats, cells = self._sparse_sequence(obs, init_state, starts, alive, gates, noise, bptt_len, living)
        logits, gate_logits, values = self.team_heads(feats, living, alive.shape)
        action_log_probs = th.log_softmax(logits, dim=-1)
        dist = Categorical(logits=logits, validate_args=False)
        log_probs, entropy = dist.log_prob(actions), dist.entropy()
        if gate_logits is not None:
            gate_dist = Categorical(logits=gate_logits, validate_args=False)
            log_probs = log_probs + gate_dist.log_prob(gates)
            entropy = entropy + gate_dist.entropy()
        vector = grid = None
        if decode and self.vector_decoder is not None:
            vector = self.vector_decoder(feats)
        if decode:
            grid = self.decode_grid(feats, cells, grid_steps, living, alive.shape)
        return SequenceOutput(values, log_probs, entropy, action_log_probs, vector, grid, living, feats, cells)

    def decode_grid(
        self,
        features: th.Tensor,
        cells: th.Tensor,
        grid_steps: np.ndarray | None,
        living: th.Tensor | None = None,
        lead: tuple[int, ...] | None = None,
    ) -> th.Tensor | None:
        """The grid decoder on the steps ``grid_steps`` of a sequence's features and cells ``(T, B, N, ...)``
        (or their rows ``living`` of ``lead`` = ``(T, B, N)``): ``(K, B, N, C, G, G)``; None without a grid decoder
        or steps."""
        if self.grid_decoder is None or grid_steps is None or not grid_steps.any():
            return None
        if living is not None:
            assert lead is not None
            features, cells = scatter_rows(features, living, lead), scatter_rows(cells, living, lead)
        steps = np.flatnonzero(grid_steps)
        return self.grid_decoder(th.cat([features[steps], cells[steps]], dim=-1))

    def _dense_sequence(
        self,
        obs: th.Tensor,
        init_state: TeamState,
        starts: th.Tensor,
        alive: th.Tensor,
        gates: th.Tensor,
        noise: th.Tensor | None,
        bptt_len: int,
    ) -> tuple[th.Tensor, th.Tensor]:
        """The recurrence of :meth:`evaluate_sequence` on every agent slot: features and cells ``(T, B, N, ...)``."""
        state = init_state
        features, cells = [], []
        for t in range(obs.shape[0]):
            state = self.reset_state(state, starts[t])
            feat, state = self.core(obs[t], state, alive[t], None if noise is None else noise[t], heads_messages=False)
            features.append(feat)
            cells.append(state.cell)
            state = TeamState(state.hidden, state.cell, gates[t].float())
            if (t + 1) % bptt_len == 0:
                state = TeamState(state.hidden.detach(), state.cell.detach(), state.gate)
        stacked = th.stack(features)
        if self.heads_read_messages:
            stacked = th.cat([stacked, self._messages_to_heads(stacked, alive, noise)], dim=-1)
        return stacked, th.stack(cells)

    def _messages_to_heads(
        self, hidden: th.Tensor, alive: th.Tensor, noise: th.Tensor | None, living: th.Tensor | None = None
    ) -> th.Tensor:
        """MAGIC's messages to the heads for a whole sequence at once, from the hidden states ``(T, B, N, H)``:
        ``(T, B, N, H)``, or the rows ``living`` (flat indices into ``T x B x N``) as ``(M, H)``. They are not
        part of the recurrence, so one batched call over ``T * B`` games replaces T calls (the same values)."""
        assert isinstance(self.comm, MAGICComm) and noise is not None
        T, B, N, H = hidden.shape
        games = alive.reshape(T * B, N)
        messages = self.comm(hidden.reshape(T * B, N, H), games, games, noise.reshape(T * B, *noise.shape[2:]), living)
        return messages if living is not None else messages.view(T, B, N, H)

    def _sparse_sequence(
        self,
        obs: th.Tensor,
        init_state: TeamState,
        starts: th.Tensor,
        alive: th.Tensor,
        gates: th.Tensor,
        noise: th.Tensor | None,
        bptt_len: int,
        living: th.Tensor,
    ) -> tuple[th.Tensor, th.Tensor]:
        """The recurrence of :meth:`evaluate_sequence` on the agent-steps in play only (``living``: their flat
        indices into ``T x B x N``): features and cells as rows ``(M, ...)``, step-major.

        The state stays in rows from step to step: an agent's row at step t is gathered from its row at t-1 (at
        t = 0 from the initial state), or is zero for an agent that starts (a new episode or a new car). Those
        indices, the encoder (not recurrent), the gates' senders and the communication masks are computed once
        for all steps, so each step runs only the recurrent part, on the rows.
        """
        T, B, N = alive.shape
        BN, H = B * N, self.hidden_size
        in_play = alive.reshape(T, BN)
        counts_t = in_play.sum(1)
        counts = counts_t.tolist()
        rows = SequenceRows.of(living, counts, BN)
        step_living = rows.per_step
        encoded = self.encoder(obs.reshape(-1, obs.shape[-1]).index_select(0, living)).split(counts)
        # where each agent-step's previous state is: a row of step t-1 (of the initial state at t = 0), else the
        # zero row appended after them
        keep = ~starts.reshape(T, BN)
        row = in_play.long().cumsum(1) - 1  # an agent's row among its step's rows
        source = th.empty(T, BN, dtype=th.long, device=alive.device)
        source[0] = th.where(keep[0], th.arange(BN, device=alive.device), BN)
        source[1:] = th.where(in_play[:-1] & keep[1:], row[:-1], counts_t[:-1, None])
        sources = source.reshape(-1).index_select(0, living).split(counts)
        message_of: RowMessages | None = None
        if self.comm_type in ("tarmac", "ic3net", "commnet"):
            assert isinstance(self.comm, (TarMACComm, MeanComm))
            if self.gated:  # a sender talked at the step before, and did not start since
                talked = th.cat([init_state.gate[None], gates[:-1].to(init_state.gate.dtype)]) > 0.5
                senders = alive & talked & keep.view(T, B, N)
            else:
                senders = alive
            message_of = self.comm.sequence_messages(senders, alive, rows)
        elif self.messages_into_lstm:
            assert isinstance(self.comm, MAGICComm) and noise is not None
            magic = self.comm

            def graph_messages(t: int, hidden: th.Tensor) -> th.Tensor:
                dense = scatter_rows(hidden, step_living[t], (B, N))
                return magic(dense, alive[t], alive[t], noise[t], step_living[t])

            message_of = graph_messages
        zero = init_state.hidden.new_zeros(1, H)
        hidden, cell = init_state.hidden.reshape(BN, H), init_state.cell.reshape(BN, H)
        features, cells = [], []
        for t in range(T):
            hidden = th.cat([hidden, zero]).index_select(0, sources[t])
            cell = th.cat([cell, zero]).index_select(0, sources[t])
            x = encoded[t] if message_of is None else encoded[t] + message_of(t, hidden)
            hidden, cell = self.lstm(x, (hidden, cell))
            features.append(hidden)
            cells.append(cell)
            if (t + 1) % bptt_len == 0:
                hidden, cell = hidden.detach(), cell.detach()
        rows_hidden = th.cat(features)
        if self.heads_read_messages:
            dense = scatter_rows(rows_hidden, living, (T, B, N))
            rows_hidden = th.cat([rows_hidden, self._messages_to_heads(dense, alive, noise, living)], dim=-1)
        return rows_hidden, th.cat(cells)

    # ------------------------------------------------------------------------------------------ SB3 API
    def _predict(self, observation: Any, deterministic: bool = False) -> th.Tensor:
        raise NotImplementedError("Team policies are recurrent: use predict(obs, state, episode_start)")

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> th.Tensor:  # type: ignore[override]
        raise NotImplementedError("Use act() (rollouts) or evaluate_sequence() (updates)")

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        alive: np.ndarray | None = None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Actions for team observations, with SB3's recurrent signature.

        :param observation: ``(B, N, obs_dim)`` (or ``(N, obs_dim)`` for one game)
        :param state: ``(hidden, cell, gate)`` from the previous call, or None at the start
        :param episode_start: ``(B,)``: games that begin a new episode
        :param alive: ``(B, N)`` agents in play; by default agents whose observation is not all zeros
        :return: actions ``(B, N)`` (or ``(N,)``) and the next state
        """
        self.set_training_mode(False)
        single = observation.ndim == 2
        obs_np = observation[None] if single else observation
        if obs_np.shape[1:] != self.observation_space.shape:
            raise ValueError(f"Observation shape {observation.shape} does not match {self.observation_space.shape}")
        obs = th.as_tensor(obs_np, dtype=th.float32, device=self.device)
        B = obs.shape[0]
        alive_t = obs.abs().sum(-1) > 0 if alive is None else th.as_tensor(np.reshape(alive, (B, -1)), device=self.device)
        team_state = (
            self.initial_state(B) if state is None else TeamState(*(th.as_tensor(s, device=self.device) for s in state))
        )
        starts = th.zeros(B, self.n_agents, dtype=th.bool, device=self.device)
        if episode_start is not None:
            starts |= th.as_tensor(np.reshape(episode_start, (B, 1)), dtype=th.bool, device=self.device)
        out = self.act(obs, team_state, starts, alive_t.bool(), deterministic)
        actions = out.actions.cpu().numpy()
        new_state = tuple(s.cpu().numpy() for s in out.state)
        return (actions[0] if single else actions), new_state


class TarMACPolicy(CommActorCriticPolicy):
    """TarMAC attention over gated teammates' hidden states (BEPAL-Broadcast with belief decoders)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("comm", "tarmac")
        super().__init__(*args, **kwargs)


class MAGICPolicy(CommActorCriticPolicy):
    """MAGIC scheduler + graph-attention processor (BEPAL-GraphComm with belief decoders)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("comm", "magic")
        super().__init__(*args, **kwargs)


class IC3NetPolicy(CommActorCriticPolicy):
    """IC3Net: mean of the gated teammates' hidden states."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("comm", "ic3net")
        super().__init__(*args, **kwargs)


class CommNetPolicy(CommActorCriticPolicy):
    """CommNet: mean of all teammates' hidden states, everyone always talks."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("comm", "commnet")
        kwargs.setdefault("gate", False)
        super().__init__(*args, **kwargs)
