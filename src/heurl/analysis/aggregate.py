"""Aggregate scores over runs and tasks, with stratified-bootstrap confidence intervals.

These are the statistics of rliable 1.2.0 (Agarwal et al., 2021, "Deep RL at the Edge of the
Statistical Precipice"), rewritten in numpy: rliable is archived and its `arch` dependency pins old
pandas, and rliable calls the statistic once per resample in Python, which is slow at 50,000 resamples.
Point estimates equal rliable's; intervals match it up to Monte Carlo noise
(tests/test_aggregate_vs_rliable.py).

A score table is shaped ``(num_runs, num_tasks)``, as in rliable. Every statistic also accepts a stack of
tables, ``(..., num_runs, num_tasks)``, and returns one value per table: that is what lets the bootstrap
evaluate thousands of resamples in one call.
"""

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt
import scipy.stats

from heurl.errors import ConfigError

# A scalar for one table, an array for a stack of tables.
Estimate = np.float64 | np.ndarray

METHODS = ("percentile", "basic")

# Resampled scores held at once by the bootstrap (float64 values plus as many int64 indices: 16 MiB), so
# that memory stays bounded whatever `reps` is while each chunk is still large enough to vectorize well.
_SCORES_PER_CHUNK = 2**20


def mean(scores: npt.ArrayLike) -> Estimate:
    """Mean over tasks of the per-task mean score (rliable's ``aggregate_mean``).

    Easy to read but dominated by the tasks with the largest scores; prefer `iqm` for headline numbers.
    """
    table = _checked_scores(scores, "scores")
    return table.mean(axis=-2).mean(axis=-1)


def median(scores: npt.ArrayLike) -> Estimate:
    """Median over tasks of the per-task mean score (rliable's ``aggregate_median``).

    Robust to outlier tasks, but it ignores all tasks but one or two and so has wide intervals.
    """
    table = _checked_scores(scores, "scores")
    return np.median(table.mean(axis=-2), axis=-1)


def iqm(scores: npt.ArrayLike) -> Estimate:
    """Interquartile mean: the mean of the middle 50% of all run scores pooled over tasks.

    rliable's recommended aggregate: robust to outlier runs and tasks like the median, yet it uses half
    of the data, so its intervals are much narrower. Same trimming as ``scipy.stats.trim_mean(x, 0.25)``.
    """
    table = _checked_scores(scores, "scores")
    pooled = table.reshape(*table.shape[:-2], -1)
    return scipy.stats.trim_mean(pooled, proportiontocut=0.25, axis=-1)


def optimality_gap(scores: npt.ArrayLike, gamma: float = 1.0) -> Estimate:
    """How far the runs fall short of the target score `gamma`, on average (lower is better).

    Scores above `gamma` are clipped to it, so beating the target on one task cannot make up for missing
    it on another. With normalized scores, ``gamma=1`` means "as good as the reference".
    """
    table = _checked_scores(scores, "scores")
    if not np.isfinite(gamma):
        raise ConfigError("gamma", f"must be a finite score, got {gamma}")
    return gamma - np.minimum(table, gamma).mean(axis=(-2, -1))


def probability_of_improvement(scores_x: npt.ArrayLike, scores_y: npt.ArrayLike) -> Estimate:
    """P(X > Y): the chance that a run of X beats a run of Y on a task, averaged over tasks.

    Per task it is the Mann-Whitney U statistic over ``num_runs_x * num_runs_y``: each pair of runs
    counts 1 if X wins and 1/2 if they tie, so P(X > Y) + P(Y > X) = 1. It says how often X wins, not by
    how much, so one huge task cannot dominate it. The runs of X and Y need not be equally many.
    """
    x = _checked_scores(scores_x, "scores_x")
    y = _checked_scores(scores_y, "scores_y")
    if x.shape[-1] != y.shape[-1]:
        raise ConfigError("scores_y", f"has {y.shape[-1]} tasks but scores_x has {x.shape[-1]}",
                          "score both algorithms on the same tasks, in the same column order")
    runs_x, runs_y = x.shape[-2], y.shape[-2]
    batch = np.broadcast_shapes(x.shape[:-2], y.shape[:-2])
    pooled = np.concatenate([np.broadcast_to(x, (*batch, *x.shape[-2:])),
                             np.broadcast_to(y, (*batch, *y.shape[-2:]))], axis=-2)
    # The rank-sum form of U (midranks for ties) needs memory linear in the runs, where comparing every
    # pair of runs would need runs_x * runs_y per task and resample.
    ranks = scipy.stats.rankdata(pooled, axis=-2)
    wins = ranks[..., :runs_x, :].sum(axis=-2) - runs_x * (runs_x + 1) / 2
    return (wins / (runs_x * runs_y)).mean(axis=-1)


