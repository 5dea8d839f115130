"""Ctrl-C and SIGTERM for the commands: both stop a command the same way (exit 130, one
line, finished frames kept), from its first moment on.

While a command runs (:func:`handled`), SIGINT and SIGTERM raise ``KeyboardInterrupt``
and are also latched. Some libraries catch ``BaseException`` around their optional
imports (trimesh does), and so swallow a Ctrl-C that comes while they are imported:
without the latch, ``sphsolid run`` stopped in its first seconds would go on to finish
its run with exit 0. :func:`check`, called at safe points (after the scene is loaded,
after every frame), raises the latched stop again.
"""
from __future__ import annotations

import signal
import sys
import threading
from contextlib import contextmanager

_caught: list[int] = []


def _stop(signum, frame):
    _caught.append(signum)
    raise KeyboardInterrupt


@contextmanager
def handled():
    """SIGINT and SIGTERM stop the command (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _caught.clear()
    before = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    hook = sys.unraisablehook
    sys.unraisablehook = _unraisable
    try:
        yield
    finally:
        for s, h in before.items():
            signal.signal(s, h)
        sys.unraisablehook = hook
        _caught.clear()


def _unraisable(info) -> None:
    """A stop that Python could not raise, because its handler ran inside a callback from
    C (llvmlite's object-cache callback while Numba compiles or loads its cache), is
    latched already and raised again at the next :func:`check`; Python's "Exception
    ignored ... Traceback ... KeyboardInterrupt" on stderr is not shown for it, so that
    a stop during start-up ends in one line (test_stopped_during_start_up). A stop that
    lands while such a library builds an object leaves it half made, and its finalizer
    then fails as it is collected (llvmlite's ``ObjectRef.__del__``: "no attribute
    '_as_parameter_'"): once a stop is latched, a finalizer's error is not shown either.
    Anything else goes to Python's own hook."""
    if _caught and (isinstance(info.exc_value, KeyboardInterrupt)
                    or getattr(info.object, "__name__", "") == "__del__"):
        return
    sys.__unraisablehook__(info)


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a stop signal came and was swallowed since."""
    if _caught:
        raise KeyboardInterrupt


@contextmanager
def deferred():
    """Within: SIGINT and SIGTERM are latched, not raised, so that a final record is written
    whole; a stop that came meanwhile is raised by :func:`check` later, like a swallowed
    one (main thread only; elsewhere a no-op). Used while ``run`` writes its record after
    a stop or a failure, so that a second Ctrl-C there cannot leave ``run.json`` at
    status "running"."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {s: signal.signal(s, lambda signum, frame: _caught.append(signum))
              for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in before.items():
            signal.signal(s, h)
