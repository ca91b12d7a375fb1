"""A study file, typed: what to train, under which heuristic and corruption, and how to analyse it.

``load_study(path)`` parses and checks everything a run needs before any run starts: unknown keys,
types, ranges, the map, the heuristic's potential, the algorithms and their hyperparameters.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from heurl import envs
from heurl.algos.registry import algorithm
from heurl.envs.observed import ObservedEnv
from heurl.envs.protocol_check import check_environment
from heurl.errors import ConfigError, shown
from heurl.heuristics.checks import check_heuristic
from heurl.heuristics.registry import HEURISTICS, parse_heuristic
from heurl.heuristics.scaled import ScaledHeuristic
from heurl.hyperparameters import param
from heurl.parsing import check_keys, parse_dataclass, parse_field, parse_value, suggest
from heurl.study import limits
from heurl.study.env_options import checked_options
from heurl.study.strict_yaml import read_yaml


@dataclass(frozen=True)
class EnvSpec:
    name: str
    options: dict = field(default_factory=dict)
    where: str = field(default="env", compare=False)  # its place in the study file, for error messages
    observed: bool = False  # record observations and actions in the state (heurl.envs.observed)
    folder: str | None = field(default=None, compare=False, repr=False)  # the study's, for import paths

    def build(self):
        """The environment, with option errors reported under where it was written."""
        try:
            factory = envs.factory(self.name, self.folder)
        except ConfigError as error:
            raise ConfigError(f"{self.where}.name", error.problem, error.fix) from None
        options = checked_options(factory, self.name, self.options, self.where)
        try:
            env = factory(**options)
        except ConfigError as error:
            raise ConfigError(f"{self.where}.{error.field}", error.problem, error.fix) from None
        return ObservedEnv(env) if self.observed else env


@dataclass(frozen=True)
class CorruptionSpec:
    """The error models swept (errors.md §5.4); every combination of the lists is a condition."""

    error_rates: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)  # probability of a sign flip
    noise_rates: tuple[float, ...] = (0.0,)  # probability of adding U(-n, n)
    noise_scales: tuple[float, ...] = (0.0,)  # n
    no_heuristic_baseline: bool = True  # also train without any heuristic, for reference


@dataclass(frozen=True)
class EvaluationSpec:
    every: int | None = param(None, within=(1, None))  # in the algorithm's budget unit; None: its default
    episodes: int | None = param(None, within=(1, None))  # None: the algorithm's default


@dataclass(frozen=True)
class AnalysisSpec:
    """Operational definitions of errors.md §6, each a choice a reader may want to change."""

    learned_at: float = param(0.9, within=(0.0, 1.0))  # success rate at which a run has learned (T_i)
    final_fraction: float = param(0.2, within=(0.0, 1.0))  # share of last checkpoints forming the final score
    run_success: float = param(0.8, within=(0.0, 1.0))  # final score at which a run succeeds
    untenable_below: float = param(0.5, within=(0.0, 1.0))  # untenable if fewer runs than this succeed
    relapse_below: float = param(0.5, within=(0.0, 1.0))  # a checkpoint after learning below this is a relapse
    unstable_relapse_rate: float = param(0.1, within=(0.0, 1.0))  # (a) median relapse rate at least this
    unstable_spread: float = param(0.3, within=(0.0, 1.0))  # (b) interdecile range at least this ...
    unstable_spread_factor: float = param(2.0, within=(1.0, None))  # ... and this many times the e = 0 spread
    unstable_p_value: float = param(0.05, within=(0.0, 1.0))  # (c) one-sided Mann-Whitney against e = 0
    # HEPO's normalized score divides by J(H-only) - J(random); a task where H-only is not better than random
    # by this share of the task's score range (over all runs) has no scale and is left out of the suite
    suite_min_gap: float = param(0.1, within=(0.0, 1.0))
    confidence: float = param(0.95, within=(0.5, 0.999))
    bootstrap_reps: int = param(10_000, within=(100, None))
    # resamples of the seeds behind each first-unstable and first-untenable e (each relabels every cell)
    threshold_reps: int = param(1_000, within=(100, None))


@dataclass(frozen=True)
class ExecutionSpec:
    backend: Literal["local", "ray"] = "local"  # ray: each chunk a Ray task (docs/scale.md)
    address: str | None = None  # ray: the cluster's address (HOST:PORT); None: start a local Ray instance
    retries: int = param(3, within=(0, None))  # ray: reruns of a chunk whose worker or node died
    workers: int = param(0, within=(0, None))  # processes; 0: one per GPU, else one per CPU core
    chunk_runs: int = param(0, within=(0, None))  # runs per compiled batch; 0: split each group across workers
    # runs of a chunk that its program trains side by side (vmap); the others take turns in the same
    # program (lax.map). 0: the algorithm's choice for the backend (registry.Algorithm.cpu_vmap_runs)
    vmap_runs: int = param(0, within=(0, None))
    # the trained parameters each run keeps (heurl.study.policies): final and best, the best only, or none
    keep_policies: Literal["none", "best", "both"] = "both"


@dataclass(frozen=True)
class AlgorithmEntry:
    name: str
    label: str
    config: Any  # the algorithm's @hyperparameters dataclass, evaluation settings applied
    sweep: dict  # field -> values, crossed with everything else


@dataclass(frozen=True)
class TaskSpec:
    """One environment with its heuristic; a suite study has several."""

    name: str
    env: EnvSpec
    heuristic: Any
    hyperparameters: dict = field(default_factory=dict)  # overrides for every algorithm that has the field


@dataclass(frozen=True)
class StudyConfig:
    name: str
    tasks: tuple[TaskSpec, ...]
    corruption: CorruptionSpec
    algorithms: tuple[AlgorithmEntry, ...]
    seeds: tuple[int, ...]
    evaluation: EvaluationSpec
    analysis: AnalysisSpec
    execution: ExecutionSpec
    description: str = ""
    source: dict = field(default_factory=dict, compare=False)  # the file as written, for the record
    folder: str | None = field(default=None, compare=False)  # the study file's, where its own code is

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.source, sort_keys=True).encode()).hexdigest()[:16]


TOP_LEVEL = {"name", "description", "env", "heuristic", "tasks", "corruption", "algorithms", "seeds",
             "evaluation", "analysis", "execution"}
TASK_KEYS = {"name", "env", "heuristic", "hyperparameters"}


def load_study(path: str | Path) -> StudyConfig:
    return parse_study(read_yaml(path), str(Path(path).parent.resolve()))


def parse_study(data: Any, folder: str | None = None, check_user_code: bool = True) -> StudyConfig:
    """``folder``: where import paths and heuristic files of the study are found (None: the working
    directory). ``check_user_code``: evaluate a user's heuristic on sampled transitions (a study read
    back from its result folder was checked when it was trained, and skips it)."""
    if not isinstance(data, dict):
        raise ConfigError("study", "expected a mapping at the top of the study file")
    check_keys(data, TOP_LEVEL, "")
    for key in ("name", "algorithms"):
        if key not in data:
            raise ConfigError(key, "is required", "add it to the study file")
    name = _parse_name(data["name"], "name")
    corruption = parse_dataclass(CorruptionSpec, data.get("corruption"), "corruption")
    for list_name in ("error_rates", "noise_rates", "noise_scales"):
        # every combination of the lists is a condition: an empty noise list would silently drop every
        # error rate; an empty error_rates says "no heuristic", which only the no-heuristic baseline trains
        baseline_alone = list_name == "error_rates" and corruption.no_heuristic_baseline
        if not getattr(corruption, list_name) and not baseline_alone:
            raise ConfigError(f"corruption.{list_name}", "is empty, which leaves no condition with the "
                              "heuristic", "give at least one value ([0.0]: none)")
        _check_distinct(getattr(corruption, list_name), f"corruption.{list_name}")
    for list_name in ("error_rates", "noise_rates"):
        for i, rate in enumerate(getattr(corruption, list_name)):
            if not 0.0 <= rate <= 1.0:
                raise ConfigError(f"corruption.{list_name}[{i}]", f"{rate} is not a probability",
                                  "use a value in [0, 1]")
    for i, scale in enumerate(corruption.noise_scales):
        if scale < 0:
            raise ConfigError(f"corruption.noise_scales[{i}]", f"{scale} is negative", "use n >= 0")
    seeds = _parse_seeds(data.get("seeds", 15))
    evaluation = parse_dataclass(EvaluationSpec, data.get("evaluation"), "evaluation")
    algorithms = _parse_algorithms(data["algorithms"], evaluation, folder)
    tasks = _parse_tasks(data, folder)
    for t, task in enumerate(tasks):
        where = f"tasks[{t}]" if "tasks" in data else ""
        built_env = task.env.build()  # validates the map and options now, not in a worker later
        check_environment(built_env, task.env.where)
        heuristic_where = f"{where}.heuristic" if where else "heuristic"
        heuristic = heuristic_for(task.heuristic, built_env, task.env, heuristic_where)
        if check_user_code and getattr(task.heuristic, "user_code", False):
            user_file = str(task.heuristic.path(folder)) if hasattr(task.heuristic, "path") else None
            check_heuristic(heuristic, built_env, heuristic_where, user_file)
        episode_limit = getattr(built_env, "max_episode_steps", None)
        for i, entry in enumerate(algorithms):
            if algorithm(entry.name).needs_discrete_observations and not isinstance(
                    built_env.observation_space, envs.Discrete):
                raise ConfigError(f"algorithms[{i}].name", f"{entry.name} needs discrete observations",
                                  f"{task.env.name} has continuous ones: choose an algorithm for them")
            config = config_for(entry, task, f"{where}.hyperparameters")
            try:
                limits.check_counters(config, episode_limit, f"algorithms[{i}].hyperparameters")
            except ConfigError as error:
                key = error.field.rsplit(".", 1)[-1]
                if key in task.hyperparameters:  # blame the task's override, where the value was written
                    raise ConfigError(f"{where}.hyperparameters.{key}", error.problem, error.fix) from None
                raise
            for point in configs_of(entry, task) if entry.sweep else ():
                limits.check_counters(point, episode_limit, f"algorithms[{i}].sweep")
        known = set().union(*({f.name for f in dataclasses.fields(algorithm(e.name).config_class)}
                              for e in algorithms))
        for key in task.hyperparameters:
            if key not in known:
                raise ConfigError(f"{where}.hyperparameters.{key}", "no algorithm of the study has it",
                                  suggest(key, known))
    n_conditions = (len(corruption.error_rates) * len(corruption.noise_rates) * len(corruption.noise_scales)
                    + corruption.no_heuristic_baseline)
    limits.check_plan_size(limits.planned_runs(len(tasks), [limits.sweep_points(e.sweep) for e in algorithms],
                                               n_conditions, len(seeds)))
    return StudyConfig(
        name=name,
        description=parse_value(str, data.get("description", ""), "description"),
        tasks=tasks,
        corruption=corruption,
        algorithms=algorithms,
        seeds=seeds,
        evaluation=evaluation,
        analysis=parse_dataclass(AnalysisSpec, data.get("analysis"), "analysis"),
        execution=parse_dataclass(ExecutionSpec, data.get("execution"), "execution"),
        source=data,
        folder=folder,
    )


def _parse_tasks(data: dict, folder: str | None = None) -> tuple[TaskSpec, ...]:
    """Either one ``env`` (+ ``heuristic``) at the top, or a list of ``tasks`` each with its own."""
    if "tasks" in data:
        for key in ("env", "heuristic"):
            if key in data:
                raise ConfigError(key, "is given beside tasks", "move it into each task, or drop tasks")
        items = data["tasks"]
        if not isinstance(items, list) or not items:
            raise ConfigError("tasks", "expected a non-empty list", "e.g. - {name: FL-A, env: {...}}")
        tasks = []
        for i, item in enumerate(items):
            where = f"tasks[{i}]"
            if not isinstance(item, dict):
                raise ConfigError(where, "expected a mapping with name, env and heuristic")
            check_keys(item, TASK_KEYS, where)
            for key in ("name", "env"):
                if key not in item:
                    raise ConfigError(f"{where}.{key}", "is required")
            hp = item.get("hyperparameters") or {}
            if not isinstance(hp, dict):
                raise ConfigError(f"{where}.hyperparameters", "expected a mapping")
            heuristic = _parse_heuristic(item.get("heuristic", {"name": "none"}), f"{where}.heuristic", folder)
            tasks.append(TaskSpec(_parse_name(item["name"], f"{where}.name"),
                                  _parse_env(item["env"], f"{where}.env", folder, heuristic), heuristic,
                                  dict(hp)))
        names = [t.name for t in tasks]
        if len(set(names)) != len(names):
            raise ConfigError("tasks", "two tasks share a name", "give each task its own name")
        return tuple(tasks)
    if "env" not in data:
        raise ConfigError("env", "is required", "add env (or a list of tasks) to the study file")
    heuristic = _parse_heuristic(data.get("heuristic", {"name": next(iter(HEURISTICS))}), "heuristic", folder)
    env = _parse_env(data["env"], "env", folder, heuristic)
    name = str(env.options.get("map") or env.options.get("id") or env.name)
    return (TaskSpec(name, env, heuristic),)


def config_for(entry: AlgorithmEntry, task: TaskSpec, where: str = "hyperparameters"):
    """The entry's config with the task's overrides of the fields it has."""
    config_class = type(entry.config)
    names = {f.name for f in dataclasses.fields(config_class)}
    changes = {k: parse_field(config_class, k, v, f"{where}.{k}") for k, v in task.hyperparameters.items()
               if k in names}
    return _checked(dataclasses.replace(entry.config, **changes), where) if changes else entry.config


def heuristic_for(spec, env, env_spec: EnvSpec, where: str = "heuristic"):
    """The heuristic ``spec`` builds for ``env``, times its ``heuristic.scale`` (``term_scale``)."""
    built = spec.build(env, env_spec.options, where)
    scale = getattr(spec, "term_scale", 1.0)
    return built if scale == 1.0 else ScaledHeuristic(built, scale)


def _parse_heuristic(data, where: str, folder: str | None):
    """The heuristic's spec. ``scale`` multiplies any heuristic's term (``term_scale``; 1: as written),
    except where the heuristic has a ``scale`` option of its own, which says the same for it
    (mountain_car_energy, acrobot_height)."""
    scale = 1.0
    if isinstance(data, dict) and "name" in data:
        parse_value(str, data["name"], f"{where}.name")  # before the registry looks it up
        own = HEURISTICS.get(data["name"])
        if "scale" in data and not (own and "scale" in {f.name for f in dataclasses.fields(own)}):
            data = dict(data)
            scale = parse_value(float, data.pop("scale"), f"{where}.scale")
            if not math.isfinite(scale):
                raise ConfigError(f"{where}.scale", f"{scale} is not a finite number",
                                  "give the factor the heuristic's term is multiplied by, e.g. 0.5")
    spec = parse_heuristic(data, where, folder)
    # Not a field, as folder: it enters a run's identity only where it is not 1 (plan._run_id)
    object.__setattr__(spec, "term_scale", float(scale))
    return spec


def _parse_name(value, where: str) -> str:
    """A name the report and the run ids use: a string with something in it."""
    name = parse_value(str, value, where)
    if not name.strip():
        raise ConfigError(where, "is empty", "give it a name")
    return name


def _check_distinct(values, where: str) -> None:
    """Each value once: a repeated one plans the same run twice (one run id stored twice, never complete)."""
    seen = set()
    for i, value in enumerate(values):
        try:
            repeated = value in seen
            seen.add(value)
        except TypeError:  # a list (a layer-size sweep, say): compared with each before it
            repeated = value in values[:i]
        if repeated:
            raise ConfigError(f"{where}[{i}]", f"{shown(value)} is listed twice", "list each value once")


def _parse_env(data, where: str = "env", folder: str | None = None, heuristic=None) -> EnvSpec:
    if not isinstance(data, dict) or "name" not in data:
        raise ConfigError(f"{where}.name", "is required", "e.g. name: FrozenLake")
    options = {k: v for k, v in data.items() if k != "name"}
    return EnvSpec(name=parse_value(str, data["name"], f"{where}.name"), options=options, where=where,
                   observed=getattr(heuristic, "needs_observations", False), folder=folder)


def _parse_seeds(value) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ConfigError("seeds", f"{value} seeds", "give a positive count or a list of seeds")
        limits.check_plan_size(value, "seeds")  # before making the seeds: a billion would not fit in memory
        return tuple(range(value))
    if isinstance(value, list) and len(value) > limits.MAX_RUNS:
        limits.check_plan_size(len(value), "seeds")
    seeds = parse_value(list[int], value, "seeds")
    if not seeds:
        raise ConfigError("seeds", "the list is empty", "give at least one seed")
    _check_distinct(seeds, "seeds")
    for i, seed in enumerate(seeds):
        limits.check_seed(seed, f"seeds[{i}]")
    return tuple(seeds)


def _parse_algorithms(data, evaluation: EvaluationSpec, folder: str | None = None) -> tuple[AlgorithmEntry,
                                                                                            ...]:
    if not isinstance(data, list) or not data:
        raise ConfigError("algorithms", "expected a non-empty list", "e.g. - name: qlearning")
    entries, labels = [], set()
    for i, item in enumerate(data):
        where = f"algorithms[{i}]"
        if not isinstance(item, dict) or "name" not in item:
            raise ConfigError(f"{where}.name", "is required")
        check_keys(item, {"name", "label", "hyperparameters", "sweep"}, where)
        algo = algorithm(parse_value(str, item["name"], f"{where}.name"), f"{where}.name", folder)
        hp = item.get("hyperparameters") or {}
        if not isinstance(hp, dict):
            raise ConfigError(f"{where}.hyperparameters", f"expected a mapping, got {shown(hp)}",
                              "e.g. {alpha: 0.1}")
        hp = dict(hp)
        from_evaluation = {}  # hyperparameters filled in from the study's evaluation block
        for key, value in (("eval_every", evaluation.every), ("eval_episodes", evaluation.episodes)):
            if value is not None and key not in hp:
                hp[key] = from_evaluation[key] = value
        try:
            config = _checked(parse_dataclass(algo.config_class, hp, f"{where}.hyperparameters"),
                              f"{where}.hyperparameters")
        except ConfigError as error:
            key = error.field.rsplit(".", 1)[-1]
            if key in from_evaluation:  # blame the line the user wrote
                raise ConfigError(f"evaluation.{key.removeprefix('eval_')}", error.problem, error.fix) from None
            raise
        sweep = _parse_sweep(item.get("sweep") or {}, algo.config_class, config, f"{where}.sweep")
        label = _parse_name(item.get("label", algo.name), f"{where}.label")
        if label in labels:
            raise ConfigError(f"{where}.label", f"{label!r} is used twice", "give each algorithm entry its own label")
        labels.add(label)
        entries.append(AlgorithmEntry(name=algo.name, label=label, config=config, sweep=sweep))
    return tuple(entries)


def _parse_sweep(data: dict, config_class, config, where: str) -> dict:
    if not isinstance(data, dict):
        raise ConfigError(where, "expected a mapping of hyperparameter -> list of values")
    known = {f.name: f for f in dataclasses.fields(config_class)}
    check_keys(data, known, where)
    sweep = {}
    for name, values in data.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}.{name}", "expected a non-empty list of values")
        sweep[name] = [parse_field(config_class, name, v, f"{where}.{name}[{j}]") for j, v in enumerate(values)]
        _check_distinct(sweep[name], f"{where}.{name}")
        for value in sweep[name]:  # every point of the sweep must pass the config's own checks
            _checked(dataclasses.replace(config, **{name: value}), where)
    return sweep


def _checked(config, where: str):
    check = getattr(config, "check", None)
    if check is not None:
        try:
            check()
        except ConfigError as error:
            raise ConfigError(f"{where}.{error.field}", error.problem, error.fix) from None
    return config


def configs_of(entry: AlgorithmEntry, task: TaskSpec) -> list:
    """The entry's config on ``task`` for every point of its sweep."""
    config = config_for(entry, task)
    if not entry.sweep:
        return [config]
    names = list(entry.sweep)
    return [dataclasses.replace(config, **dict(zip(names, values)))
            for values in itertools.product(*(entry.sweep[n] for n in names))]
