"""The benchmark page's tables, as Markdown lines and CSV rows: the runs, the comparisons, Table 1's and Table 3's
layouts."""

from __future__ import annotations

import csv
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.analysis.fresh_evaluation import EVAL_SEED, fresh_evaluation
from bepal_zoo.analysis.paper_values import PAIRS, PAPER_TABLE1, PAPER_TABLE3, TABLE1_ENVS
from bepal_zoo.analysis.scoring import Cell, env_digits, rank_in, verdict
from bepal_zoo.analysis.statistics import format_budgets, format_interval, format_value, interval_estimates
from bepal_zoo.common.run_folder import atomic_open
from bepal_zoo.plots import ALGO_LABELS, layouts, markdown_table
from bepal_zoo.plots.layouts import MISSING
from bepal_zoo.runs import Run


def runs_table(cells: list[Cell]) -> list[str]:
    lines = [
        "| algo | protocol | env | env-steps | seeds | metric | IQM [95 % CI] | mean [95 % CI] | greedy IQM [95 % CI] "
        "| paper |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        d, metric = env_digits(c.env), get_spec(c.env).game.score[0]
        paper = c.paper
        lines.append(
            f"| {c.label} | {c.protocol} | {c.env} | {format_budgets([r.n_timesteps for r in c.runs])} | {len(c.runs)} "
            f"| {metric} | "
            f"{format_interval(c.stats['stochastic']['iqm'], d)} | {format_interval(c.stats['stochastic']['mean'], d)} | "
            f"{format_interval(c.stats['greedy']['iqm'], d)} | {format_value(paper, d)} |"
        )
    return lines


def improvement_table(rows: list[dict[str, Any]], min_seeds: int = 3, alpha: float = 0.1) -> list[str]:
    lines = [
        "| pair | env | seeds | advantage [95 % CI] | advantage (paper) | P(first better) [95 % CI] | p | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        d = env_digits(row["env"])
        lines.append(
            f"| {row['first']} vs {row['second']} | {row['env']} | {row['seeds'][0]} + {row['seeds'][1]} "
            f"| {format_interval(row['advantage'], d)} | {format_value(row['paper_advantage'], d)} "
            f"| {format_interval(row['poi'], 2)} | {row['p']:.2f} | {verdict(row, min_seeds, alpha)} |"
        )
    return lines


def table1(cells: list[Cell], rows: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """The paper's Table 1 layout (:func:`bepal_zoo.plots.layouts.table1`), ours (IQM [CI]) beside the paper's
    value; and the same as CSV rows. Neither where no cell is on an env of Table 1 (it would have no column)."""
    by_key = {(c.label, c.env): c for c in cells}
    envs = [e for e in TABLE1_ENVS if any(c.env == e for c in cells)]
    if not envs:
        return [], []
    poi = {(r["first"], r["env"]): r for r in rows if (r["first"], r["second"]) in PAIRS}

    def method_cell(algo: str, env: str) -> str:
        d, paper, cell = env_digits(env), PAPER_TABLE1[algo].get(env), by_key.get((algo, env))
        ours = MISSING if cell is None else format_interval(cell.stats["stochastic"]["iqm"], d)
        return f"{ours} ({format_value(paper, d)})"

    def improvement_cell(bepal: str, _baseline: str, env: str) -> str:
        row = poi.get((bepal, env))
        if row is None:
            return MISSING
        d = env_digits(env)
        ours, theirs = format_value(row["advantage"][0], d), format_value(row["paper_advantage"], d)
        seeds = " + ".join(map(str, row["seeds"]))  # P and p from a few seeds are rough: say how few
        return f"{ours} ({theirs}), P = {row['poi'][0]:.2f}, p = {row['p']:.2f} ({seeds} seeds)"

    header, table = layouts.table1(PAIRS, {env: env for env in envs}, method_cell, improvement_cell, "*Improvement*")
    records: list[list[Any]] = []
    for algo in (algo for pair in PAIRS for algo in pair):
        for env in envs:
            paper, cell = PAPER_TABLE1[algo].get(env), by_key.get((algo, env))
            if cell is None:
                records.append([ALGO_LABELS[algo], env, "", "", "", "", 0, paper])
                continue
            iqm, mean = cell.stats["stochastic"]["iqm"], cell.stats["stochastic"]["mean"]
            records.append([ALGO_LABELS[algo], env, mean[0], iqm[0], iqm[1], iqm[2], len(cell.runs), paper])
    return markdown_table(header, table, align_numbers=False).splitlines(), records


def transfer_table(
    runs: list[Run],
    source: str,
    targets: list[str],
    n_episodes: int,
    reps: int,
    progress: Callable[[str], None] = print,
    seed: int = EVAL_SEED,
) -> tuple[list[str], list[list[Any]]]:
    """Table 3: the ``source`` env's models of every label played on each of ``targets``."""
    labels = sorted({r.label for r in runs if r.env == source}, key=lambda name: (rank_in(ALGO_LABELS, name), name))
    table = [["paper (BEPAL-Broadcast, Transfer)", *(format_value(PAPER_TABLE3.get(target), 2) for target in targets)]]
    records: list[list[Any]] = []
    for label in labels:
        members = [r for r in runs if r.env == source and r.label == label]
        line = []
        for target in targets:
            metric = get_spec(target).game.score[0]
            values = []
            for run in members:
                values.append(float(fresh_evaluation(run, target, n_episodes, False, seed, progress=progress)[metric].mean()))
            stat = interval_estimates({"s": np.asarray(values)}, reps)["s"]["iqm"]
            line.append(format_interval(stat, 2))
            records.append([label, source, target, stat[0], stat[1], stat[2], len(values), PAPER_TABLE3.get(target)])
        table.append([f"{label} ({len(members)} seeds)", *line])
    return markdown_table([f"trained on {source}, played on", *targets], table, align_numbers=False).splitlines(), records


def write_csv(path: str, header: list[str], rows: list[list[Any]]) -> None:
    with atomic_open(path, "w") as file:
        writer = csv.writer(file, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)


def write_table(out_dir: str, stem: str, markdown: list[str], header: list[str], rows: list[list[Any]]) -> None:
    """``<stem>.md`` and ``<stem>.csv`` in ``out_dir``."""
    with atomic_open(os.path.join(out_dir, f"{stem}.md"), "w") as file:
        file.write("\n".join(markdown) + "\n")
    write_csv(os.path.join(out_dir, f"{stem}.csv"), header, rows)
