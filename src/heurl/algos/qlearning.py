"""Tabular Q-learning with epsilon-greedy exploration, as one pure, vmappable train function.

The learner sees the task reward plus the (possibly corrupted) heuristic term, scaled by
``heuristic_params.scale``:

    Q(s, a) += alpha * (r + scale * F'(s, s') + gamma * max_a' Q(s', a') - Q(s, a))

with no bootstrap from a terminal s' (a truncated s' still bootstraps). The run skeleton
(``heurl.algos.skeleton``) evaluates the greedy policy (ties broken at random) every ``eval_every``
episodes; the learner gives it its block of training episodes and ``action_values``, the table's row.

Defaults are errors.md §7: alpha 0.02, gamma 0.99, constant epsilon 0.1, 10,000 episodes.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp

from heurl.algos.discrete_episodes import (EpisodeBudget, discrete_episode, epsilon_greedy_action, greedy_act,
                                          linear_schedule, training_records)
from heurl.algos.skeleton import Policy, Schedule, Setup, evaluation_outputs, run_outputs, train_and_evaluate
from heurl.envs.core import Environment
from heurl.heuristics import HeuristicParams
from heurl.heuristics.shaping import PotentialShaping
from heurl.hyperparameters import hyperparameters, param


@hyperparameters
class QLearningConfig(EpisodeBudget):
    alpha: float = param(0.02, within=(0.0, 1.0), doc="learning rate")
    gamma: float = param(0.99, within=(0.0, 1.0), doc="discount")
    epsilon_start: float = param(0.1, within=(0.0, 1.0), doc="exploration rate in the first episode")
    epsilon_end: float = param(0.1, within=(0.0, 1.0), doc="exploration rate after the decay")
    exploration_fraction: float = param(0.5, within=(0.0, 1.0),
                                        doc="fraction of the episodes over which epsilon falls linearly")
    initial_q: float = param(0.0, doc="initial value of every table entry")
    # A table uses each heuristic term once, at the update of the transition that produced it, so
    # recomputing it "at replay" draws the same kind of fresh corruption: both settings train alike.
    heuristic_at: Literal["collect", "replay"] = param(
        "collect", doc="when the heuristic term is drawn; a table uses each term once, so both train alike")


def linear_epsilon(config: QLearningConfig, episode: jax.Array) -> jax.Array:
    return linear_schedule(config.epsilon_start, config.epsilon_end, config.exploration_fraction,
                           config.episodes, episode)


def action_values(policy: Policy, obs) -> jax.Array:
    """The table's row of ``obs``: what the greedy policy acts on."""
    return policy.params["q_table"][obs]


def train(config: QLearningConfig, env: Environment, heuristic: PotentialShaping,
          heuristic_params: HeuristicParams, key: jax.Array, progress=None) -> dict[str, jax.Array]:
    """Train one agent in the run skeleton; return its evaluation and training records as arrays, and its
    final and best tables (``{"q_table": ...}``)."""
    n_states, n_actions = env.observation_space.n, env.action_space.n
    per_block = config.eval_every
    agent_key, eval_key = jax.random.split(key)
    q = jnp.full((n_states, n_actions), config.initial_q, dtype=jnp.float32)

    def update(q, obs, action, reward, next_obs, terminated, active):
        target = reward + config.gamma * jnp.where(terminated, 0.0, q[next_obs].max())
        return q.at[obs, action].add(jnp.where(active, config.alpha * (target - q[obs, action]), 0.0))

    def train_episode(carry, episode):
        q, visits = carry
        epsilon = linear_epsilon(config, episode)
        policy = lambda draws, q, obs: epsilon_greedy_action(draws, q[obs], epsilon)  # noqa: E731
        episode_key = jax.random.fold_in(agent_key, episode)
        q, episode_visits, totals = discrete_episode(env, heuristic, heuristic_params, episode_key, policy,
                                                     update, q)
        return (q, visits + episode_visits), totals

    def train_block(q, block):
        episodes = block * per_block + jnp.arange(per_block)
        (q, visits), totals = jax.lax.scan(train_episode, (q, jnp.zeros(n_states, jnp.int32)), episodes)
        return q, (visits, totals)

    setup = Setup(config, env, heuristic, heuristic_params, greedy_act(action_values), action_values)
    schedule = Schedule(config.episodes // per_block, per_block, config.eval_every)
    q, best, (train_visits, train_totals), evaluations = train_and_evaluate(
        setup, schedule, train_block, lambda q: {"q_table": q}, q, eval_key, progress)
    return {**evaluation_outputs(schedule, evaluations), **training_records(train_visits, train_totals),
            "final/q_table": q, **run_outputs({"q_table": q}, config.episodes, best, eval_key)}
