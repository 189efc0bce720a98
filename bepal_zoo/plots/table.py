"""Final scores of BEPAL against its baselines, one column per env (the paper's Table 1 layout).

    python -m bepal_zoo.plots.table -f logs --envs pp tj-easy rware -o table.md
    python -m bepal_zoo.plots.table -f logs --envs pp --pairs bepal:tarmac --last 5

Rows per communication family: the BEPAL method, its baseline (``--pairs bepal:tarmac bepal_graph:magic``:
BEPAL-Broadcast vs TarMAC, BEPAL-GraphComm vs MAGIC) and "Improvement", the first's absolute advantage in the
metric's good direction (positive: BEPAL is better; for ``steps_to_capture``, lower is better). A value is the
mean over seeds of each run's mean of its last ``--last`` evaluations (``evaluations.npz``); the metric of an
env is its score (``steps_to_capture``, ``success``, ``deliveries_per_agent``) unless ``--key`` is given.
Missing runs show as "n/a". Prints Markdown; ``-o`` writes it and a CSV with the same stem.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import sys

import numpy as np

from bepal_zoo.plots import layouts, markdown_table
from bepal_zoo.plots.curves import env_key
from bepal_zoo.plots.logged_curves import eval_runs
from bepal_zoo.cli_args import label_pair, run_command
from bepal_zoo.cli import command_name

MISSING = layouts.MISSING


def final_score(log_folder: str, algo: str, env_id: str, key: str, last: int = 3) -> tuple[float, int] | None:
    """(mean over seeds of each run's mean of its last ``last`` evaluations, seeds), or None without runs."""
    runs = eval_runs(log_folder, algo, env_id, key)
    if not runs:
        return None
    return float(np.mean([np.mean(values[-last:]) for _, values in runs])), len(runs)


@dataclasses.dataclass(frozen=True)
class FinalScores:
    """What the table shows: each env's column and direction, each ``(algo, env)``'s final score and seeds."""

    columns: dict[str, str]
    higher: dict[str, bool]
    scores: dict[tuple[str, str], tuple[float, int]]

    def improvement(self, method: str, baseline: str, env_id: str) -> float | None:
        """``method``'s advantage over ``baseline`` in the metric's good direction; None where one is missing."""
        a, b = self.scores.get((method, env_id)), self.scores.get((baseline, env_id))
        if a is None or b is None:
            return None
        return a[0] - b[0] if self.higher[env_id] else b[0] - a[0]

    def table(self, pairs: list[tuple[str, str]], digits: int) -> tuple[list[str], list[list[str]]]:
        """Header and rows in Table 1's layout: ``digits`` decimals, a sign on the Improvement rows."""

        def method_cell(algo: str, env_id: str) -> str:
            score = self.scores.get((algo, env_id))
            return MISSING if score is None else f"{score[0]:.{digits}f}"

        def improvement_cell(method: str, baseline: str, env_id: str) -> str:
            value = self.improvement(method, baseline, env_id)
            return MISSING if value is None else f"{value:+.{digits}f}"

        return layouts.table1(pairs, self.columns, method_cell, improvement_cell)


def final_scores(
    log_folder: str,
    envs: list[str],
    pairs: list[tuple[str, str]],
    last: int = 3,
    key: str | None = None,
    lower_is_better: bool = False,
) -> FinalScores:
    """The final score of every algo of ``pairs`` on every env that has evaluated runs of it (in table order)."""
    keys = {env_id: env_key(env_id, key) for env_id in envs}
    higher = {env_id: not lower_is_better if direction is None else direction for env_id, (_, direction) in keys.items()}
    columns = {env_id: f"{env_id}: {metric} {'↑' if higher[env_id] else '↓'}" for env_id, (metric, _) in keys.items()}
    scores: dict[tuple[str, str], tuple[float, int]] = {}
    for algo in dict.fromkeys(algo for pair in pairs for algo in pair):
        for env_id in envs:
            score = final_score(log_folder, algo, env_id, keys[env_id][0], last)
            if score is not None:
                scores[algo, env_id] = score
    return FinalScores(columns, higher, scores)


def main(argv: list[str] | None = None) -> str:
    """Run ``python -m bepal_zoo.plots.table`` with ``argv``; returns the Markdown table."""
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-f", "--log-folder", default="logs", help="root of the run folders")
    parser.add_argument("--envs", nargs="+", required=True, help="env ids, one column each")
    parser.add_argument(
        "--pairs",
        nargs="+",
        type=label_pair,
        default=[("bepal", "tarmac"), ("bepal_graph", "magic")],
        metavar="METHOD:BASELINE",
        help="algo folders compared, one family each (default: bepal:tarmac bepal_graph:magic)",
    )
    parser.add_argument("--last", type=int, default=3, help="evaluations averaged at the end of each run")
    parser.add_argument("--key", default=None, help="r, l or an env metric for every env (default: each env's score)")
    parser.add_argument("--lower-is-better", action="store_true", help="direction of a --key that is not a score")
    parser.add_argument("--digits", type=int, default=3, help="decimals in the Markdown table (the CSV has 6)")
    parser.add_argument("-o", "--output", default=None, help="write <stem>.md and <stem>.csv")
    args = parser.parse_args(argv)
    if args.last < 1:
        parser.error(f"--last must be >= 1, got {args.last}")
    try:
        scores = final_scores(args.log_folder, args.envs, args.pairs, args.last, args.key, args.lower_is_better)
    except ValueError as error:
        parser.error(str(error))
    if not scores.scores:
        pairs = " ".join(":".join(p) for p in args.pairs)
        print(f"No evaluated runs of {pairs} on {' '.join(args.envs)} under {args.log_folder}", file=sys.stderr)
    counts = ", ".join(f"{algo}/{env_id} {n}" for (algo, env_id), (_, n) in scores.scores.items()) or "none"
    caption = (
        f"Mean over seeds of each run's mean of its last {args.last} evaluations (↑ higher / ↓ lower is better); "
        f"Improvement: the first method's advantage over its baseline. Seeds: {counts}."
    )
    table = markdown_table(*scores.table(args.pairs, args.digits), caption)
    print(table, end="")
    if args.output:
        stem = os.path.splitext(args.output)[0]
        with open(f"{stem}.md", "w", encoding="utf-8") as file:
            file.write(table)
        with open(f"{stem}.csv", "w", encoding="utf-8", newline="") as file:
            header, rows = scores.table(args.pairs, 6)
            csv.writer(file).writerows([header, *rows])
        print(f"Saved {stem}.md and {stem}.csv")
    return table


if __name__ == "__main__":
    run_command(main)
