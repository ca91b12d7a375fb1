"""Running observation and reward normalization with the semantics of Gymnasium's wrappers.

``RunningMeanStd`` is Gymnasium's ``wrappers.utils.RunningMeanStd`` (Chan et al.'s parallel
update, count starting at 1e-4, variance at 1) as a pytree, so a whole run can carry it.

Observations (``NormalizeObservation``): the statistics take in every observation the wrapper
returns, the final one of an episode as well as the reset one after it, and each is normalized
with the statistics that already include it.

Rewards (``NormalizeReward``): a running discounted return ``G = gamma * G * (1 - terminated) + r``
(reset by termination only, not by truncation, as Gymnasium keeps it) feeds the statistics, and the
reward is divided by the return's running standard deviation; its mean is not subtracted.

With several environments per run the statistics are shared and take each step's batch at once,
as Gymnasium's vector wrappers do.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

EPSILON = 1e-8  # both wrappers' default


@struct.dataclass
class RunningMeanStd:
    mean: jax.Array
    var: jax.Array
    count: jax.Array


def running_mean_std(shape: tuple[int, ...] = ()) -> RunningMeanStd:
    return RunningMeanStd(jnp.zeros(shape, jnp.float32), jnp.ones(shape, jnp.float32), jnp.float32(1e-4))


def updated(stats: RunningMeanStd, batch: jax.Array, include: jax.Array | None = None) -> RunningMeanStd:
    """``stats`` after taking in the rows of ``batch`` (``[n, *shape]``) where ``include`` is True."""
    include = jnp.ones(batch.shape[0], bool) if include is None else include
    weight = include.reshape(-1, *([1] * (batch.ndim - 1))).astype(jnp.float32)
    batch_count = weight.sum(0)
    batch_mean = (weight * batch).sum(0) / jnp.maximum(batch_count, 1.0)
    batch_var = (weight * (batch - batch_mean) ** 2).sum(0) / jnp.maximum(batch_count, 1.0)
    delta = batch_mean - stats.mean
    total = stats.count + batch_count
    mean = stats.mean + delta * batch_count / total
    var = (stats.var * stats.count + batch_var * batch_count + delta**2 * stats.count * batch_count / total) / total
    any_row = batch_count.reshape(-1)[0] > 0
    return jax.tree.map(lambda new, old: jnp.where(any_row, new, old),
                        RunningMeanStd(mean, var, total.reshape(-1)[0]), stats)


def normalized(stats: RunningMeanStd, x: jax.Array) -> jax.Array:
    return (x - stats.mean) / jnp.sqrt(stats.var + EPSILON)


def observation_step(stats: RunningMeanStd, final: jax.Array, following: jax.Array,
                     done: jax.Array) -> tuple[RunningMeanStd, jax.Array, jax.Array]:
    """One step of ``[envs, ...]`` observations: the state each transition reached (``final``) and the one
    to act on next (``following``: the reset observation where ``done``). Returns the statistics and both
    observations normalized, as NormalizeObservation returns the final one and then the reset one."""
    stats = updated(stats, final)
    normalized_final = normalized(stats, final)
    stats = updated(stats, following, done)
    return stats, normalized_final, normalized(stats, following)


@struct.dataclass
class ReturnStats:
    discounted_return: jax.Array  # [envs]
    rms: RunningMeanStd


def return_stats(num_envs: int) -> ReturnStats:
    return ReturnStats(jnp.zeros(num_envs, jnp.float32), running_mean_std())


def scaled_rewards(stats: ReturnStats, rewards: jax.Array, terminated: jax.Array,
                   gamma: jax.Array) -> tuple[ReturnStats, jax.Array]:
    """Rewards ``[steps, envs]`` divided by the running return's standard deviation, step by step."""
    def step(stats, x):
        reward, terminated = x
        discounted_return = stats.discounted_return * gamma * (1.0 - terminated) + reward
        rms = updated(stats.rms, discounted_return)
        return ReturnStats(discounted_return, rms), reward / jnp.sqrt(rms.var + EPSILON)

    return jax.lax.scan(step, stats, (rewards, terminated.astype(jnp.float32)))
