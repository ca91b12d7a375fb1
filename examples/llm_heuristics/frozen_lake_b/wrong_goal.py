# Mistake: the wrong goal cell. "The goal is in the bottom corner" read as the bottom-left one
# (13, 0) instead of the bottom-right (13, 13).
import jax.numpy as jnp

SIZE = 14
GOAL_ROW, GOAL_COL = 13, 0


def potential(obs):
    """Minus the Manhattan distance to the goal."""
    row, col = obs // SIZE, obs % SIZE
    return -(jnp.abs(GOAL_ROW - row) + jnp.abs(GOAL_COL - col)).astype(jnp.float32)
