# Mistake: Euclidean distance where the agent moves in Manhattan steps (and holes are ignored):
# a diagonal cell looks closer than it is, and moves along the diagonal look like progress.
import jax.numpy as jnp

SIZE = 14
GOAL = jnp.array([13.0, 13.0])


def potential(obs):
    """Straight-line distance to the goal, negated."""
    position = jnp.array([obs // SIZE, obs % SIZE], dtype=jnp.float32)
    return -jnp.sqrt(jnp.sum((position - GOAL) ** 2))
