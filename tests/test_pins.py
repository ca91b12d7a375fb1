"""The installed packages are the ones pyproject.toml pins: results record them, so they must be true."""

import re
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

PYPROJECT = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
EXACT = re.compile(r"^([A-Za-z0-9_.\-]+)(\[[^\]]*\])?==([^;\s]+)")


def pins(requirements):
    for line in requirements:
        match = EXACT.match(line)
        if match:
            yield match.group(1), match.group(3)


@pytest.mark.parametrize("name, version", list(pins(PYPROJECT["dependencies"])))
def test_runtime_dependencies_are_pinned_and_installed(name, version):
    assert metadata.version(name) == version


@pytest.mark.parametrize("name, version", list(pins(PYPROJECT["optional-dependencies"]["test"])))
def test_reference_packages_are_pinned_and_installed(name, version):
    assert metadata.version(name) == version


def test_every_runtime_dependency_is_pinned_exactly():
    loose = [r for r in PYPROJECT["dependencies"] if not EXACT.match(r)]
    assert not loose, f"pin these exactly: {loose}"
