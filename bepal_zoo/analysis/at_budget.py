"""Each finished run's training evaluation at a budget of env-steps, written as a ``scores.csv`` that
``bepal_zoo.analysis.two_by_two`` reads: how far every method had come at 1M env-steps, not only at the end.

python -m bepal_zoo.analysis.at_budget -f docs/results/paper-protocol/runs --steps 1000000 \\
    -o docs/results/paper-protocol/scores_1M.csv
python -m bepal_zoo.analysis.two_by_two docs/results/paper-protocol/scores_1M.csv \\
    --cells tarmac-paper bepal-paper tarmac-paper-masked bepal-paper-masked

A run's score at ``--steps`` is the mean of its env's score metric over the episodes of its first evaluation
at or after ``--steps`` env-steps (``evaluations.npz``, written during training every ``--eval-freq``), in
the column of the mode it evaluated with (``stochastic`` unless it ran with ``--deterministic-eval``). These
are the runs' own evaluation games, not the fresh ones of ``benchmark_table``; a run that stopped before the
budget is left out with a warning. ``--average`` scores each run by the mean of all its evaluations up to
that one instead: with evaluations every ``--eval-freq``, the area under its learning curve per env-step (how
fast it learned, in one number).

python -m bepal_zoo.analysis.at_budget -f docs/results/paper-protocol/runs --steps 5000000 --average \
    -o docs/results/paper-protocol/scores_5M_average.csv
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.analysis.scoring import SCORES_COLUMNS
from bepal_zoo.runs import find_runs
from bepal_zoo.common.run_folder import atomic_open, load_evaluations
from bepal_zoo.cli import command_name
from bepal_zoo.cli_args import command_status, run_command

#: scores.csv's columns, and how the score was taken (two_by_two names it in its header)
COLUMNS = (*SCORES_COLUMNS, "scoring")
SCORING = {False: "training evaluation at", True: "mean of the training evaluations up to"}


def score_at(folder: str, metric: str, steps: int, average: bool = False) -> tuple[int, float] | None:
    """``(env-steps, mean metric)`` of the first evaluation of the run ``folder`` at or after ``steps`` (with
    ``average``, the mean over every evaluation up to it, each the mean of its episodes); None where it stopped
    evaluating before them."""
    evaluations = load_evaluations(folder)
    if metric not in evaluations:
        raise ValueError(f"No metric {metric!r} in {folder}/evaluations.npz; it has: {', '.join(evaluations)}")
    reached = np.flatnonzero(np.asarray(evaluations["timesteps"]) >= steps)
    if not len(reached):
        return None
    first = int(reached[0])
    means = [float(np.mean(episodes)) for episodes in evaluations[metric][: first + 1]]
    return int(evaluations["timesteps"][first]), float(np.mean(means) if average else means[-1])


def budget_rows(
    folders: list[str], steps: int, envs: list[str] | None = None, base: str = ".", average: bool = False
) -> list[dict[str, object]]:
    """A scores row per finished run that reached ``steps``; ``folder`` relative to ``base`` (as benchmark_table's)."""
    rows = []
    for run in find_runs(folders, envs):
        if not os.path.isfile(os.path.join(run.folder, "evaluations.npz")):
            print(f"Skipping {run.folder}: no evaluations.npz (trained with --eval-freq 0?)", file=sys.stderr)
            continue
        found = score_at(run.folder, get_spec(run.env).game.score[0], steps, average)
        if found is None:
            print(f"Skipping {run.folder}: no evaluation at or after {steps:,} env-steps", file=sys.stderr)
            continue
        mode = "greedy" if run.deterministic_eval else "stochastic"
        row: dict[str, object] = {"label": run.label, "algo": run.algo, "env": run.env, "seed": run.seed}
        row |= {"env_steps": found[0], "stochastic": "", "greedy": "", mode: round(found[1], 4)}
        row["folder"], row["scoring"] = os.path.relpath(run.folder, base), SCORING[average]
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-f", "--folders", nargs="+", required=True, help="roots of run folders (<label>/<env>_<seed>/)")
    parser.add_argument("--steps", type=int, required=True, help="the budget in env-steps, e.g. 1000000")
    parser.add_argument("--envs", nargs="+", default=None, help="env ids (default: every env with finished runs)")
    parser.add_argument("--average", action="store_true", help="the mean of all evaluations up to the budget")
    parser.add_argument("-o", "--output", required=True, help="the scores CSV to write")
    args = parser.parse_args(argv)
    return command_status(lambda: _write_scores(args))


def _write_scores(args: argparse.Namespace) -> int:
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1 env-step, got {args.steps}")
    base = os.path.dirname(os.path.abspath(args.output))
    rows = budget_rows(args.folders, args.steps, args.envs, base, args.average)
    if not rows:
        raise ValueError(f"No finished run under {', '.join(args.folders)} evaluated at or after {args.steps:,} env-steps")
    with atomic_open(args.output, "w") as file:
        writer = csv.DictWriter(file, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    print(f"Wrote {len(rows)} runs' scores at {args.steps:,} env-steps to {args.output}")
    return 0


if __name__ == "__main__":
    run_command(main)
