"""gymnax environments behind heurl's interface, used as they are.

gymnax 1.0's own ``step`` resets by itself; heurl's ``step`` must not (the learner and the
heuristic need the state a transition reached), so this calls gymnax's ``step_env`` and its
``is_truncated`` and leaves resetting to the caller, as every heurl environment does.
"""

from __future__ import annotations

import jax.numpy as jnp

from heurl.envs.core import Box, Discrete
from heurl.errors import ConfigError

# Whether terminating means the task was solved (reaching a goal) or failed (CartPole falling).
SUCCESS_ON_TERMINATION = {
    "CartPole-v1": False, "Pendulum-v1": False, "Acrobot-v1": True,
    "MountainCar-v0": True, "MountainCarContinuous-v0": True,
}


class GymnaxEnv:
    def __init__(self, env_id: str, max_episode_steps: int | None = None):
        import gymnax

        if env_id not in SUCCESS_ON_TERMINATION:
            raise ConfigError("id", f"{env_id!r} is not wired into heurl",
                              f"choose one of {', '.join(SUCCESS_ON_TERMINATION)}")
        self.env_id = env_id
        self._env, params = gymnax.make(env_id)
        if max_episode_steps is not None:
            if max_episode_steps < 1:
                raise ConfigError("max_episode_steps", f"{max_episode_steps} is not positive")
            params = params.replace(max_steps_in_episode=max_episode_steps)
        self.params = params
        self.max_episode_steps = int(params.max_steps_in_episode)
        self.observation_space = _space(self._env.observation_space(params))
        self.action_space = _space(self._env.action_space(params))
        self._success_on_termination = SUCCESS_ON_TERMINATION[env_id]

    def reset(self, key):
        return self._env.reset_env(key, self.params)

    def step(self, key, state, action):
        if isinstance(self.action_space, Box):
            action = jnp.reshape(action, self.action_space.shape)
        obs, next_state, reward, terminated, info = self._env.step_env(key, state, action, self.params)
        truncated = self._env.is_truncated(next_state, self.params)
        success = terminated & self._success_on_termination
        return obs, next_state, reward.astype(jnp.float32), terminated, truncated, {**info, "success": success}


def _space(space):
    if hasattr(space, "n"):
        return Discrete(int(space.n))
    return Box(low=jnp.asarray(space.low), high=jnp.asarray(space.high), shape=tuple(space.shape))
