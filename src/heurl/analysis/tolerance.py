"""Where an algorithm becomes unstable and untenable: the operational definitions of errors.md §6.

Per run i, from its evaluation success rates S_i(t) at checkpoints t:

- learning time T_i: the first checkpoint with S_i(t) >= ``learned_at`` (never: infinite);
- final score F_i: the mean of S_i over the last ``final_fraction`` of checkpoints;
- the run succeeds if F_i >= ``run_success``;
- relapse rate: the fraction of checkpoints after T_i with S_i(t) < ``relapse_below``.

Per (algorithm, condition), over its seeds:

- **untenable** if fewer than ``untenable_below`` of the runs succeed (p_succ, with a bootstrap CI);
- **unstable** if untenable, or if any of (a) the median relapse rate >= ``unstable_relapse_rate``,
  (b) the mean interdecile range of S across seeds over the second half of training >=
  ``unstable_spread`` and >= ``unstable_spread_factor`` times that of e = 0, (c) relapse rates
  higher than at e = 0 by a one-sided Mann-Whitney U test at ``unstable_p_value``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.stats

from heurl.analysis import aggregate
from heurl.analysis.results import StudyResults
from heurl.study.config import AnalysisSpec
from heurl.study.plan import Condition

CSV_COLUMNS = ("algorithm", "error_rate", "success_prob", "ci_low", "ci_high", "unstable", "untenable")


@dataclass(frozen=True)
class RunScores:
    learning_time: np.ndarray  # [seeds] checkpoint index, inf if never learned
    final: np.ndarray  # [seeds]
    relapse_rate: np.ndarray  # [seeds], nan where the run never learned or learned at the last checkpoint
    spread: float  # mean interdecile range over the second half of training


@dataclass(frozen=True)
class ToleranceRow:
    task: str
    algorithm: str
    condition: str
    error_rate: float | None
    noise_rate: float
    noise_scale: float
    runs: int
    success_prob: float
    ci_low: float
    ci_high: float
    unstable: bool
    untenable: bool
    median_relapse_rate: float
    spread: float
    relapse_p_value: float
    median_learning_time_ratio: float  # median T(e) / median T(0), on checkpoints
    why_unstable: str

    def csv_row(self) -> dict:
        row = asdict(self)
        row["error_rate"] = "none" if self.error_rate is None else self.error_rate
        return row


def run_scores(success: np.ndarray, spec: AnalysisSpec) -> RunScores:
    """Scores of every seed from ``success`` shaped ``[seeds, checkpoints]``."""
    seeds, checkpoints = success.shape
    learned = success >= spec.learned_at
    learning_time = np.where(learned.any(1), learned.argmax(1), np.inf)
    n_final = max(1, math.ceil(spec.final_fraction * checkpoints))
    final = success[:, -n_final:].mean(1)
    relapse = np.full(seeds, np.nan)
    for i in range(seeds):
        if np.isfinite(learning_time[i]) and learning_time[i] < checkpoints - 1:
            after = success[i, int(learning_time[i]) + 1:]
            relapse[i] = np.mean(after < spec.relapse_below)
    second_half = success[:, checkpoints // 2:]
    deciles = np.quantile(second_half, [0.1, 0.9], axis=0)
    return RunScores(learning_time, final, relapse, float(np.mean(deciles[1] - deciles[0])))


def tolerance_table(results: StudyResults) -> list[ToleranceRow]:
    spec = results.study.analysis
    rows = []
    for task in results.tasks:
        for label in results.labels:
            scores: dict[Condition, RunScores] = {}
            for condition in results.conditions:
                success = results.series(label, condition, "eval/success_rate", task)
                if len(success):
                    scores[condition] = run_scores(success, spec)
            for condition, s in scores.items():
                reference = scores.get(results.reference_condition(condition))
                rows.append(_row(task, label, condition, s, reference, spec))
    return rows


def csv_columns(rows: list[ToleranceRow]) -> tuple[str, ...]:
    """The issue's columns; a suite of several tasks says which task each row is."""
    return (("task",) if len({r.task for r in rows}) > 1 else ()) + CSV_COLUMNS


def _row(task: str, label: str, condition: Condition, s: RunScores, reference: RunScores | None,
         spec: AnalysisSpec) -> ToleranceRow:
    succeeded = (s.final >= spec.run_success).astype(float)
    p_succ = float(succeeded.mean())
    if len(succeeded) > 1:
        _, intervals = aggregate.interval_estimates(
            {"p": succeeded[:, None]}, aggregate.mean, reps=spec.bootstrap_reps, confidence=spec.confidence)
        low, high = intervals["p"]
    else:
        low = high = p_succ
    untenable = p_succ < spec.untenable_below
    relapse = s.relapse_rate[np.isfinite(s.relapse_rate)]
    median_relapse = float(np.median(relapse)) if len(relapse) else float("nan")
    reasons = []
    if untenable:
        reasons.append("untenable")
    if len(relapse) and median_relapse >= spec.unstable_relapse_rate:
        reasons.append(f"(a) median relapse rate {median_relapse:.2f}")
    p_value = float("nan")
    if reference is not None and reference is not s:
        if s.spread >= spec.unstable_spread and s.spread >= spec.unstable_spread_factor * reference.spread:
            reasons.append(f"(b) interdecile range {s.spread:.2f} vs {reference.spread:.2f} at e=0")
        ref_relapse = reference.relapse_rate[np.isfinite(reference.relapse_rate)]
        if len(relapse) and len(ref_relapse) and not np.all(np.concatenate([relapse, ref_relapse]) == relapse[0]):
            p_value = float(scipy.stats.mannwhitneyu(relapse, ref_relapse, alternative="greater").pvalue)
            if p_value < spec.unstable_p_value:
                reasons.append(f"(c) relapses above e=0, p={p_value:.3f}")
    ratio = float("nan")
    if reference is not None:
        t, t0 = np.median(s.learning_time), np.median(reference.learning_time)
        ratio = float((t + 1) / (t0 + 1)) if np.isfinite(t0) else float("nan")
    return ToleranceRow(
        task=task, algorithm=label, condition=condition.label,
        error_rate=condition.error_rate if condition.uses_heuristic else None,
        noise_rate=condition.noise_rate, noise_scale=condition.noise_scale, runs=len(succeeded),
        success_prob=p_succ, ci_low=float(low), ci_high=float(high), unstable=bool(reasons), untenable=untenable,
        median_relapse_rate=median_relapse, spread=s.spread, relapse_p_value=p_value,
        median_learning_time_ratio=ratio, why_unstable="; ".join(reasons))


@dataclass(frozen=True)
class Thresholds:
    task: str
    algorithm: str
    first_unstable: float | None  # the smallest error rate labelled unstable (None: none was)
    first_untenable: float | None
    largest_stable: float | None  # the largest error rate below first_unstable that was tested


def thresholds(rows: list[ToleranceRow]) -> list[Thresholds]:
    """Table 1 of the paper, measured: where each algorithm first becomes unstable and untenable."""
    out = []
    for task, label in dict.fromkeys((r.task, r.algorithm) for r in rows):
        swept = sorted((r for r in rows if r.task == task and r.algorithm == label and r.error_rate is not None
                        and not r.noise_rate), key=lambda r: r.error_rate)
        unstable = next((r.error_rate for r in swept if r.unstable), None)
        untenable = next((r.error_rate for r in swept if r.untenable), None)
        stable = [r.error_rate for r in swept if unstable is None or r.error_rate < unstable]
        out.append(Thresholds(task, label, unstable, untenable, max(stable) if stable else None))
    return out
