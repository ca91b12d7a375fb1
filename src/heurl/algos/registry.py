"""The algorithms a study can name."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from heurl.algos import dqn, hepo, hepo_sac, ppo, qlearning, sac
from heurl.errors import ConfigError
from heurl.parsing import suggest


@dataclass(frozen=True)
class Algorithm:
    name: str
    config_class: type  # a @hyperparameters dataclass with ``eval_every`` and ``eval_episodes``
    train: Callable  # train(config, env, heuristic, heuristic_params, key) -> dict of arrays
    budget_unit: str  # what ``eval/x`` counts: "episodes" or "steps"
    needs_discrete_observations: bool = False
    # On a CPU, the runs of a chunk that one program vmaps; the others take turns (lax.map). 0: all.
    # DQN's 90 vmapped runs move 50 MB of networks and Adam moments per update and keep none in
    # cache; one run at a time is 1.8x faster on this project's 2-core CPU (docs/benchmarks.md).
    cpu_vmap_runs: int = 0


ALGORITHMS: dict[str, Algorithm] = {
    "qlearning": Algorithm("qlearning", qlearning.QLearningConfig, qlearning.train, "episodes",
                           needs_discrete_observations=True),
    "dqn": Algorithm("dqn", dqn.DQNConfig, dqn.train, "episodes", cpu_vmap_runs=1),
    "sac": Algorithm("sac", sac.SACConfig, sac.train, "steps"),
    "ppo": Algorithm("ppo", ppo.PPOConfig, ppo.train, "steps"),
    # HEPO and its baselines (J-only, H-only, J+H, PBRS, HuRL, EIPO, HEPO+PBRS): hyperparameters.method
    "hepo": Algorithm("hepo", hepo.HEPOConfig, hepo.train, "steps"),
    # HEPO's constraint on two SAC agents (an extension: no public reference)
    "hepo_sac": Algorithm("hepo_sac", hepo_sac.HEPOSACConfig, hepo_sac.train, "steps"),
}


def algorithm(name: str, field: str = "algorithms[].name") -> Algorithm:
    if name not in ALGORITHMS:
        raise ConfigError(field, f"unknown algorithm {name!r}", suggest(str(name), ALGORITHMS))
    return ALGORITHMS[name]
