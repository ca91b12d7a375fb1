"""PPO's pieces against hand numbers and Gymnasium's wrappers; whole runs for determinism and vmapping."""

import dataclasses

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats
from gymnasium.wrappers.utils import RunningMeanStd as GymRunningMeanStd

import heurl.envs as envs
from heurl.algos import distributions, normalization, ppo
from heurl.algos.networks import Agent
from heurl.algos.skeleton import Schedule
from heurl.algos.ppo import PPOConfig
from heurl.envs.point_maze import MapObservation
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams
from heurl.heuristics.registry import Region

# --- advantages and losses ------------------------------------------------------------------------------


def numpy_gae(rewards, values, next_values, terminated, truncated, gamma, lam):
    advantages, following = np.zeros(len(rewards)), 0.0
    for t in reversed(range(len(rewards))):
        bootstrap = 0.0 if terminated[t] else next_values[t]
        ended = terminated[t] or truncated[t]
        following = rewards[t] + gamma * bootstrap - values[t] + gamma * lam * (0.0 if ended else following)
        advantages[t] = following
    return advantages


def test_gae_bootstraps_a_truncation_from_the_final_value_and_not_across_episodes():
    """Three steps, the first episode ending at t = 1; V(final obs) = 4, V(reset obs) = 0.2, V(last) = 0.3."""
    rewards, values = jnp.array([1.0, 0.0, 2.0]), jnp.array([0.5, 1.0, 0.2])
    done = jnp.array([False, True, False])
    next_values = ppo.next_state_values(values, jnp.float32(0.3), jnp.array([9.0, 4.0, 9.0]), done)
    np.testing.assert_allclose(next_values, [1.0, 4.0, 0.3])
    gamma, lam = 0.9, 0.8
    truncated = ppo.gae_advantages(rewards, values, next_values, jnp.zeros(3), done, gamma, lam)
    terminated = ppo.gae_advantages(rewards, values, next_values, done.astype(float), done, gamma, lam)
    # by hand: delta = (1.4, 0.9 * 4 - 1 = 2.6, 2 + 0.27 - 0.2 = 2.07); A_0 = 1.4 + 0.72 A_1
    np.testing.assert_allclose(truncated, [1.4 + 0.72 * 2.6, 2.6, 2.07], rtol=1e-6)
    np.testing.assert_allclose(terminated, [1.4 + 0.72 * -1.0, -1.0, 2.07], rtol=1e-6)


def test_gae_matches_a_numpy_loop_over_random_episodes():
    rng = np.random.default_rng(0)
    steps, envs_ = 64, 3
    rewards, values, final_values = (rng.normal(size=(steps, envs_)) for _ in range(3))
    terminated = rng.random((steps, envs_)) < 0.05
    truncated = ~terminated & (rng.random((steps, envs_)) < 0.05)
    done = terminated | truncated
    last_value = rng.normal(size=envs_)
    next_values = ppo.next_state_values(jnp.asarray(values), jnp.asarray(last_value), jnp.asarray(final_values),
                                        jnp.asarray(done))
    ours = ppo.gae_advantages(jnp.asarray(rewards), jnp.asarray(values), next_values, jnp.asarray(terminated, float),
                              jnp.asarray(done), 0.99, 0.95)
    for e in range(envs_):
        following = np.append(values[1:, e], last_value[e])
        expected_next = np.where(done[:, e], final_values[:, e], following)
        expected = numpy_gae(rewards[:, e], values[:, e], expected_next, terminated[:, e], truncated[:, e], 0.99, 0.95)
        np.testing.assert_allclose(ours[:, e], expected, rtol=1e-4, atol=1e-5)


def test_clipped_surrogate_on_hand_numbers():
    ratio = jnp.array([1.5, 0.5, 1.1, 0.7])
    advantages = jnp.array([1.0, 1.0, -1.0, -1.0])
    # per sample -min(r A, clip(r) A): -1.2 (clipped), -0.5 (not), 1.1 (inside), 0.8 (clipped)
    assert float(ppo.clipped_surrogate_loss(ratio, advantages, 0.2)) == pytest.approx((-1.2 - 0.5 + 1.1 + 0.8) / 4)


