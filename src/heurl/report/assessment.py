"""The report's "Your heuristics on the tolerance curves": where each assessed heuristic lands.

For a study with an ``assess:`` section: per task, each algorithm's tolerance curve drawn against the
study heuristic's disagreement (one point per error rate, the share of seeds that succeed with its
bootstrap interval), each assessed heuristic as a labelled marker at its own disagreement: hollow at
the success the curve predicts, filled at the success measured once its runs are stored; and the table
of ``heurl heuristic assess`` (also written as ``assessment.csv``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from heurl.analysis.figures import COLORS, plt, saved
from heurl.analysis.file_names import unique_slugs
from heurl.errors import ConfigError
from heurl.study.file.config import STUDY_LABEL
from heurl.study.storage.results import StudyResults
from heurl.study.storage.store import ResultStore

TITLE = "Your heuristics on the tolerance curves"


def _interval(frame, column: str) -> str:
    values = [frame.get(column + suffix) for suffix in ("", "_low", "_high")]
    if values[0] is None or not np.isfinite(values[0]):
        return "-"
    return f"{values[0]:.2f} [{values[1]:.2f}, {values[2]:.2f}]"


def assessment_figure(frame, algorithms: list[str], path: Path, title: str) -> Path:
    """Success against disagreement, one panel per algorithm: its curve from the study's rows, a hollow
    marker for each assessed heuristic's prediction and a filled one (with its interval) for its
    measurement; the heuristics are named along the top axis, so no label covers a point."""
    own = frame[frame.label == STUDY_LABEL].sort_values("disagreement")
    assessed = frame[frame.label != STUDY_LABEL]
    fig, axes = plt.subplots(1, len(algorithms), figsize=(4.2 * len(algorithms), 4.2), sharey=True,
                             squeeze=False)
    for i, (algorithm, ax) in enumerate(zip(algorithms, axes[0])):
        color, column = COLORS[i % len(COLORS)], f"measured_success_{algorithm}"
        for x in assessed.disagreement:
            ax.axvline(x, color="0.88", lw=0.8, zorder=0)
        if column in own:
            ax.errorbar(own.disagreement, own[column], yerr=[own[column] - own[column + "_low"],
                                                              own[column + "_high"] - own[column]],
                        color=color, marker="o", capsize=3, label="study heuristic, e swept")
            for _, r in own.iterrows():
                ax.annotate(f"e={r.error_rate:g}", (r.disagreement, r[column]), fontsize=7, color=color,
                            textcoords="offset points", xytext=(3, -9))
        predicted = f"predicted_success_{algorithm}"
        if predicted in assessed:
            ax.scatter(assessed.disagreement, assessed[predicted], facecolors="none", edgecolors="0.2", s=70,
                       zorder=3, label="assessed: predicted")
        if column in assessed:
            ax.errorbar(assessed.disagreement, assessed[column], fmt="D", color="0.2", ms=4, capsize=2,
                        yerr=[assessed[column] - assessed[column + "_low"],
                              assessed[column + "_high"] - assessed[column]],
                        zorder=4, label="assessed: measured")
        top = ax.secondary_xaxis("top")
        top.set_xticks(list(assessed.disagreement), labels=list(assessed.label), rotation=70, fontsize=7,
                       ha="left")
        ax.set(xlabel="disagreement with the reference", ylim=(-0.05, 1.05))
        ax.text(0.97, 0.95, algorithm, transform=ax.transAxes, ha="right", va="top", fontsize=9,
                weight="bold")
    axes[0][0].set_ylabel("share of seeds that succeed")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    return saved(fig, path)


def assessment_section(results: StudyResults, directory: Path) -> list[str]:
    """The section's markdown lines; none for a study without ``assess:``."""
    if results.study.assess is None:
        return []
    from heurl.assess.assess import assessment

    parts = [f"## {TITLE}", ""]
    try:
        frame = assessment(results.study, results)
    except ConfigError as error:  # e.g. a learned reference whose runs are not stored yet
        return parts + [f"Not assessed: {error}.", ""]
    ResultStore(directory).write_text("assessment.csv", frame.to_csv(index=False))
    reference = results.study.assess.reference
    parts += [f"Disagreement (docs/assess.md): for a state and two actions whose {reference.name} reference "
              f"values differ (gamma {reference.gamma}), the probability that one experience of each, with "
              "the heuristic term as the learner receives it, ranks them the wrong way; averaged over the "
              "reachable states and pairs. The curves are the study's own heuristic at each error rate; each "
              "assessed heuristic's predicted success interpolates them, with a bootstrap interval over the "
              "seeds, and beside it the success measured once its runs are stored.", ""]
    algorithms = results.labels
    tasks = frame["task"].unique() if "task" in frame else [None]
    names = unique_slugs(tasks, str)
    for task in tasks:
        rows = frame if task is None else frame[frame.task == task]
        name = "assessment" if task is None else f"assessment_{names[task]}"
        path = assessment_figure(rows, algorithms, directory / "figures" / f"{name}.png",
                                 TITLE if task is None else f"{task}")
        parts += [f"![{TITLE}]({path.relative_to(directory)})", ""]
        header = ["heuristic", "e", "disagreement", "silent", "action disagr.", "rank corr.", "route disagr.",
                  "greedy value", "shaped value"]
        header += [f"{a}: predicted" for a in algorithms] + [f"{a}: measured" for a in algorithms]
        header += ["predicted best"]
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for _, r in rows.iterrows():
            cells = [r.label, f"{r.error_rate:g}", f"{r.disagreement:.3f}", f"{r.silent:.3f}",
                     f"{r.action_disagreement:.3f}",
                     "-" if not np.isfinite(r.rank_correlation) else f"{r.rank_correlation:.2f}"]
            cells += ["-" if not np.isfinite(r[c]) else f"{r[c]:.3f}"
                      for c in ("route_disagreement", "heuristic_policy_value", "shaped_policy_value")]
            cells += [_interval(r, f"predicted_success_{a}") for a in algorithms]
            cells += [_interval(r, f"measured_success_{a}") for a in algorithms]
            cells.append(r.get("predicted_best", "") or "-")
            lines.append("| " + " | ".join(cells) + " |")
        parts += lines + [""]
    parts += ["The table is also in `assessment.csv`.", ""]
    from heurl.assess.calibration import prediction_quality

    calibration = prediction_quality(frame, results)  # at the study's analysis.confidence
    if len(calibration):
        parts += ["How well each measure predicts the measured success over the assessed heuristics: "
                  "Spearman's rho with a bootstrap interval over the heuristics and their seeds (negative: "
                  "more of the measure, less success; `heurl heuristic assess STUDY --out DIR` prints it "
                  "too).", ""]
        lines = ["| algorithm | measure | rho | interval | heuristics |", "|---|---|---|---|---|"]
        for _, r in calibration.iterrows():
            rho = "-" if not np.isfinite(r.rho) else f"{r.rho:.2f}"
            interval = "-" if not np.isfinite(r.rho_low) else f"[{r.rho_low:.2f}, {r.rho_high:.2f}]"
            lines.append(f"| {r.algorithm} | {r.measure} | {rho} | {interval} | {r.heuristics} |")
        parts += lines + [""]
    return parts
