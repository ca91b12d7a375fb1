"""DQN with the semantics of CleanRL's ``dqn.py``, as one pure, vmappable train function.

Per run: a replay buffer of the last ``buffer_size`` transitions; after every ``train_frequency``
environment steps past ``learning_starts``, one Adam step on the mean squared TD error over
``batch_size`` sampled transitions,

    (r' + gamma * max_a' Q_target(s', a') * (1 - terminated) - Q(s, a))^2

(a truncated s' still bootstraps); every ``target_network_frequency`` steps past
``learning_starts`` the target net becomes tau * Q + (1 - tau) * target, a hard copy at tau = 1.
The network is CleanRL's MLP, observation -> 120 -> 84 -> one value per action, ReLU between.
A Frozen Lake observation is its cell as a one-hot vector, whose product with the first layer's
kernel is one kernel row: the layer looks the row up (``OneHotDense``), the same function with the
same parameters and gradients without a 196-wide product. Vector observations (gymnax CartPole)
go in as they are. Steps count from 1; CleanRL counts from 0, so each of its updates sees one transition more.

r' is the task reward plus ``scale`` times the (possibly corrupted) heuristic term. With
``heuristic_at: collect`` (the paper's) r' is computed once, when the transition is collected,
and stored: a flipped term is replayed every time its transition is sampled. With ``replay`` the
buffer keeps the task reward and both env states, and the term is recomputed with a fresh
corruption draw every time the transition is sampled.

The budget is in episodes, as the paper's DQN runs (10,000): epsilon falls linearly over the
first ``exploration_fraction`` of the episodes (CleanRL: of its steps), and every ``eval_every``
episodes the run skeleton (``heurl.algos.skeleton``) plays ``eval_episodes`` episodes with the greedy
policy (ties broken at random) on the network's ``action_values``.

Runs of one vmapped program need different numbers of steps for their ``eval_every`` episodes, so
each evaluation block is a while loop over groups of ``train_frequency`` steps, each followed by
the update, that ends when every run has its episodes; a run whose block is done sits out the
remaining groups (it neither steps, stores nor updates). A run stops only at the end of a group,
which keeps its updates on its own multiples of ``train_frequency`` whatever the other runs do,
so a run's result does not depend on the batch it trains in; the steps of the group after the
block's last episode begin the next block's first one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Literal

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.custom_batching import custom_vmap

from heurl.algos.discrete_episodes import (POLICY_DRAWS, EpisodeBudget, epsilon_greedy_action, greedy_act,
                                          linear_schedule, training_records)
from heurl.algos.replay_buffer import ReplayBuffer, empty_buffer, insert, sample
from heurl.algos.skeleton import Policy, Schedule, Setup, evaluation_outputs, run_outputs, train_and_evaluate
from heurl.envs.core import Discrete, Environment, step_kept
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams, corrupt
from heurl.heuristics.corruption import corruption_draws
from heurl.heuristics.shaping import PotentialShaping
from heurl.hyperparameters import hyperparameters, param

HIDDEN = (120, 84)  # CleanRL's layer widths


@hyperparameters
class DQNConfig(EpisodeBudget):
    learning_rate: float = param(2.5e-4, within=(0.0, None), doc="Adam step size")
    gamma: float = param(0.99, within=(0.0, 1.0), doc="discount")
    tau: float = param(1.0, within=(0.0, 1.0), doc="target update rate; 1 copies the network")
    target_network_frequency: int = param(500, within=(1, None), doc="steps between target updates")
    buffer_size: int = param(10_000, within=(1, None), doc="transitions the replay buffer keeps")
    batch_size: int = param(128, within=(1, None), doc="transitions per gradient step")
    start_e: float = param(1.0, within=(0.0, 1.0), doc="exploration rate in the first episode")
    end_e: float = param(0.05, within=(0.0, 1.0), doc="exploration rate after the decay")
    # CleanRL: 0.5 of its steps. Here 0.1 of 10,000 episodes: 1,000 episodes (~100k steps) of decay, after
    # which DQN without a heuristic finds FL-A's diagonal within a few hundred episodes; decaying over
    # half the budget would add ~4,000 episodes at high epsilon, mostly 100-step walks, to every run.
    # The decay scales with ``episodes``: a shorter budget needs a larger fraction for the same schedule.
    exploration_fraction: float = param(0.1, within=(0.0, 1.0),
                                        doc="fraction of the episodes over which epsilon falls linearly")
    learning_starts: int = param(10_000, within=(0, None), doc="steps before the first gradient step")
    train_frequency: int = param(10, within=(1, None), doc="steps per gradient step")
    heuristic_at: Literal["collect", "replay"] = param(
        "collect", doc="collect: store the corrupted shaped reward; replay: redraw its corruption at each "
        "replay")

    def check(self) -> None:
        super().check()
        if self.target_network_frequency % self.train_frequency:
            raise ConfigError("target_network_frequency",
                              f"{self.target_network_frequency} is not a multiple of train_frequency = "
                              f"{self.train_frequency}", "update the target net at a multiple of train_frequency")


class OneHotDense(nn.Module):
    """``nn.Dense`` applied to the one-hot vector of ``index`` among ``n``, without building it.

    A one-hot vector times the kernel is one row of the kernel, so looking that row up gives the
    same values and gradients from the same parameters, at none of the cost of the n-wide product.
    """

    features: int
    n: int

    @nn.compact
    def __call__(self, index: jax.Array) -> jax.Array:
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (self.n, self.features))  # Dense's init
        bias = self.param("bias", nn.initializers.zeros_init(), (self.features,))
        return kernel[index] + bias


class QNetwork(nn.Module):
    """CleanRL's Q-network; a discrete observation (a Frozen Lake cell) is fed as its one-hot vector."""

    n_actions: int
    n_cells: int | None = None  # the number of discrete observations; None: observations are vectors

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        first = (nn.Dense(HIDDEN[0], name="hidden_0") if self.n_cells is None
                 else OneHotDense(HIDDEN[0], self.n_cells, name="hidden_0"))
        x = nn.relu(first(obs))
        x = nn.relu(nn.Dense(HIDDEN[1], name="hidden_1")(x))
        return nn.Dense(self.n_actions, name="q_values")(x)


