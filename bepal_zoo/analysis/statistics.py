"""Statistics over seeds, as rliable computes them: IQM and mean with 95 % stratified-bootstrap intervals, the
probability of improvement, a difference of means, a per-step IQM curve, and any statistic of several groups.

Every function takes ``reps`` (bootstrap replications) and a ``seed``; the same seed gives the same interval
whatever ran before (see :func:`bootstrap`). Scores are 1-D arrays, a value per seed (run).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np


def _rliable() -> tuple[Any, Any]:
    try:
        from rliable import library, metrics
    except ImportError as error:
        raise ImportError(f"bepal_zoo.benchmark_table needs rliable: pip install -e '.[benchmark]' ({error})") from error
    # rliable 1.2 hands arch a RandomState the deprecated way; the warning is theirs
    warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
    return library, metrics


def bootstrap(
    scores: dict[str, Any], func: Callable[..., np.ndarray], reps: int, seed: int = 0
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``rliable.library.get_interval_estimates`` (95 %, percentile), reproducible: the same ``seed`` gives the
    same intervals whatever ran before. rliable 1.2's stratified bootstraps draw their resampling indices from
    NumPy's global generator (``np.random.choice`` in ``update_indices``) and leave the ``random_state`` they
    are given unused, so the global generator is seeded here and put back as it was afterwards."""
    rly, _ = _rliable()
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        return rly.get_interval_estimates(scores, func, reps=reps, random_state=np.random.RandomState(seed))
    finally:
        np.random.set_state(saved)


# rliable's metrics, computed the same way without scipy's per-call overhead: the bootstrap calls them once per
# replication (20,000 by default), where scipy's trim_mean and mannwhitneyu took ~85 % of a page's statistics time.
# tests/test_statistics.py checks them against rliable's.
def aggregate_iqm(scores: np.ndarray) -> float:
    """rliable's ``aggregate_iqm``: the 25 % trimmed mean of all the values (scipy's ``trim_mean``, axis None)."""
    values = np.sort(np.asarray(scores, dtype=float), axis=None)
    cut = int(0.25 * values.size)
    return float(np.mean(values[cut : values.size - cut]))


def probability_of_improvement_metric(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's ``probability_of_improvement`` of (runs x tasks) scores: per task the Mann-Whitney U of X over Y
    divided by the number of pairs (ties count half), averaged over tasks."""
    x, y = np.asarray(scores_x, dtype=float), np.asarray(scores_y, dtype=float)
    greater = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    ties = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(greater + 0.5 * ties))


def interval_estimates(
    scores: dict[str, np.ndarray], reps: int, seed: int = 0
) -> dict[str, dict[str, tuple[float, float, float]]]:
    """``{name: {"mean"|"iqm": (point, low, high)}}`` over the runs of each ``scores[name]`` (1-D, a value per
    seed), with 95 % stratified-bootstrap intervals (rliable)."""
    _, metrics = _rliable()

    def aggregates(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_mean(x), aggregate_iqm(x)])

    matrices = {name: np.asarray(values, dtype=float)[:, None] for name, values in scores.items()}
    points, intervals = bootstrap(matrices, aggregates, reps, seed)
    return {
        name: {
            stat: (float(points[name][i]), float(intervals[name][0, i]), float(intervals[name][1, i]))
            for i, stat in enumerate(("mean", "iqm"))
        }
        for name in matrices
    }


def _signed_pair(x: np.ndarray, y: np.ndarray, higher_is_better: bool) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """X and Y as rliable's (runs x 1) matrices, negated where lower is better, so that higher favours X."""
    sign = 1.0 if higher_is_better else -1.0
    return {"x,y": (sign * np.asarray(x, float)[:, None], sign * np.asarray(y, float)[:, None])}


def probability_of_improvement(
    x: np.ndarray, y: np.ndarray, higher_is_better: bool, reps: int, seed: int = 0
) -> tuple[float, float, float]:
    """P(a seed of X scores better than a seed of Y) with its 95 % stratified-bootstrap interval (rliable)."""
    points, intervals = bootstrap(_signed_pair(x, y, higher_is_better), probability_of_improvement_metric, reps, seed)
    return float(points["x,y"]), float(intervals["x,y"][0, 0]), float(intervals["x,y"][1, 0])


def advantage_interval(
    x: np.ndarray, y: np.ndarray, higher_is_better: bool, reps: int, seed: int = 0
) -> tuple[float, float, float]:
    """Mean of X minus mean of Y, signed so that positive favours X, with its 95 % bootstrap interval
    (rliable, seeds of X and Y resampled independently)."""
    points, intervals = bootstrap(
        _signed_pair(x, y, higher_is_better), lambda a, b: np.array([a.mean() - b.mean()]), reps, seed
    )
    return float(points["x,y"][0]), float(intervals["x,y"][0, 0]), float(intervals["x,y"][1, 0])


def iqm_curve(values: np.ndarray, reps: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IQM over seeds at every evaluation, with a 95 % bootstrap band; ``values`` (n_seeds, n_evaluations)."""
    from scipy.stats import trim_mean

    def per_step(x: np.ndarray) -> np.ndarray:  # x: (n_seeds, 1, n_evaluations); rliable's aggregate_iqm per step
        return trim_mean(x[:, 0, :], proportiontocut=0.25, axis=0)

    points, intervals = bootstrap({"c": np.asarray(values, float)[:, None, :]}, per_step, reps, seed)
    return points["c"], intervals["c"][0], intervals["c"][1]
