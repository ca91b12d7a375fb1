"""Heuristics a study can name, each with its typed options and how it is built for an environment."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from heurl.envs.frozen_lake import FrozenLake
from heurl.envs.frozen_lake_maps import BUILTIN_MAPS, validate_path
from heurl.errors import ConfigError
from heurl.heuristics.designed import Designed
from heurl.heuristics.path_potential import path_potential_table, tabular_shaping
from heurl.heuristics.region import RegionHeuristic
from heurl.heuristics.shaping import PotentialShaping
from heurl.heuristics.task_heuristics import AcrobotHeight, LocomotionShaped, MountainCarEnergy
from heurl.hyperparameters import param
from heurl.parsing import parse_dataclass, suggest


@dataclass(frozen=True)
class PathPotential:
    """Frozen Lake's edge heuristic: a potential rising 1, 2, ... along ``path`` (errors.md §5.3)."""

    name: Literal["path_potential"] = "path_potential"
    path: tuple[tuple[int, ...], ...] | None = None  # (row, col) cells, start to goal; None: the map's own
    off_path: float = 0.2  # potential of every cell off the path
    values: tuple[float, ...] | None = None  # explicit per-cell potential (row-major), replacing the path's
    # None: each algorithm's own gamma (exact PBRS); 1.0 is the errors.md §5.3 ablation
    gamma_shape: float | None = param(None, within=(0.0, 1.0))
    terminal_potential: Literal["keep", "zero"] = "keep"  # keep: Phi(goal) = 28 as the paper prints

    def build(self, env, env_options: dict, field: str = "heuristic") -> PotentialShaping:
        if not isinstance(env, FrozenLake):
            raise ConfigError(f"{field}.name", "path_potential needs a FrozenLake environment",
                              "choose a heuristic made for this environment")
        path = self.route(env, env_options, field)
        if self.values is not None:
            table = np.asarray(self.values, dtype=np.float32)
            if table.shape != (env.nrow * env.ncol,):
                raise ConfigError(f"{field}.values", f"has {table.size} entries, the map has {env.nrow * env.ncol} cells",
                                  "give one potential per cell, row by row")
        else:
            table = path_potential_table(path, env.nrow, env.ncol, self.off_path)
        bad = np.flatnonzero(~np.isfinite(table))
        if bad.size:
            r, c = divmod(int(bad[0]), env.ncol)
            raise ConfigError(f"{field}.values[{bad[0]}]", f"the potential of cell ({r}, {c}) is {table[bad[0]]}",
                              "every potential must be a finite number")
        on_path = np.zeros(env.nrow * env.ncol, dtype=bool)
        on_path[[r * env.ncol + c for r, c in path]] = True
        return tabular_shaping(table, on_path, self.terminal_potential)

    def route(self, env: FrozenLake, env_options: dict, field: str = "heuristic"):
        """The recommended route: the given path, or the built-in map's own."""
        if self.path is not None:
            return validate_path(self.path, env.desc, f"{field}.path")
        name = env_options.get("map") or ("FL-A" if env_options.get("desc") is None else None)
        if name is None:
            raise ConfigError(f"{field}.path", "a custom map needs its heuristic path",
                              "list the path's [row, col] cells from the start to the goal")
        return BUILTIN_MAPS[name].heuristic_path


@dataclass(frozen=True)
class NoHeuristic:
    """A heuristic term of zero everywhere: for tasks studied without guidance."""

    name: Literal["none"] = "none"
    gamma_shape: float | None = None

    def build(self, env, env_options: dict, field: str = "heuristic") -> PotentialShaping:
        import jax.numpy as jnp

        return PotentialShaping(potential=lambda state: jnp.float32(0.0), on_route=lambda state: jnp.bool_(False))


@dataclass(frozen=True)
class Region:
    """Point Maze's region heuristic (errors.md §5.5): progress in Gehring-discounted distance to the
    goal inside the desired region, 0 when standing still there, -1 per step outside it."""

    name: Literal["region"] = "region"
    cells: tuple[tuple[int, ...], ...] | None = None  # (row, col) of the region; None: the map's own
    move_threshold: float = param(1e-3, within=(0.0, None))  # m per step: 1e-3 is 0.1 m/s at dt = 0.01
    gamma_shape: float | None = param(None, within=(0.0, 1.0))  # gamma of h; None: the algorithm's gamma
    route_share: float = param(0.9, within=(0.0, 1.0))  # share of steps in the region to "follow" it

    def build(self, env, env_options: dict, field: str = "heuristic") -> RegionHeuristic:
        import jax.numpy as jnp

        if not hasattr(env, "cell_of"):
            raise ConfigError(f"{field}.name", "region needs a PointMaze environment",
                              "choose a heuristic made for this environment")
        mask = np.zeros((env.nrow, env.ncol), dtype=bool)
        for r, c in self.route(env, env_options, field):
            mask[r, c] = True
        mask = jnp.asarray(mask)

        def in_region(xy):
            row, col = env.cell_of(xy)[..., 0], env.cell_of(xy)[..., 1]
            inside = (row >= 0) & (row < env.nrow) & (col >= 0) & (col < env.ncol)
            return inside & mask[jnp.clip(row, 0, env.nrow - 1), jnp.clip(col, 0, env.ncol - 1)]

        return RegionHeuristic(in_region, self.move_threshold, self.route_share)

    def route(self, env, env_options: dict, field: str = "heuristic"):
        """The desired region's cells: the given ones, or the built-in map's own."""
        from heurl.envs.point_maze_maps import builtin_map as point_maze_map, validate_region

        if self.cells is not None:
            return validate_region(self.cells, env.maze_map, f"{field}.cells")
        name = env_options.get("map") or ("PM-A" if env_options.get("maze_map") is None else None)
        if name is None:
            raise ConfigError(f"{field}.cells", "a custom maze needs its desired region",
                              "list the region's [row, col] cells")
        return point_maze_map(name).desired_region


HEURISTICS = {"path_potential": PathPotential, "region": Region, "none": NoHeuristic,
              "mountain_car_energy": MountainCarEnergy, "acrobot_height": AcrobotHeight, "designed": Designed,
              "locomotion_shaped": LocomotionShaped}


def parse_heuristic(data, field: str = "heuristic"):
    """The heuristic's typed options; its ``build`` reports errors under ``field``."""
    if not isinstance(data, dict) or "name" not in data:
        raise ConfigError(f"{field}.name", "is required", f"choose one of {', '.join(HEURISTICS)}")
    name = data["name"]
    if name not in HEURISTICS:
        raise ConfigError(f"{field}.name", f"unknown heuristic {name!r}", suggest(str(name), HEURISTICS))
    return parse_dataclass(HEURISTICS[name], data, field)


__all__ = ["HEURISTICS", "NoHeuristic", "PathPotential", "Region", "parse_heuristic"]
