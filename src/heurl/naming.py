"""One way to name anything a study uses: a built-in name, or an import path ``package.module:attribute``.

An import path is resolved with the study file's folder first on ``sys.path``, so a study can sit
beside its own code (``env: {name: "my_task:make_env"}`` next to ``my_task.py``); a study parsed from
a dict (no file) resolves against the working directory. Workers resolve the same path in their own
process, which is why the folder travels with the study rather than being set once in the driver.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

from heurl.errors import ConfigError
from heurl.parsing import suggest
from heurl.user_code import imported


def is_import_path(name: str) -> bool:
    return isinstance(name, str) and ":" in name


def importable(folder: str | None) -> None:
    """Put ``folder`` (default: the working directory) first on ``sys.path`` once."""
    path = str(Path(folder or ".").resolve())
    if path not in sys.path:
        sys.path.insert(0, path)


def resolve_import(name: str, field: str, folder: str | None = None):
    """The object that ``package.module:attribute`` names (attribute may be dotted)."""
    module_name, _, attribute = name.partition(":")
    if not module_name or not attribute:
        raise ConfigError(field, f"{name!r} is not an import path", "write it as package.module:attribute")
    importable(folder)
    try:
        module = importlib.import_module(module_name) if module_name in sys.modules else imported(
            module_name, field, lambda: importlib.import_module(module_name))
    except ConfigError:
        raise
    except ModuleNotFoundError as error:
        if error.name and module_name.startswith(error.name):
            raise ConfigError(field, f"no module {module_name!r}",
                              f"put {module_name.replace('.', '/')}.py beside the study file, or "
                              "install it") from None
        raise ConfigError(field, f"importing {module_name!r} failed: {error}",
                          "fix the module's imports") from None
    except Exception as error:  # the user's module raised at import time
        raise ConfigError(field, f"importing {module_name!r} raised {type(error).__name__}: {error}",
                          "fix the module so that it imports") from None
    value = module
    for part in attribute.split("."):
        if not hasattr(value, part):
            public = [n for n in dir(value) if not n.startswith("_")]
            raise ConfigError(field, f"{module_name!r} has no {attribute!r}", suggest(part, public))
        value = getattr(value, part)
    return value


def lookup(name, builtins: dict, kind: str, field: str, folder: str | None = None):
    """A registered entry of ``builtins`` by name, or the object an import path names.

    The folder becomes importable either way: a built-in factory may import the study's code too
    (Gymnasium's ``module:EnvId``)."""
    importable(folder)
    if is_import_path(name):
        return resolve_import(name, field, folder)
    if name not in builtins:
        raise ConfigError(field, f"unknown {kind} {name!r}",
                          f"{suggest(str(name), builtins)}; or give an import path package.module:attribute")
    return builtins[name]
