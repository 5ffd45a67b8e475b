"""
Units of work
=============

A :class:`Unit` is one independent piece of a run: an id (unique in the run, and the sort key of
its result), a module-level function and its arguments. :func:`run_units` hands a run's units to a
backend and collects one record per unit: ``{"id", "result"}`` or ``{"id", "error"}``, with where
and how long it ran. A unit that raises gives an error record and the run goes on; a unit whose
worker process died is submitted again, up to :data:`MAX_ATTEMPTS` times; Ctrl-C stops the workers
and propagates, leaving nothing half-written.

:class:`UnitStore` keeps the finished units of a run on disk, one JSON file per unit written
atomically (numpy arrays beside it as ``.npy``), under a manifest that names the run they belong
to: ``--resume DIR`` reads the units already done and runs only the others. Whatever the backend,
the number of workers or the order of completion, the records come back sorted by id, and each
unit draws its random numbers from :func:`unit_seed` of its id, so a run's document is the same.

- :class:`Unit`, :func:`unit_seed`, :class:`UnitStore`, :class:`UnitTimes` (the longest units
  first), :func:`run_units`, :class:`RunOutcome`, :data:`MAX_ATTEMPTS`, :func:`empty_unit`.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import re
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lightlab import interrupt
from lightlab.errors import LightlabError
from lightlab.execution.backends import Backend, Init, call_unit, call_units
from lightlab.io import replace_atomically, write_text_atomically
from lightlab.progress import progress_bar

__all__ = ["Unit", "unit_seed", "UnitStore", "UnitTimes", "run_units", "RunOutcome", "MAX_ATTEMPTS", "empty_unit"]

MAX_ATTEMPTS = 3
"""Times a unit is submitted when its worker process dies under it (Dask's ``allowed-failures``
is the same 3): a unit that kills its worker every time ends as an error record."""


def unit_seed(unit_id: str) -> int:
    """A 32-bit random seed from a unit's id (SHA-256 of its UTF-8 bytes): the same on every
    backend and worker, whatever order the units run in.

    >>> unit_seed("sweep/exponent=8"), unit_seed("sweep/exponent=8") == unit_seed("sweep/exponent=9")
    (3017286111, False)
    """
    return int.from_bytes(hashlib.sha256(unit_id.encode("utf-8")).digest()[:4], "little")


def empty_unit(unit_id: str) -> dict:
    """A unit that does nothing: what a backend costs per unit, measured (``benchmarks/scale.py``).

    >>> empty_unit("overhead/1")
    {'id': 'overhead/1'}
    """
    return {"id": unit_id}


@dataclass(frozen=True)
class Unit:
    """One unit of work: ``fn(*args, **kwargs)`` returns a plain dict (numbers, strings, lists,
    dicts and numpy arrays). ``fn`` is a module-level function and the arguments plain values, so
    that the unit pickles to another process or machine."""

    id: str
    fn: Callable[..., dict]
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)


@dataclass
class RunOutcome:
    """The records of a run's units, sorted by id, and how the run went."""

    records: list[dict]
    where: str
    workers: Counter
    resumed: int
    seconds: float

    @property
    def errors(self) -> list[dict]:
        """The error records (a unit raised, or its worker died every time)."""
        return [r for r in self.records if "error" in r]

    def results(self) -> list[Any]:
        """The results of the units that succeeded, in id order."""
        return [r["result"] for r in self.records if "result" in r]

    def by_id(self) -> dict[str, dict]:
        return {r["id"]: r for r in self.records}

    def summary(self) -> str:
        """The final line: how many units ran where, failed, and came from ``--resume``.

        >>> RunOutcome([{"id": "a", "result": {}}, {"id": "b", "error": "x"}], "2 local processes",
        ...            Counter({"h:1": 1}), resumed=1, seconds=2.0).summary()
        '2 units: 1 ran on 2 local processes (1 worker process), 1 from --resume; 1 failed; 2 s'
        """
        ran = sum(self.workers.values())
        n = len(self.workers)
        parts = [f"{len(self.records)} units: {ran} ran on {self.where}"
                 + (f" ({n} worker process{'es' if n != 1 else ''}"
                    + (": " + ", ".join(str(c) for _, c in sorted(self.workers.items())) if n > 1 else "") + ")"
                    if n and not self.where.startswith("this process") else "")]
        if self.resumed:
            parts[0] += f", {self.resumed} from --resume"
        parts.append(f"{len(self.errors)} failed")
        parts.append(f"{self.seconds:.0f} s")
        return "; ".join(parts)


