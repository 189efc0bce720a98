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
import os
import sys

import numpy as np

from bepal_zoo.plots import ALGO_LABELS, markdown_table
from bepal_zoo.plots.curves import env_key
from bepal_zoo.plots.learning_curves import eval_runs
from bepal_zoo.cli_args import label_pair, run_command
from bepal_zoo.cli import command_name

MISSING = "n/a"


def final_score(log_folder: str, algo: str, env_id: str, key: str, last: int = 3) -> tuple[float, int] | None:
    """(mean over seeds of each run's mean of its last ``last`` evaluations, seeds), or None without runs."""
    runs = eval_runs(log_folder, algo, env_id, key)
    if not runs:
        return None
    return float(np.mean([np.mean(values[-last:]) for _, values in runs])), len(runs)


def table_rows(
    log_folder: str,
    envs: list[str],
    pairs: list[tuple[str, str]],
    last: int = 3,
    key: str | None = None,
    lower_is_better: bool = False,
) -> tuple[list[str], list[list[float | None]], list[str], dict[str, int]]:
    """The table's numbers.

    :return: column headers (``method`` then one per env), rows of values (None: missing), their row names,
        and the seeds behind each ``"<algo>/<env>"`` cell that has runs
    """
    keys = {env_id: env_key(env_id, key) for env_id in envs}
    higher = {env_id: not lower_is_better if direction is None else direction for env_id, (_, direction) in keys.items()}
    header = ["method"] + [f"{env_id}: {metric} {'↑' if higher[env_id] else '↓'}" for env_id, (metric, _) in keys.items()]
    rows: list[list[float | None]] = []
    names: list[str] = []
    seeds: dict[str, int] = {}
    for method, baseline in pairs:
        scores: dict[str, list[float | None]] = {}
        for algo in (method, baseline):
            scores[algo] = []
            for env_id in envs:
                score = final_score(log_folder, algo, env_id, keys[env_id][0], last)
                scores[algo].append(None if score is None else score[0])
                if score is not None:
                    seeds[f"{algo}/{env_id}"] = score[1]
            rows.append(scores[algo])
            names.append(ALGO_LABELS.get(algo, algo))
        improvement = []
        for env_id, a, b in zip(envs, scores[method], scores[baseline], strict=True):
            improvement.append(None if a is None or b is None else (a - b if higher[env_id] else b - a))
        rows.append(improvement)
        names.append("Improvement")
    return header, rows, names, seeds


def cells(rows: list[list[float | None]], names: list[str], digits: int) -> list[list[str]]:
    """Rows as text: ``digits`` decimals, a sign on the Improvement rows, "n/a" for missing values."""
    out = []
    for name, row in zip(names, rows, strict=True):
        sign = "+" if name == "Improvement" else ""
        out.append([name] + [MISSING if value is None else f"{value:{sign}.{digits}f}" for value in row])
    return out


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
        header, rows, names, seeds = table_rows(
            args.log_folder, args.envs, args.pairs, args.last, args.key, args.lower_is_better
        )
    except ValueError as error:
        parser.error(str(error))
    if not seeds:
        pairs = " ".join(":".join(p) for p in args.pairs)
        print(f"No evaluated runs of {pairs} on {' '.join(args.envs)} under {args.log_folder}", file=sys.stderr)
    counts = ", ".join(f"{cell} {n}" for cell, n in seeds.items()) or "none"
    caption = (
        f"Mean over seeds of each run's mean of its last {args.last} evaluations (↑ higher / ↓ lower is better); "
        f"Improvement: the first method's advantage over its baseline. Seeds: {counts}."
    )
    table = markdown_table(header, cells(rows, names, args.digits), caption)
    print(table, end="")
    if args.output:
        stem = os.path.splitext(args.output)[0]
        with open(f"{stem}.md", "w", encoding="utf-8") as file:
            file.write(table)
        with open(f"{stem}.csv", "w", encoding="utf-8", newline="") as file:
            csv.writer(file).writerows([header, *cells(rows, names, 6)])
        print(f"Saved {stem}.md and {stem}.csv")
    return table


if __name__ == "__main__":
    run_command(main)
