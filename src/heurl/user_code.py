"""A study's own Python runs when heurl imports it: a ``python`` heuristic's file, a module named by an
import path (``env: {name: "my_task:make_env"}``). Its top-level code runs then, in whatever process
imports it (``study check`` and ``study run``, and each worker), so heurl bounds that import.

``imported(what, field, run)`` calls ``run`` (the import) under a time limit, ``HEURL_IMPORT_TIMEOUT_S``
seconds (60 unless set): a file that loops forever at import is interrupted, and refused with a line
naming the file and the line it was running. A ``sys.exit`` at import is refused the same way, rather
than ending heurl with the file's exit status. Code stuck inside one C call (a C extension that never
returns) cannot be interrupted this way; ``os._exit`` cannot be caught.

On the main thread the limit is a SIGALRM timer, which also interrupts a sleep; in any other thread
(where Python delivers no signal) a watcher thread raises the timeout inside the importing thread
between two of its bytecodes (``PyThreadState_SetAsyncExc``).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import signal
import threading
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from heurl.errors import ConfigError

TIMEOUT_VARIABLE = "HEURL_IMPORT_TIMEOUT_S"
DEFAULT_TIMEOUT_S = 60.0  # a JAX import and a module's set-up take seconds; a minute is no loop's

T = TypeVar("T")
# What this process has imported of a study's own code, in order (for ``study check`` to say so).
imports: list[str] = []


class ImportTimedOut(BaseException):
    """Raised inside user code that ran past the import time limit (a BaseException, so that the
    user's own ``except Exception`` does not swallow it)."""


def import_timeout_s() -> float:
    text = os.environ.get(TIMEOUT_VARIABLE)
    if text is None:
        return DEFAULT_TIMEOUT_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(TIMEOUT_VARIABLE, f"{text!r} is not a positive number of seconds",
                          f"e.g. {TIMEOUT_VARIABLE}=120, or unset it for {DEFAULT_TIMEOUT_S:g}")
    return value


def imported(what: str, field: str, run: Callable[[], T], file: Path | None = None) -> T:
    """``run()``, the import of the study's code ``what`` (a file's or module's name for messages), its
    time bounded and its exit caught; ``file``, where known, is the file whose line a message names."""
    limit = import_timeout_s()
    try:
        with time_limit(limit):
            result = run()
    except ImportTimedOut as error:
        raise ConfigError(field, f"{what} did not finish importing in {limit:g} s (it was running "
                          f"{_where(error, file)})", f"fix its top-level code, or allow more time with "
                          f"{TIMEOUT_VARIABLE}=SECONDS") from None
    except SystemExit as error:
        raise ConfigError(field, f"{what} calls sys.exit({error.code!r}) while it is imported "
                          f"({_where(error, file)})", "take the exit out of its top-level code") from None
    imports.append(what)
    return result


def _where(error: BaseException, file: Path | None) -> str:
    """``line N of NAME``: the deepest frame of the traceback in ``file``, or where no file is known,
    outside Python's import machinery and this module (whose timer raised it)."""
    frames = [f for f in traceback.extract_tb(error.__traceback__)
              if (f.filename == str(file) if file else f.filename not in (__file__, traceback.__file__)
                  and not f.filename.startswith("<frozen"))]
    if not frames:
        return "an unknown line"
    return f"line {frames[-1].lineno} of {Path(frames[-1].filename).name}"


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise ImportTimedOut in this thread once the block has run ``seconds``."""
    if (threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer")
            and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
            and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, signal.SIG_IGN, None)):
        with _alarm(seconds):
            yield
    else:
        with _watcher(seconds):
            yield


@contextlib.contextmanager
def _alarm(seconds: float):
    def expire(signum, frame):
        raise ImportTimedOut

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def _watcher(seconds: float):
    thread, lock, state = threading.get_ident(), threading.Lock(), {"done": False, "fired": False}
    raise_in = ctypes.pythonapi.PyThreadState_SetAsyncExc

    def expire():
        if finished.wait(seconds):
            return
        with lock:
            if not state["done"]:
                state["fired"] = True
                raise_in(ctypes.c_ulong(thread), ctypes.py_object(ImportTimedOut))

    finished = threading.Event()
    watcher = threading.Thread(target=expire, name="heurl-import-limit", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        with lock:
            state["done"] = True
            if state["fired"]:  # raised as the block ended, still pending: it must not escape elsewhere
                raise_in(ctypes.c_ulong(thread), None)
        finished.set()
        watcher.join()
