"""The learned reference, for tasks without a model: V from a stored study's runs without heuristic.

``reference: {name: learned, from: LABEL}``. Each stored seed of LABEL's no-heuristic condition gives
its best checkpoint's parameters, which the algorithm contract's ``value(policy, obs)`` and ``act`` read
(``stored_values``): a value function and a policy per seed. States are drawn from the policies'
episodes (``states`` of them, uniformly among the states the episodes passed through before they
ended, every seed's episodes pooled). From each drawn state every action is stepped ``outcomes``
times from the same state (JAX environments are pure: a state can be stepped again); Box actions are
``box_actions`` uniform draws inside the action space's bounds (unbounded sides: [-1, 1]), drawn
per state, each then treated as one of the state's actions. Each seed's Q(s, a) is the mean over the
outcomes of r + gamma V(s') (V = 0 after a terminating step), and the reference is the seeds' mean.
The measures (heurl.assess.measures) weight each outcome equally. Their interval resamples the drawn
states and the seeds together (``LEARNED_REPS`` resamples), so the seeds' spread is carried into it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from heurl.assess.measures import measures, order_probabilities
from heurl.assess.terms import potential_function
from heurl.envs.core import Discrete
from heurl.envs.observed import ObservedEnv
from heurl.errors import ConfigError
from heurl.study.file.config import AssessSpec, StudyConfig, TaskSpec, heuristic_for
from heurl.study.planning.plan import Condition, heuristic_params_for, task_of_condition

LEARNED_REPS = 1000  # bootstrap resamples of the drawn states and seeds
EPISODES_PER_SEED = 8  # episodes each reference policy plays for the states to be drawn from


@dataclass(frozen=True)
class LearnedValues:
    """The reference's seeds: one algorithm's functions and each seed's parameters (pytrees of one
    structure, so that each function compiles once for every seed)."""

    value: Callable  # value(params, obs_batch) -> V [batch]
    act: Callable  # act(params, key, obs) -> action: the policy whose episodes give the drawn states
    params: Sequence  # per seed


@dataclass(frozen=True)
class Experiences:
    """Every drawn state's actions, each stepped ``outcomes`` times: arrays [N, A, M] (obs [N, A, M, ...])."""

    states: object  # the drawn states, a pytree with leading axis N
    obs: np.ndarray  # [N, ...] their observations
    actions: np.ndarray  # [N, A, ...]
    next_obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    next_states: object


def drawn_states(env, reference: LearnedValues, count: int, key: jax.Array):
    """``count`` states, uniform over those the seeds' policies' episodes passed through (pooled), and
    their obs."""
    steps = env.max_episode_steps

    def episode(params, key):
        reset_key, key = jax.random.split(key)
        obs, state = env.reset(reset_key)

        def step(carry, key):
            obs, state, done = carry
            act_key, step_key = jax.random.split(key)
            action = reference.act(params, act_key, obs)
            next_obs, next_state, _, terminated, truncated, _ = env.step(step_key, state, action)
            return (next_obs, next_state, done | terminated | truncated), (state, obs, ~done)

        return jax.lax.scan(step, (obs, state, jnp.bool_(False)), jax.random.split(key, steps))[1]

    episodes = jax.jit(jax.vmap(episode, in_axes=(None, 0)))
    pooled = []
    for i, params in enumerate(reference.params):
        keys = jax.random.split(jax.random.fold_in(key, i), EPISODES_PER_SEED)
        states, obs, active = episodes(params, keys)
        flat = lambda x: np.asarray(x).reshape((-1,) + np.shape(x)[2:])  # noqa: E731
        keep = flat(active)
        pooled.append((jax.tree.map(lambda x: flat(x)[keep], states), flat(obs)[keep]))
    states = jax.tree.map(lambda *xs: np.concatenate(xs), *[p[0] for p in pooled])
    obs = np.concatenate([p[1] for p in pooled])
    chosen = np.random.default_rng(0).integers(len(obs), size=count)
    return jax.tree.map(lambda x: x[chosen], states), obs[chosen]


