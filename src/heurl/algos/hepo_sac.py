"""HEPO for SAC, an extension: no public reference exists, so every choice below is this project's.

HEPO's problem (``heurl.algos.hepo``): maximize J(pi) + H(pi) subject to J(pi) >= J(pi_H), where pi_H is
trained on the heuristic reward H alone at the same time, with the Lagrangian (1 + alpha) J(pi) + H(pi)
- alpha J(pi_H). Here both policies are CleanRL SAC agents (``heurl.algos.sac``: the same networks,
losses, temperature tuning and delays) whose twin soft Q-networks have one head per reward stream,
stream 0 the task reward r and stream 1 the heuristic reward h = scale * F' (the study's possibly
corrupted term):

* Collection: two environments step together, environment 0 driven by pi and environment 1 by pi_H
  (HEPO's split of the environments into halves); both transitions go into one shared replay buffer,
  which holds the task reward and the received heuristic term apart. ``total_timesteps``,
  ``learning_starts``, ``buffer_size`` and ``eval_every`` count the steps of both environments.
* Learning: each agent takes SAC's update count, one gradient step per environment step after
  ``learning_starts``, so two per iteration (the two environments step together), each on a minibatch
  of its own drawn from the shared buffer (SAC is off-policy, so samples of either behaviour need no
  importance weight); SAC's actor delay counts environment steps as in ``sac.train``. Each stream's
  soft Q target carries the agent's entropy term, so weights summing to 1 give the soft Q of the
  weighted reward; pi's actor maximizes ((1 + alpha) Q_J + Q_H) / (2 + alpha) (``lagrange_form:
  paper``) or (alpha Q_J + Q_H) / (alpha + 1) (``official_v2``) of its normalized heads, pi_H its raw
  Q_H alone (plain SAC on H).
* Normalized heads (``head_weights``), the counterpart of HEPO-PPO's per-stream advantage
  normalization: before each update pi's two soft-Q heads are divided by their standard deviation
  over its minibatch, at actions drawn from pi (a constant of the actor's gradient, as PPO's batch
  std is), and the weights rescaled by w . sigma so the mix keeps the raw mix's overall size beside
  the entropy term. Without it the heads' scales decide the mix: on Point Maze the region heuristic's
  soft Q is about a hundred times the sparse task's, so (1 + alpha) barely moves pi. The mean is left
  in: it does not depend on the action, so it leaves the actor's gradient unchanged. pi_H, with one
  head, is left raw so that it stays SAC on H.
* The multiplier: every ``lagrange_every`` environment steps once learning has started, alpha takes
  HEPO's projected Adam step (step size ``lagrange_lr``) on clip(g), with g the mean task return of
  the episodes pi finished since the last step minus that of pi_H's, counting only episodes that end
  after ``learning_starts`` (before it both act at random, and the gap is noise); where either
  finished none, the window runs on. Episode returns estimate J directly; the critics' values would
  too, but they carry each agent's own entropy bonus.

Records are SAC's for pi, which is the policy delivered, plus ``train/ref_task_return`` (pi_H's
training episodes), ``train/alpha`` (the multiplier; SAC's temperature is ``train/temperature``),
``train/ref_share`` (0.5: pi_H collects half the steps) and ``train/updates`` (pi's gradient steps
so far, read off its critic's optimizer).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import optax

from heurl.algos import replay_buffer as replay
from heurl.algos.hepo import adam_alpha_step
from heurl.algos.sac import (SACConfig, block_outputs, empty_replay, initial_agent, networks_for,
                             policy_params, run_records, sampled_batch, transition, update)
from heurl.algos.sac import act as sac_act
from heurl.algos.sac import value as sac_value
from heurl.algos.skeleton import Policy, Schedule, Setup, path_position, run_outputs, train_and_evaluate
from heurl.envs.core import Environment, step_autoreset
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams, corrupt
from heurl.heuristics.corruption import corruption_draws
from heurl.hyperparameters import hyperparameters, param

POLICIES = 2  # pi, then pi_H; environment k follows policy k


@hyperparameters
class HEPOSACConfig(SACConfig):
    lagrange_form: Literal["paper", "official_v2"] = param(
        "paper", doc="paper: (1 + alpha) Q_J + Q_H; official_v2: alpha Q_J + Q_H (both alpha >= 0)")
    lagrange_init: float = param(0.0, within=(0.0, None), doc="the multiplier alpha at the start")
    lagrange_lr: float = param(0.01, within=(0.0, None), doc="Adam's step size for alpha (about its change per step)")
    lagrange_grad_clip: float = param(1.0, within=(0.0, None), doc="clip of alpha's gradient estimate")
    lagrange_every: int = param(1_000, within=(2, None), doc="environment steps between steps of alpha")

    def check(self) -> None:
        super().check()
        for name in ("eval_every", "lagrange_every"):
            if getattr(self, name) % POLICIES:
                raise ConfigError(name, f"{getattr(self, name)} is odd, and the two environments step together",
                                  "use an even number of environment steps")


def stream_weights(config: HEPOSACConfig, alpha) -> jax.Array:
    """``[policies, 2]``: each actor's weights of the task and heuristic soft Q-values, summing to 1."""
    task = 1.0 + alpha if config.lagrange_form == "paper" else alpha
    pi = jnp.stack([task, jnp.float32(1.0)]) / (task + 1.0)
    return jnp.stack([pi, jnp.array([0.0, 1.0], jnp.float32)])


