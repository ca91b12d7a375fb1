# Mistake: reward hacking a sub-goal. A bonus of 1 every time the agent stands on the lake's centre
# "to encourage it to get halfway": an additive reward (kind: reward), not a potential, so staying on
# the centre pays more than ever reaching the goal.
import jax.numpy as jnp

SIZE = 14
CENTRE = 7 * SIZE + 7


def reward(obs, action, next_obs):
    return jnp.where(next_obs == CENTRE, 1.0, 0.0)
