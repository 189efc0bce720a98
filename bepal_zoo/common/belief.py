"""Belief decoders (training only) and the targets and losses they learn from.

Vector targets, per viewer, one row per entity (as the authors build them):

* ``"entities"`` (Predator-Prey): every predator, then the prey: ``[row, col, d_row, d_col]`` with positions
  normalised by ``D - 1`` and ``d = (p(t') - p(t)) / k``, the k-step future displacement (``t' = t + k``,
  cut at the episode's last step or the buffer's last step).
* ``"cars"`` (Traffic Junction, the TJ-branch form plus presence): every car: ``[row, col, one-hot id (N),
  action at t, in system]``.
* ``"state"`` (Robotic Warehouse): every entity's ``[row, col]`` and the features the env gives with them
  (``entity_features``: direction one-hot, carrying, is-request).

Losses are means over the valid elements, so coefficients mean the same for any batch or team size.
"""

from __future__ import annotations

from typing import cast

import numpy as np
import torch as th
from torch import nn

from bepal_envs.core import choice_error

VECTOR_TARGETS = ("entities", "cars", "state")


class VectorDecoder(nn.Module):
    """Two-layer MLP from an agent's belief features to ``(n_entities, n_features)``."""

    def __init__(self, in_size: int, hidden_size: int, n_entities: int, n_features: int) -> None:
        super().__init__()
        self.shape = (n_entities, n_features)
        self.net = nn.Sequential(nn.Linear(in_size, hidden_size), nn.ReLU(), nn.Linear(hidden_size, n_entities * n_features))

    def forward(self, features: th.Tensor) -> th.Tensor:
        return self.net(features).view(*features.shape[:-1], *self.shape)


