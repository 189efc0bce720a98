"""Belief error against performance over training, from the training logs (the paper's Table 2).

python -m bepal_zoo.analysis.training_correlation -f docs/results/tj-zoo/runs --envs tj-hard tj-hard-add0.1
python -m bepal_zoo.analysis.training_correlation -f logs --labels bepal bepal_graph -o table2.md

The paper's Figure 5 draws one point per training episode, and its Table 2 gives the same correlation for the
Traffic Junction and Football columns. Read as a correlation across training, it is computed here from each
run's ``progress.csv``: per logged PPO update, the belief decoder's training loss (``train/vector_loss``, the
mean over that update) against the env's score metric of the latest finished training episodes
(``rollout/ep_<metric>_mean``, SB3's window of the last 100). Both improve as training goes on, so the
correlation is mostly that of two learning curves: a strong rank (Spearman) correlation, and a weaker linear
(Pearson) one where the loss falls fast at the start and slowly after. Played by one finished model, episode
by episode (``belief_correlation``), the same quantities correlate far more weakly. Rows of a teacher's
warm-up (``teacher_prob`` > 0, the first ``teacher_steps`` env-steps) are left out: those episodes are mostly
the teacher's play. Runs that log no belief loss (no BEPAL decoders: ``tarmac``, ``magic``) are skipped.

Per run: the number of rows and the two correlations; over the runs of a (label, env): their mean and range.
As in the paper, a lower error with better play shows as a negative correlation where higher scores are
better (success) and a positive one where lower scores are better (steps to capture).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
from dataclasses import dataclass

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.analysis.belief_correlation import pearson, spearman
from bepal_zoo.analysis.page_tables import write_table
from bepal_zoo.analysis.paper_values import PAPER_TABLE2
from bepal_zoo.cli import command_name
from bepal_zoo.cli_args import add_env_packages_argument, parse_command_line, run_command
from bepal_zoo.runs import files_in_run_folders, read_run_yaml

#: the belief decoder's loss every BEPAL model logs (the vector decoder: every env has a vector target)
LOSS_COLUMN = "train/vector_loss"
STEPS_COLUMN = "time/total_timesteps"


@dataclass(frozen=True)
class RunCorrelation:
    label: str
    env: str
    folder: str
    rows: int  # logged updates used
    pearson: float
    spearman: float


def warmup_end(folder: str, env_id: str) -> float:
    """The env-steps up to which a teacher acts in the run's rollouts (0: none; inf: throughout), from the
    settings it trained with (``<folder>/<env_id>/config.yml``)."""
    config = read_run_yaml(os.path.join(folder, env_id, "config.yml"))
    prob = config.get("teacher_prob", 0.0)
    if isinstance(prob, (int, float)) and prob <= 0:
        return 0.0
    steps = config.get("teacher_steps")
    return math.inf if steps is None else float(steps)


def logged_pairs(folder: str, env_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(env-steps, belief loss, score) of every update of the run logged with both, after any teacher warm-up."""
    metric = get_spec(env_id).game.score[0]
    score_column = f"rollout/ep_{metric}_mean"
    path = os.path.join(folder, "progress.csv")
    with open(path) as file:
        reader = csv.DictReader(file)
        missing = [c for c in (STEPS_COLUMN, score_column) if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path} has no column {missing[0]!r} (the run's env is {env_id}?)")
        if LOSS_COLUMN not in (reader.fieldnames or []):
            return np.zeros(0), np.zeros(0), np.zeros(0)
        rows = [r for r in reader if r.get(LOSS_COLUMN) and r.get(score_column)]
    steps = np.array([float(r[STEPS_COLUMN]) for r in rows])
    keep = steps > warmup_end(folder, env_id)
    losses = np.array([float(r[LOSS_COLUMN]) for r in rows])
    scores = np.array([float(r[score_column]) for r in rows])
    return steps[keep], losses[keep], scores[keep]


def run_correlation(folder: str, label: str, env_id: str) -> RunCorrelation | None:
    """The run's correlations over training; None where it logs no belief loss after its warm-up."""
    _, losses, scores = logged_pairs(folder, env_id)
    if len(losses) < 3:
        return None
    return RunCorrelation(label, env_id, folder, len(losses), pearson(losses, scores), spearman(losses, scores))


def find_logged_runs(
    roots: list[str], envs: list[str] | None = None, labels: list[str] | None = None
) -> list[tuple[str, str, str]]:
    """(folder, label, env) of every ``<root>/<label>/<env>_<N>/`` with a ``progress.csv``, finished or not."""
    found = []
    for path in files_in_run_folders(roots, "progress.csv"):
        folder = os.path.dirname(path)
        label = os.path.basename(os.path.dirname(folder))
        env_id, suffix = os.path.basename(folder).rsplit("_", 1)
        if not suffix.isdigit() or (envs and env_id not in envs) or (labels and label not in labels):
            continue
        found.append((folder, label, env_id))
    return found


def correlations(runs: list[tuple[str, str, str]]) -> list[RunCorrelation]:
    return [c for folder, label, env_id in runs if (c := run_correlation(folder, label, env_id)) is not None]


def _stat(values: list[float]) -> str:
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:+.2f}"
    return f"{np.mean(values):+.2f} [{min(values):+.2f}, {max(values):+.2f}]"


