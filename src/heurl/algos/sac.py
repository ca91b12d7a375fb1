"""Soft Actor-Critic with the semantics of CleanRL's ``sac_continuous_action.py``, as one pure,
vmappable train function.

Twin soft Q-networks (256-256 ReLU) with Polyak-averaged target copies, a tanh-squashed Gaussian
actor (256-256, log-std squashed into [-5, 2]), entropy temperature tuned towards -dim(A), actor
updates delayed to every ``policy_frequency`` steps and repeated that many times, uniform random
actions for the first ``learning_starts`` steps and one gradient step per environment step after
them. A terminal next state does not bootstrap, a truncated one does.

The learner's reward is the task reward plus ``scale`` times the (possibly corrupted) heuristic
term. ``heuristic_at`` says when the corruption is drawn:

* ``collect`` (the paper's): once, when the transition is collected; the corrupted term is stored
  and every replay of the transition repeats it.
* ``replay``: the buffer keeps the task reward and both environment states, and the term is
  recomputed with a fresh corruption draw each time the transition is sampled.

With a map image in the observation (Point Maze's ``map_observation``), DrQ-v2's encoder turns it
into features concatenated with the vector observation; as in DrQ-v2 it learns through the critic
loss only, the actor sees its features with gradients stopped, and the target critic uses the online
encoder. Images are not stored: each sampled transition's are redrawn from its states, which keeps a
transition at about 140 bytes instead of 75 kB.

Layers keep flax's default initialisation, as CleanRL's JAX ports do, rather than PyTorch's. The run
skeleton (``heurl.algos.skeleton``) evaluates the mean action every ``eval_every`` steps and tests the
best checkpoint; this module gives it a block of training steps, ``act`` and ``value`` (the smaller
twin critic at the mean action, so a stored policy keeps its critics beside its actor).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from heurl.algos import replay_buffer as replay
from heurl.algos.networks import DrQEncoder
from heurl.algos.skeleton import (Checkpoint, Policy, Schedule, Setup, evaluation_outputs, path_position,
                                  run_outputs, test_records, train_and_evaluate)
from heurl.envs.core import AutoResetStep, Environment, step_autoreset
from heurl.envs.point_maze import MapObservation
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams, corrupt
from heurl.heuristics.corruption import corruption_draws
from heurl.hyperparameters import hyperparameters, param

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


@hyperparameters
class SACConfig:
    # Point Maze PM-A is solved in tens of thousands of steps, not CleanRL's Hopper million: the
    # budget, and a buffer that holds all of it, are sized for that.
    total_timesteps: int = param(100_000, within=(1, None), doc="environment steps")
    buffer_size: int = param(100_000, within=(1, None), doc="replay capacity in transitions")
    gamma: float = param(0.99, within=(0.0, 1.0), doc="discount")
    tau: float = param(0.005, within=(0.0, 1.0), doc="target smoothing coefficient")
    batch_size: int = param(256, within=(1, None), doc="transitions per gradient step")
    learning_starts: int = param(5_000, within=(0, None), doc="steps of uniform random actions first")
    policy_lr: float = param(3e-4, within=(0.0, None), doc="actor learning rate (Adam)")
    q_lr: float = param(1e-3, within=(0.0, None), doc="critic and temperature learning rate (Adam)")
    policy_frequency: int = param(2, within=(1, None), doc="steps between actor updates (and their number)")
    target_network_frequency: int = param(1, within=(1, None), doc="steps between target updates")
    alpha: float = param(0.2, within=(0.0, None), doc="entropy temperature when not autotuned")
    autotune: bool = param(True, doc="tune the temperature towards entropy -dim(A)")
    eval_every: int = param(5_000, within=(1, None), doc="steps between mean-action evaluations")
    eval_episodes: int = param(15, within=(1, None), doc="episodes per evaluation")
    test_episodes: int = param(15, within=(1, None), doc="test episodes of each protocol after training")
    heuristic_at: Literal["collect", "replay"] = param("collect", doc="when the corruption is drawn")

    def check(self) -> None:
        if self.total_timesteps % self.eval_every:
            raise ConfigError("eval_every", f"{self.eval_every} does not divide total_timesteps = "
                              f"{self.total_timesteps}", "evaluate at a divisor of the step budget")
        if self.learning_starts >= self.total_timesteps:
            raise ConfigError("learning_starts", f"{self.learning_starts} leaves no step to learn in",
                              "start learning before total_timesteps")


class SoftQNetwork(nn.Module):
    """One soft Q-value; with ``streams`` > 0, one per reward stream (heads on one trunk, last axis)."""

    streams: int = 0

    @nn.compact
    def __call__(self, features: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([features, action], -1)
        x = nn.relu(nn.Dense(256)(x))
        x = nn.relu(nn.Dense(256)(x))
        return nn.Dense(self.streams)(x) if self.streams else nn.Dense(1)(x)[..., 0]


class Actor(nn.Module):
    action_dim: int

    @nn.compact
    def __call__(self, features: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = nn.relu(nn.Dense(256)(features))
        x = nn.relu(nn.Dense(256)(x))
        mean = nn.Dense(self.action_dim)(x)
        log_std = jnp.tanh(nn.Dense(self.action_dim)(x))
        # A bounded log-std keeps the entropy term from running away early (SpinUp, Yarats)
        return mean, LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (log_std + 1.0)


def squashed_gaussian(mean, log_std, noise, scale, bias) -> tuple[jax.Array, jax.Array]:
    """The action tanh(mean + std * noise) * scale + bias and its log-density.

    The density of the Gaussian sample u is corrected by the Jacobian of a = tanh(u) * scale + bias,
    log |da/du| = log(scale * (1 - tanh(u)^2)), with CleanRL's 1e-6 inside the log so that it stays
    finite where tanh saturates in float32.
    """
    u = mean + jnp.exp(log_std) * noise
    y = jnp.tanh(u)
    gaussian = -0.5 * noise**2 - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    log_prob = gaussian - jnp.log(scale * (1.0 - y**2) + 1e-6)
    return y * scale + bias, log_prob.sum(-1)


@dataclass(frozen=True)
class Networks:
    """The modules of one SAC agent and the action bounds they are squashed into."""

    actor: Actor
    q: SoftQNetwork
    encoder: DrQEncoder | None  # for the map image, if the observation has one
    action_scale: np.ndarray
    action_bias: np.ndarray

    def features(self, encoder_params, obs) -> jax.Array:
        if self.encoder is None:
            return obs
        return jnp.concatenate([obs.vector, self.encoder.apply(encoder_params, obs.image)], -1)

    def q_values(self, q_params, features, action) -> jax.Array:
        """Both critics' values, stacked on a leading axis of 2."""
        return jax.vmap(self.q.apply, in_axes=(0, None, None))(q_params, features, action)

    def sample(self, actor_params, features, noise) -> tuple[jax.Array, jax.Array]:
        mean, log_std = self.actor.apply(actor_params, features)
        return squashed_gaussian(mean, log_std, noise, self.action_scale, self.action_bias)


