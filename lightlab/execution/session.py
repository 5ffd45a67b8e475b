"""
Sessions
========

A :class:`Session` is how one run executes its units: the backend, the workers' set-up, the unit
store of ``--resume``, the pool its phases share once it is opened (so that the workers start, and
load Mitsuba, once per run, not once per phase) and the journal of each phase's outcome (what the
results document's ``execution`` block reports). The functions that cut their work into units
(the stability suite, the self-test, the benchmark, the report) take a session and run their units
with :meth:`Session.run`; without one, they run in this process.

- :class:`Session`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from lightlab.execution.backends import Backend, Init
from lightlab.execution.units import RunOutcome, Unit, UnitStore, UnitTimes, run_units

__all__ = ["Session"]


@dataclass
class Session:
    """One run's way of running units.

    Parameters
    ----------
    backend
        Where units run (default: this process).
    init
        The workers' set-up, ``(function, arguments)`` (:data:`lightlab.execution.backends.Init`).
    store
        Finished units kept and reused (``--resume``), or None.
    times
        The units' seconds of earlier runs (:class:`~lightlab.execution.units.UnitTimes`): the
        longest start first.

    Examples
    --------
    >>> from lightlab.execution.units import empty_unit
    >>> s = Session()
    >>> s.run([Unit("a", empty_unit, ("a",))], "demo", progress=False).results()
    [{'id': 'a'}]
    >>> [(label, len(o.records)) for label, o in s.journal]
    [('demo', 1)]
    """

    backend: Backend = field(default_factory=Backend)
    init: Init = None
    store: UnitStore | None = None
    times: UnitTimes | None = None
    pool: Any = None
    journal: list[tuple[str, RunOutcome]] = field(default_factory=list)

    @contextmanager
    def opened(self) -> Iterator["Session"]:
        """The session with its backend open (one pool for every phase run inside), closed on exit."""
        if self.backend.kind == "serial" or self.pool is not None:
            yield self
            return
        with self.backend.open(self.init) as pool:
            self.pool = pool
            try:
                yield self
            finally:
                self.pool = None

    def threads_per_worker(self) -> int | None:
        """Dr.Jit threads per worker (:meth:`Backend.threads_per_worker`)."""
        return self.backend.threads_per_worker()

    def run(self, units: Sequence[Unit], label: str, progress: bool | None = None,
            on_result: Callable[[dict], None] | None = None, summary: bool | None = None) -> RunOutcome:
        """:func:`lightlab.execution.run_units` on this session (its pool when open), recorded in
        :attr:`journal`; ``summary`` defaults to printing the final line when progress is shown."""
        outcome = run_units(units, self.backend, label=label, init=self.init, store=self.store, progress=progress,
                            on_result=on_result, summary=progress is not False if summary is None else summary,
                            pool=self.pool, times=self.times)
        self.journal.append((label, outcome))
        return outcome
