"""Potential-based shaping and the corruption models."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from heurl.envs.frozen_lake import FrozenLakeState
from heurl.envs.frozen_lake_maps import FL_A
from heurl.heuristics import HeuristicParams, corrupt, path_shaping
from heurl.heuristics.corruption import corruption_draws


def cell(r, c):
    return FrozenLakeState(pos=jnp.int32(r * 14 + c), time=jnp.int32(0))


SHAPING = path_shaping(FL_A.heuristic_path, 14, 14)
EXACT = HeuristicParams(gamma_shape=0.99)


@pytest.mark.parametrize("k", [1, 5, 14, 27])
def test_shaping_values_match_the_errors_md_table(k):
    """errors.md §5.3: advance k->k+1 gives 0.99 - 0.01k, retreat -1 - 0.01k, bump -0.01k."""
    path = FL_A.heuristic_path
    here, ahead = cell(*path[k - 1]), cell(*path[k])
    term = lambda s, s2, done=False: float(SHAPING.term(EXACT, s, s2, jnp.bool_(done)))  # noqa: E731
    assert term(here, ahead, k == 27) == pytest.approx(0.99 - 0.01 * k, abs=1e-5)
    assert term(ahead, here) == pytest.approx(-1 - 0.01 * k, abs=1e-5)
    assert term(here, here) == pytest.approx(-0.01 * k, abs=1e-5)


def test_leaving_and_entering_the_path_and_off_path_moves():
    term = lambda s, s2: float(SHAPING.term(EXACT, s, s2, jnp.bool_(False)))  # noqa: E731
    k = 3  # path cell 3 is (1, 0); (1, 1) is off the path
    assert term(cell(1, 0), cell(1, 1)) == pytest.approx(0.198 - k, abs=1e-5)
    assert term(cell(1, 1), cell(1, 0)) == pytest.approx(0.99 * k - 0.2, abs=1e-5)
    assert term(cell(5, 5), cell(5, 6)) == pytest.approx(-0.002, abs=1e-6)
    # off the path straight into the goal: 0.99 * 28 - 0.2 = 27.52
    assert term(cell(12, 13), cell(13, 13)) == pytest.approx(27.52, abs=1e-4)


def test_gamma_shape_one_and_zero_terminal_potential():
    undiscounted = HeuristicParams(gamma_shape=1.0)
    here, goal = cell(13, 12), cell(13, 13)
    assert float(SHAPING.term(undiscounted, here, goal, jnp.bool_(True))) == pytest.approx(1.0)
    zero = path_shaping(FL_A.heuristic_path, 14, 14, terminal_potential="zero")
    assert float(zero.term(EXACT, here, goal, jnp.bool_(True))) == pytest.approx(-27.0)
    # truncation is not termination: the potential of s' stays
    assert float(zero.term(EXACT, here, goal, jnp.bool_(False))) == pytest.approx(0.99 * 28 - 27, abs=1e-5)


def sample_corruption(params: HeuristicParams, n: int = 200_000, term: float = 1.0):
    draws = corruption_draws(jax.random.key(0), (n,))
    out, flipped = jax.vmap(lambda d: corrupt(d, jnp.float32(term), params))(draws)
    return np.asarray(out), np.asarray(flipped)


@pytest.mark.parametrize("e", [0.0, 0.1, 0.35, 0.5, 1.0])
def test_sign_flip_happens_with_probability_e(e):
    out, flipped = sample_corruption(HeuristicParams(error_rate=e))
    assert set(np.unique(out)) <= {-1.0, 1.0}
    assert np.array_equal(out == -1.0, flipped)
    se = np.sqrt(e * (1 - e) / len(out))
    assert abs(flipped.mean() - e) <= 5 * se + 1e-12


def test_noise_is_uniform_on_minus_n_to_n_with_probability_rho():
    rho, n = 0.3, 2.0
    out, flipped = sample_corruption(HeuristicParams(noise_rate=rho, noise_scale=n), term=0.5)
    noise = out - 0.5
    noisy = noise != 0
    assert not flipped.any()
    assert abs(noisy.mean() - rho) < 5 * np.sqrt(rho * (1 - rho) / len(out))
    assert noise.min() >= -n and noise.max() <= n
    values = noise[noisy]
    assert abs(values.mean()) < 0.02 and values.var() == pytest.approx(n**2 / 3, rel=0.02)
    # the noise value is independent of whether noise was drawn: both halves of [-n, n] equally likely
    assert abs((values > 0).mean() - 0.5) < 0.01


def test_flips_are_coupled_across_error_rates():
    """The same draws flip a superset of transitions at a higher rate (one stream for all e)."""
    draws = corruption_draws(jax.random.key(5), (10_000,))
    flips = [np.asarray(jax.vmap(lambda d: corrupt(d, jnp.float32(1.0), HeuristicParams(error_rate=e))[1])(draws))
             for e in (0.1, 0.2, 0.4)]
    assert np.all(flips[0] <= flips[1]) and np.all(flips[1] <= flips[2])
