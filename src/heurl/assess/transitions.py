"""A tabular task's transition model, read from where heurl can find one.

``TabularModel`` holds ``P[s][a] = [(prob, next_state, reward, terminated), ...]`` (Gymnasium's
toy-text layout) as padded arrays ``[states, actions, outcomes]``; padding outcomes have probability
0. Models are read from heurl's Frozen Lake (any map, slippery too), from a Gymnasium environment's
``env.unwrapped.P`` (FrozenLake, Taxi, CliffWalking), and from a user environment that offers
``transition_model()`` in the same layout (a heurl environment, or a Gymnasium one's ``unwrapped``).
State indices are the task's observations: a tabular task observes its state index.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from heurl.envs.core import Discrete
from heurl.envs.frozen_lake import FrozenLake
from heurl.errors import ConfigError

START_PROBES = 256  # resets read for the start states of a model that does not list its start distribution


@dataclass(frozen=True)
class TabularModel:
    prob: np.ndarray  # [S, A, K] float64
    next_state: np.ndarray  # [S, A, K] int
    reward: np.ndarray  # [S, A, K] float64
    terminated: np.ndarray  # [S, A, K] bool
    start: np.ndarray  # [S] bool: the states an episode can start in

    @property
    def n_states(self) -> int:
        return self.prob.shape[0]

    @property
    def n_actions(self) -> int:
        return self.prob.shape[1]

    def reachable(self) -> np.ndarray:
        """[S] bool: the states reachable from a start through transitions that do not terminate.

        A state entered only by terminating transitions ends the episode there: it is not a state the
        agent chooses an action in, so no measure counts it."""
        seen = self.start.copy()
        frontier = seen.copy()
        going_on = (self.prob > 0) & ~self.terminated
        while frontier.any():
            entered = np.zeros_like(seen)
            entered[self.next_state[frontier][going_on[frontier]]] = True
            frontier = entered & ~seen
            seen |= entered
        return seen


def from_table(P, start: np.ndarray) -> TabularModel:
    """The model of a Gymnasium-layout table ``P[s][a] = [(prob, next, reward, terminated), ...]``."""
    n_states = len(P)
    n_actions = len(P[0])
    width = max(len(P[s][a]) for s in range(n_states) for a in range(n_actions))
    prob = np.zeros((n_states, n_actions, width))
    next_state = np.tile(np.arange(n_states)[:, None, None], (1, n_actions, width))
    reward = np.zeros((n_states, n_actions, width))
    terminated = np.ones((n_states, n_actions, width), bool)  # padding: never followed
    for s in range(n_states):
        for a in range(n_actions):
            for k, (p, nxt, r, term) in enumerate(P[s][a]):
                prob[s, a, k], next_state[s, a, k], reward[s, a, k], terminated[s, a, k] = p, nxt, r, term
    return TabularModel(prob, next_state, reward, terminated, np.asarray(start, bool))


def frozen_lake_model(env: FrozenLake) -> TabularModel:
    """heurl's Frozen Lake as a table: the same moves, slips, rewards and absorbing G and H cells."""
    cells = env.nrow * env.ncol
    next_cell = np.asarray(env.next_cell)
    terminal = np.asarray(env.is_terminal)
    entry_reward = np.asarray(env.entry_reward, np.float64)
    if env.slippery:  # outcome k moves in direction (action - 1 + k) % 4, as FrozenLake.step draws it
        fail = (1.0 - env.success_rate) / 2.0
        probs = np.array([fail, env.success_rate, fail])
        directions = (np.arange(4)[:, None] - 1 + np.arange(3)[None, :]) % 4  # [action, outcome]
    else:
        probs, directions = np.ones(1), np.arange(4)[:, None]
    next_state = next_cell[:, directions]  # [cell, action, outcome]
    absorbing = terminal[:, None, None]  # G and H stay put and pay nothing (FrozenLake.step)
    next_state = np.where(absorbing, np.arange(cells)[:, None, None], next_state)
    reward = np.where(absorbing, 0.0, entry_reward[next_state])
    prob = np.broadcast_to(probs, next_state.shape).copy()
    start = np.zeros(cells, bool)
    start[np.asarray(env.start_cells)] = True
    return TabularModel(prob, next_state, reward, terminal[next_state], start)


def _reset_starts(env, n_states: int) -> np.ndarray:
    """The start states seen in ``START_PROBES`` resets of a heurl environment."""
    obs, _ = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), START_PROBES))
    start = np.zeros(n_states, bool)
    start[np.asarray(obs).astype(int)] = True
    return start


def _gymnasium_starts(gym_env, n_states: int) -> np.ndarray:
    distribution = getattr(gym_env.unwrapped, "initial_state_distrib", None)
    if distribution is not None and len(distribution) == n_states:
        return np.asarray(distribution) > 0
    start = np.zeros(n_states, bool)
    for seed in range(START_PROBES):
        start[int(gym_env.reset(seed=seed)[0])] = True
    return start


def transition_model(env, task: str, field: str = "assess.reference.name") -> TabularModel:
    """The model of ``env`` (the study's built environment, perhaps observed), or a ConfigError naming
    the task and the way out (``learned``)."""
    from heurl.envs.gymnasium_env import GymnasiumEnv

    inner = getattr(env, "env", env)  # an ObservedEnv's wrapped environment
    no_model = ConfigError(field, f"task {task!r} has no transition model heurl can read (heurl's "
                           "FrozenLake, Gymnasium's env.unwrapped.P, or the env's transition_model())",
                           "use reference: {name: learned, from: LABEL}, "
                           "LABEL an algorithm of a stored study")
    for space in (inner.observation_space, inner.action_space):
        if not isinstance(space, Discrete):
            raise no_model
    if isinstance(inner, FrozenLake):
        model = frozen_lake_model(inner)
    elif isinstance(inner, GymnasiumEnv):
        import gymnasium

        gym_env = gymnasium.make(inner.id, disable_env_checker=True, **inner.kwargs)
        unwrapped = gym_env.unwrapped
        table = unwrapped.transition_model() if hasattr(unwrapped, "transition_model") else getattr(
            unwrapped, "P", None)
        if table is None:
            raise no_model
        model = from_table(table, _gymnasium_starts(gym_env, len(table)))
        gym_env.close()
    elif hasattr(inner, "transition_model"):
        table = inner.transition_model()
        model = from_table(table, _reset_starts(inner, len(table)))
    else:
        raise no_model
    if model.n_states != inner.observation_space.n or model.n_actions != inner.action_space.n:
        raise ConfigError(field, f"the transition model of {task!r} has {model.n_states} states x "
                          f"{model.n_actions} actions, the task {inner.observation_space.n} x "
                          f"{inner.action_space.n}", "give P[s][a] for every observation s and action a")
    return model
