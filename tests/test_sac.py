"""SAC: the pieces of CleanRL's update checked by hand, the replay-time heuristic, determinism, vmap."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import heurl.envs as envs
from heurl.algos import sac
from heurl.algos import replay_buffer as replay
from heurl.envs.core import AutoResetStep, step_autoreset
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams
from heurl.heuristics.registry import Region

TINY = sac.SACConfig(total_timesteps=300, learning_starts=100, eval_every=150, buffer_size=300, batch_size=32,
                     eval_episodes=3, test_episodes=2)


def point_maze(**options):
    env = envs.make("PointMaze", map="PM-A", **options)
    return env, Region().build(env, {"map": "PM-A"})


def test_soft_q_target_by_hand():
    reward = jnp.array([1.0, 0.5, -1.0])
    terminated = jnp.array([False, True, False])
    next_q = jnp.array([[2.0, 3.0, 1.0], [1.5, 0.5, 4.0]])  # [twin, batch]
    next_log_prob = jnp.array([-1.0, 0.2, 0.3])
    target = sac.soft_q_target(reward, terminated, next_q, next_log_prob, alpha=0.5, gamma=0.9)
    # min(2, 1.5) + 0.5 = 2 -> 1 + 0.9 * 2; terminated -> r alone; min(1, 4) - 0.15 = 0.85 -> -1 + 0.9 * 0.85
    np.testing.assert_allclose(target, [2.8, 0.5, -0.235], rtol=1e-6)


def test_buffer_keeps_truncation_as_bootstrapping_and_the_reached_observation():
    env, _ = point_maze(max_episode_steps=1)
    obs, state = env.reset(jax.random.key(0))
    action = jnp.array([1.0, 0.0])
    out = jax.jit(lambda state: step_autoreset(env, jax.random.key(1), state, action))(state)
    assert bool(out.truncated) and not bool(out.terminated)
    item = sac.transition(TINY, sac.networks_for(env), state, obs, action, out, jnp.float32(0.0))
    assert not bool(item.terminated)  # so the critic target bootstraps from it
    np.testing.assert_array_equal(item.next_obs, out.next_obs)  # the state reached, not the reset
    assert not np.allclose(item.next_obs, out.obs)


def test_squashed_gaussian_density_is_the_change_of_variables():
    rng = np.random.default_rng(0)
    mean, log_std = rng.normal(size=3), rng.uniform(-1.0, 0.5, 3)
    scale, bias = np.array([2.0, 0.5, 1.0]), np.array([0.5, 0.0, -1.0])
    noise = rng.normal(size=(1000, 3))
    action, log_prob = sac.squashed_gaussian(jnp.asarray(mean), jnp.asarray(log_std), jnp.asarray(noise),
                                             jnp.asarray(scale), jnp.asarray(bias))
    action, log_prob = np.asarray(action, np.float64), np.asarray(log_prob, np.float64)
    # inverse map: u = atanh((a - bias) / scale), log p(a) = log N(u) - log |da/du|
    y = (action - bias) / scale
    u = np.arctanh(np.clip(y, -1 + 1e-7, 1 - 1e-7))
    std = np.exp(log_std)
    expected = (-0.5 * ((u - mean) / std) ** 2 - np.log(std * np.sqrt(2 * np.pi))
                - np.log(scale * (1 - y**2))).sum(-1)
    unsaturated = (np.abs(y) < 0.999).all(-1)
    np.testing.assert_allclose(log_prob[unsaturated], expected[unsaturated], atol=2e-3)
    assert np.all(np.abs(action - bias) <= scale)


def test_squashed_gaussian_density_integrates_to_one_over_the_bounds():
    scale, bias, mean, log_std = 2.0, 0.5, 0.7, -0.3
    y = np.linspace(-1 + 1e-6, 1 - 1e-6, 200_001)
    noise = jnp.asarray((np.arctanh(y) - mean) / np.exp(log_std))[:, None]
    action, log_prob = sac.squashed_gaussian(*map(jnp.float32, (mean, log_std)), noise,
                                             *map(jnp.float32, (scale, bias)))
    mass = np.trapezoid(np.exp(np.asarray(log_prob, np.float64)), np.asarray(action[:, 0], np.float64))
    assert mass == pytest.approx(1.0, abs=2e-3)


def test_polyak_moves_targets_a_tau_fraction():
    online, target = {"w": jnp.array([1.0, 2.0])}, {"w": jnp.array([3.0, -2.0])}
    np.testing.assert_allclose(sac.polyak(online, target, 0.25)["w"], [2.5, -1.0])


@pytest.fixture(scope="module")
def pendulum_update():
    env = envs.make("Gymnax", id="Pendulum-v1")
    nets = sac.networks_for(env)
    obs, _ = env.reset(jax.random.key(0))
    agent = jax.jit(lambda key: sac.initial_agent(TINY, nets, obs, key))(jax.random.key(0))
    keys = jax.random.split(jax.random.key(1), 3)
    batch = sac.Batch(obs=jax.random.normal(keys[0], (32, 3)),
                      action=jax.random.uniform(keys[1], (32, 1), minval=-2, maxval=2),
                      reward=jax.random.normal(keys[2], (32,)), terminated=jnp.arange(32) % 5 == 0,
                      next_obs=jax.random.normal(keys[0], (32, 3)))
    step = jax.jit(lambda agent, t: sac.update(TINY, nets, agent, batch, jax.random.fold_in(keys[2], t), t))
    return agent, step


def changed(a, b) -> bool:
    return any(bool(jnp.any(x != y)) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))


def adam_count(opt_state) -> int:
    return int(opt_state[0].count)


def test_actor_and_temperature_update_twice_every_policy_frequency_steps(pendulum_update):
    agent, step = pendulum_update
    assert TINY.policy_frequency == 2
    for t in range(5):
        new = step(agent, jnp.int32(t))
        due = t % TINY.policy_frequency == 0
        assert changed(agent.critic, new.critic)
        assert changed(agent.actor, new.actor) == due
        assert bool(new.log_alpha != agent.log_alpha) == due
        assert adam_count(new.actor_opt) - adam_count(agent.actor_opt) == (2 if due else 0)
        assert adam_count(new.critic_opt) - adam_count(agent.critic_opt) == 1
        agent = new


def test_targets_follow_the_updated_critics_by_tau(pendulum_update):
    agent, step = pendulum_update
    new = step(agent, jnp.int32(1))
    expected = sac.polyak(new.critic["q"], agent.target_q, TINY.tau)
    for got, want in zip(jax.tree.leaves(new.target_q), jax.tree.leaves(expected), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)
    assert changed(agent.target_q, new.target_q)


def one_transition_buffer(heuristic_at: str, error_rate: float):
    """A buffer holding one real Point Maze step whose heuristic term is not zero."""
    env, heuristic = point_maze()
    config = dataclasses.replace(TINY, heuristic_at=heuristic_at, batch_size=512)
    params = HeuristicParams(scale=2.0, error_rate=error_rate)
    obs, state = env.reset(jax.random.key(3))
    action = jnp.array([0.0, -1.0])  # down the left edge: inside the region, towards the goal's row
    out = jax.jit(lambda state: step_autoreset(env, jax.random.key(4), state, action))(state)
    term = heuristic.term(params, state, out.next_state, out.terminated)
    received, _ = sac.corrupt(jax.random.uniform(jax.random.key(5), (2,)), term, params)
    item = sac.transition(config, sac.networks_for(env), state, obs, action, out, received)
    buffer = replay.insert(replay.empty_buffer(item, 1), item, True)
    sample = jax.jit(lambda key: sac.learner_batch(config, env, heuristic, params, sac.networks_for(env),
                                                   buffer, key).reward)
    return float(out.reward), float(term), float(received), sample


def test_replay_redraws_the_corruption_each_time_a_transition_is_sampled():
    reward, term, _, sample = one_transition_buffer("replay", error_rate=0.3)
    assert abs(term) > 1e-3
    rewards = np.concatenate([np.asarray(sample(jax.random.key(k))) for k in range(4)])
    np.testing.assert_allclose(np.abs(rewards - reward), 2.0 * abs(term), rtol=1e-5)
    flipped = np.mean(np.sign(rewards - reward) != np.sign(term))
    assert 0.24 < flipped < 0.36  # 2048 draws at e = 0.3: five standard errors either side


def test_collect_replays_the_term_drawn_at_collection():
    reward, _, received, sample = one_transition_buffer("collect", error_rate=0.3)
    rewards = np.concatenate([np.asarray(sample(jax.random.key(k))) for k in range(4)])
    np.testing.assert_allclose(rewards, reward + 2.0 * received, rtol=1e-6)


def test_map_images_are_redrawn_as_the_agent_saw_them():
    env, heuristic = point_maze(map_observation=True)
    config = dataclasses.replace(TINY, batch_size=4)
    obs, state = env.reset(jax.random.key(0))
    action = jnp.array([0.5, -0.5])
    next_obs, next_state, reward, terminated, truncated, _ = env.step(jax.random.key(1), state, action)
    out = AutoResetStep(next_obs, next_state, next_obs, next_state, reward, terminated, truncated)
    nets = sac.networks_for(env)
    item = sac.transition(config, nets, state, obs, action, out, jnp.float32(0.0))
    buffer = replay.insert(replay.empty_buffer(item, 1), item, True)
    batch = jax.jit(lambda key: sac.learner_batch(config, env, heuristic, HeuristicParams(), nets, buffer,
                                                  key))(jax.random.key(2))
    np.testing.assert_array_equal(batch.obs.image[0], obs.image)
    np.testing.assert_array_equal(batch.next_obs.image[0], out.next_obs.image)
    np.testing.assert_array_equal(batch.obs.vector[0], obs.vector)


def test_eval_every_must_divide_the_budget():
    with pytest.raises(ConfigError, match="eval_every"):
        dataclasses.replace(TINY, eval_every=70).check()


@pytest.fixture(scope="module")
def maze_runs():
    env, heuristic = point_maze(max_episode_steps=50)
    params = HeuristicParams(scale=1.0, error_rate=0.2)
    single = jax.jit(lambda key: sac.train(TINY, env, heuristic, params, key))
    batched = jax.jit(jax.vmap(lambda key: sac.train(TINY, env, heuristic, params, key)))
    return single, batched


def test_training_is_deterministic_and_returns_the_records_the_report_reads(maze_runs):
    single, _ = maze_runs
    first, again = single(jax.random.key(7)), single(jax.random.key(7))
    for name in first:
        np.testing.assert_array_equal(first[name], again[name], err_msg=name)
    checkpoints = TINY.total_timesteps // TINY.eval_every
    assert first["eval/x"].tolist() == [150, 300]
    assert first["eval/path"].shape == (checkpoints, 3, 51, 2)
    assert first["train/path"].shape == (checkpoints, 50, 2)
    assert first["test_mean/path"].shape == first["test_stochastic/path"].shape == (2, 51, 2)
    assert int(first["best/x"]) in (150, 300)
    assert 0.05 < float(first["train/flip_rate"].mean()) < 0.35
    assert np.all(first["train/episodes"] >= 3)  # 150 steps of at most 50-step episodes


def test_vmapped_runs_match_separate_runs(maze_runs):
    """Up to float rounding, which differs between batched and single matrix products and grows
    through the maze's walls: about 1 cm of path and 0.02 of return by the end of this run, where
    runs that mixed their data or keys would differ by metres."""
    single, batched = maze_runs
    keys = jax.random.split(jax.random.key(11), 2)
    together = batched(keys)
    for i in range(2):
        alone = single(keys[i])
        for name, atol in (("eval/task_return", 1e-6), ("eval/shaped_return", 0.05),
                           ("train/task_return", 1e-6), ("train/received_heuristic", 1e-3),
                           ("train/flip_rate", 1e-6), ("train/alpha", 1e-4), ("train/path", 0.1),
                           ("eval/path", 0.1)):
            np.testing.assert_allclose(together[name][i], alone[name], rtol=0, atol=atol, err_msg=name)
    assert not np.allclose(together["train/path"][0], together["train/path"][1], atol=0.1)
