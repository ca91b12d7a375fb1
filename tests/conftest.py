import os

# Tests run two per core under xdist; one XLA thread each keeps them from oversubscribing the CPU.
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
