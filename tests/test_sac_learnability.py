"""SAC learns: Point Maze PM-A from its sparse reward alone, and gymnax Pendulum (slow tier)."""

import jax
import numpy as np
import pytest

import heurl.envs as envs
from heurl.algos.sac import SACConfig, train
from heurl.heuristics import HeuristicParams
from heurl.heuristics.registry import NoHeuristic, Region

pytestmark = pytest.mark.slow


def train_seeds(config, env, heuristic, params, seeds):
    keys = jax.random.split(jax.random.key(0), seeds)
    return jax.device_get(jax.jit(jax.vmap(lambda k: train(config, env, heuristic, params, k)))(keys))


def test_reaches_the_goal_of_pm_a_without_heuristic():
    """Sparse reward only (the region heuristic is built but weighted 0). A uniform random policy
    reaches the goal in about 1 of 25 episodes (errors.md §1.4); SAC's first success in evaluation
    comes at 25k-50k steps and not for every seed, hence three seeds and a 60k budget."""
    env = envs.make("PointMaze", map="PM-A")
    config = SACConfig(total_timesteps=60_000, buffer_size=60_000)
    out = train_seeds(config, env, Region().build(env, {"map": "PM-A"}), HeuristicParams(scale=0.0), seeds=3)
    learned = (out["eval/success_rate"].max(axis=1) >= 0.9) & (out["test_mean/success_rate"] >= 0.8)
    assert learned.any(), out["eval/success_rate"]


def test_pendulum_within_half_the_sb3_zoo_budget():
    """rl-baselines3-zoo trains SAC on Pendulum-v1 for 20k steps; mean return -250 is "swung up and held"."""
    env = envs.make("Gymnax", id="Pendulum-v1")
    config = SACConfig(total_timesteps=10_000, buffer_size=10_000, learning_starts=1_000, eval_every=2_000)
    out = train_seeds(config, env, NoHeuristic().build(env, {}), HeuristicParams(scale=0.0), seeds=2)
    assert np.all(out["eval/task_return"][:, -2:] >= -250), out["eval/task_return"]
    assert np.all(out["test_mean/task_return"] >= -250), out["test_mean/task_return"]
