"""PPO: CleanRL's ``ppo_continuous_action.py`` (and ``ppo.py`` for discrete actions) as one pure,
vmappable train function.

Read it as CleanRL's script: ``num_envs`` environments (vmapped inside the run) take ``num_steps``
steps with a Gaussian policy (a categorical one over logits where the action space is ``Discrete``,
as CleanRL's ``ppo.py``; a ``Discrete`` observation, a Frozen Lake cell, is one-hot encoded); GAE turns
the rollout into advantages; ``update_epochs`` passes over
``num_minibatches`` shuffled minibatches minimise the clipped surrogate, the clipped value loss and
the entropy bonus with Adam (eps 1e-5, gradients clipped to ``max_grad_norm``, learning rate annealed
linearly to 0 over the iterations). The whole run is a ``lax.scan`` over iterations, so a study
vmaps it across runs.

The learner's reward is the task reward plus the scaled, corrupted heuristic term:
``r' = r + scale * F'(s, s')``. The rollout keeps ``r`` and ``F'`` apart until ``learner_rewards``
adds them, for learners such as HEPO that need both.

Choices beyond CleanRL, each a config field:

* Truncation: where an episode is truncated (time limit), the advantage bootstraps from the value
  of the true final observation, not of the reset one, and does not run on into the next episode
  (``bootstrap_truncated``). CleanRL (with Gymnasium 0.29 and now 1.x) treats truncation as termination;
  ``bootstrap_truncated=False`` does the same.
* Normalization (``norm_obs``, ``norm_reward``, on by default as in CleanRL): Gymnasium's
  NormalizeObservation and NormalizeReward, clipped to ``clip_obs`` and ``clip_reward`` (both 10),
  see ``normalization``. With several environments the statistics are shared by all of a run's
  environments, so that evaluation can use them. Reward normalization divides ``r'`` by the running
  standard deviation of its discounted return, so it rescales the heuristic term and its sign flips
  together with the task reward; the ``train/*`` records keep the raw ``r'`` and its parts. The
  statistics never forget: on Point Maze with the region heuristic, the -1 steps outside the region
  early in training keep the standard deviation large, the later progress and goal rewards shrink
  to noise, and PPO stops short of the goal (1 seed in 15 reached it at e = 0 with it, 3 in 4
  without it), so the Point Maze study turns it off.
* Map images (``map_observation`` of Point Maze): the image goes through DrQ-v2's encoder, whose
  features join the (normalized) vector in front of the actor and critic MLPs. Actor and critic share
  that encoder and train it with the joint loss, as CleanRL's Atari PPO shares its convolutional
  trunk.

Every ``eval_every`` environment steps (after the first iteration that reaches each multiple) the
mean action plays ``eval_episodes`` episodes; the parameters with the best evaluation (success
rate, ties broken by the error-free shaped return) are kept and, after training, play
``test_episodes`` episodes with the stochastic policy and as many with the mean action (the
paper's Fig. 7). CleanRL's ``target_kl`` early stop (off by default there) is not implemented. That
schedule, the evaluations, the tests and the outputs are the run skeleton's (``heurl.algos.skeleton``),
which gets this module's ``iteration``, ``act`` and ``value`` (the critic); what the networks see, the
optimizer and the training records are ``ppo_parts``', which HEPO's trainer shares.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from heurl.algos.distributions import action_distribution
from heurl.algos.networks import Agent
from heurl.algos.normalization import RunningMeanStd, return_stats, scaled_rewards
from heurl.algos.ppo_parts import (Block, accumulated, annealed_adam, block_averages, empty_block,
                                   empty_recent_path, episode_task_returns, first_obs_stats, prepared,
                                   prepared_step, updated_recent_path)
from heurl.algos.skeleton import (Policy, Schedule, Setup, evaluation_outputs, path_position, run_outputs,
                                  test_records, train_and_evaluate)
from heurl.envs.core import Discrete, Environment, step_autoreset
from heurl.envs.one_hot import one_hot, with_vector_observations
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams, corrupt
from heurl.heuristics.corruption import corruption_draws
from heurl.hyperparameters import hyperparameters, param


@hyperparameters
class PPOConfig:
    total_timesteps: int = param(1_000_000, within=(1, None), doc="environment steps of the run")
    learning_rate: float = param(3e-4, within=(0.0, None), doc="Adam's step size (annealed with anneal_lr)")
    num_envs: int = param(1, within=(1, None), doc="parallel environments of one run")
    num_steps: int = param(2048, within=(1, None), doc="steps per environment per rollout")
    anneal_lr: bool = param(True, doc="anneal the learning rate linearly to 0 over the iterations")
    gamma: float = param(0.99, within=(0.0, 1.0), doc="discount")
    gae_lambda: float = param(0.95, within=(0.0, 1.0), doc="lambda of generalized advantage estimation")
    num_minibatches: int = param(32, within=(1, None), doc="minibatches per epoch")
    update_epochs: int = param(10, within=(1, None), doc="passes over each rollout")
    norm_adv: bool = param(True, doc="normalize advantages per minibatch")
    clip_coef: float = param(0.2, within=(0.0, None), doc="surrogate (and value) clipping")
    clip_vloss: bool = param(True, doc="clip the value loss as PPO's reference code does")
    ent_coef: float = param(0.0, within=(0.0, None), doc="weight of the entropy bonus")
    vf_coef: float = param(0.5, within=(0.0, None), doc="weight of the value loss")
    max_grad_norm: float = param(0.5, within=(0.0, None), doc="global gradient norm clip")
    norm_obs: bool = param(True, doc="Gymnasium NormalizeObservation on the vector observation")
    norm_reward: bool = param(
        True, doc="Gymnasium NormalizeReward on r' (rescales the heuristic and its flips)")
    clip_obs: float = param(10.0, within=(0.0, None), doc="clip of the normalized observation")
    clip_reward: float = param(10.0, within=(0.0, None), doc="clip of the normalized reward")
    bootstrap_truncated: bool = param(
        True, doc="bootstrap truncated episodes from their true final observation")
    eval_every: int = param(5_000, within=(1, None), doc="environment steps between evaluations")
    eval_episodes: int = param(15, within=(1, None), doc="mean-action episodes per evaluation")
    test_episodes: int = param(15, within=(1, None), doc="test episodes per protocol after training")

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def num_iterations(self) -> int:
        return self.total_timesteps // self.batch_size

    def check(self) -> None:
        if self.batch_size % self.num_minibatches:
            raise ConfigError("num_minibatches",
                              f"{self.num_minibatches} does not divide num_envs * num_steps "
                              f"= {self.batch_size}", "choose a divisor of the rollout size")
        if self.num_iterations * self.batch_size < self.eval_every:
            raise ConfigError("total_timesteps", f"{self.total_timesteps} steps allow no evaluation every "
                              f"{self.eval_every}", "train for at least eval_every steps")


# --- The pieces HEPO reuses: advantages and losses, as pure functions ---------------------------------

def gae_advantages(rewards, values, next_values, terminal, done, gamma, gae_lambda) -> jax.Array:
    """Generalized advantage estimates over ``[steps, ...]`` arrays.

    ``next_values[t]`` is the value of the state step t reached (for a truncated step: of its true
    final observation); ``terminal`` drops it, ``done`` stops the recursion at an episode's end.
    """
    deltas = rewards + gamma * next_values * (1.0 - terminal) - values

    def backward(next_advantage, x):
        delta, done = x
        advantage = delta + gamma * gae_lambda * (1.0 - done) * next_advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(deltas[0]), (deltas, done.astype(deltas.dtype)),
                                 reverse=True)
    return advantages


def next_state_values(values, last_value, final_values, done) -> jax.Array:
    """Value of the state each step reached: that of the next step's observation, or, where the episode
    ended and the next observation is a reset one, that of the true final observation."""
    return jnp.where(done, final_values, jnp.concatenate([values[1:], last_value[None]]))


def clipped_surrogate_loss(ratio, advantages, clip_coef) -> jax.Array:
    """PPO's clipped objective, negated to be minimised."""
    return jnp.maximum(-advantages * ratio,
                       -advantages * jnp.clip(ratio, 1.0 - clip_coef, 1.0 + clip_coef)).mean()


