"""The path heuristic of Frozen Lake: a potential that rises along a recommended route.

Phi is 1 at the start, 2 on the next cell of the path, ..., len(path) at the goal, and
``off_path`` on every other cell, holes included (errors.md §5.3). On FL-A the path is the 28-cell
route down the left edge and along the bottom.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from heurl.heuristics.shaping import PotentialShaping, TerminalPotential


def path_potential_table(path, nrow: int, ncol: int, off_path: float = 0.2) -> np.ndarray:
    """Per-cell potential, indexed by ``row * ncol + col``."""
    table = np.full(nrow * ncol, off_path, dtype=np.float32)
    for i, (r, c) in enumerate(path):
        table[r * ncol + c] = i + 1
    return table


def tabular_shaping(potential_table: np.ndarray, on_route: np.ndarray,
                    terminal_potential: TerminalPotential = "keep") -> PotentialShaping:
    """Potential-based shaping from per-cell tables, for states with a cell index ``pos``."""
    potential, route = jnp.asarray(potential_table), jnp.asarray(on_route)
    return PotentialShaping(potential=lambda state: potential[state.pos],
                            on_route=lambda state: route[state.pos],
                            terminal_potential=terminal_potential)


def path_shaping(path, nrow: int, ncol: int, off_path: float = 0.2,
                 terminal_potential: TerminalPotential = "keep") -> PotentialShaping:
    """Shaping from the path potential; the path itself is the recommended route."""
    on_path = np.zeros(nrow * ncol, dtype=bool)
    on_path[[r * ncol + c for r, c in path]] = True
    return tabular_shaping(path_potential_table(path, nrow, ncol, off_path), on_path, terminal_potential)
