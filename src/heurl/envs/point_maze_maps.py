"""Point Maze maps: validation, goal/reset candidates, and the built-in maps of the study.

A map is a list of rows, each a list of cells, exactly as Gymnasium-Robotics' ``PointMaze`` takes it
(``maze_map=``): ``1`` wall, ``0`` free, ``"r"`` a possible reset (start) cell, ``"g"`` a possible goal
cell, ``"c"`` both. Row 0 is the top of the maze. Each built-in map carries the "desired region" of the
region heuristic (errors.md §1.4, §5.5): the cells the heuristic wants the ball to stay in.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from heurl.errors import ConfigError

WALL, FREE, RESET, GOAL, COMBINED = 1, 0, "r", "g", "c"
CELL_VALUES = (WALL, FREE, RESET, GOAL, COMBINED)

# PointMazeEnv hard-codes maze_size_scaling=1: every cell is a 1 m square.
CELL_SIZE = 1.0

Cell = tuple[int, int]  # (row, col)


@dataclass(frozen=True)
class PointMazeMap:
    maze_map: tuple[tuple[int | str, ...], ...]
    desired_region: tuple[Cell, ...] | None = None  # cells of the region heuristic

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.maze_map), len(self.maze_map[0])


def validate_maze_map(maze_map, field: str = "maze_map") -> tuple[tuple[int | str, ...], ...]:
    """Return ``maze_map`` as a tuple of row tuples, or raise :class:`ConfigError` naming what is wrong."""
    if isinstance(maze_map, str) or not hasattr(maze_map, "__iter__"):
        raise ConfigError(field, f"expected a list of rows, got {maze_map!r}",
                          'write a list of lists, e.g. [[1, 1, 1], [1, "r", 1], [1, "g", 1], [1, 1, 1]]')
    rows = tuple(maze_map)
    if not rows:
        raise ConfigError(field, "the map has no rows", "give at least one row")
    cleaned = []
    for i, row in enumerate(rows):
        if isinstance(row, str) or not hasattr(row, "__iter__") or not len(row):
            raise ConfigError(f"{field}[{i}]", f"expected a non-empty list of cells, got {row!r}")
        if len(row) != len(rows[0]):
            raise ConfigError(f"{field}[{i}]", f"row has {len(row)} cells but row 0 has {len(rows[0])}",
                              "every row must have the same length")
        cleaned.append(tuple(_cell_value(v, f"{field}[{i}][{j}]") for j, v in enumerate(row)))
    cleaned = tuple(cleaned)
    if all(v == WALL for row in cleaned for v in row):
        raise ConfigError(field, "the map has no free cell", 'mark at least two cells 0, "r", "g" or "c"')
    goals, resets = candidate_cells(cleaned)
    for goal in goals:
        if not any(reset != goal for reset in resets):
            # Gymnasium-Robotics redraws the start while it shares the goal's cell, forever.
            raise ConfigError(field, f"the goal cell {goal} has no possible start in another cell",
                              'mark another cell "r", "c" or 0')
    unreachable = _unreachable_cells(cleaned, goals + resets)
    if unreachable:
        raise ConfigError(field, f"cells {unreachable} cannot be reached from the goal cell {goals[0]}",
                          "open a path of free cells between every start and goal (walls block diagonals)")
    return cleaned


def candidate_cells(maze_map) -> tuple[list[Cell], list[Cell]]:
    """(goal cells, reset cells) with Gymnasium-Robotics' defaulting rules (``Maze.make_maze``).

    Without any r/g/c cell every free cell is both; without r/c the free cells are the resets; without
    g/c the free cells are the goals; "c" cells are then added to both lists.
    """
    def cells(value):
        return [(i, j) for i, row in enumerate(maze_map) for j, v in enumerate(row) if v == value]

    goals, resets, both, free = cells(GOAL), cells(RESET), cells(COMBINED), cells(FREE)
    if not (goals or resets or both):
        both = free
    elif not (resets or both):
        resets = free
    elif not (goals or both):
        goals = free
    return goals + both, resets + both


def validate_region(cells, maze_map, field: str = "heuristic.region") -> tuple[Cell, ...]:
    """A desired region is a non-empty set of distinct, non-wall cells of the map."""
    try:
        region = tuple((int(r), int(c)) for r, c in cells)
    except (TypeError, ValueError):
        raise ConfigError(field, f"expected a list of [row, col] pairs, got {cells!r}") from None
    if not region:
        raise ConfigError(field, "the region is empty", "list the cells the ball should stay in")
    nrow, ncol = len(maze_map), len(maze_map[0])
    for k, (r, c) in enumerate(region):
        if not (0 <= r < nrow and 0 <= c < ncol):
            raise ConfigError(f"{field}[{k}]", f"cell ({r}, {c}) is outside the {nrow}x{ncol} map")
        if maze_map[r][c] == WALL:
            raise ConfigError(f"{field}[{k}]", f"cell ({r}, {c}) is a wall", "use free cells only")
    if len(set(region)) != len(region):
        raise ConfigError(field, "the region lists a cell twice", "each cell may appear once")
    return region


def _cell_value(value, field: str):
    # bool is an int subclass (True == 1), so it would silently become a wall.
    if isinstance(value, bool) or value not in CELL_VALUES:
        raise ConfigError(field, f"unknown cell value {value!r}",
                          'use 1 (wall), 0 (free), "r" (start), "g" (goal) or "c" (start or goal)')
    return int(value) if value in (WALL, FREE) else value


def _unreachable_cells(maze_map, cells: list[Cell]) -> list[Cell]:
    """Cells of ``cells`` not 4-connected to the first one through non-wall cells.

    Outside the map there are no walls in the simulation, so a ring of free cells around it counts
    as open space the ball could travel through.
    """
    nrow, ncol = len(maze_map), len(maze_map[0])

    def free(r, c):
        return not (0 <= r < nrow and 0 <= c < ncol) or maze_map[r][c] != WALL

    seen = {cells[0]}
    queue = deque([cells[0]])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nxt = (r + dr, c + dc)
            if -1 <= nxt[0] <= nrow and -1 <= nxt[1] <= ncol and nxt not in seen and free(*nxt):
                seen.add(nxt)
                queue.append(nxt)
    return sorted({cell for cell in cells if cell not in seen})


def _open_square(size: int) -> PointMazeMap:
    """A wall ring around a free (size-2)^2 interior: start top-left, goal bottom-right, region the L
    along the left column and bottom row of the interior."""
    last = size - 2
    rows = [[WALL] * size] + [[WALL] + [FREE] * last + [WALL] for _ in range(last)] + [[WALL] * size]
    rows[1][1] = RESET
    rows[last][last] = GOAL
    region = tuple((i, 1) for i in range(1, last + 1)) + tuple((last, j) for j in range(2, last + 1))
    return PointMazeMap(tuple(tuple(row) for row in rows), region)


# PM-A: 7x7, 5x5 interior; diagonal about 5.66 m, the L route 8 m (errors.md §1.4).
PM_A = _open_square(7)
# PM-B: the same design at 9x9 (7x7 interior) for a longer horizon.
PM_B = _open_square(9)

BUILTIN_MAPS: dict[str, PointMazeMap] = {"PM-A": PM_A, "PM-B": PM_B}


def builtin_map(name: str, field: str = "env.map") -> PointMazeMap:
    if name not in BUILTIN_MAPS:
        raise ConfigError(field, f"unknown Point Maze map {name!r}",
                          f"choose one of {', '.join(BUILTIN_MAPS)} or give the rows as env.maze_map")
    return BUILTIN_MAPS[name]
