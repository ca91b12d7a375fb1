"""The stored runs of one study, arranged by algorithm, condition and seed for analysis."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from heurl.study.config import StudyConfig, parse_study
from heurl.study.plan import Condition, RunSpec, conditions, plan_runs
from heurl.study.run import STUDY_FILE
from heurl.study.store import ResultStore, RunResult


@dataclass
class StudyResults:
    study: StudyConfig
    planned: list[RunSpec]
    stored: dict[str, RunResult]

    @classmethod
    def load(cls, directory: str | Path) -> StudyResults:
        directory = Path(directory)
        study = parse_study(yaml.safe_load((directory / STUDY_FILE).read_text()))
        planned = plan_runs(study)
        stored = ResultStore(directory).load({r.run_id for r in planned})
        return cls(study, planned, stored)

    @property
    def labels(self) -> list[str]:
        return list(dict.fromkeys(r.label for r in self.planned))

    @property
    def conditions(self) -> list[Condition]:
        return conditions(self.study)

    @property
    def missing(self) -> list[RunSpec]:
        return [r for r in self.planned if r.run_id not in self.stored]

    def runs(self, label: str, condition: Condition) -> list[RunResult]:
        """Stored runs of one algorithm under one condition, in seed order."""
        return [self.stored[r.run_id] for r in self.planned
                if r.label == label and r.condition == condition and r.run_id in self.stored]

    def series(self, label: str, condition: Condition, name: str) -> np.ndarray:
        """Array ``name`` of every stored seed, stacked: ``[seeds, ...]`` (empty if none stored)."""
        runs = self.runs(label, condition)
        return np.stack([r.arrays[name] for r in runs]) if runs else np.empty((0,))

    def budget_unit(self, label: str) -> str:
        for run in self.planned:
            if run.label == label and run.run_id in self.stored:
                return self.stored[run.run_id].record["budget_unit"]
        return "episodes"

    def reference_condition(self, condition: Condition) -> Condition | None:
        """The error-free condition a corrupted one is compared with (same noise, e = 0)."""
        if not condition.uses_heuristic:
            return None
        for other in self.conditions:
            if (other.uses_heuristic and other.error_rate == 0.0 and other.noise_rate == condition.noise_rate
                    and other.noise_scale == condition.noise_scale):
                return other
        return None
