"""HEPO and its baselines: the formulas on hand numbers, the config's checks, and short whole runs."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.special

import heurl.envs as envs
from heurl.algos import distributions, hepo, ppo
from heurl.algos.distributions import action_distribution
from heurl.algos.hepo import HEPOConfig
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams
from heurl.heuristics.registry import PathPotential, Region
from heurl.parsing import parse_dataclass

# --- formulas --------------------------------------------------------------------------------------------


def test_hurl_reward_and_discount_on_a_hand_made_transition():
    """r = 1, h(s') = 2, gamma = 0.9, lambda = 0.5: r + (1 - 0.5) 0.9 2 = 1.9; no h at termination."""
    assert float(hepo.hurl_reward(1.0, 2.0, 0.0, 0.9, 0.5)) == pytest.approx(1.9)
    assert float(hepo.hurl_reward(1.0, 2.0, 1.0, 0.9, 0.5)) == pytest.approx(1.0)
    assert float(hepo.hurl_reward(1.0, 2.0, 0.0, 0.9, 1.0)) == pytest.approx(1.0)  # lambda = 1: the original MDP


def test_hurl_lambda_schedules_run_from_lambda0_to_one():
    config = HEPOConfig(total_timesteps=100 * 64, num_envs=1, num_steps=64, num_minibatches=1, eval_every=64,
                        method="hurl", hurl_lambda=0.6, hurl_horizon=0.5)
    for schedule in ("linear", "tanh"):
        c = dataclasses.replace(config, hurl_schedule=schedule)
        values = np.array([float(hepo.hurl_lambda(c, i)) for i in (0, 25, 50, 99)])
        assert values[0] == pytest.approx(0.6) and values[2] == pytest.approx(1.0) and values[3] == pytest.approx(1.0)
        assert 0.6 < values[1] < 1.0
    assert float(hepo.hurl_lambda(dataclasses.replace(config, hurl_schedule="constant"), 99)) == pytest.approx(0.6)
    # linear: halfway to the horizon, halfway to 1
    assert float(hepo.hurl_lambda(dataclasses.replace(config, hurl_schedule="linear"), 25)) == pytest.approx(0.8)


def test_pbrs_term_telescopes_to_the_potential_difference_over_an_episode():
    """Phi(s_t) = h_{t-1}: the discounted sum of F over an episode that terminates is -Phi(s_0) = 0."""
    h = jnp.array([1.0, 3.0, -2.0, 5.0])
    previous = jnp.array([0.0, 1.0, 3.0, -2.0])
    terminated = jnp.array([0.0, 0.0, 0.0, 1.0])
    gamma = 0.9
    f = hepo.pbrs_term(h, previous, terminated, gamma)
    np.testing.assert_allclose(f, [0.9, 2.7 - 1.0, -1.8 - 3.0, 0.0 + 2.0], rtol=1e-6)
    assert float(jnp.sum(gamma ** jnp.arange(4) * f)) == pytest.approx(0.0, abs=1e-6)


# A two-step toy: S -> F -> G along a path of potentials 1, 2, 3; the second step enters the goal and
# terminates. gamma = 0.9, lambda = 0.5.
TOY_GAMMA, TOY_LAMBDA = 0.9, 0.5


@pytest.fixture(scope="module")
def toy():
    env = envs.make("FrozenLake", desc=["SFG"], max_episode_steps=10)
    heuristic = PathPotential(path=((0, 0), (0, 1), (0, 2))).build(env, {})
    _, s0 = env.reset(jax.random.key(0))
    _, s1, r0, t0, _, _ = env.step(jax.random.key(1), s0, 2)  # right
    _, s2, r1, t1, _, _ = env.step(jax.random.key(2), s1, 2)
    assert (float(r0), bool(t0), float(r1), bool(t1)) == (0.0, False, 1.0, True)
    return heuristic, [(s0, s1, t0), (s1, s2, t1)], jnp.array([r0, r1])


def test_pbrs_shapes_with_the_tasks_own_potential_on_a_two_step_toy(toy):
    """F_0 = 0.9 * 2 - 1 = 0.8; F_1 = 0.9 * Phi(goal) - 2 with Phi = 0 where the step terminated: -2.
    The discounted sum 0.8 - 0.9 * 2 = -1 = -Phi(s_0), whatever the route: the optimal policy stays."""
    heuristic, steps, r = toy
    f = jnp.array([hepo.potential_guidance("pbrs", heuristic.potential, s, s2, t, TOY_GAMMA) for s, s2, t in steps])
    np.testing.assert_allclose(f, [0.8, -2.0], rtol=1e-6)
    assert float(f[0] + TOY_GAMMA * f[1]) == pytest.approx(-1.0)
    # the learner's stream is r + F, not a difference of the heuristic's own potential difference
    streams = hepo.reward_streams("pbrs", r, jnp.zeros(2), jnp.zeros(2), jnp.array([0.0, 1.0]), TOY_GAMMA, 1.0, f)
    np.testing.assert_allclose(streams, [[0.8, 0.0], [-1.0, 0.0]], rtol=1e-6)
    streams = hepo.reward_streams("hepo_pbrs", r, jnp.zeros(2), jnp.zeros(2), jnp.array([0.0, 1.0]), TOY_GAMMA,
                                  1.0, f)
    np.testing.assert_allclose(streams, [[0.0, 0.8], [1.0, -1.0]], rtol=1e-6)


def test_hurl_uses_the_next_states_potential_as_a_value_like_heuristic_on_a_two_step_toy(toy):
    """h(s_1) = Phi(F) = 2, h(goal) = 0 at termination: r~_0 = 0 + 0.5 * 0.9 * 2 = 0.9, r~_1 = 1."""
    heuristic, steps, r = toy
    h = jnp.array([hepo.potential_guidance("hurl", heuristic.potential, s, s2, t, TOY_GAMMA) for s, s2, t in steps])
    np.testing.assert_allclose(h, [2.0, 0.0])
    streams = hepo.reward_streams("hurl", r, jnp.zeros(2), jnp.zeros(2), jnp.array([0.0, 1.0]), TOY_GAMMA,
                                  TOY_LAMBDA, h)
    np.testing.assert_allclose(streams[:, 0], [0.9, 1.0], rtol=1e-6)


def test_eipo_stage_objectives_on_a_two_step_toy():
    """Two steps, rewards (r_E, r_I) = (0, 1) then (1, -1); alpha = 0.5.

    pi's raw GAE advantages A_E = (0.2, 0.4), A_I = (-0.1, 0.3); pi_E's A_E = (1.0, -0.6).
    Max stage: U_max = r_E + r_I + alpha A_E^{pi_E} = (1 + 0.5, 0 - 0.3) = (1.5, -0.3).
    Min stage: U_min = 1.5 A_E^pi + A_I^pi - (r_E + r_I) = (0.3 - 0.1 - 1, 0.6 + 0.3 - 0) = (-0.8, 0.9)."""
    advantages = jnp.array([[[0.2, -0.1], [0.4, 0.3]], [[1.0, 0.0], [-0.6, 0.0]]])[:, :, None, :]
    rewards = jnp.array([[0.0, 1.0], [1.0, -1.0]])[:, None, :]
    alpha = jnp.float32(0.5)
    columns, objective = hepo.eipo_advantages(jnp.int32(hepo.MAX_STAGE), alpha, advantages, rewards, False)
    np.testing.assert_allclose(columns[:, 0], [[1.0, 1.5], [-0.6, -0.3]], rtol=1e-6)  # pi_E: A_E; pi: U_max
    assert float(objective) == pytest.approx(0.6)
    columns, objective = hepo.eipo_advantages(jnp.int32(hepo.MIN_STAGE), alpha, advantages, rewards, False)
    np.testing.assert_allclose(columns[:, 0, 0], [-0.8, 0.9], rtol=1e-5)  # pi_E: U_min from pi's critics
    np.testing.assert_allclose(columns[:, 0, 1], [(1.5 * 0.2 - 0.1) / 2.5, (1.5 * 0.4 + 0.3) / 2.5], rtol=1e-5)
    assert float(objective) == pytest.approx(0.05)
    normalized, _ = hepo.eipo_advantages(jnp.int32(hepo.MAX_STAGE), alpha, advantages, rewards, True)
    np.testing.assert_allclose(normalized[:, 0, 1], [2 ** -0.5, -(2 ** -0.5)], rtol=1e-5)  # U_max, batch-normalized


def test_eipo_switches_when_its_stage_stops_improving_and_says_when_a_max_stage_ends():
    def after(stage, score, objective):
        stage, score, ended = hepo.eipo_switch(jnp.int32(stage), jnp.float32(score), jnp.float32(objective))
        return int(stage), float(score), bool(ended)

    assert after(hepo.MAX_STAGE, -np.inf, 0.3) == (hepo.MAX_STAGE, pytest.approx(0.3), False)  # a stage opens
    assert after(hepo.MAX_STAGE, 0.3, 0.5) == (hepo.MAX_STAGE, pytest.approx(0.5), False)  # still improving
    assert after(hepo.MAX_STAGE, 0.5, 0.2) == (hepo.MIN_STAGE, -np.inf, True)  # U_max fell: to the min stage
    assert after(hepo.MIN_STAGE, 0.5, 0.2) == (hepo.MAX_STAGE, -np.inf, False)


def test_eipos_alpha_step_on_a_hand_computed_batch():
    """rlpyt's step on three samples of pi_E: ratios pi / pi_E = (1, 1.5, 0.5), raw A_E = (0.2, 0.4, -0.3),
    PPO clip 0.1. The clipped surrogate min(rho A, clip(rho, 0.9, 1.1) A) = (0.2, min(0.6, 0.44),
    min(-0.15, -0.27)) = (0.2, 0.44, -0.27), mean 0.37 / 3; alpha_loss = -0.37 / 3, clipped to -0.05, so
    alpha = 0.5 - 0.005 * (-0.05) = 0.50025: up while pi leads. Descent goes the other way, 0.49975."""
    ratio, advantage = jnp.array([1.0, 1.5, 0.5]), jnp.array([0.2, 0.4, -0.3])
    estimate = hepo.eipo_alpha_estimate(ratio, advantage, 0.1)
    assert float(estimate) == pytest.approx(0.37 / 3, rel=1e-6)
    step = lambda estimate, sign="rlpyt", floor=None, alpha=0.5: float(hepo.eipo_alpha_step(  # noqa: E731
        jnp.float32(alpha), jnp.float32(estimate), 0.005, 0.05, sign, floor))
    assert step(estimate) == pytest.approx(0.50025, abs=1e-7)
    assert step(estimate, "descent") == pytest.approx(0.49975, abs=1e-7)
    assert step(0.01) == pytest.approx(0.5 + 0.005 * 0.01, abs=1e-7)  # inside the clip: the estimate itself
    # rlpyt's alpha has no bounds; a floor keeps it
    assert step(-1.0, alpha=0.0) == pytest.approx(-0.00025, abs=1e-8)
    assert step(-1.0, floor=0.0, alpha=0.0) == 0.0


def test_eipos_alpha_steps_at_every_minibatch_of_its_max_stages(lake):
    """Default (rlpyt's) rule in a whole run: alpha moves from 0.5, by at most lr * clip per minibatch of
    the last epoch of each max-stage iteration, and only after iterations in which pi_E collected."""
    env, heuristic = lake
    config = dataclasses.replace(TINY, method="eipo", total_timesteps=8 * 4 * 64, eval_every=64)
    out = jax.jit(lambda c, p, k: hepo.train(c, env, heuristic, p, k))(config, PARAMS, jax.random.key(5))
    alpha, share = np.asarray(out["train/alpha"]), np.asarray(out["train/ref_share"])
    assert share[0] == 1.0 and set(np.unique(share)) <= {0.0, 1.0}  # the max stage first; one collector each
    moves = np.abs(np.diff(np.concatenate([[0.5], alpha])))
    bound = config.num_minibatches * config.eipo_alpha_lr * config.eipo_alpha_clip
    assert np.all(moves <= bound * (1 + 1e-5))
    assert np.all(moves[share == 0.0] == 0.0)  # min stages leave alpha alone
    assert np.all(moves[share == 1.0] > 0.0)  # each max-stage iteration moves it
    # the constraint's share is measured in max stages only
    active = np.asarray(out["train/constraint_active"])
    assert np.all(np.isnan(active[share == 0.0])) and np.all(np.isin(active[share == 1.0], [0.0, 1.0]))


def test_stream_weights_of_each_method():
    base = HEPOConfig(heuristic_weight=0.5)
    weights = lambda method, alpha=0.3, **kw: np.asarray(  # noqa: E731
        hepo.stream_weights(dataclasses.replace(base, method=method, **kw), jnp.float32(alpha)))
    np.testing.assert_allclose(weights("j_only"), [[1, 0]])
    np.testing.assert_allclose(weights("h_only"), [[0, 1]])
    np.testing.assert_allclose(weights("j_plus_h"), [[1, 0.5]])
    np.testing.assert_allclose(weights("hepo"), [[1.3, 1], [0, 1]], rtol=1e-6)  # pi_H learns from H only
    np.testing.assert_allclose(weights("hepo", alpha_form="official_v2"), [[0.3, 1], [0, 1]], rtol=1e-6)
    # EIPO: pi learns from its stage advantage (column 1), pi_E from its own (column 0): eipo_advantages
    np.testing.assert_allclose(weights("eipo"), [[0, 1], [1, 0]])


def test_mixed_advantages_are_convex_combinations():
    advantages = jnp.array([[2.0, -1.0], [0.0, 4.0]])
    np.testing.assert_allclose(hepo.mixed_advantages(jnp.array([3.0, 1.0]), advantages), [1.25, 1.0])


def test_eipos_descent_moves_alpha_against_the_sign_of_the_gap_and_a_floor_keeps_it():
    def step(alpha, gap):
        return float(hepo.eipo_alpha_step(jnp.float32(alpha), jnp.float32(gap), 0.1, 1.0, "descent", 0.0))

    # pi behind its reference (gap J(pi) - J(pi_E) < 0): alpha rises, by at most lr * clip
    assert step(0.2, -5.0) == pytest.approx(0.3)
    # pi ahead: alpha falls, but never below the floor
    assert step(0.2, 0.5) == pytest.approx(0.15)
    assert step(0.02, 0.5) == 0.0


def test_hepos_adam_step_moves_alpha_by_its_learning_rate_whatever_the_gaps_scale():
    import optax

    alpha, state = jnp.float32(0.0), optax.adam(0.01).init(jnp.float32(0.0))
    for _ in range(3):  # a small, steady gap in pi_H's favour
        alpha, state = hepo.adam_alpha_step(alpha, state, jnp.float32(-0.004), 0.01, 1.0)
    assert float(alpha) == pytest.approx(0.03, rel=1e-3)
    alpha, state = hepo.adam_alpha_step(alpha, state, jnp.float32(50.0), 0.01, 1.0)  # clipped, and pi ahead
    assert 0.0 <= float(alpha) < 0.03


def test_half_gap_is_positive_when_pis_environments_carry_more_task_advantage():
    behaviour = jnp.array([0, 0, 1, 1])
    advantages = jnp.broadcast_to(jnp.array([1.0, 1.0, -1.0, -1.0]), (2, 3, 4))  # [policies, steps, envs]
    assert float(hepo.half_gap(advantages, behaviour)) == pytest.approx(2.0)
    assert float(hepo.half_gap(-advantages, behaviour)) == pytest.approx(-2.0)


def test_each_sample_takes_its_behaviour_policys_entries():
    x = jnp.stack([jnp.zeros((2, 3, 2)), jnp.ones((2, 3, 2))])  # policy 0's entries are 0, policy 1's are 1
    picked = hepo.behaviours_part(x, jnp.array([0, 1, 1]))
    assert picked.shape == (2, 3, 2)
    np.testing.assert_array_equal(picked[:, :, 0], [[0, 1, 1], [0, 1, 1]])


def test_categorical_log_prob_and_entropy_match_a_direct_computation():
    logits = jnp.array([[0.5, -1.0, 2.0, 0.0], [3.0, 3.0, -2.0, 1.0]])
    action = jnp.array([2, 3])
    p = scipy.special.softmax(np.asarray(logits, float), axis=-1)
    np.testing.assert_allclose(distributions.categorical_log_prob(logits, action), np.log(p[[0, 1], [2, 3]]), rtol=1e-5)
    np.testing.assert_allclose(distributions.categorical_entropy(logits), -(p * np.log(p)).sum(-1), rtol=1e-5)


def test_the_action_distribution_follows_the_action_space():
    discrete = action_distribution(envs.Discrete(4))
    assert discrete.discrete and discrete.num_outputs == 4
    draws = jax.vmap(lambda k: discrete.sample(k, jnp.log(jnp.array([0.1, 0.0, 0.6, 0.3]) + 1e-12), None))(
        jax.random.split(jax.random.key(0), 4000))
    np.testing.assert_allclose(np.bincount(np.asarray(draws), minlength=4) / 4000, [0.1, 0.0, 0.6, 0.3], atol=0.03)
    assert int(discrete.mode(jnp.array([0.1, 2.0, -1.0]), None)) == 1
    box = action_distribution(envs.Box(-1.0, 1.0, (2,)))
    assert not box.discrete and box.num_outputs == 2
    np.testing.assert_array_equal(box.executed(jnp.array([3.0, -0.5])), [1.0, -0.5])


# --- configs ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("data, field", [({"method": "hepoo"}, "method"), ({"heuristic_weight": -1.0}, "heuristic_weight"),
                                         ({"alpha_lr": -0.1}, "alpha_lr"), ({"hurl_lambda": 1.5}, "hurl_lambda")])