@struct.dataclass
class Transition:
    obs: jax.Array
    action: jax.Array
    reward: jax.Array  # collect: r + scale * corrupted term; replay: the task reward alone
    next_obs: jax.Array  # the state reached, before any reset
    terminated: jax.Array
    state: Any = None  # the env states, kept for heuristic_at: replay
    next_state: Any = None


@struct.dataclass
class Learner:
    params: Any
    target_params: Any
    opt_state: Any


@struct.dataclass
class Rollout:
    obs: jax.Array
    env_state: Any
    steps: jax.Array  # environment steps taken
    episodes: jax.Array  # episodes completed
    totals: dict  # sums over the episode under way, as ``empty_totals()``


@struct.dataclass
class Run:
    """Everything one run carries from step to step."""

    learner: Learner
    buffer: ReplayBuffer
    rollout: Rollout
    records: dict  # per training episode, each of ``empty_totals()`` shaped [episodes]
    visits: jax.Array | None  # cells entered in this evaluation block; None for vector observations


@struct.dataclass
class Operands:
    """What a block's while loop reads and does not change; vmapped runs may differ in all of it."""

    config: DQNConfig
    heuristic_params: HeuristicParams
    key: jax.Array  # the run's stream for acting, corrupting and sampling
    episodes_due: jax.Array  # episodes completed when the block ends


@dataclass(frozen=True)
class Task:
    """What runs learn on: the environment, its heuristic and the network that fits them."""

    env: Environment
    heuristic: PotentialShaping
    network: QNetwork

    @classmethod
    def of(cls, env: Environment, heuristic: PotentialShaping) -> Task:
        return cls(env, heuristic, q_network(env))

    @property
    def n_cells(self) -> int | None:
        return self.network.n_cells


