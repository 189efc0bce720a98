"""Fresh evaluations of a finished run's final model: played on games no run trained or evaluated on, cached in
``<run>/fresh_evaluations.json`` (keyed by the hash of the policy's weights and the protocol), and trusted only
where the model replays each game's first episode as stored."""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import make_vec_env
from bepal_zoo.analysis.transfer import sensor_kwargs
from bepal_zoo.common.evaluation import check_obs, evaluate_team_policy
from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.run_folder import atomic_open
from bepal_zoo.runs import Run, load_model, run_env_kwargs

EVAL_SEED = 1_000_000


MODES = {"stochastic": False, "greedy": True}


def policy_hash(path: str) -> str:
    """Hash of a model's policy weights: a compact copy (no optimizer state, as shipped) plays the same, so
    the shipped agent reuses the evaluation its run folder stored."""
    with zipfile.ZipFile(path) as archive:
        return hashlib.sha256(archive.read("policy.pth")).hexdigest()[:16]


def fresh_evaluation(
    run: Run,
    eval_env: str,
    n_episodes: int,
    deterministic: bool,
    seed: int = EVAL_SEED,
    n_envs: int = 64,
    progress: Callable[[str], None] | None = None,
) -> dict[str, np.ndarray]:
    """Per-episode results of ``run``'s final model on ``eval_env`` (cached in ``fresh_evaluations.json``);
    ``progress`` is told which evaluation it is and whether it is played or read from the cache."""
    cache_path = os.path.join(run.folder, "fresh_evaluations.json")
    cache: dict[str, Any] = {}
    if os.path.isfile(cache_path):
        with open(cache_path) as file:
            try:
                cache = json.load(file)
            except json.JSONDecodeError as error:
                raise ValueError(
                    f"{cache_path} is not valid JSON ({error}): delete it to play the evaluations again"
                ) from None
        if not isinstance(cache, dict) or not all(isinstance(v, dict) for v in cache.values()):
            raise ValueError(f"{cache_path} is not an evaluation cache (a JSON mapping): delete it to play them again")
    setting = f"{eval_env}|{'greedy' if deterministic else 'stochastic'}|{n_episodes}|{seed}|{n_envs}|"
    key = setting + policy_hash(run.model)
    if progress is not None:
        mode = "greedy" if deterministic else "stochastic"
        where = "" if eval_env == run.env else f" on {eval_env}"
        progress(f"{mode} evaluation of {run.folder}{where} ({n_episodes} episodes{', cached' if key in cache else ''})")

    def play(episodes: int) -> dict[str, np.ndarray]:
        model = load_model(run.model)
        kwargs = sensor_kwargs(run.env, run_env_kwargs(run.folder, run.env), eval_env)
        env = make_vec_env(eval_env, min(n_envs, n_episodes), seed=seed, **kwargs)
        try:
            check_obs(model, env, f"{run.label} trained on {run.env}", eval_env)
            set_random_seed(seed)
            results = evaluate_team_policy(cast(CommActorCriticPolicy, model.policy), env, episodes, deterministic)
        finally:
            env.close()
        return {name: np.round(values, 5) for name, values in results.items()}

    if key not in cache:
        cache = {k: v for k, v in cache.items() if not k.startswith(setting)}  # the same setting of an older model
        cache[key] = {name: values.tolist() for name, values in play(n_episodes).items()}
        with atomic_open(cache_path, "w") as out:
            json.dump(cache, out)
    else:  # a stored evaluation is only trusted where the model replays it: each game's first episode
        first = play(min(n_envs, n_episodes))
        if not _in_order(first, cache[key]):
            raise ValueError(
                f"{cache_path}: its {eval_env} evaluation ({'greedy' if deterministic else 'sampled'}) is not what "
                f"{run.model} plays (each game's first episode differs): delete it to play the evaluations again"
            )
    return {name: np.asarray(values) for name, values in cache[key].items()}


def _in_order(episodes: dict[str, np.ndarray], stored: dict[str, list[float]]) -> bool:
    """Whether ``episodes`` are among the ``stored`` ones, in their order (an evaluation records episodes as
    they finish, so each game's first comes in the same order among the others, however many are played)."""
    if set(episodes) != set(stored):
        return False
    rows = list(zip(*(stored[name] for name in sorted(stored)), strict=True))
    wanted = list(zip(*(episodes[name].tolist() for name in sorted(episodes)), strict=True))
    position = 0
    for row in rows:
        if position < len(wanted) and np.allclose(row, wanted[position], atol=1e-5):
            position += 1
    return position == len(wanted)
