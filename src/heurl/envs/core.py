"""The functional environment interface that every heurl environment follows.

An environment is an immutable object holding only static description (a map, a time limit);
everything that changes lives in an explicit state, so ``reset`` and ``step`` are pure functions
that ``jax.jit`` and ``jax.vmap`` can transform, as in gymnax:

    obs, state = env.reset(key)
    obs, state, reward, terminated, truncated, info = env.step(key, state, action)

``step`` does not reset by itself; training loops use :func:`step_autoreset`, which keeps the
state the transition reached (heuristics and evaluation need it) apart from the state to continue
from.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp


class Discrete(NamedTuple):
    """``n`` integer values ``0 .. n-1``."""

    n: int


class Box(NamedTuple):
    """Real vectors of ``shape`` between ``low`` and ``high`` (scalars or arrays, element-wise)."""

    low: Any
    high: Any
    shape: tuple[int, ...]


class Environment(Protocol):
    observation_space: Discrete | Box
    action_space: Discrete | Box

    def reset(self, key: jax.Array) -> tuple[jax.Array, Any]: ...

    def step(
        self, key: jax.Array, state: Any, action: jax.Array
    ) -> tuple[jax.Array, Any, jax.Array, jax.Array, jax.Array, dict]: ...


class AutoResetStep(NamedTuple):
    obs: jax.Array  # what the agent acts on next: the reset observation where the episode ended
    state: Any  # the state to continue from
    next_obs: jax.Array  # observation of the state the transition reached, for bootstrapping
    next_state: Any  # the state the transition reached, before any reset
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array


def step_autoreset(env: Environment, key: jax.Array, state: Any, action: jax.Array) -> AutoResetStep:
    """One step of ``env``; where the episode ends, continue from a fresh reset."""
    step_key, reset_key = jax.random.split(key)
    next_obs, next_state, reward, terminated, truncated, _ = env.step(step_key, state, action)
    reset_obs, reset_state = env.reset(reset_key)
    done = terminated | truncated
    obs = jnp.where(done, reset_obs, next_obs)
    continue_state = jax.tree.map(lambda r, n: jnp.where(done, r, n), reset_state, next_state)
    return AutoResetStep(obs, continue_state, next_obs, next_state, reward, terminated, truncated)
