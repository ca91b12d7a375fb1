"""PPO throughput on Point Maze PM-A: heurl's vmapped runs against Stable-Baselines3, same hyperparameters.

heurl: ``--runs`` runs (15 seeds x the 6 error rates of the study, region heuristic) in one
``jit(vmap(train))``, as ``heurl study run`` trains a chunk; compile time is measured apart
(``lower().compile()``) and left out of the rate. SB3: ``PPO("MlpPolicy")`` on Gymnasium-Robotics'
``PointMaze_UMaze-v3`` with the PM-A map (``continuing_task=False``, FlattenObservation,
VecNormalize for the observation (and reward) normalization), a few runs one after another with
``OMP_NUM_THREADS=1``; its time per environment step is extrapolated to the full budget, i.e. to
running all ``--runs`` runs one after another. Both sides evaluate as the study does: 15 mean-action
(deterministic) episodes every ``--eval-every`` steps (5,000), then 15 stochastic and 15 mean-action
test episodes; evaluation steps are work but not counted in the rate. SB3 gets no heuristic term
(adding one in Python would only slow it down).

Each side runs in its own subprocess, which reports its own peak RSS (``ru_maxrss``).

    python bench/ppo_vs_sb3.py --out bench/out
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]
ERROR_RATES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
# The Point Maze study's hyperparameters (CleanRL's ppo_continuous_action defaults but for the entropy
# bonus and reward normalization), shared by both sides.
HYPERPARAMETERS = dict(learning_rate=3e-4, num_envs=1, num_steps=2048, gamma=0.99, gae_lambda=0.95,
                       num_minibatches=32, update_epochs=10, clip_coef=0.2, ent_coef=0.01, vf_coef=0.5,
                       max_grad_norm=0.5, norm_obs=True, norm_reward=False)
MAX_EPISODE_STEPS = 500
EVAL_EPISODES, TEST_EPISODES = 15, 15


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux reports KiB


def heurl_side(runs: int, steps: int, eval_every: int) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    import heurl.envs as envs
    from heurl.algos.ppo import PPOConfig, train
    from heurl.heuristics import HeuristicParams
    from heurl.heuristics.registry import Region

    env = envs.make("PointMaze", map="PM-A", max_episode_steps=MAX_EPISODE_STEPS)
    heuristic = Region().build(env, {"map": "PM-A"})
    config = PPOConfig(total_timesteps=steps, eval_every=eval_every, eval_episodes=EVAL_EPISODES,
                       test_episodes=TEST_EPISODES, **HYPERPARAMETERS)
    config.check()
    configs = jax.tree.map(lambda x: jnp.full(runs, x), config)
    error_rates = np.resize(np.array(ERROR_RATES, np.float32), runs)
    params = HeuristicParams(scale=jnp.ones(runs), gamma_shape=jnp.full(runs, config.gamma),
                             error_rate=jnp.asarray(error_rates), noise_rate=jnp.zeros(runs),
                             noise_scale=jnp.zeros(runs))
    keys = jax.vmap(jax.random.key)(jnp.arange(runs))
    program = jax.jit(jax.vmap(lambda c, p, k: train(c, env, heuristic, p, k)))
    start = time.perf_counter()
    compiled = program.lower(configs, params, keys).compile()
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    out = jax.block_until_ready(compiled(configs, params, keys))
    train_s = time.perf_counter() - start
    env_steps = runs * config.num_iterations * config.batch_size
    return dict(runs=runs, steps_per_run=config.num_iterations * config.batch_size, compile_s=compile_s,
                train_s=train_s, steps_per_s=env_steps / train_s,
                final_success_rate=float(np.mean(out["eval/success_rate"][:, -1])), peak_rss_mib=peak_rss_mib(),
                device=jax.devices()[0].device_kind)


def sb3_side(runs: int, steps: int, eval_every: int) -> dict:
    import gymnasium as gym
    import gymnasium_robotics
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from heurl.envs.point_maze_maps import builtin_map

    torch.set_num_threads(1)
    gym.register_envs(gymnasium_robotics)
    maze_map = [list(row) for row in builtin_map("PM-A").maze_map]

    def make_env():
        return gym.wrappers.FlattenObservation(gym.make("PointMaze_UMaze-v3", maze_map=maze_map, continuing_task=False,
                                                        max_episode_steps=MAX_EPISODE_STEPS))

    hp = HYPERPARAMETERS
    seconds, successes = [], []
    for seed in range(runs):
        start = time.perf_counter()
        venv = VecNormalize(DummyVecEnv([make_env] * hp["num_envs"]), norm_obs=hp["norm_obs"],
                            norm_reward=hp["norm_reward"], gamma=hp["gamma"], clip_obs=10.0, clip_reward=10.0)
        eval_env = VecNormalize(DummyVecEnv([make_env]), training=False, norm_reward=False)
        model = PPO("MlpPolicy", venv, learning_rate=lambda remaining: hp["learning_rate"] * remaining,
                    n_steps=hp["num_steps"], batch_size=hp["num_envs"] * hp["num_steps"] // hp["num_minibatches"],
                    n_epochs=hp["update_epochs"], gamma=hp["gamma"], gae_lambda=hp["gae_lambda"],
                    clip_range=hp["clip_coef"], clip_range_vf=hp["clip_coef"], ent_coef=hp["ent_coef"],
                    vf_coef=hp["vf_coef"], max_grad_norm=hp["max_grad_norm"], seed=seed, device="cpu",
                    policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.Tanh,
                                       log_std_init=0.0, ortho_init=True))
        # EvalCallback counts calls, one per vectorized step
        evaluation = EvalCallback(eval_env, n_eval_episodes=EVAL_EPISODES, eval_freq=eval_every // hp["num_envs"],
                                  deterministic=True, verbose=0)
        model.learn(total_timesteps=steps, callback=evaluation)
        for deterministic in (False, True):
            evaluate_policy(model, eval_env, n_eval_episodes=TEST_EPISODES, deterministic=deterministic)
        seconds.append(time.perf_counter() - start)
        # an episode's return is 1 if it reached the goal (which ends it), else 0
        successes.append(float(evaluation.last_mean_reward))
    return dict(runs=runs, steps_per_run=steps, run_s=seconds, steps_per_s=runs * steps / sum(seconds),
                final_success_rate=float(np.mean(successes)), peak_rss_mib=peak_rss_mib(),
                threads=torch.get_num_threads())


def in_subprocess(side: str, runs: int, steps: int, eval_every: int, env: dict | None = None) -> dict:
    cmd = [sys.executable, __file__, "--side", side, "--side-runs", str(runs), "--side-steps", str(steps),
           "--eval-every", str(eval_every)]
    done = subprocess.run(cmd, check=True, capture_output=True, text=True, env={**os.environ, **(env or {})})
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "out")
    parser.add_argument("--runs", type=int, default=90, help="heurl runs trained at once")
    parser.add_argument("--steps", type=int, default=51_200, help="environment steps per run (both sides)")
    parser.add_argument("--sb3-runs", type=int, default=2, help="SB3 runs timed, then extrapolated to --runs")
    parser.add_argument("--eval-every", type=int, default=5_000,
                        help="environment steps between evaluations (--steps: one, at the end)")
    parser.add_argument("--side", choices=("heurl", "sb3"), help=argparse.SUPPRESS)
    parser.add_argument("--side-runs", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--side-steps", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.side:
        result = (heurl_side if args.side == "heurl" else sb3_side)(args.side_runs, args.side_steps, args.eval_every)
        print(json.dumps(result))
        return

    heurl = in_subprocess("heurl", args.runs, args.steps, args.eval_every)
    sb3 = in_subprocess("sb3", args.sb3_runs, args.steps, args.eval_every,
                        env={"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
    sb3_all_runs_s = args.runs * heurl["steps_per_run"] / sb3["steps_per_s"]
    result = dict(hyperparameters=HYPERPARAMETERS, max_episode_steps=MAX_EPISODE_STEPS, eval_every=args.eval_every,
                  heurl=heurl, sb3=sb3,
                  sb3_all_runs_estimate_s=sb3_all_runs_s, throughput_ratio=heurl["steps_per_s"] / sb3["steps_per_s"],
                  cpu_count=os.cpu_count())
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ppo_vs_sb3.json").write_text(json.dumps(result, indent=2))
    print(f"{'':<34} {'runs':>5} {'env steps/s':>12} {'wall s':>9} {'compile s':>10} {'peak RSS MiB':>13}")
    print(f"{'heurl PPO (jit(vmap), ' + heurl['device'] + ')':<34} {heurl['runs']:>5} {heurl['steps_per_s']:>12,.0f} "
          f"{heurl['train_s']:>9.1f} {heurl['compile_s']:>10.1f} {heurl['peak_rss_mib']:>13.0f}")
    print(f"{'SB3 PPO (one after another)':<34} {sb3['runs']:>5} {sb3['steps_per_s']:>12,.0f} "
          f"{sum(sb3['run_s']):>9.1f} {'':>10} {sb3['peak_rss_mib']:>13.0f}")
    print(f"SB3 for all {args.runs} runs, extrapolated: {sb3_all_runs_s / 60:.0f} min "
          f"(heurl: {(heurl['train_s'] + heurl['compile_s']) / 60:.1f} min incl. compile)")
    print(f"throughput ratio heurl / SB3: {result['throughput_ratio']:.1f}x")


if __name__ == "__main__":
    main()
