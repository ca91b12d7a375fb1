"""The heuristics a study can name; each spec (typed options and how it is built for an environment)
lives in the module of its heuristic, and ``build(env, env_options, field, folder)`` gets the study
file's folder, where a user's code is found, as an argument: it is no part of a run's identity.

``heuristic.name`` is a built-in name, one given to ``register``, or an import path
``package.module:factory``. A registered or imported factory is called as ``factory(env, **options)``
with the heuristic's other keys as options, and returns a heuristic: an object with
``term(params, state, next_state, terminated) -> H`` (one transition's error-free term) and, optionally,
``on_route(state) -> bool`` and ``route_threshold`` (see docs/extending.md). ``gamma_shape`` is kept
for heurl: it is the discount ``params.gamma_shape`` the term receives (None: the algorithm's gamma).
"""

from __future__ import annotations

from collections.abc import Callable

from heurl.errors import ConfigError
from heurl.heuristics.designed import Designed
from heurl.heuristics.factory import FACTORIES, FactoryHeuristic
from heurl.heuristics.no_heuristic import NoHeuristic
from heurl.heuristics.path_potential import PathPotential
from heurl.heuristics.potential_table import PotentialTable
from heurl.heuristics.python_file import PythonHeuristic
from heurl.heuristics.region import Region
from heurl.heuristics.task_heuristics import AcrobotHeight, LocomotionShaped, MountainCarEnergy
from heurl.naming import is_import_path
from heurl.parsing import parse_dataclass, parse_value, suggest

HEURISTICS = {"path_potential": PathPotential, "region": Region, "none": NoHeuristic,
              "mountain_car_energy": MountainCarEnergy, "acrobot_height": AcrobotHeight, "designed": Designed,
              "locomotion_shaped": LocomotionShaped, "potential_table": PotentialTable,
              "python": PythonHeuristic}


def register(name: str, factory: Callable) -> None:
    """Make ``heuristic.name: NAME`` build ``factory(env, **options)``; a name may be registered once."""
    if not isinstance(name, str) or not name or ":" in name:
        raise ValueError(f"heuristic name {name!r}: give a non-empty name without ':' "
                         "(that marks import paths)")
    if not callable(factory):
        raise TypeError(f"the factory of {name!r} is not callable")
    if name in HEURISTICS or (name in FACTORIES and FACTORIES[name] is not factory):
        raise ValueError(f"a heuristic named {name!r} is already registered")
    FACTORIES[name] = factory


def parse_heuristic(data, field: str = "heuristic", folder: str | None = None):
    """The heuristic's typed options; its ``build`` reports errors under ``field``.

    ``folder`` is the study file's: where import paths and heuristic files are looked up."""
    if not isinstance(data, dict) or "name" not in data:
        raise ConfigError(f"{field}.name", "is required", f"choose one of {', '.join(HEURISTICS)}")
    name = data["name"]
    if name in HEURISTICS:
        cls = HEURISTICS[name]
        spec = cls.parse(data, field, folder) if hasattr(cls, "parse") else parse_dataclass(cls, data, field)
    elif is_import_path(name) or name in FACTORIES:
        options = {k: v for k, v in data.items() if k not in ("name", "gamma_shape")}
        gamma_shape = parse_value(float | None, data.get("gamma_shape"), f"{field}.gamma_shape")
        if gamma_shape is not None and not 0.0 <= gamma_shape <= 1.0:
            raise ConfigError(f"{field}.gamma_shape", f"{gamma_shape} is out of range",
                              "use a value in [0, 1]")
        spec = FactoryHeuristic(name, options, gamma_shape)
    else:
        raise ConfigError(f"{field}.name", f"unknown heuristic {name!r}",
                          f"{suggest(str(name), [*HEURISTICS, *FACTORIES])}; or give an import path "
                          "package.module:factory")
    return spec


__all__ = ["HEURISTICS", "FactoryHeuristic", "NoHeuristic", "PathPotential", "PotentialTable",
           "PythonHeuristic",
           "Region", "parse_heuristic", "register"]