def empty_totals() -> dict:
    """The sums over an episode that the training records keep, before its first step."""
    return dict(task_return=jnp.float32(0.0), received_heuristic=jnp.float32(0.0), true_heuristic=jnp.float32(0.0),
                length=jnp.int32(0), flips=jnp.int32(0), success=jnp.bool_(False))


def linear_epsilon(config: DQNConfig, episode: jax.Array) -> jax.Array:
    return linear_schedule(config.start_e, config.end_e, config.exploration_fraction, config.episodes, episode)


def adam(config: DQNConfig) -> optax.GradientTransformation:
    return optax.adam(config.learning_rate)


def td_loss(network: QNetwork, params, target_params, batch: Transition, reward: jax.Array,
            gamma: jax.Array) -> jax.Array:
    """Mean squared TD error of ``batch``, the target from the max over the target net's values."""
    target_max = network.apply(target_params, batch.next_obs).max(-1)
    td_target = reward + gamma * target_max * (1.0 - batch.terminated)
    q_taken = jnp.take_along_axis(network.apply(params, batch.obs), batch.action[:, None], -1)[:, 0]
    return jnp.mean((jax.lax.stop_gradient(td_target) - q_taken) ** 2)


def replayed_reward(heuristic: PotentialShaping, heuristic_params: HeuristicParams, batch: Transition,
                    draws: jax.Array) -> jax.Array:
    """The task reward plus the heuristic term of each sampled transition, corrupted afresh."""
    term = jax.vmap(lambda s, n, t: heuristic.term(heuristic_params, s, n, t))(batch.state, batch.next_state,
                                                                               batch.terminated)
    received, _ = jax.vmap(corrupt, in_axes=(0, 0, None))(draws, term, heuristic_params)
    return batch.reward + heuristic_params.scale * received


def while_loop_masked(cond_fun, body_fun, operands, carry):
    """``lax.while_loop`` for a loop whose trip count differs between vmapped runs.

    ``body_fun(operands, carry, active)`` must return ``carry`` unchanged where ``active`` is
    False; alone this is a plain while loop with ``active`` True. Under ``vmap``, JAX's own rule
    keeps finished runs unchanged by selecting between the old and the new value of every carried
    array after each iteration, which copies every run's replay buffer each time (4 ms per
    iteration at 90 runs, against 0.06 ms when the body masks the one slot it writes); here the
    loop runs while any run is unfinished and each run's own condition reaches the body as
    ``active``. ``custom_vmap`` refuses batched values that the functions close over, so whatever
    may be batched must come in through ``operands`` or ``carry``.
    """

    @custom_vmap
    def loop(operands, carry):
        return jax.lax.while_loop(functools.partial(cond_fun, operands),
                                  lambda c: body_fun(operands, c, jnp.bool_(True)), carry)

    @loop.def_vmap
    def loop_over_runs(axis_size, in_batched, operands, carry):
        operand_axes = jax.tree.map(lambda batched: 0 if batched else None, in_batched[0])
        carry = jax.tree.map(lambda x, batched: x if batched else jnp.broadcast_to(x, (axis_size, *jnp.shape(x))),
                             carry, in_batched[1])
        unfinished = jax.vmap(cond_fun, in_axes=(operand_axes, 0))
        body = jax.vmap(body_fun, in_axes=(operand_axes, 0, 0))
        out = while_loop_masked(lambda ops, c: unfinished(ops, c).any(),
                                lambda ops, c, active: body(ops, c, active & unfinished(ops, c)), operands, carry)
        return out, jax.tree.map(lambda _: True, out)

    return loop(operands, carry)


def initial_run(task: Task, config: DQNConfig, key: jax.Array) -> Run:
    """A fresh network (and its copy as the target), an empty buffer and the first episode's start."""
    reset_key, network_key = jax.random.split(key)
    obs, env_state = task.env.reset(reset_key)
    q_params = task.network.init(network_key, obs)
    example = Transition(obs, jnp.int32(0), jnp.float32(0.0), obs, jnp.bool_(False))
    if config.heuristic_at == "replay":
        example = example.replace(state=env_state, next_state=env_state)
    return Run(learner=Learner(q_params, q_params, adam(config).init(q_params)),
               buffer=empty_buffer(example, config.buffer_size),
               rollout=Rollout(obs, env_state, jnp.int32(0), jnp.int32(0), empty_totals()),
               records={name: jnp.zeros(config.episodes, value.dtype) for name, value in empty_totals().items()},
               visits=None if task.n_cells is None else jnp.zeros(task.n_cells, jnp.int32).at[obs].add(1))


