"""How long a study takes on this machine, before it runs: ``heurl study check``'s estimate.

Each chunk's time is compile time plus training time, taken from the best source there is:

- **stored wall times** (``check --out DIR``): a chunk of which a run is stored took what its record
  says (``chunk.compile_s``, ``chunk.train_s``); a chunk of the same program shape (task, algorithm,
  static hyperparameters) with nothing stored takes as long per run;
- **a probe** for the shapes left: the chunk's first runs, at most one program group (the runs it
  trains side by side) and at most ``PROBE_UNITS`` budget units in all, train ``PROBE_FRACTIONS`` of
  their budget (every budget field and ``learning_starts`` scaled, so the share of steps that learn
  stays) with one evaluation at its end, here, and its training time is scaled back up by the work and
  by the chunk's groups (times the group's runs per probed run where it probed fewer). Compiling the
  probe's program stands for compiling the chunk's. The bound keeps a probe short where a group is
  wide and a step dear (a group of 30 SAC runs probed 18,000 steps, minutes of CPU, before it);
  scaling by the runs takes a program's time to grow in proportion to the runs it vmaps, as SAC's does
  (its updates run one after another), and overestimates where vmapping is cheaper than that.

The work of a run is its budget plus its evaluations, each ``eval_episodes`` episodes: in episodes for
a budget in episodes, in steps (the probe's evaluation episode lengths) for one in steps, an
evaluation unit costing as a training one. Scaling by the budget alone counted the probe's
evaluations, which do not shrink with it, a hundred times over: that was most of why the estimate
said 16 min for a Taxi Q-learning study that took 2 (docs/studies.md has the measurements).

The study's time is then the pool's: chunks go in plan order to the first free worker, and a worker
compiles each program shape once; before any of that, ``study run`` starts its own process and (with
more than one worker and chunk) its workers, each importing heurl and JAX: the probes train in such a
fresh process too (one for all of them, ``ProbeProcess``), which times that start and compiles as a
worker does (seconds each; on a short study most of its time). What a probe cannot know is how a
learner's episodes change as it learns: where a chunk's time follows the steps it takes (DQN, whose
loop runs by steps; any learner on a task stepping on the host), the probe's episodes are an untrained
policy's, as long as they get, and its estimate is an upper bound, said so with their mean length
(``Probe.upper_bound``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context

import numpy as np

from heurl import envs
from heurl.errors import ConfigError
from heurl.hyperparameters import static_part
from heurl.study.execution.execute import chunk_width, train_chunk
from heurl.study.execution.pool_worker import worker_started
from heurl.study.planning.plan import Chunk
from heurl.study.storage.store import ResultStore, RunResult

# the first whose scaled configuration is valid; a small budget (PPO's 2,048 steps: no rollout in 1%)
# trains a group in full, which costs what the run's own group does
PROBE_FRACTIONS = (0.01, 0.03, 0.1, 0.3, 1.0)
PROBE_UNITS = 4096  # the most budget units (steps or episodes) a probe trains, all its runs together
SCALED_FIELDS = ("total_timesteps", "episodes", "eval_every", "learning_starts")


@dataclass(frozen=True)
class ChunkTime:
    compile_s: float
    train_s: float
    source: str  # "stored" or "probe"


@dataclass(frozen=True)
class Probe:
    """What one shape's probe trained and how long it took."""

    fraction: float  # of the budget
    runs: int  # trained side by side (at most the chunk's program group)
    cost_s: float  # the probe's own wall time, compiling included
    mean_length: float  # steps of its training episodes, on average (nan: a budget in steps)
    upper_bound: bool  # the chunk's time follows its episodes' lengths, which the probe's untrained
    # policy plays as long as they get


@dataclass(frozen=True)
class StudyEstimate:
    chunks: dict[str, ChunkTime | None]  # by chunk id; None where no probe could be made
    total_s: float  # the whole study, with ``workers`` processes
    left_s: float  # the chunks with runs not yet stored
    workers: int
    stored_runs: int
    probes: dict[str, Probe]  # by the label of the program shape probed
    start_s: float = 0.0  # starting ``study run``'s process and its workers, in total_s and left_s

    @property
    def probe_fraction(self) -> dict[str, float]:
        return {name: probe.fraction for name, probe in self.probes.items()}

    def describe(self) -> str:
        sources = {t.source for t in self.chunks.values() if t is not None}
        how = []
        if "stored" in sources:
            how.append(f"stored wall times of {self.stored_runs} runs")
        if "probe" in sources:
            fractions = ", ".join(f"{name} {100 * p.fraction:g}% x {p.runs} run{'s' if p.runs > 1 else ''}"
                                  for name, p in self.probes.items())
            how.append(f"a timed probe per shape, of at most one program group, on part of its budget "
                       f"({fractions})")
        missing = sum(t is None for t in self.chunks.values())
        if missing == len(self.chunks):
            return "no estimate on this machine: no chunk has a stored run or could be probed"
        bounded = {name: p for name, p in self.probes.items() if p.upper_bound}
        text = (f"estimate on this machine: {'at most' if bounded else 'about'} {duration(self.total_s)} "
                f"with {self.workers} worker{'s' if self.workers > 1 else ''}")
        if self.stored_runs:
            text += f", {duration(self.left_s)} of it still to train"
        text += f" (from {' and '.join(how) or 'nothing'})"
        if missing:
            text += f"; {missing} chunk(s) could not be probed and are not counted"
        if self.start_s:
            text += (f"\n  of which {duration(self.start_s)} is starting processes "
                     "(each imports heurl and JAX)")
        if self.probes:
            cost_s = sum(p.cost_s for p in self.probes.values())
            text += f"\n  the probes took {duration(cost_s)} of this check"
        for name, probe in bounded.items():
            text += (f"\n  {name}: its time follows its episodes' steps, and the probe's untrained policy "
                     f"played {probe.mean_length:.0f} steps per training episode; a policy that learns to "
                     "end them sooner trains faster, by as much as its episodes shorten (the probe cannot "
                     "know how soon), so this part is an upper bound")
        return text


def duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 10 * 60:
        return f"{seconds / 60:.1f} min"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def shape_of(chunk: Chunk) -> tuple:
    run = chunk.runs[0]
    return run.task, run.algorithm, static_part(run.config), chunk.batch


def estimate_study(chunks: list[Chunk], workers: int, out=None, probe: bool = True) -> StudyEstimate:
    """Estimate every chunk's time (stored wall times in ``out`` first, then probes) and the pool's."""
    stored_records = _stored_records(out) if out is not None else {}
    times: dict[str, ChunkTime | None] = {}
    by_shape: dict[tuple, ChunkTime] = {}
    compile_s: dict[tuple, float] = {}  # a chunk whose worker had compiled its shape before stored ~0
    for chunk in chunks:  # stored wall times first, so that a probe is made only where none fits
        record = next((stored_records[r.run_id] for r in chunk.runs if r.run_id in stored_records), None)
        if record is not None:
            info = record["chunk"]
            times[chunk.chunk_id] = ChunkTime(0.0, info["train_s"] * chunk.batch / info["batch"], "stored")
            compile_s[shape_of(chunk)] = max(compile_s.get(shape_of(chunk), 0.0), info["compile_s"])
    for chunk in chunks:
        time = times.get(chunk.chunk_id)
        if time is not None:
            times[chunk.chunk_id] = time = dataclasses.replace(time, compile_s=compile_s[shape_of(chunk)])
            by_shape.setdefault(shape_of(chunk), time)
    probes, starts = {}, []
    with contextlib.closing(ProbeProcess()) as process:
        for chunk in chunks:
            if chunk.chunk_id in times:
                continue
            shape = shape_of(chunk)
            if shape not in by_shape and probe:
                probed = _probe(chunk, process)
                if probed is not None:
                    by_shape[shape], probes[chunk.runs[0].label], start_s = probed
                    starts.append(start_s)
            times[chunk.chunk_id] = by_shape.get(shape)
    known = [(c, times[c.chunk_id]) for c in chunks if times[c.chunk_id] is not None]
    stored = set(stored_records)
    left = [(c, t) for c, t in known if not all(r.run_id in stored for r in c.runs)]
    workers = max(1, min(workers, len(chunks)))
    # ``study run``'s own process, then (in parallel) its workers, start as the probes' process did
    start_s = (starts[0] if starts else 0.0) * (2 if workers > 1 else 1)
    return StudyEstimate(times, start_s + _pool_time(known, workers), start_s + _pool_time(left, workers),
                         workers, sum(r.run_id in stored for c in chunks for r in c.runs), probes, start_s)


def _stored_records(out) -> dict[str, dict]:
    return {run_id: result.record for run_id, result in ResultStore(out).load().items()}


def _probe(chunk: Chunk, process: ProbeProcess) -> tuple[ChunkTime, Probe, float] | None:
    """Train ``probe_chunk(chunk, fraction)`` at the first valid fraction: its time scaled back to the
    chunk, what the probe was, and how long ``process`` took to start (0 after its first probe)."""
    for fraction in PROBE_FRACTIONS:
        probe = probe_chunk(chunk, fraction)
        if probe is None:
            continue
        runs = probe.runs
        result, cost_s = trained_apart(probe, process)
        record, arrays = result.record["chunk"], result.arrays
        # the chunk trains groups of its width, each costing the probe's runs' time per run
        width = chunk_width(chunk)
        groups = math.ceil(chunk.batch / width) * width / len(runs)
        scale = work(chunk.runs[0].config, arrays) / work(runs[0].config, arrays) * groups
        episodes = hasattr(runs[0].config, "episodes")
        lengths = arrays.get("train/length") if episodes else None
        follows_steps = episodes and ("train/steps" in arrays or envs.steps_on_host(chunk.env.name))
        mean_length = float(np.mean(lengths)) if lengths is not None else math.nan
        info = Probe(fraction, len(runs), cost_s, mean_length, bool(follows_steps))
        start_s = max(0.0, cost_s - record["compile_s"] - record["train_s"])
        return ChunkTime(record["compile_s"], record["train_s"] * scale, "probe"), info, start_s
    return None