def fraction_above(scores: npt.ArrayLike, taus: npt.ArrayLike) -> np.ndarray:
    """For each threshold in `taus`, the fraction of all run scores (pooled over tasks) above it.

    This is the run-score distribution that rliable plots as a performance profile: unlike a single
    aggregate it shows the whole spread, so one can see where two algorithms' profiles cross. Returns
    an array shaped ``(..., len(taus))``.
    """
    table = _checked_scores(scores, "scores")
    thresholds = _checked_taus(taus)
    pooled = table.reshape(*table.shape[:-2], -1)
    # One threshold at a time keeps memory at one comparison per score instead of one per (score, tau).
    return np.stack([(pooled > tau).mean(axis=-1) for tau in thresholds], axis=-1)


def normalized_score(J: npt.ArrayLike, J_random: npt.ArrayLike, J_reference: npt.ArrayLike) -> Estimate:
    """Scores rescaled so that a random policy gets 0 and the reference (e.g. H-only) gets 1.

    Normalizing puts tasks with different return scales on one axis before they are pooled; `J_random`
    and `J_reference` broadcast against `J`, typically one value per task (the last axis).
    """
    values = np.asarray(J, dtype=float)
    random_values = np.asarray(J_random, dtype=float)
    reference_values = np.asarray(J_reference, dtype=float)
    for name, array in (("J", values), ("J_random", random_values), ("J_reference", reference_values)):
        if not np.all(np.isfinite(array)):
            raise ConfigError(name, "contains NaN or infinite values", "drop or fix the failed runs first")
    span = reference_values - random_values
    if np.any(span == 0):
        where = tuple(int(i) for i in np.argwhere(span == 0)[0])
        raise ConfigError("J_reference", f"equals J_random at index {where}, so the score cannot be "
                          "normalized", "pick a reference that differs from random on every task, "
                          "or drop the task")
    return (values - random_values) / span


