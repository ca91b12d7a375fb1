# Mistake: the wrong goal. Heads for the destination whether or not the passenger is aboard: the
# pick-up, the sub-task every episode starts with, is forgotten.
import jax.numpy as jnp

STOP_ROW = jnp.array([0, 0, 4, 4])
STOP_COL = jnp.array([0, 4, 0, 3])


def potential(obs):
    row, col, destination = obs // 100, (obs // 20) % 5, obs % 4
    return -(jnp.abs(row - STOP_ROW[destination]) + jnp.abs(col - STOP_COL[destination])).astype(jnp.float32)
