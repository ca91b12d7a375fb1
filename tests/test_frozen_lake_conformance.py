"""heurl's Frozen Lake against Gymnasium's FrozenLake-v1, step for step and transition by transition."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import heurl.envs as envs
from heurl.envs.frozen_lake import FrozenLakeState


def random_map(rng: np.random.Generator, nrow: int, ncol: int, p_hole: float = 0.2) -> list[str]:
    """A random rectangular map with 1-3 starts and 1-2 goals whose every start reaches a goal."""
    from heurl.envs.frozen_lake_maps import shortest_route_moves

    while True:
        cells = rng.choice(["F", "H"], size=(nrow, ncol), p=[1 - p_hole, p_hole])
        flat = rng.permutation(nrow * ncol)
        n_start, n_goal = rng.integers(1, 4), rng.integers(1, 3)
        for i in flat[:n_start]:
            cells[divmod(i, ncol)] = "S"
        for i in flat[n_start:n_start + n_goal]:
            cells[divmod(i, ncol)] = "G"
        desc = ["".join(row) for row in cells]
        starts = [(r, c) for r in range(nrow) for c in range(ncol) if desc[r][c] == "S"]
        if all(shortest_route_moves(desc, s) is not None for s in starts):
            return desc


# Gymnasium cannot parse one-column maps (np.asarray of 1-char strings is 1-D), so none here.
SHAPES = [(4, 4), (3, 7), (8, 5), (14, 14), (1, 6), (6, 2)]


@pytest.mark.parametrize("shape", SHAPES)
def test_deterministic_steps_match_gymnasium(shape):
    rng = np.random.default_rng(hash(shape) % 2**32)
    desc = random_map(rng, *shape)
    limit = 20
    ref = gym.make("FrozenLake-v1", desc=desc, is_slippery=False, max_episode_steps=limit)
    env = envs.make("FrozenLake", desc=desc, slippery=False, max_episode_steps=limit)
    step = jax.jit(env.step)
    key = jax.random.key(0)

    ref_obs, _ = ref.reset(seed=int(rng.integers(1 << 30)))
    state = FrozenLakeState(pos=jnp.int32(ref_obs), time=jnp.int32(0))
    episodes = 0
    for t in range(2000):
        action = int(rng.integers(4))
        r_obs, r_rew, r_term, r_trunc, _ = ref.step(action)
        obs, state, rew, term, trunc, _ = step(key, state, jnp.int32(action))
        assert (int(obs), float(rew), bool(term), bool(trunc)) == (r_obs, float(r_rew), r_term, r_trunc), t
        if r_term or r_trunc:
            episodes += 1
            ref_obs, _ = ref.reset()
            state = FrozenLakeState(pos=jnp.int32(ref_obs), time=jnp.int32(0))
    assert episodes > 20  # the sequence crossed many episode ends, truncations included


def test_reset_is_uniform_over_start_cells():
    desc = ["SFFS", "FHFF", "FFFS", "HFFG"]
    env = envs.make("FrozenLake", desc=desc)
    starts = jax.vmap(lambda k: env.reset(k)[0])(jax.random.split(jax.random.key(1), 30_000))
    counts = np.bincount(np.asarray(starts), minlength=16)
    ref = gym.make("FrozenLake-v1", desc=desc).unwrapped
    expected = ref.initial_state_distrib * 30_000
    assert set(np.flatnonzero(counts)) == set(np.flatnonzero(expected))
    chi2 = ((counts - expected)[expected > 0] ** 2 / expected[expected > 0]).sum()
    assert chi2 < 13.8  # chi-square, 2 degrees of freedom, p = 0.001


@pytest.mark.parametrize("success_rate", [1 / 3, 0.8])
@pytest.mark.parametrize("shape", [(4, 4), (5, 9)])
def test_slippery_transitions_match_gymnasium_table(shape, success_rate):
    """Every (cell, action): sampled outcome frequencies agree with Gymnasium's transition table P."""
    rng = np.random.default_rng(7)
    desc = random_map(rng, *shape)
    ref = gym.make("FrozenLake-v1", desc=desc, is_slippery=True, success_rate=success_rate).unwrapped
    env = envs.make("FrozenLake", desc=desc, slippery=True, success_rate=success_rate)
    n_cells, samples = shape[0] * shape[1], 4000

    def outcomes(key, pos, action):
        state = FrozenLakeState(pos=pos, time=jnp.int32(0))
        obs, _, rew, term, _, _ = env.step(key, state, action)
        return obs, rew, term

    keys = jax.random.split(jax.random.key(3), samples)
    sample = jax.jit(jax.vmap(jax.vmap(jax.vmap(outcomes, (0, None, None)), (None, None, 0)), (None, 0, None)))
    obs, rew, term = sample(keys, jnp.arange(n_cells), jnp.arange(4))  # [cell, action, sample]
    obs, rew, term = np.asarray(obs), np.asarray(rew), np.asarray(term)
    for s in range(n_cells):
        for a in range(4):
            expected: dict[int, float] = {}
            for p, s2, r, t in ref.P[s][a]:
                expected[s2] = expected.get(s2, 0.0) + p
                # the reward and termination of an outcome are functions of where it lands
                hits = obs[s, a] == s2
                assert np.all(rew[s, a][hits] == r) and np.all(term[s, a][hits] == t)
            freq = {int(k): v / samples for k, v in zip(*np.unique(obs[s, a], return_counts=True))}
            assert set(freq) == {k for k, p in expected.items() if p > 0}, (s, a)
            for k, p in expected.items():
                if p > 0:
                    sd = np.sqrt(p * (1 - p) / samples)
                    assert abs(freq[k] - p) < 5 * sd + 1e-9, (s, a, k, freq[k], p)


def test_observation_and_action_spaces_match_gymnasium():
    desc = ["SFFFF", "FFHFF", "FFFFG"]
    ref = gym.make("FrozenLake-v1", desc=desc)
    env = envs.make("FrozenLake", desc=desc)
    assert env.observation_space.n == ref.observation_space.n
    assert env.action_space.n == ref.action_space.n
    assert ref.spec.max_episode_steps == env.max_episode_steps == 100