def interval_estimates(
    score_dict: Mapping[str, npt.ArrayLike | Sequence[npt.ArrayLike]],
    func: Callable[..., npt.ArrayLike],
    *,
    reps: int = 50_000,
    confidence: float = 0.95,
    method: str = "percentile",
    task_bootstrap: bool = False,
    seed: int | np.random.Generator | None = 0,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Point estimates of `func` for each entry of `score_dict`, with stratified-bootstrap intervals.

    The arguments and results of rliable's ``get_interval_estimates`` (whose ``confidence_interval_size``
    is `confidence` here); the options are keyword-only because rliable orders them differently.

    A resample keeps every task and redraws, for each task separately, its runs with replacement: the
    intervals then describe what rerunning the seeds on the same tasks would give. With
    ``task_bootstrap=True`` the tasks are redrawn too, which adds the uncertainty of which tasks were
    chosen.

    An entry is either one score table or a list of tables, each ``(num_runs, num_tasks)``; the tables
    of a list are resampled independently of one another and passed to `func` together, as for
    ``probability_of_improvement(x, y)``.

    `func` must accept stacks of tables (``(reps, num_runs, num_tasks)``) and return one value or one row
    of values per table, as every statistic in this module does; combine several with
    ``lambda s: np.stack([iqm(s), mean(s)], axis=-1)``.

    Returns ``(points, intervals)``: ``points[key]`` is ``func`` on the scores themselves and
    ``intervals[key]`` stacks the lower and upper bounds, shaped ``(2, *points[key].shape)``.

    `method` is "percentile" (the bootstrap quantiles) or "basic" (those quantiles reflected about the
    point estimate). The default `seed` makes a report reproducible; pass None for fresh entropy. Entries
    are resampled in the order of `score_dict`, all from one generator.
    """
    if not isinstance(score_dict, Mapping) or not score_dict:
        raise ConfigError("score_dict", "must be a non-empty mapping from names to score tables")
    if isinstance(reps, bool) or not isinstance(reps, (int, np.integer)) or reps < 1:
        raise ConfigError("reps", f"must be a positive integer, got {reps!r}")
    if not 0 < confidence < 1:
        raise ConfigError("confidence", f"must lie strictly between 0 and 1, got {confidence!r}",
                          "e.g. 0.95 for 95% intervals")
    if method not in METHODS:
        raise ConfigError("method", f"must be one of {METHODS}, got {method!r}")
    rng = np.random.default_rng(seed)
    points: dict[str, np.ndarray] = {}
    intervals: dict[str, np.ndarray] = {}
    for key, entry in score_dict.items():
        tables = _checked_tables(entry, f"score_dict[{key!r}]")
        if task_bootstrap and len(tables) > 1:
            raise ConfigError("task_bootstrap", f"is not supported for score_dict[{key!r}], a list of tables "
                              "(rliable ignores it there)", "use task_bootstrap=False")
        point = np.asarray(func(*tables), dtype=float)
        distribution = _bootstrap_distribution(tables, func, point.shape, reps, task_bootstrap, rng)
        points[key] = point
        intervals[key] = _interval(distribution, point, confidence, method)
    return points, intervals


def performance_profile(
    score_dict: Mapping[str, npt.ArrayLike],
    taus: npt.ArrayLike,
    *,
    reps: int = 2000,
    confidence: float = 0.95,
    method: str = "percentile",
    task_bootstrap: bool = False,
    seed: int | np.random.Generator | None = 0,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """`fraction_above` at each of `taus` for each entry of `score_dict`, with bootstrap intervals.

    rliable's ``create_performance_profile`` with ``use_score_distribution=True``: profiles have shape
    ``(len(taus),)`` and their intervals ``(2, len(taus))``. See `interval_estimates` for the arguments.
    """
    thresholds = _checked_taus(taus)
    if isinstance(score_dict, Mapping):
        for key, entry in score_dict.items():
            if isinstance(entry, (list, tuple)):
                raise ConfigError(f"score_dict[{key!r}]", "must be one score table, not a list of tables")

    def profile(scores: np.ndarray) -> np.ndarray:
        return fraction_above(scores, thresholds)

    return interval_estimates(score_dict, profile, reps=reps, confidence=confidence, method=method,
                              task_bootstrap=task_bootstrap, seed=seed)


def _checked_scores(scores: npt.ArrayLike, field: str) -> np.ndarray:
    table = np.asarray(scores, dtype=float)
    if table.ndim < 2:
        raise ConfigError(field, f"must be shaped (num_runs, num_tasks), got shape {table.shape}",
                          "for a single task pass scores[:, None]")
    if table.size == 0:
        raise ConfigError(field, f"is empty (shape {table.shape})", "give at least one run of one task")
    if not np.all(np.isfinite(table)):
        raise ConfigError(field, "contains NaN or infinite scores", "drop or fix the failed runs first")
    return table


def _checked_tables(entry: npt.ArrayLike | Sequence[npt.ArrayLike], field: str) -> tuple[np.ndarray, ...]:
    """The score tables of one `score_dict` entry, each exactly 2-D, sharing their tasks."""
    named = ([(f"{field}[{i}]", table) for i, table in enumerate(entry)] if isinstance(entry, (list, tuple))
             else [(field, entry)])
    if not named:
        raise ConfigError(field, "is an empty list of score tables")
    tables = []
    for name, scores in named:
        table = _checked_scores(scores, name)
        if table.ndim != 2:
            raise ConfigError(name, f"must be shaped (num_runs, num_tasks), got shape {table.shape}")
        if tables and table.shape[1] != tables[0].shape[1]:
            raise ConfigError(name, f"has {table.shape[1]} tasks but {named[0][0]} has {tables[0].shape[1]}",
                              "score every table on the same tasks")
        tables.append(table)
    return tuple(tables)


def _checked_taus(taus: npt.ArrayLike) -> np.ndarray:
    thresholds = np.asarray(taus, dtype=float)
    if thresholds.ndim != 1 or thresholds.size == 0:
        raise ConfigError("taus", f"must be a non-empty 1-D list of thresholds, got shape {thresholds.shape}")
    if not np.all(np.isfinite(thresholds)):
        raise ConfigError("taus", "contains NaN or infinite thresholds")
    return thresholds


def _bootstrap_distribution(
    tables: tuple[np.ndarray, ...],
    func: Callable[..., npt.ArrayLike],
    point_shape: tuple[int, ...],
    reps: int,
    task_bootstrap: bool,
    rng: np.random.Generator,
) -> np.ndarray:
    """`func` on `reps` stratified resamples of `tables`, shaped ``(reps, *point_shape)``."""
    distribution = np.empty((reps, *point_shape))
    chunk = max(1, _SCORES_PER_CHUNK // sum(table.size for table in tables))
    for start in range(0, reps, chunk):
        count = min(chunk, reps - start)
        resamples = [_stratified_resamples(table, count, task_bootstrap, rng) for table in tables]
        values = np.asarray(func(*resamples), dtype=float)
        if values.shape != (count, *point_shape):
            raise ConfigError("func", f"returned shape {values.shape} for a stack of {count} resamples, "
                              f"expected {(count, *point_shape)}", "make it accept (reps, num_runs, "
                              "num_tasks) stacks and reduce only the last two axes, as iqm does")
        distribution[start:start + count] = values
    return distribution


def _stratified_resamples(table: np.ndarray, count: int, task_bootstrap: bool,
                          rng: np.random.Generator) -> np.ndarray:
    """`count` resampled copies of `table`, shaped ``(count, num_runs, num_tasks)``.

    Every cell draws its own run, so each task's runs are redrawn independently of the other tasks'
    (rliable's StratifiedBootstrap); with `task_bootstrap` each column also draws which task it copies.
    """
    num_runs, num_tasks = table.shape
    runs = rng.integers(num_runs, size=(count, num_runs, num_tasks))
    tasks = rng.integers(num_tasks, size=(count, 1, num_tasks)) if task_bootstrap else np.arange(num_tasks)
    return table[runs, tasks]


def _interval(distribution: np.ndarray, point: np.ndarray, confidence: float, method: str) -> np.ndarray:
    """Lower and upper bounds from the bootstrap distribution, as `arch`'s ``conf_int`` computes them."""
    alpha = (1 - confidence) / 2
    lower, upper = np.percentile(distribution, [100 * alpha, 100 * (1 - alpha)], axis=0)
    if method == "basic":
        return np.stack([2 * point - upper, 2 * point - lower])
    return np.stack([lower, upper])
