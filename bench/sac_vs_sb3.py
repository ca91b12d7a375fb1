"""SAC environment steps per second on Point Maze PM-A: heurl's vmapped runs against Stable-Baselines3.

    OMP_NUM_THREADS=1 python bench/sac_vs_sb3.py --out bench/out

Needs, beside heurl[test]: ``pip install torch==2.13.0 stable-baselines3==2.9.2 gymnasium-robotics==1.4.2
mujoco==4.0.1`` (the CPU build of torch). Every measurement runs in a subprocess of its own, so that
each side's peak RSS (``ru_maxrss``) is its own. Rows:

* ``heurl, 1 process``: ``jit(vmap(train))`` of N runs in one process with XLA's default threads.
* ``heurl, 2 processes``: two processes with single-threaded XLA, N/2 runs each, started together
  once both have compiled: what ``heurl study run`` does with one worker per core.
* ``SB3``: ``SAC("MlpPolicy")`` with the same networks (256-256), batch 256 and one gradient step per
  environment step, on Gymnasium-Robotics' PointMaze with the PM-A map, runs one after another with
  ``OMP_NUM_THREADS=1``. Each run is timed for ``--sb3-steps`` steps after its ``learning_starts``;
  a full run is extrapolated from that rate, which is SB3's steady state (updates dominate).

heurl's rate counts only its update steps (``--steps`` after 256 random ones) against the whole
timed call, evaluation included, so it is a slight underestimate. The matmul-bound rate is the
float32 peak of a large ``jnp.dot`` (all cores) divided by the FLOPs of one update (``update_flops``).
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]
HIDDEN, BATCH = 256, 256
OBS_DIM, ACTION_DIM = 8, 2  # Point Maze's flattened observation and its force


def update_flops(obs_dim: int = OBS_DIM, action_dim: int = ACTION_DIM, hidden: int = HIDDEN,
                 batch: int = BATCH, autotune: bool = True) -> int:
    """Multiply-add FLOPs (2 per MAC) of one CleanRL SAC update, averaged over policy_frequency steps.

    A dense layer costs 2 * in * out per sample forward, as much again for its weight gradient and
    for its input gradient (skipped where the input is data). Per step: the target (actor and both
    target critics forward), the critic step (both critics forward and backward), and on average one
    actor step (actor forward, both critics forward and back to the action, actor backward) plus,
    with autotune, one actor forward for the temperature.
    """
    def layers(sizes):
        return [2 * a * b for a, b in itertools.pairwise(sizes)]

    critic = layers([obs_dim + action_dim, hidden, hidden, 1])
    actor = layers([obs_dim, hidden, hidden]) + [2 * hidden * action_dim] * 2  # mean and log-std heads
    q_forward, a_forward = 2 * sum(critic), sum(actor)  # twin critics
    target = a_forward + q_forward
    critic_step = q_forward + q_forward + (q_forward - 2 * critic[0])  # forward, weight grads, input grads
    actor_step = a_forward + q_forward + q_forward + a_forward + (a_forward - actor[0])
    return batch * (target + critic_step + actor_step + (a_forward if autotune else 0))


def matmul_peak(size: int = 4096, repeats: int = 5) -> float:
    import jax
    import jax.numpy as jnp

    a, b = jax.random.normal(jax.random.key(0), (2, size, size))
    dot = jax.jit(jnp.dot)
    dot(a, b).block_until_ready()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        dot(a, b).block_until_ready()
        best = min(best, time.perf_counter() - start)
    return 2 * size**3 / best


def heurl_child(runs: int, steps: int, heuristic_at: str) -> dict:
    import jax
    import jax.numpy as jnp

    import heurl.envs as envs
    from heurl.algos import sac
    from heurl.algos.sac import SACConfig, train
    from heurl.heuristics import HeuristicParams
    from heurl.heuristics.registry import Region

    env = envs.make("PointMaze", map="PM-A")
    heuristic = Region().build(env, {"map": "PM-A"})
    learning_starts = BATCH
    config = SACConfig(total_timesteps=learning_starts + steps, learning_starts=learning_starts,
                       eval_every=learning_starts + steps, eval_episodes=1, test_episodes=1,
                       heuristic_at=heuristic_at)
    configs, params = (jax.tree.map(lambda x: jnp.full((runs,), x), tree)
                       for tree in (config, HeuristicParams(scale=1.0, error_rate=0.2)))
    keys = jax.random.split(jax.random.key(0), runs)
    start = time.perf_counter()
    program = jax.jit(jax.vmap(lambda c, p, k: train(c, env, heuristic, p, k)))
    program = program.lower(configs, params, keys).compile()
    compile_s = time.perf_counter() - start
    print("ready", flush=True)
    sys.stdin.readline()
    start, cpu = time.perf_counter(), time.process_time()
    jax.block_until_ready(program(configs, params, keys))
    train_s, cpu_s = time.perf_counter() - start, time.process_time() - cpu
    buffer = jax.eval_shape(lambda: sac.empty_replay(config, env, sac.networks_for(env),
                                                     *env.reset(jax.random.key(0))))
    return dict(runs=runs, update_steps=steps, compile_s=compile_s, train_s=train_s, cpu_s=cpu_s,
                steps_per_s=runs * steps / train_s, buffer_size=config.buffer_size,
                buffer_bytes_per_run=sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(buffer)),
                max_rss_mb=max_rss_mb())


def max_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux reports kB


def sb3_child(runs: int, steps: int, learning_starts: int, total_timesteps: int) -> dict:
    import gymnasium as gym
    import gymnasium_robotics
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from heurl.envs.point_maze_maps import builtin_map

    torch.set_num_threads(1)
    gym.register_envs(gymnasium_robotics)

    class Clock(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == 1:
                self.t0 = time.perf_counter()
            if self.num_timesteps == learning_starts + 1:
                self.t1 = time.perf_counter()
            return True

    rates, random_rates = [], []
    for seed in range(runs):
        maze_map = [list(row) for row in builtin_map("PM-A").maze_map]
        env = gym.wrappers.FlattenObservation(gym.make("PointMaze_UMaze-v3", maze_map=maze_map,
                                                       continuing_task=False))
        model = SAC("MlpPolicy", env, learning_starts=learning_starts, batch_size=BATCH, buffer_size=100_000,
                    train_freq=1, gradient_steps=1, policy_kwargs=dict(net_arch=[HIDDEN, HIDDEN]),
                    device="cpu", seed=seed)
        clock = Clock()
        model.learn(learning_starts + 1 + steps, callback=clock)
        rates.append(steps / (time.perf_counter() - clock.t1))
        random_rates.append(learning_starts / (clock.t1 - clock.t0))
    rate = sum(rates) / len(rates)
    random_rate = sum(random_rates) / len(random_rates)
    return dict(runs=runs, timed_steps=steps, steps_per_s=rate, run_steps_per_s=rates,
                random_steps_per_s=random_rate,
                full_run_s_estimate=(learning_starts / random_rate
                                     + (total_timesteps - learning_starts) / rate),
                total_timesteps=total_timesteps, max_rss_mb=max_rss_mb())


def spawn(args: list[str], single_thread: bool) -> subprocess.Popen:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    if single_thread:
        env["XLA_FLAGS"] = (f"{env.get('XLA_FLAGS', '')} --xla_cpu_multi_thread_eigen=false "
                            "intra_op_parallelism_threads=1")
    return subprocess.Popen([sys.executable, __file__, *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, env=env)


def together(children: list[subprocess.Popen]) -> list[dict]:
    """Start the children's timed part at once, after all have compiled; their results."""
    for child in children:
        assert child.stdout.readline().strip() == "ready"
    for child in children:
        child.stdin.write("go\n")
        child.stdin.flush()
    return [json.loads(child.communicate()[0].strip().splitlines()[-1]) for child in children]


