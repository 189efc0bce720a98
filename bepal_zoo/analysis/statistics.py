"""Statistics over seeds, as rliable computes them: IQM and mean with 95 % stratified-bootstrap intervals, the
probability of improvement, a difference of means, a per-step IQM curve and any statistic of several groups,
plus an exact permutation test of a difference of means.

Every interval function takes ``reps`` (bootstrap replications) and a ``seed``; the same seed gives the same
interval whatever ran before (see :func:`bootstrap`). Scores are 1-D arrays of finite values, one per seed
(run). Percentile-bootstrap intervals over a few seeds cover less than their nominal 95 %: for a mean of
normal scores about 75 % with 3 seeds, 83 % with 5, 91 % with 10 (a difference of two means: 80, 87, 92 %);
with one seed they are undefined (NaN).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from bepal_zoo.common.extras import missing_extra


def _rliable() -> tuple[Any, Any]:
    try:
        from rliable import library, metrics
    except ImportError as error:
        raise missing_extra("scoring with bootstrap intervals", "benchmark", error) from None
    return library, metrics


def require_rliable() -> None:
    """Fail now, not after minutes of evaluation, where rliable is missing."""
    _rliable()


# The paper prints counts with 2 decimals (17.65 steps, 14.11 shelves) and rates with 4; a rate over 1,024 games is
# good to about 0.01, so 3.
COUNT_METRICS = ("steps_to_capture", "deliveries_per_agent")


def metric_digits(metric: str) -> int:
    """Decimals a score is printed with: 2 for counts per episode (steps to capture, deliveries per agent), 3 for
    rates and rewards."""
    return 2 if metric in COUNT_METRICS else 3


def format_steps(n: int) -> str:
    """An env-step count to 3 significant digits: 2M for 2,001,920, 640k, 0.64k."""
    return f"{n / 1e6:.3g}M" if n >= 1e6 else f"{n / 1e3:.3g}k"


def format_budgets(steps: list[int]) -> str:
    """The distinct budgets of some runs as printed, in order: ``5M``, ``1M/2M`` (a resumed run's last rollout
    may end a few steps off the others', which rounds away)."""
    return "/".join(dict.fromkeys(format_steps(n) for n in sorted(steps)))


def format_value(value: float | None, digits: int) -> str:
    """``value`` to ``digits`` decimals; "-" for a missing or undefined one (None, NaN: a one-seed interval)."""
    return "-" if value is None or not np.isfinite(value) else f"{value + 0.0:.{digits}f}"  # + 0.0: no "-0.00"


def format_interval(stat: tuple[float, float, float], digits: int) -> str:
    """``(point, low, high)`` as "point [low, high]"."""
    return f"{format_value(stat[0], digits)} [{format_value(stat[1], digits)}, {format_value(stat[2], digits)}]"


def check_scores(name: str, values: Any) -> np.ndarray:
    """``values`` as a 1-D float array, or a ValueError naming ``name`` unless it is non-empty and finite."""
    array = np.asarray(values, dtype=float)
    if array.ndim != 1 or array.size == 0 or not np.isfinite(array).all():
        raise ValueError(f"scores of {name!r} must be a non-empty list of finite numbers (one per seed), got {array.tolist()}")
    return array


def bootstrap(
    scores: dict[str, Any], func: Callable[..., Any], reps: int, seed: int = 0
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``rliable.library.get_interval_estimates`` (95 %, percentile) for each key of ``scores``, reproducible: the
    same ``seed`` gives a key the same interval whatever ran before and whichever keys come with it. rliable 1.2's
    stratified bootstraps draw their resampling indices from NumPy's global generator (``np.random.choice`` in
    ``update_indices``; the ``random_state`` they take is not used for them), so the global generator is seeded
    here for each key and put back as it was afterwards."""
    if reps < 1:
        raise ValueError(f"reps (bootstrap replications) must be >= 1, got {reps}")
    rly, _ = _rliable()
    points, intervals = {}, {}
    saved = np.random.get_state()
    try:
        for key, value in scores.items():
            np.random.seed(seed)
            point, interval = rly.get_interval_estimates({key: value}, func, reps=reps)
            points[key], intervals[key] = point[key], interval[key]
    finally:
        np.random.set_state(saved)
    return points, intervals


def interval_of(
    points: dict[str, np.ndarray], intervals: dict[str, np.ndarray], key: str, *groups: np.ndarray, i: int = 0
) -> tuple[float, float, float]:
    """``(point, low, high)`` of statistic ``i`` of ``key`` from :func:`bootstrap`'s results; the interval is undefined
    (NaN) where a group has one seed: a bootstrap over one seed has nothing to resample, and its interval would
    be a point that reads as certainty."""
    point = float(np.ravel(points[key])[i])
    if min(len(group) for group in groups) < 2:
        return point, float("nan"), float("nan")
    return point, float(intervals[key][0, i]), float(intervals[key][1, i])


# rliable's metrics, computed the same way without scipy's per-call overhead: the bootstrap calls them once per
# replication (20,000 by default), where scipy's trim_mean and mannwhitneyu took ~85 % of a page's statistics time.
# tests/test_statistics.py checks them against rliable's.
def aggregate_iqm(scores: np.ndarray, axis: int | None = None) -> Any:
    """rliable's ``aggregate_iqm``: the 25 % trimmed mean of all the values (scipy's ``trim_mean``, axis None), or
    along ``axis``."""
    values = np.sort(np.asarray(scores, dtype=float), axis=axis)
    if axis is None:
        cut = int(0.25 * values.size)
        return float(np.mean(values[cut : values.size - cut]))
    n = values.shape[axis]
    cut = int(0.25 * n)
    return np.mean(np.take(values, np.arange(cut, n - cut), axis=axis), axis=axis)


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

    matrices = {name: check_scores(name, values)[:, None] for name, values in scores.items()}
    points, intervals = bootstrap(matrices, aggregates, reps, seed)
    return {
        name: {stat: interval_of(points, intervals, name, matrices[name], i=i) for i, stat in enumerate(("mean", "iqm"))}
        for name in matrices
    }


def _signed_pair(x: np.ndarray, y: np.ndarray, higher_is_better: bool) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """X and Y as rliable's (runs x 1) matrices, negated where lower is better, so that higher favours X."""
    sign = 1.0 if higher_is_better else -1.0
    return {"x,y": (sign * check_scores("x", x)[:, None], sign * check_scores("y", y)[:, None])}


