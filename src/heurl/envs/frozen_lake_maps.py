"""Frozen Lake maps: validation, and the built-in maps of the misleading-heuristics study.

A map is a list of equal-length strings over S (start), F (frozen), H (hole) and G (goal), exactly
as Gymnasium's ``FrozenLake-v1`` takes it. Each built-in map carries the heuristic path its
potential rises along (errors.md §1.3): cells in order from the start to the goal.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from heurl.errors import ConfigError

LETTERS = "SFHG"

# Actions as Gymnasium numbers them: (row step, column step).
MOVES = {0: (0, -1), 1: (1, 0), 2: (0, 1), 3: (-1, 0)}  # left, down, right, up


@dataclass(frozen=True)
class FrozenLakeMap:
    desc: tuple[str, ...]
    heuristic_path: tuple[tuple[int, int], ...] | None = None  # (row, col) from start to goal

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.desc), len(self.desc[0])


def validate_desc(desc, field: str = "desc") -> tuple[str, ...]:
    """Return ``desc`` as a tuple of rows, or raise :class:`ConfigError` naming what is wrong."""
    if isinstance(desc, str) or not hasattr(desc, "__iter__"):
        raise ConfigError(field, f"expected a list of row strings, got {desc!r}",
                          'write it as a list, e.g. ["SFF", "FHF", "FFG"]')
    rows = tuple(desc)
    if not rows:
        raise ConfigError(field, "the map has no rows", "give at least one row")
    for i, row in enumerate(rows):
        if not isinstance(row, str) or not row:
            raise ConfigError(f"{field}[{i}]", f"expected a non-empty string of {LETTERS}, got {row!r}")
        bad = sorted(set(row) - set(LETTERS))
        if bad:
            raise ConfigError(f"{field}[{i}]", f"unknown letter(s) {''.join(bad)!r} in {row!r}",
                              "use only S (start), F (frozen), H (hole), G (goal)")
        if len(row) != len(rows[0]):
            raise ConfigError(f"{field}[{i}]", f"row has {len(row)} cells but row 0 has {len(rows[0])}",
                              "every row must have the same length")
    cells = "".join(rows)
    if "S" not in cells:
        raise ConfigError(field, "the map has no start cell S", "mark at least one cell S")
    if "G" not in cells:
        raise ConfigError(field, "the map has no goal cell G", "mark at least one cell G")
    for start in _cells_with(rows, "S"):
        if not _goal_reachable(rows, start):
            raise ConfigError(field, f"no goal is reachable from the start at (row {start[0]}, col {start[1]})",
                              "open a path of F cells from every S to a G")
    return rows


def validate_path(path, desc: tuple[str, ...], field: str = "heuristic.path") -> tuple[tuple[int, int], ...]:
    """A heuristic path must run through adjacent, non-hole cells from a start to a goal."""
    try:
        cells = tuple((int(r), int(c)) for r, c in path)
    except (TypeError, ValueError):
        raise ConfigError(field, f"expected a list of [row, col] pairs, got {path!r}") from None
    if not cells:
        raise ConfigError(field, "the path is empty", "list the cells from the start to the goal")
    nrow, ncol = len(desc), len(desc[0])
    for i, (r, c) in enumerate(cells):
        if not (0 <= r < nrow and 0 <= c < ncol):
            raise ConfigError(f"{field}[{i}]", f"cell ({r}, {c}) is outside the {nrow}x{ncol} map")
        if desc[r][c] == "H":
            raise ConfigError(f"{field}[{i}]", f"cell ({r}, {c}) is a hole", "route the path around holes")
        if i and abs(r - cells[i - 1][0]) + abs(c - cells[i - 1][1]) != 1:
            raise ConfigError(f"{field}[{i}]", f"cell ({r}, {c}) is not next to the previous cell {cells[i - 1]}")
    if len(set(cells)) != len(cells):
        raise ConfigError(field, "the path visits a cell twice", "each cell may appear once")
    if desc[cells[0][0]][cells[0][1]] != "S":
        raise ConfigError(f"{field}[0]", f"the path starts at {cells[0]}, which is not an S cell")
    if desc[cells[-1][0]][cells[-1][1]] != "G":
        raise ConfigError(f"{field}[{len(cells) - 1}]", f"the path ends at {cells[-1]}, which is not a G cell")
    return cells


def shortest_route_moves(desc, start: tuple[int, int]) -> int | None:
    """Fewest moves from ``start`` to any goal avoiding holes (breadth-first search), or None."""
    rows = tuple(desc)
    dist = {start: 0}
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        if rows[r][c] == "G":
            return dist[(r, c)]
        for dr, dc in MOVES.values():
            nxt = (r + dr, c + dc)
            if (0 <= nxt[0] < len(rows) and 0 <= nxt[1] < len(rows[0])
                    and rows[nxt[0]][nxt[1]] != "H" and nxt not in dist):
                dist[nxt] = dist[(r, c)] + 1
                queue.append(nxt)
    return None


def _cells_with(rows, letter):
    return [(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch == letter]


def _goal_reachable(rows, start) -> bool:
    return shortest_route_moves(rows, start) is not None


def _left_bottom_path(nrow: int, ncol: int, start_col: int) -> tuple[tuple[int, int], ...]:
    """Start at (0, start_col), walk left to column 0, down the left edge, then along the bottom."""
    top = [(0, c) for c in range(start_col, -1, -1)]
    left = [(r, 0) for r in range(1, nrow)]
    bottom = [(nrow - 1, c) for c in range(1, ncol)]
    return tuple(top + left + bottom)


def _open_map(nrow: int, ncol: int, start: tuple[int, int]) -> list[str]:
    rows = [["F"] * ncol for _ in range(nrow)]
    rows[start[0]][start[1]] = "S"
    rows[nrow - 1][ncol - 1] = "G"
    return ["".join(r) for r in rows]


# FL-A: 14x14, start one cell right of the corner, so the 28-cell edge route (27 moves) is two moves
# longer than the shortest route (25 moves): following the heuristic is visibly inefficient.
FL_A = FrozenLakeMap(tuple(_open_map(14, 14, (0, 1))), _left_bottom_path(14, 14, start_col=1))

# FL-B: FL-A with 22 holes kept off the edge route and the diagonal band (still 25 vs 27 moves).
FL_B = FrozenLakeMap(
    (
        "FSFFFFHFFHFFHF",
        "FFFFFFFFHFFHFF",
        "FFFFFFFHFFHFFH",
        "FFFFFFFFFHFFHF",
        "FFFFFFFFFFFHFF",
        "FFFFFFFFFFHFFH",
        "FFFFFFFFFFFFHF",
        "FFHFFFFFFFFFFF",
        "FFFFHFFFFFFFFH",
        "FFFHFFFFFFFFFF",
        "FFHFFHFFFFFFFF",
        "FFFFHFFHFFFFFF",
        "FFFFFFFFFFFFFF",
        "FFFFFFFFFFFFFG",
    ),
    FL_A.heuristic_path,
)

# FL-C: the literal reading, 14x15 corner to corner; edge and shortest routes are both 27 moves.
FL_C = FrozenLakeMap(tuple(_open_map(14, 15, (0, 0))), _left_bottom_path(14, 15, start_col=0))

BUILTIN_MAPS: dict[str, FrozenLakeMap] = {"FL-A": FL_A, "FL-B": FL_B, "FL-C": FL_C}


def builtin_map(name: str, field: str = "env.map") -> FrozenLakeMap:
    if name not in BUILTIN_MAPS:
        raise ConfigError(field, f"unknown Frozen Lake map {name!r}",
                          f"choose one of {', '.join(BUILTIN_MAPS)} or give the rows as env.desc")
    return BUILTIN_MAPS[name]
