"""The statistics over seeds (rliable): intervals, probability of improvement, advantages, IQM curves."""

import numpy as np
import pytest

from bepal_envs import get_spec
from bepal_zoo.analysis import statistics


def test_statistics_come_from_rliable_with_the_metric_direction_respected():
    stats = statistics.interval_estimates({"a": np.array([1.0, 2.0, 3.0, 10.0])}, reps=500)["a"]
    assert stats["mean"][0] == pytest.approx(4.0) and stats["iqm"][0] == pytest.approx(2.5)  # the middle half
    low, high = stats["mean"][1:]
    assert 1.0 <= low < 4.0 < high <= 10.0
    fast, slow = np.array([18.0, 19.0, 20.0]), np.array([30.0, 31.0, 32.0])
    assert statistics.probability_of_improvement(fast, slow, higher_is_better=False, reps=500) == (1.0, 1.0, 1.0)
    assert statistics.probability_of_improvement(fast, slow, higher_is_better=True, reps=500)[0] == 0.0
    point, low, high = statistics.iqm_curve(np.array([[1.0, 5.0], [2.0, 6.0], [3.0, 7.0]]), reps=200)
    assert point.tolist() == [2.0, 6.0] and (low <= point).all() and (high >= point).all()


def test_intervals_depend_on_their_seed_alone_and_the_curve_is_rliables_iqm_per_step():
    from rliable import metrics

    values = np.random.default_rng(3).normal(20.0, 3.0, size=(5, 12))
    first = statistics.iqm_curve(values, reps=300, seed=1)
    np.random.seed(99)  # whatever ran before: rliable resamples with NumPy's global generator
    state = np.random.get_state()
    again = statistics.iqm_curve(values, reps=300, seed=1)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert np.array_equal(np.random.get_state()[1], state[1])  # the global generator is put back as it was
    assert not np.array_equal(first[1], statistics.iqm_curve(values, reps=300, seed=2)[1])

    def per_step(x):
        return np.array([metrics.aggregate_iqm(x[..., t]) for t in range(x.shape[-1])])

    points, intervals = statistics.bootstrap({"c": values[:, None, :]}, per_step, reps=300, seed=1)
    assert np.allclose(first[0], points["c"]) and np.allclose(first[1:], intervals["c"])
    scores = {"a": values[:, 0]}
    assert statistics.interval_estimates(scores, 300) == statistics.interval_estimates(scores, 300)


def test_advantage_comes_with_an_interval_signed_for_the_metric():
    fast, slow = np.array([18.0, 19.0, 20.0]), np.array([30.0, 31.0, 32.0])
    point, low, high = statistics.advantage_interval(fast, slow, higher_is_better=False, reps=500)
    assert point == pytest.approx(12.0) and 10.0 <= low < 12.0 < high <= 14.0
    assert statistics.advantage_interval(fast, slow, higher_is_better=True, reps=500)[0] == pytest.approx(-12.0)


def test_the_fast_metrics_are_rliables_and_give_its_intervals():
    from rliable import metrics

    rng = np.random.default_rng(0)
    for case in range(200):  # continuous values and many ties, 1-8 runs, 1-2 tasks
        shape_x, shape_y = (rng.integers(1, 9), 1 + case % 2), (rng.integers(1, 9), 1 + case % 2)
        x = rng.integers(0, 4, shape_x).astype(float) if case % 3 else rng.normal(size=shape_x)
        y = rng.integers(0, 4, shape_y).astype(float) if case % 3 else rng.normal(size=shape_y)
        assert statistics.aggregate_iqm(x) == pytest.approx(metrics.aggregate_iqm(x), abs=1e-12)
        assert statistics.probability_of_improvement_metric(x, y) == pytest.approx(
            metrics.probability_of_improvement(x, y), abs=1e-12
        )
    x, y = np.array([20.1, 23.5, 21.0, 22.2]), np.array([22.0, 21.5, 24.0])
    _, theirs = statistics.bootstrap({"x,y": (-x[:, None], -y[:, None])}, metrics.probability_of_improvement, 500, 3)
    ours = statistics.probability_of_improvement(x, y, higher_is_better=False, reps=500, seed=3)
    assert ours[1:] == tuple(theirs["x,y"][:, 0])
    _, theirs = statistics.bootstrap({"x": x[:, None]}, metrics.aggregate_iqm, 500, 3)
    assert statistics.interval_estimates({"x": x}, reps=500, seed=3)["x"]["iqm"][1:] == pytest.approx(tuple(theirs["x"]))


def test_the_permutation_test_is_exact_and_two_sided():
    from scipy.stats import permutation_test

    assert statistics.permutation_p_value([18.0, 19.0, 20.0], [30.0, 31.0, 32.0]) == pytest.approx(0.1)  # 2 of 20
    assert statistics.permutation_p_value([1.0, 2.0, 4.5], [4.0, 5.0, 6.0]) == pytest.approx(0.2)
    rng = np.random.default_rng(1)
    for n, m in ((3, 3), (4, 5), (2, 6)):
        x, y = rng.normal(size=n), rng.normal(0.8, size=m)

        def distance(a, b):
            return abs(a.mean() - b.mean())

        theirs = permutation_test((x, y), distance, permutation_type="independent", alternative="greater", n_resamples=np.inf)
        theirs = theirs.pvalue
        assert statistics.permutation_p_value(x, y) == pytest.approx(theirs)


def test_bad_scores_are_refused_and_one_seed_has_no_interval():
    for bad in ([], [1.0, float("nan")], [[1.0, 2.0]]):
        with pytest.raises(ValueError, match="scores of 'a' must be a non-empty list of finite numbers"):
            statistics.interval_estimates({"a": bad}, reps=100)
    with pytest.raises(ValueError, match=r"reps \(bootstrap replications\) must be >= 1, got 0"):
        statistics.interval_estimates({"a": [1.0, 2.0]}, reps=0)
    point, low, high = statistics.interval_estimates({"a": [20.0]}, reps=100)["a"]["iqm"]
    assert point == 20.0 and np.isnan(low) and np.isnan(high)
    advantage = statistics.advantage_interval(np.array([20.0]), np.array([30.0, 31.0]), False, reps=100)
    assert advantage[0] == pytest.approx(10.5) and np.isnan(advantage[1])
    together = statistics.interval_estimates({"a": [1.0, 5.0, 2.0], "b": [3.0, 9.0, 4.0, 8.0]}, reps=300, seed=4)
    assert together["b"] == statistics.interval_estimates({"b": [3.0, 9.0, 4.0, 8.0]}, reps=300, seed=4)["b"]


def test_counts_print_with_the_papers_two_decimals_and_rates_with_three():
    digits = {env: statistics.metric_digits(get_spec(env).game.score[0]) for env in ("pp", "rware", "tj-hard", "grf-3v1")}
    assert digits == {"pp": 2, "rware": 2, "tj-hard": 3, "grf-3v1": 3}
