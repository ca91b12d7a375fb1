"""heurl.analysis.aggregate against rliable 1.2.0, the implementation it replaces, and its own invariants.

Point estimates must equal rliable's to float precision. Intervals cannot be equal draw for draw (rliable
resamples with `arch` and numpy's global RandomState, we with a Generator), so each bound is compared
within the Monte Carlo error of two independent bootstraps:

* A bound is the 2.5% (or 97.5%) quantile of `reps` bootstrap values. For a roughly normal bootstrap
  distribution of sd s its sampling sd is sqrt(p(1 - p) / reps) / (phi(z) / s) with p = 0.025, z = 1.96;
  as a share of the interval width w = 2 z s that is 0.68 w / sqrt(reps). Two independent bootstraps
  therefore differ by sd 0.68 w sqrt(1/reps_rliable + 1/reps_ours), and we allow five of those sds.
* Statistics of tied scores take values on a lattice, and a quantile can land on either of two
  neighbouring lattice points; each case names its lattice spacing (`step`) and we allow one more step.

With rliable at 5000 reps and ours at 50000 that is about 0.05 w for continuous scores: loose enough never
to fail by chance (five sds, fixed seeds), tight enough to catch a wrong confidence level (a 90% interval
moves each bound by about 0.08 w) or resampling that ignores the tasks (the correlated case below).
"""

import math

import numpy as np
import pytest
import scipy.stats

pytest.importorskip("rliable")
from rliable import library as rly
from rliable import metrics

from heurl.analysis import aggregate as agg
from heurl.errors import ConfigError

REPS_RLIABLE = 5000  # rliable evaluates the statistic once per resample in Python: about 0.2 ms each
REPS_OURS = 50_000


def _tables() -> dict[str, tuple[np.ndarray, float]]:
    """Score tables (num_runs, num_tasks) with the lattice spacing of their coarsest statistic."""
    rng = np.random.default_rng(20240)
    runs = np.arange(9)[:, None]
    return {
        "uniform": (rng.random((10, 5)), 0.0),
        # Tasks on very different scales: pooling runs across tasks would be visibly wrong.
        "heterogeneous": (rng.normal([0.0, 1.0, 5.0, -2.0, 0.3], [0.1, 1.0, 3.0, 0.5, 0.01], (8, 5)), 0.0),
        # Integer scores 0..3 over 7 runs x 4 tasks: IQM and median move in steps of 1/14.
        "ties": (rng.integers(0, 4, (7, 4)).astype(float), 1 / 14),
        "single_task": (rng.normal(size=(12, 1)), 0.0),
        # Each run is equally good or bad on every task, so resampling whole runs (rows) instead of each
        # task's runs separately would give far wider intervals.
        "correlated": (runs / 9 + 0.01 * rng.random((9, 6)), 0.0),
        "heavy_tailed": (rng.lognormal(0.0, 1.5, (6, 10)), 0.0),
        "constant": (np.full((5, 3), 0.7), 0.0),
        "single_run": (rng.random((1, 6)), 0.0),
    }


TABLES = _tables()


def _pairs() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(7)
    x = rng.random((10, 5))
    ties = rng.integers(0, 3, (6, 4)).astype(float)
    return {
        "unequal_runs": (x, rng.random((8, 5)) + 0.1),
        "ties": (ties, rng.integers(0, 3, (5, 4)).astype(float)),
        "identical": (x, x),
        # Same runs in another order: rliable's array_equal shortcut does not fire, the U statistic must.
        "permuted": (x, x[::-1]),
        "single_task": (rng.normal(size=(12, 1)), rng.normal(0.5, 1.0, (9, 1))),
        "dominates": (x + 2.0, x),
        "all_tied": (np.ones((4, 3)), np.ones((6, 3))),
    }


PAIRS = _pairs()


def rliable_aggregates(scores: np.ndarray) -> np.ndarray:
    return np.array([metrics.aggregate_median(scores), metrics.aggregate_iqm(scores),
                     metrics.aggregate_mean(scores), metrics.aggregate_optimality_gap(scores)])


def our_aggregates(scores: np.ndarray) -> np.ndarray:
    return np.stack([agg.median(scores), agg.iqm(scores), agg.mean(scores), agg.optimality_gap(scores)],
                    axis=-1)


# rliable's IQM (scipy's trim_mean) takes 0.15 ms of its 0.2 ms a resample; the tests of bootstrap options
# leave it out, since they check the resampling, and the median is the statistic most sensitive to it.
def rliable_aggregates_but_iqm(scores: np.ndarray) -> np.ndarray:
    return np.array([metrics.aggregate_median(scores), metrics.aggregate_mean(scores),
                     metrics.aggregate_optimality_gap(scores)])


