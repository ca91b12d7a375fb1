# Mistake: a sign error. Meant "higher closer to the goal" but returns the distance itself, so the
# shaping pays for walking away from the goal.
import jax.numpy as jnp

SIZE = 14


def potential(obs):
    row, col = obs // SIZE, obs % SIZE
    distance = jnp.abs(13 - row) + jnp.abs(13 - col)
    return distance.astype(jnp.float32)  # should be -distance
