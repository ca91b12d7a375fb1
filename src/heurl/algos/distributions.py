"""The action distributions of PPO's policies: a diagonal Gaussian over a ``Box`` (CleanRL's
``ppo_continuous_action.py``) and a categorical one over a ``Discrete`` space (its ``ppo.py``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from heurl.envs.core import Discrete


def gaussian_log_prob(mean, log_std, action) -> jax.Array:
    """Log density of a diagonal Gaussian, summed over the action's dimensions."""
    z = (action - mean) / jnp.exp(log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2.0 * jnp.pi), axis=-1)


def gaussian_entropy(log_std) -> jax.Array:
    return jnp.sum(0.5 + 0.5 * jnp.log(2.0 * jnp.pi) + log_std, axis=-1)


def categorical_log_prob(logits, action) -> jax.Array:
    """Log-probability of integer ``action`` under softmax(``logits``), torch's Categorical.log_prob."""
    log_p = jax.nn.log_softmax(logits, axis=-1)
    return jnp.take_along_axis(log_p, action[..., None].astype(jnp.int32), axis=-1)[..., 0]


def categorical_entropy(logits) -> jax.Array:
    log_p = jax.nn.log_softmax(logits, axis=-1)
    return -jnp.sum(jnp.exp(log_p) * log_p, axis=-1)


class Gaussian:
    """A diagonal Gaussian over a ``Box``: the network's head is the mean, beside a free log-std."""

    discrete = False

    def __init__(self, space):
        self.num_outputs = int(np.prod(space.shape))
        self.low, self.high = space.low, space.high

    def sample(self, key, head, log_std):
        return head + jnp.exp(log_std) * jax.random.normal(key, head.shape)

    def mode(self, head, log_std):
        return head

    def log_prob(self, head, log_std, action):
        return gaussian_log_prob(head, log_std, action)

    def entropy(self, head, log_std):
        return gaussian_entropy(log_std)  # the log-std is state-independent: one entropy for the batch

    def executed(self, action):
        """What the environment gets: CleanRL's ClipAction wrapper."""
        return jnp.clip(action, self.low, self.high)


class Categorical:
    """A categorical distribution over a ``Discrete`` space: the network's head is the logits."""

    discrete = True

    def __init__(self, space):
        self.num_outputs = int(space.n)

    def sample(self, key, head, log_std):
        return jax.random.categorical(key, head)

    def mode(self, head, log_std):
        return jnp.argmax(head, axis=-1)

    def log_prob(self, head, log_std, action):
        return categorical_log_prob(head, action)

    def entropy(self, head, log_std):
        return categorical_entropy(head).mean()

    def executed(self, action):
        return action


def action_distribution(space) -> Gaussian | Categorical:
    return Categorical(space) if isinstance(space, Discrete) else Gaussian(space)
