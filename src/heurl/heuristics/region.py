"""The region heuristic of Point Maze (errors.md §5.5, the paper's Eq. 6/7 read as a transition term).

With p, p' the ball's position before and after a step, g the goal, d the Euclidean distance to g
and h(d) = (1 - gamma^d) / (1 - gamma) the Gehring-discounted distance (h(d) = d at gamma = 1):

    F(s, s') = -1                  if p' is outside the desired region,
               0                   if p' is inside and the ball moved less than ``move_threshold``,
               h(d(p)) - h(d(p'))  otherwise: positive for progress towards the goal.

The -1 is about twenty steps' worth of progress, so the region acts as a fence; a sign flip turns
it into +1 (errors.md §5.4).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from heurl.errors import ConfigError
from heurl.heuristics.params import HeuristicParams
from heurl.hyperparameters import param


def discounted_distance(distance: jax.Array, gamma: jax.Array) -> jax.Array:
    """h(d) = (1 - gamma^d) / (1 - gamma), and its limit d at gamma = 1."""
    undiscounted = gamma >= 1.0
    safe_gamma = jnp.where(undiscounted, 0.5, gamma)
    return jnp.where(undiscounted, distance, (1.0 - safe_gamma**distance) / (1.0 - safe_gamma))


@dataclass(frozen=True)
class RegionHeuristic:
    in_region: Callable[[jax.Array], jax.Array]  # xy -> whether it lies in the desired region
    move_threshold: float = 1e-3  # m per step below which the ball counts as standing still
    route_threshold: float = 0.9  # share of an episode's steps in the region to follow the route

    def term(self, params: HeuristicParams, state, next_state, terminated: jax.Array) -> jax.Array:
        p, p_next = state.ball_xy, next_state.ball_xy
        h = lambda xy: discounted_distance(jnp.linalg.norm(xy - state.goal), params.gamma_shape)  # noqa: E731
        moved = jnp.linalg.norm(p_next - p) >= self.move_threshold
        inside = self.in_region(p_next)
        return jnp.where(inside, jnp.where(moved, h(p) - h(p_next), 0.0), -1.0)

    def on_route(self, state) -> jax.Array:
        return self.in_region(state.ball_xy)


@dataclass(frozen=True)
class Region:
    """Point Maze's region heuristic (errors.md §5.5): progress in Gehring-discounted distance to the
    goal inside the desired region, 0 when standing still there, -1 per step outside it."""

    name: Literal["region"] = "region"
    cells: tuple[tuple[int, ...], ...] | None = None  # (row, col) of the region; None: the map's own
    move_threshold: float = param(1e-3, within=(0.0, None))  # m per step: 1e-3 is 0.1 m/s at dt = 0.01
    gamma_shape: float | None = param(None, within=(0.0, 1.0))  # gamma of h; None: the algorithm's gamma
    route_share: float = param(0.9, within=(0.0, 1.0))  # share of steps in the region to "follow" it

    def build(self, env, env_options: dict, field: str = "heuristic",
              folder: str | None = None) -> RegionHeuristic:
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
