"""Learning curves of zoo runs: evaluation (or training) metric against env-steps, each seed and their mean.

    python -m bepal_zoo.plots.learning_curves -f logs --algos bepal tarmac --env pp --key steps_to_capture -o pp.png
    python -m bepal_zoo.plots.learning_curves --algos bepal tarmac --env rware --key deliveries_per_agent \
        --mark 3000000 "teacher removed" -o rware.png
    python -m bepal_zoo.plots.learning_curves --algos bepal tarmac --env grf-3v1 --key success --level 0.014 untrained
    python -m bepal_zoo.plots.learning_curves --algos tarmac-paper bepal-paper --env pp --source train \
        --key train/talk_rate --smooth 100 -o talk_rate.png

Reads ``evaluations.npz`` of every ``<log_folder>/<algo>/<env>_<N>/`` run (``--source train`` reads
``progress.csv`` and its ``rollout/ep_<key>_mean`` column instead, or the column ``key`` itself when it names
one, such as ``train/talk_rate``; ``--smooth N`` draws the running mean of N rows).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

import numpy as np

from bepal_zoo.cli_args import env_id_type, run_command
from bepal_zoo.runs import run_folders
from bepal_zoo.cli import command_name
from bepal_zoo.common.extras import pyplot


def eval_runs(log_folder: str, algo: str, env_id: str, key: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """``read_curve`` of every run of ``algo`` on ``env_id`` that has evaluated (others: a warning on stderr)."""
    curves = []
    for folder in run_folders(log_folder, algo, env_id):
        if os.path.isfile(os.path.join(folder, "evaluations.npz")):
            curves.append(read_curve(folder, key))
        else:
            print(f"Skipping {folder}: no evaluations.npz (a run without --eval-freq, or not evaluated yet)", file=sys.stderr)
    return curves


def read_curve(folder: str, key: str, source: str = "eval") -> tuple[np.ndarray, np.ndarray]:
    """(timesteps, per-evaluation mean of ``key``) of one run; ``key`` "r" is the team return."""
    if source == "eval":
        data = np.load(os.path.join(folder, "evaluations.npz"))
        name = {"r": "results", "l": "ep_lengths"}.get(key, key)
        if name not in data:
            keys = ["r", "l", *(k for k in data.files if k not in ("timesteps", "results", "ep_lengths"))]
            raise ValueError(f"No metric {key!r} in {folder}/evaluations.npz; it has: {', '.join(keys)}")
        values = data[name].mean(axis=1)
        if not np.isfinite(values).all():
            bad = data["timesteps"][~np.isfinite(values)]
            raise ValueError(f"{folder}/evaluations.npz: {key} is not finite at steps {bad.tolist()[:5]}: a damaged file")
        return data["timesteps"], values
    column = {"r": "rollout/ep_rew_mean", "l": "rollout/ep_len_mean"}.get(key, key if "/" in key else f"rollout/ep_{key}_mean")
    with open(os.path.join(folder, "progress.csv")) as file:
        reader = csv.DictReader(file)
        if column not in (reader.fieldnames or []):
            raise ValueError(f"No column {column!r} in {folder}/progress.csv; it has: {', '.join(reader.fieldnames or [])}")
        rows = [r for r in reader if r.get(column)]
    return np.array([float(r["time/total_timesteps"]) for r in rows]), np.array([float(r[column]) for r in rows])


def align(runs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Seeds on common steps: ``(steps (T,), values (n_seeds, T))``, interpolated where their steps differ.

    :param runs: ``(timesteps, values)`` of each seed
    :return: the union of the seeds' evaluation steps within the range all of them cover, and each seed's
        values there (linear interpolation); a step a seed evaluated twice (a resume) counts once, as its last
    """
    runs = [_last_of_each_step(steps, values) for steps, values in runs]
    low, high = max(steps[0] for steps, _ in runs), min(steps[-1] for steps, _ in runs)
    grid = np.unique(np.concatenate([steps for steps, _ in runs]))
    grid = grid[(grid >= low) & (grid <= high)]
    if not len(grid):
        raise ValueError(f"The seeds' evaluations do not overlap: one ends at step {high}, another starts at {low}")
    return grid, np.stack([np.interp(grid, steps, values) for steps, values in runs])