def networks_for(env: Environment, streams: int = 0) -> Networks:
    space = env.action_space
    # numpy, so the bounds are constants of the program rather than values traced under jit
    low = np.broadcast_to(np.asarray(space.low, np.float32), space.shape)
    high = np.broadcast_to(np.asarray(space.high, np.float32), space.shape)
    encoder = DrQEncoder() if isinstance(env.observation_space, MapObservation) else None
    return Networks(Actor(space.shape[0]), SoftQNetwork(streams), encoder, (high - low) / 2.0, (high + low) / 2.0)


# The losses are pure functions of parameters and arrays, so that learners with several actors
# and critics (HEPO's task and heuristic critics) can combine them.

def soft_q_target(reward, terminated, next_q, next_log_prob, alpha, gamma) -> jax.Array:
    """r + gamma * (min_i Q'_i(s', a') - alpha * log pi(a' | s')), without the bootstrap at termination.

    With reward streams (``reward`` ``[batch, streams]``) each stream's target carries the entropy
    term, so a combination of the streams with weights summing to 1 is the soft Q of the combined reward.
    """
    if reward.ndim > next_log_prob.ndim:
        next_log_prob, terminated = next_log_prob[..., None], terminated[..., None]
    soft_value = next_q.min(0) - alpha * next_log_prob
    return reward + gamma * jnp.where(terminated, 0.0, soft_value)