_ARRAY = "__ndarray__"


class UnitTimes:
    """How long each unit took when it last ran on this machine (``unit-seconds.json`` in lightlab's
    cache), so that the next run starts the longest units first: a phase lasts at least as long as
    its longest unit, and that unit started last makes the phase last longer still (a scene unit of
    63 s submitted 14th of 17 held the full report's scenes phase at 85 s on 2 workers). Only the
    order of submission changes; the results are merged by id as always.

    Units are known by their id without the position number (``scenes/013 shading_models`` ->
    ``scenes/shading_models``), so that a report of other scenes still finds them. A missing or
    unreadable file is an empty history (the first run submits in id order).

    >>> import tempfile, pathlib
    >>> t = UnitTimes(pathlib.Path(tempfile.mkdtemp()) / "unit-seconds.json")
    >>> t.record([{"id": "scenes/000 a", "result": {}, "seconds": 1.0}, {"id": "scenes/001 b", "result": {}, "seconds": 9.0}])
    >>> [u.id for u in t.order([Unit("scenes/000 a", empty_unit), Unit("scenes/001 b", empty_unit),
    ...                         Unit("scenes/002 c", empty_unit)])]
    ['scenes/001 b', 'scenes/000 a', 'scenes/002 c']
    """

    WORTH_S = 0.5
    """Units shorter than this (seconds) are not remembered: where they start changes little."""
    KEEP = 5000
    """The longest units remembered, at most."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            data = json.loads(self.path.read_text())
            self.seconds = {str(k): float(v) for k, v in data.items()} if isinstance(data, dict) else {}
        except (OSError, ValueError, TypeError):
            self.seconds = {}

    @staticmethod
    def key(unit_id: str) -> str:
        return re.sub(r"^([^/]*(?:/[^/ ]*)*?)/[0-9.]+ ", r"\1/", unit_id)

    def order(self, units: Sequence[Unit]) -> list[Unit]:
        """Known units longest first, then the unknown ones in their given order."""
        seconds = [self.seconds.get(self.key(u.id)) for u in units]
        known = sorted((i for i, t in enumerate(seconds) if t is not None), key=lambda i: -seconds[i])
        return [units[i] for i in known] + [u for u, t in zip(units, seconds) if t is None]

    def record(self, records: Sequence[dict]) -> None:
        """Remember the seconds of the units that ran (atomically; an unwritable cache costs only the order)."""
        for r in records:
            if "result" in r and r.get("seconds") is not None:
                if float(r["seconds"]) >= self.WORTH_S:
                    self.seconds[self.key(r["id"])] = float(r["seconds"])
                else:  # short units keep no place in the file (a million-point sweep would fill it)
                    self.seconds.pop(self.key(r["id"]), None)
        if len(self.seconds) > self.KEEP:
            self.seconds = dict(sorted(self.seconds.items(), key=lambda kv: -kv[1])[:self.KEEP])
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomically(self.path, json.dumps(self.seconds, indent=0, sort_keys=True) + "\n")
        except OSError:
            pass


class UnitStore:
    """Finished units of one run on disk: ``DIR/manifest.json`` and one ``DIR/units/<id>.json``
    per unit, each written atomically (a temporary file renamed into place), so an interrupted
    run leaves only whole files; numpy arrays go beside a unit as ``<id>.<n>.npy``.

    Parameters
    ----------
    folder
        The store's folder (created when missing).
    run
        What identifies the run (its command and options, a plain dict): a store made by another
        run is refused rather than mixed in.

    Raises
    ------
    LightlabError
        ``folder`` holds the units of another run, or cannot be created.
    """

    def __init__(self, folder: str | Path, run: dict):
        self.folder = Path(folder)
        self.units = self.folder / "units"
        manifest = self.folder / "manifest.json"
        wanted = json.loads(json.dumps(run, sort_keys=True, default=str))
        if manifest.is_file():
            try:
                found = json.loads(manifest.read_text())
            except (OSError, ValueError) as exc:
                raise LightlabError(f"--resume {folder}: unreadable manifest.json ({exc})") from None
            if found.get("run") != wanted:
                differs = sorted(k for k in set(found.get("run") or {}) | set(wanted)
                                 if (found.get("run") or {}).get(k) != wanted.get(k))
                raise LightlabError(f"--resume {folder}: holds the units of another run (it differs in "
                                    f"{', '.join(differs) or 'its command'}); give a new folder, or the same "
                                    "command and options")
        try:
            self.units.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LightlabError(f"--resume {folder}: cannot create it ({exc.strerror})") from None
        if not manifest.is_file():
            write_text_atomically(manifest, json.dumps({"run": wanted}, indent=1, sort_keys=True) + "\n")

    def _stem(self, unit_id: str) -> str:
        readable = re.sub(r"[^A-Za-z0-9._=-]+", "_", unit_id)[:80]
        return f"{readable}-{hashlib.sha256(unit_id.encode()).hexdigest()[:10]}"

    def load(self, unit_id: str) -> dict | None:
        """The stored record of a finished unit, or None (not done, or unreadable: run it again)."""
        path = self.units / f"{self._stem(unit_id)}.json"
        if not path.is_file():
            return None
        try:
            record = json.loads(path.read_text())
            if record.get("id") != unit_id or "result" not in record:
                return None
            return _decode(record, self.units)
        except (OSError, ValueError, KeyError):
            return None

    def put(self, record: dict) -> None:
        """Store a finished unit's record (arrays first, the JSON last: its presence completes it)."""
        stem = self._stem(record["id"])
        counter = iter(range(1 << 30))

        def encode(x: Any) -> Any:
            if isinstance(x, np.ndarray):
                name = f"{stem}.{next(counter)}.npy"
                replace_atomically(self.units / name, lambda part: _save_npy(part, x))
                return {_ARRAY: name}
            if isinstance(x, dict):
                return {k: encode(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [encode(v) for v in x]
            if isinstance(x, np.generic):
                return x.item()
            return x

        text = json.dumps(encode(record), allow_nan=True, sort_keys=True)
        write_text_atomically(self.units / f"{stem}.json", text)


def _save_npy(part: str, x: np.ndarray) -> None:
    with open(part, "wb") as f:
        np.save(f, x, allow_pickle=False)


def _decode(x: Any, folder: Path) -> Any:
    if isinstance(x, dict):
        if set(x) == {_ARRAY}:
            return np.load(folder / x[_ARRAY], allow_pickle=False)
        return {k: _decode(v, folder) for k, v in x.items()}
    if isinstance(x, list):
        return [_decode(v, folder) for v in x]
    return x


def run_units(units: Sequence[Unit], backend: Backend, *, label: str = "units", init: Init = None,
              store: UnitStore | None = None, progress: bool | None = None,
              on_result: Callable[[dict], None] | None = None, summary: bool = True, batch: int | None = None, pool: Any = None,
              times: UnitTimes | None = None) -> RunOutcome:
    """Run ``units`` on ``backend`` and return their records sorted by id.

    Parameters
    ----------
    units
        The run's units (ids unique).
    backend
        Where they run (:class:`~lightlab.execution.backends.Backend`).
    label
        The progress bar's label.
    init
        The workers' set-up, ``(function, arguments)``, run once per worker process (not in a serial run).
    store
        Finished units are read from it (``--resume``) and written to it as they finish.
    progress
        As :func:`lightlab.progress.progress_bar`: one bar over the units (completed / total, failed).
    on_result
        Called in this process with each record as it arrives (including those read from the store).
    summary
        Print the final line (:meth:`RunOutcome.summary`) on stderr.
    batch
        Units per task sent to a worker (default: the backend's ``batch``, ``--batch``; not in a serial run): on a cluster, where a
        task costs the scheduler about a millisecond, a few hundred short units per task keep it
        from being the bottleneck. Each unit still gets its own record (and its own file in the
        store); a task whose worker died is run again whole.
    pool
        A pool already open on ``backend`` (``backend.open(init)``), shared by the phases of one run
        so that its workers start once; default: one opened (and closed) here.
    times
        The units' seconds of earlier runs (:class:`UnitTimes`): the longest known units are
        submitted first, and this run's seconds are remembered.

    Returns
    -------
    RunOutcome
        ``records``: one per unit, ``{"id", "result", "worker", "seconds", "attempts"}``, or
        ``"error"`` instead of ``"result"``.
    """
    ids = [u.id for u in units]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise ValueError(f"unit ids must be unique: {dup!r} repeats")
    t0 = time.perf_counter()
    records: dict[str, dict] = {}
    workers: Counter = Counter()
    todo: list[Unit] = []
    for u in units:
        stored = store.load(u.id) if store is not None else None
        if stored is not None:
            records[u.id] = stored
            if on_result is not None:
                on_result(stored)
        else:
            todo.append(u)
    resumed = len(records)
    if times is not None and backend.kind != "serial":
        todo = times.order(todo)
    failed = 0
    where = "this process (serial)"
    with progress_bar(label, len(units), progress) as update:
        update(len(records), len(units))
        if todo:
            setup = init if backend.kind != "serial" else None  # a serial run sets nothing up: it is the client
            with nullcontext(pool) if pool is not None else backend.open(setup) as pool:
                where = pool.where
                attempts: Counter = Counter()
                pending: dict[Any, list[Unit]] = {}

                def submit(task: list[Unit]) -> None:
                    for u in task:
                        attempts[u.id] += 1
                    if len(task) == 1:
                        u = task[0]
                        future = pool.submit(call_unit, setup, u.fn, u.args, u.kwargs)
                    else:
                        future = pool.submit(call_units, setup, [(u.fn, u.args, u.kwargs) for u in task])
                    pending[future] = task

                def record(u: Unit, out: dict) -> None:
                    nonlocal failed
                    rec = {"id": u.id, **out, "attempts": attempts[u.id]}
                    if out.get("worker"):
                        workers[out["worker"]] += 1
                    if "error" in rec:
                        failed += 1
                    elif store is not None:
                        store.put(rec)
                    records[u.id] = rec
                    if on_result is not None:
                        on_result(rec)

                def collect(future: Any, task: list[Unit]) -> list[Unit]:
                    """Record a finished task's units; returns those to run again (their worker died)."""
                    try:
                        outs = future.result()
                        outs = [outs] if len(task) == 1 else outs
                    except cf.CancelledError:
                        outs = [{"error": "cancelled", "worker": None, "seconds": 0.0}] * len(task)
                    except Exception as exc:  # the worker died, or the task could not be sent or returned
                        if pool.lost(exc) and attempts[task[0].id] < MAX_ATTEMPTS:
                            return task
                        why = (f"its worker process died {attempts[task[0].id]} times while running it"
                               if pool.lost(exc) else f"{type(exc).__name__}: {exc}".strip())
                        outs = [{"error": why, "worker": None, "seconds": 0.0}] * len(task)
                    for u, out in zip(task, outs):
                        record(u, out)
                    update(len(records), len(units), failed)
                    return []

                # tasks of `batch` units each; tasks in flight at once: one in a serial run (each unit is
                # collected, and stored, as it ends), a few per worker elsewhere (a million-point sweep
                # is not a million futures at once)
                size = 1 if backend.kind == "serial" else max(1, int(batch or backend.batch))
                queue = deque(todo[i:i + size] for i in range(0, len(todo), size))
                limit = 1 if backend.kind == "serial" else max(8, 4 * max(1, getattr(pool, "workers", 1)))
                while queue or pending:
                    while queue and len(pending) < limit:
                        submit(queue.popleft())
                        interrupt.check()
                    done, _ = cf.wait(list(pending), timeout=0.5, return_when=cf.FIRST_COMPLETED)
                    interrupt.check()
                    retry = [t for f in done if (t := collect(f, pending.pop(f)))]
                    if retry:
                        # a dead worker breaks the whole local pool: every task still in flight on it
                        # fails as well (or had finished): collect them all, then start a fresh pool
                        cf.wait(list(pending), timeout=60)
                        retry += [t for f in list(pending) if (t := collect(f, pending.pop(f)))]
                        pool.restart()
                        queue.extendleft(reversed(retry))
    outcome = RunOutcome([records[i] for i in sorted(records)], where, workers, resumed, time.perf_counter() - t0)
    if times is not None:
        times.record([r for r in outcome.records if r.get("worker")])
    if summary and (progress is not False):
        print(f"lightlab: {label}: {outcome.summary()}", file=sys.stderr, flush=True)
    return outcome
