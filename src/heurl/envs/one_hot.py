"""An environment whose ``Discrete`` observations are one-hot vectors: the input of PPO's MLPs."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from heurl.envs.core import AutoResetStep, Box, Discrete, step_autoreset


def one_hot(obs, n: int) -> jax.Array:
    """The one-hot vector of the cell ``obs`` among ``n``."""
    return jax.nn.one_hot(obs, n, dtype=jnp.float32)


class OneHotObservations:
    """An environment whose ``Discrete`` observations become one-hot vectors, the input of the MLPs."""

    def __init__(self, env):
        self.env = env
        self.observation_space = Box(0.0, 1.0, (env.observation_space.n,))

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, key):
        obs, state = self.env.reset(key)
        return self._one_hot(obs), state

    def step(self, key, state, action):
        obs, *rest = self.env.step(key, state, action)
        return (self._one_hot(obs), *rest)

    def step_autoreset(self, key, state, action) -> AutoResetStep:
        """The wrapped environment's (fused where it has one: heurl.envs.core), one-hot."""
        out = step_autoreset(self.env, key, state, action)
        return out._replace(obs=self._one_hot(out.obs), next_obs=self._one_hot(out.next_obs))

    def _one_hot(self, obs):
        return one_hot(obs, self.observation_space.shape[0])


def with_vector_observations(env):
    return OneHotObservations(env) if isinstance(env.observation_space, Discrete) else env
