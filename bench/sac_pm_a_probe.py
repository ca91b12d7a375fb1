"""How fast SAC trains on PM-A, and where its time goes; with ``--budget``, its success at that budget.

SAC on PM-A as studies/pointmaze_sac_small.yaml trains it (sparse reward, episodes end at the goal or
after 500 steps, the region heuristic at e = 0.2, 15 mean-action episodes per evaluation), timed in parts,
each compiled first and then run for ``--steps`` steps (one run, as a study's worker trains a run):

- ``update``: SAC's gradient step alone (critic, the delayed actor and temperature, target), on a batch
  sampled from a full buffer;
- ``collect``: acting, the environment step, the heuristic term and its corruption, the buffer write;
- ``train``: whole training steps after ``learning_starts`` (collect, sample, update), as ``sac.train``
  scans them;
- ``evaluation``: one evaluation (15 episodes of up to 500 steps), per step of the study's interval (5,000).

Times are CPU seconds of this process (one XLA thread, as heurl sets), which a loaded machine changes less
than wall seconds; both are printed. A study's estimate: steps / (steps per CPU second x cores).
SAC has no schedule tied to its budget (constant learning rates, a buffer that holds every step), so the
evaluation at step t is what a run of budget t ends with: ``--budget B --seeds S`` trains S seeds for B
steps and prints each evaluation's success (slow: B / 100 s per seed on one core).

    nice python bench/sac_pm_a_probe.py                        # the parts: about 1 min of CPU
    nice python bench/sac_pm_a_probe.py --budget 60000 --seeds 2
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import heurl.envs as envs
from heurl.algos import replay_buffer as replay
from heurl.algos import sac
from heurl.algos.skeleton import Setup
from heurl.envs.core import step_autoreset
from heurl.heuristics import HeuristicParams, corrupt
from heurl.heuristics.corruption import corruption_draws
from heurl.heuristics.registry import Region

STUDY_EVAL_EVERY = 5_000  # studies/pointmaze_sac_small.yaml's
OPTIONS = {"map": "PM-A", "continuing_task": False, "reward_type": "sparse", "max_episode_steps": 500}


def timed(program, *args) -> tuple[float, float]:
    """CPU and wall seconds of one call of the compiled ``program`` (compiled before the clocks start)."""
    compiled = jax.jit(program).lower(*args).compile()
    cpu, wall = time.process_time(), time.perf_counter()
    jax.block_until_ready(compiled(*args))
    return time.process_time() - cpu, time.perf_counter() - wall


def parts(steps: int) -> None:
    env = envs.make("PointMaze", **OPTIONS)
    heuristic = Region().build(env, OPTIONS)
    params = HeuristicParams(scale=1.0, error_rate=0.2)
    config = sac.SACConfig(total_timesteps=2 * steps, buffer_size=60_000, learning_starts=steps // 2,
                           eval_every=steps)
    nets = sac.networks_for(env)
    obs, state = env.reset(jax.random.key(0))
    agent = sac.initial_agent(config, nets, obs, jax.random.key(1))
    full = sac.empty_replay(config, env, nets, obs, state)
    full = full.replace(size=jnp.int32(config.buffer_size))  # zeros, but sampled and updated on like data

    def updates(agent, buffer):
        def one(agent, step):
            key = jax.random.fold_in(jax.random.key(2), step)
            batch = sac.learner_batch(config, env, heuristic, params, nets, buffer, key)
            return sac.update(config, nets, agent, batch, key, step), None
        return jax.lax.scan(one, agent, jnp.arange(steps))[0]

    def collect(agent, buffer, state, obs):
        def one(carry, step):
            buffer, state, obs = carry
            noise_key, env_key, draw_key = jax.random.split(jax.random.fold_in(jax.random.key(3), step), 3)
            action, _ = nets.sample(agent.actor, obs, jax.random.normal(noise_key, nets.action_scale.shape))
            out = step_autoreset(env, env_key, state, action)
            term = heuristic.term(params, state, out.next_state, out.terminated)
            received, _ = corrupt(corruption_draws(draw_key), term, params)
            buffer = replay.insert(buffer, sac.transition(config, nets, state, obs, action, out, received), True)
            return (buffer, out.state, out.obs), None
        return jax.lax.scan(one, (buffer, state, obs), jnp.arange(steps))[0]

    setup = Setup(config, env, heuristic, params, sac.act)
    evaluation = lambda agent: setup.evaluate(sac.policy_params(agent), jax.random.key(4),  # noqa: E731
                                              config.eval_episodes)
    # learning_starts = steps / 2: half of the first block collects only, all of the second learns
    whole = lambda key: sac.train(config, env, heuristic, params, key)  # noqa: E731

    rows = [("update", steps, timed(updates, agent, full)),
            ("collect", steps, timed(collect, agent, full, state, obs)),
            ("evaluation", STUDY_EVAL_EVERY, timed(evaluation, agent)),
            ("train (all)", config.total_timesteps, timed(whole, jax.random.key(5)))]
    print(f"SAC on PM-A, one run, {steps} steps per part (CPU s; wall s in brackets):")
    for name, n, (cpu, wall) in rows:
        print(f"  {name:12s} {1e3 * cpu / n:6.2f} ms/step  ({1e3 * wall / n:6.2f})  {n / cpu:6.0f} steps/CPU-s")
    update_cpu, collect_cpu, eval_cpu, whole_cpu = (cpu / n for _, n, (cpu, _) in rows)
    # a training step after learning_starts: collect + update; an evaluation is amortized over eval_every
    learning = update_cpu + collect_cpu + eval_cpu
    print(f"  a learning step costs about {1e3 * learning:.2f} ms of CPU: update "
          f"{100 * update_cpu / learning:.0f}%, collect {100 * collect_cpu / learning:.0f}%, evaluation "
          f"{100 * eval_cpu / learning:.0f}% (at the study's eval_every = {STUDY_EVAL_EVERY})")


def success(budget: int, seeds: int, every: int) -> None:
    env = envs.make("PointMaze", **OPTIONS)
    config = sac.SACConfig(total_timesteps=budget, buffer_size=budget, eval_every=every)
    heuristic = Region().build(env, OPTIONS)
    keys = jax.random.split(jax.random.key(0), seeds)
    train = lambda k: sac.train(config, env, heuristic, HeuristicParams(scale=0.0), k)  # noqa: E731
    compiled = jax.jit(jax.vmap(train)).lower(keys).compile()
    cpu, wall = time.process_time(), time.perf_counter()
    out = jax.device_get(compiled(keys))
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    rate = np.asarray(out["eval/success_rate"])  # [seeds, evaluations]
    print(f"{seeds} seeds x {budget} steps: {cpu:.0f} CPU s, {wall:.0f} wall s, "
          f"{seeds * budget / cpu:.0f} steps/CPU-s")
    print("budget  success per seed  seeds >= 0.8")
    for i in range(rate.shape[1]):
        row = rate[:, i]
        print(f"{(i + 1) * every:6d}  {' '.join(f'{x:.2f}' for x in row)}  {int((row >= 0.8).sum())}/{len(row)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2_000, help="steps per timed part")
    parser.add_argument("--budget", type=int, default=0, help="train to this budget and print success")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--every", type=int, default=5_000)
    args = parser.parse_args()
    if args.budget:
        success(args.budget, args.seeds, args.every)
    else:
        parts(args.steps)


if __name__ == "__main__":
    main()
