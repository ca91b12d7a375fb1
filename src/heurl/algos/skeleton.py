"""The run skeleton every learner trains in: a learner is its update step plus ``act`` (and ``value``).

A learner's ``train`` builds a ``Setup`` (its task, its ``act`` and how it records paths) and hands its
update step to ``train_and_evaluate``, which owns the rest of the run: the schedule (an evaluation
after each iteration that reaches a multiple of ``eval_every``), the evaluation episodes (``act``
with ``deterministic`` set: the mean or greedy action), the best checkpoint (``better_checkpoint``),
the progress reports (``progress``, compiled out when None), and after training the two test
protocols of the best checkpoint (``test_records``: stochastic and mean action) and the policy
outputs (``run_outputs``). ``heurl policy evaluate`` and ``render`` replay a stored policy through
the same ``Setup.evaluate``, so a user's algorithm replays as a built-in one does.

A policy is ``Policy(config, env, params)``: the run's hyperparameters, the task's environment and the
parameter tree the learner's ``act(policy, obs, key, deterministic)`` and ``value(policy, obs)`` read.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from heurl.algos import discrete_episodes, policy_episodes
from heurl.algos.records import evaluation_records
from heurl.algos.trained_policy import policy_outputs
from heurl.envs.core import Discrete, Environment
from heurl.heuristics import HeuristicParams

PATH_EPISODES = 3  # evaluation episodes per checkpoint whose paths are kept
TEST_PROTOCOLS = ("test_stochastic", "test_mean")


class Policy(NamedTuple):
    """What acts: a run's ``config``, the task's ``env`` (as ``train`` got it), the learner's ``params``."""

    config: Any
    env: Environment
    params: Any


# --- How a run evaluates -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Setup:
    """What the skeleton evaluates with: the task, the learner's acting functions, what paths it keeps.

    ``act(policy, obs, key, deterministic) -> action``. ``action_values(policy, obs)``, given by a
    learner that acts greedily on them (the Q-learners): on ``Discrete`` observations its episodes
    then draw their tie-breaks from the episode's own uniforms and count the cells entered
    (``discrete_episodes.discrete_episode``), as the tabular learners always have. ``position(state)``:
    where the task's state is, for paths (None: no paths)."""

    config: Any
    env: Environment
    heuristic: Any
    heuristic_params: HeuristicParams
    act: Callable
    action_values: Callable | None = None
    position: Callable | None = None
    path_dtype: Any = jnp.float32  # PPO's records have always kept their paths in float16

    @property
    def counts_visits(self) -> bool:
        return self.action_values is not None and isinstance(self.env.observation_space, Discrete)

    def evaluate(self, params, key: jax.Array, episodes: int, deterministic=True):
        """``episodes`` episodes of the policy ``params``: ``(totals [episodes], visits, paths)``, the
        last two None where the setup keeps none."""
        policy = Policy(self.config, self.env, params)
        if self.counts_visits:
            def rule(draws, _, obs):
                return discrete_episodes.greedy_action(draws[1], self.action_values(policy, obs))
            _, visits, totals = jax.vmap(lambda k: discrete_episodes.discrete_episode(
                self.env, self.heuristic, self.heuristic_params, k, rule))(jax.random.split(key, episodes))
            return totals, visits.sum(0), None
        totals, paths = policy_episodes.evaluate(
            self.env, self.heuristic, self.heuristic_params, key,
            lambda k, obs: self.act(policy, obs, k, deterministic), episodes, self.position)
        return totals, None, None if paths is None else paths.astype(self.path_dtype)


def path_position(env_state) -> Callable | None:
    """Where an environment's state is, for trajectory plots (Point Maze's ball); None elsewhere."""
    return (lambda s: s.ball_xy) if hasattr(env_state, "ball_xy") else None


# --- The best checkpoint -----------------------------------------------------------------------------

class Checkpoint(NamedTuple):
    params: Any
    success: jax.Array
    shaped_return: jax.Array
    x: jax.Array


def unevaluated(params) -> Checkpoint:
    """A checkpoint every evaluated one beats."""
    return Checkpoint(params, jnp.float32(-1.0), jnp.float32(-jnp.inf), jnp.int32(0))


def better_checkpoint(best: Checkpoint, params, totals: dict, x) -> Checkpoint:
    """``best``, or the policy ``params`` evaluated with episode ``totals`` at ``x`` if it beats it: the
    higher success rate, ties broken by the higher error-free shaped return, then the earlier."""
    success = totals["success"].mean()
    shaped_return = (totals["task_return"] + totals["true_heuristic"]).mean()
    better = (success > best.success) | ((success == best.success) & (shaped_return > best.shaped_return))
    new = Checkpoint(params, success, shaped_return, jnp.asarray(x, jnp.int32))
    return jax.tree.map(lambda n, b: jnp.where(better, n, b), new, best)


# --- When the run evaluates --------------------------------------------------------------------------

@dataclass(frozen=True)
class Schedule:
    """A run of ``iterations`` iterations of ``per_iteration`` budget units each, evaluated after each
    iteration that is the first to reach a multiple of ``eval_every`` (every one where they are equal)."""

    iterations: int
    per_iteration: int
    eval_every: int

    @property
    def evaluated(self) -> np.ndarray:
        """The iterations (1-based) after which an evaluation runs."""
        budget = np.arange(1, self.iterations + 1) * self.per_iteration
        reached = budget // self.eval_every > (budget - self.per_iteration) // self.eval_every
        return np.flatnonzero(reached) + 1

    @property
    def every_iteration(self) -> bool:
        return len(self.evaluated) == self.iterations

    @property
    def x(self) -> np.ndarray:
        """The budget trained at each evaluation."""
        return (self.evaluated * self.per_iteration).astype(np.int32)

    @property
    def checkpoint_of(self) -> np.ndarray:
        """For each 0-based iteration, the index of the latest evaluation."""
        is_evaluation = np.zeros(self.iterations, bool)
        is_evaluation[self.evaluated - 1] = True
        return np.cumsum(is_evaluation) - 1


