"""The Ray backend: each chunk is a Ray task; the driver stores each chunk as it returns.

A chunk computes the same thing wherever it runs (``execute.train_chunk``), so the backend only moves
chunks: it asks Ray for one CPU per chunk, or one GPU where the cluster has GPUs (so a node with
several GPUs trains as many chunks at once), and hands each result to the same ``on_done`` callback
as the local pool, in the driver, which alone writes the store.

Faults: a chunk whose worker process or node dies is rerun elsewhere by Ray, up to ``retries`` times;
what it had done is lost, nothing else. A chunk that raises fails at once (its program is
deterministic, so it would raise again), and the study ends with ``ChunkFailed`` naming it; the chunks
stored before stay stored, and rerunning the command trains the rest.

Ray is the optional extra ``ray``; this module imports it only when a study uses it.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from heurl.errors import ConfigError
from heurl.study import devices

if TYPE_CHECKING:  # the CLI imports this module for ChunkFailed; JAX and pyarrow load later, if at all
    from heurl.study.plan import Chunk
    from heurl.study.store import RunResult

class ChunkFailed(RuntimeError):
    """A chunk that could not be trained: its runs stay missing, the study ends."""

    def __init__(self, chunk: Chunk, cause: str):
        runs = chunk.runs
        tasks = sorted({r.task for r in runs})
        super().__init__(f"chunk {chunk.chunk_id} ({len(runs)} {runs[0].label} runs on {', '.join(tasks)}, "
                         f"first run {runs[0].run_id}) failed: {cause}")
        self.chunk = chunk


@dataclass(frozen=True)
class RayCluster:
    """A connected Ray instance, and what a chunk asks of it."""

    gpus: int  # GPUs in the cluster; with any, each chunk takes one
    retries: int
    # how long chunks wait for a node with what they need (nodes may join late, or an autoscaler may add
    # them) before the study ends rather than hang: when all worker nodes have died, for instance
    wait_for_nodes_s: float = 300.0

    def task_options(self) -> dict:
        if self.gpus:
            env = devices.gpu_worker_environment(None, 1)  # Ray binds the task to its GPU
            # a fresh worker process per chunk: JAX stays on the GPU it started on, Ray's next task may not
            resources = dict(num_cpus=1, num_gpus=1, max_calls=1)
        else:
            env = devices.cpu_worker_environment()
            resources = dict(num_cpus=1)
        # a worker that dies is retried; an exception is not: the same program would raise it again
        return dict(**resources, max_retries=self.retries, retry_exceptions=False,
                    runtime_env=dict(env_vars=env))

    def run_chunks(self, chunks: Iterable[Chunk], on_done: Callable[[Chunk, list[RunResult]], None],
                   train: Callable[[Chunk], list[RunResult]] | None = None, on_progress=None) -> None:
        """Train ``chunks`` as Ray tasks of ``train``, calling ``on_done`` in this process as each ends.

        Progress inside a chunk stays on its node (``on_progress`` is not called): the bars move as
        chunks are stored."""
        import ray

        if train is None:
            from heurl.study.execute import train_chunk as train
        remote = ray.remote(**self.task_options())(train)
        pending = {remote.remote(chunk): chunk for chunk in chunks}
        resource, lacking_since = ("GPU" if self.gpus else "CPU"), None
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1, timeout=min(5.0, self.wait_for_nodes_s))
                if not done and ray.cluster_resources().get(resource, 0) < 1:
                    lacking_since = lacking_since or time.monotonic()
                    if time.monotonic() - lacking_since > self.wait_for_nodes_s:
                        raise ChunkFailed(next(iter(pending.values())), f"no node of the cluster has had a "
                                          f"{resource} for it for {self.wait_for_nodes_s:g} s")
                elif not done:
                    lacking_since = None
                for ref in done:
                    chunk = pending.pop(ref)
                    on_done(chunk, _result(ray, ref, chunk, self.retries))
        finally:
            for ref in pending:  # an error or Ctrl-C: the other chunks stop too
                ray.cancel(ref, force=True)


def _result(ray, ref, chunk: Chunk, retries: int) -> list[RunResult]:
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as error:
        cause = error.cause if error.cause is not None else error
        raise ChunkFailed(chunk, f"{type(cause).__name__}: {cause}") from error
    except ray.exceptions.RayError as error:  # its worker or node died, every try
        raise ChunkFailed(chunk, f"{type(error).__name__} after {retries} retries: {error}") from error


@contextlib.contextmanager
def ray_cluster(address: str | None, cpus: int, retries: int) -> Iterator[RayCluster]:
    """The Ray cluster at ``address``, or without one a local Ray instance of ``cpus`` CPUs (with its own
    temporary folder, ended on exit); a Ray instance this process already holds is used as it is."""
    try:
        import ray
    except ImportError:
        raise ConfigError("execution.backend", "ray needs Ray, which is not installed",
                          'pip install -e ".[ray]"') from None
    started, temp_dir = False, None
    if not ray.is_initialized():
        if address:
            try:
                ray.init(address=address, logging_level=logging.WARNING)
            except (ConnectionError, ray.exceptions.AuthenticationError) as error:
                raise ConfigError("--address", f"no Ray cluster answered at {address}: {error}",
                                  "start one with `ray start --head`, and give this machine the cluster's "
                                  "token (docs/scale.md)") from None
        else:
            # a short path of its own: Ray's socket paths must fit in 107 bytes
            temp_dir = tempfile.mkdtemp(prefix=f"heurl-ray-{os.getpid()}-", dir="/tmp")
            ray.init(num_cpus=cpus, include_dashboard=False, _temp_dir=temp_dir,
                     logging_level=logging.WARNING)
        started = True
    try:
        yield RayCluster(gpus=int(ray.cluster_resources().get("GPU", 0)), retries=retries)
    finally:
        if started:
            ray.shutdown()
        if temp_dir:
            shutil.rmtree(temp_dir, ignore_errors=True)
