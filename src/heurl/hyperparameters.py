"""Typed hyperparameter dataclasses that are also JAX pytrees.

The rule that lets a whole study train as one compiled program: **float fields are pytree leaves**
(runs of one program may differ in them: learning rates, discounts, exploration rates), while
**every other field is static** (integers, choices and flags shape the program, so runs that differ
in them compile separately).

    @hyperparameters
    class QLearningConfig:
        alpha: float = param(0.02, within=(0.0, 1.0))
        episodes: int = param(10_000, within=(1, None))
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

import jax


def param(default: Any, *, within: tuple[float | None, float | None] | None = None, doc: str = ""):
    """A hyperparameter field with an optional closed range that config loading enforces."""
    return dataclasses.field(default=default, metadata={"within": within, "doc": doc})


def hyperparameters(cls):
    """Make ``cls`` a frozen dataclass and register it as a pytree (floats traced, the rest static)."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    traced = [n for n in names if hints[n] is float]
    jax.tree_util.register_dataclass(cls, data_fields=traced, meta_fields=[n for n in names if n not in traced])
    cls.traced_fields = tuple(traced)
    return cls


def static_part(config) -> tuple:
    """What must be equal for two configs to share one compiled program."""
    return tuple((n, getattr(config, n)) for n in sorted(f.name for f in dataclasses.fields(config))
                 if n not in config.traced_fields)
