"""A user's own learner for heurl: tabular Expected SARSA, following heurl's algorithm contract.

    train(config, env, heuristic, heuristic_params, key, progress=None) -> dict of arrays

``config`` is a @hyperparameters dataclass (floats are vmapped across runs, the rest shape the program).
The learner brings its update step, a block of ``eval_every`` training episodes that
``heurl.algos.discrete_episodes.discrete_episode`` plays (it corrupts the heuristic term with
``heurl.heuristics.corrupt`` and does the bookkeeping), and how its policy acts and what a state is
worth; the run skeleton (``heurl.algos.skeleton``) evaluates, keeps the best checkpoint, reports
``progress`` and names the arrays the report reads (``eval/x``, ``eval/success_rate``...).
"""

import jax
import jax.numpy as jnp

from heurl.algos import skeleton
from heurl.algos.discrete_episodes import (EpisodeBudget, discrete_episode, epsilon_greedy_action,
                                          greedy_action, training_records)
from heurl.algos.registry import Algorithm
from heurl.hyperparameters import hyperparameters, param


@hyperparameters
class ExpectedSarsaConfig(EpisodeBudget):  # episodes, eval_every, eval_episodes
    alpha: float = param(0.1, within=(0.0, 1.0))
    gamma: float = param(0.99, within=(0.0, 1.0))
    epsilon: float = param(0.1, within=(0.0, 1.0))


def action_values(policy, obs):
    """The table's row of ``obs``; ``policy.params`` is what ``train`` returned as its policy."""
    return policy.params["q"][obs]


def act(policy, obs, key, deterministic):
    """The greedy action, ties broken at random (exploring is training's business, not the policy's)."""
    return greedy_action(jax.random.uniform(key), action_values(policy, obs))


def value(policy, obs):
    """V(s): the largest action value."""
    return action_values(policy, obs).max(-1)


def train(config, env, heuristic, heuristic_params, key, progress=None):
    n_states, n_actions = env.observation_space.n, env.action_space.n
    agent_key, eval_key = jax.random.split(key)
    q = jnp.zeros((n_states, n_actions))

    def update(q, obs, action, reward, next_obs, terminated, active):
        greedy = jax.nn.one_hot(jnp.argmax(q[next_obs]), n_actions)
        policy = config.epsilon / n_actions + (1.0 - config.epsilon) * greedy  # epsilon-greedy at next_obs
        target = reward + config.gamma * jnp.where(terminated, 0.0, policy @ q[next_obs])
        return q.at[obs, action].add(jnp.where(active, config.alpha * (target - q[obs, action]), 0.0))

    def train_block(q, block):  # the update step: the episodes between two evaluations
        def train_episode(carry, episode):
            q, visits = carry
            explore = lambda draws, q, obs: epsilon_greedy_action(draws, q[obs], config.epsilon)
            q, seen, totals = discrete_episode(env, heuristic, heuristic_params,
                                               jax.random.fold_in(agent_key, episode), explore, update, q)
            return (q, visits + seen), totals

        episodes = block * config.eval_every + jnp.arange(config.eval_every)
        (q, visits), totals = jax.lax.scan(train_episode, (q, jnp.zeros(n_states, jnp.int32)), episodes)
        return q, (visits, totals)

    setup = skeleton.Setup(config, env, heuristic, heuristic_params, act, action_values)
    schedule = skeleton.Schedule(config.episodes // config.eval_every, config.eval_every, config.eval_every)
    q, best, (visits, totals), evaluations = skeleton.train_and_evaluate(
        setup, schedule, train_block, lambda q: {"q": q}, q, eval_key, progress)
    return {**skeleton.evaluation_outputs(schedule, evaluations), **training_records(visits, totals),
            **skeleton.run_outputs({"q": q}, config.episodes, best, eval_key)}


EXPECTED_SARSA = Algorithm("expected_sarsa", ExpectedSarsaConfig, train, budget_unit="episodes",
                           needs_discrete_observations=True, act=act, value=value,
                           action_values=action_values)
