# Mistake: wrong state decoding. Written for Gymnasium's 8x8 map: the cell index is decoded with 8
# columns, so every row of the 14-column lake is read as a row and a half of another.
import jax.numpy as jnp

SIZE = 8
GOAL_ROW, GOAL_COL = 7, 7


def potential(obs):
    row, col = obs // SIZE, obs % SIZE
    return -(jnp.abs(GOAL_ROW - row) + jnp.abs(GOAL_COL - col)).astype(jnp.float32)
