"""Whether a built heuristic recommends a route: the report's route columns appear only where it does.

A heuristic without a route answers ``on_route`` with a constant (``never_on_route``, heurl's default
for a user's heuristic that leaves it out); one with a route reads the state. Tracing ``on_route`` once
on the shape of the environment's state tells the two apart, whatever the heuristic's kind.
"""

from __future__ import annotations

import jax


def recommends_route(heuristic, env) -> bool:
    """True where ``heuristic.on_route`` depends on the state it is given."""
    on_route = getattr(heuristic, "on_route", None)
    if on_route is None:
        return False
    _, state = jax.eval_shape(env.reset, jax.random.key(0))
    jaxpr = jax.make_jaxpr(on_route)(state).jaxpr
    live = set(jaxpr.invars)
    for equation in jaxpr.eqns:
        if any(_is_var(v) and v in live for v in equation.invars):
            live.update(equation.outvars)
    return any(_is_var(v) and v in live for v in jaxpr.outvars)


def _is_var(atom) -> bool:
    return type(atom).__name__ != "Literal"  # a constant written into the program
