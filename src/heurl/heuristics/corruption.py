"""Corruption of a heuristic term: the error models of the misleading-heuristics study (errors.md §5.4).

Sign flip: with probability e the learner gets r - F instead of r + F. Noise: with probability rho
it gets F + U(-n, n). Each transition draws afresh. The uniform draws come from their own key
stream, so at one seed the flipped transitions at e = 0.1 are a subset of those at e = 0.2 and the
agent's own random choices do not depend on e.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from heurl.heuristics.params import HeuristicParams

DRAWS_PER_TRANSITION = 2  # flip test; noise test and value


def corrupt(draws: jax.Array, term: jax.Array, params: HeuristicParams) -> tuple[jax.Array, jax.Array]:
    """Return ``(corrupted term, flipped)`` from ``DRAWS_PER_TRANSITION`` uniforms in [0, 1).

    One uniform u decides both whether noise is added (u < rho) and how much: given u < rho,
    u / rho is again uniform on [0, 1). Random numbers dominate the cost of a tabular step.
    """
    flipped = draws[0] < params.error_rate
    noisy = draws[1] < params.noise_rate
    noise = params.noise_scale * (2.0 * draws[1] / jnp.where(noisy, params.noise_rate, 1.0) - 1.0)
    out = jnp.where(flipped, -term, term)
    return jnp.where(noisy, out + noise, out), flipped


def corruption_draws(key: jax.Array, shape: tuple[int, ...] = ()) -> jax.Array:
    """Uniform draws for ``shape`` transitions, laid out ``[..., DRAWS_PER_TRANSITION]``."""
    return jax.random.uniform(key, (*shape, DRAWS_PER_TRANSITION))