def head_weights(weights, q, normalize) -> jax.Array:
    """The weights of the soft-Q heads ``q`` ``[batch, 2]`` in the actor's objective: where ``normalize``,
    each head divided by its standard deviation over the batch, scaled by w . sigma so the mix keeps
    the raw mix's size; else ``weights`` as they are."""
    sigma = jax.lax.stop_gradient(q.std(0)) + 1e-6
    return jnp.where(normalize, weights / sigma * (weights @ sigma), weights)


class Window(NamedTuple):
    """The task returns and the number of the episodes each policy finished since alpha last stepped."""

    returns: jax.Array  # [policies]
    episodes: jax.Array  # [policies]


class Multiplier(NamedTuple):
    alpha: jax.Array
    opt_state: optax.OptState  # Adam's, as HEPO's (``hepo.adam_alpha_step``)


def lagrange_step(config: HEPOSACConfig, multiplier: Multiplier, window: Window, due) -> tuple[Multiplier, Window]:
    """Where ``due`` and both policies finished episodes in ``window``: alpha after its projected step on
    J(pi) - J(pi_H), estimated by their mean episode task returns, and an empty window; else both as they are."""
    measured = due & jnp.all(window.episodes > 0)
    mean_return = window.returns / jnp.maximum(window.episodes, 1)
    stepped = Multiplier(*adam_alpha_step(multiplier.alpha, multiplier.opt_state, mean_return[0] - mean_return[1],
                                          config.lagrange_lr, config.lagrange_grad_clip))
    keep = lambda new, old: jax.tree.map(lambda n, o: jnp.where(measured, n, o), new, old)  # noqa: E731
    return keep(stepped, multiplier), keep(jax.tree.map(jnp.zeros_like, window), window)


def initial_multiplier(config: HEPOSACConfig) -> Multiplier:
    alpha = jnp.float32(config.lagrange_init)
    return Multiplier(alpha, optax.adam(config.lagrange_lr).init(alpha))


def value(policy: Policy, obs) -> jax.Array:
    """pi's V(s) for the task reward: its smaller twin's task stream at the mean action."""
    return sac_value(policy, obs, streams=2)


