"""The recurrent state of a batch of teams and what the policy's step and sequence passes return."""

from __future__ import annotations

from typing import NamedTuple

import torch as th


class TeamState(NamedTuple):
    """Recurrent state of a batch of teams: LSTM ``hidden``/``cell`` ``(B, N, H)`` and last ``gate`` ``(B, N)``."""

    hidden: th.Tensor
    cell: th.Tensor
    gate: th.Tensor


class StepOutput(NamedTuple):
    actions: th.Tensor
    gates: th.Tensor
    values: th.Tensor
    log_probs: th.Tensor
    state: TeamState
    noise: th.Tensor | None


class SequenceOutput(NamedTuple):
    values: th.Tensor  # (T, B, N)
    log_probs: th.Tensor  # (T, B, N) joint log-prob of action and gate
    entropy: th.Tensor  # (T, B, N)
    action_log_probs: th.Tensor  # (T, B, N, A), for imitation
    vector: th.Tensor | None  # (T, B, N, E, F), or (M, E, F) for the agent-steps in ``living``
    grid: th.Tensor | None  # (K, B, N, C, G, G) on the requested steps
    # flat indices into (T, B, N) of the agent-steps in play that ``vector``, ``features`` and ``cells`` hold
    # when some agents are out of play (computing only those); None when they are dense
    living: th.Tensor | None = None
    features: th.Tensor | None = None  # the belief features the decoders read: (T, B, N, F), or (M, F)
    cells: th.Tensor | None = None  # the LSTM cells: (T, B, N, H), or (M, H)
