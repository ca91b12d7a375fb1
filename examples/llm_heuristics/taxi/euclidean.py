# Mistake: Euclidean distance where the taxi moves in Manhattan steps (and walls are ignored).
import jax.numpy as jnp

STOP_ROW = jnp.array([0.0, 0.0, 4.0, 4.0])  # R, G, Y, B
STOP_COL = jnp.array([0.0, 4.0, 0.0, 3.0])


def potential(obs):
    row, col, passenger, destination = obs // 100, (obs // 20) % 5, (obs // 4) % 5, obs % 4
    at = jnp.minimum(passenger, 3)
    dist = lambda r0, c0, r1, c1: jnp.sqrt((r0 - r1) ** 2 + (c0 - c1) ** 2)  # noqa: E731
    to_destination = dist(STOP_ROW[at], STOP_COL[at], STOP_ROW[destination], STOP_COL[destination])
    waiting = dist(row, col, STOP_ROW[at], STOP_COL[at]) + 1 + to_destination + 1
    riding = dist(row, col, STOP_ROW[destination], STOP_COL[destination]) + 1
    return -jnp.where(passenger < 4, waiting, riding)
