"""``heurl study report``: the tolerance table, its CSV and the figures, from stored runs."""

import csv

import numpy as np
import pytest
import yaml

from heurl.analysis.tolerance import bootstrapped_thresholds, threshold_orders, tolerance_table
from heurl.cli import main
from heurl.study.file.config import parse_study
from heurl.study.storage.results import StudyResults
from tests.test_store_and_resume import TINY


@pytest.fixture(scope="module")
def two_algorithms(tmp_path_factory):
    """The tiny study with a second, slower-learning Q-learning beside it, trained and reported once."""
    folder = tmp_path_factory.mktemp("two")
    slow = dict(name="qlearning", label="slow", hyperparameters=dict(episodes=200, alpha=0.01))
    study = folder / "two.yaml"
    study.write_text(yaml.safe_dump({**TINY, "algorithms": [*TINY["algorithms"], slow]}))
    out = folder / "out"
    assert main(["study", "run", str(study), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert main(["study", "report", str(out)]) == 0
    return out


def test_report_writes_table_csv_and_figures(two_algorithms):
    out = two_algorithms
    with open(out / "tolerance.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == ["algorithm", "error_rate", "success_prob", "ci_low", "ci_high", "unstable", "untenable",
                             "first_unstable", "first_unstable_low", "first_unstable_high", "first_untenable",
                             "first_untenable_low", "first_untenable_high"]
    assert [(r["algorithm"], r["error_rate"]) for r in rows] == [
        (label, e) for label in ("qlearning", "slow") for e in ("none", "0.0", "0.3")]
    expected = tolerance_table(StudyResults.load(out))
    assert len(expected) == len(rows)
    for row, exp in zip(rows, expected):
        assert float(row["success_prob"]) == exp.success_prob
        assert float(row["ci_low"]) <= exp.success_prob <= float(row["ci_high"])
    # the success probability is the share of seeds whose final evaluations reach the bar
    results = StudyResults.load(out)
    e0 = next(c for c in results.conditions if c.uses_heuristic and c.error_rate == 0)
    final = results.series("qlearning", e0, "eval/success_rate")[:, -1:].mean(1)
    assert float(rows[1]["success_prob"]) == np.mean(final >= 0.8)

    report = (out / "report.md").read_text()
    assert "| qlearning | e=0.3 |" in report and "first unstable e" in report
    for line in report.splitlines():
        if line.startswith("!["):
            assert (out / line.split("(")[1].rstrip(")")).is_file(), line
    assert (out / "figures" / "heatmap_train_visits_qlearning.png").is_file()
    assert (out / "figures" / "curves_success_rate_e0.3.png").is_file()


def test_a_report_of_two_algorithms_says_how_sure_their_thresholds_order_is(two_algorithms):
    out = two_algorithms
    with open(out / "threshold_orders.csv") as handle:
        rows = list(csv.DictReader(handle))
    results = StudyResults.load(out)
    expected = threshold_orders(bootstrapped_thresholds(results, tolerance_table(results)))
    assert [(r["first"], r["second"], r["which"]) for r in rows] == [("qlearning", "slow", "unstable"),
                                                                     ("qlearning", "slow", "untenable")]
    for row, exp in zip(rows, expected):
        shares = [float(row[k]) for k in ("later", "same", "earlier")]
        assert shares == [exp.later, exp.same, exp.earlier] and sum(shares) == pytest.approx(1.0)
    untenable = expected[1]
    line = f"| qlearning | slow | {expected[0].later:.2f} / {expected[0].same:.2f} / {expected[0].earlier:.2f} | "
    assert line + f"{untenable.later:.2f} / {untenable.same:.2f} / {untenable.earlier:.2f} |" in (
        out / "report.md").read_text()


def test_a_suite_report_has_a_section_and_csv_rows_per_task(tmp_path):
    from tests.test_study_config import SUITE

    suite = {**SUITE, "algorithms": [dict(name="qlearning", hyperparameters=dict(episodes=200, eval_every=100))],
             "tasks": [dict(t, hyperparameters={}) for t in SUITE["tasks"]]}
    study = tmp_path / "suite.yaml"
    study.write_text(yaml.safe_dump(suite))
    out = tmp_path / "out"
    assert main(["study", "run", str(study), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert main(["study", "report", str(out)]) == 0
    with open(out / "tolerance.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[0] == "task" and {r["task"] for r in rows} == {"FL-A", "small"}
    report = (out / "report.md").read_text()
    assert "## Task FL-A" in report and "## Task small" in report
    assert (out / "figures" / "small_curves_success_rate.png").is_file()


def test_table_1_stands_only_beside_the_algorithms_and_tasks_the_paper_ran():
    from heurl.algos.dqn import DQNConfig
    from heurl.report.markdown import paper_row
    from heurl.study.file.builtin import builtin_studies

    frozen_lake = parse_study(yaml.safe_load(builtin_studies()["frozenlake"])).tasks[0]
    assert paper_row("dqn", DQNConfig(), frozen_lake) == (0.1, 0.3)
    assert paper_row("dqn", DQNConfig(heuristic_at="replay"), frozen_lake) is None
    assert paper_row("hepo", object(), frozen_lake) is None
    assert paper_row("sac", object(), frozen_lake) is None  # the paper ran SAC on Point Maze only
    other_map = parse_study({**TINY, "env": {"name": "FrozenLake", "map": "FL-B"},
                             "heuristic": {"name": "path_potential"}})
    assert paper_row("qlearning", object(), other_map.tasks[0]) is None
