# Mistake: ignores the holes. Minus the Manhattan distance to the goal, as if the lake were open:
# cells beside a hole look as good as the safe ones.
import jax.numpy as jnp

SIZE = 14
GOAL_ROW, GOAL_COL = 13, 13


def potential(obs):
    """Closer to the goal (bottom-right corner) is better."""
    row, col = obs // SIZE, obs % SIZE
    return -(jnp.abs(GOAL_ROW - row) + jnp.abs(GOAL_COL - col)).astype(jnp.float32)
