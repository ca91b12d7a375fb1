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

import jax

from heurl import envs
from heurl.algos.registry import algorithm
from heurl.arguments import address
from heurl.envs.observed import ObservedEnv
from heurl.envs.protocol_check import check_environment
from heurl.errors import ConfigError, shown
from heurl.heuristics.checks import check_heuristic, random_transitions
from heurl.heuristics.registry import HEURISTICS, parse_heuristic
from heurl.heuristics.scaled import scaled_spec
from heurl.hyperparameters import param, static_part
from heurl.naming import is_import_path
from heurl.parsing import check_keys, parse_dataclass, parse_field, parse_value, suggest
from heurl.study.file import limits
from heurl.study.file.env_options import checked_options
from heurl.study.file.strict_yaml import read_yaml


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
    # ray: how long the driver waits for a cluster at ``address`` to answer before it gives up
    connect_timeout_s: float = param(30.0, within=(0.0, None))
    workers: int = param(0, within=(0, None))  # processes; 0: one per GPU, else one per CPU core
    chunk_runs: int = param(0, within=(0, None))  # runs per compiled batch; 0: split each group across workers
    # runs of a chunk that its program trains side by side (vmap); the others take turns in the same
    # program (lax.map). 0: the algorithm's choice for the backend (registry.Algorithm.cpu_vmap_runs)
    vmap_runs: int = param(0, within=(0, None))
    # the trained parameters each run keeps (heurl.study.storage.policies): final and best, the best only, or
    # none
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
class ReferenceSpec:
    """What "right" is for ``heurl heuristic assess`` (heurl.assess, docs/assess.md)."""

    name: Literal["optimal", "learned"] = "optimal"  # optimal: V* of the task's model; learned: stored runs
    gamma: float = param(0.99, within=(0.0, 1.0))  # below 1: value iteration converges
    label: str | None = None  # learned: the algorithm label whose no-heuristic runs give V (written ``from``)
    states: int = param(512, within=(2, None))  # learned: states drawn from the reference policy's episodes
    outcomes: int = param(4, within=(1, None))  # learned: experiences of each action from each drawn state
    box_actions: int = param(8, within=(2, None))  # learned, Box actions: uniform draws per drawn state


@dataclass(frozen=True)
class AssessedHeuristic:
    label: str
    heuristic: Any  # any heuristic heurl accepts, parsed as the study's own


@dataclass(frozen=True)
class AssessSpec:
    """``assess:``: the reference, and heuristics to place on the tolerance curves and train as extra
    conditions of every algorithm (no corruption, the study's seeds)."""

    reference: ReferenceSpec = ReferenceSpec()
    heuristics: tuple[AssessedHeuristic, ...] = ()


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
    assess: AssessSpec | None = None  # the ``assess:`` section; None: the file has none

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.source, sort_keys=True).encode()).hexdigest()[:16]


TOP_LEVEL = {"name", "description", "env", "heuristic", "tasks", "corruption", "algorithms", "seeds",
             "evaluation", "analysis", "execution", "assess"}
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
    sampled = {}  # (task index, observed) -> its built environment and random transitions
    for t, task in enumerate(tasks):
        where = f"tasks[{t}]" if "tasks" in data else ""
        built_env = task.env.build()  # validates the map and options now, not in a worker later
        check_environment(built_env, task.env.where)
        heuristic_where = f"{where}.heuristic" if where else "heuristic"
        heuristic = heuristic_for(task.heuristic, built_env, task.env, heuristic_where)
        if check_user_code and getattr(task.heuristic, "user_code", False):
            user_file = str(task.heuristic.path(folder)) if hasattr(task.heuristic, "path") else None
            transitions = random_transitions(built_env, jax.random.key(0))
            sampled[t, task.env.observed] = built_env, transitions  # for the assessed heuristics' checks
            check_heuristic(heuristic, built_env, heuristic_where, user_file, transitions)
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
    assess = (parse_assess(data["assess"], tasks, algorithms, corruption, folder, sampled) if "assess" in data
              else None)
    n_conditions = (len(corruption.error_rates) * len(corruption.noise_rates) * len(corruption.noise_scales)
                    + corruption.no_heuristic_baseline + (len(assess.heuristics) if assess else 0))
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
        execution=_execution(data.get("execution")),
        source=data,
        folder=folder,
        assess=assess,
    )


ASSESS_KEYS = {"reference", "heuristics"}
REFERENCE_KEYS = {"name", "gamma", "from", "states", "outcomes", "box_actions"}
STUDY_LABEL = "study"  # the study's own heuristic in the assessment's rows


