"""The acting function of a stored policy, for each built-in algorithm: ``act(key, obs) -> action``.

Each acts as its algorithm's own evaluation does (greedy values with random tie-breaks for the
Q-learners, the mean action for PPO, HEPO and the SAC family), from the parameter tree that its
``train`` returned (``heurl.algos.trained_policy``) and the study stored. ``values`` is set for
the Q-learners, whose evaluation on discrete observations draws its tie-breaks from the episode's
own uniforms (``discrete_episodes.play_episode``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from heurl.algos import dqn, ppo, sac
from heurl.algos.discrete_episodes import greedy_action
from heurl.algos.normalization import RunningMeanStd
from heurl.algos.ppo_skeleton import prepared
from heurl.envs.core import Discrete, Environment
from heurl.errors import ConfigError


@dataclass(frozen=True)
class Acting:
    env: Environment  # the environment as the policy sees it (PPO's one-hot cells, for instance)
    act: Callable  # act(key, obs) -> action
    values: Callable | None = None  # values(obs) -> action values, for greedy policies


def greedy(values: Callable, env: Environment) -> Acting:
    return Acting(env, lambda key, obs: greedy_action(jax.random.uniform(key), values(obs)), values)


def q_table(config, env, params) -> Acting:
    return greedy(lambda obs: params["q_table"][obs], env)


def q_network(config, env, params) -> Acting:
    network = dqn.Task.of(env, None).network
    return greedy(lambda obs: network.apply(params, obs), env)


def ppo_agent(config, env, params, critics: int = 1) -> Acting:
    env = ppo.with_vector_observations(env)
    distribution = ppo.action_distribution(env.action_space)
    agent = ppo.Agent(distribution.num_outputs, distribution.discrete, critics=critics,
                      separate_critics=getattr(config, "separate_critics", False))
    stats = RunningMeanStd(**params["obs_stats"])

    def act(key, obs):
        head, log_std, _ = agent.apply(params["agent"], prepared(config, stats, obs))
        return distribution.executed(distribution.mode(head, log_std))
    return Acting(env, act)


def hepo_agent(config, env, params) -> Acting:
    return ppo_agent(config, env, params, critics=2)


def sac_actor(config, env, params) -> Acting:
    return Acting(env, sac.policy(sac.networks_for(env), params["actor"], params.get("encoder"), 0.0))


ACTING: dict[str, Callable] = {"qlearning": q_table, "dqn": q_network, "ppo": ppo_agent, "hepo": hepo_agent,
                               "sac": sac_actor, "hepo_sac": sac_actor}


def acting(algorithm: str, config, env: Environment, params: dict) -> Acting:
    """How a stored policy of ``algorithm`` acts on ``env``."""
    if algorithm not in ACTING:
        raise ConfigError("RUN", f"no acting function for algorithm {algorithm!r}",
                          f"stored policies act for {', '.join(ACTING)}")
    return ACTING[algorithm](config, env, jax.tree.map(jnp.asarray, params))


def discrete_observations(env: Environment) -> bool:
    return isinstance(env.observation_space, Discrete)
