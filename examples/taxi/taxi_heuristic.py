"""A potential for Gymnasium's Taxi, as a person (or a language model) might first write it: walk to the
passenger, then to the destination. It ignores Taxi's walls, so it can mislead."""

import jax.numpy as jnp

STANDS = jnp.array([[0, 0], [0, 4], [4, 0], [4, 3]])  # Taxi's four stands R, G, Y, B as (row, col)


def potential(obs):
    """Higher closer to the passenger, then, once aboard, higher closer to the destination."""
    destination = obs % 4
    passenger = (obs // 4) % 5  # 0-3: waiting at that stand; 4: in the taxi
    col = (obs // 20) % 5
    row = obs // 100
    aboard = passenger == 4
    target = jnp.where(aboard, STANDS[destination], STANDS[jnp.minimum(passenger, 3)])
    distance = jnp.abs(row - target[0]) + jnp.abs(col - target[1])
    return jnp.where(aboard, 10, 0) - distance  # integers: heurl casts the potential to float32
