"""Episodes of agents with discrete actions: epsilon-greedy choice and whole-episode rollouts.

Shared by the tabular and deep Q-learners: ``discrete_episode`` runs one fixed-shape episode (steps
after the end are masked) and reports what the study records about it, with or without learning
on the way (the run skeleton's greedy evaluations on discrete observations are its episodes too);
``training_records`` names the training arrays a run returns.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from heurl.algos.records import route_share
from heurl.envs.core import Environment
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams, corrupt
from heurl.heuristics.corruption import corruption_draws
from heurl.heuristics.shaping import PotentialShaping
from heurl.hyperparameters import hyperparameters, param

POLICY_DRAWS = 2  # uniforms per step: explore test and random action; greedy tie-break


@hyperparameters
class EpisodeBudget:
    """The budget of a learner that counts episodes, as the paper's Q-learning and DQN runs do."""

    episodes: int = param(10_000, within=(1, None), doc="training episodes")
    eval_every: int = param(1_000, within=(1, None), doc="episodes between greedy evaluations")
    eval_episodes: int = param(15, within=(1, None), doc="episodes per evaluation")

    def check(self) -> None:
        if self.episodes % self.eval_every:
            raise ConfigError("eval_every", f"{self.eval_every} does not divide episodes = {self.episodes}",
                              "evaluate at a divisor of the episode count")


def uniform_index(u: jax.Array, n) -> jax.Array:
    """An index uniform over ``0 .. n-1`` from a uniform ``u`` in [0, 1)."""
    return jnp.minimum((u * n).astype(jnp.int32), n - 1)


def greedy_action(u: jax.Array, q_values: jax.Array) -> jax.Array:
    """argmax with ties broken uniformly at random by one uniform ``u``."""
    is_max = q_values == q_values.max()
    pick = uniform_index(u, is_max.sum())
    return jnp.argmax(jnp.cumsum(is_max) > pick)


def epsilon_greedy_action(draws: jax.Array, q_values: jax.Array, epsilon: jax.Array) -> jax.Array:
    """With probability epsilon a uniformly random action, else greedy; from ``POLICY_DRAWS`` uniforms.

    Given draws[0] < epsilon, draws[0] / epsilon is again uniform, so it also picks the random action.
    """
    explore = draws[0] < epsilon
    random_action = uniform_index(draws[0] / jnp.where(explore, epsilon, 1.0), q_values.shape[0])
    return jnp.where(explore, random_action, greedy_action(draws[1], q_values))


def linear_schedule(start, end, fraction, total, t) -> jax.Array:
    """``start`` falling linearly to ``end`` over the first ``fraction`` of ``total``, then ``end``."""
    progress = jnp.minimum(t / jnp.maximum(fraction * total, 1.0), 1.0)
    return start + progress * (end - start)


def discrete_episode(env: Environment, heuristic: PotentialShaping, heuristic_params: HeuristicParams,
                     key: jax.Array, policy, update=None, learner_state=None):
    """Run one episode to its end; return the learner state, cell visits and per-episode totals.

    ``policy(draws, learner_state, obs) -> action`` gets ``POLICY_DRAWS`` uniforms per step. With
    ``update``, each transition calls ``update(learner_state, obs, action, learner_reward, next_obs,
    terminated, active)`` where ``learner_reward`` is the task reward plus the scaled, corrupted
    heuristic term. Steps after the episode ended are computed but inactive (``active`` False), so
    every episode has one shape; ``update`` masks its own change, because selecting between whole
    old and new tables each step would cost far more than the update.

    Random numbers dominate the cost of a tabular step, so the policy's and the corruption's are
    drawn for the whole episode at once and as few as possible, and the environment's key is
    derived inside the step, where XLA drops it for a deterministic environment that ignores it.
    """
    reset_key, env_key, policy_key, draw_key = jax.random.split(key, 4)
    obs, state = env.reset(reset_key)
    steps = env.max_episode_steps
    xs = (jnp.arange(steps), jax.random.uniform(policy_key, (steps, POLICY_DRAWS)),
          corruption_draws(draw_key, (steps,)))

    def step(carry, xs):
        learner_state, obs, state, done = carry
        t, policy_draws, corruption = xs
        action = policy(policy_draws, learner_state, obs)
        next_obs, next_state, reward, terminated, truncated, info = env.step(
            jax.random.fold_in(env_key, t), state, action)
        true_term = heuristic.term(heuristic_params, state, next_state, terminated)
        received, flipped = corrupt(corruption, true_term, heuristic_params)
        active = ~done
        if update is not None:
            learner_reward = reward + heuristic_params.scale * received
            learner_state = update(learner_state, obs, action, learner_reward, next_obs, terminated, active)
        done = done | terminated | truncated
        trace = dict(cell=next_obs, active=active, reward=reward, received=received, true_term=true_term,
                     flipped=flipped, success=info["success"], on_route=heuristic.on_route(next_state))
        return (learner_state, next_obs, next_state, done), trace

    (learner_state, *_), trace = jax.lax.scan(step, (learner_state, obs, state, jnp.bool_(False)), xs)
    active = trace["active"]
    visits = jnp.zeros(env.observation_space.n, jnp.int32).at[obs].add(1).at[trace["cell"]].add(active)
    masked_sum = lambda x: jnp.sum(jnp.where(active, x, 0), axis=0)  # noqa: E731
    totals = dict(
        task_return=masked_sum(trace["reward"]),
        received_heuristic=masked_sum(trace["received"]),
        true_heuristic=masked_sum(trace["true_term"]),
        length=masked_sum(1),
        flips=masked_sum(trace["flipped"]),
        success=jnp.any(active & trace["success"]),
        on_route=route_share(heuristic.on_route(state), trace["on_route"], active) >= heuristic.route_threshold,
    )
    return learner_state, visits, totals


def training_records(train_visits, train_totals) -> dict[str, jax.Array]:
    """Name the training arrays one run returns: one entry per training episode, except ``train/visits``
    (cells entered per evaluation block)."""
    flat = lambda x: x.reshape(-1)  # noqa: E731  [blocks, episodes_per_block] -> [episodes]
    return {
        "train/task_return": flat(train_totals["task_return"]),
        "train/received_heuristic": flat(train_totals["received_heuristic"]),
        "train/true_heuristic": flat(train_totals["true_heuristic"]),
        "train/length": flat(train_totals["length"]),
        "train/flip_rate": flat(train_totals["flips"] / jnp.maximum(train_totals["length"], 1)),
        "train/success": flat(train_totals["success"]),
        "train/visits": train_visits,
    }


def greedy_act(action_values):
    """``act(policy, obs, key, deterministic)`` of a learner greedy on ``action_values(policy, obs)``, ties
    broken by a uniform from ``key``. Exploration is training's schedule, not the policy's, so the
    stochastic protocol is greedy too."""
    def act(policy, obs, key, deterministic):
        return greedy_action(jax.random.uniform(key), action_values(policy, obs))
    return act


def greedy_value(action_values):
    """``value(policy, obs)``: the largest of ``action_values``, V(s) = max_a Q(s, a)."""
    return lambda policy, obs: action_values(policy, obs).max(-1)
