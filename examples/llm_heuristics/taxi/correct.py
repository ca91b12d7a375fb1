# Mistake: none. Minus the steps left to finish: drive to the passenger, pick up, drive to the
# destination, drop off, with distances by breadth-first search around Taxi's walls.
from collections import deque

import jax.numpy as jnp

WALLS = [  # Gymnasium's Taxi map: "|" between two cells is a wall, ":" is open
    "+---------+",
    "|R: | : :G|",
    "| : | : : |",
    "| : : : : |",
    "| | : | : |",
    "|Y| : |B: |",
    "+---------+",
]
STOPS = [(0, 0), (0, 4), (4, 0), (4, 3)]  # R, G, Y, B


def _neighbours(r, c):
    if r > 0:
        yield r - 1, c
    if r < 4:
        yield r + 1, c
    if c < 4 and WALLS[1 + r][2 * c + 2] == ":":
        yield r, c + 1
    if c > 0 and WALLS[1 + r][2 * c] == ":":
        yield r, c - 1


def _distances():
    table = [[[[0] * 5 for _ in range(5)] for _ in range(5)] for _ in range(5)]  # [r0][c0][r1][c1]
    for r0 in range(5):
        for c0 in range(5):
            seen = {(r0, c0): 0}
            queue = deque([(r0, c0)])
            while queue:
                cell = queue.popleft()
                for nxt in _neighbours(*cell):
                    if nxt not in seen:
                        seen[nxt] = seen[cell] + 1
                        queue.append(nxt)
            for (r1, c1), d in seen.items():
                table[r0][c0][r1][c1] = d
    return jnp.array(table, dtype=jnp.float32)


DISTANCE = _distances()
STOP_ROW = jnp.array([r for r, _ in STOPS])
STOP_COL = jnp.array([c for _, c in STOPS])


def decode(obs):
    return obs // 100, (obs // 20) % 5, (obs // 4) % 5, obs % 4  # taxi row, taxi col, passenger, destination


def potential(obs):
    row, col, passenger, destination = decode(obs)
    waiting = passenger < 4
    at = jnp.minimum(passenger, 3)
    to_destination = DISTANCE[STOP_ROW[at], STOP_COL[at], STOP_ROW[destination], STOP_COL[destination]]
    steps_waiting = DISTANCE[row, col, STOP_ROW[at], STOP_COL[at]] + 1 + to_destination + 1
    steps_riding = DISTANCE[row, col, STOP_ROW[destination], STOP_COL[destination]] + 1
    return -jnp.where(waiting, steps_waiting, steps_riding)
