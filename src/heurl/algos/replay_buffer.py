"""A circular replay buffer that is a pytree of fixed-size arrays, with writes that can be masked.

Under ``vmap`` a DQN run that has finished its share of a loop must leave its buffer as it was,
while the others go on writing. ``insert`` takes that as an ``active`` flag and masks the one slot
it writes; keeping the buffer by selecting between its old and new copy would move the whole
buffer every step. (flashbax 0.1.3 works under jit and vmap with JAX 0.10.2, but its ``add`` has no
such flag; ``sac_replay_buffer`` has none either, since SAC's runs all write at every step.)
Sampling is uniform with replacement over the filled slots, as in CleanRL's and
Stable-Baselines3's buffers.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayBuffer:
    storage: Any  # a pytree of [capacity, ...] arrays, one leaf per transition field
    position: jax.Array  # the slot the next transition overwrites
    size: jax.Array  # filled slots


def empty_buffer(example: Any, capacity: int) -> ReplayBuffer:
    """A buffer of ``capacity`` transitions shaped and typed like ``example``."""
    storage = jax.tree.map(lambda x: jnp.zeros((capacity, *jnp.shape(x)), jnp.result_type(x)), example)
    return ReplayBuffer(storage, jnp.int32(0), jnp.int32(0))


def insert(buffer: ReplayBuffer, transition: Any, active: jax.Array) -> ReplayBuffer:
    """``buffer`` with ``transition`` written over its oldest entry; unchanged where ``active`` is False."""
    i = buffer.position
    storage = jax.tree.map(lambda column, x: column.at[i].set(jnp.where(active, x, column[i])),
                           buffer.storage, transition)
    capacity = jax.tree.leaves(buffer.storage)[0].shape[0]
    return ReplayBuffer(storage, jnp.where(active, (i + 1) % capacity, i),
                        jnp.where(active, jnp.minimum(buffer.size + 1, capacity), buffer.size))


def sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Any:
    """``batch_size`` stored transitions drawn uniformly with replacement (at least one must be stored)."""
    rows = jax.random.randint(key, (batch_size,), 0, buffer.size)
    return jax.tree.map(lambda column: column[rows], buffer.storage)
