"""Optuna search spaces per algorithm preset (rl-baselines3-zoo's ``hyperparams_opt.py``).

A sampler suggests raw values (what Optuna stores and models); :func:`convert_params` maps them to the
keyword arguments of ``BEPAL(...)``, so a trial's settings can be pasted into ``hyperparams/<algo>.yml``.
The MAGIC-family presets also tune the graph-attention sizes. The belief weights are the paper's lambda
(``aux_coef``), mu (``vector_coef``) and nu (``grid_coef``, only where the env has a grid target), all on
log scales.
"""

from __future__ import annotations

from typing import Any

import optuna

from bepal_envs import get_spec
from bepal_envs.core import choice_error
from bepal_zoo.presets import ALGOS


def sample_rl_params(trial: optuna.Trial) -> dict[str, Any]:
    """The on-policy settings every preset tunes."""
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
        "ent_coef": trial.suggest_float("ent_coef", 1e-4, 0.05, log=True),
        "vf_coef": trial.suggest_float("vf_coef", 1e-3, 1.0, log=True),
        "n_steps_pow": trial.suggest_int("n_steps_pow", 4, 7),  # 16 .. 128 steps per rollout
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98, 1.0]),
        "n_epochs": trial.suggest_categorical("n_epochs", [1, 2, 4, 8]),
        "hidden_size": trial.suggest_categorical("hidden_size", [32, 64, 128]),
        "bptt_len": trial.suggest_categorical("bptt_len", [5, 10, 20]),
    }


def sample_graph_params(trial: optuna.Trial) -> dict[str, Any]:
    """MAGIC's graph-attention sizes (the MAGIC-family presets: magic, bepal_graph)."""
    return {
        "gat_hidden": trial.suggest_categorical("gat_hidden", [16, 32, 64]),
        "gat_heads": trial.suggest_categorical("gat_heads", [1, 2, 4, 8]),
    }


def sample_belief_params(trial: optuna.Trial, env_id: str) -> dict[str, Any]:
    """lambda, mu and (where the env has a belief grid) nu."""
    params = {
        "aux_coef": trial.suggest_float("aux_coef", 0.05, 10.0, log=True),
        "vector_coef": trial.suggest_float("vector_coef", 0.05, 10.0, log=True),
    }
    if has_grid_target(env_id):
        params["grid_coef"] = trial.suggest_float("grid_coef", 1e-3, 1.0, log=True)
    return params


def has_grid_target(env_id: str) -> bool:
    return get_spec(env_id).game.has_belief_grid


# What a study searches: every setting, or the belief weights alone (the rest as in the YAML, so a tuned
# BEPAL preset still differs from its baseline only in the belief loss).
SEARCH_SPACES = ("all", "belief")


def check_search_space(algo: str, space: str) -> None:
    """Raise unless ``space`` is a search space ``algo`` can be tuned over (checked before any trial runs)."""
    if space not in SEARCH_SPACES:
        raise choice_error("search space", space, SEARCH_SPACES)
    if space == "belief" and not ALGOS[algo]["aux"]:
        raise ValueError(f"--search-space belief: {algo} has no belief loss; use a belief preset (bepal, bepal_graph)")


def sample_params(trial: optuna.Trial, algo: str, env_id: str, space: str = "all") -> dict[str, Any]:
    """Raw values for ``algo`` (a preset of :data:`bepal_zoo.presets.ALGOS`) on ``env_id`` over ``space``."""
    if algo not in ALGOS:
        raise choice_error("algo", algo, ALGOS)
    check_search_space(algo, space)
    params = sample_rl_params(trial) if space == "all" else {}
    if space == "all" and ALGOS[algo]["policy"] == "MAGICPolicy":
        params.update(sample_graph_params(trial))
    if ALGOS[algo]["aux"]:
        params.update(sample_belief_params(trial, env_id))
    return params


def convert_params(raw: dict[str, Any], base_policy_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """Raw sampled values -> ``BEPAL(...)`` keyword arguments (hyperparameter YAML keys)."""
    kwargs = dict(raw)
    if "n_steps_pow" in kwargs:
        kwargs["n_steps"] = 2 ** kwargs.pop("n_steps_pow")
    policy = {key: kwargs.pop(key) for key in ("hidden_size",) if key in kwargs}
    graph = {key: kwargs.pop(key) for key in ("gat_hidden", "gat_heads") if key in kwargs}
    if policy or graph:
        policy_kwargs = {**(base_policy_kwargs or {}), **policy}
        if graph:
            policy_kwargs["comm_kwargs"] = {**policy_kwargs.get("comm_kwargs", {}), **graph}
        kwargs["policy_kwargs"] = policy_kwargs
    return kwargs
