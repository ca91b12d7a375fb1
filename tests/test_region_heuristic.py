"""The Point Maze region heuristic (errors.md §5.5) on hand-placed ball positions."""

import jax.numpy as jnp
import numpy as np
import pytest

from heurl.heuristics import HeuristicParams
from heurl.heuristics.region import RegionHeuristic, discounted_distance


class Ball:
    def __init__(self, xy, goal=(2.0, -2.0)):
        self.ball_xy, self.goal = jnp.asarray(xy, jnp.float32), jnp.asarray(goal, jnp.float32)


# left column and bottom row of a 5x5 interior centred on 0: the PM-A L region
IN_L = lambda xy: (xy[0] < -1.5) | (xy[1] < -1.5)  # noqa: E731
REGION = RegionHeuristic(IN_L)
PARAMS = HeuristicParams(gamma_shape=0.99)


def test_discounted_distance_is_gehrings_and_tends_to_distance_at_gamma_one():
    d = jnp.array([0.0, 1.0, 5.66])
    np.testing.assert_allclose(discounted_distance(d, 0.99), (1 - 0.99 ** d) / 0.01, rtol=1e-5)
    np.testing.assert_allclose(discounted_distance(d, 1.0), d)
    assert float(discounted_distance(jnp.float32(5.66), 0.99)) == pytest.approx(5.53, abs=0.01)  # errors.md


def test_progress_inside_pays_the_drop_in_discounted_distance():
    before, after = Ball((-2.0, 0.0)), Ball((-2.0, -0.05))
    expected = discounted_distance(jnp.linalg.norm(before.ball_xy - before.goal), 0.99) - discounted_distance(
        jnp.linalg.norm(after.ball_xy - before.goal), 0.99)
    term = float(REGION.term(PARAMS, before, after, jnp.bool_(False)))
    assert term == pytest.approx(float(expected)) and 0.02 < term < 0.06  # about 0.05 per fast step
    assert float(REGION.term(PARAMS, after, before, jnp.bool_(False))) == pytest.approx(-term, rel=1e-4)


def test_outside_the_region_costs_one_and_standing_still_inside_is_free():
    assert float(REGION.term(PARAMS, Ball((-2.0, 0.0)), Ball((0.0, 0.0)), jnp.bool_(False))) == -1.0
    still = Ball((-2.0, 0.0))
    assert float(REGION.term(PARAMS, still, Ball((-2.0, 0.0005)), jnp.bool_(False))) == 0.0
    assert bool(REGION.on_route(still)) and not bool(REGION.on_route(Ball((0.0, 0.0))))
