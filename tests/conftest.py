import atexit
import os
import shutil
import tempfile

# Tests run two per core under xdist; one XLA thread each (what heurl sets) keeps them from oversubscribing.
os.environ.setdefault("PJRT_NPROC", "1")

# Most of the fast tier's time is XLA compiling the same learners again: in the other xdist worker, in
# the `heurl` subprocesses that the CLI tests start, and in jitted closures built anew per test. One
# persistent compilation cache for the session (made by the first process, inherited by the workers and
# subprocesses, removed at its exit) compiles each program once. A cached executable is the compiled
# binary itself, so the bits are those of a fresh compile; each session starts empty, so nothing carries
# over between runs of the suite. HEURL_TEST_COMPILE_CACHE=0 turns it off.
if os.environ.get("HEURL_TEST_COMPILE_CACHE", "1") != "0" and "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _cache = tempfile.mkdtemp(prefix="heurl-test-xla-cache-")
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _cache
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
