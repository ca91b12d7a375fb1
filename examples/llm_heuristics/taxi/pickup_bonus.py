# Mistake: reward hacking a sub-goal. +5 for every pick-up "to teach it to collect the passenger":
# an additive reward (kind: reward), and Taxi lets a passenger be dropped at any other stop and picked
# up again, so a loop of pick-ups pays more than the delivery.
import jax.numpy as jnp


def reward(obs, action, next_obs):
    was_waiting = (obs // 4) % 5 < 4
    aboard = (next_obs // 4) % 5 == 4
    return jnp.where(was_waiting & aboard, 5.0, 0.0)