def _actions(space, count: int, key: jax.Array, box_actions: int) -> jnp.ndarray:
    """[N, A, ...]: every action of a Discrete space, or ``box_actions`` uniform draws per state in a Box."""
    if isinstance(space, Discrete):
        return jnp.broadcast_to(jnp.arange(space.n, dtype=jnp.int32), (count, space.n))
    low, high = (jnp.broadcast_to(jnp.asarray(b, jnp.float32), space.shape) for b in (space.low, space.high))
    low, high = jnp.where(jnp.isfinite(low), low, -1.0), jnp.where(jnp.isfinite(high), high, 1.0)
    return jax.random.uniform(key, (count, box_actions, *space.shape), minval=low, maxval=high)


def experiences(env, states, obs, outcomes: int, box_actions: int, key: jax.Array) -> Experiences:
    from heurl.envs.gymnasium_env import GymnasiumEnv

    if isinstance(getattr(env, "env", env), GymnasiumEnv):
        raise ConfigError("assess.reference.name", "a learned reference steps each drawn state again, "
                          "which a Gymnasium environment on the host cannot",
                          "use a JAX environment, or name: optimal")
    count = len(obs)
    action_key, step_key = jax.random.split(key)
    actions = _actions(env.action_space, count, action_key, box_actions)
    keys = jax.random.split(step_key, count * actions.shape[1] * outcomes).reshape(count, actions.shape[1],
                                                                                     outcomes)

    def one(state, action, key):
        next_obs, next_state, reward, terminated, *_ = env.step(key, state, action)
        return next_obs, next_state, reward, terminated

    over_outcomes = jax.vmap(one, in_axes=(None, None, 0))
    over_actions = jax.vmap(over_outcomes, in_axes=(None, 0, 0))
    next_obs, next_states, reward, terminated = jax.jit(jax.vmap(over_actions))(states, actions, keys)
    return Experiences(states, obs, np.asarray(actions), np.asarray(next_obs), np.asarray(reward, np.float64),
                       np.asarray(terminated), next_states)


def received_terms(heuristic, heuristic_params, ex: Experiences) -> np.ndarray:
    """[N, A, M]: the heuristic's term of each experience as the learner receives it."""
    term = lambda s, n, t: heuristic_params.scale * heuristic.term(heuristic_params, s, n, t)  # noqa: E731
    over = jax.vmap(jax.vmap(jax.vmap(term, in_axes=(None, 0, 0)), in_axes=(None, 0, 0)))
    return np.asarray(jax.jit(over)(ex.states, ex.next_states, ex.terminated), np.float32).astype(np.float64)


