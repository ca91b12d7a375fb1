"""``heurl study report DIR``: the tolerance table, route statistics and figures as ``DIR/report.md``."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from heurl.analysis.figures import learning_curves, visit_heatmaps
from heurl.analysis.results import StudyResults
from heurl.analysis.tolerance import CSV_COLUMNS, ToleranceRow, thresholds, tolerance_table
from heurl.envs.frozen_lake import FrozenLake
from heurl.study.store import ResultStore

# Table 1 of "Navigating Errors" as printed: (unstable above, untenable from about).
PAPER_TABLE_1 = {"qlearning": (0.35, 0.4), "dqn": (0.1, 0.3), "sac": (0.2, 0.3), "ppo": (0.3, 0.4)}


def _csv(rows: list[dict], columns) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _fmt(value, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "-" if np.isnan(value) else ("inf" if np.isinf(value) else f"{value:.{digits}f}")
    return str(value)


def _table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def route_rows(results: StudyResults) -> list[list]:
    """At the final evaluation: success, route shares and episode length, averaged over seeds."""
    rows = []
    for label in results.labels:
        for condition in results.conditions:
            success = results.series(label, condition, "eval/success_rate")
            if not len(success):
                continue
            heuristic = results.series(label, condition, "eval/route_heuristic")[:, -1]
            other = results.series(label, condition, "eval/route_other")[:, -1]
            length = results.series(label, condition, "eval/length")[:, -1]
            solved = success[:, -1] == 1.0
            rows.append([label, condition.label, len(success), float(success[:, -1].mean()),
                         float(heuristic.mean()), float(other.mean()),
                         float(np.median(length[solved])) if solved.any() else None])
    return rows


def write_report(directory: str | Path) -> Path:
    directory = Path(directory)
    results = StudyResults.load(directory)
    store = ResultStore(directory)
    figures = directory / "figures"
    rows = tolerance_table(results)
    store.write_text("tolerance.csv", _csv([r.csv_row() for r in rows], CSV_COLUMNS))
    store.write_text("tolerance_details.csv", _csv([r.csv_row() for r in rows], ToleranceRow.__dataclass_fields__))

    study = results.study
    algorithm_of = {r.label: r.algorithm for r in results.planned}
    parts = [f"# {study.name}", "", study.description.strip(), ""]
    parts += [f"Runs stored: {len(results.stored)} of {len(results.planned)}"
              + (f" ({len(results.missing)} missing: rerun `heurl study run` to finish)" if results.missing else "")
              + f". Environment: {study.env.name} {study.env.options}; heuristic: {study.heuristic}.", ""]

    parts += ["## Tolerance to misleading heuristics", "",
              "One row per algorithm and condition. `success_prob` is the share of seeds whose final score "
              f"(mean evaluation success over the last {study.analysis.final_fraction:.0%} of checkpoints) is at "
              f"least {study.analysis.run_success}, with a {study.analysis.confidence:.0%} percentile-bootstrap "
              "interval over seeds. Untenable: fewer than "
              f"{study.analysis.untenable_below:.0%} of seeds succeed. Unstable: untenable, or relapses, spread or "
              "a relapse test against e = 0 (errors.md §6; the criteria that fired are listed).", ""]
    parts.append(_table(["algorithm", "condition", "runs", "success_prob", "CI low", "CI high", "unstable",
                         "untenable", "why"],
                        [[r.algorithm, r.condition, r.runs, r.success_prob, r.ci_low, r.ci_high, r.unstable,
                          r.untenable, r.why_unstable] for r in rows]))
    parts += ["", "Where each algorithm first becomes unstable and untenable, against the paper's Table 1:", ""]
    summary = []
    for t in thresholds(rows):
        paper = PAPER_TABLE_1.get(algorithm_of.get(t.algorithm, ""))
        summary.append([t.algorithm, t.first_unstable, t.first_untenable,
                        f"> {paper[0]}" if paper else "-", f"< {paper[1]}" if paper else "-"])
    parts.append(_table(["algorithm", "first unstable e", "first untenable e", "paper: unstable", "paper: untenable"],
                        summary))
    parts += ["", "The table is also in `tolerance.csv` (and with every statistic in `tolerance_details.csv`).", ""]

    parts += ["## Routes at the final evaluation", "",
              "Greedy evaluation episodes; the heuristic route keeps to the cells the heuristic recommends.", ""]
    parts.append(_table(["algorithm", "condition", "runs", "success", "heuristic route", "other route",
                         "median length (solved seeds)"], route_rows(results)))

    parts += ["", "## Learning curves", ""]
    for path in learning_curves(results, figures)[:1]:
        parts.append(f"![learning curves]({path.relative_to(directory)})")
    learning_curves(results, figures, "eval/shaped_return", "error-free shaped return")
    parts.append("")
    parts.append("Per condition: " + ", ".join(
        f"[{c.label}](figures/curves_success_rate_{_slug(c)}.png)" for c in results.conditions))

    env = study.env.build()
    if isinstance(env, FrozenLake):
        route = study.heuristic.route(env, study.env.options) if hasattr(study.heuristic, "route") else None
        parts += ["", "## Visited cells", ""]
        for metric, title in (("train/visits", "cells entered during training"),
                              ("eval/visits", "cells entered in greedy evaluations")):
            for path in visit_heatmaps(results, figures, env.desc, route, metric, title):
                parts.append(f"![{title}]({path.relative_to(directory)})")
    parts += ["", "---", f"Made by `heurl study report {directory}`.", ""]
    return store.write_text("report.md", "\n".join(parts))


def _slug(condition) -> str:
    from heurl.analysis.figures import condition_slug

    return condition_slug(condition)