def report(progress: Callable | None, amount) -> None:
    """Tell ``progress`` that each run trained ``amount`` more budget units (the same for every run);
    nothing at all enters the program without it."""
    if progress is not None:
        jax.debug.callback(progress, amount)


def train_and_evaluate(setup: Setup, schedule: Schedule, iterate: Callable, policy_of: Callable, carry,
                       eval_key: jax.Array, progress: Callable | None = None,
                       at_evaluation: Callable | None = None):
    """Run ``iterate(carry, i) -> (carry, trace)`` for each iteration, evaluating ``policy_of(carry)``
    (``eval_episodes`` episodes, keys ``fold_in(eval_key, checkpoint)``) where the schedule says.

    ``at_evaluation(carry) -> (entries, carry)`` records what a learner sums between evaluations and
    restarts it. Returns ``(carry, best, traces, evaluations)``: the last carry, the best checkpoint,
    the stacked traces, and per checkpoint ``totals``, ``visits`` or ``eval/path`` where there are, and
    the entries."""
    episodes = setup.config.eval_episodes
    checkpoint_of = jnp.asarray(schedule.checkpoint_of)
    x_of = jnp.asarray(schedule.x)
    since_last = jnp.asarray(np.diff(schedule.evaluated, prepend=0) * schedule.per_iteration)

    def evaluated(carry, best, k):
        policy = policy_of(carry)
        totals, visits, paths = setup.evaluate(policy, jax.random.fold_in(eval_key, k), episodes)
        report(progress, since_last[k])
        best = better_checkpoint(best, policy, totals, x_of[k])
        entries = {"totals": totals}
        if visits is not None:
            entries["visits"] = visits
        if paths is not None:
            entries["eval/path"] = paths[:PATH_EPISODES]
        if at_evaluation is not None:
            more, carry = at_evaluation(carry)
            entries.update(more)
        return carry, best, entries

    best = unevaluated(policy_of(carry))
    if schedule.every_iteration:  # a block learner's iteration is its block: no cond, outputs stacked by scan
        def step(state, i):
            carry, best = state
            carry, trace = iterate(carry, i)
            carry, best, entries = evaluated(carry, best, i)
            return (carry, best), (trace, entries)

        iterations = jnp.arange(schedule.iterations)
        (carry, best), (traces, evaluations) = jax.lax.scan(step, (carry, best), iterations)
        return carry, best, traces, evaluations

    def write(state, i):
        carry, best, buffers = state
        k = checkpoint_of[i]
        carry, best, entries = evaluated(carry, best, k)
        return carry, best, jax.tree.map(lambda buffer, entry: buffer.at[k].set(entry), buffers, entries)

    entry_shapes = jax.eval_shape(lambda c, b: evaluated(c, b, 0)[2], carry, best)
    buffers = jax.tree.map(lambda s: jnp.zeros((len(schedule.evaluated), *s.shape), s.dtype), entry_shapes)
    is_evaluation = jnp.asarray(np.isin(np.arange(schedule.iterations) + 1, schedule.evaluated))

    def step(state, i):
        carry, best, buffers = state
        carry, trace = iterate(carry, i)
        state = jax.lax.cond(is_evaluation[i], write, lambda s, i: s, (carry, best, buffers), i)
        return state, trace

    iterations = jnp.arange(schedule.iterations)
    (carry, best, evaluations), traces = jax.lax.scan(step, (carry, best, buffers), iterations)
    return carry, best, traces, evaluations


# --- The run's outputs -------------------------------------------------------------------------------

def evaluation_outputs(schedule: Schedule, evaluations: dict) -> dict[str, jax.Array]:
    """The ``eval/*`` records (``records.evaluation_records``) and whatever else the evaluations kept."""
    evaluations = dict(evaluations)
    out = evaluation_records(jnp.asarray(schedule.x), evaluations.pop("totals"))
    if "visits" in evaluations:
        out["eval/visits"] = evaluations.pop("visits")
    return {**out, **evaluations}


def test_records(setup: Setup, best: Checkpoint, key: jax.Array, episodes: int) -> dict[str, jax.Array]:
    """The best checkpoint's test episodes, stochastic and mean action (the paper's Fig. 7), paths
    included, and ``best/x``."""
    # both protocols in one vmapped call: one copy of the episode loop to compile instead of two
    def protocol(deterministic, k):
        return setup.evaluate(best.params, k, episodes, deterministic)

    keys = jax.random.split(key, len(TEST_PROTOCOLS))
    totals, _, paths = jax.vmap(protocol)(jnp.array([False, True]), keys)
    out = {"best/x": best.x}
    for i, prefix in enumerate(TEST_PROTOCOLS):
        out.update(evaluation_records(best.x, {name: value[i] for name, value in totals.items()}, prefix))
        if paths is not None:
            out[f"{prefix}/path"] = paths[i]
    return out


def run_outputs(final_params, final_x: int, best: Checkpoint, eval_key: jax.Array) -> dict[str, jax.Array]:
    """The final and best policies (``trained_policy.policy_outputs``)."""
    return policy_outputs(final_params, final_x, best.params, best.x, eval_key)
