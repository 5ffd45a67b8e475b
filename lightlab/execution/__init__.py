"""
Execution: units of work on one process, on every core, or on a Dask cluster
============================================================================

lightlab's long commands (``report``, ``reference --all``, ``bench``, ``stability``,
``selftest``, ``sweep``) cut their work into small independent **units** (one scene's checks, one
reference render, one BRDF parameter point, one benchmark case), each a plain function
``arguments -> dict`` that runs unchanged:

- **serially** in the calling process (``--workers 1``; the default inside pytest, and the way to
  reproduce a run bit for bit in a debugger),
- on **local processes** (``--workers N``; the default, one per core), through
  :class:`concurrent.futures.ProcessPoolExecutor` with a worker initializer, and a unit whose
  worker process dies retried on a fresh pool,
- on **Dask** (``--scheduler ADDRESS`` for a running cluster, ``--scheduler local:N`` for a
  ``LocalCluster`` of N worker processes), through the ``concurrent.futures`` executor a
  ``distributed.Client`` hands out (:mod:`lightlab.execution.dask_cluster`, the one home of Dask).

Workers are processes, never threads: Mitsuba's variant is process-global and not inherited by
threads. Each worker runs the caller's initializer once (Mitsuba's variant, Dr.Jit's thread count:
workers x threads <= cores). Determinism does not depend on the backend: a unit's seed comes from
its id (:func:`unit_seed`), its result is a plain dict, and the client merges the results sorted
by unit id (:func:`run_units`), writing one file per finished unit atomically
(:class:`UnitStore`) so that ``--resume DIR`` skips the units already done.

- :class:`Backend`, :func:`backend_from_options`, :func:`default_backend`, :func:`usable_cores`;
  :class:`Unit`, :func:`unit_seed`, :class:`UnitStore`, :func:`run_units`, :class:`RunOutcome`;
  :class:`Session` (one run's backend, set-up, store, shared pool and journal).

May import: :mod:`lightlab.errors`, :mod:`lightlab.progress`, :mod:`lightlab.interrupt`,
:mod:`lightlab.io`. What a worker must set up (Mitsuba) is handed in by the caller.
"""

from lightlab.execution.backends import Backend, backend_from_options, default_backend, usable_cores
from lightlab.execution.units import RunOutcome, Unit, UnitStore, UnitTimes, run_units, unit_seed
from lightlab.execution.session import Session

__all__ = ["Backend", "backend_from_options", "default_backend", "usable_cores", "Unit", "unit_seed", "UnitStore",
           "UnitTimes", "run_units", "RunOutcome", "Session"]
