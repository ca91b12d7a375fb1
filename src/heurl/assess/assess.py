"""``heurl.assess(study, out=None)``: every heuristic's measures, and where a stored study is given, its
predicted (and, once trained, measured) success per algorithm. ``heurl heuristic assess`` prints it.

One row per heuristic and task: the study's own heuristic (``label: study``) at each of its noise-free
error rates (``error_rate``), then each heuristic of the study's ``assess.heuristics`` (uncorrupted).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from heurl.assess.measures import Measures, exact_measures
from heurl.assess.policies import yardsticks
from heurl.assess.reference import optimal_reference
from heurl.assess.terms import model_terms
from heurl.assess.transitions import transition_model
from heurl.study.file.config import STUDY_LABEL, AssessSpec, StudyConfig, TaskSpec, heuristic_for, load_study
from heurl.study.planning.plan import (Condition, assessed_conditions, conditions, heuristic_params_for,
                                       task_of_condition)

COLUMNS = ("label", "disagreement", "disagreement_low", "disagreement_high", "silent", "action_disagreement",
           "rank_correlation", "route_disagreement", "route_disagreement_low", "route_disagreement_high",
           "heuristic_policy_value", "shaped_policy_value", "error_rate")


@dataclass(frozen=True)
class Assessed:
    """One heuristic under one condition, measured: a row of the table before placement."""

    task: str
    label: str
    condition: Condition
    measures: Measures
    low: float  # the disagreement's interval (exact mode: the value itself)
    high: float
    route_low: float  # route_disagreement's interval (exact mode: the value itself)
    route_high: float


def heuristic_conditions(study: StudyConfig) -> list[Condition]:
    """The study's own heuristic at each noise-free error rate, then each assessed heuristic."""
    own = [c for c in conditions(study) if c.uses_heuristic and not c.noise_rate]
    return own + assessed_conditions(study)


def label_of(condition: Condition) -> str:
    return condition.assessed or STUDY_LABEL


def _exact(study: StudyConfig, task: TaskSpec, spec: AssessSpec) -> list[Assessed]:
    config = study.algorithms[0].config  # the terms' gamma_shape where the heuristic leaves it to the learner
    envs, pending, planned = {}, {}, []  # envs once per observed flag; terms once per heuristic
    for condition in heuristic_conditions(study):
        run_task = task_of_condition(task, study, condition)
        if run_task.env.observed not in envs:
            envs[run_task.env.observed] = run_task.env.build()
        env = envs[run_task.env.observed]
        heuristic_params = heuristic_params_for(run_task, config, condition)
        key = (condition.assessed, float(heuristic_params.gamma_shape), float(heuristic_params.scale))
        if key not in pending:
            pending[key] = (run_task.env.observed, heuristic_for(run_task.heuristic, env, run_task.env,
                                                                 "heuristic"), heuristic_params)
        planned.append((condition, key))
    if not planned:  # a study without heuristic conditions (e.g. only its no-heuristic baseline)
        return []
    model = transition_model(next(iter(envs.values())), task.name)
    reference = optimal_reference(model, spec.reference.gamma)
    sticks = yardsticks(model, reference, spec.reference.gamma)
    terms = {}
    for observed, env in envs.items():  # one compiled program per environment
        keys = [k for k, (o, _, _) in pending.items() if o == observed]
        terms.update(zip(keys, model_terms([pending[k][1:] for k in keys], env, model)))
    rows = []
    for condition, key in planned:
        m = exact_measures(model, reference, terms[key], condition.error_rate, spec.reference.gamma, sticks)
        rows.append(Assessed(task.name, label_of(condition), condition, m, m.disagreement, m.disagreement,
                             m.route_disagreement, m.route_disagreement))
    return rows