def test_bad_hyperparameters_name_their_field(data, field):
    with pytest.raises(ConfigError) as error:
        parse_dataclass(HEPOConfig, data, "hyperparameters")
    assert error.value.field == f"hyperparameters.{field}"


def test_hepo_needs_an_even_number_of_environments():
    with pytest.raises(ConfigError) as error:
        HEPOConfig(num_envs=3, num_steps=64, num_minibatches=3, total_timesteps=10_000, eval_every=192).check()
    assert error.value.field == "num_envs"


# --- whole runs on Frozen Lake ----------------------------------------------------------------------------

TINY = HEPOConfig(total_timesteps=4 * 4 * 64, num_envs=4, num_steps=64, num_minibatches=4, update_epochs=2,
                  eval_every=256, eval_episodes=2, test_episodes=2, alpha_lr=0.05)
PARAMS = HeuristicParams(scale=1.0, gamma_shape=0.99)


@pytest.fixture(scope="module")
def lake():
    env = envs.make("FrozenLake", map="FL-A", max_episode_steps=100)
    return env, PathPotential().build(env, {"map": "FL-A"})


@pytest.fixture(scope="module")
def hepo_run(lake):
    env, heuristic = lake
    return jax.jit(lambda c, p, k: hepo.train(c, env, heuristic, p, k))


