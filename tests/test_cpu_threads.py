"""A run's bits do not depend on how many cores the machine has (docs/studies.md, "Same bits").

XLA's CPU client splits SAC's 256-wide matrix products over as many threads as the process may use
cores, and the split changes their float sums. heurl fixes one thread per process (``PJRT_NPROC``, set
on import), so a run trained on one core equals the same run trained with every core in reach.

The fast tier checks this on the gradient of SAC's critic at its batch of 256, the product the thread
count would split (a few seconds a process); the slow tier on a whole SAC run (half a minute each)."""

import os
import subprocess
import sys

import pytest

# The thread count is fixed when XLA's client starts, so each setting needs a process of its own.
CRITIC_GRADIENT = """
import hashlib, jax, jax.numpy as jnp, numpy as np
import heurl
from heurl.algos import sac
critic = sac.SoftQNetwork()
def gradient(key):
    obs_key, action_key, init_key = jax.random.split(key, 3)
    obs, action = jax.random.normal(obs_key, (256, 4)), jax.random.normal(action_key, (256, 2))
    params = critic.init(init_key, obs, action)
    return jax.grad(lambda p: jnp.sum(critic.apply(p, obs, action) ** 2))(params)
leaves = jax.tree_util.tree_leaves(jax.jit(gradient)(jax.random.key(3)))
"""
SAC_RUN = """
import hashlib, jax, numpy as np, heurl
run = heurl.train("sac", {"name": "PointMaze", "map": "PM-A", "max_episode_steps": 100}, {"name": "region"},
                  {"total_timesteps": 600, "learning_starts": 300, "eval_every": 300}, seed=3, error_rate=0.2)
leaves = jax.tree_util.tree_leaves((run.records, run.policy))
"""
DIGEST = """
digest = hashlib.sha256()
for leaf in leaves:
    digest.update(np.asarray(leaf).tobytes())
print(digest.hexdigest())
"""


def computed_bits(program: str, cores: set[int], **environ: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "PJRT_NPROC"} | environ
    done = subprocess.run([sys.executable, "-c", program + DIGEST], env=env, capture_output=True, text=True,
                          check=True, preexec_fn=lambda: os.sched_setaffinity(0, cores), timeout=600)
    return done.stdout.split()[-1]


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs a Linux machine with two cores to choose from")
@pytest.mark.parametrize("program", [CRITIC_GRADIENT, pytest.param(SAC_RUN, marks=pytest.mark.slow)],
                         ids=["critic_gradient", "sac_run"])
def test_the_bits_are_the_same_on_one_core_and_on_all(program):
    all_cores = os.sched_getaffinity(0)
    one_core = computed_bits(program, {min(all_cores)})
    assert computed_bits(program, all_cores) == one_core
    # the control: the thread count heurl fixes is what would otherwise change the bits
    assert computed_bits(program, all_cores, PJRT_NPROC=str(len(all_cores))) != one_core
