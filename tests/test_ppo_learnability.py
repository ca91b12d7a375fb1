"""PPO learns: Point Maze PM-A from the sparse reward alone, and gymnax Pendulum (slow tier)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import heurl.envs as envs
from heurl.algos.ppo import PPOConfig, train
from heurl.heuristics import HeuristicParams
from heurl.heuristics.registry import NoHeuristic, Region

pytestmark = pytest.mark.slow


def vmapped_runs(config, env, heuristic, params, seeds):
    keys = jax.vmap(jax.random.key)(jnp.arange(seeds))
    return jax.jit(jax.vmap(lambda k: train(config, env, heuristic, params, k)))(keys)


def test_reaches_the_goal_of_pm_a_without_heuristic():
    """The Point Maze study's settings (CleanRL's defaults but an entropy bonus of 0.01 and no reward
    normalization, 500-step episodes): every seed ends up reaching the goal from the sparse reward."""
    env = envs.make("PointMaze", map="PM-A", max_episode_steps=500)
    config = PPOConfig(total_timesteps=204_800, ent_coef=0.01, norm_reward=False)
    out = vmapped_runs(config, env, Region().build(env, {"map": "PM-A"}), HeuristicParams(scale=0.0), seeds=4)
    success = np.asarray(out["eval/success_rate"])
    final = success[:, -8:].mean(1)  # the last fifth of the 40 evaluations
    assert np.all(final >= 0.6), final
    assert np.mean(final) >= 0.8, final
    assert np.all(np.asarray(out["test_mean/success_rate"]) >= 0.8)
    assert np.all(success[:, :2].mean(1) < 0.5)  # and it was learned, not there from the start


def test_learns_gymnax_pendulum():
    """CleanRL's defaults; a random policy scores about -1,200 per 200-step episode, a swung-up and
    balanced pendulum about -150."""
    env = envs.make("Gymnax", id="Pendulum-v1")
    config = PPOConfig(total_timesteps=204_800, eval_every=10_240)
    out = vmapped_runs(config, env, NoHeuristic().build(env, {}), HeuristicParams(scale=0.0), seeds=3)
    returns = np.asarray(out["eval/task_return"])
    assert np.all(returns[:, 0] < -900), returns[:, 0]
    assert np.all(returns[:, -3:].mean(1) > -300), returns
    assert np.all(np.asarray(out["test_mean/task_return"]) > -300)