def test_hepo_is_deterministic_and_records_alpha(hepo_run):
    a, b = hepo_run(TINY, PARAMS, jax.random.key(1)), hepo_run(TINY, PARAMS, jax.random.key(1))
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert a["train/alpha"].shape == a["eval/x"].shape == (4,)
    assert np.all(np.asarray(a["train/alpha"]) >= 0)
    np.testing.assert_array_equal(a["train/ref_share"], 0.5)  # pi_H always drives half the environments
    # one estimate of J(pi) - J(pi_H) per update, one update per checkpoint here: the share is 0 or 1
    assert np.all(np.isin(np.asarray(a["train/constraint_active"]), [0.0, 1.0]))
    c = hepo_run(TINY, PARAMS, jax.random.key(2))
    assert not np.array_equal(a["losses/value_loss"], c["losses/value_loss"])


def test_without_learning_only_the_other_policys_samples_have_ratios_off_one(hepo_run, h_only_run):
    """A learning rate of 0 keeps both policies at their rollout parameters: a one-policy method's
    (h_only's) ratios are all 1, while HEPO's pi sees pi_H's samples, whose ratio pi / pi_H is not."""
    frozen = dataclasses.replace(TINY, learning_rate=0.0)
    both = hepo_run(frozen, PARAMS, jax.random.key(3))
    assert np.all(np.asarray(both["losses/approx_kl"]) > 1e-6)
    alone = h_only_run(dataclasses.replace(frozen, method="h_only"), jax.random.key(3), 1.0, 0.0)
    np.testing.assert_array_equal(alone["losses/approx_kl"], 0.0)
    np.testing.assert_array_equal(alone["losses/clipfrac"], 0.0)
    assert np.all(np.isnan(np.asarray(alone["train/alpha"])))
    assert np.all(np.isnan(np.asarray(alone["train/constraint_active"])))  # no constraint, no share


