"""How well each measure predicts the success measured once the assessed heuristics are trained.

Per algorithm and measure: Spearman's rho between the measure and the measured success over the
assessed heuristics (rows other than the study's own), with a percentile interval from resampling
the heuristics (``REPS`` resamples; a resample whose values are constant has no rho and is skipped).
A good measure of wrongness predicts *lower* success: its rho is negative (rank_correlation and
predicted success: positive).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.stats

from heurl.study.config import STUDY_LABEL

MEASURES = ("disagreement", "silent", "action_disagreement", "rank_correlation", "predicted_success")
REPS = 2000


def _rho(x: np.ndarray, y: np.ndarray) -> float:
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3 or np.ptp(x[keep]) == 0 or np.ptp(y[keep]) == 0:
        return float("nan")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return float(scipy.stats.spearmanr(x[keep], y[keep]).statistic)


def predictiveness(frame, confidence: float = 0.95, seed: int = 0):
    """A DataFrame ``algorithm, measure, rho, rho_low, rho_high, heuristics`` from an assessment table
    with measured columns (``heurl.assess(study, out)`` after the assessed heuristics were trained)."""
    import pandas as pd

    assessed = frame[frame.label != STUDY_LABEL]
    algorithms = [c.removeprefix("measured_success_") for c in frame.columns
                  if c.startswith("measured_success_") and not c.endswith(("_low", "_high"))]
    rng = np.random.default_rng(seed)
    rows = []
    for algorithm in algorithms:
        measured = assessed[f"measured_success_{algorithm}"].to_numpy(float)
        for measure in MEASURES:
            column = f"predicted_success_{algorithm}" if measure == "predicted_success" else measure
            if column not in assessed:
                continue
            x = assessed[column].to_numpy(float)
            draws = []
            for _ in range(REPS):
                pick = rng.integers(len(x), size=len(x))
                draws.append(_rho(x[pick], measured[pick]))
            draws = np.array(draws)
            draws = draws[np.isfinite(draws)]
            low, high = (np.quantile(draws, [(1 - confidence) / 2, (1 + confidence) / 2]) if len(draws)
                         else (float("nan"), float("nan")))
            rows.append(dict(algorithm=algorithm, measure=measure, rho=_rho(x, measured), rho_low=float(low),
                             rho_high=float(high), heuristics=int(np.isfinite(measured).sum())))
    return pd.DataFrame(rows)
