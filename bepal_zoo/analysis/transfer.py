"""Play models trained on one env on other envs of the same game (the paper's Table 3, Predator-Prey transfer).

python -m bepal_zoo.analysis.transfer --algo bepal --train-env pp-obstacles --eval-envs pp pp-moving pp-large -f logs
python -m bepal_zoo.analysis.transfer --algo bepal tarmac --train-env pp -f logs --eval-envs pp pp-large -o t.md

Loads each ``--algo``'s model of its ``--train-env`` run (enjoy's run flags: ``--exp-id``, ``--load-best``,
``--load-checkpoint``) and plays it on ``--n-episodes`` episodes of every eval env, built with that env's own
defaults except the fields that fix what an agent observes, ``vision`` and ``obs_encoding``, which keep the
training run's values (the model's input; ``pp`` has vision 1, the other pp ids 2). ``--eval-kwargs k:v ...``
replaces settings of every eval env (e.g. ``vision:2``). Compact Predator-Prey observations do not depend on
the grid, so a 12x12 model plays 20x20; a model whose input size differs from an env's observation
(``obs_encoding: ic3net`` depends on the grid) is an error naming both sizes. Each cell is seeded with
``--seed`` (games and sampled actions), so a cell does not depend on the others. Prints a Markdown table,
rows "<algo> trained on <train env>", one column per eval env, cells the env's score metric (mean ± std over
the episodes); ``-o table.md`` also writes ``table.csv``.
"""

from __future__ import annotations

import argparse
import csv
import os
from dataclasses import fields
from typing import Any, cast

import numpy as np
from stable_baselines3.common.utils import set_random_seed

from bepal_envs import get_spec, list_envs, make_vec_env
from bepal_zoo.bepal.bepal import BEPAL
from bepal_zoo.common.policies import CommActorCriticPolicy
from bepal_zoo.common.evaluation import SENSOR_FIELDS, check_obs, evaluate_team_policy
from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.cli_args import (
    add_env_packages_argument,
    add_model_arguments,
    add_play_arguments,
    env_id_type,
    parse_command_line,
    positive_int,
)
from bepal_zoo.plots import ALGO_LABELS, markdown_table
from bepal_zoo.cli_args import parse_key_values
from bepal_zoo.presets import ALGOS
from bepal_zoo.cli import command_name
from bepal_zoo.runs import run_model
from bepal_zoo.cli_args import run_command

#: ``{algo: {eval env: {"r": team returns, "l": lengths, <metric>: values}}}``, per episode
Results = dict[str, dict[str, dict[str, np.ndarray]]]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--algo", nargs="+", action="extend", required=True, choices=list(ALGOS), help="one row each")
    parser.add_argument("--train-env", required=True, type=env_id_type, metavar="ENV", help="the env the models trained on")
    envs = ", ".join(list_envs())
    parser.add_argument(
        "--eval-envs", nargs="+", required=True, type=env_id_type, metavar="ENV", help=f"a column each: {envs}"
    )
    parser.add_argument("--eval-kwargs", nargs="+", default=[], metavar="KEY:VALUE", help="settings of every eval env")
    add_model_arguments(parser, run_name="<train env>_<N>")
    parser.add_argument("--n-episodes", type=positive_int, default=64, help="episodes per cell")
    parser.add_argument("--n-envs", type=positive_int, default=64, help="games played at once")
    add_play_arguments(parser)  # the same --seed for every cell
    parser.add_argument("--digits", type=int, default=2, help="decimals in the Markdown table (the CSV has 6)")
    parser.add_argument("-o", "--output", default=None, help="write <stem>.md and <stem>.csv")
    add_env_packages_argument(parser)
    return parser


def sensor_kwargs(train_env: str, run_kwargs: dict[str, Any], eval_env: str) -> dict[str, Any]:
    """The training run's ``SENSOR_FIELDS`` (its env's defaults, then its ``env_kwargs``); none for another game."""
    train_spec, eval_spec = get_spec(train_env), get_spec(eval_env)
    if eval_spec.game is not train_spec.game:
        return {}
    names = {field.name for field in fields(eval_spec.config)}
    trained = {**{field.name: field.default for field in fields(train_spec.config)}, **train_spec.defaults, **run_kwargs}
    return {key: trained[key] for key in SENSOR_FIELDS if key in names and key in trained}


