"""Compiled programs that play a stored policy, kept for the life of the process.

Evaluating and rendering compile a program per call; the policies of one study share a handful of them, so
each is compiled once and kept, by what determines it (as ``heurl.study.execution.execute`` keeps its train
programs, by the same ``config.program_identity``): the algorithm, its static hyperparameters, the task
(its spec, and the folder its import paths resolve in, which the spec's ``repr`` leaves out), what the
program does (``what``: its kind, episode count, deterministic flag), and the types of its arguments.
What may differ between the runs that share a program (the policy's parameters, the float
hyperparameters, the heuristic's parameters, the key) is an argument, never a constant folded into it,
so a shared program gives each run the bits its own would.
"""

from __future__ import annotations

from collections.abc import Callable

import jax

from heurl.policy.stored import StoredRun
from heurl.study.file.config import program_identity

_programs: dict = {}  # compiled programs of this process, by program_key


def program_key(run: StoredRun, what: tuple, args: tuple) -> tuple:
    """What the program ``what`` of ``run``'s policy, called with ``args``, depends on."""
    return (program_identity(run.spec.algorithm, run.spec.config, run.task.env, run.task.heuristic), what,
            jax.tree.structure(args), tuple(map(jax.typeof, jax.tree.leaves(args))))


def compiled_program(run: StoredRun, what: tuple, function: Callable, *args):
    """``function`` compiled for ``args``, once per ``program_key`` in this process. ``function`` must
    read what differs between runs from its arguments only."""
    key = program_key(run, what, args)
    if key not in _programs:
        _programs[key] = jax.jit(function).lower(*args).compile()
    return _programs[key]
