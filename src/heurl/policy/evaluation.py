"""``heurl policy evaluate``: a stored policy plays evaluation episodes again.

Without a seed it replays its own stored evaluation, with that evaluation's key and episode count and
through the same function (``heurl.algos.skeleton.Setup.evaluate``, the algorithm's ``act``),
and gives back the stored numbers (the test checks it for every algorithm): the same episodes, so
the same successes, lengths and routes, and the same returns up to float32 rounding where XLA fuses
an environment's arithmetic differently inside the training program than alone (Point Maze's physics,
about 1e-6 relative; Frozen Lake's are bit for bit). With ``seed`` the episodes draw from
``jax.random.key(seed)`` instead.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import jax
import numpy as np

from heurl.algos.records import evaluation_records
from heurl.errors import ConfigError
from heurl.policy.programs import compiled_program
from heurl.policy.stored import StoredRun

METRICS = ("success_rate", "task_return", "shaped_return", "length", "route_heuristic", "route_other",
           "route_fail")


@dataclass
class Evaluation:
    which: str
    episodes: int
    seed: int | None  # None: the stored evaluation's own key
    metrics: dict[str, float]
    stored: dict[str, float] | None  # the stored evaluation of the same policy, where there is one


def episode_totals(run: StoredRun, which: str, key: jax.Array, episodes: int) -> dict:
    """Per-episode totals of ``episodes`` episodes, played as the run's own evaluations played them (the
    run skeleton's ``Setup.evaluate`` with the algorithm's ``act``), by a program compiled once for every
    policy of its shape (``programs.compiled_program``)."""
    setup = run.setup()

    def totals(config, params, heuristic_params, key):
        played = replace(setup, config=config, heuristic_params=heuristic_params)
        return played.evaluate(params, key, episodes, deterministic=True)[0]

    args = (run.spec.config, run.policy_of(which).params, run.spec.heuristic_params, key)
    program = compiled_program(run, ("evaluate", episodes, True), totals, *args)
    check_memory(program, episodes)
    return program(*args)


def check_memory(program, episodes: int) -> None:
    """The compiled evaluation ``program`` of ``episodes`` episodes fits in the memory its device has
    free; all its episodes run side by side, so what it needs grows with their number."""
    stats = program.memory_analysis()
    if stats is None:  # a backend that does not say
        return
    need = stats.temp_size_in_bytes + stats.output_size_in_bytes + stats.argument_size_in_bytes
    free = free_memory(jax.devices()[0])
    if free is not None and need > free:
        raise ConfigError("--episodes", f"{episodes:,} episodes need {need / 2**30:,.1f} GiB at once, and "
                          f"this machine has {free / 2**30:,.1f} GiB free",
                          f"play at most {episodes * free // need:,}")


def free_memory(device) -> int | None:
    """Bytes free on ``device``: a GPU's own, or the host's (Linux's MemAvailable) for the CPU."""
    stats = device.memory_stats() if device.platform != "cpu" else None
    if stats and "bytes_limit" in stats:
        return stats["bytes_limit"] - stats.get("bytes_in_use", 0)
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def evaluate_policy(run: StoredRun, which: str = "final", episodes: int | None = None,
                    seed: int | None = None) -> Evaluation:
    stored_key = run.evaluation_key(which)
    if seed is None and stored_key is None:
        raise ConfigError("--seed", f"the {which} policy has no stored evaluation to replay",
                          "give a seed for fresh episodes")
    episodes = run.spec.config.eval_episodes if episodes is None else episodes
    if episodes < 1:
        raise ConfigError("--episodes", f"{episodes} episodes", "play at least one")
    key = jax.random.key(seed) if seed is not None else stored_key
    # the means in float32 on the device, as the training program takes them
    records = jax.device_get(evaluation_records(run.x(which), episode_totals(run, which, key, episodes)))
    metrics = {name: float(records[f"eval/{name}"]) for name in METRICS}
    checkpoint = run.checkpoint(which)
    stored = None if checkpoint is None else {
        name: float(np.asarray(run.result.arrays[f"eval/{name}"])[checkpoint]) for name in METRICS}
    return Evaluation(which, episodes, seed, metrics, stored)


def print_evaluation(evaluation: Evaluation) -> None:
    """The metrics, beside the stored evaluation's where there is one."""
    source = "its stored evaluation's episodes" if evaluation.seed is None else f"seed {evaluation.seed}"
    print(f"{evaluation.which} policy, {evaluation.episodes} episodes ({source})")
    stored = evaluation.stored if evaluation.seed is None else None
    for name, value in evaluation.metrics.items():
        print(f"  {name:16s} {value:10.4g}" + (f"   stored {stored[name]:10.4g}" if stored else ""))
