"""The stored runs of one study, arranged by algorithm, condition and seed for analysis."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from heurl.study.file.config import StudyConfig
from heurl.study.planning.plan import Condition, RunSpec, conditions, plan_runs
from heurl.study.storage.store import ResultStore, RunResult
from heurl.study.storage.stored_study import stored_study


@dataclass
class StudyResults:
    study: StudyConfig
    planned: list[RunSpec]
    stored: dict[str, RunResult]
    unplanned: int = 0  # stored runs the current study file does not plan (earlier versions: DIR/studies/)
    set_aside: list[Path] = field(default_factory=list)  # damaged chunk files, in DIR/quarantine/
    directory: Path | None = None  # the result folder they were loaded from (its policies are read there)

    @classmethod
    def load(cls, directory: str | Path, code: str | None = None) -> StudyResults:
        """The stored runs of ``directory``; the study's own code is imported from ``code`` (else the
        folder its own ``heurl study run`` recorded), checked against the runs' digests
        (``heurl.study.storage.study_code``)."""
        directory = Path(directory)
        store = ResultStore(directory)
        everything = store.load()
        study = stored_study(directory, everything.values(), code)
        planned = plan_runs(study)
        stored = {r.run_id: everything[r.run_id] for r in planned if r.run_id in everything}
        return cls(study, planned, stored, len(everything) - len(stored), store.set_aside_files(), directory)

    def store_notes(self) -> list[str]:
        """What the store set aside, or holds beyond the current study file, as sentences for a report."""
        notes = []
        if self.set_aside:
            notes.append(f"Set aside as damaged: {len(self.set_aside)} chunk file(s) in `quarantine/` ("
                         + ", ".join(f"`{p.name}`" for p in self.set_aside)
                         + "); their runs count as missing until `heurl study run` trains them again.")
        if self.unplanned:
            notes.append(f"{self.unplanned} stored run(s) belong to no condition, seed or setting of the "
                         "current study file (its earlier versions are in `studies/`); they are not in this "
                         "report.")
        return notes

    @property
    def labels(self) -> list[str]:
        return list(dict.fromkeys(r.label for r in self.planned))

    @property
    def tasks(self) -> list[str]:
        return [t.name for t in self.study.tasks]

    def task(self, name: str):
        return next(t for t in self.study.tasks if t.name == name)

    @property
    def conditions(self) -> list[Condition]:
        return conditions(self.study)

    @property
    def missing(self) -> list[RunSpec]:
        return [r for r in self.planned if r.run_id not in self.stored]

    def runs(self, label: str, condition: Condition, task: str | None = None) -> list[RunResult]:
        """Stored runs of one algorithm under one condition on one task, in seed order.

        ``task`` may be left out in a study of one task."""
        if task is None:
            if len(self.study.tasks) > 1:
                raise ValueError("this study has several tasks: say which")
            task = self.study.tasks[0].name
        return [self.stored[r.run_id] for r in self.planned
                if r.label == label and r.condition == condition and r.task == task and r.run_id in self.stored]

    def series(self, label: str, condition: Condition, name: str, task: str | None = None) -> np.ndarray:
        """Array ``name`` of every stored seed, stacked: ``[seeds, ...]`` (empty if none stored)."""
        runs = [r for r in self.runs(label, condition, task) if name in r.arrays]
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