def critic_loss(critic_params, nets: Networks, obs, action, target) -> tuple[jax.Array, jax.Array]:
    """Sum over the twin critics (and streams) of the mean squared error to ``target``; the features as
    auxiliary output."""
    features = nets.features(critic_params["encoder"], obs)
    q = nets.q_values(critic_params["q"], features, action)
    return ((q - target) ** 2).mean(1).sum(), features


def actor_loss(actor_params, nets: Networks, q_params, features, noise, alpha, weights=None) -> jax.Array:
    """E[alpha * log pi(a | s) - min_i Q_i(s, a)] with a reparameterised a ~ pi(s); with reward streams,
    min_i Q_i is each stream's and ``weights`` (summing to 1) combine them."""
    action, log_prob = nets.sample(actor_params, features, noise)
    q = nets.q_values(q_params, features, action).min(0)
    return (alpha * log_prob - (q if weights is None else q @ weights)).mean()


def alpha_loss(log_alpha, log_prob, target_entropy) -> jax.Array:
    """Its gradient raises alpha while the policy's entropy -E[log pi] is below ``target_entropy``."""
    return (-jnp.exp(log_alpha) * (log_prob + target_entropy)).mean()


def polyak(online, target, tau):
    return jax.tree.map(lambda o, t: tau * o + (1.0 - tau) * t, online, target)


@struct.dataclass
class AgentState:
    actor: Any
    critic: Any  # {"q": both critics' parameters stacked on axis 0, "encoder": the image encoder's or None}
    target_q: Any
    log_alpha: jax.Array
    actor_opt: Any
    critic_opt: Any
    alpha_opt: Any


class Optimizers(NamedTuple):
    actor: optax.GradientTransformation
    critic: optax.GradientTransformation
    alpha: optax.GradientTransformation


def optimizers_for(config: SACConfig) -> Optimizers:
    return Optimizers(optax.adam(config.policy_lr), optax.adam(config.q_lr), optax.adam(config.q_lr))


def initial_agent(config: SACConfig, nets: Networks, example_obs, key: jax.Array) -> AgentState:
    actor_key, q_key, encoder_key = jax.random.split(key, 3)
    encoder = None if nets.encoder is None else nets.encoder.init(encoder_key, example_obs.image)
    features = nets.features(encoder, example_obs)
    action = jnp.zeros_like(nets.action_scale)
    actor = nets.actor.init(actor_key, features)
    q = jax.vmap(lambda k: nets.q.init(k, features, action))(jax.random.split(q_key, 2))
    critic = {"q": q, "encoder": encoder}
    # CleanRL starts the tuned temperature at alpha = exp(0) = 1
    log_alpha = jnp.float32(0.0) if config.autotune else jnp.log(jnp.float32(config.alpha))
    tx = optimizers_for(config)
    return AgentState(actor, critic, q, log_alpha, tx.actor.init(actor), tx.critic.init(critic),
                      tx.alpha.init(log_alpha))


class Batch(NamedTuple):
    obs: Any
    action: jax.Array
    reward: jax.Array  # what the learner receives: task reward plus the scaled heuristic term
    terminated: jax.Array
    next_obs: Any


