"""The study a result folder holds, read back the same way by every command that reads the folder
(``study report``, ``study status``, ``policy evaluate``, ``policy render``, the Python API)."""

from __future__ import annotations

from pathlib import Path

from heurl.arguments import result_folder
from heurl.study.config import StudyConfig, parse_study
from heurl.study.run import FOLDER_FILE, STUDY_FILE
from heurl.study.strict_yaml import read_yaml


def stored_study(directory: str | Path) -> StudyConfig:
    """``DIR/study.yaml``, its import paths and heuristic files found where ``heurl study run`` found
    them: beside the study file it was started from (``DIR/study_folder.txt``), whatever the working
    directory now is. A study trained from a mapping (no such file) looks in the working directory, as
    it did then. A user's heuristic was checked on sampled transitions when the study was trained, and
    is not checked again."""
    folder = result_folder(str(directory), STUDY_FILE)
    where = folder / FOLDER_FILE
    return parse_study(read_yaml(folder / STUDY_FILE), where.read_text() if where.exists() else None,
                       check_user_code=False)
