"""DQN learns: FL-A's goal by the shortest route without a heuristic, and gymnax CartPole to ~500.

Slow (minutes): run with ``pytest -m slow``.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import heurl.envs as envs
from heurl.algos.dqn import DQNConfig, train
from heurl.heuristics import HeuristicParams
from heurl.heuristics.registry import NoHeuristic, PathPotential

SEEDS = 3


def train_seeds(config, env, heuristic, params):
    stack = lambda item: jax.tree.map(lambda x: jnp.stack([x] * SEEDS), item)  # noqa: E731
    program = jax.jit(jax.vmap(lambda c, p, k: train(c, env, heuristic, p, k)))
    return program(stack(config), stack(params), jax.vmap(jax.random.key)(jnp.arange(SEEDS)))


@pytest.mark.slow
def test_solves_frozen_lake_without_a_heuristic():
    """The study's schedule in a fifth of its budget: epsilon falls over the first 1,000 episodes (the
    default 0.1 of 10,000), after which every seed learns the 25-move diagonal within a few hundred."""
    env = envs.make("FrozenLake", map="FL-A")
    heuristic = PathPotential().build(env, {"map": "FL-A"})
    config = DQNConfig(episodes=2000, eval_every=500, exploration_fraction=0.5)
    out = train_seeds(config, env, heuristic, HeuristicParams(scale=0.0))
    np.testing.assert_array_equal(out["eval/success_rate"][:, -2:], 1.0)
    np.testing.assert_allclose(out["eval/length"][:, -1], 25.0, rtol=1e-6)  # a float32 mean of 15 lengths


@pytest.mark.slow
def test_solves_gymnax_cartpole():
    """CleanRL's hyperparameters with a CartPole-sized episode budget: 1,500 episodes, about 200k steps
    (CleanRL trains 500k). Exploration decays over the first 150 episodes, and learning starts after
    1,000 steps, since the early falling episodes take only ~10 steps each."""
    env = envs.make("Gymnax", id="CartPole-v1")
    config = DQNConfig(episodes=1500, eval_every=100, exploration_fraction=0.1, learning_starts=1000)
    out = train_seeds(config, env, NoHeuristic().build(env, {}), HeuristicParams(scale=0.0))
    final = np.asarray(out["eval/task_return"][:, -1])
    assert final.mean() >= 450, final
    assert np.all(np.asarray(out["train/steps"]).sum(1) <= 500_000)
