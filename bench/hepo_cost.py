"""HEPO's wall time per environment step relative to PPO's, at the same number of environments.

Both sides are ``heurl.algos.hepo.train`` on the same task and budget: ``j_only`` (one policy, PPO with
a task and a heuristic critic) against ``hepo`` (pi and pi_H both acting on every step and both
updated on every sample). Each is compiled first (``lower().compile()``, left out of the time) and then
timed over ``--repeats`` runs; the ratio is of the best times. The issue asks for at most 2x.

    python bench/hepo_cost.py                    # Frozen Lake FL-A, 8 environments, 32,768 steps
    python bench/hepo_cost.py --task pointmaze --steps 65536
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax

import heurl.envs as envs
from heurl.algos import hepo
from heurl.heuristics import HeuristicParams
from heurl.heuristics.registry import PathPotential, Region


def task(name: str):
    if name == "frozenlake":
        env = envs.make("FrozenLake", map="FL-A", max_episode_steps=100)
        return env, PathPotential().build(env, {"map": "FL-A"})
    env = envs.make("PointMaze", map="PM-A")
    return env, Region().build(env, {"map": "PM-A"})


def best_time(config, env, heuristic, repeats: int) -> float:
    params = HeuristicParams(scale=1.0, gamma_shape=config.gamma)
    compiled = jax.jit(lambda c, p, k: hepo.train(c, env, heuristic, p, k)).lower(
        config, params, jax.random.key(0)).compile()
    times = []
    for seed in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(compiled(config, params, jax.random.key(seed)))
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", choices=("frozenlake", "pointmaze"), default="frozenlake")
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=32_768, help="environment steps per run")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    env, heuristic = task(args.task)
    base = hepo.HEPOConfig(total_timesteps=args.steps, num_envs=args.envs, num_steps=128, num_minibatches=4,
                           update_epochs=4, eval_every=args.steps, eval_episodes=1, test_episodes=1)
    seconds = {m: best_time(dataclasses.replace(base, method=m), env, heuristic, args.repeats) for m in ("j_only", "hepo")}
    for method, s in seconds.items():
        print(f"{method:7s} {s:8.3f} s  {1e6 * s / args.steps:8.2f} us per environment step")
    print(f"HEPO / PPO wall time per environment step: {seconds['hepo'] / seconds['j_only']:.2f}x "
          f"({args.task}, {args.envs} environments, {args.steps} steps, best of {args.repeats})")


if __name__ == "__main__":
    main()
