"""The algorithms a study can name: the built-in ones, those given to ``register``, and import paths
``package.module:attribute`` naming an ``Algorithm`` (the contract is in docs/extending.md).

An algorithm is its ``train`` (the update step inside the run skeleton, ``heurl.algos.skeleton``) and
the functions a stored policy acts and is judged with, ``Policy(config, env, params)`` being a run's
hyperparameters, its task's environment and the parameters its ``train`` returned:

* ``act(policy, obs, key, deterministic) -> action``: training's evaluations and tests, ``heurl policy
  evaluate`` and ``render`` and ``heurl.Results.policy()`` all act through it;
* ``value(policy, obs) -> V(s)`` (optional), for one observation or a batch: PPO's critic, HEPO's
  task-stream critic of pi, the SAC family's smaller twin critic at the mean action, DQN's largest
  action value, Q-learning's table-row maximum. The heuristic assessment reads a stored policy's::

      algo = heurl.algos.registry.algorithm(name)
      policy = heurl.Results(out).policy(run_id).policy_of("best")   # a Policy
      v = algo.value(policy, obs)

* ``action_values(policy, obs) -> Q(s, .)`` (optional), for a learner greedy on them: ``act`` and
  ``value`` follow from it where not given, and its evaluations on ``Discrete`` observations use the
  episode's own tie-break draws (``skeleton.Setup``).
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable
from dataclasses import dataclass

from heurl.algos import dqn, hepo, hepo_sac, ppo, qlearning, sac
from heurl.algos.discrete_episodes import greedy_act, greedy_value
from heurl.errors import ConfigError
from heurl.naming import is_import_path, resolve_import
from heurl.parsing import suggest


@dataclass(frozen=True)
class Algorithm:
    name: str
    config_class: type  # a @hyperparameters dataclass with ``eval_every`` and ``eval_episodes``
    # train(config, env, heuristic, heuristic_params, key[, progress]) -> dict of arrays
    train: Callable
    budget_unit: str  # what ``eval/x`` counts: "episodes" or "steps"
    needs_discrete_observations: bool = False
    # On a CPU, the runs of a chunk that one program vmaps; the others take turns (lax.map). 0: all.
    # DQN's 90 vmapped runs move 50 MB of networks and Adam moments per update and keep none in
    # cache; one run at a time is 1.8x faster on this project's 2-core CPU (docs/benchmarks.md).
    # A task stepping on the host vmaps every run whatever this says (execute.vmap_width).
    cpu_vmap_runs: int = 0
    act: Callable | None = None  # act(policy, obs, key, deterministic) -> action
    value: Callable | None = None  # value(policy, obs) -> V(s)
    action_values: Callable | None = None  # action_values(policy, obs) -> Q(s, .), of a greedy learner

    def __post_init__(self):
        if self.action_values is not None:
            if self.act is None:
                object.__setattr__(self, "act", greedy_act(self.action_values))
            if self.value is None:
                object.__setattr__(self, "value", greedy_value(self.action_values))

    @property
    def reports_progress(self) -> bool:
        """Whether ``train`` takes ``progress``, the callback the run skeleton reports the budget to."""
        return "progress" in inspect.signature(self.train).parameters


ALGORITHMS: dict[str, Algorithm] = {
    "qlearning": Algorithm("qlearning", qlearning.QLearningConfig, qlearning.train, "episodes",
                           needs_discrete_observations=True, action_values=qlearning.action_values),
    "dqn": Algorithm("dqn", dqn.DQNConfig, dqn.train, "episodes", cpu_vmap_runs=1,
                     action_values=dqn.action_values),
    "sac": Algorithm("sac", sac.SACConfig, sac.train, "steps", act=sac.act, value=sac.value),
    "ppo": Algorithm("ppo", ppo.PPOConfig, ppo.train, "steps", act=ppo.act, value=ppo.value),
    # HEPO and its baselines (J-only, H-only, J+H, PBRS, HuRL, EIPO, HEPO+PBRS): hyperparameters.method
    "hepo": Algorithm("hepo", hepo.HEPOConfig, hepo.train, "steps", act=hepo.act, value=hepo.value),
    # HEPO's constraint on two SAC agents (an extension: no public reference)
    "hepo_sac": Algorithm("hepo_sac", hepo_sac.HEPOSACConfig, hepo_sac.train, "steps", act=sac.act,
                          value=hepo_sac.value),
}
BUILTIN = tuple(ALGORITHMS)  # those heurl ships, before any register() or import path adds one


def register(algo: Algorithm) -> None:
    """Make ``algorithms[].name: algo.name`` train with ``algo`` (see docs/extending.md)."""
    _check(algo, "algorithm")
    if algo.name in ALGORITHMS and ALGORITHMS[algo.name] is not algo:
        raise ValueError(f"an algorithm named {algo.name!r} is already registered")
    ALGORITHMS[algo.name] = algo


def algorithm(name: str, field: str = "algorithms[].name", folder: str | None = None) -> Algorithm:
    """A registered algorithm, or the ``Algorithm`` an import path ``package.module:attribute`` names.

    An imported one is known by its import path (workers look it up again in their own process)."""
    if is_import_path(name):
        if name not in ALGORITHMS:
            algo = resolve_import(name, field, folder)
            if not isinstance(algo, Algorithm):
                raise ConfigError(field,
                                  f"{name} is a {type(algo).__name__}, not a heurl.algos.registry.Algorithm",
                                  "name an Algorithm(name, config_class, train, budget_unit) object")
            _check(algo, field)
            ALGORITHMS[name] = dataclasses.replace(algo, name=name)
        return ALGORITHMS[name]
    if name not in ALGORITHMS:
        raise ConfigError(field, f"unknown algorithm {name!r}",
                          f"{suggest(str(name), ALGORITHMS)}; or give an import path "
                          "package.module:Algorithm")
    return ALGORITHMS[name]


def _check(algo: Algorithm, field: str) -> None:
    if not isinstance(algo, Algorithm):
        raise TypeError(f"{algo!r} is not a heurl.algos.registry.Algorithm")
    if not (dataclasses.is_dataclass(algo.config_class) and hasattr(algo.config_class, "traced_fields")):
        raise ConfigError(field, f"{algo.name}'s config_class is not a @hyperparameters dataclass",
                          "decorate it with heurl.hyperparameters.hyperparameters")
    names = {f.name for f in dataclasses.fields(algo.config_class)}
    missing = [n for n in ("eval_every", "eval_episodes") if n not in names]
    if missing:
        raise ConfigError(field, f"{algo.name}'s config_class has no {missing[0]}",
                          "give it eval_every and eval_episodes fields (the study's evaluation "
                          "block sets them)")
    if not callable(algo.train):
        raise ConfigError(field, f"{algo.name}'s train is not callable")
    for name in ("act", "value", "action_values"):
        if getattr(algo, name) is not None and not callable(getattr(algo, name)):
            raise ConfigError(field, f"{algo.name}'s {name} is not callable",
                              f"give a function {name}(policy, obs, ...) or None")
    if algo.budget_unit not in ("episodes", "steps"):
        raise ConfigError(field, f"{algo.name}'s budget_unit is {algo.budget_unit!r}",
                          "use 'episodes' or 'steps'")