def value_loss(values, old_values, returns, clip_coef=None) -> jax.Array:
    """Half the squared error; with ``clip_coef`` the worse of it and that of the value moved at most
    ``clip_coef`` from ``old_values``."""
    unclipped = (values - returns) ** 2
    if clip_coef is None:
        return 0.5 * unclipped.mean()
    clipped = (old_values + jnp.clip(values - old_values, -clip_coef, clip_coef) - returns) ** 2
    return 0.5 * jnp.maximum(unclipped, clipped).mean()


def normalized_advantages(advantages) -> jax.Array:
    # torch's std, as CleanRL uses it, has Bessel's correction
    return (advantages - advantages.mean()) / (advantages.std(ddof=1) + 1e-8)


# --- Acting ------------------------------------------------------------------------------------------

def agent_of(config, env: Environment, critics: int = 1) -> tuple[Agent, object]:
    """The agent network of a run on ``env`` and its action distribution (HEPO's has two critics)."""
    distribution = action_distribution(env.action_space)
    agent = Agent(distribution.num_outputs, distribution.discrete, critics=critics,
                  separate_critics=getattr(config, "separate_critics", False))
    return agent, distribution


def seen(policy: Policy, obs):
    """``obs`` of the task as the policy's networks see it: one-hot if a cell, normalized (if norm_obs)."""
    space = policy.env.observation_space
    if isinstance(space, Discrete):
        obs = one_hot(obs, space.n)
    stats = policy.params["obs_stats"]
    stats = stats if isinstance(stats, RunningMeanStd) else RunningMeanStd(**stats)  # a stored policy's dict
    return prepared(policy.config, stats, obs)


