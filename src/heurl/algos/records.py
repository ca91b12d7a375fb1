"""Names of the evaluation arrays every algorithm returns, so the study and report layers need no
algorithm-specific code.

``eval/*`` arrays have one entry per evaluation checkpoint (``eval/x``: training episodes or steps
so far). An evaluation episode follows the heuristic's route if it succeeds and at least the
heuristic's ``route_threshold`` share of its states lie on the route.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def evaluation_records(x: jax.Array, totals: dict, prefix: str = "eval") -> dict[str, jax.Array]:
    """``totals`` hold per-episode values shaped ``[checkpoints, episodes]``."""
    success = totals["success"]
    heuristic_route = success & totals["on_route"]
    return {
        f"{prefix}/x": x,
        f"{prefix}/success_rate": success.mean(-1),
        f"{prefix}/task_return": totals["task_return"].mean(-1),
        f"{prefix}/shaped_return": (totals["task_return"] + totals["true_heuristic"]).mean(-1),
        f"{prefix}/length": totals["length"].mean(-1),
        f"{prefix}/route_heuristic": heuristic_route.mean(-1),
        f"{prefix}/route_other": (success & ~heuristic_route).mean(-1),
        f"{prefix}/route_fail": (~success).mean(-1),
    }


def route_share(start_on_route: jax.Array, on_route: jax.Array, active: jax.Array) -> jax.Array:
    """Share of an episode's states (start included) on the heuristic's route; ``[steps]`` inputs."""
    on = start_on_route.astype(jnp.float32) + jnp.sum(active & on_route)
    return on / (1.0 + jnp.sum(active))