def update(config: SACConfig, nets: Networks, agent: AgentState, batch: Batch, key: jax.Array,
           step: jax.Array, weights=None) -> AgentState:
    """A critic step, the delayed actor and temperature steps when ``step`` is due, and the target update.

    With reward streams (``batch.reward`` ``[batch, streams]``) the actor maximizes their soft Q-values
    combined with ``weights``."""
    tx = optimizers_for(config)
    target_key, actor_key = jax.random.split(key)
    noise = lambda k: jax.random.normal(k, batch.action.shape)  # noqa: E731

    next_features = nets.features(agent.critic["encoder"], batch.next_obs)
    next_action, next_log_prob = nets.sample(agent.actor, next_features, noise(target_key))
    target = jax.lax.stop_gradient(soft_q_target(
        batch.reward, batch.terminated, nets.q_values(agent.target_q, next_features, next_action),
        next_log_prob, jnp.exp(agent.log_alpha), config.gamma))
    grads, features = jax.grad(critic_loss, has_aux=True)(agent.critic, nets, batch.obs, batch.action, target)
    updates, critic_opt = tx.critic.update(grads, agent.critic_opt)
    critic = optax.apply_updates(agent.critic, updates)
    features = jax.lax.stop_gradient(features)
    target_entropy = -float(batch.action.shape[-1])

    def actor_step(i, state):
        actor, actor_opt, log_alpha, alpha_opt = state
        loss_key, alpha_key = jax.random.split(jax.random.fold_in(actor_key, i))
        grads = jax.grad(actor_loss)(actor, nets, critic["q"], features, noise(loss_key), jnp.exp(log_alpha), weights)
        updates, actor_opt = tx.actor.update(grads, actor_opt)
        actor = optax.apply_updates(actor, updates)
        if config.autotune:
            _, log_prob = nets.sample(actor, features, noise(alpha_key))
            grads = jax.grad(alpha_loss)(log_alpha, log_prob, target_entropy)
            updates, alpha_opt = tx.alpha.update(grads, alpha_opt)
            log_alpha = optax.apply_updates(log_alpha, updates)
        return actor, actor_opt, log_alpha, alpha_opt

    # Delayed like TD3, and repeated policy_frequency times so the actor gets one step per env step.
    actor, actor_opt, log_alpha, alpha_opt = jax.lax.cond(
        step % config.policy_frequency == 0,
        lambda state: jax.lax.fori_loop(0, config.policy_frequency, actor_step, state), lambda state: state,
        (agent.actor, agent.actor_opt, agent.log_alpha, agent.alpha_opt))
    tau = jnp.where(step % config.target_network_frequency == 0, config.tau, 0.0)
    target_q = polyak(critic["q"], agent.target_q, tau)
    return AgentState(actor, critic, target_q, log_alpha, actor_opt, critic_opt, alpha_opt)


class Transition(NamedTuple):
    """What the buffer keeps of one step; fields a run does not need are None and cost nothing."""

    obs: jax.Array  # the vector part, where the observation also has a map image
    action: jax.Array
    reward: jax.Array  # the task reward alone
    heuristic: jax.Array | None  # collect: the corrupted heuristic term as received
    terminated: jax.Array
    next_obs: jax.Array
    state: Any  # replay: to recompute the term; map image: to redraw it
    next_state: Any


def vector_part(obs):
    return obs.vector if isinstance(obs, MapObservation) else obs


def transition(config: SACConfig, nets: Networks, state, obs, action, step: AutoResetStep,
               received) -> Transition:
    replayed = config.heuristic_at == "replay"
    keep_states = replayed or nets.encoder is not None
    return Transition(vector_part(obs), action, step.reward, None if replayed else received, step.terminated,
                      vector_part(step.next_obs), state if keep_states else None,
                      step.next_state if keep_states else None)


def empty_replay(config: SACConfig, env: Environment, nets: Networks, obs, state) -> replay.ReplayBuffer:
    """The run's empty buffer: ``buffer_size`` transitions shaped like those from ``state``."""
    def example():
        step = step_autoreset(env, jax.random.key(0), state, nets.action_bias)
        return transition(config, nets, state, obs, nets.action_bias, step, jnp.float32(0.0))

    return replay.empty_buffer(jax.eval_shape(example), config.buffer_size)


def learner_batch(config: SACConfig, env, heuristic, heuristic_params: HeuristicParams, nets: Networks,
                  buffer: replay.ReplayBuffer, key: jax.Array) -> Batch:
    """A uniform sample of the buffer with the learner's reward formed and map images redrawn."""
    batch, received = sampled_batch(config, env, heuristic, heuristic_params, nets, buffer, key)
    return batch._replace(reward=batch.reward + heuristic_params.scale * received)


