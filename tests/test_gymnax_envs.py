"""gymnax environments through heurl's interface: same dynamics, no auto-reset, truncation kept."""

import gymnax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import heurl.envs as envs
from heurl.errors import ConfigError


def test_gymnax_step_api_is_the_one_heurl_wraps():
    """gymnax 1.0 returns six values from step and resets by itself; the adapter relies on step_env."""
    env, params = gymnax.make("CartPole-v1")
    obs, state = env.reset(jax.random.key(0), params)
    assert len(env.step(jax.random.key(1), state, 0, params)) == 6
    assert len(env.step_env(jax.random.key(1), state, 0, params)) == 5


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Acrobot-v1", "Pendulum-v1", "MountainCarContinuous-v0"])
def test_steps_equal_gymnax_until_the_episode_ends(env_id):
    ours = envs.make("Gymnax", id=env_id)
    ref, params = gymnax.make(env_id)
    obs, state = ours.reset(jax.random.key(0))
    ref_obs, ref_state = ref.reset(jax.random.key(0), params)
    np.testing.assert_array_equal(obs, ref_obs)
    rng = np.random.default_rng(0)
    for t in range(60):
        if isinstance(ours.action_space, envs.Discrete):
            action = jnp.int32(rng.integers(ours.action_space.n))
        else:
            action = jnp.asarray(rng.uniform(-1, 1, ours.action_space.shape), jnp.float32)
        key = jax.random.key(t)
        ref_out = ref.step(key, state, action, params)  # from our state, so rounding cannot accumulate
        obs, state, reward, terminated, truncated, info = ours.step(key, state, action)
        ref_obs, _, ref_reward, ref_term, ref_trunc, ref_info = ref_out
        if ref_term or ref_trunc:  # gymnax has reset; we have not
            np.testing.assert_allclose(obs, ref_info["final_observation"], rtol=1e-6, atol=1e-6)
            break
        # gymnax jits its whole step, so XLA may round the last bit differently
        np.testing.assert_allclose(obs, ref_obs, rtol=1e-6, atol=1e-6)
        assert float(reward) == pytest.approx(float(ref_reward), abs=1e-5)
        assert bool(terminated) == bool(ref_term)


def test_truncation_at_the_configured_limit():
    env = envs.make("Gymnax", id="Pendulum-v1", max_episode_steps=5)
    _, state = env.reset(jax.random.key(0))
    truncs = []
    for t in range(5):
        _, state, _, term, trunc, _ = env.step(jax.random.key(t), state, jnp.zeros(1))
        truncs.append(bool(trunc))
    assert truncs == [False] * 4 + [True]


def test_unknown_gymnax_env_is_refused():
    with pytest.raises(ConfigError, match="not wired"):
        envs.make("Gymnax", id="Breakout-MinAtar")
