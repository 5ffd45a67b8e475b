"""
Progress
========

Progress of long work on stderr: a bar (tqdm, the only importer of it) when stderr is a terminal,
and otherwise plain lines, so that CI logs and log files show life: one line when a phase ends
(``lightlab: scenes: 16/16 done, 91 s``) and, while it runs, one every :data:`LINE_INTERVAL_S`
seconds (``lightlab: scenes: 7/16 done, 41 s``). Standard output stays for results.

- :func:`progress_bar` a context manager yielding an ``update(done, total[, failed])`` callback;
  :data:`LINE_INTERVAL_S`; :class:`Phases` numbers the phases of a run (``phase 2/7 energy``).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from lightlab import interrupt

__all__ = ["progress_bar", "Phases", "LINE_INTERVAL_S"]

LINE_INTERVAL_S = 15.0
"""Seconds between two plain progress lines of a running phase."""


class Phases:
    """The phases a run will go through, in order, so that each progress label says where the run
    is: ``phase 2/7 energy``.

    Examples
    --------
    >>> plan = Phases(["scenes", "energy", None, "colour"])  # None: a phase this run leaves out
    >>> plan("energy"), plan("colour"), len(plan)
    ('phase 2/3 energy', 'phase 3/3 colour', 3)
    """

    def __init__(self, names):
        self.names = [n for n in names if n]

    def __len__(self) -> int:
        return len(self.names)

    def __call__(self, name: str) -> str:
        return f"phase {self.names.index(name) + 1}/{len(self.names)} {name}"


@contextmanager
def progress_bar(description: str, total: int, enabled: bool | None = None,
                 interval_s: float = LINE_INTERVAL_S) -> Iterator[Callable[..., None]]:
    """Progress of ``total`` units of work, as a callback ``update(done, total)``.

    Parameters
    ----------
    description
        The phase's label.
    total
        Units of work.
    enabled
        ``True``: a bar (terminal) or lines (otherwise), as stderr is; ``False``: nothing; default
        ``None``: the same as ``True``.
    interval_s
        Seconds between the plain lines of a running phase.

    Examples
    --------
    >>> with progress_bar("render", 4, enabled=False) as update:
    ...     update(4, 4)
    """
    interrupt.check()  # an interrupt swallowed by the phase before stops the run here
    yield from _progress(description, total, enabled, interval_s)
    interrupt.check()  # ... or one swallowed by this phase


def _progress(description: str, total: int, enabled: bool | None, interval_s: float) -> Iterator[Callable[..., None]]:
    if enabled is False:
        yield lambda done, total, failed=0: None
        return
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, desc=description, file=sys.stderr, leave=False, dynamic_ncols=True)

        def update(done: int, total_now: int, failed: int = 0) -> None:
            bar.total = total_now
            bar.n = done
            if failed:
                bar.set_postfix_str(f"{failed} failed", refresh=False)
            bar.refresh()

        try:
            yield update
        finally:
            bar.close()
        return
    yield from _lines(description, total, interval_s)


def _lines(description: str, total: int, interval_s: float) -> Iterator[Callable[..., None]]:
    """Plain progress lines: every ``interval_s`` while the phase runs, and one when it ends."""
    start = time.monotonic()
    state = {"done": 0, "total": total, "failed": 0}
    stop = threading.Event()

    def line() -> None:
        failed = f", {state['failed']} failed" if state["failed"] else ""
        print(f"lightlab: {description}: {state['done']}/{state['total']} done{failed}, {time.monotonic() - start:.0f} s",
              file=sys.stderr, flush=True)

    def beat() -> None:
        while not stop.wait(interval_s):
            line()

    def update(done: int, total_now: int, failed: int = 0) -> None:
        state["done"], state["total"], state["failed"] = done, total_now, failed

    ticker = threading.Thread(target=beat, name="lightlab-progress", daemon=True)
    ticker.start()
    finished = False
    try:
        yield update
        finished = True
    finally:
        stop.set()
        ticker.join()
        if finished:
            line()