def env_step(task: Task, config: DQNConfig, heuristic_params: HeuristicParams, q_params,
             active: jax.Array, run: Run, xs) -> tuple[Run, None]:
    """One epsilon-greedy step; the transition goes into the buffer, an ended episode into the records."""
    policy_draws, key, corruption = xs
    rollout = run.rollout
    step_key, reset_key = jax.random.split(key)
    action = epsilon_greedy_action(policy_draws, task.network.apply(q_params, rollout.obs),
                                   linear_epsilon(config, rollout.episodes))
    # env.step rather than step_autoreset: whether the episode succeeded is in the step's info.
    next_obs, next_state, reward, terminated, truncated, info = step_kept(task.env, active, step_key,
                                                                          rollout.env_state, action)
    true_term = task.heuristic.term(heuristic_params, rollout.env_state, next_state, terminated)
    received, flipped = corrupt(corruption, true_term, heuristic_params)
    if config.heuristic_at == "collect":
        learner_reward = reward + heuristic_params.scale * received
        transition = Transition(rollout.obs, action, learner_reward, next_obs, terminated)
    else:
        transition = Transition(rollout.obs, action, reward, next_obs, terminated, rollout.env_state, next_state)

    t = rollout.totals
    totals = dict(task_return=t["task_return"] + reward, received_heuristic=t["received_heuristic"] + received,
                  true_heuristic=t["true_heuristic"] + true_term, length=t["length"] + 1,
                  flips=t["flips"] + flipped, success=t["success"] | info["success"])
    done = terminated | truncated
    ended = active & done
    slot = jnp.where(ended, rollout.episodes, config.episodes)  # past the end: not written
    reset_obs, reset_state = task.env.reset(reset_key)
    visits = run.visits
    if visits is not None:
        visits = visits.at[next_obs].add(active).at[reset_obs].add(ended)
    stepped = Rollout(jnp.where(done, reset_obs, next_obs),
                      jax.tree.map(lambda r, n: jnp.where(done, r, n), reset_state, next_state),
                      rollout.steps + 1, rollout.episodes + done,
                      jax.tree.map(lambda x: jnp.where(done, jnp.zeros_like(x), x), totals))
    return run.replace(
        buffer=insert(run.buffer, transition, active),
        rollout=jax.tree.map(lambda new, old: jnp.where(active, new, old), stepped, rollout),
        records={name: column.at[slot].set(totals[name], mode="drop") for name, column in run.records.items()},
        visits=visits), None


def gradient_step(task: Task, operands: Operands, run: Run, keys, due: jax.Array) -> Learner:
    """One Adam step on a sampled batch and the target update if one is due; the learner as it was
    where ``due`` is False."""
    config, heuristic_params = operands.config, operands.heuristic_params
    learner, steps = run.learner, run.rollout.steps
    sample_key, replay_key = keys
    batch = sample(run.buffer, sample_key, config.batch_size)
    reward = batch.reward
    if config.heuristic_at == "replay":
        draws = corruption_draws(replay_key, (config.batch_size,))
        reward = replayed_reward(task.heuristic, heuristic_params, batch, draws)
    grads = jax.grad(td_loss, argnums=1)(task.network, learner.params, learner.target_params, batch, reward,
                                        config.gamma)
    updates, opt_state = adam(config).update(grads, learner.opt_state)
    q_params = optax.apply_updates(learner.params, updates)
    retarget = due & (steps % config.target_network_frequency == 0)
    keep_unless = lambda due, new, old: jax.tree.map(lambda n, o: jnp.where(due, n, o), new, old)  # noqa: E731
    soft_copy = jax.tree.map(lambda q, t: config.tau * q + (1.0 - config.tau) * t, q_params, learner.target_params)
    return Learner(keep_unless(due, q_params, learner.params), keep_unless(retarget, soft_copy, learner.target_params),
                   keep_unless(due, opt_state, learner.opt_state))