def probability_of_improvement(
    x: np.ndarray, y: np.ndarray, higher_is_better: bool, reps: int, seed: int = 0
) -> tuple[float, float, float]:
    """P(a seed of X scores better than a seed of Y) with its 95 % stratified-bootstrap interval (rliable)."""
    pair = _signed_pair(x, y, higher_is_better)
    points, intervals = bootstrap(pair, probability_of_improvement_metric, reps, seed)
    return interval_of(points, intervals, "x,y", *pair["x,y"])


def advantage_interval(
    x: np.ndarray, y: np.ndarray, higher_is_better: bool, reps: int, seed: int = 0
) -> tuple[float, float, float]:
    """Mean of X minus mean of Y, signed so that positive favours X, with its 95 % bootstrap interval
    (rliable, seeds of X and Y resampled independently)."""
    pair = _signed_pair(x, y, higher_is_better)
    points, intervals = bootstrap(pair, lambda a, b: np.array([a.mean() - b.mean()]), reps, seed)
    return interval_of(points, intervals, "x,y", *pair["x,y"])


def compare(x: np.ndarray, y: np.ndarray, higher_is_better: bool, reps: int) -> dict[str, Any]:
    """X against Y: ``advantage`` (:func:`advantage_interval`), ``poi`` (:func:`probability_of_improvement`) and
    ``p`` (:func:`permutation_p_value`)."""
    return {
        "advantage": advantage_interval(x, y, higher_is_better, reps),
        "poi": probability_of_improvement(x, y, higher_is_better, reps),
        "p": permutation_p_value(x, y),
    }


def permutation_p_value(x: np.ndarray, y: np.ndarray, seed: int = 0, max_splits: int = 200_000) -> float:
    """Two-sided exact permutation test of mean(X) = mean(Y): the share of the ways to split the pooled seeds
    into groups of X's and Y's sizes whose difference of means is at least as large as the observed one (a
    20,000-split Monte Carlo estimate where there are more than ``max_splits`` ways). With 3 + 3 seeds there
    are 20 splits, so the smallest p is 0.10: every seed of one ahead of every seed of the other."""
    x, y = check_scores("x", x), check_scores("y", y)
    pooled, n = np.concatenate([x, y]), len(x)
    observed = abs(x.mean() - y.mean())
    if math.comb(len(pooled), n) <= max_splits:
        members = np.array(list(itertools.combinations(range(len(pooled)), n)))
    else:
        rng = np.random.default_rng(seed)
        members = np.argsort(rng.random((20_000, len(pooled))), axis=1)[:, :n]
    in_x = np.zeros((len(members), len(pooled)), dtype=bool)
    np.put_along_axis(in_x, members, True, axis=1)
    sums = in_x @ pooled
    diffs = np.abs(sums / n - (pooled.sum() - sums) / (len(pooled) - n))
    return float(np.mean(diffs >= observed - 1e-12 * max(1.0, observed)))


def iqm_curve(values: np.ndarray, reps: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IQM over seeds at every evaluation, with a 95 % bootstrap band; ``values`` (n_seeds, n_evaluations)."""

    def per_step(x: np.ndarray) -> np.ndarray:  # x: (n_seeds, 1, n_evaluations); aggregate_iqm of each step
        return aggregate_iqm(x[:, 0, :], axis=0)

    points, intervals = bootstrap({"c": np.asarray(values, float)[:, None, :]}, per_step, reps, seed)
    return points["c"], intervals["c"][0], intervals["c"][1]