def test_value_clipping_on_hand_numbers():
    values, old, returns = jnp.array([1.5, 0.0]), jnp.array([1.0, 1.0]), jnp.array([2.0, 0.0])
    # clipped values 1.2 and 0.8: squared errors 0.64 and 0.64 beat the unclipped 0.25 and 0
    assert float(ppo.value_loss(values, old, returns, 0.2)) == pytest.approx(0.5 * 0.64)
    assert float(ppo.value_loss(values, old, returns)) == pytest.approx(0.5 * (0.25 + 0.0) / 2)


def test_advantage_normalization_uses_torchs_unbiased_std():
    x = jnp.array([1.0, 2.0, 4.0])
    np.testing.assert_allclose(ppo.normalized_advantages(x), (x - x.mean()) / (np.std(x, ddof=1) + 1e-8), rtol=1e-6)


def test_gaussian_log_prob_and_entropy_match_scipy():
    mean, log_std, action = np.array([0.3, -1.0]), np.array([0.0, -0.7]), np.array([1.1, -0.2])
    expected = scipy.stats.norm(mean, np.exp(log_std)).logpdf(action).sum()
    assert float(distributions.gaussian_log_prob(mean, log_std, action)) == pytest.approx(expected, rel=1e-6)
    assert float(distributions.gaussian_entropy(log_std)) == pytest.approx(scipy.stats.norm(0, np.exp(log_std)).entropy().sum())


# --- normalization against Gymnasium's wrappers ---------------------------------------------------------


