"""The numbers that say how one run uses and corrupts its heuristic.

They are a JAX pytree of floats so that runs differing only in them (error rates, noise levels,
with or without heuristic) train side by side in one vmapped program.
"""

from __future__ import annotations

import jax
from flax import struct


@struct.dataclass
class HeuristicParams:
    scale: jax.Array | float = 1.0  # weight of the heuristic term in what the learner sees; 0 = no heuristic
    gamma_shape: jax.Array | float = 0.99  # discount of the potential difference (errors.md §5.3)
    error_rate: jax.Array | float = 0.0  # e: probability that a transition's term has its sign flipped
    noise_rate: jax.Array | float = 0.0  # rho: probability that a transition's term gets uniform noise
    noise_scale: jax.Array | float = 0.0  # n: the noise is U(-n, n)
