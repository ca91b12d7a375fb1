"""Train chunks of runs: each chunk is one jitted program of ``train``; chunks run in a process pool.

A chunk's program trains ``vmap_width`` runs side by side (``vmap``) and the groups of them one
after another (``lax.map``), all in one compiled program; a run's results do not depend on the width.

The backend only moves chunks to processes and results back; what a chunk computes depends on the
chunk alone, so results do not depend on the number of workers or on which runs were stored
before a resume.
"""

from __future__ import annotations

import contextlib
import math
import os
import platform
import queue
import re
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from datetime import datetime, timezone
from importlib import metadata
from multiprocessing import get_context

import jax
import numpy as np

from heurl import envs
from heurl.algos.registry import algorithm
from heurl.algos.trained_policy import split_outputs
from heurl.study.execution import progress
from heurl.study.execution.devices import XLA_CPU_THREADS, binding_queue
from heurl.study.execution.pool_worker import worker_started
from heurl.study.file.config import heuristic_for, program_identity
from heurl.study.planning.plan import Chunk
from heurl.study.storage.policies import TrainedRun
from heurl.study.storage.store import RunResult

PROGRESS_POLL_S = 0.25  # how often the parent moves the workers' progress reports to the bars
PACKAGES = ("heurl", "jax", "jaxlib", "flax", "optax", "numpy", "scipy", "pyarrow")
_programs: dict = {}  # compiled train programs of this process, by chunk shape


def provenance() -> dict:
    """Package versions and hardware, kept with every run."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    versions["python"] = platform.python_version()
    device = jax.devices()[0]
    return dict(versions=versions, hardware=dict(
        machine=platform.machine(), processor=_cpu_model(), cpu_count=os.cpu_count(), system=platform.system(),
        node=platform.node(), jax_backend=jax.default_backend(), device=device.device_kind,
        simd=_simd_features(), xla_cpu_threads=os.environ.get(XLA_CPU_THREADS)))


def _cpu_model() -> str:
    with contextlib.suppress(OSError):
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor()


SIMD_FLAG = re.compile(r"(sse|ssse|avx|fma|amx|f16c|neon|asimd|sve|sme(\d|_|$))")


def _simd_features() -> str:
    """The CPU's vector instruction sets (x86 ``flags``, Arm ``Features``): float rounding, hence a run's
    bits, can differ between CPUs whose XLA kernels use different ones."""
    with contextlib.suppress(OSError):
        for line in open("/proc/cpuinfo"):
            if line.startswith(("flags", "Features")):
                return " ".join(f for f in line.split(":", 1)[1].split() if SIMD_FLAG.match(f))
    return ""


def _stack(items):
    return jax.tree.map(lambda *xs: np.stack(xs), *items)


def vmap_width(algorithm_name: str, requested: int, runs: int, on_host: bool = False) -> int:
    """How many of ``runs`` runs one program trains side by side: ``requested``, or with 0 the
    algorithm's choice on this backend (``Algorithm.cpu_vmap_runs`` on a CPU, all of them elsewhere).

    On a task that steps on the host (``on_host``: ``envs.steps_on_host``) the choice is all of them
    wherever: each step is one callback for every vmapped run, whose fixed cost outweighs what the
    wider program costs (DQN on Taxi: 8 runs vmapped trained 4.5x faster than in turns,
    docs/benchmarks.md)."""
    cpu = jax.default_backend() == "cpu" and not on_host
    width = requested or (algorithm(algorithm_name).cpu_vmap_runs if cpu else 0)
    return min(width or runs, runs)


def chunk_width(chunk: Chunk) -> int:
    """``vmap_width`` of ``chunk``'s runs."""
    return vmap_width(chunk.algorithm, chunk.vmap_runs, chunk.batch, envs.steps_on_host(chunk.env.name))


def runs_program(train: Callable, width: int) -> Callable:
    """A jitted ``(configs, heuristic_params, keys) -> outputs`` over stacked runs, ``width`` side by side."""
    one = lambda run: train(*run)  # noqa: E731
    return jax.jit(lambda *runs: jax.lax.map(one, runs, batch_size=None if width == 1 else width))