def train_group(task: Task, operands: Operands, run: Run, active: jax.Array) -> Run:
    """``train_frequency`` environment steps, then the gradient step and target update that are due.

    Where ``active`` is False the run is returned as it was: nothing stepped, stored or learned.
    """
    config, heuristic_params = operands.config, operands.heuristic_params
    group = config.train_frequency
    policy_key, env_key, corruption_key, *learn_keys = jax.random.split(
        jax.random.fold_in(operands.key, run.rollout.steps // group), 5)
    xs = (jax.random.uniform(policy_key, (group, POLICY_DRAWS)), jax.random.split(env_key, group),
          corruption_draws(corruption_key, (group,)))
    step = functools.partial(env_step, task, config, heuristic_params, run.learner.params, active)
    run, _ = jax.lax.scan(step, run, xs)

    # A while loop that runs at most once is a cond; under vmap a cond computes the update for every
    # run, due or not, while this loop skips it when no run is due (the first learning_starts steps).
    def learn(operands, carry, due):
        run, keys, _ = carry
        return run.replace(learner=gradient_step(task, operands, run, keys, due)), keys, jnp.bool_(False)

    due = active & (run.rollout.steps > config.learning_starts)
    run, *_ = while_loop_masked(lambda _, carry: carry[2], learn, operands, (run, learn_keys, due))
    return run


def q_network(env: Environment) -> QNetwork:
    """The network of a run on ``env``: one-hot cells for ``Discrete`` observations, else vectors."""
    return QNetwork(env.action_space.n, env.observation_space.n if isinstance(env.observation_space, Discrete)
                    else None)


def action_values(policy: Policy, obs) -> jax.Array:
    """The network's value of each action at ``obs``: what the greedy policy acts on."""
    return q_network(policy.env).apply(policy.params, obs)


def train(config: DQNConfig, env: Environment, heuristic: PotentialShaping, heuristic_params: HeuristicParams,
          key: jax.Array, progress=None) -> dict[str, jax.Array]:
    """Train one agent in the run skeleton; return its evaluation and training records as arrays.

    Also ``train/steps``, the environment steps each block took, for discrete observations
    ``final/q_values``, the trained network's values of every cell, and the final and best networks.
    """
    task = Task.of(env, heuristic)
    blocks = config.episodes // config.eval_every
    init_key, agent_key, eval_key = jax.random.split(key, 3)
    first = initial_run(task, config, init_key)

    def block_unfinished(operands: Operands, run: Run) -> jax.Array:
        return run.rollout.episodes < operands.episodes_due

    def train_block(run, block):
        operands = Operands(config, heuristic_params, agent_key, (block + 1) * config.eval_every)
        steps_before = run.rollout.steps
        run = while_loop_masked(block_unfinished, functools.partial(train_group, task), operands, run)
        visits = run.visits
        if visits is not None:  # the next block counts afresh
            run = run.replace(visits=jnp.zeros_like(visits))
        return run, (visits, run.rollout.steps - steps_before)

    setup = Setup(config, env, heuristic, heuristic_params, greedy_act(action_values), action_values)
    schedule = Schedule(blocks, config.eval_every, config.eval_every)
    run, best, (train_visits, steps), evaluations = train_and_evaluate(
        setup, schedule, train_block, lambda run: run.learner.params, first, eval_key, progress)
    train_totals = {name: column.reshape(blocks, config.eval_every) for name, column in run.records.items()}
    out = {**evaluation_outputs(schedule, evaluations), **training_records(train_visits, train_totals),
           "train/steps": steps}
    if task.n_cells is not None:
        out["final/q_values"] = task.network.apply(run.learner.params, jnp.arange(task.n_cells))
    out.update(run_outputs(run.learner.params, config.episodes, best, eval_key))
    return {name: value for name, value in out.items() if value is not None}  # no visits of vector observations
