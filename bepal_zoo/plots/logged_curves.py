"""The curves a run logged, read from its folder, and the one rule that puts several seeds on common steps.

A curve is ``(timesteps, values)``: the per-evaluation mean of a metric in ``evaluations.npz``, or a column of
``progress.csv`` (a value per update). The plotting commands, the tables and the benchmark page all read runs
here, so a damaged file reads as the same one-line error wherever it is met.
"""

from __future__ import annotations

import csv
import os
import sys

import numpy as np

from bepal_zoo.runs import run_folders

#: ``(timesteps, values)`` of one run
Curve = tuple[np.ndarray, np.ndarray]


def eval_runs(log_folder: str, algo: str, env_id: str, key: str) -> list[Curve]:
    """``read_curve`` of every run of ``algo`` on ``env_id`` that has evaluated (others: a warning on stderr)."""
    curves = []
    for folder in run_folders(log_folder, algo, env_id):
        if os.path.isfile(os.path.join(folder, "evaluations.npz")):
            curves.append(read_curve(folder, key))
        else:
            print(f"Skipping {folder}: no evaluations.npz (a run without --eval-freq, or not evaluated yet)", file=sys.stderr)
    return curves


def read_curve(folder: str, key: str, source: str = "eval") -> Curve:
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


def align(runs: list[Curve]) -> tuple[np.ndarray, np.ndarray]:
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


def _last_of_each_step(steps: np.ndarray, values: np.ndarray) -> Curve:
    """``(steps, values)`` sorted by step, each step once with the last value logged for it."""
    _, last = np.unique(steps[::-1], return_index=True)  # np.unique sorts; the first in reverse is the last
    keep = len(steps) - 1 - last
    return steps[keep], values[keep]


def running_mean(steps: np.ndarray, values: np.ndarray, window: int) -> Curve:
    """The mean of each ``window`` consecutive values (at most all of them), at the last of their steps
    (per-update logs are noisy)."""
    if window < 1:
        raise ValueError(f"--smooth must be at least 1 row, got {window}")
    window = min(window, len(values))  # a short log is smoothed over all its rows
    if window <= 1:
        return steps, values
    sums = np.cumsum(np.concatenate([[0.0], values]))
    return steps[window - 1 :], (sums[window:] - sums[:-window]) / window