def child_result(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, check=True,
                         env=dict(os.environ, OMP_NUM_THREADS="1"))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "out")
    parser.add_argument("--runs", type=int, nargs="+", default=[8, 16], help="heurl runs vmapped at once")
    parser.add_argument("--steps", type=int, default=1000, help="heurl update steps timed per run")
    parser.add_argument("--heuristic-at", default="collect", choices=["collect", "replay"])
    parser.add_argument("--sb3-runs", type=int, default=3)
    parser.add_argument("--sb3-steps", type=int, default=500, help="SB3 steps timed after learning_starts")
    parser.add_argument("--sb3-learning-starts", type=int, default=1000)
    parser.add_argument("--total-timesteps", type=int, default=100_000, help="the run length extrapolated to")
    parser.add_argument("--child", choices=["heurl", "sb3", "peak"], help=argparse.SUPPRESS)
    args = parser.parse_args()

    if args.child == "heurl":
        print(json.dumps(heurl_child(args.runs[0], args.steps, args.heuristic_at)))
        return
    if args.child == "sb3":
        print(json.dumps(sb3_child(args.sb3_runs, args.sb3_steps, args.sb3_learning_starts,
                                   args.total_timesteps)))
        return
    if args.child == "peak":
        print(json.dumps(dict(flops_per_s=matmul_peak())))
        return

    if any(runs % 2 for runs in args.runs):
        parser.error("--runs must be even: the two-process rows split them in halves")
    args.out.mkdir(parents=True, exist_ok=True)
    peak = child_result(["--child", "peak"])["flops_per_s"]
    flops = update_flops()
    bound = peak / flops
    common = ["--child", "heurl", "--steps", str(args.steps), "--heuristic-at", args.heuristic_at]
    rows = []
    for runs in args.runs:
        [one] = together([spawn([*common, "--runs", str(runs)], single_thread=False)])
        rows.append(dict(side="heurl, 1 process", **one))
        halves = together([spawn([*common, "--runs", str(runs // 2)], single_thread=True) for _ in range(2)])
        rows.append(dict(side="heurl, 2 processes", runs=runs, update_steps=args.steps,
                         compile_s=max(h["compile_s"] for h in halves),
                         train_s=max(h["train_s"] for h in halves),
                         steps_per_s=sum(h["steps_per_s"] for h in halves),
                         max_rss_mb=max(h["max_rss_mb"] for h in halves),
                         buffer_bytes_per_run=halves[0]["buffer_bytes_per_run"]))
    sb3 = child_result(["--child", "sb3", "--sb3-runs", str(args.sb3_runs),
                        "--sb3-steps", str(args.sb3_steps),
                        "--sb3-learning-starts", str(args.sb3_learning_starts),
                        "--total-timesteps", str(args.total_timesteps)])
    for row in rows:
        row["vs_sb3"] = row["steps_per_s"] / sb3["steps_per_s"]
        row["fraction_of_matmul_bound"] = row["steps_per_s"] / bound
    result = dict(meta=dict(cpu_count=os.cpu_count(), processor=_cpu_model(), heuristic_at=args.heuristic_at),
                  matmul_peak_gflop_per_s=peak / 1e9, update_mflop=flops / 1e6,
                  matmul_bound_updates_per_s=bound,
                  heurl=rows, sb3=sb3)
    (args.out / "sac_vs_sb3.json").write_text(json.dumps(result, indent=2))

    print(f"float32 matmul peak {peak / 1e9:.0f} GFLOP/s; one update {flops / 1e6:.0f} MFLOP "
          f"-> matmul-bound {bound:.0f} updates/s")
    print(f"{'side':<22}{'runs':>5}{'steps/s':>10}{'x SB3':>7}{'of bound':>10}{'compile s':>11}{'RSS MB':>8}")
    for row in rows:
        print(f"{row['side']:<22}{row['runs']:>5}{row['steps_per_s']:>10.0f}{row['vs_sb3']:>7.2f}"
              f"{row['fraction_of_matmul_bound']:>10.0%}{row['compile_s']:>11.1f}{row['max_rss_mb']:>8.0f}")
    print(f"{'SB3, one at a time':<22}{sb3['runs']:>5}{sb3['steps_per_s']:>10.0f}{1.0:>7.2f}"
          f"{sb3['steps_per_s'] / bound:>10.0%}{'':>11}{sb3['max_rss_mb']:>8.0f}")
    print(f"SB3 timed {sb3['timed_steps']} steps after learning_starts per run; "
          f"a {args.total_timesteps}-step run "
          f"extrapolates to {sb3['full_run_s_estimate'] / 60:.1f} min. heurl replay buffer: "
          f"{rows[0]['buffer_bytes_per_run'] / 1e6:.1f} MB per run ({args.heuristic_at}).")


def _cpu_model() -> str:
    with contextlib.suppress(OSError), open("/proc/cpuinfo") as lines:
        for line in lines:
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return ""


if __name__ == "__main__":
    main()
