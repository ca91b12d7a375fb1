"""Tabular Q-learning with epsilon-greedy exploration, as one pure, vmappable train function.

The learner sees the task reward plus the (possibly corrupted) heuristic term, scaled by
``heuristic_params.scale``:

    Q(s, a) += alpha * (r + scale * F'(s, s') + gamma * max_a' Q(s', a') - Q(s, a))

with no bootstrap from a terminal s' (a truncated s' still bootstraps). Every ``eval_every``
episodes the greedy policy (ties broken at random) plays ``eval_episodes`` episodes.

Defaults are errors.md §7: alpha 0.02, gamma 0.99, constant epsilon 0.1, 10,000 episodes.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp

from heurl.algos.discrete_episodes import (EpisodeBudget, epsilon_greedy_action, episode_records, greedy_action,
                                          linear_schedule, play_episode)
from heurl.algos.trained_policy import better_checkpoint, policy_outputs, unevaluated
from heurl.envs.core import Environment
from heurl.heuristics import HeuristicParams
from heurl.heuristics.shaping import PotentialShaping
from heurl.hyperparameters import hyperparameters, param
from heurl.study import progress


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


def train(config: QLearningConfig, env: Environment, heuristic: PotentialShaping, params: HeuristicParams,
          key: jax.Array) -> dict[str, jax.Array]:
    """Train one agent; return its evaluation and training records as arrays (``episode_records``), and its
    final and best tables (``trained_policy.policy_outputs``)."""
    n_states, n_actions = env.observation_space.n, env.action_space.n
    blocks, per_block = config.episodes // config.eval_every, config.eval_every
    agent_key, eval_key = jax.random.split(key)
    q = jnp.full((n_states, n_actions), config.initial_q, dtype=jnp.float32)

    def update(q, obs, action, reward, next_obs, terminated, active):
        target = reward + config.gamma * jnp.where(terminated, 0.0, q[next_obs].max())
        return q.at[obs, action].add(jnp.where(active, config.alpha * (target - q[obs, action]), 0.0))

    def train_episode(carry, episode):
        q, visits = carry
        epsilon = linear_epsilon(config, episode)
        policy = lambda draws, q, obs: epsilon_greedy_action(draws, q[obs], epsilon)  # noqa: E731
        q, episode_visits, totals = play_episode(env, heuristic, params, jax.random.fold_in(agent_key, episode),
                                                 policy, update, q)
        return (q, visits + episode_visits), totals

    def evaluate(q, block):
        keys = jax.random.split(jax.random.fold_in(eval_key, block), config.eval_episodes)
        policy = lambda draws, q, obs: greedy_action(draws[1], q[obs])  # noqa: E731
        _, visits, totals = jax.vmap(lambda k: play_episode(env, heuristic, params, k, policy, None, q))(keys)
        return visits.sum(0), totals

    def train_block(carry, block):
        q, best = carry
        episodes = block * per_block + jnp.arange(per_block)
        (q, visits), totals = jax.lax.scan(train_episode, (q, jnp.zeros(n_states, jnp.int32)), episodes)
        eval_visits, eval_totals = evaluate(q, block)
        progress.advance(per_block)
        best = better_checkpoint(best, q, eval_totals, (block + 1) * per_block)
        return (q, best), (visits, totals, eval_visits, eval_totals)

    (q, best), (train_visits, train_totals, eval_visits, eval_totals) = jax.lax.scan(
        train_block, (q, unevaluated(q)), jnp.arange(blocks))
    records = episode_records(config.eval_every, train_visits, train_totals, eval_visits, eval_totals)
    return {**records, "final/q_table": q,
            **policy_outputs(dict(q_table=q), config.episodes, dict(q_table=best.params), best.x, eval_key)}