def parse_assess(data, tasks: tuple[TaskSpec, ...], algorithms: tuple[AlgorithmEntry, ...],
                 corruption: CorruptionSpec, folder: str | None = None,
                 sampled: dict | None = None) -> AssessSpec:
    """The ``assess:`` section, checked against the study: labels clash with nothing, every heuristic
    builds on every task, and the reference is one the task can give. ``sampled``: (task index,
    observed) -> (environment, random transitions) already made, shared by the heuristics' checks."""
    from heurl.study.planning.plan import Condition, conditions_of

    if not isinstance(data, dict):
        raise ConfigError("assess", f"expected a mapping with reference and heuristics, got {shown(data)}",
                          "e.g. assess: {reference: {name: optimal}, heuristics: [...]}")
    check_keys(data, ASSESS_KEYS, "assess")
    reference = data.get("reference") or {}
    if not isinstance(reference, dict):
        raise ConfigError("assess.reference", f"expected a mapping, got {shown(reference)}",
                          "e.g. {name: optimal, gamma: 0.99}")
    check_keys(reference, REFERENCE_KEYS, "assess.reference")
    renamed = {("label" if k == "from" else k): v for k, v in reference.items()}
    reference = parse_dataclass(ReferenceSpec, renamed, "assess.reference")
    if reference.gamma >= 1.0:
        raise ConfigError("assess.reference.gamma", f"{reference.gamma} is not below 1",
                          "use a discount below 1, e.g. 0.99")
    labels = [entry.label for entry in algorithms]
    if reference.name == "learned":
        if reference.label is None:
            raise ConfigError("assess.reference.from", "is required for a learned reference",
                              "name the algorithm label whose runs without heuristic give V: "
                              + ", ".join(labels))
        if reference.label not in labels:
            raise ConfigError("assess.reference.from",
                              f"{reference.label!r} is no algorithm label of the study",
                              suggest(reference.label, labels))
        if not corruption.no_heuristic_baseline:
            raise ConfigError("assess.reference.from", "the study trains no runs without heuristic",
                              "set corruption.no_heuristic_baseline: true")
    items = data.get("heuristics") or []
    if not isinstance(items, list):
        raise ConfigError("assess.heuristics", f"expected a list, got {shown(items)}",
                          "e.g. - {label: mine, heuristic: {name: python, file: mine.py, "
                          "function: potential}}")
    taken = {label: "an algorithm label" for label in labels}
    taken.update({c.label: "a condition label" for c in conditions_of(corruption)})
    taken[Condition(True).label] = "a condition label"
    taken[STUDY_LABEL] = "the label of the study's own heuristic"
    assessed, sampled = [], dict(sampled or {})
    for i, item in enumerate(items):
        where = f"assess.heuristics[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(where, f"expected a mapping with label and heuristic, got {shown(item)}")
        check_keys(item, {"label", "heuristic"}, where)
        for key in ("label", "heuristic"):
            if key not in item:
                raise ConfigError(f"{where}.{key}", "is required",
                                  "give each heuristic a label and a heuristic")
        label = _parse_name(item["label"], f"{where}.label")
        if label in taken:
            raise ConfigError(f"{where}.label", f"{label!r} is {taken[label]}",
                              "give the heuristic its own label")
        taken[label] = "the label of an earlier assessed heuristic"
        heuristic = _parse_heuristic(item["heuristic"], f"{where}.heuristic", folder)
        for t, task in enumerate(tasks):
            observed = getattr(heuristic, "needs_observations", False)
            env_spec = dataclasses.replace(task.env, observed=observed)
            if (t, observed) not in sampled:
                sampled[t, observed] = env_spec.build(), None
            env, transitions = sampled[t, observed]
            built = heuristic_for(heuristic, env, env_spec, f"{where}.heuristic")
            if getattr(heuristic, "user_code", False):
                if transitions is None:  # sampled once per environment: on a host environment it is slow
                    transitions = random_transitions(env, jax.random.key(0))
                    sampled[t, observed] = env, transitions
                user_file = str(heuristic.path(folder)) if hasattr(heuristic, "path") else None
                check_heuristic(built, env, f"{where}.heuristic", user_file, transitions)
        assessed.append(AssessedHeuristic(label, heuristic))
    if reference.name == "optimal":
        from heurl.assess.transitions import transition_model

        for task in tasks:
            transition_model(task.env.build(), task.name)
    return AssessSpec(reference, tuple(assessed))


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


def code_folder(algorithm_name: str, env: EnvSpec, heuristic) -> str | None:
    """The folder a run's code is found in where its algorithm, environment or heuristic is named by an
    import path (``package.module:NAME``), else None: a compiled program depends on it, ``repr(env)``
    leaves it out, and programs of heurl's own code are shared wherever the study files are."""
    names = (algorithm_name, env.name, getattr(heuristic, "name", None))
    return env.folder if any(is_import_path(name) for name in names) else None


def program_identity(algorithm_name: str, config, env: EnvSpec, heuristic) -> tuple:
    """What a run's compiled programs depend on beyond their arguments' shapes: the algorithm, its static
    hyperparameters, the task's environment and heuristic, and the folder their code is found in."""
    return (algorithm_name, static_part(config), repr(env), code_folder(algorithm_name, env, heuristic),
            repr(heuristic))


def heuristic_for(spec, env, env_spec: EnvSpec, where: str = "heuristic"):
    """The heuristic ``spec`` builds for ``env``, times its ``heuristic.scale`` (heuristics/scaled.py)."""
    return spec.build(env, env_spec.options, where, env_spec.folder)


def _parse_heuristic(data, where: str, folder: str | None):
    """The heuristic's spec. ``scale`` multiplies any heuristic's term (a ``ScaledSpec``; 1: as written),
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
    return scaled_spec(parse_heuristic(data, where, folder), scale)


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


def _execution(data) -> ExecutionSpec:
    execution = parse_dataclass(ExecutionSpec, data, "execution")
    if execution.address is not None:
        address(execution.address, "execution.address")
    return execution
