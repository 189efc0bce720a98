"""A 2x2 of run labels from a benchmark page's ``scores.csv``: two methods (a baseline and a treatment, e.g.
``tarmac`` and ``bepal``) under two settings (e.g. the authors' attention masking and the project's), with
each cell's mean over seeds, both methods' setting effects, both settings' treatment effects and their
interaction, all with 95 % bootstrap intervals over seeds (rliable; the cells are separate runs, so the
seeds of each are resampled independently), and each effect's exact permutation-test p.

python -m bepal_zoo.analysis.two_by_two docs/results/paper-protocol/scores.csv \\
    --cells tarmac-paper bepal-paper tarmac-paper-masked bepal-paper-masked \\
    --rows TarMAC BEPAL-Broadcast --columns "authors' masking" "project's masking"

``--cells``: the baseline and the treatment under the first setting, then under the second. An effect
"X vs Y" is X's mean minus Y's, signed so that positive favours X (fewer steps to capture on Predator-Prey);
P is the probability that a seed of X scores better than a seed of Y, p the permutation test's (two-sided).
The interaction is how much more the treatment gains under the second setting than under the first; on a
bounded score (40 steps to capture means never) a baseline near the bound has less room to change, so an
interaction there may come from the scale as much as from the methods. Intervals over 3 seeds cover less
than their nominal 95 % (see bepal_zoo.analysis.statistics).
"""

from __future__ import annotations

import argparse
import csv
import os
from typing import Any

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.analysis.statistics import (
    bootstrap,
    check_scores,
    compare,
    format_budgets,
    format_interval,
    interval_estimates,
    interval_of,
    metric_digits,
)
from bepal_zoo.common.run_folder import atomic_open
from bepal_zoo.cli import command_name
from bepal_zoo.cli_args import command_status, run_command


def read_scores(path: str, mode: str = "stochastic") -> dict[tuple[str, str], np.ndarray]:
    """``{(label, env): scores}`` (a value per seed) from a ``scores.csv`` written by ``bepal_zoo.benchmark_table``
    or ``bepal_zoo.analysis.at_budget``; a run without a value in ``mode`` is left out."""
    scores: dict[tuple[str, str], list[float]] = {}
    with open(path, newline="") as file:
        reader = csv.DictReader(file)
        missing = [column for column in ("label", "env", mode) if column not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path} has no column {', '.join(missing)}; it has: {', '.join(reader.fieldnames or [])}")
        other = "greedy" if mode == "stochastic" else "stochastic"
        for number, row in enumerate(reader, 2):
            if row[mode] == "" and row.get(other):  # played in the other mode only (at_budget's greedy runs)
                continue
            try:
                scores.setdefault((row["label"], row["env"]), []).append(float(row[mode]))
            except ValueError:
                where = f"{path} line {number} ({row['label']} on {row['env']})"
                raise ValueError(f"{where}: {mode} {row[mode]!r} is not a number") from None
    return {key: check_scores(f"{key[0]} on {key[1]}", values) for key, values in scores.items()}


def read_budgets(path: str) -> dict[tuple[str, str], list[tuple[int, str]]]:
    """``{(label, env): [(env-steps, scoring)]}`` of each run's score where the file has an ``env_steps`` column
    (``scoring``: at_budget's "training evaluation at" or "mean of the training evaluations up to"; "at", the
    final score of a run of that many env-steps, otherwise)."""
    budgets: dict[tuple[str, str], list[tuple[int, str]]] = {}
    with open(path, newline="") as file:
        for row in csv.DictReader(file):
            if row.get("env_steps"):
                scoring = row.get("scoring") or "at"
                budgets.setdefault((row["label"], row["env"]), []).append((int(float(row["env_steps"])), scoring))
    return budgets


def budget_phrase(budgets: list[tuple[int, str]]) -> str:
    """`` at 5M env-steps``, `` (mean of the training evaluations up to 1M/2M env-steps)``, or nothing."""
    if not budgets:
        return ""
    steps = format_budgets([n for n, _ in budgets])
    scorings = list(dict.fromkeys(scoring for _, scoring in budgets))
    if scorings == ["at"]:
        return f" at {steps} env-steps"
    return f" ({' / '.join(scorings)} {steps} env-steps)"


