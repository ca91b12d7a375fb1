"""A run's bits do not depend on how many cores the machine has (docs/studies.md, "Same bits").

XLA's CPU client splits SAC's 256-wide matrix products over as many threads as the process may use
cores, and the split changes their float sums. heurl fixes one thread per process (``PJRT_NPROC``, set
on import), so a run trained on one core equals the same run trained with every core in reach."""

import os
import subprocess
import sys

import pytest

SAC_RUN = """
import hashlib, jax, numpy as np, heurl
run = heurl.train("sac", {"name": "PointMaze", "map": "PM-A", "max_episode_steps": 100}, {"name": "region"},
                  {"total_timesteps": 600, "learning_starts": 300, "eval_every": 300}, seed=3, error_rate=0.2)
digest = hashlib.sha256()
for leaf in jax.tree_util.tree_leaves((run.records, run.policy)):
    digest.update(np.asarray(leaf).tobytes())
print(digest.hexdigest())
"""


def trained_bits(cores: set[int], **environ: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "PJRT_NPROC"} | environ
    done = subprocess.run([sys.executable, "-c", SAC_RUN], env=env, capture_output=True, text=True, check=True,
                          preexec_fn=lambda: os.sched_setaffinity(0, cores), timeout=600)
    return done.stdout.split()[-1]


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs a Linux machine with two cores to choose from")
def test_a_run_is_the_same_bits_on_one_core_and_on_all():
    all_cores = os.sched_getaffinity(0)
    one_core = trained_bits({min(all_cores)})
    assert trained_bits(all_cores) == one_core
    # the control: the thread count heurl fixes is what would otherwise change the bits
    assert trained_bits(all_cores, PJRT_NPROC=str(len(all_cores))) != one_core