def probe_chunk(chunk: Chunk, fraction: float) -> Chunk | None:
    """What a probe of ``chunk`` at ``fraction`` of its budget trains: its first runs side by side, at most
    a program group's and ``PROBE_UNITS`` budget units in all (one run at least); None where that
    fraction gives no valid configuration."""
    try:
        config = probe_config(chunk.runs[0].config, fraction)
    except ConfigError:
        return None
    count = max(1, min(chunk_width(chunk), PROBE_UNITS // trained_units(config)))
    runs = tuple(dataclasses.replace(r, config=probe_config(r.config, fraction)) for r in chunk.runs[:count])
    return dataclasses.replace(chunk, runs=runs, batch=len(runs), vmap_runs=len(runs))


class ProbeProcess:
    """One process, started at the first probe, that trains a check's probes one after another as a pool
    worker trains its chunks: its first compile starts from nothing as a worker's does, where one in the
    checking process reuses what the check traced before (seconds of a minute-long compile), and its later
    ones reuse what the earlier ones traced, as a worker's do. One process, not one per probe: starting
    one (importing heurl and JAX) took 7 of the 13 minutes of a HEPO probe at load 14 (issue 22)."""

    def __init__(self):
        self._pool: ProcessPoolExecutor | None = None

    def trained(self, chunk: Chunk) -> tuple[RunResult, float]:
        """``chunk``'s first result and the wall time to it, from starting the process if it starts now."""
        start = time.perf_counter()
        if self._pool is None:
            self._pool = ProcessPoolExecutor(1, mp_context=get_context("spawn"), initializer=worker_started,
                                             initargs=(os.getpid(), None))
        return self._pool.submit(train_chunk, chunk).result()[0], time.perf_counter() - start

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()


def trained_apart(chunk: Chunk, process: ProbeProcess) -> tuple[RunResult, float]:
    """``chunk``'s first result, trained apart from this process in ``process``, and the wall time to it."""
    return process.trained(chunk)


def probe_config(config, fraction: float):
    """``config`` on ``fraction`` of its budget, evaluated once at its end where that is a valid config
    (a few evaluations cost the probe little next to its training, whatever their weight in ``work``)."""
    if fraction == 1:  # the run's own config: its time needs no scaling, its evaluations included
        return config
    scaled = _scaled(config, fraction)
    budget = _budget(scaled)
    if hasattr(scaled, "eval_every") and scaled.eval_every != budget:
        once = dataclasses.replace(scaled, eval_every=budget)
        try:
            if hasattr(once, "check"):
                once.check()
            return once
        except ConfigError:
            pass
    return scaled


def _budget(config) -> int:
    return config.episodes if hasattr(config, "episodes") else config.total_timesteps


def trained_units(config) -> int:
    """The budget units a run of ``config`` trains: a learner of iterations (PPO, HEPO) trains whole ones,
    so a probe's 1,966 steps of 1,024-step iterations train 1,024 (counting 1,966 made the estimate of
    such a chunk's training half of what it is)."""
    if hasattr(config, "num_iterations"):
        return config.num_iterations * config.batch_size
    return _budget(config)


def work(config, probe_arrays: dict) -> float:
    """A run's training units (its budget) plus its evaluations' (``eval_episodes`` each, in steps for a
    budget in steps: as long as the probe's evaluation episodes were)."""
    budget = trained_units(config)
    if not hasattr(config, "eval_every"):
        return float(budget)
    per_episode = 1.0 if hasattr(config, "episodes") else float(np.mean(probe_arrays.get("eval/length", 1.0)))
    # a learner of iterations (PPO, HEPO) evaluates at most once per iteration
    evaluations = min(budget // config.eval_every, getattr(config, "num_iterations", math.inf))
    return budget + evaluations * getattr(config, "eval_episodes", 1) * per_episode


def _scaled(config, fraction: float):
    changes = {name: max(1, round(getattr(config, name) * fraction)) for name in SCALED_FIELDS
               if hasattr(config, name) and getattr(config, name) > 0}
    scaled = dataclasses.replace(config, **changes)
    if hasattr(scaled, "check"):
        scaled.check()
    return scaled


def _pool_time(chunks: list[tuple[Chunk, ChunkTime]], workers: int) -> float:
    """Chunks in order to the first free worker; a worker compiles each program shape once."""
    free = [0.0] * workers
    compiled: list[set] = [set() for _ in range(workers)]
    for chunk, time in chunks:
        worker = min(range(workers), key=free.__getitem__)
        shape = shape_of(chunk)[:3]
        free[worker] += time.train_s + (time.compile_s if shape not in compiled[worker] else 0.0)
        compiled[worker].add(shape)
    return max(free, default=0.0)
