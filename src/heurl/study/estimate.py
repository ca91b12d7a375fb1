"""How long a study takes on this machine, before it runs: ``heurl study check``'s estimate.

Each chunk's time is compile time plus training time, taken from the best source there is:

- **stored wall times** (``check --out DIR``): a chunk of which a run is stored took what its record
  says (``chunk.compile_s``, ``chunk.train_s``); a chunk of the same program shape (task, algorithm,
  static hyperparameters) with nothing stored takes as long per run;
- **a probe** for the shapes left: one program group of the chunk (the runs it trains side by side)
  trains ``PROBE_FRACTION`` of its budget (every budget field and ``learning_starts`` scaled, so the
  share of steps that learn stays), here, and its training time is scaled back up by the budget and
  the number of groups. Compiling the probe's program stands for compiling the chunk's.

The study's time is then the pool's: chunks go in plan order to the first free worker, and a worker
compiles each program shape once. A probe runs in this process with XLA's threads, where the pool's
workers run one thread each, and a learner's cost per step can change over training (a policy that
finds the goal ends episodes sooner), so the estimate is a guide, not a promise.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from heurl.errors import ConfigError
from heurl.hyperparameters import static_part
from heurl.study.execute import chunk_width, train_chunk
from heurl.study.plan import Chunk
from heurl.study.store import ResultStore

PROBE_FRACTIONS = (0.01, 0.03, 0.1)  # the first whose scaled configuration is valid
SCALED_FIELDS = ("total_timesteps", "episodes", "eval_every", "learning_starts")


@dataclass(frozen=True)
class ChunkTime:
    compile_s: float
    train_s: float
    source: str  # "stored" or "probe"


@dataclass(frozen=True)
class StudyEstimate:
    chunks: dict[str, ChunkTime | None]  # by chunk id; None where no probe could be made
    total_s: float  # the whole study, with ``workers`` processes
    left_s: float  # the chunks with runs not yet stored
    workers: int
    stored_runs: int
    probe_fraction: dict[str, float]  # program shape label -> budget fraction its probe trained

    def describe(self) -> str:
        sources = {t.source for t in self.chunks.values() if t is not None}
        how = []
        if "stored" in sources:
            how.append(f"stored wall times of {self.stored_runs} runs")
        if "probe" in sources:
            fractions = ", ".join(f"{name} {100 * f:g}%" for name, f in self.probe_fraction.items())
            how.append(f"a timed probe of one program group per shape, on part of its budget ({fractions})")
        missing = sum(t is None for t in self.chunks.values())
        text = (f"estimate on this machine: about {duration(self.total_s)} with {self.workers} worker"
                f"{'s' if self.workers > 1 else ''}")
        if self.stored_runs:
            text += f", {duration(self.left_s)} of it still to train"
        text += f" (from {' and '.join(how) or 'nothing'})"
        if missing:
            text += f"; {missing} chunk(s) could not be probed and are not counted"
        return text


def duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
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
    fractions = {}
    for chunk in chunks:
        if chunk.chunk_id in times:
            continue
        shape = shape_of(chunk)
        if shape not in by_shape and probe:
            probed = _probe(chunk)
            if probed is not None:
                by_shape[shape], fractions[chunk.runs[0].label] = probed
        times[chunk.chunk_id] = by_shape.get(shape)
    known = [(c, times[c.chunk_id]) for c in chunks if times[c.chunk_id] is not None]
    stored = set(stored_records)
    left = [(c, t) for c, t in known if not all(r.run_id in stored for r in c.runs)]
    workers = max(1, min(workers, len(chunks)))
    return StudyEstimate(times, _pool_time(known, workers), _pool_time(left, workers), workers,
                         sum(r.run_id in stored for c in chunks for r in c.runs), fractions)


def _stored_records(out) -> dict[str, dict]:
    return {run_id: result.record for run_id, result in ResultStore(out).load().items()}


def _probe(chunk: Chunk) -> tuple[ChunkTime, float] | None:
    """Train one program group of ``chunk`` on a fraction of its budget; its time scaled back to the chunk."""
    width = chunk_width(chunk)
    groups = math.ceil(chunk.batch / width)
    for fraction in PROBE_FRACTIONS:
        try:
            runs = tuple(dataclasses.replace(r, config=_scaled(r.config, fraction))
                         for r in chunk.runs[:width])
        except ConfigError:
            continue
        probe = dataclasses.replace(chunk, runs=runs, batch=len(runs), vmap_runs=width)
        record = train_chunk(probe)[0].record["chunk"]
        return ChunkTime(record["compile_s"], record["train_s"] * groups / fraction, "probe"), fraction
    return None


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