def interaction_interval(
    cells: list[np.ndarray], higher_is_better: bool, reps: int, seed: int = 0
) -> tuple[float, float, float]:
    """``(D vs C) - (B vs A)`` for the cells ``[A, B, C, D]``, signed as the effects, with its 95 % interval."""
    sign = 1.0 if higher_is_better else -1.0

    def interaction(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
        return np.array([sign * ((d.mean() - c.mean()) - (b.mean() - a.mean()))])

    groups = {"abcd": tuple(check_scores(name, cell)[:, None] for name, cell in zip("ABCD", cells, strict=True))}
    points, intervals = bootstrap(groups, interaction, reps, seed)
    return interval_of(points, intervals, "abcd", *groups["abcd"])


def two_by_two(
    scores: dict[tuple[str, str], np.ndarray],
    env: str,
    labels: list[str],
    rows: list[str],
    columns: list[str],
    reps: int,
    min_seeds: int = 3,
    budgets: dict[tuple[str, str], list[tuple[int, str]]] | None = None,
) -> list[str]:
    """The Markdown table of one env; ``labels`` = [A, B, C, D] (see the module docstring); ``budgets``
    (:func:`read_budgets`) name in the header the budget at which the scores were taken, and how."""
    missing = [label for label in labels if (label, env) not in scores]
    if missing:
        raise ValueError(f"No scores for {', '.join(map(repr, missing))} on {env!r} (in the file: {_known(scores)})")
    metric, higher = get_spec(env).game.score
    digits = metric_digits(metric)
    a, b, c, d = (scores[label, env] for label in labels)

    def few(*cells: np.ndarray) -> bool:
        return min(len(cell) for cell in cells) < min_seeds

    def mean(label: str) -> str:
        values = scores[label, env]
        seeds = f"{len(values)} seed{'s' if len(values) > 1 else ''}"
        return f"{format_interval(interval_estimates({'x': values}, reps)['x']['mean'], digits)} ({seeds})"

    def effect(first: np.ndarray, second: np.ndarray) -> str:  # given when its own two cells have the seeds
        if few(first, second):
            return f"too few seeds (< {min_seeds})"
        result = compare(first, second, bool(higher), reps)
        advantage, improvement = format_interval(result["advantage"], digits), format_interval(result["poi"], 2)
        return f"{advantage}, P = {improvement}, p = {result['p']:.2f}"

    A, B, C, D = labels
    interaction = (
        "too few seeds" if few(a, b, c, d) else format_interval(interaction_interval([a, b, c, d], bool(higher), reps), digits)
    )
    at = budget_phrase([b for label in labels for b in (budgets or {}).get((label, env), [])])
    header = f"| {env}: {metric}{at}, mean [95 % CI] | {columns[0]} | {columns[1]} | {columns[1]} vs {columns[0]} |"
    return [
        header,
        "|---|---|---|---|",
        f"| {rows[0]} | `{A}`: {mean(A)} | `{C}`: {mean(C)} | {effect(c, a)} |",
        f"| {rows[1]} | `{B}`: {mean(B)} | `{D}`: {mean(D)} | {effect(d, b)} |",
        f"| {rows[1]} vs {rows[0]} | {effect(b, a)} | {effect(d, c)} | interaction: {interaction} |",
    ]


def _known(scores: dict[tuple[str, str], Any]) -> str:
    return ", ".join(f"{label} on {env}" for label, env in sorted(scores)) or "nothing"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("scores", help="a scores.csv written by bepal_zoo.benchmark_table or bepal_zoo.analysis.at_budget")
    parser.add_argument("--cells", nargs=4, required=True, metavar="LABEL", help="A B C D (see above)")
    parser.add_argument("--rows", nargs=2, default=None, metavar="NAME", help="the two methods' names (default: A, B)")
    parser.add_argument("--columns", nargs=2, default=None, metavar="NAME", help="the two settings' names")
    parser.add_argument("--envs", nargs="+", default=None, help="env ids (default: every env with all four cells)")
    parser.add_argument(
        "--mode", choices=("stochastic", "greedy"), default="stochastic", help="which scores (sampled or greedy actions)"
    )
    parser.add_argument("--reps", type=int, default=20_000, help="bootstrap replications")
    parser.add_argument("--min-seeds", type=int, default=3, help="seeds each cell needs for its effects to be given")
    parser.add_argument("--title", default=None, help="a line above the tables, e.g. where the scores come from")
    parser.add_argument("-o", "--output", default=None, help="write the tables here (Markdown) instead of stdout")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return command_status(lambda: _write_tables(args))


def _write_tables(args: argparse.Namespace) -> int:
    if len(set(args.cells)) < 4:
        raise ValueError(f"--cells needs four different labels, got {' '.join(args.cells)}")
    if args.reps < 1 or args.min_seeds < 1:
        raise ValueError(f"--reps and --min-seeds must be >= 1, got {args.reps} and {args.min_seeds}")
    if not os.path.isfile(args.scores):
        raise FileNotFoundError(f"No scores file {args.scores!r} (benchmark_table writes scores.csv in --out-dir)")
    scores, budgets = read_scores(args.scores, args.mode), read_budgets(args.scores)
    rows = args.rows or args.cells[:2]
    columns = args.columns or ["first setting", "second setting"]
    envs = args.envs or [env for env in dict.fromkeys(env for _, env in scores) if all((c, env) in scores for c in args.cells)]
    if not envs:
        raise ValueError(f"No env has {args.mode} scores for all of {', '.join(args.cells)} (in the file: {_known(scores)})")
    lines: list[str] = [args.title, ""] if args.title else []
    for env in envs:
        lines += [*two_by_two(scores, env, args.cells, rows, columns, args.reps, args.min_seeds, budgets), ""]
    text = "\n".join(lines)
    if args.output:
        with atomic_open(args.output, "w") as file:
            file.write(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    run_command(main)
