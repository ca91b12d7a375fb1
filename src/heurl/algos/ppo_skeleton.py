"""The skeleton that PPO (``heurl.algos.ppo``) and HEPO's trainer (``heurl.algos.hepo``) share around
their rollouts and updates, as pure functions: when the run evaluates, what the networks see, the
optimizer, the training block of records, the best checkpoint, and the run's outputs.

A trainer brings its own ``Runner`` (a NamedTuple with at least ``best``, ``records`` and ``block``
fields) and its own ``evaluated(runner, i) -> (entries, best)``; everything here is the same for both.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from heurl.algos.normalization import RunningMeanStd, normalized, observation_step, running_mean_std, updated
from heurl.algos.policy_episodes import evaluate
from heurl.algos.records import evaluation_records
from heurl.algos.trained_policy import policy_outputs
from heurl.envs.core import AutoResetStep
from heurl.envs.point_maze import MapObservation
from heurl.study import progress

if TYPE_CHECKING:
    from heurl.algos.ppo import PPOConfig

PATH_EPISODES = 3  # evaluation episodes per checkpoint whose paths are kept
LOSS_NAMES = ("policy_loss", "value_loss", "entropy", "approx_kl", "clipfrac")


# --- When the run evaluates --------------------------------------------------------------------------

def evaluation_iterations(config: PPOConfig) -> np.ndarray:
    """Iterations (1-based) after which an evaluation runs: the first to reach each multiple of eval_every."""
    steps = np.arange(1, config.num_iterations + 1) * config.batch_size
    reached = steps // config.eval_every > (steps - config.batch_size) // config.eval_every
    return np.flatnonzero(reached) + 1


class EvaluationSchedule(NamedTuple):
    iterations: np.ndarray  # 1-based: evaluation_iterations
    is_evaluation: jax.Array  # [num_iterations], by 0-based iteration
    checkpoint_of: jax.Array  # [num_iterations]: the latest evaluation's index at each iteration


def evaluation_schedule(config: PPOConfig) -> EvaluationSchedule:
    iterations = evaluation_iterations(config)
    is_evaluation = np.zeros(config.num_iterations, bool)
    is_evaluation[iterations - 1] = True
    checkpoint_of = np.cumsum(is_evaluation) - 1
    return EvaluationSchedule(iterations, jnp.asarray(is_evaluation), jnp.asarray(checkpoint_of))


# --- What the networks see ---------------------------------------------------------------------------

def vector_of(obs):
    return obs.vector if isinstance(obs, MapObservation) else obs


def with_vector(obs, vector):
    return obs._replace(vector=vector) if isinstance(obs, MapObservation) else vector


def with_clipped_vector(config: PPOConfig, obs, vector):
    return with_vector(obs, jnp.clip(vector, -config.clip_obs, config.clip_obs))


def prepared(config: PPOConfig, obs_stats: RunningMeanStd, obs):
    """What the networks see: the vector part normalized and clipped (if norm_obs)."""
    return with_clipped_vector(config, obs, normalized(obs_stats, vector_of(obs))) if config.norm_obs else obs


def first_obs_stats(raw_obs) -> RunningMeanStd:
    """The observation statistics of the first observations of a run's environments."""
    return updated(running_mean_std(vector_of(raw_obs).shape[1:]), vector_of(raw_obs))


def prepared_step(config: PPOConfig, obs_stats: RunningMeanStd, out: AutoResetStep,
                  done) -> tuple[RunningMeanStd, object, object]:
    """``(obs_stats, final_obs, next_obs)``: a step's true final and next (reset where ``done``)
    observations as the networks see them, and the statistics updated by them (if norm_obs)."""
    final_obs, next_obs = out.next_obs, out.obs
    if config.norm_obs:
        obs_stats, final_vector, next_vector = observation_step(obs_stats, vector_of(final_obs),
                                                                vector_of(next_obs), done)
        final_obs = with_clipped_vector(config, final_obs, final_vector)
        next_obs = with_clipped_vector(config, next_obs, next_vector)
    return obs_stats, final_obs, next_obs


def path_position(env_state) -> Callable | None:
    """Where an environment's state is, for trajectory plots (Point Maze's ball); None elsewhere."""
    return (lambda s: s.ball_xy) if hasattr(env_state, "ball_xy") else None