def sampled_batch(config: SACConfig, env, heuristic, heuristic_params: HeuristicParams, nets: Networks,
                  buffer: replay.ReplayBuffer, key: jax.Array) -> tuple[Batch, jax.Array]:
    """A uniform sample of the buffer, map images redrawn, with the task reward alone, and the
    (possibly corrupted, unscaled) heuristic term of each sampled transition."""
    sample_key, draw_key = jax.random.split(key)
    t = replay.sample(buffer, sample_key, config.batch_size)
    if config.heuristic_at == "replay":
        term = jax.vmap(lambda s, s2, end: heuristic.term(heuristic_params, s, s2, end))(
            t.state, t.next_state, t.terminated)
        draws = corruption_draws(draw_key, (config.batch_size,))
        received, _ = jax.vmap(lambda u, f: corrupt(u, f, heuristic_params))(draws, term)
    else:
        received = t.heuristic
    obs, next_obs = t.obs, t.next_obs
    if nets.encoder is not None:
        obs = MapObservation(obs, jax.vmap(env.map_image)(t.state))
        next_obs = MapObservation(next_obs, jax.vmap(env.map_image)(t.next_state))
    return Batch(obs, t.action, t.reward, t.terminated, next_obs), received


def act(policy: Policy, obs, key: jax.Array, deterministic) -> jax.Array:
    """A sample of the actor, or where ``deterministic`` the mean action tanh(mean) (zero noise)."""
    nets = networks_for(policy.env)
    noise = jnp.where(deterministic, 0.0, 1.0) * jax.random.normal(key, nets.action_scale.shape)
    action, _ = nets.sample(policy.params["actor"], nets.features(policy.params.get("encoder"), obs), noise)
    return action


def value(policy: Policy, obs, streams: int = 0) -> jax.Array:
    """V(s) as the actor's soft critics see it: the smaller twin's value at the mean action (no entropy
    term); with reward ``streams``, the task stream's (stream 0)."""
    nets = networks_for(policy.env, streams)
    features = nets.features(policy.params.get("encoder"), obs)
    zero_noise = jnp.zeros(jnp.shape(features)[:-1] + nets.action_scale.shape)
    action, _ = nets.sample(policy.params["actor"], features, zero_noise)
    q = nets.q_values(policy.params["q"], features, action).min(0)
    return q[..., 0] if streams else q


def policy_params(agent: AgentState) -> dict:
    """What a SAC policy keeps: the actor, the image encoder (None without an image) and the twin critics."""
    return dict(actor=agent.actor, encoder=agent.critic["encoder"], q=agent.critic["q"])


def block_records(trace: dict, log_alpha: jax.Array) -> dict[str, jax.Array]:
    """What one evaluation block of training did, from its per-step trace."""
    finished = trace["done"].sum()
    returns = jnp.where(trace["done"], trace["episode_return"], 0.0).sum()
    return {
        "train/task_return": jnp.where(finished > 0, returns / jnp.maximum(finished, 1), jnp.nan),
        "train/received_heuristic": trace["received"].mean(),
        "train/true_heuristic": trace["true_term"].mean(),
        "train/flip_rate": trace["flipped"].mean(),
        "train/episodes": finished,
        "train/alpha": jnp.exp(log_alpha),
    }


