"""HEPO's wall time per environment step relative to PPO's, at the same number of environments.

Three trainers on the same task, budget and PPO hyperparameters, each as a study trains it (``--runs``
runs vmapped in one program): ``heurl.algos.ppo.train`` (the PPO of the Point Maze study), ``hepo.train``
with ``j_only`` (one policy with a task and a heuristic critic) and with ``hepo`` (pi and pi_H both
acting on every step and both updated on every sample). Each is compiled first (``lower().compile()``,
left out of the time) and then timed ``--repeats`` times; ratios are of the best times. The issue asks
for HEPO at most 2x PPO.

    python bench/hepo_cost.py --out bench/out          # Frozen Lake FL-A, 8 environments, 32,768 steps
    python bench/hepo_cost.py --task pointmaze --steps 65536
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp

import heurl.envs as envs
from heurl.algos import hepo, ppo
from heurl.heuristics import HeuristicParams
from heurl.heuristics.registry import PathPotential, Region


def task(name: str):
    if name == "frozenlake":
        env = envs.make("FrozenLake", map="FL-A", max_episode_steps=100)
        return env, PathPotential().build(env, {"map": "FL-A"})
    env = envs.make("PointMaze", map="PM-A")
    return env, Region().build(env, {"map": "PM-A"})


def best_time(train, config, env, heuristic, runs: int, repeats: int) -> float:
    stack = lambda item: jax.tree.map(lambda x: jnp.stack([x] * runs), item)  # noqa: E731
    params = stack(HeuristicParams(scale=1.0, gamma_shape=config.gamma))
    program = jax.jit(jax.vmap(lambda c, p, k: train(c, env, heuristic, p, k)))
    keys = lambda seed: jax.vmap(jax.random.key)(jnp.arange(runs) + seed * runs)  # noqa: E731
    compiled = program.lower(stack(config), params, keys(0)).compile()
    times = []
    for seed in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(compiled(stack(config), params, keys(seed)))
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", choices=("frozenlake", "pointmaze"), default="frozenlake")
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=32_768, help="environment steps per run")
    parser.add_argument("--runs", type=int, default=16, help="runs vmapped in one program, as in a study")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("bench/out"))
    args = parser.parse_args()
    env, heuristic = task(args.task)
    base = hepo.HEPOConfig(total_timesteps=args.steps, num_envs=args.envs, num_steps=128, num_minibatches=4,
                           update_epochs=4, eval_every=args.steps, eval_episodes=1, test_episodes=1)
    ppo_fields = {f.name for f in dataclasses.fields(ppo.PPOConfig)}
    sides = {"ppo": (ppo.train, ppo.PPOConfig(**{k: v for k, v in dataclasses.asdict(base).items() if k in ppo_fields})),
             "j_only": (hepo.train, dataclasses.replace(base, method="j_only")),
             "hepo": (hepo.train, dataclasses.replace(base, method="hepo"))}
    seconds = {name: best_time(train, config, env, heuristic, args.runs, args.repeats)
               for name, (train, config) in sides.items()}
    steps = args.runs * args.steps
    for name, s in seconds.items():
        print(f"{name:7s} {s:8.3f} s  {1e6 * s / steps:8.2f} us per environment step  ({steps / s:,.0f} steps/s)")
    result = dict(task=args.task, envs=args.envs, steps=args.steps, runs=args.runs, repeats=args.repeats,
                  cpu_count=os.cpu_count(), seconds=seconds, hepo_over_ppo=seconds["hepo"] / seconds["ppo"],
                  hepo_over_j_only=seconds["hepo"] / seconds["j_only"])
    print(f"HEPO / PPO wall time per environment step: {result['hepo_over_ppo']:.2f}x "
          f"(HEPO / one-policy j_only: {result['hepo_over_j_only']:.2f}x; {args.task}, {args.runs} runs x "
          f"{args.envs} environments, {args.steps} steps each, best of {args.repeats})")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "hepo_cost.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