def act(policy: Policy, obs, key: jax.Array, deterministic, critics: int = 1) -> jax.Array:
    """The mean action (the mode of the categorical) where ``deterministic``, else a sample, as the
    environment executes it; ``policy.params`` are ``{"agent", "obs_stats"}``."""
    agent, distribution = agent_of(policy.config, policy.env, critics)
    head, log_std, _ = agent.apply(policy.params["agent"], seen(policy, obs))
    mode, sample = distribution.mode(head, log_std), distribution.sample(key, head, log_std)
    action = jnp.where(deterministic, mode, sample)
    return distribution.executed(action)


def value(policy: Policy, obs) -> jax.Array:
    """V(s): the critic's value of ``obs`` (one or a batch)."""
    agent, _ = agent_of(policy.config, policy.env)
    return agent.apply(policy.params["agent"], seen(policy, obs))[2]


# --- Training ----------------------------------------------------------------------------------------

class Transition(NamedTuple):
    obs: jax.Array  # as the policy saw it (normalized)
    action: jax.Array  # as sampled, before clipping to the action space
    log_prob: jax.Array
    value: jax.Array
    task_reward: jax.Array
    received_heuristic: jax.Array  # the corrupted term F', unscaled
    true_heuristic: jax.Array  # the error-free term F
    flipped: jax.Array
    terminated: jax.Array
    done: jax.Array  # terminated or truncated
    final_value: jax.Array  # value of the true next observation, for bootstrapping truncations


class Runner(NamedTuple):
    agent: dict
    opt_state: optax.OptState
    env_state: object  # [envs]
    obs: object  # [envs], normalized
    obs_stats: RunningMeanStd
    return_stats: object
    episode_task_return: jax.Array  # [envs]
    recent_path: jax.Array | None  # [max_episode_steps, 2]: env 0's latest positions
    block: Block  # training sums since the last evaluation


