import os

# Tests run two per core under xdist; one XLA thread each (what heurl sets) keeps them from oversubscribing.
os.environ.setdefault("PJRT_NPROC", "1")
