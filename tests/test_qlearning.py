"""Tabular Q-learning: convergence to Gymnasium's optimal values, shaping invariance, determinism."""

import functools

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import heurl.envs as envs
from heurl.algos.qlearning import QLearningConfig, train
from heurl.heuristics import HeuristicParams
from heurl.heuristics.path_potential import tabular_shaping

DESC = ["SFFF", "FHFH", "FFFG"]
GAMMA = 0.9


def optimal_q(desc, reward_of_transition, gamma=GAMMA, sweeps=500) -> np.ndarray:
    """Value iteration on Gymnasium's own transition table (deterministic mode)."""
    P = gym.make("FrozenLake-v1", desc=desc, is_slippery=False).unwrapped.P
    n = len(P)
    q = np.zeros((n, 4))
    for _ in range(sweeps):
        v = q.max(1)
        for s in range(n):
            for a in range(4):
                (_, s2, r, done), = P[s][a]
                q[s, a] = r + reward_of_transition(s, s2, done) + (0.0 if done else gamma * v[s2])
    return q


@functools.cache
def program(potential: tuple[float, ...], terminal_potential: str):
    """One compiled run per potential; the config's floats and the heuristic's parameters are its inputs."""
    env = envs.make("FrozenLake", desc=DESC)
    shaping = tabular_shaping(np.asarray(potential, np.float32), np.zeros(12, bool), terminal_potential)
    return jax.jit(lambda c, p, k: train(c, env, shaping, p, k))


def train_one(potential, terminal_potential, scale, episodes=3000, error_rate=0.0, seed=0, **hp):
    config = QLearningConfig(**{**dict(alpha=0.5, gamma=GAMMA, epsilon_start=1.0, epsilon_end=1.0,
                                       episodes=episodes, eval_every=episodes, eval_episodes=3), **hp})
    params = HeuristicParams(scale=scale, gamma_shape=GAMMA, error_rate=error_rate)
    return program(tuple(np.asarray(potential, float).tolist()), terminal_potential)(config, params,
                                                                                     jax.random.key(seed))


def non_terminal(desc):
    return np.array([ch in "SF" for ch in "".join(desc)])


def test_converges_to_gymnasium_optimal_values_without_heuristic():
    out = train_one(np.zeros(12), "keep", scale=0.0)
    expected = optimal_q(DESC, lambda s, s2, done: 0.0)
    mask = non_terminal(DESC)
    np.testing.assert_allclose(np.asarray(out["final/q_table"])[mask], expected[mask], atol=1e-4)


def test_pbrs_with_zero_terminal_potential_shifts_q_by_minus_phi():
    """Ng et al. (1999): Q_shaped(s, a) = Q*(s, a) - Phi(s) when Phi(terminal) = 0."""
    phi = np.random.default_rng(0).uniform(-3, 3, 12)
    out = train_one(phi, "zero", scale=1.0)
    expected = optimal_q(DESC, lambda s, s2, done: 0.0) - phi[:, None]
    mask = non_terminal(DESC)
    np.testing.assert_allclose(np.asarray(out["final/q_table"])[mask], expected[mask], atol=1e-3)


def test_kept_terminal_potential_matches_value_iteration_of_the_shaped_task():
    phi = np.random.default_rng(1).uniform(0, 5, 12)
    out = train_one(phi, "keep", scale=1.0)
    expected = optimal_q(DESC, lambda s, s2, done: GAMMA * phi[s2] - phi[s])
    mask = non_terminal(DESC)
    np.testing.assert_allclose(np.asarray(out["final/q_table"])[mask], expected[mask], atol=1e-3)


def test_agent_randomness_does_not_depend_on_the_error_rate():
    """With alpha = 0 nothing is learned, so trajectories must be identical at every error rate;
    the flips come from their own stream and are nested: e = 0.2 flips a superset of e = 0.1."""
    phi = np.arange(12, dtype=float)
    runs = {e: train_one(phi, "keep", scale=1.0, episodes=200, error_rate=e, alpha=0.0) for e in (0.0, 0.1, 0.2)}
    for name in ("train/length", "train/true_heuristic", "train/task_return", "train/visits"):
        np.testing.assert_array_equal(runs[0.0][name], runs[0.2][name])
    flips = {e: np.asarray(r["train/flip_rate"]) * np.asarray(r["train/length"]) for e, r in runs.items()}
    assert flips[0.0].sum() == 0 and np.all(flips[0.1] <= flips[0.2])
    steps = np.asarray(runs[0.1]["train/length"]).sum()
    assert abs(flips[0.1].sum() / steps - 0.1) < 5 * np.sqrt(0.09 / steps)


def test_runs_repeat_bit_for_bit_and_barely_depend_on_their_batch():
    """Repeating a program gives identical bits. Another batch size compiles another program whose
    float rounding may differ in the last bit (XLA vectorizes differently), which is why the study
    planner fixes every run's batch from the whole plan, resumed or not."""
    env = envs.make("FrozenLake", map="FL-A")
    from heurl.envs.frozen_lake_maps import FL_A
    from heurl.heuristics import path_shaping

    shaping = path_shaping(FL_A.heuristic_path, 14, 14)
    config = QLearningConfig(episodes=200, eval_every=100, eval_episodes=3)
    rates = [0.0, 0.3, 0.1]
    params = [HeuristicParams(scale=1.0, gamma_shape=0.99, error_rate=e) for e in rates]
    stacked_cfg = jax.tree.map(lambda *x: jnp.stack(x), *[config] * 3)
    stacked_params = jax.tree.map(lambda *x: jnp.stack(x), *params)
    keys = jax.vmap(jax.random.key)(jnp.arange(3))
    program = jax.jit(jax.vmap(lambda c, p, k: train(c, env, shaping, p, k)))
    batched = program(stacked_cfg, stacked_params, keys)
    for i in range(3):
        alone = jax.tree.map(lambda x: x[i:i + 1], (stacked_cfg, stacked_params, keys))
        one, again = program(*alone), program(*alone)
        for name in one:
            np.testing.assert_array_equal(one[name], again[name])
            np.testing.assert_allclose(one[name][0], batched[name][i], rtol=1e-4, atol=1e-5, err_msg=name)


def test_epsilon_decays_linearly_then_stays():
    from heurl.algos.qlearning import linear_epsilon

    config = QLearningConfig(epsilon_start=1.0, epsilon_end=0.05, exploration_fraction=0.5, episodes=1000)
    eps = [float(linear_epsilon(config, jnp.float32(e))) for e in (0, 250, 500, 900)]
    assert eps == pytest.approx([1.0, 0.525, 0.05, 0.05])


def test_greedy_action_breaks_ties_uniformly():
    from heurl.algos.discrete_episodes import greedy_action

    q = jnp.array([1.0, 3.0, 3.0, 0.0])
    picks = jax.vmap(lambda u: greedy_action(u, q))(jax.random.uniform(jax.random.key(0), (20_000,)))
    counts = np.bincount(np.asarray(picks), minlength=4)
    assert counts[0] == counts[3] == 0
    assert abs(counts[1] / 20_000 - 0.5) < 0.02