class GridDecoder(nn.Module):
    """CNN from ``[h ; c]`` to ``(channels, G, G)`` maps in [0, 1] (the authors' layers, sigmoid output)."""

    def __init__(self, in_size: int, channels: int = 3, grid_size: int = 10) -> None:
        super().__init__()
        if grid_size % 2:
            raise ValueError(f"grid_size must be even (the decoder upsamples by 2), got {grid_size}")
        self.base = grid_size // 2
        # in-place ReLUs: no layer's backward reads what they overwrite, and their own backward reads the output
        # (the same values and gradients bit for bit, without allocating the decoder's largest tensors twice)
        self.fc = nn.Sequential(nn.Linear(in_size, 32 * self.base * self.base), nn.ReLU(inplace=True))
        self.cnn = nn.Sequential(
            nn.ConvTranspose2d(32, 16, 3, stride=2, padding=1, output_padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 8, 3, padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(8, channels, 1),
            nn.Sigmoid(),
        )

    def forward(self, features: th.Tensor) -> th.Tensor:
        lead = features.shape[:-1]
        x = self.fc(features.reshape(-1, features.shape[-1])).view(-1, 32, self.base, self.base)
        if x.device.type == "cpu":
            # channels_last takes oneDNN's faster CPU kernels: forward and backward of 10x10 maps in ~40 % less
            # time (docs/speed.md; the same values up to float rounding, not bit for bit)
            x = x.contiguous(memory_format=th.channels_last)
        out = self.cnn(x).contiguous()  # callers may view it as they like
        return out.view(*lead, *out.shape[1:])


def episode_last_index(episode_starts: np.ndarray) -> np.ndarray:
    """``(T, B)``: for every step, the index of the last step of the same episode inside the buffer."""
    T = episode_starts.shape[0]
    last = np.empty(episode_starts.shape, dtype=np.int64)
    last[-1] = T - 1
    for t in range(T - 2, -1, -1):
        last[t] = np.where(episode_starts[t + 1], t, last[t + 1])
    return last


def motion_targets(positions: np.ndarray, episode_starts: np.ndarray, horizon: int) -> np.ndarray:
    """``(T, B, E, 2)`` future displacement ``(p(t') - p(t)) / horizon``, ``t' = min(t + horizon, episode end)``."""
    T = positions.shape[0]
    future = np.minimum(np.arange(T)[:, None] + horizon, episode_last_index(episode_starts))  # (T, B)
    ahead = np.take_along_axis(positions, future[:, :, None, None], axis=0)
    return (ahead - positions) / np.float32(horizon)


def vector_targets(
    kind: str,
    positions: np.ndarray,
    episode_starts: np.ndarray,
    actions: np.ndarray,
    alive: np.ndarray,
    horizon: int = 5,
    entity_features: np.ndarray | None = None,
) -> np.ndarray:
    """``(T, B, E, F)`` targets shared by all viewers (see the module docstring).

    :param positions: ``(T, B, E, 2)`` normalised entity positions
    :param episode_starts: ``(T, B)``
    :param actions: ``(T, B, N)`` environment actions
    :param alive: ``(T, B, N)``
    :param entity_features: ``(T, B, E, F)`` (``"state"`` only)
    """
    if kind == "entities":
        return np.concatenate([positions, motion_targets(positions, episode_starts, horizon)], axis=-1).astype(np.float32)
    if kind == "cars":
        T, B, N = actions.shape
        ids = np.broadcast_to(np.eye(N, dtype=np.float32), (T, B, N, N))
        return np.concatenate(
            [positions, ids, actions[..., None].astype(np.float32), alive[..., None].astype(np.float32)], axis=-1
        ).astype(np.float32)
    if kind == "state":
        if entity_features is None:
            raise ValueError('The "state" vector target needs the env\'s entity_features')
        return np.concatenate([positions, entity_features], axis=-1).astype(np.float32)
    raise choice_error("vector target", kind, VECTOR_TARGETS)


def vector_target_shape(kind: str, n_agents: int, n_entities: int, n_features: int = 0) -> tuple[int, int]:
    if kind == "entities":
        return n_entities, 4
    if kind == "cars":
        return n_agents, n_agents + 4
    if kind == "state":
        return n_entities, 2 + n_features
    raise choice_error("vector target", kind, VECTOR_TARGETS)


def decoder_shapes(
    kind: str, extras: dict[str, np.ndarray], n_agents: int, vector: bool, grid: bool
) -> dict[str, tuple[int, int]]:
    """The policy's ``vector_decoder`` / ``grid_decoder`` shapes for the targets an env gives in ``extras``.

    :param kind: the env's vector target kind (see the module docstring)
    :param extras: one ``get_extras()`` of the env (``positions`` ``(B, E, 2)``, ``entity_features``, ``belief_grid``)
    :param vector: build the vector decoder (its loss has a weight)
    :param grid: build the grid decoder
    """
    shapes = {}
    if vector:
        n_features = extras["entity_features"].shape[-1] if "entity_features" in extras else 0
        shapes["vector_decoder"] = vector_target_shape(kind, n_agents, extras["positions"].shape[1], n_features)
    if grid:
        if "belief_grid" not in extras:
            raise ValueError("grid_coef > 0 needs an env made with belief_grid=True (it provides the grid targets)")
        shapes["grid_decoder"] = (extras["belief_grid"].shape[2], extras["belief_grid"].shape[-1])
    return shapes


def masked_mse(prediction: th.Tensor, target: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """Mean squared error over the agents in ``mask`` (broadcast over the trailing target axes)."""
    error = (prediction - target).pow(2)
    error = error.reshape(*mask.shape, -1).mean(-1)
    return (error * mask).sum() / mask.sum().clamp(min=1.0)


def vector_belief_loss(
    decoder: VectorDecoder, features: th.Tensor, targets: th.Tensor, mask: th.Tensor, living: th.Tensor | None = None
) -> th.Tensor:
    """The vector belief loss: :func:`masked_mse` of every viewer's prediction against the shared targets.

    :param decoder: the policy's vector decoder
    :param features: belief features ``(T, B, N, F)``, or ``(M, F)`` for the agent-steps ``living`` (flat indices
        into ``(T, B, N)``, step-major, all in ``mask``) when only the agents in play were computed
    :param targets: ``(T, B, E, F)``, shared by the N viewers
    :param mask: ``(T, B, N)`` agents in play
    """
    if living is None:
        return masked_mse(decoder(features), targets.unsqueeze(2), mask)
    return rows_mse(decoder, features, targets.reshape(-1, *targets.shape[2:]), living // mask.shape[-1])


def rows_mse(decoder: VectorDecoder, features: th.Tensor, targets: th.Tensor, game_steps: th.Tensor) -> th.Tensor:
    """``F.mse_loss(decoder(features), targets[game_steps])`` without building either ``(M, E, F)`` tensor.

    Viewers of one game-step share its target ``y_g``, and the output layer is linear (``p = W z + b`` on the
    hidden layer ``z``), so the summed squared error is

        sum_r |W z_r + b - y_g(r)|^2 = <Z^T Z, W^T W> + 2 (sum_r z_r) . W^T b + M |b|^2
                                       - 2 sum_g (W S_g + n_g b) . y_g + sum_g n_g |y_g|^2

    with ``S_g`` the sum of ``z`` over the ``n_g`` viewers of game-step ``g``: the output layer runs on the
    game-steps instead of the viewers, and the loss and its gradients are exact (to float rounding).

    :param features: ``(M, F)`` the viewers' belief features
    :param targets: ``(G, E, F)`` every game-step's target
    :param game_steps: ``(M,)`` each viewer's game-step, non-decreasing
    """
    if len(game_steps) == 0:
        return features.sum() * 0.0
    hidden = decoder.net[1](decoder.net[0](features))  # z: (M, D)
    out = cast(nn.Linear, decoder.net[2])
    weight, bias = out.weight, out.bias  # (EF, D), (EF,)
    steps, which, n_viewers = th.unique_consecutive(game_steps, return_inverse=True, return_counts=True)
    summed = hidden.new_zeros(len(steps), hidden.shape[1]).index_add(0, which, hidden)  # S_g
    shared = targets.reshape(targets.shape[0], -1).index_select(0, steps)  # y_g: (G, EF)
    n = n_viewers.to(hidden.dtype)
    squared = (
        ((hidden.T @ hidden) * (weight.T @ weight)).sum()
        + 2.0 * hidden.sum(0) @ (weight.T @ bias)
        + len(game_steps) * bias @ bias
        - 2.0 * ((summed @ weight.T + n[:, None] * bias) * shared).sum()
        + (n * shared.pow(2).sum(1)).sum()
    )
    return squared / (len(game_steps) * weight.shape[0])
