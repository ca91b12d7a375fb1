"""Point Maze: maps and their validation, the functional interface, physics sanity, the map image.

Runs without MuJoCo (the analytic backend needs none); test_point_maze_conformance.py checks the
semantics against Gymnasium-Robotics.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import heurl.envs as envs
from heurl.envs.core import step_autoreset
from heurl.envs.point_maze import MapObservation, PointMazeState
from heurl.envs.point_maze_maps import (BUILTIN_MAPS, builtin_map, candidate_cells, validate_maze_map,
                                        validate_region)
from heurl.errors import ConfigError

OPEN = [[1, 1, 1, 1], [1, 0, 0, 1], [1, 0, 0, 1], [1, 1, 1, 1]]


@pytest.mark.parametrize("maze_map, field, words", [
    ("1111", "maze_map", "list of rows"),
    ([], "maze_map", "no rows"),
    ([[1, 1, 1], [1, 0], [1, 1, 1]], "maze_map[1]", "row has 2 cells"),
    ([[1, 1, 1], [1, "x", 1], [1, 1, 1]], "maze_map[1][1]", "unknown cell value 'x'"),
    ([[1, 1, 1], [1, 2, 1], [1, 1, 1]], "maze_map[1][1]", "unknown cell value 2"),
    ([[1, 1, 1], [1, True, 1], [1, 1, 1]], "maze_map[1][1]", "unknown cell value True"),
    ([[1, 1], [1, 1]], "maze_map", "no free cell"),
    ([[1, 1, 1], [1, "c", 1], [1, 1, 1]], "maze_map", "no possible start in another cell"),
    ([[1, 1, 1, 1, 1], [1, "r", 1, "g", 1], [1, 1, 1, 1, 1]], "maze_map", "cannot be reached"),
    # only a diagonal between them
    ([[1, 1, 1, 1], [1, "r", 1, 1], [1, 1, "g", 1], [1, 1, 1, 1]], "maze_map", "cannot be reached"),
])
def test_bad_maps_name_the_field(maze_map, field, words):
    with pytest.raises(ConfigError) as err:
        validate_maze_map(maze_map)
    assert err.value.field == field and words in err.value.problem


def test_open_border_is_open_space():
    # No walls outside the map in the simulation: start and goal connect around the outside.
    maze = [[0, 0, 0, 0], [1, 1, 1, 0], ["r", 1, "g", 0]]
    assert validate_maze_map(maze)[2] == ("r", 1, "g", 0)


def test_candidate_defaulting_rules():
    assert candidate_cells(OPEN) == ([(1, 1), (1, 2), (2, 1), (2, 2)], [(1, 1), (1, 2), (2, 1), (2, 2)])
    only_r = [[1, 1, 1], [1, "r", 1], [1, 0, 1], [1, 1, 1]]
    assert candidate_cells(only_r) == ([(2, 1)], [(1, 1)])
    g_and_c = [[1, 1, 1], [1, "g", 1], [1, "c", 1], [1, 0, 1], [1, 1, 1]]
    assert candidate_cells(g_and_c) == ([(1, 1), (2, 1)], [(2, 1)])


@pytest.mark.parametrize("name, size", [("PM-A", 7), ("PM-B", 9)])
def test_builtin_maps(name, size):
    pm = builtin_map(name)
    last = size - 2
    assert pm.shape == (size, size)
    assert candidate_cells(pm.maze_map) == ([(last, last)], [(1, 1)])
    assert sum(v == 1 for row in pm.maze_map for v in row) == 4 * (size - 1)  # the ring, nothing inside
    expected = {(i, 1) for i in range(1, last + 1)} | {(last, j) for j in range(1, last + 1)}
    assert set(pm.desired_region) == expected and len(pm.desired_region) == 2 * last - 1
    assert validate_region(pm.desired_region, pm.maze_map) == pm.desired_region
    assert set(BUILTIN_MAPS) == {"PM-A", "PM-B"}


def test_bad_regions_and_options():
    pm = builtin_map("PM-A")
    with pytest.raises(ConfigError, match="is a wall"):
        validate_region([(0, 0)], pm.maze_map)
    with pytest.raises(ConfigError, match="twice"):
        validate_region([(1, 1), (1, 1)], pm.maze_map)
    bad = [({"map": "PM-Z"}, "map"), ({"map": "PM-A", "maze_map": OPEN}, "map"),
           ({"physics": "bullet"}, "physics"), ({"reward_type": "shaped"}, "reward_type"),
           ({"max_episode_steps": 0}, "max_episode_steps"), ({"continuing_task": 1}, "continuing_task"),
           ({"pixels_per_cell": 0}, "pixels_per_cell")]
    for options, field in bad:
        with pytest.raises(ConfigError) as err:
            envs.make("PointMaze", **options)
        assert err.value.field == field, options


def test_cell_of_inverts_cell_center_and_floors():
    env = envs.make("PointMaze", map="PM-A")
    cells = jnp.array([(r, c) for r in range(7) for c in range(7)])
    centers = env.cell_center(cells)
    np.testing.assert_array_equal(centers[0], [-3.0, 3.0])
    np.testing.assert_array_equal(env.cell_of(centers), cells)
    np.testing.assert_array_equal(env.cell_of(centers + 0.499), cells)
    # On a boundary, floor: x = -2.5 is column 1's left edge, y = 2.5 row 1's top edge.
    np.testing.assert_array_equal(env.cell_of(jnp.array([-2.5, 2.5])), [1, 1])
    np.testing.assert_array_equal(env.cell_of(jnp.array([-2.5001, 2.5001])), [0, 0])


def test_reset_and_step_jit_and_vmap():
    env = envs.make("PointMaze", map="PM-A", max_episode_steps=5)
    keys = jax.random.split(jax.random.key(0), 16)
    obs, state = jax.jit(jax.vmap(env.reset))(keys)
    assert obs.shape == (16, 8) and obs.dtype == jnp.float32 and state.time.dtype == jnp.int32
    actions = jax.random.uniform(jax.random.key(1), (16, 2), minval=-1, maxval=1)
    out = jax.jit(jax.vmap(env.step))(keys, state, actions)
    obs, state, reward, terminated, truncated, info = out
    assert obs.shape == (16, 8) and reward.shape == terminated.shape == truncated.shape == (16,)
    assert state.ball_xy.dtype == jnp.float32 and info["success"].shape == (16,)
    auto = jax.jit(jax.vmap(lambda k, s, a: step_autoreset(env, k, s, a)))(keys, state, actions)
    assert auto.obs.shape == (16, 8)


def test_truncates_at_the_limit_together_with_termination():
    env = envs.make("PointMaze", map="PM-A", max_episode_steps=3)
    goal = jnp.array([2.0, -2.0])
    state = PointMazeState(ball_xy=goal + 0.1, ball_velocity=jnp.zeros(2), goal=goal, time=jnp.int32(2))
    _, state, reward, terminated, truncated, info = jax.jit(env.step)(jax.random.key(0), state, jnp.zeros(2))
    assert float(reward) == 1.0 and bool(terminated) and bool(truncated) and bool(info["success"])
    assert int(state.time) == 3


def test_free_flight_dynamics_and_walls_stop_the_ball():
    """Full throttle: 100 N on 4.19 kg, damping 1 integrated implicitly, speed clipped to 5 m/s."""
    env = envs.make("PointMaze", map="PM-A", max_episode_steps=1000)
    state = PointMazeState(ball_xy=jnp.array([-2.0, 0.0]), ball_velocity=jnp.zeros(2),
                           goal=jnp.array([2.0, -2.0]), time=jnp.int32(0))
    step = jax.jit(env.step)
    _, first, *_ = step(jax.random.key(0), state, jnp.array([1.0, 0.0]))
    mass = 1000 * 4 / 3 * np.pi * 0.1**3
    np.testing.assert_allclose(float(first.ball_velocity[0]), 0.01 * 100 / (mass + 0.01), rtol=1e-5)
    speeds, xs = [], []
    for _ in range(200):  # run into the right wall at full speed, then keep pushing
        _, state, *_ = step(jax.random.key(0), state, jnp.array([1.0, 0.0]))
        speeds.append(float(state.ball_velocity[0]))
        xs.append(float(state.ball_xy[0]))
    assert 5.2 < max(speeds) < 5.25  # clipped to 5 before each step, then one step of push
    assert 2.39 < xs[-1] < 2.4  # resting against the wall face at 2.5 m, ball radius 0.1 m
    assert max(xs) < 2.45  # it dents the soft contact but does not pass


def test_map_observation_image():
    env = envs.make("PointMaze", map="PM-A", map_observation=True)
    plain = envs.make("PointMaze", map="PM-A")
    obs, state = jax.jit(env.reset)(jax.random.key(3))
    assert isinstance(obs, MapObservation) and env.observation_space.image.shape == (56, 56, 3)
    np.testing.assert_array_equal(obs.vector, jax.jit(plain.reset)(jax.random.key(3))[0])
    image = np.asarray(obs.image)
    assert image.shape == (56, 56, 3) and image.min() >= 0 and image.max() <= 1
    walls = image[..., 0]
    assert walls[:8].all() and walls[:, -8:].all() and not walls[8:-8, 8:-8].any()
    rows, cols = np.mgrid[0:56, 0:56] + 0.5
    for channel, xy in ((1, state.ball_xy), (2, state.goal)):
        weight = image[..., channel] / image[..., channel].sum()
        row, col = (weight * rows).sum(), (weight * cols).sum()
        # pixels -> xy: 8 px per 1 m cell, origin at the image centre, y up
        np.testing.assert_allclose([col / 8 - 3.5, 3.5 - row / 8], np.asarray(xy), atol=0.02)
    assert abs(image[..., 2].sum() - np.pi * (0.45 * 8) ** 2) < 3  # the goal disc: the 0.45 m success region
    _, state2, *_ = jax.jit(env.step)(jax.random.key(0), state, jnp.array([1.0, -1.0]))
    np.testing.assert_array_equal(jax.jit(env.map_image)(state2)[..., 0], walls)
    batch = jax.vmap(env.map_image)(jax.tree.map(lambda x: jnp.stack([x, x]), state))
    assert batch.shape == (2, 56, 56, 3)
