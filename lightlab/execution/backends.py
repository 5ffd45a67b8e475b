"""
Backends
========

Where units run: :class:`Backend` names one (serial, local processes, Dask) and opens it as a
*pool*: an object with ``submit(fn, *args) -> concurrent.futures.Future``, ``lost(exc)`` (whether
a failed future means its worker process died, so the unit is worth retrying), ``restart()`` and
``where`` (the words of the final progress line). The pools of the serial and the local backend are
here; Dask's is :mod:`lightlab.execution.dask_cluster`.

- :class:`Backend`, :func:`backend_from_options`, :func:`default_backend`, :func:`usable_cores`,
  :func:`call_unit` and :func:`call_units` (what a worker runs).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import multiprocessing
import os
import signal
import socket
import time
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from lightlab import interrupt
from lightlab.errors import LightlabError

__all__ = ["Backend", "backend_from_options", "default_backend", "usable_cores", "call_unit", "call_units", "Init",
           "SCHEDULER_TIMEOUT_S", "INSTALL_DASK"]

Init = tuple[Callable[..., None], tuple] | None
"""A worker's set-up: ``(function, arguments)``, run once per worker process before its first unit
(module-level, so that it pickles by reference), or None."""

SCHEDULER_TIMEOUT_S = 10.0
"""Seconds ``--scheduler ADDRESS`` waits for a Dask scheduler to answer before the run stops (exit 2)."""

INSTALL_DASK = "pip install 'lightlab[distributed]' (the README's set-up, make setup, installs it)"
"""How to get Dask, for the one line of a ``--scheduler`` without it."""


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask; ``os.cpu_count()`` elsewhere).

    >>> usable_cores() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Backend:
    """Where a run's units go.

    Parameters
    ----------
    kind
        ``"serial"`` (this process), ``"processes"`` (a local process pool) or ``"dask"``.
    workers
        Worker processes (serial: 1; Dask with an address: the cluster's, unknown until connected).
    address
        Dask only: the scheduler's address (``tcp://host:8786``), or None for a ``LocalCluster``
        of ``workers`` processes on this machine.
    batch
        Units sent to a worker as one task (``--batch``; see :func:`lightlab.execution.run_units`).

    Examples
    --------
    >>> Backend("processes", 2).describe()
    '2 local processes'
    >>> Backend("dask", 2).describe(), Backend("dask", 0, "tcp://10.0.0.5:8786").describe()
    ('a Dask LocalCluster of 2 worker processes', 'the Dask cluster at tcp://10.0.0.5:8786')
    >>> Backend("processes", 4).threads_per_worker(cores=16)
    4
    """

    kind: str = "serial"
    workers: int = 1
    address: str | None = None
    batch: int = 1

    def describe(self) -> str:
        """In words, for progress lines and the results document."""
        if self.kind == "serial":
            return "this process (serial)"
        if self.kind == "processes":
            return f"{self.workers} local process{'es' if self.workers != 1 else ''}"
        if self.address is None:
            return f"a Dask LocalCluster of {self.workers} worker process{'es' if self.workers != 1 else ''}"
        return f"the Dask cluster at {self.address}"

    def threads_per_worker(self, cores: int | None = None) -> int | None:
        """Dr.Jit threads per worker so that workers x threads <= cores (this machine's cores);
        None for serial runs (Dr.Jit's own default) and for a remote cluster (the workers' own
        ``LIGHTLAB_THREADS``)."""
        if self.kind == "serial" or (self.kind == "dask" and self.address is not None):
            return None
        return max(1, (cores or usable_cores()) // max(1, self.workers))

    def to_dict(self) -> dict:
        """``{"kind", "workers", "address", "batch"}`` for the results document."""
        return {"kind": self.kind, "workers": self.workers, "address": self.address, "batch": self.batch}

    @contextmanager
    def open(self, init: Init = None) -> Iterator[Any]:
        """The backend as a pool (see the module's docstring), closed (its workers stopped) on exit."""
        if self.kind == "serial":
            yield SerialPool()
        elif self.kind == "processes":
            pool = ProcessPool(self.workers, init)
            try:
                yield pool
            finally:
                pool.close()
        elif self.kind == "dask":
            try:
                from lightlab.execution import dask_cluster
            except ImportError:
                raise LightlabError(f"--scheduler: Dask is not installed; {INSTALL_DASK}") from None
            with dask_cluster.open_pool(self, init) as pool:
                yield pool
        else:
            raise ValueError(f"unknown backend kind {self.kind!r}")


def default_backend() -> Backend:
    """Serial inside pytest (``PYTEST_CURRENT_TEST``) and on one core; else one local process per core."""
    cores = usable_cores()
    if "PYTEST_CURRENT_TEST" in os.environ or cores == 1:
        return Backend("serial")
    return Backend("processes", cores)


def backend_from_options(workers: int | None = None, scheduler: str | None = None, batch: int | None = None) -> Backend:
    """The backend of ``--workers N`` / ``--scheduler ADDRESS|local[:N]`` (neither: :func:`default_backend`)
    and ``--batch K``.

    Raises
    ------
    LightlabError
        Both given, or a malformed ``local:N``.

    Examples
    --------
    >>> backend_from_options(1), backend_from_options(3)
    (Backend(kind='serial', workers=1, address=None, batch=1), Backend(kind='processes', workers=3, address=None, batch=1))
    >>> backend_from_options(scheduler="local:2", batch=50)
    Backend(kind='dask', workers=2, address=None, batch=50)
    >>> backend_from_options(scheduler="10.0.0.5:8786").address
    'tcp://10.0.0.5:8786'
    """
    chosen = _backend(workers, scheduler)
    return dataclasses.replace(chosen, batch=batch) if batch and batch > 1 else chosen


def _backend(workers: int | None, scheduler: str | None) -> Backend:
    if scheduler is not None and workers is not None:
        raise LightlabError("--workers and --scheduler: give one (a Dask cluster brings its own workers; "
                            "--scheduler local:N starts N on this machine)")
    if scheduler is not None:
        text = scheduler.strip()
        if text == "local" or text.startswith("local:"):
            n = text.partition(":")[2]
            if n and (not n.isdigit() or int(n) < 1):
                raise LightlabError(f"--scheduler {scheduler}: local:N needs a positive number of workers")
            return Backend("dask", int(n) if n else usable_cores())
        if not text or any(c.isspace() for c in text):
            raise LightlabError(f"--scheduler {scheduler!r}: expected a Dask scheduler address "
                                "(tcp://host:8786) or local:N")
        return Backend("dask", 0, text if "://" in text else f"tcp://{text}")
    if workers is not None:
        return Backend("serial") if workers == 1 else Backend("processes", workers)
    return default_backend()


# ---- what a worker runs -----------------------------------------------------------------------
_READY: set = set()


def _initialise(init: Init) -> None:
    """Run ``init`` once in this process."""
    if init is None:
        return
    fn, args = init
    key = (fn.__module__, fn.__qualname__, repr(args))
    if key not in _READY:
        fn(*args)
        _READY.add(key)


@contextmanager
def _sigint_held() -> Iterator[None]:
    """SIGINT blocked for the block, in this thread: a process started inside inherits the blocked
    signal across exec (a Ctrl-C cannot reach it before its initializer ignores it), and a Ctrl-C
    that arrives meanwhile is held, not lost: it is delivered when the block ends."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _nothing_to_do() -> None:
    return None


def _worker_start(init: Init) -> None:
    """A local worker's initializer: Ctrl-C is the client's to handle (it stops the workers), then ``init``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):  # born with SIGINT blocked (ProcessPool._start): now ignored instead
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    _initialise(init)


def _caused_by_interrupt(exc: BaseException | None) -> bool:
    """Whether ``exc`` comes from a KeyboardInterrupt: Ctrl-C while Mitsuba is being imported
    reaches Python as a SystemError ("returned a result with an exception set") whose cause is the
    interrupt, and must stop the run rather than read as that unit's failure."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def call_unit(init: Init, fn: Callable[..., dict], args: tuple, kwargs: dict) -> dict:
    """Run one unit on a worker: its set-up once per process, then ``fn(*args, **kwargs)``.

    Returns ``{"result", "worker", "seconds"}``, or ``{"error", "worker", "seconds"}`` when the unit
    raised (its type and message: the run goes on, the client records it). ``worker`` is
    ``host:pid``.
    """
    where = f"{socket.gethostname()}:{os.getpid()}"
    t0 = time.perf_counter()
    try:
        _initialise(init)
        result = fn(*args, **kwargs)
    except Exception as exc:  # a unit's failure is a record of the run, not the run's end
        if interrupt.interrupted() or _caused_by_interrupt(exc):
            raise KeyboardInterrupt from exc
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        # a user's mistake (lightlab's one-line errors) as it is, anything else with its type
        text = message if isinstance(exc, LightlabError) and message else (
            f"{type(exc).__name__}: {message}" if message else type(exc).__name__)
        return {"error": text, "worker": where,
                "seconds": time.perf_counter() - t0}
    return {"result": result, "worker": where, "seconds": time.perf_counter() - t0}


def call_units(init: Init, units: list[tuple[Callable[..., dict], tuple, dict]]) -> list[dict]:
    """Run several units on a worker as one task (``--batch``): :func:`call_unit`'s record of each."""
    return [call_unit(init, fn, args, kwargs) for fn, args, kwargs in units]


class SerialPool:
    """Units run at once in this process (``submit`` returns a finished future)."""

    where = "this process (serial)"

    def submit(self, fn: Callable, *args: Any) -> cf.Future:
        future: cf.Future = cf.Future()
        future.set_result(fn(*args))  # call_unit catches a unit's exceptions; Ctrl-C propagates
        return future

    def lost(self, exc: BaseException) -> bool:
        return False

    def restart(self) -> None:
        pass


class ProcessPool:
    """A local :class:`~concurrent.futures.ProcessPoolExecutor` (spawned processes: a forked copy
    of a process that runs Dr.Jit threads is not safe), re-created when a worker dies."""

    def __init__(self, workers: int, init: Init):
        self.workers = workers
        self.init = init
        self.where = f"{workers} local processes"
        self._executor = self._start()

    def _start(self) -> cf.ProcessPoolExecutor:
        """A pool with all its worker processes started, each born with Ctrl-C blocked (then ignored
        by its initializer): a terminal's Ctrl-C reaches the whole process group, and a worker still
        starting up would print a KeyboardInterrupt traceback. The client stops the workers itself
        (:meth:`close`)."""
        executor = cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                          initializer=_worker_start, initargs=(self.init,))
        with _sigint_held():
            warm = [executor.submit(_nothing_to_do) for _ in range(self.workers)]  # one process spawned per submit
        interrupt.check()
        cf.wait(warm)
        return executor

    def submit(self, fn: Callable, *args: Any) -> cf.Future:
        return self._executor.submit(fn, *args)

    def lost(self, exc: BaseException) -> bool:
        """A dead worker process breaks the pool: every unit in flight fails with BrokenProcessPool."""
        return isinstance(exc, BrokenProcessPool)

    def restart(self) -> None:
        """A fresh pool after a worker died (the units in flight are submitted again by the caller)."""
        self._stop()
        self._executor = self._start()

    def _stop(self) -> None:
        executor = self._executor
        processes = list((getattr(executor, "_processes", None) or {}).values())
        executor.shutdown(wait=False, cancel_futures=True)
        for p in processes:  # a unit still computing would keep its worker (and this run) alive
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)

    def close(self) -> None:
        self._stop()
