"""The heuristic of a task studied without guidance: a term of zero everywhere, never on a route."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from heurl.heuristics.shaping import PotentialShaping


@dataclass(frozen=True)
class NoHeuristic:
    """A heuristic term of zero everywhere: for tasks studied without guidance."""

    name: Literal["none"] = "none"
    gamma_shape: float | None = None

    def build(self, env, env_options: dict, field: str = "heuristic",
              folder: str | None = None) -> PotentialShaping:
        import jax.numpy as jnp

        return PotentialShaping(potential=lambda state: jnp.float32(0.0), on_route=lambda state: jnp.bool_(False))
