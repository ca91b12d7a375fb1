"""An environment whose state also records the observation and the action that reached it.

heurl's heuristics are functions of states (``term(params, state, next_state, terminated)``); a
heuristic written against what the agent sees, ``potential(obs)`` or ``reward(obs, action,
next_obs)`` (``potential_table``, ``python``), reads them from this state. heurl wraps an
environment in it only where the study's heuristic asks for observations, so built-in tasks keep
their states. Attribute access falls through to the wrapped environment and state, so route figures
(``state.ball_xy``) and environment-specific checks still find what they read.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from heurl.envs.core import Discrete


@struct.dataclass
class ObservedState:
    inner: Any
    obs: jax.Array  # the observation of this state
    action: jax.Array  # the action of the step that reached it (zeros after a reset)

    def __getattr__(self, name):
        if name in ("inner", "obs", "action") or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.inner, name)


class ObservedEnv:
    def __init__(self, env):
        self.unwrapped = getattr(env, "unwrapped", env)
        self.env = env

    def __getattr__(self, name):
        if name in ("env", "unwrapped"):
            raise AttributeError(name)
        return getattr(self.env, name)

    def _no_action(self):
        space = self.env.action_space
        if isinstance(space, Discrete):
            return jnp.int32(0)
        return jnp.zeros(space.shape, jnp.float32)

    def reset(self, key):
        obs, state = self.env.reset(key)
        return obs, ObservedState(state, obs, self._no_action())

    def hold(self, state: ObservedState, active):
        """The inner environment's ``hold`` (``heurl.envs.core.step_kept``), if it has one."""
        hold = getattr(type(self.env), "hold", None)
        return state if hold is None else state.replace(inner=self.env.hold(state.inner, active))

    def step(self, key, state: ObservedState, action):
        obs, inner, *rest = self.env.step(key, state.inner, action)
        recorded = jnp.asarray(action, self._no_action().dtype).reshape(self._no_action().shape)
        return (obs, ObservedState(inner, obs, recorded), *rest)
