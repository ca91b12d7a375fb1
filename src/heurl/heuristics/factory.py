"""A heuristic of a user's factory, registered by name or given as an import path: ``factory(env,
**options)`` returns an object with ``term(params, state, next_state, terminated)`` and optionally
``on_route(state)`` and ``route_threshold``, which heurl completes with its defaults."""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from heurl.errors import ConfigError
from heurl.heuristics.task_heuristics import never_on_route
from heurl.hyperparameters import param
from heurl.naming import lookup
from heurl.parsing import suggest

FACTORIES: dict[str, Callable] = {}  # registered by name (heurl.heuristics.registry.register)


@dataclass(frozen=True)
class CompletedHeuristic:
    """A user's heuristic with heurl's defaults for what it leaves out: no route, threshold 1."""

    heuristic: Any

    @property
    def route_threshold(self) -> float:
        return getattr(self.heuristic, "route_threshold", 1.0)

    def term(self, params, state, next_state, terminated):
        return self.heuristic.term(params, state, next_state, terminated)

    def on_route(self, state):
        on_route = getattr(self.heuristic, "on_route", None)
        return never_on_route(state) if on_route is None else on_route(state)


@dataclass(frozen=True)
class FactoryHeuristic:
    """A heuristic built by a registered or imported factory: ``factory(env, **options)``."""

    name: str
    options: dict = dataclasses.field(default_factory=dict)
    gamma_shape: float | None = param(None, within=(0.0, 1.0))
    user_code = True  # study check evaluates it on sampled states (heurl.heuristics.checks)

    def build(self, env, env_options: dict, field: str = "heuristic",
              folder: str | None = None):
        factory = lookup(self.name, FACTORIES, "heuristic", f"{field}.name", folder)
        if not callable(factory):
            raise ConfigError(f"{field}.name", f"{self.name!r} is not callable",
                              "name a function factory(env, **options) that returns the heuristic")
        accepted = inspect.signature(factory).parameters
        if not any(p.kind is p.VAR_KEYWORD for p in accepted.values()):
            for key in self.options:
                if key not in list(accepted)[1:]:
                    raise ConfigError(f"{field}.{key}", f"unknown option of {self.name}",
                                      suggest(key, list(accepted)[1:]))
        try:
            made = factory(env, **self.options)
        except ConfigError as error:
            raise ConfigError(f"{field}.{error.field}", error.problem, error.fix) from None
        if not callable(getattr(made, "term", None)):
            raise ConfigError(f"{field}.name", f"{self.name} returned a {type(made).__name__}",
                              "return an object with term(params, state, next_state, terminated)")
        return CompletedHeuristic(made)
