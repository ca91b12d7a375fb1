"""Functional environments: ``heurl.envs.make(name, **options)``, and ``register`` for a user's own.

A study's ``env.name`` is a registered name (the built-in ones below, or one given to ``register``)
or an import path ``package.module:factory`` (the study file's folder is importable). Either way it
names a factory: called with the study's options as keyword arguments, it returns an object that
follows the protocol of ``heurl.envs.core``.
"""

from __future__ import annotations

from collections.abc import Callable

from heurl.envs.core import AutoResetStep, Box, Discrete, Environment, step_autoreset
from heurl.envs.frozen_lake import FrozenLake, FrozenLakeState
from heurl.envs.frozen_lake_maps import BUILTIN_MAPS, FrozenLakeMap, builtin_map
from heurl.envs.gymnax_envs import GymnaxEnv
from heurl.envs.point_maze import make_point_maze
from heurl.errors import ConfigError
from heurl.naming import lookup


def _make_frozen_lake(desc: list[str] | None = None, map: str | None = None, max_episode_steps: int = 100,
                      slippery: bool = False, success_rate: float = 1.0 / 3.0,
                      reward_schedule: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> FrozenLake:
    if desc is not None and map is not None:
        raise ConfigError("map", "both desc and map are given", "give the rows as desc or a built-in name as map")
    if desc is None:
        desc = builtin_map(map or "FL-A", "map").desc
    return FrozenLake(desc, max_episode_steps, slippery, success_rate, reward_schedule)


def _make_gymnax(id: str, max_episode_steps: int | None = None, params: dict | None = None,
                 success=None) -> GymnaxEnv:
    """Any gymnax environment; ``params`` replace fields of its EnvParams, ``success`` says what success
    is."""
    return GymnaxEnv(id, max_episode_steps, params, success)


def _make_brax(id: str, max_episode_steps: int = 1000, backend: str = "generalized"):
    """HEPO's Brax locomotion (ant, humanoid; needs brax): J is forward progress, H the stock reward."""
    from heurl.envs.brax_envs import BraxEnv

    return BraxEnv(id, max_episode_steps, backend)


def _make_brax_task(id: str, max_episode_steps: int = 1000, backend: str = "generalized", success="never",
                    kwargs: dict | None = None):
    """Any Brax environment with Brax's own reward as J (needs brax)."""
    from heurl.envs.brax_envs import BraxTask

    return BraxTask(id, max_episode_steps, backend, success, kwargs)


def _make_gymnasium(id: str, kwargs: dict | None = None, max_episode_steps: int | None = None, success=None):
    """Any registered Gymnasium environment, stepping on the host (``heurl.envs.gymnasium_env``)."""
    from heurl.envs.gymnasium_env import GymnasiumEnv

    return GymnasiumEnv(id, kwargs, max_episode_steps, success)


# ``Gymnax`` and ``Brax`` are the names heurl's own studies were written with; their run ids keep them.
BUILTIN = {"FrozenLake": _make_frozen_lake, "PointMaze": make_point_maze, "gymnax": _make_gymnax,
           "Gymnax": _make_gymnax, "brax": _make_brax_task, "Brax": _make_brax, "gymnasium": _make_gymnasium}
_REGISTRY: dict[str, Callable] = dict(BUILTIN)


def register(name: str, factory: Callable) -> None:
    """Make ``env.name: NAME`` build ``factory(**options)``; a name may be registered once."""
    if not isinstance(name, str) or not name or ":" in name:
        raise ValueError(f"environment name {name!r}: give a non-empty name without ':' "
                         "(that marks import paths)")
    if not callable(factory):
        raise TypeError(f"the factory of {name!r} is not callable")
    if name in _REGISTRY and _REGISTRY[name] is not factory:
        raise ValueError(f"an environment named {name!r} is already registered")
    _REGISTRY[name] = factory


def factory(name: str, folder: str | None = None):
    """The function that builds environment ``name`` (registered or ``package.module:factory``)."""
    made = lookup(name, _REGISTRY, "environment", "name", folder)
    if not callable(made):
        raise ConfigError("name", f"{name!r} is not callable",
                          "name a function or class that builds the environment")
    return made


def steps_on_host(name: str) -> bool:
    """Whether environment ``name`` steps on the host, through a callback each step (Gymnasium's)."""
    return name == "gymnasium"


def make(name: str, **options) -> Environment:
    """Build the environment registered as ``name`` with its options."""
    return factory(name)(**options)


__all__ = ["AutoResetStep", "BUILTIN_MAPS", "Box", "Discrete", "Environment", "FrozenLake",
           "FrozenLakeMap", "FrozenLakeState", "GymnaxEnv", "builtin_map", "factory", "make", "register",
           "step_autoreset", "steps_on_host"]
