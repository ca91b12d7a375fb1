"""The one exception heurl raises for bad input, so callers can tell it from a bug."""

from __future__ import annotations

import reprlib

# A message is one line a reader takes in at a glance: a value written into it (a whole list, a YAML
# alias expanded a million times) is cut to this many characters, and every part to one line.
MAX_PART = 200
# A fix may list everything valid in full (every key of a section: PPO has 25), names the code bounds.
MAX_FIX = 1_000

_short = reprlib.Repr()
_short.maxlevel, _short.maxstring, _short.maxother, _short.maxlong = 3, 60, 60, 40
_short.maxlist = _short.maxtuple = _short.maxdict = _short.maxset = 8


def shown(value) -> str:
    """``repr(value)`` abridged (nested and long values elided with ...), for quoting in a message.

    Its cost is bounded whatever the value: a value that shares subtrees (a YAML alias bomb) is
    never walked in full, as ``repr`` would.
    """
    try:
        return _short.repr(value)
    except ValueError:  # an int past Python's digit limit for str()
        return f"<an integer of {value.bit_length()} bits>"


def one_line(text: str, limit: int = MAX_PART) -> str:
    """``text`` on one line (whitespace runs become one space), cut to ``limit`` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


class ConfigError(ValueError):
    """Bad input found before any run starts.

    The message names the offending field (as a dotted path, e.g. ``env.desc[3]``) and says
    how to fix it. Each part is kept to one short line (``one_line``), so printing any ConfigError
    prints one line, whatever value went into it.
    """

    def __init__(self, field: str, problem: str, fix: str | None = None):
        self.field = one_line(field)
        self.problem = one_line(problem)
        self.fix = one_line(fix, MAX_FIX) if fix else fix
        message = f"{self.field}: {self.problem}"
        if self.fix:
            message += f" ({self.fix})"
        super().__init__(message)

    def __reduce__(self):
        # raised in a worker or probe process, it crosses back to the driver by pickle
        return type(self), (self.field, self.problem, self.fix)