def _last_of_each_step(steps: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, values)`` sorted by step, each step once with the last value logged for it."""
    _, last = np.unique(steps[::-1], return_index=True)  # np.unique sorts; the first in reverse is the last
    keep = len(steps) - 1 - last
    return steps[keep], values[keep]


def running_mean(steps: np.ndarray, values: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """The mean of each ``window`` consecutive values (at most all of them), at the last of their steps
    (per-update logs are noisy)."""
    if window < 1:
        raise ValueError(f"--smooth must be at least 1 row, got {window}")
    window = min(window, len(values))  # a short log is smoothed over all its rows
    if window <= 1:
        return steps, values
    sums = np.cumsum(np.concatenate([[0.0], values]))
    return steps[window - 1 :], (sums[window:] - sums[:-window]) / window


def plot(
    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]],
    key: str,
    title: str,
    output: str,
    marks: list[tuple[float, str]] | None = None,
    levels: list[tuple[float, str]] | None = None,
) -> None:
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6, 4))
    for color, (label, runs) in zip(plt.rcParams["axes.prop_cycle"].by_key()["color"], curves.items(), strict=False):
        for steps, values in runs:  # every seed, thin
            ax.plot(steps, values, color=color, alpha=0.35, linewidth=0.8)
        steps, values = align(runs)  # seeds log at different steps (the paper protocol's updates vary in size)
        ax.plot(
            steps,
            values.mean(0),
            color=color,
            linewidth=2,
            label=f"{label} (mean of {len(runs)} seeds)" if len(runs) > 1 else f"{label} (1 seed)",
        )
    for position, label in marks or []:  # e.g. where a teacher warm-up ends
        ax.axvline(position, color="gray", linestyle="--", linewidth=1)
        ax.annotate(label, (position, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12), textcoords="offset points")
    for value, label in levels or []:  # e.g. the score of untrained play
        ax.axhline(value, color="black", linestyle=":", linewidth=1)
        ax.annotate(label, (0.0, value), xycoords=("axes fraction", "data"), xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel("env steps")
    ax.set_ylabel(key)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(output, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog=command_name(), description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "-f", "--log-folder", nargs="+", default=["logs"], help="run roots; each algo is read from the first that has it"
    )
    parser.add_argument("--algos", nargs="+", required=True)
    parser.add_argument("--env", required=True, type=env_id_type, metavar="ENV")
    parser.add_argument(
        "--key",
        default="r",
        help="r (team return), l, an env metric such as success, or (--source train) a progress.csv column "
        "such as train/talk_rate",
    )
    parser.add_argument("--source", choices=["eval", "train"], default="eval")
    parser.add_argument("--smooth", type=int, default=1, metavar="N", help="draw the running mean of N rows (default 1: none)")
    parser.add_argument("-o", "--output", default="learning_curve.png")
    parser.add_argument("--mark", nargs=2, action="append", metavar=("STEPS", "LABEL"), default=[], help="a vertical line")
    parser.add_argument("--level", nargs=2, action="append", metavar=("VALUE", "LABEL"), default=[], help="a horizontal line")
    args = parser.parse_args(argv)
    plot_runs(args)


def plot_runs(args: argparse.Namespace) -> None:
    """The figure of ``main``'s arguments (each algo's runs on one env, one line each)."""
    curves = {}
    roots = [args.log_folder] if isinstance(args.log_folder, str) else args.log_folder
    for algo in args.algos:
        folders = next((found for root in roots if (found := run_folders(root, algo, args.env))), [])
        if not folders:
            raise FileNotFoundError(f"No runs of {algo} on {args.env} under {' or '.join(roots)}")
        curves[algo] = [running_mean(*read_curve(folder, args.key, args.source), args.smooth) for folder in folders]
    marks = [(float(steps), label) for steps, label in args.mark]
    levels = [(float(value), label) for value, label in args.level]
    plot(curves, args.key, args.env, args.output, marks, levels)
    print(f"Saved {args.output}")


if __name__ == "__main__":
    run_command(main)
