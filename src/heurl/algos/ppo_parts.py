"""What PPO (``heurl.algos.ppo``) and HEPO's trainer (``heurl.algos.hepo``) share around their rollouts
and updates, as pure functions: what the networks see, the optimizer, and the training records summed
between evaluations (``Block``). The run around them is the run skeleton's (``heurl.algos.skeleton``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp
import optax

from heurl.algos.normalization import RunningMeanStd, normalized, observation_step, running_mean_std, updated
from heurl.envs.core import AutoResetStep
from heurl.envs.point_maze import MapObservation

if TYPE_CHECKING:
    from heurl.algos.ppo import PPOConfig

LOSS_NAMES = ("policy_loss", "value_loss", "entropy", "approx_kl", "clipfrac")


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


def empty_recent_path(position: Callable | None, max_episode_steps: int) -> jax.Array | None:
    """The buffer of environment 0's latest training positions (None where the task has no position)."""
    return None if position is None else jnp.zeros((max_episode_steps, 2), jnp.float16)


def updated_recent_path(recent_path: jax.Array | None, path: jax.Array | None) -> jax.Array | None:
    """The buffer with this iteration's positions ``[steps, 2]`` appended, keeping the latest."""
    if recent_path is None:
        return None
    return jnp.concatenate([recent_path, path.astype(recent_path.dtype)])[-recent_path.shape[0]:]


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
