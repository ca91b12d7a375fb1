"""How well each measure predicts the success measured once the assessed heuristics are trained.

Per algorithm and measure: Spearman's rho between the measure and the measured success over the
assessed heuristics (rows other than the study's own, those with stored runs), with a percentile
interval from ``REPS`` resamples of the heuristics and, within each drawn heuristic, of its seeds (the
measured success of a resample is the share of its resampled seeds that succeed), so that a rho resting
on a few lucky seeds gets a wide interval. A resample whose values are constant has no rho and is
skipped. A good measure of wrongness predicts *lower* success: its rho is negative (rank_correlation,
the policy values and predicted success: positive).

``heurl heuristic assess STUDY --out DIR`` prints the table under the assessment once DIR holds the
assessed heuristics' runs; the report shows it in "Your heuristics on the tolerance curves".
"""

from __future__ import annotations

import numpy as np

from heurl.assess.measures import spearman
from heurl.study.file.config import STUDY_LABEL

MEASURES = ("disagreement", "silent", "action_disagreement", "rank_correlation", "route_disagreement",
            "heuristic_policy_value", "shaped_policy_value", "predicted_success")
REPS = 2000


def _rho(x: np.ndarray, y: np.ndarray) -> float:
    keep = np.isfinite(x) & np.isfinite(y)
    return spearman(x[keep], y[keep]) if keep.sum() >= 3 else float("nan")


def algorithms_measured(frame) -> list[str]:
    return [c.removeprefix("measured_success_") for c in frame.columns
            if c.startswith("measured_success_") and not c.endswith(("_low", "_high"))]


def seed_successes(frame, results) -> dict[str, list[np.ndarray]]:
    """Per algorithm label, for each assessed row of ``frame`` (an assessment of the study whose stored
    ``StudyResults`` are ``results``): 1.0 for each of its stored seeds whose run succeeds, else 0.0
    (empty: none stored)."""
    from heurl.assess.placement import run_successes
    from heurl.study.planning.plan import Condition

    assessed = frame[frame.label != STUDY_LABEL]
    tasks = assessed["task"] if "task" in assessed else [results.study.tasks[0].name] * len(assessed)
    found = {}
    for algorithm in algorithms_measured(frame):
        found[algorithm] = []
        for label, task in zip(assessed.label, tasks):
            success = results.series(algorithm, Condition(True, assessed=label), "eval/success_rate", task)
            found[algorithm].append(run_successes(results, success) if len(success) else np.empty(0))
    return found


def predictiveness(frame, successes: dict[str, list[np.ndarray]] | None = None, confidence: float = 0.95,
                   seed: int = 0):
    """A DataFrame ``algorithm, measure, rho, rho_low, rho_high, heuristics`` from an assessment table
    with measured columns (``heurl.assess(study, out)`` after the assessed heuristics were trained).
    ``successes`` (``seed_successes``): each assessed heuristic's seeds, resampled too; without it the
    interval resamples the heuristics only, their measured success held fixed."""
    import pandas as pd

    assessed = frame[frame.label != STUDY_LABEL]
    rng = np.random.default_rng(seed)
    rows = []
    for algorithm in algorithms_measured(frame):
        measured = assessed[f"measured_success_{algorithm}"].to_numpy(float)
        if not np.isfinite(measured).any():
            continue
        columns = {m: (f"predicted_success_{algorithm}" if m == "predicted_success" else m) for m in MEASURES}
        values = {m: assessed[c].to_numpy(float) for m, c in columns.items() if c in assessed}
        seeds = None if successes is None else successes[algorithm]
        draws = {m: [] for m in values}
        n = len(measured)
        for _ in range(REPS):
            pick = rng.integers(n, size=n)
            if seeds is None:
                y = measured[pick]
            else:
                y = np.array([rng.choice(seeds[i], len(seeds[i])).mean() if len(seeds[i]) else np.nan
                              for i in pick])
            for m, x in values.items():
                draws[m].append(_rho(x[pick], y))
        for m, x in values.items():
            d = np.array(draws[m])
            d = d[np.isfinite(d)]
            low, high = (np.quantile(d, [(1 - confidence) / 2, (1 + confidence) / 2]) if len(d)
                         else (float("nan"), float("nan")))
            rows.append(dict(algorithm=algorithm, measure=m, rho=_rho(x, measured),
                             rho_low=float(low), rho_high=float(high),
                             heuristics=int(np.isfinite(measured).sum())))
    return pd.DataFrame(rows, columns=["algorithm", "measure", "rho", "rho_low", "rho_high", "heuristics"])


def prediction_quality(frame, out, confidence: float | None = None):
    """``predictiveness`` of ``frame`` (``heurl.assess(study, out)``), its heuristics' seeds resampled.
    ``out``: the result folder, or its ``StudyResults`` where the caller has them loaded already;
    ``confidence``: the interval's (default: the stored study's ``analysis.confidence``)."""
    from heurl.study.storage.results import StudyResults

    results = out if isinstance(out, StudyResults) else StudyResults.load(out)
    confidence = results.study.analysis.confidence if confidence is None else confidence
    return predictiveness(frame, seed_successes(frame, results), confidence)
