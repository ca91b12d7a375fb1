"""heurl's Point Maze against Gymnasium-Robotics' PointMaze-v3 (float64 MuJoCo), for every physics backend.

Measured agreement (gymnasium-robotics 1.4.2, mujoco 4.0.1, mujoco-mjx 3.17.0, jax 0.10.2, x86 CPU):

* One step from the same state, 2221 states at walls, seams and corners (asserted: 1e-6 m, 1e-4 m/s):
  position within 1.2e-7 m (analytic) / 2.8e-7 m (mjx), velocity within 1.3e-5 / 2.6e-5 m/s in
  float32. In float64 both equal MuJoCo to 1e-13 per step (measured while building them; the test
  is the float64 free runs below), so the transcription is exact and the float32 gap is rounding.
* Free runs of wall-bashing actions (held pushes, the ball against a wall in 30-50% of the steps) from
  the same start, 32 runs per maze, float32 against MuJoCo's float64. Worst position gap of a run,
  median / 90% / max over runs (analytic; mjx):
    PM-A, 400 steps:               6.7e-6 / 1.2e-4 / 8.7e-3 m;   1.3e-5 / 1.1e-4 / 1.0e-2 m
    maze with interior walls, 200: 4.1e-6 / 3.3e-5 / 1.3e-3 m;   4.6e-6 / 4.6e-5 / 2.3e-3 m
  and the median run's worst velocity gap is 5e-5 to 2e-4 m/s. Asserted: median < 1e-4, 90% < 1e-3,
  max < 0.05 (PM-A) and < 0.01 (walled) m. The tail is the model's sensitivity, not an error: a
  contact acts from the first step on which the ball is within 0.004 m of a wall, and an impact at up
  to 5 m/s covers 0.05 m per step, so where an impact grazes that threshold a 1e-7 m difference
  decides whether the wall pushes on this step or the next (we saw one step multiply a gap by 60);
  convex corners then send nearby paths apart. So float32 rounding grows, and past ~200 steps in
  the walled maze a run can pass an obstacle on the other side (gaps up to 1 m by step 400). In
  float64 the first 8 walled-maze runs stay within 1e-9 m of MuJoCo for all 400 steps, on both
  backends (``test_float64_free_runs_equal_mujoco``).
* Rewards, termination and truncation agree exactly at every step whose distance to the goal is
  farther from the 0.45 m boundary than the position gap at that step (over 99.9% of the steps).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

gym_robotics = pytest.importorskip("gymnasium_robotics")
mujoco = pytest.importorskip("mujoco")

import gymnasium as gym  # noqa: E402

import heurl.envs as envs  # noqa: E402
from heurl.envs.point_maze import GOAL_RADIUS, PointMazeState  # noqa: E402
from heurl.envs.point_maze_maps import builtin_map  # noqa: E402
from heurl.envs.point_maze_physics import point_maze_mjcf  # noqa: E402

gym.register_envs(gym_robotics)

PHYSICS = ["analytic", "mjx"]
# An MJX compile takes ~5 s on a 2-core CPU; the fast suite compiles MJX for the one-step test and
# the PM-A free runs, and leaves the rest of its compiles to ``pytest -m slow``.
SLOW_MJX = pytest.param("mjx", marks=pytest.mark.slow)
# Interior walls give convex corners and single-cell corridors; PM-A only a wall ring.
WALLED = ((1, 1, 1, 1, 1, 1),
          (1, "r", 0, 1, 0, 1),
          (1, 0, 1, 0, 0, 1),
          (1, 0, 0, 0, "g", 1),
          (1, 1, 1, 1, 1, 1))
MAZES = {"PM-A": builtin_map("PM-A").maze_map, "walled": WALLED}
STEPS, LIMIT, RUNS = 400, 300, 32
# Steps compared in float32 and the largest position gap allowed there (measured: see the docstring).
# Past about 200 steps a run in the walled maze may pass an obstacle on the other side.
FLOAT32_HORIZON = {"PM-A": (400, 0.05), "walled": (200, 0.01)}


def reference_env(maze, **options):
    env = gym.make("PointMaze_UMaze-v3", maze_map=[list(row) for row in maze], **options)
    return gym.wrappers.FlattenObservation(env)


def wall_bashing_actions(rng, steps):
    """Pushes held for 10-60 steps in random directions, some beyond [-1, 1] to exercise the clip."""
    actions = []
    while len(actions) < steps:
        push = rng.uniform(-1, 1, 2) * rng.choice([1.0, 1.5])
        actions += list(push + rng.normal(0, 0.3, (rng.integers(10, 60), 2)))
    return np.clip(np.array(actions[:steps]), -1.5, 1.5).astype(np.float32)


def gymnasium_run(ref, start, goal, actions):
    """Set the reference to (start, zero velocity, goal), step it; flat observations, rewards, flags."""
    ref.reset(seed=0)
    maze_env = ref.unwrapped
    maze_env.goal = np.array(goal, dtype=np.float64)
    maze_env.update_target_site_pos()
    maze_env.point_env.set_state(np.array(start, dtype=np.float64), np.zeros(2))
    out = {"obs": [], "reward": [], "terminated": [], "truncated": [], "contact": []}
    for action in actions:
        obs, reward, terminated, truncated, _ = ref.step(action)
        values = (obs, reward, terminated, truncated, maze_env.point_env.data.ncon > 1)
        for key, value in zip(out, values, strict=True):
            out[key].append(value)
    return {key: np.array(value) for key, value in out.items()}


@functools.cache
def reference_runs(maze_name: str, continuing_task: bool = False, reward_type: str = "sparse"):
    """RUNS wall-bashing runs on Gymnasium-Robotics, from the starts and goals its own reset draws."""
    ref = reference_env(MAZES[maze_name], max_episode_steps=LIMIT, continuing_task=continuing_task,
                        reward_type=reward_type)
    rng = np.random.default_rng(123)
    runs = []
    for seed in range(RUNS):
        obs, _ = ref.reset(seed=seed)
        start, goal = obs[:2].copy(), obs[2:4].copy()
        actions = wall_bashing_actions(rng, STEPS)
        runs.append((start, goal, actions, gymnasium_run(ref, start, goal, actions)))
    return runs


def heurl_runs(env, starts, goals, actions, dtype=jnp.float32):
    """The same runs on heurl, all at once: (states, observations, rewards, terminated, truncated)."""
    state = PointMazeState(ball_xy=jnp.asarray(starts, dtype), ball_velocity=jnp.zeros(starts.shape, dtype),
                           goal=jnp.asarray(goals, dtype), time=jnp.zeros(len(starts), jnp.int32))

    def run(state, actions):
        def one_step(state, action):
            obs, state, reward, terminated, truncated, _ = env.step(jax.random.key(0), state, action)
            return state, (state.ball_xy, obs, reward, terminated, truncated)
        return jax.lax.scan(one_step, state, actions)[1]

    return [np.asarray(x) for x in jax.jit(jax.vmap(run))(state, jnp.asarray(actions, dtype))]


def test_mjcf_compiles_to_the_gymnasium_robotics_model():
    for maze in MAZES.values():
        theirs = reference_env(maze).unwrapped.model
        ours = mujoco.MjModel.from_xml_string(point_maze_mjcf(maze))
        for name in ["geom_type", "geom_size", "geom_pos", "geom_contype", "geom_conaffinity", "geom_condim",
                     "geom_margin", "geom_gap", "geom_solref", "geom_solimp", "geom_friction", "body_mass",
                     "body_invweight0", "dof_damping", "jnt_type", "jnt_axis", "actuator_gear",
                     "actuator_ctrlrange", "actuator_ctrllimited", "site_pos", "site_size"]:
            np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name), err_msg=name)
        for name in ["timestep", "gravity", "iterations", "integrator", "solver", "cone", "tolerance",
                     "disableflags", "enableflags"]:
            np.testing.assert_array_equal(getattr(ours.opt, name), getattr(theirs.opt, name), err_msg=name)


@pytest.mark.parametrize("physics", PHYSICS)
def test_one_step_from_states_at_walls_matches(physics):
    """Single steps from ~2200 states at walls, seams and corners, speeds and actions beyond the clips."""
    rng = np.random.default_rng(5)
    ref = reference_env(WALLED)
    maze_env = ref.unwrapped
    env = envs.make("PointMaze", maze_map=WALLED, physics=physics)
    n = 3000
    nrow, ncol = len(WALLED), len(WALLED[0])
    # Around grid vertices (where corners and seams are) and along random points of free cells.
    vertices = np.stack([rng.integers(1, ncol, n) - ncol / 2, nrow / 2 - rng.integers(1, nrow, n)], axis=1)
    free = np.asarray(env.cell_center(jnp.array([(r, c) for r in range(nrow) for c in range(ncol)
                                                 if WALLED[r][c] != 1])))
    near_vertex = vertices + rng.uniform(-0.14, 0.14, (n, 2))
    in_cell = free[rng.integers(len(free), size=n)] + rng.uniform(-0.42, 0.42, (n, 2))
    xy = np.where(rng.random((n, 1)) < 0.5, near_vertex, in_cell)
    # keep the states the ball can be in: centre outside every wall
    cells = np.asarray(env.cell_of(jnp.asarray(xy)))
    xy = xy[[WALLED[r][c] != 1 for r, c in cells]]
    velocity = rng.uniform(-6, 6, xy.shape)
    actions = rng.uniform(-1.3, 1.3, xy.shape).astype(np.float32)
    expected, contacts = [], 0
    ref.reset(seed=0)
    for k in range(len(xy)):
        maze_env.point_env.set_state(xy[k], velocity[k])
        obs, *_ = ref.step(actions[k])
        expected.append(obs[[0, 1, 6, 7]])
        contacts += maze_env.point_env.data.ncon > 1
    expected = np.array(expected)
    assert contacts > len(xy) / 4  # the states do press on walls

    state = PointMazeState(ball_xy=jnp.asarray(xy, jnp.float32),
                           ball_velocity=jnp.asarray(velocity, jnp.float32),
                           goal=jnp.zeros((len(xy), 2)), time=jnp.zeros(len(xy), jnp.int32))
    step = jax.jit(jax.vmap(env.step, (None, 0, 0)))
    _, next_state, *_ = step(jax.random.key(0), state, jnp.asarray(actions))
    np.testing.assert_allclose(np.asarray(next_state.ball_xy), expected[:, :2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(next_state.ball_velocity), expected[:, 2:], rtol=0, atol=1e-4)


@pytest.mark.parametrize("physics, maze_name", [("analytic", "PM-A"), ("analytic", "walled"), ("mjx", "PM-A"),
                                               pytest.param("mjx", "walled", marks=pytest.mark.slow)])
def test_free_runs_match(physics, maze_name):
    steps, max_gap = FLOAT32_HORIZON[maze_name]
    runs = reference_runs(maze_name)
    env = envs.make("PointMaze", maze_map=MAZES[maze_name], physics=physics, max_episode_steps=LIMIT)
    starts, goals, actions = (np.array([run[k] for run in runs]) for k in range(3))
    xy, obs, reward, terminated, truncated = heurl_runs(env, starts, goals, actions)
    ref = {key: np.array([run[3][key] for run in runs]) for key in runs[0][3]}
    assert ref["contact"].mean() > 0.3  # the ball spends much of each run against walls

    gap = np.linalg.norm(xy - ref["obs"][..., :2], axis=-1)[:, :steps]  # [run, step]
    worst = gap.max(axis=1)
    assert np.median(worst) < 1e-4 and np.quantile(worst, 0.9) < 1e-3 and worst.max() < max_gap
    speed_gap = np.abs(obs[..., 6:] - ref["obs"][..., 6:])[:, :steps].max(axis=(1, 2))
    assert np.median(speed_gap) < 1e-3
    np.testing.assert_array_equal(obs[..., 4:6], xy)  # [achieved, desired, x, y, vx, vy]
    np.testing.assert_array_equal(obs[..., :2], xy)
    np.testing.assert_allclose(obs[..., 2:4], ref["obs"][..., 2:4], rtol=0, atol=1e-6)

    # Flags and rewards agree wherever rounding cannot put the two balls on different sides of 0.45 m.
    distance = np.linalg.norm(ref["obs"][..., :2] - ref["obs"][..., 2:4], axis=-1)[:, :steps]
    clear = np.abs(distance - GOAL_RADIUS) > gap + 1e-6
    assert clear.mean() > 0.99
    assert ref["terminated"][:, :steps].any()
    for ours, theirs in ((terminated, ref["terminated"]), (reward, ref["reward"])):
        np.testing.assert_array_equal(ours[:, :steps][clear], theirs[:, :steps][clear])
    np.testing.assert_array_equal(truncated, ref["truncated"])  # step >= 300, also on terminating steps


@pytest.mark.parametrize("physics", ["analytic", SLOW_MJX])
def test_float64_free_runs_equal_mujoco(physics):
    """In float64 the backends follow MuJoCo step for step through every contact: they are exact."""
    runs = reference_runs("walled")[:8]
    starts, goals, actions = (np.array([run[k] for run in runs]) for k in range(3))
    with jax.enable_x64(True):
        env = envs.make("PointMaze", maze_map=WALLED, physics=physics, max_episode_steps=LIMIT)
        xy = heurl_runs(env, starts, goals, actions, dtype=jnp.float64)[0]
    np.testing.assert_allclose(xy, np.array([run[3]["obs"][:, :2] for run in runs]), rtol=0, atol=1e-9)


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_continuing_task_pays_every_step_in_reach_and_never_terminates(reward_type):
    maze = MAZES["PM-A"]
    ref = reference_env(maze, continuing_task=True, reward_type=reward_type, max_episode_steps=LIMIT)
    env = envs.make("PointMaze", maze_map=maze, continuing_task=True, reward_type=reward_type,
                    max_episode_steps=LIMIT)
    rng = np.random.default_rng(2)
    goal = np.array([2.1, -1.9])
    starts = goal + rng.uniform(-0.4, 0.4, (4, 2))
    actions = rng.uniform(-0.1, 0.1, (4, 320, 2)).astype(np.float32)  # dither around the goal
    expected = [gymnasium_run(ref, s, goal, a) for s, a in zip(starts, actions, strict=True)]
    _, _, reward, terminated, truncated = heurl_runs(env, starts, np.tile(goal, (4, 1)), actions)
    ref_reward = np.array([e["reward"] for e in expected])
    assert not terminated.any() and not np.array([e["terminated"] for e in expected]).any()
    np.testing.assert_array_equal(truncated, np.array([e["truncated"] for e in expected]))
    np.testing.assert_allclose(reward, ref_reward, rtol=0, atol=1e-5)
    if reward_type == "sparse":
        assert ref_reward.sum() > 600  # paid on step after step, not once


def test_reset_target_moves_the_goal_after_the_step_that_reaches_it():
    maze = [[1, 1, 1, 1, 1], [1, "c", "c", "c", 1], [1, "c", "c", "c", 1], [1, 1, 1, 1, 1]]
    ref = reference_env(maze, continuing_task=True, reset_target=True)
    env = envs.make("PointMaze", maze_map=maze, continuing_task=True, reset_target=True)
    goal, start = np.array([0.1, 0.4]), np.array([0.1, 0.0])  # 0.4 m apart: in reach at once
    ref_run = gymnasium_run(ref, start, goal, np.zeros((2, 2), np.float32))
    state = PointMazeState(ball_xy=jnp.asarray(start, jnp.float32), ball_velocity=jnp.zeros(2),
                           goal=jnp.asarray(goal, jnp.float32), time=jnp.int32(0))
    step = jax.jit(env.step)
    obs, state, reward, terminated, _, _ = step(jax.random.key(3), state, jnp.zeros(2))
    obs2, *_ = step(jax.random.key(4), state, jnp.zeros(2))
    for flat, flat2, paid in ((np.asarray(obs), np.asarray(obs2), float(reward)),
                              (ref_run["obs"][0], ref_run["obs"][1], ref_run["reward"][0])):
        assert paid == 1.0
        np.testing.assert_allclose(flat[2:4], goal, atol=1e-6)  # the step that reaches shows the old goal
        assert np.linalg.norm(flat2[2:4] - flat2[:2]) > GOAL_RADIUS  # then a new goal out of reach
        row, col = np.asarray(env.cell_of(jnp.asarray(flat2[2:4])))
        assert maze[row][col] == "c"
        assert np.all(np.abs(flat2[2:4] - np.asarray(env.cell_center(jnp.array([row, col])))) <= 0.25)
    assert not bool(terminated)


CANDIDATE_MAPS = {
    "no r, g or c": [[1, 1, 1, 1], [1, 0, 0, 1], [1, 0, 0, 1], [1, 1, 1, 1]],
    "only r": [[1, 1, 1, 1], [1, "r", 0, 1], [1, 0, 0, 1], [1, 1, 1, 1]],
    "only g": [[1, 1, 1, 1], [1, "g", 0, 1], [1, 0, "g", 1], [1, 1, 1, 1]],
    "g and c": [[1, 1, 1, 1, 1], [1, "g", 0, "c", 1], [1, 0, "c", 0, 1], [1, 1, 1, 1, 1]],
    "r, g and free": [[1, 1, 1, 1, 1], [1, "r", 0, "g", 1], [1, "r", 0, "g", 1], [1, 1, 1, 1, 1]],
    "PM-A": [list(row) for row in builtin_map("PM-A").maze_map],
}


@pytest.mark.parametrize("name", list(CANDIDATE_MAPS))
def test_reset_distribution_matches(name):
    maze = CANDIDATE_MAPS[name]
    ref = reference_env(maze).unwrapped
    env = envs.make("PointMaze", maze_map=maze)
    ours_goal = np.asarray(env.cell_center(jnp.asarray(env.goal_cells)))
    ours_reset = np.asarray(env.cell_center(jnp.asarray(env.reset_cells)))
    assert sorted(map(tuple, ours_goal)) == sorted(map(tuple, np.array(ref.maze.unique_goal_locations)))
    assert sorted(map(tuple, ours_reset)) == sorted(map(tuple, np.array(ref.maze.unique_reset_locations)))

    n = 20_000
    obs, state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), n))
    goal_cell, start_cell = np.asarray(env.cell_of(state.goal)), np.asarray(env.cell_of(state.ball_xy))
    goal_offset = np.asarray(state.goal) - np.asarray(env.cell_center(jnp.asarray(goal_cell)))
    start_offset = np.asarray(state.ball_xy) - np.asarray(env.cell_center(jnp.asarray(start_cell)))
    for offset in (goal_offset, start_offset):  # U(-0.25, 0.25) on each coordinate
        assert np.all(np.abs(offset) <= 0.25) and np.abs(offset).max() > 0.249
        assert abs(offset.std() - 0.5 / np.sqrt(12)) < 0.003
    assert not np.any(np.all(goal_cell == start_cell, axis=1))  # never started in the goal's cell
    np.testing.assert_array_equal(np.asarray(obs)[:, [0, 1, 4, 5]], np.tile(np.asarray(state.ball_xy), 2))

    # The goal is uniform over its candidates; the start uniform over the other reset candidates.
    goals, resets = [tuple(c) for c in env.goal_cells], [tuple(c) for c in env.reset_cells]
    p_start = {s: sum((s != g) / (len(resets) - (g in resets)) for g in goals) / len(goals) for s in resets}
    for cells, expected in ((goal_cell, {g: 1 / len(goals) for g in goals}), (start_cell, p_start)):
        counts = {c: 0 for c in expected}
        for c in map(tuple, cells):
            counts[c] += 1  # a KeyError here is a cell outside the candidates
        chi2 = sum((counts[c] - n * p) ** 2 / (n * p) for c, p in expected.items() if p > 0)
        assert chi2 < 3 * len(expected) + 20, chi2  # far above the chi-square 0.999 quantile for these sizes
        assert all(counts[c] == 0 for c, p in expected.items() if p == 0)

    # Gymnasium-Robotics' own resets land in the same support.
    wrapped = reference_env(maze)
    for seed in range(50):
        flat, _ = wrapped.reset(seed=seed)
        for xy, support in ((flat[2:4], ours_goal), (flat[:2], ours_reset)):
            assert np.abs(support - xy).max(axis=1).min() <= 0.25


def test_spaces_limit_and_reset_observation_match():
    ref = reference_env(MAZES["PM-A"])
    env = envs.make("PointMaze", map="PM-A")
    assert ref.spec.max_episode_steps == env.max_episode_steps == 300
    assert ref.observation_space.shape == env.observation_space.shape
    assert (ref.action_space.low.tolist(), ref.action_space.high.tolist(), ref.action_space.shape) == (
        [env.action_space.low] * 2, [env.action_space.high] * 2, env.action_space.shape)
    obs, state = env.reset(jax.random.key(0))
    assert obs.dtype == jnp.float32 and np.asarray(state.time) == 0
    np.testing.assert_array_equal(np.asarray(state.ball_velocity), 0.0)
