"""
Dask
====

The one home of Dask (``dask.distributed``, the optional extra ``lightlab[distributed]``): a
connection to a running scheduler (``--scheduler tcp://host:8786``, the address a ``dask
scheduler`` prints, or a ``dask_jobqueue`` cluster's ``scheduler_address``) or a ``LocalCluster``
of worker processes on the loopback interface (``--scheduler local:N``), opened as a pool of
:mod:`lightlab.execution.backends`. Units are submitted through the ``concurrent.futures``
executor the Client hands out; Dask itself retries the units of a worker that dies (its
``allowed-failures``, 3 by default) and reports a unit that killed its worker every time as
``KilledWorker``, which the run records as that unit's error.

A LocalCluster is started without Dask's default ``MALLOC_TRIM_THRESHOLD_=65536`` for its workers
(``distributed.nanny.pre-spawn-environ``): glibc then returns freed memory to the system after every
large numpy temporary, and the energy engine's units ran 1.5x slower with it (3.66 s against 2.41 s
for 8 sweep points, measured on this project's 2-core machines). Dask's nannies set those variables
in the process that starts them: this process's environment is restored when the cluster closes.

- :func:`open_pool`.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import dask
import distributed

from lightlab.errors import LightlabError
from lightlab.execution.backends import SCHEDULER_TIMEOUT_S, Init, call_unit

__all__ = ["open_pool"]


class DaskPool:
    """A ``distributed.Client``'s executor as a pool: ``submit``, ``lost`` (never: Dask retries dead
    workers' units itself), ``restart`` (nothing to do) and ``where``."""

    def __init__(self, client: Any, where: str, workers: int):
        self.client = client
        self.where = where
        self.workers = workers
        self._executor = client.get_executor(pure=False)

    def submit(self, fn: Any, *args: Any) -> Any:
        return self._executor.submit(fn, *args)

    def lost(self, exc: BaseException) -> bool:
        return False

    def restart(self) -> None:
        pass


@contextmanager
def open_pool(backend: Any, init: Init) -> Iterator[DaskPool]:
    """Connect to ``backend.address`` (or start a LocalCluster of ``backend.workers`` processes),
    register the workers' set-up, and yield the pool; everything this opened is closed on exit.

    Raises
    ------
    LightlabError
        No scheduler answered at the address within :data:`SCHEDULER_TIMEOUT_S`.
    """
    cluster = None
    environ = dict(os.environ)
    try:
        if backend.address is None:
            with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
                cluster = distributed.LocalCluster(n_workers=backend.workers, threads_per_worker=1, processes=True,
                                                   host="127.0.0.1", dashboard_address=None,
                                                   silence_logs=logging.CRITICAL)
            client = distributed.Client(cluster, timeout=SCHEDULER_TIMEOUT_S)
            where = f"a Dask LocalCluster of {backend.workers} worker processes"
            n = backend.workers
        else:
            try:
                client = distributed.Client(backend.address, timeout=SCHEDULER_TIMEOUT_S)
            except (OSError, TimeoutError) as exc:
                why = "" if "timed out" in str(exc).lower() else f" ({exc})"
                raise LightlabError(f"--scheduler {backend.address}: no Dask scheduler answered within "
                                    f"{SCHEDULER_TIMEOUT_S:g} s{why}") from None
            except ValueError as exc:  # a malformed address
                raise LightlabError(f"--scheduler {backend.address}: not a Dask scheduler address ({exc})") from None
            n = len(client.scheduler_info().get("workers", {}))
            where = f"the Dask cluster at {backend.address} ({n} workers when the run started)"
        try:
            if init is not None:  # each worker (and each one that joins or is restarted) runs it before any unit
                client.register_plugin(_Setup(init))
            yield DaskPool(client, where, n)
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
            os.environ.clear()
            os.environ.update(environ)


class _Setup(distributed.WorkerPlugin):
    """The workers' set-up as a Dask worker plugin (``setup`` runs on every worker, new ones too)."""

    name = "lightlab-setup"

    def __init__(self, init: Init):
        self.init = init

    def setup(self, worker: Any) -> None:
        call_unit(self.init, _nothing, (), {})


def _nothing() -> dict:
    return {}