def evaluate_cell(model: BEPAL, eval_env: str, kwargs: dict[str, Any], args: argparse.Namespace) -> dict[str, np.ndarray]:
    """:func:`evaluate_team_policy` of ``model`` on ``args.n_episodes`` episodes of ``eval_env``, seeded with ``args.seed``."""
    env = make_vec_env(eval_env, min(args.n_envs, args.n_episodes), seed=args.seed, **kwargs)
    try:
        set_random_seed(args.seed)
        policy = cast(CommActorCriticPolicy, model.policy)
        return evaluate_team_policy(policy, env, args.n_episodes, args.deterministic)
    finally:
        env.close()


def transfer_scores(args: argparse.Namespace) -> Results:
    """The results of every cell, in the order of ``args.algo`` and ``args.eval_envs``.

    Every model and eval env is checked (observation sizes) before anything is played.
    """
    extra = parse_key_values(args.eval_kwargs, "--eval-kwargs")
    if args.num_threads > 0:
        set_num_threads(args.num_threads)
    cells: dict[str, tuple[BEPAL, dict[str, dict[str, Any]]]] = {}
    for algo in dict.fromkeys(args.algo):
        picked = run_model(args.folder, algo, args.train_env, args.exp_id, args.load_best, args.load_checkpoint)
        model = picked.load(args.device)
        envs = {env: {**sensor_kwargs(args.train_env, picked.env_kwargs, env), **extra} for env in args.eval_envs}
        for eval_env, kwargs in envs.items():
            probe = make_vec_env(eval_env, 1, **kwargs)
            probe.close()
            check_obs(model, probe, f"{algo} trained on {args.train_env}", eval_env, "; --eval-kwargs sets eval env fields")
        cells[algo] = model, envs
    return {
        algo: {env: evaluate_cell(model, env, kw, args) for env, kw in envs.items()} for algo, (model, envs) in cells.items()
    }


def table(scores: Results, train_env: str, digits: int = 2) -> tuple[list[str], list[list[str]]]:
    """Header and rows of Table 3: "<algo> trained on <env>", then "mean ± std" per eval env."""
    envs = list(next(iter(scores.values())))
    header = ["trained on " + train_env] + [f"{env}: {get_spec(env).game.score[0]}" for env in envs]
    rows = []
    for algo, cells in scores.items():
        name = f"{ALGO_LABELS.get(algo, algo)} ({algo}) trained on {train_env}"
        values = [cells[env][get_spec(env).game.score[0]] for env in envs]
        rows.append([name] + [f"{v.mean():.{digits}f} ± {v.std():.{digits}f}" for v in values])
    return header, rows


def write_csv(scores: Results, train_env: str, path: str) -> None:
    """One row per (algo, eval env): the metric's mean, std and episode count."""
    with open(path, "w", encoding="utf-8", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["algo", "train_env", "eval_env", "metric", "mean", "std", "episodes"])
        for algo, cells in scores.items():
            for env, results in cells.items():
                metric = get_spec(env).game.score[0]
                values = results[metric]
                writer.writerow([algo, train_env, env, metric, f"{values.mean():.6f}", f"{values.std():.6f}", len(values)])


def transfer(argv: list[str] | None = None) -> Results:
    """Run ``python -m bepal_zoo.analysis.transfer`` with ``argv``: per-episode ``r``, ``l`` and metrics."""
    args = parse_command_line(build_parser, argv)
    scores = transfer_scores(args)
    mode = "greedy" if args.deterministic else "sampled"
    caption = (
        f"Score metric (mean ± std over {args.n_episodes} episodes, {mode} actions, seed {args.seed}) of models "
        f"trained on {args.train_env}, played on each env with its defaults and the run's {' and '.join(SENSOR_FIELDS)}."
    )
    text = markdown_table(*table(scores, args.train_env, args.digits), caption)
    print(text, end="")
    if args.output:
        stem = os.path.splitext(args.output)[0]
        os.makedirs(os.path.dirname(os.path.abspath(stem)), exist_ok=True)
        with open(f"{stem}.md", "w", encoding="utf-8") as file:
            file.write(text)
        write_csv(scores, args.train_env, f"{stem}.csv")
        print(f"Saved {stem}.md and {stem}.csv")
    return scores


if __name__ == "__main__":
    run_command(transfer)
