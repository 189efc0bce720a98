"""Shipping zoo agents: the median seed of every (algo, env) copied into ``bepal-trained-agents/`` in the run-folder
layout ``enjoy`` reads, and the zoo's README with each agent's own fresh evaluation."""

from __future__ import annotations

import os
import shutil

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.analysis.fresh_evaluation import EVAL_SEED, fresh_evaluation, policy_hash
from bepal_zoo.analysis.scoring import Cell, env_digits
from bepal_zoo.analysis.statistics import format_interval, format_steps, format_value
from bepal_zoo.common.run_folder import atomic_open, compact_model
from bepal_zoo.runs import Run, find_runs

SHIPPED_FILES = ("evaluations.npz", "progress.csv", "fresh_evaluations.json")


def median_run(cell: Cell) -> Run:
    """The seed whose sampled-action score is the median (of an even count, the better of the middle two)."""
    higher = bool(get_spec(cell.env).game.score[1])
    order = np.argsort(-cell.scores["stochastic"] if higher else cell.scores["stochastic"], kind="stable")
    return cell.runs[int(order[(len(order) - 1) // 2])]


def ship(cells: list[Cell], zoo: str, min_seeds: int = 3) -> list[str]:
    """Copy the median seed of every (algo, env) with ``min_seeds`` finished seeds into ``zoo`` as
    ``<algo>/<env>_1/`` (the run-folder layout enjoy reads; the model without its optimizer state)."""
    shipped = []
    for cell in cells:
        if cell.label != cell.algo or len(cell.runs) < min_seeds:
            continue
        run = median_run(cell)
        target = os.path.join(zoo, cell.algo, f"{cell.env}_1")
        shutil.rmtree(target, ignore_errors=True)
        os.makedirs(target)
        compact_model(run.model, os.path.join(target, f"{cell.env}.zip"))
        for name in SHIPPED_FILES:
            if os.path.isfile(os.path.join(run.folder, name)):
                shutil.copy2(os.path.join(run.folder, name), target)
        shutil.copytree(os.path.join(run.folder, cell.env), os.path.join(target, cell.env))
        shipped.append(f"{cell.algo}/{cell.env} (seed {run.seed})")
    return shipped


def zoo_table(zoo: str, n_episodes: int, seed: int = EVAL_SEED, cells: list[Cell] | None = None) -> list[str]:
    """A row per agent in ``zoo``: its own fresh evaluation (as the page's) and the page's interval over seeds."""
    by_key = {(c.algo, c.env): c for c in cells or [] if c.label == c.algo}
    lines = [
        "| algo | env | env-steps | seed | metric | this agent (mean ± std) | greedy | IQM over seeds [95 % CI] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run in find_runs([zoo]):
        metric, d = get_spec(run.env).game.score[0], env_digits(run.env)
        sampled = fresh_evaluation(run, run.env, n_episodes, False, seed)[metric]
        greedy = fresh_evaluation(run, run.env, n_episodes, True, seed)[metric]
        cell = by_key.get((run.algo, run.env))
        if cell is not None and policy_hash(run.model) not in {policy_hash(r.model) for r in cell.runs}:
            cell = None  # shipped from an earlier campaign of the cell: the cell's interval is not this agent's
        interval = f"{format_interval(cell.stats['stochastic']['iqm'], d)} ({len(cell.runs)} seeds)" if cell else "-"
        lines.append(
            f"| {run.algo} | {run.env} | {format_steps(run.n_timesteps)} | {run.seed} | {metric} | "
            f"{format_value(sampled.mean(), d)} ± {format_value(sampled.std(), d)} | {format_value(greedy.mean(), d)} "
            f"| {interval} |"
        )
    return lines


def write_zoo_readme(zoo: str, table: list[str], n_episodes: int, seed: int) -> None:
    text = [
        "# bepal-trained-agents",
        "",
        "Zoo agents in the run-folder layout of `bepal_zoo.train` (`<algo>/<env>_1/<env>.zip`, `evaluations.npz`,",
        "`progress.csv`, `<env>/config.yml`, `args.yml`, `command.txt`, and `fresh_evaluations.json`, the episodes",
        "scored below); `python -m bepal_zoo.enjoy --algo ALGO --env ENV` plays one (this folder is its default).",
        "Where a campaign trained several seeds, the agent is the seed with the median score (`_1` numbers the",
        "folder, not the seed: the table names the seed); `benchmark.md` at the repository root has every seed's",
        "score and the comparisons. The models",
        "carry no optimizer state (training one further with `-i` starts the optimizer afresh).",
        "",
        f"Scores: {n_episodes} fresh episodes (games seeded {seed:,}, never trained on), sampled actions unless",
        "greedy; written by `python -m bepal_zoo.benchmark_table ... --ship bepal-trained-agents`.",
        "Random play never catches the prey: 40 steps (80 on pp-large). A row without an interval is a single",
        "agent from outside the campaigns, or one of an earlier campaign whose cell is being retrained (not a",
        "seed of the page's row); its `<env>/command.txt` says how it was trained.",
        "",
        *table,
        "",
    ]
    with atomic_open(os.path.join(zoo, "README.md"), "w") as file:
        file.write("\n".join(text))