def learner_rewards(task_reward, received_heuristic, heuristic_params: HeuristicParams) -> jax.Array:
    """r' = r + scale * F': the only place where the task reward and the heuristic term meet."""
    return task_reward + heuristic_params.scale * received_heuristic


def train(config: PPOConfig, env: Environment, heuristic, heuristic_params: HeuristicParams,
          key: jax.Array, progress=None) -> dict[str, jax.Array]:
    """Train one agent in the run skeleton; return its evaluation, training and test records as arrays,
    and its final and best policies with their observation statistics."""
    num_envs, num_steps = config.num_envs, config.num_steps
    task_env, env = env, with_vector_observations(env)
    agent, distribution = agent_of(config, env)
    init_key, reset_key, rollout_key, corruption_key, shuffle_key, eval_key, test_key = jax.random.split(
        key, 7)

    raw_obs, env_state = jax.vmap(env.reset)(jax.random.split(reset_key, num_envs))
    position = path_position(env_state)
    obs_stats = first_obs_stats(raw_obs)
    agent_params = agent.init(init_key, jax.tree.map(lambda x: x[0], prepared(config, obs_stats, raw_obs)))
    optimizer = annealed_adam(config)

    def env_step(carry, xs):
        agent_params, env_state, obs, obs_stats, episode_task_return = carry
        step_key, draws = xs
        action_key, env_key = jax.random.split(step_key)
        head, log_std, value = agent.apply(agent_params, obs)
        action = distribution.sample(action_key, head, log_std)
        out = jax.vmap(lambda k, s, a: step_autoreset(env, k, s, a))(
            jax.random.split(env_key, num_envs), env_state, distribution.executed(action))
        true_term = jax.vmap(heuristic.term, (None, 0, 0, 0))(heuristic_params, env_state, out.next_state,
                                                              out.terminated)
        received, flipped = jax.vmap(corrupt, (0, 0, None))(draws, true_term, heuristic_params)
        done = out.terminated | out.truncated
        obs_stats, final_obs, next_obs = prepared_step(config, obs_stats, out, done)
        final_value = agent.apply(agent_params, final_obs)[2]
        episode_task_return = episode_task_return + out.reward
        transition = Transition(obs, action, distribution.log_prob(head, log_std, action), value, out.reward,
                                received, true_term, flipped, out.terminated, done, final_value)
        trace = (transition, jnp.where(done, episode_task_return, 0.0),
                 None if position is None else position(out.next_state)[0])
        carry = (agent_params, out.state, next_obs, obs_stats, jnp.where(done, 0.0, episode_task_return))
        return carry, trace

    def ppo_loss(agent_params, batch):
        obs, action, old_log_prob, old_value, advantages, returns = batch
        head, log_std, value = agent.apply(agent_params, obs)
        log_ratio = distribution.log_prob(head, log_std, action) - old_log_prob
        ratio = jnp.exp(log_ratio)
        if config.norm_adv:
            advantages = normalized_advantages(advantages)
        pg_loss = clipped_surrogate_loss(ratio, advantages, config.clip_coef)
        v_loss = value_loss(value, old_value, returns, config.clip_coef if config.clip_vloss else None)
        entropy = distribution.entropy(head, log_std)
        loss = pg_loss - config.ent_coef * entropy + config.vf_coef * v_loss
        return loss, dict(policy_loss=pg_loss, value_loss=v_loss, entropy=entropy,
                          approx_kl=jnp.mean((ratio - 1.0) - log_ratio),
                          clipfrac=jnp.mean(jnp.abs(ratio - 1.0) > config.clip_coef))

    def minibatch_update(carry, batch):
        agent_params, opt_state = carry
        grads, losses = jax.grad(ppo_loss, has_aux=True)(agent_params, batch)
        updates, opt_state = optimizer.update(grads, opt_state, agent_params)
        return (optax.apply_updates(agent_params, updates), opt_state), losses

    def epoch(carry, epoch_key, batch):
        order = jax.random.permutation(epoch_key, config.batch_size).reshape(config.num_minibatches, -1)
        return jax.lax.scan(minibatch_update, carry, jax.tree.map(lambda x: x[order], batch))

    def iteration(runner: Runner, i):
        step_keys = jax.random.split(jax.random.fold_in(rollout_key, i), num_steps)
        draws = corruption_draws(jax.random.fold_in(corruption_key, i), (num_steps, num_envs))
        (_, env_state, obs, obs_stats, episode_task_return), (rollout, finished_return, path) = jax.lax.scan(
            env_step, (runner.agent, runner.env_state, runner.obs, runner.obs_stats,
                       runner.episode_task_return),
            (step_keys, draws))

        raw_rewards = learner_rewards(rollout.task_reward, rollout.received_heuristic, heuristic_params)
        rewards, ret_stats = raw_rewards, runner.return_stats
        if config.norm_reward:
            ret_stats, rewards = scaled_rewards(ret_stats, raw_rewards, rollout.terminated, config.gamma)
            rewards = jnp.clip(rewards, -config.clip_reward, config.clip_reward)
        next_values = next_state_values(rollout.value, agent.apply(runner.agent, obs)[2], rollout.final_value,
                                        rollout.done)
        terminal = rollout.terminated if config.bootstrap_truncated else rollout.done
        advantages = gae_advantages(rewards, rollout.value, next_values, terminal.astype(jnp.float32),
                                    rollout.done, config.gamma, config.gae_lambda)
        batch = jax.tree.map(lambda x: x.reshape(config.batch_size, *x.shape[2:]),
                             (rollout.obs, rollout.action, rollout.log_prob, rollout.value, advantages,
                              advantages + rollout.value))
        epoch_keys = jax.random.split(jax.random.fold_in(shuffle_key, i), config.update_epochs)
        (agent_params, opt_state), losses = jax.lax.scan(lambda c, k: epoch(c, k, batch),
                                                         (runner.agent, runner.opt_state), epoch_keys)

        block = accumulated(runner.block, finished_return.sum(), rollout.done.sum(), config.batch_size,
                            raw_rewards, rollout, losses)
        runner = Runner(agent_params, opt_state, env_state, obs, obs_stats, ret_stats, episode_task_return,
                        updated_recent_path(runner.recent_path, path), block)
        return runner, None

    def at_evaluation(runner: Runner) -> tuple[dict, Runner]:
        """The training records since the last evaluation; the runner with its sums restarted."""
        block = runner.block
        entries = {"train/task_return": episode_task_returns(block), **block_averages(block)}
        if position is not None:
            entries["train/path"] = runner.recent_path
        return entries, runner._replace(block=empty_block())

    def policy_of(runner: Runner) -> dict:
        return {"agent": runner.agent, "obs_stats": runner.obs_stats}

    first_obs = prepared(config, obs_stats, raw_obs)
    recent_path = empty_recent_path(position, env.max_episode_steps)
    runner = Runner(agent_params, optimizer.init(agent_params), env_state, first_obs, obs_stats,
                    return_stats(num_envs), jnp.zeros(num_envs, jnp.float32), recent_path, empty_block())
    setup = Setup(config, task_env, heuristic, heuristic_params, act, position=position,
                  path_dtype=jnp.float16)
    schedule = Schedule(config.num_iterations, config.batch_size, config.eval_every)
    runner, best, _, evaluations = train_and_evaluate(setup, schedule, iteration, policy_of, runner, eval_key,
                                                      progress, at_evaluation)
    return {**evaluation_outputs(schedule, evaluations),
            **test_records(setup, best, test_key, config.test_episodes),
            **run_outputs(policy_of(runner), config.num_iterations * config.batch_size, best, eval_key)}
