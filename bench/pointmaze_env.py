"""Point Maze environment steps per second: heurl's JAX backends against MuJoCo's own engines.

    python bench/pointmaze_env.py --out bench/out

Rows (all on map PM-A, uniform random actions):

* ``heurl analytic`` / ``heurl mjx``: ``jit(vmap)`` over the batch of a ``lax.scan`` of
  ``step_autoreset`` (random actions drawn inside), so it includes resets and the reward; compile time
  is measured apart (``lower().compile()``) and left out of the rate.
* ``gymnasium-robotics``: ``gym.make("PointMaze_UMaze-v3", maze_map=PM-A)`` stepped in a Python loop,
  reset when an episode ends; one environment.
* ``mujoco.rollout``: the same MJCF stepped in C by ``mujoco.rollout`` on a thread pool of all cores.
  ``nstep=T`` makes one call for the whole rollout but cannot clip the velocity between steps (so it is
  physics only, and not PointMaze's dynamics); ``1 step/call`` clips in numpy between calls, which is
  the exact PointMaze step (still without rewards and resets).

Needs mujoco, mujoco-mjx and gymnasium-robotics besides heurl.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import gymnasium_robotics
import jax
import mujoco
import numpy as np
from mujoco import rollout

import heurl.envs as envs
from heurl.envs.core import step_autoreset
from heurl.envs.point_maze import MAX_SPEED
from heurl.envs.point_maze_maps import builtin_map
from heurl.envs.point_maze_physics import point_maze_mjcf

BATCHES = (1, 64, 1024)


def best_seconds(run, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def heurl_row(physics: str, batch: int, steps: int, repeats: int) -> dict:
    env = envs.make("PointMaze", map="PM-A", physics=physics)

    def rollout(key):
        _, state = jax.vmap(env.reset)(jax.random.split(key, batch))

        # The reward is summed in the carry: stacking a per-step output costs XLA's CPU backend
        # several microseconds a step, more than the environment step itself at batch 1.
        def one_step(carry, _):
            state, key, total = carry
            key, action_key, step_key = jax.random.split(key, 3)
            actions = jax.random.uniform(action_key, (batch, 2), minval=-1.0, maxval=1.0)
            out = jax.vmap(lambda k, s, a: step_autoreset(env, k, s, a))(
                jax.random.split(step_key, batch), state, actions)
            return (out.state, key, total + out.reward.sum()), None

        (state, _, total), _ = jax.lax.scan(one_step, (state, key, 0.0), None, length=steps)
        return total + state.ball_xy.sum()

    key = jax.random.key(0)
    start = time.perf_counter()
    compiled = jax.jit(rollout).lower(key).compile()
    compile_s = time.perf_counter() - start
    compiled(key).block_until_ready()
    seconds = best_seconds(lambda: compiled(key).block_until_ready(), repeats)
    return {"engine": f"heurl {physics}", "batch": batch, "steps_per_s": batch * steps / seconds,
            "compile_s": compile_s, "env_steps_timed": batch * steps}


def gymnasium_row(steps: int, repeats: int) -> dict:
    gym.register_envs(gymnasium_robotics)
    env = gym.make("PointMaze_UMaze-v3", maze_map=[list(r) for r in builtin_map("PM-A").maze_map],
                   continuing_task=False)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, 2)).astype(np.float32)

    def loop():
        env.reset(seed=0)
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    seconds = best_seconds(loop, repeats)
    return {"engine": "gymnasium-robotics (Python loop)", "batch": 1, "steps_per_s": steps / seconds,
            "compile_s": None, "env_steps_timed": steps}


def rollout_rows(batch: int, steps: int, repeats: int) -> list[dict]:
    model = mujoco.MjModel.from_xml_string(point_maze_mjcf(builtin_map("PM-A").maze_map))
    nthread = 1 if batch == 1 else (os.cpu_count() or 1)
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    data = mujoco.MjData(model)
    data.qpos[:] = (-2.0, 2.0)
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state0, spec)
    qvel = slice(1 + model.nq, 1 + model.nq + model.nv)  # FULLPHYSICS = [time, qpos, qvel, ...]
    initial = np.tile(state0, (batch, 1))
    rng = np.random.default_rng(0)
    control = rng.uniform(-1, 1, (batch, steps, model.nu))
    out_state = np.empty((batch, steps, len(state0)))
    one_state = np.empty((batch, 1, len(state0)))
    sensordata = np.empty((batch, steps, 0))
    one_sensordata = np.empty((batch, 1, 0))

    models = [model] * batch  # skip_checks wants one model per rollout
    with rollout.Rollout(nthread=0 if nthread == 1 else nthread) as pool:
        def whole():
            pool.rollout(model, datas, initial, control, state=out_state, sensordata=sensordata)

        def stepwise():
            state = initial.copy()
            for t in range(steps):
                state[:, qvel] = np.clip(state[:, qvel], -MAX_SPEED, MAX_SPEED)
                # skip_checks: no per-call argument checks in Python, so the C engine is what is timed
                pool.rollout(models, datas, state, np.ascontiguousarray(control[:, t:t + 1]),
                             skip_checks=True, nstep=1, state=one_state, sensordata=one_sensordata,
                             chunk_size=max(1, batch // (10 * nthread)))
                state = one_state[:, 0]

        whole()
        rows = []
        for name, run in (("nstep=T, no velocity clip", whole), ("1 step/call + numpy clip", stepwise)):
            seconds = best_seconds(run, repeats)
            rows.append({"engine": f"mujoco.rollout ({name}, {nthread} thread{'s' if nthread > 1 else ''})",
                         "batch": batch, "steps_per_s": batch * steps / seconds, "compile_s": None,
                         "env_steps_timed": batch * steps})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bench/out", help="directory of pointmaze_env.json")
    parser.add_argument("--env-steps", type=int, default=100_000,
                        help="environment steps per timed run and batch size (rollout length = this / batch)")
    parser.add_argument("--mjx-env-steps", type=int, default=20_000,
                        help="the same for the slower MJX backend")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs; the fastest counts")
    args = parser.parse_args()

    rows = [gymnasium_row(min(args.env_steps, 20_000), args.repeats)]
    for batch in BATCHES:
        rows += rollout_rows(batch, max(args.env_steps // batch, 10), args.repeats)
        rows.append(heurl_row("analytic", batch, max(args.env_steps // batch, 10), args.repeats))
        rows.append(heurl_row("mjx", batch, max(args.mjx_env_steps // batch, 10), args.repeats))

    print(f"{'engine':<62} {'batch':>6} {'steps/s':>12} {'compile s':>10}")
    for row in rows:
        compile_s = "" if row["compile_s"] is None else f"{row['compile_s']:.1f}"
        print(f"{row['engine']:<62} {row['batch']:>6} {row['steps_per_s']:>12,.0f} {compile_s:>10}")
    meta = {"cpu_count": os.cpu_count(), "processor": platform.processor() or platform.machine(),
            "jax": jax.__version__, "jax_backend": jax.default_backend(), "mujoco": mujoco.__version__,
            "map": "PM-A"}
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "pointmaze_env.json")
    with open(path, "w") as f:
        json.dump({"meta": meta, "rows": rows}, f, indent=2)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
