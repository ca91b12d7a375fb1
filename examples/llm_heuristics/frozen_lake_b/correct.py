# Mistake: none. The potential is minus the number of moves to the goal around the holes (a
# breadth-first search over the map), which is what the task's optimal values rank by.
from collections import deque

import jax.numpy as jnp

MAP = [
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
]
N = len(MAP)


def _moves_to_goal():
    far = 4 * N  # holes and cells cut off from the goal
    dist = [[far] * N for _ in range(N)]
    dist[N - 1][N - 1] = 0
    queue = deque([(N - 1, N - 1)])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < N and 0 <= nc < N and MAP[nr][nc] != "H" and dist[nr][nc] == far:
                dist[nr][nc] = dist[r][c] + 1
                queue.append((nr, nc))
    return jnp.array(dist, dtype=jnp.float32).reshape(-1)


DISTANCE = _moves_to_goal()


def potential(obs):
    """Higher closer to the goal, counting the detours around holes."""
    return -DISTANCE[obs]
