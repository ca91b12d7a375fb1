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

import jax
import jax.numpy as jnp

from heurl.heuristics.params import HeuristicParams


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