def train_chunk(chunk: Chunk) -> list[TrainedRun]:
    """Train every run of ``chunk`` in one compiled program; return their results."""
    algo = algorithm(chunk.algorithm, folder=chunk.env.folder)  # an import path resolves in this process too
    padded = list(chunk.runs) + [chunk.runs[-1]] * (chunk.batch - len(chunk.runs))
    configs = _stack([r.config for r in padded])
    heuristic_params = _stack([r.heuristic_params for r in padded])
    keys = jax.vmap(jax.random.key)(np.array([r.seed for r in padded], dtype=np.uint32))

    width = chunk_width(chunk)
    with progress.chunk_reports(chunk.chunk_id, chunk.batch / math.ceil(chunk.batch / width)) as reporting:
        shape_key = (program_identity(chunk.algorithm, chunk.runs[0].config, chunk.env, chunk.heuristic),
                     chunk.batch, width, reporting)
        start = time.perf_counter()
        if shape_key not in _programs:
            env = chunk.env.build()
            heuristic = heuristic_for(chunk.heuristic, env, chunk.env)
            reports = {"progress": progress.advanced} if reporting and algo.reports_progress else {}
            program = runs_program(lambda c, p, k: algo.train(c, env, heuristic, p, k, **reports), width)
            _programs[shape_key] = program.lower(configs, heuristic_params, keys).compile()
        compile_s = time.perf_counter() - start
        start = time.perf_counter()
        compiled = _programs[shape_key]
        outputs = jax.device_get(jax.block_until_ready(compiled(configs, heuristic_params, keys)))
        outputs, policies = split_outputs(outputs)
        train_s = time.perf_counter() - start

    context = provenance()
    finished = datetime.now(timezone.utc).isoformat(timespec="seconds")
    results = []
    for i, run in enumerate(chunk.runs):
        record = dict(run.describe(), env=dict(name=chunk.env.name, options=chunk.env.options),
                      heuristic=repr(chunk.heuristic), budget_unit=algo.budget_unit, finished_at=finished,
                      wall_time_s=(compile_s + train_s) / len(chunk.runs),
                      chunk=dict(chunk_id=chunk.chunk_id, runs=len(chunk.runs), batch=chunk.batch,
                                 compile_s=compile_s, train_s=train_s, vmap_runs=width), **context)
        results.append(TrainedRun(run.run_id, record, {k: np.asarray(v[i]) for k, v in outputs.items()},
                                  {k: np.asarray(v[i]) for k, v in policies.items()}))
    return results


def _forward(reports, on_progress: Callable[[str, float], None]) -> None:
    with contextlib.suppress(queue.Empty):
        while True:
            on_progress(*reports.get_nowait())


def run_chunks(chunks: Iterable[Chunk], workers: int, on_done: Callable[[Chunk, list[RunResult]], None],
               on_progress: Callable[[str, float], None] | None = None, gpus: Sequence[str] = ()) -> None:
    """Train ``chunks`` with ``workers`` processes (1: in this process), calling ``on_done`` as each ends
    and, given ``on_progress``, ``on_progress(chunk_id, amount)`` as its program reports (``progress``);
    with ``gpus``, each process is bound to one of them (``devices.binding_queue``)."""
    chunks = list(chunks)
    if workers <= 1 or len(chunks) <= 1:
        progress.send_to(None if on_progress is None else (lambda report: on_progress(*report)))
        try:
            for chunk in chunks:
                on_done(chunk, train_chunk(chunk))
        finally:
            progress.send_to(None)
        return
    context, workers = get_context("spawn"), min(workers, len(chunks))
    reports = None if on_progress is None else context.Queue()
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=worker_started,
                               initargs=(os.getpid(), reports, binding_queue(workers, gpus, context)))
    with pool:  # its workers inherit this process's XLA thread count
        pending = {pool.submit(train_chunk, chunk): chunk for chunk in chunks}
        try:
            while pending:
                done, _ = wait(pending, timeout=PROGRESS_POLL_S, return_when=FIRST_COMPLETED)
                if reports is not None:
                    _forward(reports, on_progress)  # before on_done: a stored chunk's late reports are moot
                for future in done:
                    on_done(pending.pop(future), future.result())
        except BaseException:
            for future in pending:
                future.cancel()
            raise