def measured_rows(study: StudyConfig, results=None) -> list[Assessed]:
    """The measures of every heuristic of ``study`` on every task (no placement); ``results``: the loaded
    ``StudyResults`` of a stored study, whose runs a learned reference reads."""
    spec = study.assess or AssessSpec()
    if spec.reference.name == "optimal":
        return [row for task in study.tasks for row in _exact(study, task, spec)]
    from heurl.assess.learned import learned_assessment, learned_references

    references = learned_references(study, spec, results)  # every task's, before any is measured
    return [row for task in study.tasks
            for row in learned_assessment(study, task, spec, references[task.name])]


def _placement(study: StudyConfig, rows: list[Assessed], results) -> list[dict]:
    """Per row, ``predicted_success_<label>`` (+ ``_low``, ``_high``) on the curves of the stored study
    (``results``, its ``StudyResults``), the algorithm predicted to tolerate it best, and the measured
    success where the stored study trained it."""
    from heurl.assess.placement import measured_success, predicted_success, tolerance_curves  # scipy.stats

    # the stored study on the rows' tasks, its own heuristic measured against the rows' reference
    tasks = tuple(t for t in results.study.tasks if t.name in {r.task for r in rows})
    reference = AssessSpec((study.assess or AssessSpec()).reference)
    stored = dataclasses.replace(results.study, tasks=tasks, assess=reference)
    if stored == dataclasses.replace(study, assess=stored.assess):
        stored_rows = rows  # the same own heuristic and error rates: the curves' points are among the rows
    else:
        stored_rows = measured_rows(stored, results)
    analysis = results.study.analysis
    extra = []
    for row in rows:
        at = {r.condition.error_rate: r.measures.disagreement for r in stored_rows
              if r.task == row.task and not r.condition.assessed}
        columns, best = {}, []
        for curve in tolerance_curves(results, row.task, at):
            p = predicted_success(curve, row.measures.disagreement, analysis.bootstrap_reps,
                                  analysis.confidence)
            columns.update({f"predicted_success_{curve.algorithm}": p.value,
                            f"predicted_success_{curve.algorithm}_low": p.low,
                            f"predicted_success_{curve.algorithm}_high": p.high})
            best.append((p.value, curve.algorithm))
        top = max((v for v, _ in best if np.isfinite(v)), default=None)
        columns["predicted_best"] = "" if top is None else ", ".join(a for v, a in best if v == top)
        for label in results.labels:
            m = measured_success(results, row.task, label, row.condition, analysis.bootstrap_reps,
                                 analysis.confidence)
            if m is not None:
                columns.update({f"measured_success_{label}": m.value, f"measured_success_{label}_low": m.low,
                                f"measured_success_{label}_high": m.high})
        extra.append(columns)
    return extra


def assess(study, out: str | Path | None = None):
    """The assessment table of ``study`` (a StudyConfig or a study file's path) as a pandas DataFrame;
    with ``out``, a stored study's result folder, the predicted and measured success columns too."""
    if not isinstance(study, StudyConfig):
        study = load_study(study)
    return assessment(study, None if out is None else stored_results(out))


def stored_results(out: str | Path):
    """The ``StudyResults`` of the result folder ``out``, loaded once for everything that reads them."""
    from heurl.arguments import result_folder
    from heurl.study.storage.results import StudyResults
    from heurl.study.storage.store import STUDY_FILE

    return StudyResults.load(result_folder(str(out), STUDY_FILE))


def assessment(study: StudyConfig, results=None):
    """``assess``'s table, placed on the stored study whose ``StudyResults`` are ``results`` (None: the
    measures only)."""
    import pandas as pd

    rows = measured_rows(study, results)
    placed = _placement(study, rows, results) if results is not None else [{} for _ in rows]
    several = len(study.tasks) > 1
    table = []
    for row, extra in zip(rows, placed):
        m = row.measures
        values = (row.label, m.disagreement, row.low, row.high, m.silent, m.action_disagreement,
                  m.rank_correlation, m.route_disagreement, row.route_low, row.route_high,
                  m.heuristic_policy_value, m.shaped_policy_value, row.condition.error_rate)
        table.append({**dict(zip(COLUMNS, values)), **({"task": row.task} if several else {}), **extra})
    return pd.DataFrame(table)
