# Mistake: a sign error. Returns the steps left instead of minus them: the shaping pays for driving
# away from the passenger and the destination.
import jax.numpy as jnp

STOP_ROW = jnp.array([0, 0, 4, 4])
STOP_COL = jnp.array([0, 4, 0, 3])


def potential(obs):
    row, col, passenger, destination = obs // 100, (obs // 20) % 5, (obs // 4) % 5, obs % 4
    at = jnp.minimum(passenger, 3)
    manhattan = lambda r0, c0, r1, c1: jnp.abs(r0 - r1) + jnp.abs(c0 - c1)  # noqa: E731
    to_destination = manhattan(STOP_ROW[at], STOP_COL[at], STOP_ROW[destination], STOP_COL[destination])
    waiting = manhattan(row, col, STOP_ROW[at], STOP_COL[at]) + 1 + to_destination + 1
    riding = manhattan(row, col, STOP_ROW[destination], STOP_COL[destination]) + 1
    return jnp.where(passenger < 4, waiting, riding).astype(jnp.float32)  # should be negated
