"""One stored run of a study directory, with everything needed to act again: its plan, task and policy.

``policy_of(which)`` is the stored policy as its algorithm acts with it (``heurl.algos.skeleton.Policy``),
``algorithm`` the registered ``Algorithm`` whose ``act`` and ``value`` read it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from heurl.algos.registry import Algorithm, algorithm
from heurl.algos.skeleton import Policy, Setup
from heurl.errors import ConfigError
from heurl.parsing import suggest
from heurl.study.file.config import TaskSpec, heuristic_for
from heurl.study.planning.plan import RunSpec, task_of_condition
from heurl.study.storage.policies import load_policy
from heurl.study.storage.results import StudyResults
from heurl.study.storage.store import RunResult

WHICH = ("final", "best")


@dataclass
class StoredRun:
    spec: RunSpec
    task: TaskSpec
    result: RunResult
    policy: dict  # the stored tree: {"final"?, "best", "eval_key"}

    @classmethod
    def load(cls, directory: str | Path, run: str, code: str | None = None) -> StoredRun:
        """The stored run whose id is ``run`` or starts with it; ``code``: the folder of the study's own
        Python files (``heurl.study.storage.study_code``)."""
        results = StudyResults.load(directory, code)
        stored = [r for r in results.planned if r.run_id in results.stored]
        matches = [r for r in stored if r.run_id.startswith(run)]
        if len(matches) != 1:
            problem = "matches no stored run" if not matches else f"matches {len(matches)} stored runs"
            raise ConfigError("RUN", f"{run!r} {problem}", suggest(run, [r.run_id for r in stored])
                              if not matches else "give more of the run id")
        return cls.of(results, matches[0])

    @classmethod
    def of(cls, results: StudyResults, spec: RunSpec) -> StoredRun:
        """The stored run ``spec`` of ``results`` (loaded from their folder), without loading them again."""
        result = results.stored[spec.run_id]
        # an assessed heuristic's run trains with that heuristic in place of the task's own
        task = task_of_condition(results.task(spec.task), results.study, spec.condition)
        return cls(spec, task, result, load_policy(results.directory, result.record, "RUN"))

    def kept(self, which: str) -> dict:
        """The stored ``final`` or ``best`` policy: ``params`` and ``x``."""
        if which not in WHICH:
            raise ConfigError("--policy", f"unknown policy {which!r}", f"choose one of {', '.join(WHICH)}")
        if which not in self.policy:
            raise ConfigError("--policy", f"this run kept no {which} policy",
                              "use --policy best (the study kept only the best)")
        return self.policy[which]

    def params(self, which: str = "final") -> dict:
        return self.kept(which)["params"]

    def x(self, which: str = "final") -> int:
        """The training budget (episodes or steps) at which the policy was taken."""
        return int(self.kept(which)["x"])

    def checkpoint(self, which: str = "final") -> int | None:
        """The index of the stored evaluation of this policy, or None if it was never evaluated."""
        hits = np.flatnonzero(np.asarray(self.result.arrays["eval/x"]) == self.x(which))
        return int(hits[0]) if hits.size else None

    def evaluation_key(self, which: str = "final") -> jax.Array | None:
        """The key of this policy's stored evaluation (``fold_in(eval_key, checkpoint)``), if it had one."""
        checkpoint = self.checkpoint(which)
        if checkpoint is None:
            return None
        key = jax.random.wrap_key_data(np.asarray(self.policy["eval_key"], np.uint32))
        return jax.random.fold_in(key, checkpoint)

    def build(self):
        """The run's environment and heuristic."""
        env = self.task.env.build()
        return env, heuristic_for(self.task.heuristic, env, self.task.env)

    @property
    def algorithm(self) -> Algorithm:
        """The algorithm that trained the run (an import path is found beside the study's file)."""
        return algorithm(self.spec.algorithm, "RUN", folder=self.task.env.folder)

    def policy_of(self, which: str = "final") -> Policy:
        """The stored ``final`` or ``best`` policy, for its algorithm's ``act`` and ``value``."""
        env, _ = self.build()
        return Policy(self.spec.config, env, jax.tree.map(jnp.asarray, self.params(which)))

    def setup(self, position=None) -> Setup:
        """How the run's evaluations played its policy: the run skeleton's ``Setup`` of its algorithm."""
        algo = self.algorithm
        if algo.act is None:
            raise ConfigError("RUN", f"algorithm {self.spec.algorithm} has no act function to replay with",
                              "give its Algorithm act(policy, obs, key, deterministic) (docs/extending.md)")
        env, heuristic = self.build()
        return Setup(self.spec.config, env, heuristic, self.spec.heuristic_params, algo.act,
                     algo.action_values, position)