class ScaledReward:
    """Frozen Lake with its task reward replaced by a * r + b."""

    def __init__(self, env, a, b):
        self.env, self.a, self.b = env, a, b

    def __getattr__(self, name):
        return getattr(self.env, name)

    def step(self, key, state, action):
        obs, state, reward, terminated, truncated, info = self.env.step(key, state, action)
        return obs, state, self.a * reward + self.b, terminated, truncated, info


@pytest.fixture(scope="module")
def h_only_run(lake):
    """h_only's program, on Frozen Lake with its task reward replaced by a * r + b (a and b traced, so that
    one program trains every reward; 1 r + 0 is r to the bit)."""
    env, heuristic = lake
    return jax.jit(lambda c, k, a, b: hepo.train(c, ScaledReward(env, a, b), heuristic, PARAMS, k))


def test_h_only_never_sees_the_task_reward(h_only_run):
    """Changing the task reward changes nothing pi does: the heuristic the evaluations collect is equal."""
    config = dataclasses.replace(TINY, method="h_only")
    runs = [h_only_run(config, jax.random.key(4), a, b) for a, b in ((1.0, 0.0), (5.0, -0.3))]
    np.testing.assert_allclose(runs[0]["eval/shaped_return"] - runs[0]["eval/task_return"],
                               runs[1]["eval/shaped_return"] - runs[1]["eval/task_return"], rtol=1e-5)
    np.testing.assert_array_equal(runs[0]["eval/length"], runs[1]["eval/length"])
    np.testing.assert_array_equal(runs[0]["losses/policy_loss"], runs[1]["losses/policy_loss"])