def our_aggregates_but_iqm(scores: np.ndarray) -> np.ndarray:
    return np.stack([agg.median(scores), agg.mean(scores), agg.optimality_gap(scores)], axis=-1)


@pytest.fixture
def seeded_global_rng():
    """rliable ignores its `random_state` and draws from numpy's global RandomState, so seed that."""
    state = np.random.get_state()
    np.random.seed(12345)
    yield
    np.random.set_state(state)


def assert_intervals_close(ours: np.ndarray, reference: np.ndarray, reps_reference: int, step: float):
    width = np.maximum(ours[1] - ours[0], reference[1] - reference[0])
    sd = 0.68 * width * math.sqrt(1 / reps_reference + 1 / REPS_OURS)
    assert np.all(np.abs(ours - reference) <= 5 * sd + step + 1e-9), (ours, reference, 5 * sd + step)


# --- point estimates --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", TABLES)
def test_aggregates_equal_rliable(name):
    scores, _ = TABLES[name]
    np.testing.assert_allclose(our_aggregates(scores), rliable_aggregates(scores), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(agg.optimality_gap(scores, gamma=0.5),
                               metrics.aggregate_optimality_gap(scores, gamma=0.5), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", PAIRS)
def test_probability_of_improvement_equals_rliable(name):
    x, y = PAIRS[name]
    assert agg.probability_of_improvement(x, y) == pytest.approx(metrics.probability_of_improvement(x, y),
                                                                 abs=1e-12)
    assert agg.probability_of_improvement(y, x) == pytest.approx(metrics.probability_of_improvement(y, x),
                                                                 abs=1e-12)


@pytest.mark.parametrize("name", ["uniform", "ties", "single_task", "constant"])
def test_performance_profile_points_equal_rliable(name, seeded_global_rng):
    scores, _ = TABLES[name]
    # Thresholds equal to some scores check that a score at tau does not count as above it.
    taus = np.concatenate([np.linspace(scores.min() - 0.1, scores.max() + 0.1, 15), np.unique(scores)[:5]])
    reference, _ = rly.create_performance_profile({name: scores}, taus, reps=10)
    ours, _ = agg.performance_profile({name: scores}, taus, reps=10)
    np.testing.assert_array_equal(ours[name], reference[name])


# --- interval estimates -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", TABLES)
def test_percentile_intervals_match_rliable(name, seeded_global_rng):
    scores, step = TABLES[name]
    # When each task's runs all score the same, every resample is the table itself: few reps will do.
    reps_reference = 200 if np.all(scores == scores[0]) else REPS_RLIABLE
    ref_points, ref_intervals = rly.get_interval_estimates({name: scores}, rliable_aggregates,
                                                           reps=reps_reference)
    points, intervals = agg.interval_estimates({name: scores}, our_aggregates, reps=REPS_OURS, seed=1)
    np.testing.assert_allclose(points[name], ref_points[name], rtol=1e-12, atol=1e-12)
    assert intervals[name].shape == ref_intervals[name].shape == (2, 4)
    assert_intervals_close(intervals[name], ref_intervals[name], reps_reference, step)


@pytest.mark.parametrize("name, method, task_bootstrap",
                         [("heterogeneous", "basic", False), ("heterogeneous", "percentile", True),
                          ("ties", "basic", True)])
def test_other_interval_options_match_rliable(name, method, task_bootstrap, seeded_global_rng):
    scores, step = TABLES[name]
    _, reference = rly.get_interval_estimates({name: scores}, rliable_aggregates_but_iqm, method=method,
                                              task_bootstrap=task_bootstrap, reps=REPS_RLIABLE)
    _, ours = agg.interval_estimates({name: scores}, our_aggregates_but_iqm, method=method,
                                     task_bootstrap=task_bootstrap, reps=REPS_OURS, seed=2)
    assert_intervals_close(ours[name], reference[name], REPS_RLIABLE, step)


@pytest.mark.parametrize("name", ["unequal_runs", "ties", "single_task"])
def test_probability_of_improvement_intervals_match_rliable(name, seeded_global_rng):
    x, y = PAIRS[name]
    # rliable's own statistic costs ~1 ms a resample (one scipy test per task); its point estimate equals
    # ours (tested above), so inside its bootstrap we use ours and compare the resampling alone.
    _, reference = rly.get_interval_estimates({name: [x, y]}, agg.probability_of_improvement,
                                              reps=REPS_RLIABLE)
    _, ours = agg.interval_estimates({name: [x, y]}, agg.probability_of_improvement, reps=REPS_OURS, seed=3)
    step = 1 / (2 * len(x) * len(y) * x.shape[1])
    assert_intervals_close(ours[name], reference[name][:, 0], REPS_RLIABLE, step)


@pytest.mark.parametrize("name", ["uniform", "correlated"])
def test_performance_profile_intervals_match_rliable(name, seeded_global_rng):
    scores, _ = TABLES[name]
    taus = np.linspace(scores.min(), scores.max(), 11)
    _, reference = rly.create_performance_profile({name: scores}, taus, reps=2000)
    _, ours = agg.performance_profile({name: scores}, taus, reps=REPS_OURS, seed=4)
    assert ours[name].shape == (2, len(taus))
    assert_intervals_close(ours[name], reference[name], 2000, step=1 / scores.size)


# --- invariants ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", TABLES)
def test_statistics_of_a_stack_are_the_statistics_of_each_table(name):
    # The bootstrap relies on this: it evaluates a statistic on a whole stack of resamples at once.
    scores, _ = TABLES[name]
    rng = np.random.default_rng(5)
    stack = scores[rng.integers(len(scores), size=(6, *scores.shape)), np.arange(scores.shape[1])]
    y = stack[::-1, :3]
    taus = [0.2, 0.5]
    np.testing.assert_allclose(our_aggregates(stack), [our_aggregates(table) for table in stack],
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(agg.probability_of_improvement(stack, y),
                               [agg.probability_of_improvement(a, b) for a, b in zip(stack, y, strict=True)],
                               atol=1e-12)
    np.testing.assert_array_equal(agg.fraction_above(stack, taus),
                                  [agg.fraction_above(table, taus) for table in stack])


@pytest.mark.parametrize("name", PAIRS)
def test_probability_of_improvement_is_antisymmetric(name):
    x, y = PAIRS[name]
    assert agg.probability_of_improvement(x, x) == 0.5
    assert agg.probability_of_improvement(x, y) + agg.probability_of_improvement(y, x) == pytest.approx(1.0)


def test_probability_of_improvement_counts_ties_as_half():
    x = np.array([[1.0], [2.0]])
    y = np.array([[1.0], [0.0], [3.0]])
    # Pairs (x, y): (1,1) tie, (1,0) win, (1,3) loss, (2,1) win, (2,0) win, (2,3) loss.
    assert agg.probability_of_improvement(x, y) == pytest.approx(3.5 / 6)
    assert agg.probability_of_improvement(PAIRS["dominates"][0], PAIRS["dominates"][1]) == 1.0


def test_iqm_trims_a_quarter_from_each_end():
    assert agg.iqm(np.full((4, 3), -2.5)) == -2.5
    scores = np.array([[100.0, 1.0], [3.0, 2.0], [-50.0, 4.0], [5.0, 6.0]])
    assert agg.iqm(scores) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))


def test_percentile_intervals_of_a_mean_of_coin_flips_are_binomial_quantiles():
    # Two runs scoring 0 and 1 on each of 20 tasks: a stratified resample's mean is Binomial(40, 1/2)/40,
    # while resampling whole runs would give only 0, 1/2 or 1.
    scores = np.tile([[0.0], [1.0]], (1, 20))
    _, intervals = agg.interval_estimates({"coins": scores}, agg.mean, reps=20_000, seed=6)
    expected = scipy.stats.binom.ppf([0.025, 0.975], 40, 0.5) / 40
    np.testing.assert_allclose(intervals["coins"], expected, atol=1 / 40 + 1e-12)


@pytest.mark.parametrize("name", ["uniform", "heterogeneous", "heavy_tailed", "single_task"])
def test_intervals_contain_the_point_estimate(name):
    scores, _ = TABLES[name]
    for method in agg.METHODS:
        points, intervals = agg.interval_estimates({name: scores}, our_aggregates, reps=2000, method=method)
        assert np.all(intervals[name][0] <= points[name]) and np.all(points[name] <= intervals[name][1])


def test_basic_intervals_reflect_percentile_intervals_about_the_point():
    scores, _ = TABLES["heavy_tailed"]
    points, percentile = agg.interval_estimates({"a": scores}, agg.iqm, reps=3000, seed=8)
    _, basic = agg.interval_estimates({"a": scores}, agg.iqm, reps=3000, method="basic", seed=8)
    np.testing.assert_allclose(basic["a"], 2 * points["a"] - percentile["a"][::-1], rtol=1e-12)


def test_intervals_are_deterministic_for_a_seed():
    score_dict = {"a": TABLES["uniform"][0], "pair": list(PAIRS["unequal_runs"])}

    def func(*tables):
        return agg.probability_of_improvement(*tables) if len(tables) == 2 else agg.iqm(tables[0])

    first = agg.interval_estimates(score_dict, func, reps=3000, seed=9)
    again = agg.interval_estimates(score_dict, func, reps=3000, seed=np.random.default_rng(9))
    other = agg.interval_estimates(score_dict, func, reps=3000, seed=10)
    for key in score_dict:
        np.testing.assert_array_equal(first[1][key], again[1][key])
        assert not np.array_equal(first[1][key], other[1][key])


def test_bootstrap_evaluates_all_reps_in_bounded_chunks(monkeypatch):
    scores, _ = TABLES["uniform"]
    monkeypatch.setattr(agg, "_SCORES_PER_CHUNK", 7 * scores.size)
    stack_sizes = []

    def recording_mean(stack):
        if stack.ndim == 3:
            stack_sizes.append(len(stack))
        return agg.mean(stack)

    agg.interval_estimates({"a": scores}, recording_mean, reps=100)
    assert sum(stack_sizes) == 100 and max(stack_sizes) == 7


def test_normalized_score_maps_random_to_zero_and_reference_to_one():
    random_returns = np.array([0.0, -10.0, 2.0])
    reference_returns = np.array([1.0, 10.0, 4.0])
    returns = np.stack([random_returns, reference_returns, [0.5, 0.0, 5.0]])
    np.testing.assert_allclose(agg.normalized_score(returns, random_returns, reference_returns),
                               [[0, 0, 0], [1, 1, 1], [0.5, 0.5, 1.5]])


# --- bad input -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("scores, problem", [
    (np.array([[1.0, np.nan]]), "NaN"),
    (np.array([1.0, 2.0]), "shape"),
    (np.zeros((0, 3)), "empty"),
    (np.zeros((3, 0)), "empty"),
])
def test_bad_scores_are_config_errors(scores, problem):
    for statistic in (agg.mean, agg.median, agg.iqm, agg.optimality_gap):
        with pytest.raises(ConfigError, match=problem) as error:
            statistic(scores)
        assert error.value.field == "scores"
    with pytest.raises(ConfigError, match=problem) as error:
        agg.interval_estimates({"algo": scores}, agg.iqm, reps=10)
    assert error.value.field == "score_dict['algo']"


