"""
Interrupts
==========

Ctrl-C must stop a run, whatever code it lands in. Python turns SIGINT into ``KeyboardInterrupt``
in the main thread, but an interrupt that lands while Mitsuba or Dr.Jit is running C++ code can
come back as another exception (a ``SystemError`` "returned a result with an exception set", a
Dr.Jit error), which a caller that tolerates a failing Mitsuba call then records and carries on
from: the interrupt is lost and the run finishes as if nothing had happened.

:func:`install` (called by the ``lightlab`` command) replaces the SIGINT handler with one that
remembers the interrupt before raising ``KeyboardInterrupt`` as usual; :func:`check` raises
``KeyboardInterrupt`` again if one was remembered. Long work calls :func:`check` at its boundaries
(:func:`lightlab.progress.progress_bar` at the start and end of every phase, the report's
publication before it renames anything into place), so a swallowed interrupt stops the run at the
next boundary at the latest, with nothing half-written.

- :func:`install`, :func:`check`, :func:`interrupted`.
"""

from __future__ import annotations

import signal
import threading

__all__ = ["install", "check", "interrupted"]

_SEEN = threading.Event()


def _handler(signum, frame) -> None:
    _SEEN.set()
    raise KeyboardInterrupt


def install() -> None:
    """Remember every SIGINT from now on (and raise ``KeyboardInterrupt``, as Python's default
    handler does). Only the main thread may install a handler; elsewhere this does nothing."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, _handler)


def interrupted() -> bool:
    """Whether a SIGINT arrived since :func:`install`.

    >>> interrupted()
    False
    """
    return _SEEN.is_set()


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT arrived (even one whose exception was swallowed)."""
    if _SEEN.is_set():
        raise KeyboardInterrupt
