"""The communication graphs a MAGIC-family model draws on Predator-Prey: how dense, and who talks.

python -m bepal_zoo.analysis.graphs --env pp --models run/rl_model_250000_steps.zip run/pp.zip --episodes 256
python -m bepal_zoo.analysis.graphs --env pp --models bepal-trained-agents/magic/pp_1/pp.zip -o graphs.md

Plays each model (several checkpoints of one run show the graphs over training) on ``--episodes`` fresh games
with sampled actions and records, per step, the graph its scheduler drew (receiver x sender, self-loops left
out) and which predators see the prey. Per model it reports the mean steps to capture, the edge density
(edges between two living agents over such pairs), the out-edge rate of predators that see the prey (the
share of their teammates they send to) against that of the others, the share of steps on which a predator
that does not see the prey hears one that does, and the density over the episode's four quarters.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import make_vec_env
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.comm import MAGICComm
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.plots import markdown_table
from bepal_zoo.cli_args import (
    add_env_packages_argument,
    add_model_files_arguments,
    check_model_files,
    exit_with_error,
    parse_command_line,
    parse_key_values,
    print_table,
    run_command,
)
from bepal_zoo.cli import command_name
from bepal_zoo.runs import load_model


@dataclass
class GraphStats:
    """What :func:`graph_stats` measured of one model (rates in [0, 1])."""

    steps_to_capture: float
    edge_density: float
    seer_out_rate: float
    other_out_rate: float
    told_rate: float
    density_by_quarter: tuple[float, ...]


def _rate(samples: list[np.ndarray]) -> float:
    """The share of true entries over all steps' samples (NaN if there were none)."""
    flat = np.concatenate(samples)
    return float(flat.mean()) if flat.size else float("nan")


@th.no_grad()
def graph_stats(model: BEPAL, env: Any, n_episodes: int) -> GraphStats:
    """Play ``model`` on every game of ``env`` (a Predator-Prey ``TeamVecEnv``) until ``n_episodes`` episodes end."""
    policy = model.policy
    comm = policy.comm
    if not isinstance(comm, MAGICComm):
        raise ValueError(f"graph statistics need a MAGIC-family model (magic, bepal_graph), got comm={policy.comm_type!r}")
    if not hasattr(env.game, "entity_visibility"):
        raise ValueError("graph statistics need a Predator-Prey env (who sees the prey)")
    if policy.observation_space.shape != env.observation_space.shape:
        raise ValueError(
            f"the model observes {policy.observation_space.shape}, the env {env.observation_space.shape}: another env id"
        )
    policy.set_training_mode(False)
    B, N = env.num_envs, policy.n_agents
    off_diagonal = ~np.eye(N, dtype=bool)
    obs = env.reset()
    state = policy.initial_state(B)
    starts = np.ones((B, N), dtype=bool)
    step_of_game = np.zeros(B, dtype=int)
    edges: list[np.ndarray] = []
    seer_out: list[np.ndarray] = []
    other_out: list[np.ndarray] = []
    told: list[np.ndarray] = []
    quarter_edges: dict[int, list[float]] = {}
    scores: list[float] = []
    while len(scores) < n_episodes:
        alive = env.get_extras(belief_grid=False)["alive"]
        sees = env.game.entity_visibility()[:, :, -1] & alive  # (B, N): the prey in predator n's window
        out = policy.act(th.as_tensor(obs, dtype=th.float32), state, th.as_tensor(starts), th.as_tensor(alive))
        assert comm.last_adjacency is not None
        graph = (comm.last_adjacency.numpy() > 0.5) & off_diagonal  # (B, receiver, sender)
        living = alive[:, :, None] & alive[:, None, :] & off_diagonal
        sent = graph.transpose(0, 2, 1)  # (B, sender, receiver)
        edges.append(graph[living])
        seer_out.append(sent[living & sees[:, :, None]])
        other_out.append(sent[living & ~sees[:, :, None]])
        hears_seer = (graph & sees[:, None, :]).any(-1)  # (B, receiver)
        seer_exists = sees.any(-1, keepdims=True)
        listening = alive & ~sees & seer_exists  # could be told: a teammate sees the prey, this one does not
        told.append(hears_seer[listening])
        for game in range(B):
            quarter = min(step_of_game[game] * 4 // env.game.max_steps, 3)
            quarter_edges.setdefault(quarter, []).extend(graph[game][living[game]].tolist())
        obs, _, dones, infos = env.step(out.actions.numpy())
        state, step_of_game = out.state, step_of_game + 1
        starts = np.repeat(dones[:, None], N, axis=1)
        for ended in np.flatnonzero(dones):
            if len(scores) < n_episodes:
                scores.append(float(infos[ended]["episode"]["steps_to_capture"]))
        step_of_game[dones] = 0
    return GraphStats(
        steps_to_capture=float(np.mean(scores)),
        edge_density=_rate(edges),
        seer_out_rate=_rate(seer_out),
        other_out_rate=_rate(other_out),
        told_rate=_rate(told),
        density_by_quarter=tuple(float(np.mean(quarter_edges[q])) if quarter_edges.get(q) else float("nan") for q in range(4)),
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_model_files_arguments(parser, "a Predator-Prey env id", episodes=256, games=128)
    add_env_packages_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = parse_command_line(build_parser, argv)
    env_kwargs = parse_key_values(args.env_kwargs, "--env-kwargs")
    check_model_files(args.models)
    set_num_threads(args.num_threads)
    rows = []
    for path in args.models:
        env = make_vec_env(args.env, args.games, seed=args.seed, **env_kwargs)
        try:
            model = load_model(path)  # without an env: no belief decoders, which play no part here
            env.seed(args.seed)
            set_random_seed(args.seed)
            stats = graph_stats(model, env, args.episodes)
        except ValueError as error:
            exit_with_error(f"{path}: {error}")
        finally:
            env.close()
        rows.append(
            [
                path,
                f"{stats.steps_to_capture:.2f}",
                f"{stats.edge_density:.3f}",
                f"{stats.seer_out_rate:.3f}",
                f"{stats.other_out_rate:.3f}",
                f"{stats.told_rate:.3f}",
                " / ".join(f"{d:.2f}" for d in stats.density_by_quarter),
            ]
        )
    header = ["model", "steps to capture", "edge density", "seer out-edges", "other out-edges", "told", "density by quarter"]
    print_table(markdown_table(header, rows), args.output)


if __name__ == "__main__":
    run_command(main)