class Scripted(gym.Env):
    """Replays a fixed stream of (observation, reward, terminated, truncated); resets show ``reset_obs``."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,))
    action_space = gym.spaces.Discrete(1)

    def __init__(self, stream, reset_obs):
        self.stream, self.reset_obs, self.t = stream, reset_obs, 0

    def reset(self, seed=None, options=None):
        return self.reset_obs[self.t], {}

    def step(self, action):
        obs, reward, terminated, truncated = self.stream[self.t]
        self.t += 1
        return obs, reward, terminated, truncated, {}


def scripted_stream(steps=200, seed=0):
    rng = np.random.default_rng(seed)
    obs = rng.normal([3.0, -1.0], [2.0, 0.5], size=(steps, 2))
    rewards = rng.exponential(1.0, steps) * (rng.random(steps) < 0.3)
    terminated = rng.random(steps) < 0.04
    truncated = ~terminated & (rng.random(steps) < 0.04)
    reset_obs = rng.normal(size=(steps + 1, 2))
    return obs, rewards, terminated, truncated, reset_obs


def test_reward_normalization_matches_gymnasium_normalize_reward():
    """The running return is reset by termination only: Gymnasium carries it over truncations."""
    obs, rewards, terminated, truncated, reset_obs = scripted_stream()
    env = gym.wrappers.NormalizeReward(Scripted(list(zip(obs, rewards, terminated, truncated)), reset_obs), gamma=0.99)
    env.reset()
    expected = []
    for _ in rewards:
        _, r, term, trunc, _ = env.step(0)
        expected.append(r)
        if term or trunc:
            env.reset()
    stats, ours = normalization.scaled_rewards(normalization.return_stats(1), jnp.asarray(rewards[:, None], jnp.float32),
                                               jnp.asarray(terminated[:, None]), 0.99)
    np.testing.assert_allclose(ours[:, 0], expected, rtol=1e-5)
    assert float(stats.rms.var) == pytest.approx(env.return_rms.var, rel=1e-5)
    assert float(stats.rms.count) == pytest.approx(env.return_rms.count)


def test_reward_normalization_of_several_envs_takes_each_step_as_one_batch():
    rng = np.random.default_rng(1)
    rewards, terminated = rng.normal(size=(50, 3)), rng.random((50, 3)) < 0.1
    _, ours = normalization.scaled_rewards(normalization.return_stats(3), jnp.asarray(rewards, jnp.float32),
                                           jnp.asarray(terminated), 0.9)
    rms, returns = GymRunningMeanStd(shape=()), np.zeros(3)
    for t in range(50):
        returns = returns * 0.9 * (1 - terminated[t]) + rewards[t]
        rms.update(returns)
        np.testing.assert_allclose(ours[t], rewards[t] / np.sqrt(rms.var + 1e-8), rtol=1e-4)


def test_observation_normalization_matches_gymnasium_normalize_observation():
    """The final observation and then the reset one both enter the statistics, as with the wrapper."""
    obs, rewards, terminated, truncated, reset_obs = scripted_stream(seed=2)
    env = gym.wrappers.NormalizeObservation(Scripted(list(zip(obs, rewards, terminated, truncated)), reset_obs))
    first, _ = env.reset()
    stats = normalization.updated(normalization.running_mean_std((2,)), jnp.asarray(reset_obs[:1], jnp.float32))
    np.testing.assert_allclose(normalization.normalized(stats, reset_obs[0]), first, rtol=1e-4, atol=1e-5)
    for t in range(len(obs)):
        final, _, term, trunc, _ = env.step(0)
        done = term or trunc
        following = env.reset()[0] if done else final
        stats, our_final, our_following = normalization.observation_step(
            stats, jnp.asarray(obs[t:t + 1], jnp.float32), jnp.asarray((reset_obs[t + 1] if done else obs[t])[None],
                                                                      jnp.float32), jnp.array([done]))
        np.testing.assert_allclose(our_final[0], final, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(our_following[0], following, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(stats.mean, env.obs_rms.mean, rtol=1e-5)
    np.testing.assert_allclose(stats.var, env.obs_rms.var, rtol=1e-4)


# --- configuration and networks -------------------------------------------------------------------------


def test_evaluations_follow_the_first_iteration_reaching_each_multiple_of_eval_every():
    config = PPOConfig(total_timesteps=20480, num_steps=2048, eval_every=5000)  # CleanRL's rollout size
    schedule = Schedule(config.num_iterations, config.batch_size, config.eval_every)
    np.testing.assert_array_equal(schedule.evaluated, [3, 5, 8, 10])  # 6144, 10240, 16384, 20480
    np.testing.assert_array_equal(schedule.x, [6144, 10240, 16384, 20480])
    np.testing.assert_array_equal(schedule.checkpoint_of, [-1, -1, 0, 0, 1, 1, 1, 2, 2, 3])
    assert not schedule.every_iteration and Schedule(4, 1000, 1000).every_iteration
    np.testing.assert_array_equal(Schedule(4, 1000, 1000).evaluated, [1, 2, 3, 4])


def test_config_checks_minibatches_and_the_budget():
    with pytest.raises(ConfigError, match="num_minibatches"):
        PPOConfig(num_steps=100, num_minibatches=32).check()
    with pytest.raises(ConfigError, match="total_timesteps"):
        PPOConfig(total_timesteps=2048, eval_every=5000).check()
    PPOConfig().check()


def test_orthogonal_init_equals_jax_s_from_the_same_draws():
    from heurl.algos.networks import orthogonal

    shapes = [(8, 64), (64, 64), (64, 2), (3, 64), (3, 3, 3, 32)]  # dense kernels and a conv kernel
    both = jax.jit(lambda key: [(orthogonal(1.4)(key, shape), jax.nn.initializers.orthogonal(1.4)(key, shape))
                                for shape in shapes])
    for ours, theirs in both(jax.random.key(1)):
        np.testing.assert_allclose(ours, theirs, atol=1e-5)


def test_agent_initialization_follows_cleanrl():
    params = jax.jit(Agent(2).init)(jax.random.key(0), jnp.zeros(8))["params"]
    assert np.all(params["actor_logstd"] == 0)
    head = params["actor_mean"]["Dense_2"]["kernel"]  # orthogonal with gain 0.01: singular values 0.01
    np.testing.assert_allclose(np.linalg.svd(head, compute_uv=False), 0.01, rtol=1e-5)
    hidden = params["critic"]["Dense_1"]["kernel"]
    np.testing.assert_allclose(hidden.T @ hidden, 2.0 * np.eye(64), atol=1e-5)
    assert np.all(params["critic"]["Dense_0"]["bias"] == 0)


def test_map_observations_pass_through_the_drq_encoder():
    obs = MapObservation(jnp.zeros((5, 8)), jnp.zeros((5, 16, 16, 3)))  # the smallest size the encoder takes
    agent = Agent(2)

    def initialized_and_applied(key):
        params = agent.init(key, jax.tree.map(lambda x: x[0], obs))
        return params, agent.apply(params, obs)

    params, (mean, _, value) = jax.jit(initialized_and_applied)(jax.random.key(0))
    assert mean.shape == (5, 2) and value.shape == (5,) and "DrQEncoder_0" in params["params"]


# --- whole runs ----------------------------------------------------------------------------------------

TINY = PPOConfig(total_timesteps=512, num_envs=2, num_steps=64, num_minibatches=4, update_epochs=2, eval_every=128,
                 eval_episodes=4, test_episodes=3)


@pytest.fixture(scope="module")
def maze():
    env = envs.make("PointMaze", map="PM-A", max_episode_steps=40)
    return env, Region().build(env, {"map": "PM-A"})


@pytest.fixture(scope="module")
def one_run(maze):
    env, heuristic = maze
    return jax.jit(lambda c, p, k: ppo.train(c, env, heuristic, p, k))


PARAMS = HeuristicParams(scale=1.0, gamma_shape=0.99, error_rate=0.2)


def test_records_have_the_shapes_the_report_reads(one_run):
    out = one_run(TINY, PARAMS, jax.random.key(0))
    checkpoints = 4  # 512 steps, one evaluation per 128-step iteration
    assert out["eval/success_rate"].shape == (checkpoints,)
    np.testing.assert_array_equal(out["eval/x"], [128, 256, 384, 512])
    assert out["eval/path"].shape == (checkpoints, 3, 41, 2)
    assert out["train/path"].shape == (checkpoints, 40, 2)
    assert out["test_mean/path"].shape == out["test_stochastic/path"].shape == (3, 41, 2)
    assert int(out["best/x"]) in set(np.asarray(out["eval/x"]))
    assert np.all(np.asarray(out["train/episodes"]) >= 2)  # each env ends a 40-step episode in 64 steps
    assert 0.1 < float(np.mean(out["train/flip_rate"])) < 0.3
    # 40 steps cannot reach the goal, so r' is the corrupted heuristic term alone
    np.testing.assert_array_equal(out["train/task_return"], 0.0)
    np.testing.assert_allclose(out["train/learner_reward"], out["train/received_heuristic"], rtol=1e-6)
    assert out["test_mean/success_rate"].shape == ()


def test_same_seed_gives_the_same_bits(one_run):
    a, b = one_run(TINY, PARAMS, jax.random.key(3)), one_run(TINY, PARAMS, jax.random.key(3))
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    c = one_run(TINY, PARAMS, jax.random.key(4))
    assert not np.array_equal(a["eval/path"], c["eval/path"])


def test_the_agents_randomness_does_not_depend_on_the_error_rate(one_run):
    """With a learning rate of 0 nothing is learned, so the trajectories agree at every error rate."""
    frozen = dataclasses.replace(TINY, learning_rate=0.0)
    runs = {e: one_run(frozen, HeuristicParams(scale=1.0, error_rate=e), jax.random.key(5)) for e in (0.0, 0.3)}
    np.testing.assert_array_equal(runs[0.0]["train/path"], runs[0.3]["train/path"])
    np.testing.assert_array_equal(runs[0.0]["train/true_heuristic"], runs[0.3]["train/true_heuristic"])
    assert np.all(np.asarray(runs[0.0]["train/flip_rate"]) == 0) and np.all(np.asarray(runs[0.3]["train/flip_rate"]) > 0)


def test_vmapped_runs_match_separate_runs(maze, one_run):
    env, heuristic = maze
    keys = jax.vmap(jax.random.key)(jnp.arange(2))
    runs = [(TINY, PARAMS), (dataclasses.replace(TINY, learning_rate=1e-3), HeuristicParams(scale=0.0))]
    stacked = lambda *x: jnp.stack([jnp.float32(v) for v in x])  # noqa: E731
    configs = jax.tree.map(stacked, *[c for c, _ in runs])
    params = jax.tree.map(stacked, *[p for _, p in runs])
    together = jax.jit(jax.vmap(lambda c, p, k: ppo.train(c, env, heuristic, p, k)))(configs, params, keys)
    for i, (config, p) in enumerate(runs):
        alone = one_run(config, p, keys[i])
        for name in ("eval/shaped_return", "losses/value_loss", "losses/approx_kl", "train/path", "test_mean/path"):
            np.testing.assert_allclose(together[name][i], alone[name], rtol=1e-3, atol=1e-3, err_msg=name)