def train(config: SACConfig, env: Environment, heuristic, heuristic_params: HeuristicParams,
          key: jax.Array, progress=None) -> dict[str, jax.Array]:
    """Train one agent in the run skeleton; return its evaluation, training and test records as arrays.

    ``eval/*``: one entry per evaluation every ``eval_every`` steps (mean action). ``train/*``: one
    per evaluation block (episodic task return of the training episodes that ended in it, heuristic
    terms per step, flip rate). ``best/x``: when the checkpoint used for the tests was evaluated.
    ``test_stochastic/*``, ``test_mean/*``: ``test_episodes`` episodes of that checkpoint. Where the
    state has a ball position, paths too: ``eval/path`` [checkpoints, 3, steps + 1, 2],
    ``train/path`` [checkpoints, steps, 2] (the last steps before each evaluation), and
    ``test_*/path`` [test_episodes, steps + 1, 2].
    """
    nets = networks_for(env)
    init_key, reset_key, train_key, eval_key, test_key = jax.random.split(key, 5)
    obs, env_state = env.reset(reset_key)
    agent = initial_agent(config, nets, obs, init_key)
    position = path_position(env_state)
    buffer = empty_replay(config, env, nets, obs, env_state)
    # Runs vmapped together update one after another: one run's activations stay in the core's cache,
    # which is worth more than batching their 256x256 matrix products (5-15% less CPU time at 8 runs).
    @jax.custom_batching.sequential_vmap
    def learn(config, agent, batch, key, step):
        return update(config, nets, agent, batch, key, step)

    def env_step(carry, step):
        agent, buffer, env_state, obs, episode_return = carry
        random_key, noise_key, env_key, draw_key, batch_key, update_key = jax.random.split(
            jax.random.fold_in(train_key, step), 6)
        shape = nets.action_scale.shape
        policy_action, _ = nets.sample(agent.actor, nets.features(agent.critic["encoder"], obs),
                                       jax.random.normal(noise_key, shape))
        uniform = jax.random.uniform(random_key, shape, minval=-1.0)
        random_action = nets.action_bias + nets.action_scale * uniform
        action = jnp.where(step < config.learning_starts, random_action, policy_action)
        out = step_autoreset(env, env_key, env_state, action)
        true_term = heuristic.term(heuristic_params, env_state, out.next_state, out.terminated)
        received, flipped = corrupt(corruption_draws(draw_key), true_term, heuristic_params)
        buffer = replay.insert(buffer, transition(config, nets, env_state, obs, action, out, received), True)
        agent = jax.lax.cond(
            step > config.learning_starts,
            lambda a: learn(config, a, learner_batch(config, env, heuristic, heuristic_params, nets, buffer,
                                                     batch_key), update_key, step),
            lambda a: a, agent)
        episode_return = episode_return + out.reward
        done = out.terminated | out.truncated
        trace = dict(done=done, episode_return=episode_return, received=received, true_term=true_term,
                     flipped=flipped)
        if position is not None:
            trace["position"] = position(out.next_state)
        return (agent, buffer, out.state, out.obs, jnp.where(done, 0.0, episode_return)), trace

    def train_block(learning, block):
        steps = block * config.eval_every + jnp.arange(config.eval_every)
        learning, trace = jax.lax.scan(env_step, learning, steps)
        return learning, block_outputs(env, trace, block_records(trace, learning[0].log_alpha))

    setup = Setup(config, env, heuristic, heuristic_params, act, position=position)
    schedule = Schedule(config.total_timesteps // config.eval_every, config.eval_every, config.eval_every)
    (agent, *_), best, blocks, evaluations = train_and_evaluate(
        setup, schedule, train_block, lambda learning: policy_params(learning[0]),
        (agent, buffer, env_state, obs, jnp.float32(0.0)), eval_key, progress)
    return {**run_records(setup, schedule, best, blocks, evaluations, test_key),
            **run_outputs(policy_params(agent), config.total_timesteps, best, eval_key)}


def block_outputs(env, trace: dict, records: dict) -> dict[str, jax.Array]:
    """A block's training records, and where there are positions the last episode's worth of them."""
    if "position" in trace:
        return {**records, "train/path": trace["position"][-env.max_episode_steps:]}
    return records


def run_records(setup: Setup, schedule: Schedule, best: Checkpoint, blocks: dict, evaluations: dict,
                key: jax.Array) -> dict[str, jax.Array]:
    """The run's records: its evaluations, its blocks' training records and the best checkpoint's tests."""
    return {**evaluation_outputs(schedule, evaluations), **blocks,
            **test_records(setup, best, key, setup.config.test_episodes)}
