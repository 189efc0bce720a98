"""A 2x2 of run labels from a benchmark page's ``scores.csv``: two methods (a baseline and a treatment, e.g.
``tarmac`` and ``bepal``) under two settings (e.g. the authors' attention masking and the project's), with
each cell's IQM, both methods' setting effects, both settings' treatment effects and their interaction, all
with 95 % bootstrap intervals over seeds (rliable; seeds of each cell resampled independently).

python -m bepal_zoo.analysis.two_by_two docs/results/paper-protocol/scores.csv \\
    --cells tarmac-paper bepal-paper tarmac-paper-masked bepal-paper-masked \\
    --rows TarMAC BEPAL-Broadcast --columns "authors' masking" "project's masking"

``--cells``: the baseline and the treatment under the first setting, then under the second. An effect
"X vs Y" is X's mean minus Y's, signed so that positive favours X (fewer steps to capture on Predator-Prey);
P is the probability that a seed of X scores better than a seed of Y. The interaction is how much more the
treatment gains under the second setting than under the first.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from typing import Any

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.analysis.statistics import advantage_interval, bootstrap, interval_estimates, probability_of_improvement
from bepal_zoo.common.run_folder import atomic_open


def read_scores(path: str, mode: str = "stochastic") -> dict[tuple[str, str], np.ndarray]:
    """``{(label, env): scores}`` (a value per seed) from a ``scores.csv`` written by ``bepal_zoo.benchmark_table``."""
    scores: dict[tuple[str, str], list[float]] = {}
    with open(path, newline="") as file:
        for row in csv.DictReader(file):
            scores.setdefault((row["label"], row["env"]), []).append(float(row[mode]))
    return {key: np.asarray(values) for key, values in scores.items()}


def interaction_interval(
    cells: list[np.ndarray], higher_is_better: bool, reps: int, seed: int = 0
) -> tuple[float, float, float]:
    """``(D vs C) - (B vs A)`` for the cells ``[A, B, C, D]``, signed as the effects, with its 95 % interval."""
    sign = 1.0 if higher_is_better else -1.0

    def interaction(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
        return np.array([sign * ((d.mean() - c.mean()) - (b.mean() - a.mean()))])

    groups = {"abcd": tuple(np.asarray(cell, float)[:, None] for cell in cells)}
    points, intervals = bootstrap(groups, interaction, reps, seed)
    return float(points["abcd"][0]), float(intervals["abcd"][0, 0]), float(intervals["abcd"][1, 0])


def _ci(stat: tuple[float, float, float], digits: int) -> str:
    return f"{stat[0]:.{digits}f} [{stat[1]:.{digits}f}, {stat[2]:.{digits}f}]"


def two_by_two(
    scores: dict[tuple[str, str], np.ndarray],
    env: str,
    labels: list[str],
    rows: list[str],
    columns: list[str],
    reps: int,
) -> list[str]:
    """The Markdown table of one env; ``labels`` = [A, B, C, D] (see the module docstring)."""
    missing = [label for label in labels if (label, env) not in scores]
    if missing:
        raise ValueError(f"No scores for {', '.join(map(repr, missing))} on {env!r} (in the file: {_known(scores)})")
    metric, higher = get_spec(env).game.score
    digits = 2 if metric == "steps_to_capture" else 3
    a, b, c, d = (scores[label, env] for label in labels)

    def iqm(label: str) -> str:
        values = scores[label, env]
        return f"{_ci(interval_estimates({'x': values}, reps)['x']['iqm'], digits)} ({len(values)} seeds)"

    def effect(first: np.ndarray, second: np.ndarray) -> str:
        advantage = advantage_interval(first, second, bool(higher), reps)
        p, low, high = probability_of_improvement(first, second, bool(higher), reps)
        return f"{_ci(advantage, digits)}, P = {p:.2f} [{low:.2f}, {high:.2f}]"

    A, B, C, D = labels
    header = f"| {env}: {metric}, IQM [95 % CI] | {columns[0]} | {columns[1]} | {columns[1]} vs {columns[0]} |"
    return [
        header,
        "|---|---|---|---|",
        f"| {rows[0]} | `{A}`: {iqm(A)} | `{C}`: {iqm(C)} | {effect(c, a)} |",
        f"| {rows[1]} | `{B}`: {iqm(B)} | `{D}`: {iqm(D)} | {effect(d, b)} |",
        f"| {rows[1]} vs {rows[0]} | {effect(b, a)} | {effect(d, c)} "
        f"| interaction: {_ci(interaction_interval([a, b, c, d], bool(higher), reps), digits)} |",
    ]


def _known(scores: dict[tuple[str, str], Any]) -> str:
    return ", ".join(f"{label} on {env}" for label, env in sorted(scores)) or "nothing"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scores", help="a scores.csv written by bepal_zoo.benchmark_table")
    parser.add_argument("--cells", nargs=4, required=True, metavar="LABEL", help="A B C D (see above)")
    parser.add_argument("--rows", nargs=2, default=None, metavar="NAME", help="the two methods' names (default: A, B)")
    parser.add_argument("--columns", nargs=2, default=None, metavar="NAME", help="the two settings' names")
    parser.add_argument("--envs", nargs="+", default=None, help="env ids (default: every env with all four cells)")
    parser.add_argument("--mode", choices=("stochastic", "greedy"), default="stochastic", help="which fresh scores")
    parser.add_argument("--reps", type=int, default=20_000, help="bootstrap replications")
    parser.add_argument("-o", "--output", default=None, help="write the tables here (Markdown) instead of stdout")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if not os.path.isfile(args.scores):
            raise FileNotFoundError(f"No scores file {args.scores!r} (benchmark_table writes scores.csv in --out-dir)")
        scores = read_scores(args.scores, args.mode)
        rows = args.rows or args.cells[:2]
        columns = args.columns or [f"{args.cells[0]}, {args.cells[1]}", f"{args.cells[2]}, {args.cells[3]}"]
        envs = args.envs or [
            env for env in dict.fromkeys(env for _, env in scores) if all((c, env) in scores for c in args.cells)
        ]
        if not envs:
            raise ValueError(f"No env has scores for all of {', '.join(args.cells)} (in the file: {_known(scores)})")
        lines: list[str] = []
        for env in envs:
            lines += [*two_by_two(scores, env, args.cells, rows, columns, args.reps), ""]
        text = "\n".join(lines)
        if args.output:
            with atomic_open(args.output, "w") as file:
                file.write(text)
        else:
            print(text)
    except (ValueError, FileNotFoundError, KeyError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