def test_hepo_records_pis_training_path_on_point_maze():
    """Like PPO, HEPO keeps environment 0's latest training positions at every checkpoint (pi drives it):
    each inside an open cell of the maze, and the buffer moves on between checkpoints."""
    env = envs.make("PointMaze", map="PM-A", max_episode_steps=40)
    heuristic = Region().build(env, {"map": "PM-A"})
    out = jax.jit(lambda c, p, k: hepo.train(c, env, heuristic, p, k))(TINY, PARAMS, jax.random.key(6))
    path = np.asarray(out["train/path"], np.float32)
    assert path.shape == (4, 40, 2)  # checkpoints, max_episode_steps, xy
    rows, cols = np.moveaxis(np.asarray(env.cell_of(jnp.asarray(path))), -1, 0)
    maze = np.asarray(env.maze_map, dtype=object)
    assert np.all(maze[rows, cols] != 1), "every position lies in an open cell"
    assert not np.array_equal(path[0], path[1])


def test_ppo_learns_with_a_categorical_policy_on_frozen_lake(lake):
    env, heuristic = lake
    config = ppo.PPOConfig(total_timesteps=1024, num_envs=4, num_steps=64, num_minibatches=4, update_epochs=2,
                           eval_every=256, eval_episodes=2, test_episodes=2)
    out = jax.jit(lambda c, p, k: ppo.train(c, env, heuristic, p, k))(config, PARAMS, jax.random.key(6))
    assert out["eval/success_rate"].shape == (4,)
    assert np.all(np.isfinite(np.asarray(out["losses/entropy"])))
    # four actions, nearly uniform at the start: the entropy is close to log 4 and falls as it learns
    assert 1.2 < float(out["losses/entropy"][0]) <= np.log(4) + 1e-6


@pytest.mark.slow
def test_hepo_reaches_h_onlys_task_return_on_frozen_lake(lake):
    """Over 4 seeds, HEPO's mean final evaluation success on FL-A is at least H-only's (minus one seed's share)."""
    env, heuristic = lake
    config = HEPOConfig(total_timesteps=65_536, num_envs=8, num_steps=128, num_minibatches=4, update_epochs=4,
                        eval_every=8192, eval_episodes=4, test_episodes=2)
    keys = jax.vmap(jax.random.key)(jnp.arange(4))
    success = {}
    for method in ("h_only", "hepo"):
        run = jax.jit(jax.vmap(lambda k, c=dataclasses.replace(config, method=method): hepo.train(
            c, env, heuristic, PARAMS, k)))
        success[method] = float(np.mean(np.asarray(run(keys)["eval/success_rate"])[:, -2:]))
    assert success["h_only"] > 0.0  # the heuristic alone must lead to the goal, or the comparison says nothing
    assert success["hepo"] >= success["h_only"] - 0.25
