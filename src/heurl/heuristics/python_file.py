"""``heuristic: {name: python, file: heuristic.py, function: potential}``: a heuristic in a Python file.

The file holds a ``jax.numpy`` function, as a person or a language model would write it:

    kind: potential   def potential(obs): ...                 -> Phi; shaped as gamma Phi(s') - Phi(s)
    kind: reward      def reward(obs, action, next_obs): ...   -> H, an additive heuristic reward

for one transition (heurl vmaps it), returning one number (an integer is cast to float32). ``file`` is relative to the study file's
folder. The file is code: importing it runs its top-level code (``study check`` says so), bounded in time
and with its ``sys.exit`` caught (``heurl.user_code``). It is imported in the study's own processes only,
once per process: modules are kept by path and content hash (``load_module``), and a file edited after the
study was checked is refused rather than silently mixed. Its content hash is part of every run's
identity, so editing the heuristic makes new runs instead of reusing stored ones.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import inspect
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import jax.numpy as jnp

from heurl.errors import ConfigError
from heurl.heuristics.shaping import PotentialShaping
from heurl.heuristics.task_heuristics import never_on_route
from heurl.heuristics.transition_reward import TransitionReward
from heurl.hyperparameters import param
from heurl.parsing import parse_dataclass, suggest
from heurl.user_code import imported

SIGNATURES = {"potential": ("obs",), "reward": ("obs", "action", "next_obs")}  # how each kind calls it
_modules: dict[tuple[str, str], object] = {}  # (resolved path, sha256) -> module, in this process


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_module(path: Path, digest: str, field: str):
    """The module of the file at ``path`` whose content hashes to ``digest``, imported at most once."""
    key = (str(path), digest)
    if key in _modules:
        return _modules[key]
    source = path.read_bytes()
    if hashlib.sha256(source).hexdigest() != digest:
        raise ConfigError(f"{field}.file", f"{path} changed after the study was checked",
                          "check the study again (its runs get a new identity)")
    name = f"heurl_heuristic_{path.stem}_{digest[:12]}"
    spec = importlib.util.spec_from_loader(name, loader=None, origin=str(path))
    module = importlib.util.module_from_spec(spec)
    module.__file__ = str(path)
    try:
        code = compile(source, str(path), "exec")
    except SyntaxError as error:
        raise ConfigError(f"{field}.file",
                          f"{path.name} fails to import: SyntaxError at line {error.lineno}: "
                          f"{error.msg}", "fix the file") from None
    sys.modules[name] = module  # dataclasses and pickling inside the file look their module up by name
    try:
        imported(path.name, f"{field}.file", lambda: exec(code, module.__dict__), path)
    except Exception as error:
        del sys.modules[name]
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f"{field}.file", f"{path.name} fails to import: {type(error).__name__}: {error} "
                          f"(line {_user_line(error, path)})", "fix the file's top-level code") from None
    _modules[key] = module
    return module


def _user_line(error: BaseException, path: Path):
    lines = [f.lineno for f in traceback.extract_tb(error.__traceback__) if f.filename == str(path)]
    return lines[-1] if lines else "?"


@dataclass(frozen=True, kw_only=True)
class PythonHeuristic:
    name: Literal["python"] = "python"
    file: str  # relative to the study file's folder
    function: str  # the name of the function in the file
    kind: Literal["potential", "reward"] = "potential"
    gamma_shape: float | None = param(None, within=(0.0, 1.0))  # None: the algorithm's gamma
    terminal_potential: Literal["keep", "zero"] = "keep"
    sha256: str = ""  # of the file, filled in when the study is parsed; part of each run's identity
    needs_observations = True  # reads the observations heurl records in the state (heurl.envs.observed)
    user_code = True  # study check evaluates it on sampled states (heurl.heuristics.checks)

    @classmethod
    def parse(cls, data: dict, field: str, folder: str | None):
        if "sha256" in data:
            raise ConfigError(f"{field}.sha256", "unknown key", "heurl fills in the file's hash itself")
        spec = parse_dataclass(cls, data, field)
        path = spec.path(folder)
        if not path.is_file():
            raise ConfigError(f"{field}.file", f"no such file {str(path)!r}",
                              "give the path of the heuristic's file, relative to the study file")
        return dataclasses.replace(spec, sha256=file_digest(path))

    def path(self, folder: str | None) -> Path:
        return (Path(folder or ".") / self.file).resolve()

    def build(self, env, env_options: dict, field: str = "heuristic",
              folder: str | None = None):
        module = load_module(self.path(folder), self.sha256, field)
        function = getattr(module, self.function, None)
        if function is None:
            public = [n for n, v in vars(module).items() if callable(v) and not n.startswith("_")]
            raise ConfigError(f"{field}.function", f"{self.file} has no function {self.function!r}",
                              suggest(self.function, public))
        if not callable(function):
            raise ConfigError(f"{field}.function", f"{self.function!r} in {self.file} is not a function")
        expected = SIGNATURES[self.kind]
        try:
            inspect.signature(function).bind(*expected)
        except TypeError:
            raise ConfigError(f"{field}.function",
                              f"{self.function}{inspect.signature(function)} in {self.file} "
                              f"cannot be called as {self.function}({', '.join(expected)})",
                              f"kind: {self.kind} calls it with ({', '.join(expected)})") from None
        except ValueError:  # a builtin without a signature: its call will say
            pass
        # an integer-valued result (a count of cells, say) is a float32 term as every other
        if self.kind == "reward":
            return TransitionReward(lambda state, next_state: jnp.asarray(
                function(state.obs, next_state.action, next_state.obs), jnp.float32))
        return PotentialShaping(potential=lambda state: jnp.asarray(function(state.obs), jnp.float32),
                                on_route=never_on_route, terminal_potential=self.terminal_potential)