def empty_recent_path(position: Callable | None, max_episode_steps: int) -> jax.Array | None:
    """The buffer of environment 0's latest training positions (None where the task has no position)."""
    return None if position is None else jnp.zeros((max_episode_steps, 2), jnp.float16)


def updated_recent_path(recent_path: jax.Array | None, path: jax.Array | None) -> jax.Array | None:
    """The buffer with this iteration's positions ``[steps, 2]`` appended, keeping the latest."""
    if recent_path is None:
        return None
    return jnp.concatenate([recent_path, path.astype(recent_path.dtype)])[-recent_path.shape[0]:]


def acting_policy(config: PPOConfig, agent, distribution) -> Callable:
    """``policy(agent_params, obs_stats, deterministic) -> act(key, obs)``: the mean action where
    ``deterministic`` (which may be traced), else a sample, as the environment executes it."""
    def policy(agent_params, obs_stats, deterministic):
        def act(key, obs):
            head, log_std, _ = agent.apply(agent_params, prepared(config, obs_stats, obs))
            action = jnp.where(deterministic, distribution.mode(head, log_std),
                               distribution.sample(key, head, log_std))
            return distribution.executed(action)
        return act
    return policy


# --- The optimizer -----------------------------------------------------------------------------------

def annealed_adam(config: PPOConfig) -> optax.GradientTransformation:
    """CleanRL's: Adam (eps 1e-5) on gradients clipped to max_grad_norm, its learning rate annealed
    linearly to 0 over the iterations (if anneal_lr)."""
    updates_per_iteration = config.update_epochs * config.num_minibatches

    def learning_rate(count):
        if not config.anneal_lr:
            return config.learning_rate
        return config.learning_rate * (1.0 - (count // updates_per_iteration) / config.num_iterations)

    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(learning_rate, eps=1e-5))


# --- Training records between evaluations ------------------------------------------------------------

class Block(NamedTuple):
    """Training sums since the last evaluation; the first three per policy (scalars for PPO's one)."""

    finished_return: jax.Array  # task return of the episodes each policy finished
    episodes: jax.Array
    steps: jax.Array
    learner_reward: jax.Array
    received_heuristic: jax.Array
    true_heuristic: jax.Array
    flips: jax.Array
    updates: jax.Array
    losses: dict


def empty_block(policies_shape: tuple = ()) -> Block:
    zero = jnp.float32(0.0)
    count = jnp.zeros(policies_shape, jnp.int32)
    return Block(jnp.zeros(policies_shape), count, count, zero, zero, zero, jnp.int32(0), jnp.int32(0),
                 {k: zero for k in LOSS_NAMES})


def accumulated(block: Block, finished_return, episodes, steps, learner_rewards, rollout,
                losses: dict) -> Block:
    """``block`` after one more iteration: per policy, the task return of the episodes it finished, their
    number and its steps; the rollout's learner rewards, heuristic terms and flips summed; the mean of
    each of ``losses`` (over its epochs and minibatches)."""
    return Block(
        finished_return=block.finished_return + finished_return,
        episodes=block.episodes + episodes,
        steps=block.steps + steps,
        learner_reward=block.learner_reward + learner_rewards.sum(),
        received_heuristic=block.received_heuristic + rollout.received_heuristic.sum(),
        true_heuristic=block.true_heuristic + rollout.true_heuristic.sum(),
        flips=block.flips + rollout.flipped.sum(),
        updates=block.updates + 1,
        losses={k: block.losses[k] + losses[k].mean() for k in LOSS_NAMES})


def episode_task_returns(block: Block) -> jax.Array:
    """Each policy's mean task return of its finished episodes; NaN where it finished none."""
    return jnp.where(block.episodes > 0, block.finished_return / jnp.maximum(block.episodes, 1), jnp.nan)


def block_averages(block: Block) -> dict:
    """The block's records beyond the episodes' task return: its episodes, per-step means, mean losses."""
    steps = block.steps.sum().astype(jnp.float32)
    return {
        "train/episodes": block.episodes.sum(),
        "train/learner_reward": block.learner_reward / steps,
        "train/received_heuristic": block.received_heuristic / steps,
        "train/true_heuristic": block.true_heuristic / steps,
        "train/flip_rate": block.flips / steps,
        **{f"losses/{k}": v / block.updates for k, v in block.losses.items()},
    }


# --- Evaluations and the best checkpoint -------------------------------------------------------------

class Checkpoint(NamedTuple):
    agent: dict
    obs_stats: RunningMeanStd
    success: jax.Array
    shaped_return: jax.Array
    x: jax.Array


def no_checkpoint(agent, obs_stats: RunningMeanStd) -> Checkpoint:
    """The best checkpoint before the first evaluation, which any evaluation beats."""
    return Checkpoint(agent, obs_stats, jnp.float32(-1.0), jnp.float32(-jnp.inf), jnp.int32(0))


def best_checkpoint(best: Checkpoint, agent, obs_stats: RunningMeanStd, totals: dict, x) -> Checkpoint:
    """The better of ``best`` and the parameters ``totals`` evaluated: the higher success rate, ties
    broken by the error-free shaped return."""
    success = totals["success"].mean()
    shaped_return = (totals["task_return"] + totals["true_heuristic"]).mean()
    better = (success > best.success) | ((success == best.success) & (shaped_return > best.shaped_return))
    return jax.tree.map(lambda new, old: jnp.where(better, new, old),
                        Checkpoint(agent, obs_stats, success, shaped_return, x), best)


def record_buffers(evaluated: Callable, runner, schedule: EvaluationSchedule) -> dict:
    """Zeroed ``[checkpoints, ...]`` buffers for the entries ``evaluated(runner, i)`` records."""
    entry_shapes = jax.eval_shape(lambda r: evaluated(r, 0)[0], runner)
    return jax.tree.map(lambda s: jnp.zeros((len(schedule.iterations), *s.shape), s.dtype), entry_shapes)


def after_evaluation(config: PPOConfig, schedule: EvaluationSchedule, evaluated: Callable, runner, i,
                     fresh_block: Block):
    """The runner after iteration ``i``; where an evaluation is due, ``evaluated(runner, i)``'s entries
    are written at its checkpoint, its best checkpoint kept and the training block restarted."""
    def evaluation(runner, i):
        entries, best = evaluated(runner, i)
        k = schedule.checkpoint_of[i]
        progress.advance(config.batch_size * jnp.diff(jnp.asarray(schedule.iterations), prepend=0)[k])
        records = jax.tree.map(lambda buffer, entry: buffer.at[k].set(entry), runner.records, entries)
        return runner._replace(best=best, records=records, block=fresh_block)

    return jax.lax.cond(schedule.is_evaluation[i], evaluation, lambda r, i: r, runner, i)


# --- The run's outputs -------------------------------------------------------------------------------

def trained_outputs(config: PPOConfig, records: dict, agent, obs_stats: RunningMeanStd,
                    best: Checkpoint, eval_key: jax.Array) -> dict:
    """The evaluation records, the training records beside them, and the final and best policies
    (``trained_policy.policy_outputs``)."""
    records = dict(records)
    out = {**evaluation_records(records.pop("x"), records.pop("totals")), **records, "best/x": best.x}
    final = {"agent": agent, "obs_stats": obs_stats}
    out.update(policy_outputs(final, config.num_iterations * config.batch_size,
                              {"agent": best.agent, "obs_stats": best.obs_stats}, best.x, eval_key))
    return out


def final_test_records(env, heuristic, params, key, policy, best: Checkpoint, episodes: int,
                       position) -> dict:
    """The best checkpoint's test episodes, stochastic and mean action (the paper's Fig. 7), paths included.

    ``policy(agent, obs_stats, deterministic)`` is the trainer's acting function."""
    # both test protocols in one vmapped call: one copy of the episode loop to compile instead of two
    protocols = ("test_stochastic", "test_mean")
    totals, paths = jax.vmap(lambda deterministic, k: evaluate(
        env, heuristic, params, k, policy(best.agent, best.obs_stats, deterministic), episodes, position))(
        jnp.array([False, True]), jax.random.split(key, len(protocols)))
    out = {}
    for i, prefix in enumerate(protocols):
        out.update(evaluation_records(best.x, {name: value[i] for name, value in totals.items()}, prefix))
        if position is not None:
            out[f"{prefix}/path"] = paths[i].astype(jnp.float16)
    return out
