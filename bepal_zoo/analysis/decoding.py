"""Decode a trained model's beliefs on played episodes (bepal_zoo.analysis.beliefs, bepal_zoo.analysis.belief_correlation).

Per step the policy acts as in evaluation (``act``) and the vector belief decoder reads the same belief
features the training loss decodes: ``h`` (``[h ; m]`` for MAGIC, with the step's stored Gumbel noise).
Targets are built after each episode from the recorded ``get_extras()`` with
:func:`bepal_zoo.common.belief.vector_targets`, as training builds them from a rollout, so the k-step motion
of the last steps is cut at the episode's end.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import make_vec_env
from bepal_envs.vec_env import TeamVecEnv
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.evaluation import play_team_policy
from bepal_zoo.common.type_aliases import StepOutput
from bepal_zoo.common.belief import vector_targets
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.runs import run_model

NO_DECODER = "no vector belief decoder: trained with aux_coef=0 or vector_coef=0, as tarmac, magic, ic3net and commnet are"


@dataclass
class DecodedEpisode:
    """One played episode of one game; arrays run over its T steps (the states the observations showed).

    ``targets`` ``(T, E, F)`` are the true vector targets (shared by all viewers), ``predictions``
    ``(T, N, E, F)`` every agent's decoded belief, ``sees`` ``(T, N, E)`` whether entity e lies in agent n's
    vision window (Predator-Prey only, else None), ``gates`` ``(T, N)`` whether an agent talked (its message
    reaches its teammates on the next step), ``starts`` ``(T, N)`` where its recurrent state was reset.
    """

    observations: np.ndarray
    actions: np.ndarray
    gates: np.ndarray
    alive: np.ndarray
    starts: np.ndarray
    positions: np.ndarray
    targets: np.ndarray
    predictions: np.ndarray
    sees: np.ndarray | None
    metrics: dict[str, float]
    frames: list[np.ndarray] = field(default_factory=list)

    def errors(self) -> np.ndarray:
        """``(T, N)`` squared error of each agent's decoded vector, averaged over its elements (NaN where dead)."""
        error = ((self.predictions - self.targets[:, None]) ** 2).reshape(*self.alive.shape, -1).mean(-1)
        return np.where(self.alive, error, np.nan)

    def belief_error(self) -> float:
        """Mean of :meth:`errors` over the living agent-steps (the training loss's reduction)."""
        return float(np.nanmean(self.errors()))


def _finish(steps: list[dict[str, Any]], metrics: dict[str, float], kind: str, horizon: int) -> DecodedEpisode:
    data = {key: np.stack([step[key] for step in steps]) for key in steps[0] if key != "frame"}
    starts = np.zeros((len(steps), 1), dtype=bool)
    starts[0] = True
    features, sees = data.pop("entity_features", None), data.pop("sees", None)
    targets = vector_targets(
        kind,
        data["positions"][:, None],
        starts,
        data["actions"][:, None],
        data["alive"][:, None],
        horizon,
        None if features is None else features[:, None],
    )[:, 0]
    frames = [step["frame"] for step in steps if "frame" in step]
    return DecodedEpisode(**data, targets=targets, sees=sees, metrics=metrics, frames=frames)


@th.no_grad()
def play_and_decode(
    model: BEPAL, env: TeamVecEnv, n_episodes: int, deterministic: bool = False, frames: bool = False
) -> list[DecodedEpisode]:
    """Play ``model`` on all games of ``env`` from a reset until ``n_episodes`` episodes have finished.

    :param frames: also keep ``env.game.render_rgb`` of every recorded state
    :return: the finished episodes in the order they finished (game 0's first is first when ``env`` has one game)
    """
    policy = model.policy
    if policy.vector_decoder is None:
        raise ValueError(f"The model has {NO_DECODER}, or was loaded without an env (BEPAL.load(path, env=...) rebuilds them)")
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    decoder, device, B = policy.vector_decoder, policy.device, env.num_envs
    kind, horizon = env.get_attr("vector_target")[0], model.motion_horizon
    running: list[list[dict[str, Any]]] = [[] for _ in range(B)]
    episodes: list[DecodedEpisode] = []

    def record(obs: np.ndarray, out: StepOutput, extras: dict[str, Any], starts: np.ndarray) -> None:
        alive = th.as_tensor(extras["alive"], device=device)
        step = {
            "observations": obs,
            "actions": out.actions.cpu().numpy(),
            "gates": out.gates.cpu().numpy(),
            "alive": extras["alive"],
            "starts": starts,
            "positions": extras["positions"],
            "entity_features": extras.get("entity_features"),
            "predictions": decoder(policy.head_features(out.state.hidden, alive, out.noise)).cpu().numpy(),
            "sees": env.game.entity_visibility(),
        }
        for i in range(B):
            running[i].append({key: value[i] for key, value in step.items() if value is not None})
            if frames:
                running[i][-1]["frame"] = env.game.render_rgb(i)

    for dones, infos in play_team_policy(policy, env, env.reset(), deterministic, before_step=record):
        for game in np.flatnonzero(dones):
            if len(episodes) < n_episodes:
                episodes.append(_finish(running[game], infos[game]["episode"], kind, horizon))
            running[game] = []
        if len(episodes) >= n_episodes:
            break
    return episodes


def load_run(args: argparse.Namespace, n_envs: int) -> tuple[BEPAL, TeamVecEnv]:
    """The run's model with its belief decoders, and ``n_envs`` games made with the run's ``env_kwargs``.

    The model is loaded with the env, so the decoders are rebuilt and their saved weights loaded; the games
    and torch are then seeded with ``args.seed`` (loading re-seeds them with the run's own seed).
    """
    picked = run_model(args.folder, args.algo, args.env, args.exp_id, args.load_best, args.load_checkpoint)
    path = picked.path
    if args.num_threads > 0:
        set_num_threads(args.num_threads)
    env = make_vec_env(args.env, n_envs, seed=args.seed, **picked.env_kwargs)
    try:
        model = picked.load(args.device, env)  # TeamVecEnv: a virtual VecEnv
    except Exception:
        env.close()
        raise
    if model.policy.vector_decoder is None:
        env.close()
        raise ValueError(f"{path} has {NO_DECODER}; decode a bepal or bepal_graph run")
    env.seed(args.seed)
    set_random_seed(args.seed)
    return model, env