def seed_values(reference: LearnedValues, ex: Experiences, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """Per seed: Q [seeds, N, A] (mean over outcomes) and V of the drawn states [seeds, N]."""
    qs, vs = [], []
    flat_next = ex.next_obs.reshape((-1,) + ex.next_obs.shape[3:])
    value = jax.jit(reference.value)
    for params in reference.params:
        future = np.asarray(value(params, flat_next), np.float64).reshape(ex.reward.shape)
        qs.append(np.mean(ex.reward + gamma * np.where(ex.terminated, 0.0, future), axis=-1))
        vs.append(np.asarray(value(params, ex.obs), np.float64))
    return np.stack(qs), np.stack(vs)


@dataclass(frozen=True)
class LearnedMeasures:
    point: object  # Measures
    low: float  # the disagreement's interval over resampled states and seeds
    high: float
    route_low: float  # route_disagreement's
    route_high: float


def learned_measures(received: np.ndarray, q: np.ndarray, v: np.ndarray, potential: np.ndarray | None,
                     error_rate: float, confidence: float, seed: int = 0) -> LearnedMeasures:
    order = order_probabilities(received, np.full(received.shape, 1.0 / received.shape[-1]), error_rate)
    point = measures(order, q.mean(0), v.mean(0), potential)
    rng = np.random.default_rng(seed)
    n, seeds = q.shape[1], q.shape[0]
    draws = []
    for _ in range(LEARNED_REPS):
        weights = np.bincount(rng.integers(n, size=n), minlength=n)
        chosen = rng.integers(seeds, size=seeds)
        m = measures(order, q[chosen].mean(0), v[chosen].mean(0), potential, weights)
        draws.append((m.disagreement, m.route_disagreement))
    (low, route_low), (high, route_high) = np.nanquantile(draws, [(1 - confidence) / 2, (1 + confidence) / 2],
                                                          axis=0)
    return LearnedMeasures(point, float(low), float(high), float(route_low), float(route_high))


def learned_assessment(study: StudyConfig, task: TaskSpec, spec: AssessSpec, reference: LearnedValues,
                       key: jax.Array | None = None) -> list:
    """The rows of ``heurl.assess.assess`` for ``task`` against a learned reference (see the module)."""
    from heurl.assess.assess import Assessed, heuristic_conditions, label_of

    if not heuristic_conditions(study):
        return []
    key = jax.random.key(0) if key is None else key
    states_key, experience_key = jax.random.split(key)
    task_env = task.env.build()
    env = ObservedEnv(task_env) if not task.env.observed else task_env
    states, obs = drawn_states(env, reference, spec.reference.states, states_key)
    ex = experiences(env, states, obs, spec.reference.outcomes, spec.reference.box_actions, experience_key)
    q, v = seed_values(reference, ex, spec.reference.gamma)
    config = study.algorithms[0].config
    rows = []
    for condition in heuristic_conditions(study):
        run_task = task_of_condition(task, study, condition)
        heuristic = heuristic_for(run_task.heuristic, task_env, run_task.env, "heuristic")
        heuristic_params = heuristic_params_for(run_task, config, condition)
        phi = potential_function(heuristic)
        potential = None if phi is None else np.asarray(jax.jit(jax.vmap(phi))(ex.states), np.float64)
        m = learned_measures(received_terms(heuristic, heuristic_params, ex), q, v, potential,
                             condition.error_rate, study.analysis.confidence)
        rows.append(Assessed(task.name, label_of(condition), condition, m.point, m.low, m.high, m.route_low,
                             m.route_high))
    return rows


def stored_values(results, label: str, task: TaskSpec) -> LearnedValues:
    """The value functions and policies of ``label``'s stored runs without heuristic on ``task`` (of
    ``results``, a loaded ``StudyResults``), from their best checkpoints, through their algorithm's
    ``value(policy, obs)`` and ``act`` (the run skeleton's contract). The policies act as in training
    (sampled, not greedy), so that their episodes pass through the states around their route, not only
    along it. This is the one place the learned mode meets stored policies; everything else is tested
    with injected value functions (tests/test_assess.py)."""
    from heurl.algos.skeleton import Policy
    from heurl.policy.stored import StoredRun

    runs = [r for r in results.planned if r.label == label and r.task == task.name
            and r.condition == Condition(False) and r.run_id in results.stored]
    if not runs:
        raise ConfigError("assess.reference.from", f"{results.directory} holds no runs of {label!r} without "
                          f"heuristic on {task.name!r}",
                          "train them first (heurl study run), or name a label that has them")
    if any(getattr(spec.config, "norm_reward", False) for spec in runs):
        # r + gamma V(s') would add the task's reward to a value in units of reward / sigma, sigma the
        # running return scale of training, which the stored policy does not keep
        raise ConfigError("assess.reference.from", f"{label}'s runs on {task.name!r} trained with "
                          "norm_reward, so their critic's values are in units of a reward scale that was not "
                          "stored",
                          f"train {label} with norm_reward: false on this task, or name another label")
    stored = [StoredRun.of(results, spec) for spec in runs]
    algo = stored[0].algorithm  # one label: one algorithm and configuration, every seed
    if algo.value is None or algo.act is None:
        raise ConfigError("assess.reference.from",
                          f"{runs[0].algorithm} offers no value(policy, obs) and act",
                          "give its Algorithm value and act (docs/extending.md), or use {name: optimal} "
                          "where the task has a model")
    policies = [run.policy_of("best") for run in stored]
    config, env = policies[0].config, policies[0].env
    return LearnedValues(lambda params, obs: algo.value(Policy(config, env, params), obs),
                         lambda params, key, obs: algo.act(Policy(config, env, params), obs, key, False),
                         tuple(p.params for p in policies))


def learned_references(study: StudyConfig, spec: AssessSpec, results) -> dict[str, LearnedValues]:
    """Each task's learned reference from the runs of ``results`` (a loaded ``StudyResults``, or None),
    all read before any is measured, so that a missing one is refused before the work."""
    if results is None:
        raise ConfigError("assess.reference", "a learned reference reads a stored study's runs",
                          "give the result folder: heurl heuristic assess STUDY.yaml --out DIR")
    return {task.name: stored_values(results, spec.reference.label, task) for task in study.tasks}