def train(config: HEPOSACConfig, env: Environment, heuristic, heuristic_params: HeuristicParams,
          key: jax.Array, progress=None) -> dict[str, jax.Array]:
    """Train pi and pi_H in the run skeleton; return pi's evaluation, training and test records as arrays
    (``sac.train``'s)."""
    nets = networks_for(env, streams=2)
    init_key, reset_key, train_key, eval_key, test_key = jax.random.split(key, 5)
    obs, env_state = jax.vmap(env.reset)(jax.random.split(reset_key, POLICIES))
    agents = jax.vmap(lambda k: initial_agent(config, nets, jax.tree.map(lambda x: x[0], obs), k))(
        jax.random.split(init_key, POLICIES))
    position = path_position(env_state)
    buffer = empty_replay(config, env, nets, jax.tree.map(lambda x: x[0], obs), jax.tree.map(lambda x: x[0], env_state))
    period = config.lagrange_every // POLICIES  # in iterations, each a step of both environments

    @jax.custom_batching.sequential_vmap  # one agent (and run) at a time, as sac.train
    def learn(config, agent, batch, key, step, weights, normalize):
        features = nets.features(agent.critic["encoder"], batch.obs)
        action, _ = nets.sample(agent.actor, features, jax.random.normal(key, batch.action.shape))
        q = nets.q_values(agent.critic["q"], features, action).min(0)
        return update(config, nets, agent, batch, jax.random.fold_in(key, 1), step,
                      head_weights(weights, q, normalize))

    def act(agent, obs, noise):
        return nets.sample(agent.actor, nets.features(agent.critic["encoder"], obs), noise)[0]

    def env_step(carry, iteration):
        agents, buffer, env_state, obs, episode_return, multiplier, window = carry
        random_key, noise_key, env_key, draw_key, batch_key, update_key = jax.random.split(
            jax.random.fold_in(train_key, iteration), 6)
        steps = POLICIES * iteration  # environment steps before this one
        shape = (POLICIES, *nets.action_scale.shape)
        random_action = nets.action_bias + nets.action_scale * jax.random.uniform(random_key, shape, minval=-1.0)
        action = jnp.where(steps < config.learning_starts, random_action,
                           jax.vmap(act)(agents, obs, jax.random.normal(noise_key, shape)))
        out = jax.vmap(lambda k, s, a: step_autoreset(env, k, s, a))(
            jax.random.split(env_key, POLICIES), env_state, action)
        true_term = jax.vmap(heuristic.term, (None, 0, 0, 0))(heuristic_params, env_state, out.next_state,
                                                              out.terminated)
        received, flipped = jax.vmap(corrupt, (0, 0, None))(corruption_draws(draw_key, (POLICIES,)), true_term,
                                                            heuristic_params)
        stored = jax.vmap(lambda s, o, a, step, f: transition(config, nets, s, o, a, step, f))(
            env_state, obs, action, out, received)
        for k in range(POLICIES):
            buffer = replay.insert(buffer, jax.tree.map(lambda x: x[k], stored), True)

        def learned(agents, k):
            """Each agent's update for the environment step ``steps + k``, on a minibatch of its own."""
            batch_keys = jax.random.split(jax.random.fold_in(batch_key, k), POLICIES)

            def sample(key):
                batch, term = sampled_batch(config, env, heuristic, heuristic_params, nets, buffer, key)
                return batch._replace(reward=jnp.stack([batch.reward, heuristic_params.scale * term], -1))

            batches = jax.vmap(sample)(batch_keys)
            return jax.vmap(learn, in_axes=(None, 0, 0, 0, None, 0, 0))(
                config, agents, batches, jax.random.split(jax.random.fold_in(update_key, k), POLICIES), steps + k,
                stream_weights(config, multiplier.alpha), jnp.array([True, False]))

        for k in range(POLICIES):  # SAC's one update per environment step, for each agent
            agents = jax.lax.cond(steps + k > config.learning_starts, lambda a, k=k: learned(a, k), lambda a: a,
                                  agents)

        episode_return = episode_return + out.reward
        done = out.terminated | out.truncated
        learning = steps >= config.learning_starts  # before, both act at random: their gap is noise
        counted = done & learning
        window = Window(window.returns + jnp.where(counted, episode_return, 0.0), window.episodes + counted)
        multiplier, window = lagrange_step(config, multiplier, window, learning & ((iteration + 1) % period == 0))
        trace = dict(done=done, episode_return=episode_return, received=received, true_term=true_term,
                     flipped=flipped)
        if position is not None:
            trace["position"] = position(out.next_state)[0]
        carry = (agents, buffer, out.state, out.obs, jnp.where(done, 0.0, episode_return), multiplier, window)
        return carry, trace

    def train_block(learning, block):
        per_block = config.eval_every // POLICIES
        learning, trace = jax.lax.scan(env_step, learning, block * per_block + jnp.arange(per_block))
        pi = pi_of(learning[0])
        records = {**block_records(trace, learning[5].alpha, pi.log_alpha),
                   "train/updates": pi.critic_opt[0].count}  # pi's critic steps so far, read off Adam
        return learning, block_outputs(env, trace, records)

    def pi_of(agents):
        return jax.tree.map(lambda x: x[0], agents)

    window = Window(jnp.zeros(POLICIES), jnp.zeros(POLICIES, jnp.int32))
    setup = Setup(config, env, heuristic, heuristic_params, sac_act, position=position)
    schedule = Schedule(config.total_timesteps // config.eval_every, config.eval_every, config.eval_every)
    (agents, *_), best, blocks, evaluations = train_and_evaluate(
        setup, schedule, train_block, lambda learning: policy_params(pi_of(learning[0])),
        (agents, buffer, env_state, obs, jnp.zeros(POLICIES), initial_multiplier(config), window), eval_key,
        progress)
    return {**run_records(setup, schedule, best, blocks, evaluations, test_key),
            **run_outputs(policy_params(pi_of(agents)), config.total_timesteps, best, eval_key)}


def block_records(trace: dict, alpha: jax.Array, log_temperature: jax.Array) -> dict[str, jax.Array]:
    """What one evaluation block did: ``trace`` holds ``[steps, policies]`` arrays."""
    finished = trace["done"].sum(0)
    returns = jnp.where(trace["done"], trace["episode_return"], 0.0).sum(0)
    mean_return = jnp.where(finished > 0, returns / jnp.maximum(finished, 1), jnp.nan)
    return {
        "train/task_return": mean_return[0],
        "train/ref_task_return": mean_return[1],
        "train/ref_share": jnp.float32(1.0 / POLICIES),
        "train/received_heuristic": trace["received"].mean(),
        "train/true_heuristic": trace["true_term"].mean(),
        "train/flip_rate": trace["flipped"].mean(),
        "train/episodes": finished.sum(),
        "train/alpha": alpha,
        "train/temperature": jnp.exp(log_temperature),
    }