@pytest.mark.parametrize("options, field", [
    ({"confidence": 0.0}, "confidence"),
    ({"confidence": 1.0}, "confidence"),
    ({"confidence": 95}, "confidence"),
    ({"confidence": float("nan")}, "confidence"),
    ({"reps": 0}, "reps"),
    ({"reps": 2.5}, "reps"),
    ({"method": "bca"}, "method"),
])
def test_bad_bootstrap_options_are_config_errors(options, field):
    with pytest.raises(ConfigError) as error:
        agg.interval_estimates({"a": TABLES["uniform"][0]}, agg.iqm, **{"reps": 10, **options})
    assert error.value.field == field


def test_bad_score_dicts_and_funcs_are_config_errors():
    x, y = PAIRS["unequal_runs"]
    with pytest.raises(ConfigError, match="non-empty mapping"):
        agg.interval_estimates({}, agg.iqm)
    with pytest.raises(ConfigError, match="tasks") as error:
        agg.interval_estimates({"pair": [x, y[:, :3]]}, agg.probability_of_improvement, reps=10)
    assert error.value.field == "score_dict['pair'][1]"
    with pytest.raises(ConfigError) as error:
        agg.interval_estimates({"pair": [x, y]}, agg.probability_of_improvement, reps=10, task_bootstrap=True)
    assert error.value.field == "task_bootstrap"
    with pytest.raises(ConfigError) as error:
        agg.interval_estimates({"a": x}, lambda scores: np.mean(scores), reps=10)
    assert error.value.field == "func"
    with pytest.raises(ConfigError) as error:
        agg.performance_profile({"pair": [x, y]}, [0.5], reps=10)
    assert error.value.field == "score_dict['pair']"
    with pytest.raises(ConfigError) as error:
        agg.performance_profile({"a": x}, [0.5, np.nan], reps=10)
    assert error.value.field == "taus"
    with pytest.raises(ConfigError) as error:
        agg.probability_of_improvement(x, y[:, :2])
    assert error.value.field == "scores_y"


def test_normalized_score_rejects_a_reference_equal_to_random():
    with pytest.raises(ConfigError, match=r"equals J_random at index \(1,\)") as error:
        agg.normalized_score(np.ones((3, 2)), [0.0, 1.0], [1.0, 1.0])
    assert error.value.field == "J_reference"