def table2(results: list[RunCorrelation]) -> tuple[list[str], list[list[object]]]:
    """Markdown lines (a row per label and env: seeds, rows, Pearson and Spearman as mean [min, max] over
    seeds, the paper's values) and the per-run CSV rows."""
    groups: dict[tuple[str, str], list[RunCorrelation]] = {}
    for result in results:
        groups.setdefault((result.label, result.env), []).append(result)
    lines = [
        "| label | env | seeds | updates per run | Pearson | Spearman | paper Pearson | paper Spearman |",
        "|---|---|---:|---:|---|---|---:|---:|",
    ]
    for (label, env_id), members in groups.items():
        paper = PAPER_TABLE2.get(env_id)
        rows = sorted({m.rows for m in members})
        lines.append(
            f"| {label} | {env_id} | {len(members)} | {rows[0] if len(rows) == 1 else f'{rows[0]}-{rows[-1]}'} "
            f"| {_stat([m.pearson for m in members])} | {_stat([m.spearman for m in members])} "
            f"| {f'{paper[0]:+.2f}' if paper else '-'} | {f'{paper[1]:+.2f}' if paper else '-'} |"
        )
    records: list[list[object]] = [
        [r.label, r.env, os.path.basename(r.folder), r.rows, r.pearson, r.spearman] for r in results
    ]
    return lines, records


CSV_HEADER = ["label", "env", "run", "updates", "pearson", "spearman"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-f", "--folder", nargs="+", required=True, help="roots of run folders (<label>/<env>_<N>/)")
    parser.add_argument("--envs", nargs="+", default=None, help="only these env ids")
    parser.add_argument("--labels", nargs="+", default=None, help="only these labels (algos, unless a plan named them)")
    parser.add_argument("-o", "--output", default=None, help="also write the table to this .md, and a .csv of the runs")
    add_env_packages_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> list[RunCorrelation]:
    args = parse_command_line(build_parser, argv)
    for env_id in args.envs or []:
        get_spec(env_id)
    results = correlations(find_logged_runs(args.folder, args.envs, args.labels))
    if not results:
        raise FileNotFoundError(
            f"No run under {', '.join(args.folder)} logs {LOSS_COLUMN} after its warm-up (a BEPAL run's progress.csv)"
        )
    lines, records = table2(results)
    print("\n".join(lines))
    if args.output:
        stem = os.path.splitext(os.path.abspath(args.output))[0]
        write_table(os.path.dirname(stem), os.path.basename(stem), lines, CSV_HEADER, records)
        print(f"Saved {stem}.md and {stem}.csv")
    return results


if __name__ == "__main__":
    run_command(main)
