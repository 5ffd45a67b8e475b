"""Scale-out benchmark: the same work on each backend of lightlab.execution, and what it predicts.

    .venv/bin/python benchmarks/scale.py [--points 1000] [--overhead-units 400] [--json FILE]

Measures, on this machine, one after the other:

1. the per-unit overhead of each backend: ``--overhead-units`` units that do nothing
   (:func:`lightlab.execution.units.empty_unit`), serially, on 2 local processes and on a Dask
   LocalCluster of 2 workers (pool or cluster start-up timed apart);
2. the sweep ``normalized-blinn-phong --grid exponent=0.1:1e6:log:POINTS`` on the same three
   backends, with the speed-up against serial and a check that the three documents are identical;
3. ``lightlab report --quick`` as a whole command (wall clock) with ``--workers 1``, ``--workers 2`` and
   ``--scheduler local:2``, its verdicts compared;

and prints an estimate, from the measured per-unit costs, of a full report and of a 1e6-point sweep
on 100 machines of this kind. A benchmark: it prints figures and asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lightlab.checks.energy.sweep import parse_axis, sweep_document, sweep_units
from lightlab.execution import Backend, Unit, run_units
from lightlab.execution.units import empty_unit

BACKENDS = {"serial": Backend("serial"), "2 local processes": Backend("processes", 2),
            "Dask LocalCluster of 2": Backend("dask", 2)}


def _burn(n: int) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i * i
    return time.perf_counter() - t0


def ceiling(n: int = 5_000_000, repeats: int = 3) -> dict:
    """What 2 processes get from this machine: the same pure-Python loop alone, then in 2 processes
    at once (no lightlab, no shared data); ``parallelism`` = 2 t_alone / t_together, 2.0 on two
    free cores (a virtual machine's second vCPU may share a physical core or be taken by the host)."""
    import concurrent.futures as cf
    import multiprocessing

    alone = min(_burn(n) for _ in range(repeats))
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_burn, [1000, 1000]))  # started
        together = [max(pool.map(_burn, [n, n])) for _ in range(repeats)]
    t = sorted(together)[len(together) // 2]
    return {"alone_s": alone, "together_s": t, "parallelism": 2 * alone / t}


def overhead(n: int) -> dict:
    """Seconds per empty unit on each backend: runs of 10 and of ``n`` empty units
    (:func:`lightlab.execution.units.empty_unit`), each opening the backend anew; the difference
    over the difference in units is the cost of one unit, the rest the backend's start-up and close."""
    def timed(backend: Backend, k: int) -> float:
        units = [Unit(f"overhead/{i:06d}", empty_unit, (f"overhead/{i:06d}",)) for i in range(k)]
        return run_units(units, backend, progress=False, summary=False).seconds

    out = {}
    for name, backend in BACKENDS.items():
        small, large = timed(backend, 10), timed(backend, n)
        per_unit = max(large - small, 0.0) / (n - 10)
        out[name] = {"units": n, "total_s": large, "per_unit_s": per_unit, "startup_s": max(small - 10 * per_unit, 0.0)}
    return out


def sweep(points: int) -> dict:
    axes = [parse_axis(f"exponent=0.1:1e6:log:{points}")]
    units = sweep_units("normalized-blinn-phong", axes, {}, None)
    out, docs = {}, {}
    for name, backend in BACKENDS.items():
        outcome = run_units([u for u, _, _ in units], backend, label=f"sweep on {name}", progress=None)
        docs[name] = sweep_document("normalized-blinn-phong", axes, {}, None, outcome.by_id(), units, {})
        unit_s = [r["seconds"] for r in outcome.records if "seconds" in r]
        out[name] = {"seconds": outcome.seconds, "unit_mean_s": sum(unit_s) / len(unit_s), "unit_max_s": max(unit_s),
                     "gains": docs[name]["summary"]["gains"], "errors": len(outcome.errors)}
    base = out["serial"]["seconds"]
    for v in out.values():
        v["speedup"] = base / v["seconds"]
    same = all(d == docs["serial"] for d in docs.values())
    return {"points": points, "backends": out, "identical_documents": same}


def quick_report() -> dict:
    out, verdicts = {}, {}
    env = dict(os.environ)
    for name, args in (("serial", ["--workers", "1"]), ("2 local processes", ["--workers", "2"]),
                       ("Dask LocalCluster of 2", ["--scheduler", "local:2"])):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "lightlab", "report", "--quick", "--out", str(Path(tmp) / "r"),
                                *args], capture_output=True, text=True, env=env)
            wall = time.perf_counter() - t0
            doc = json.loads((Path(tmp) / "r" / "results.json").read_text()) if r.returncode in (0, 1) else {}
        verdicts[name] = [(s["name"], c["name"], c["status"]) for s in doc.get("scenes", []) for c in s["checks"]]
        units = {p["phase"]: p for p in doc.get("execution", {}).get("phases", [])}
        out[name] = {"wall_s": wall, "exit": r.returncode, "summary": doc.get("summary", {}).get("verdict"),
                     "scenes_s": doc.get("phases", {}).get("scenes_s"), "phases": units,
                     "scene_wall_s": [s["timings"]["wall_s"] for s in doc.get("scenes", [])]}
    base = out["serial"]["wall_s"]
    for v in out.values():
        v["speedup"] = base / v["wall_s"]
    return {"backends": out, "identical_verdicts": all(v == verdicts["serial"] for v in verdicts.values())}


def estimate(over: dict, sw: dict, machines: int = 100, cores: int = 2) -> list[str]:
    workers = machines * cores
    unit = sw["backends"]["serial"]["unit_mean_s"]
    dask_unit = over["Dask LocalCluster of 2"]["per_unit_s"]  # empty tasks: the scheduler and client round trips
    lines = [f"estimate on {machines} machines x {cores} cores ({workers} Dask workers), from the per-unit costs above:"]
    compute = 1e6 * unit / workers
    scheduler = 1e6 * dask_unit
    lines.append(f"  a 1e6-point sweep: {1e6 * unit:.3g} s of work ({unit:.3g} s a point) / {workers} workers = "
                 f"{compute:.3g} s of computing; the scheduler hands out one task per {dask_unit * 1e3:.2g} ms here "
                 f"(its measured overhead), {scheduler:.3g} s for 1e6 tasks: about {max(compute, scheduler):.3g} s, "
                 f"{'bound by the scheduler: group points into larger units' if scheduler > compute else 'bound by the work'}")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--overhead-units", type=int, default=400)
    ap.add_argument("--no-report", action="store_true", help="leave out the quick report")
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} logical CPUs; Python {sys.version.split()[0]}", flush=True)
    ceil = ceiling()
    print(f"machine's own ceiling: a pure-Python loop takes {ceil['alone_s']:.3f} s alone, {ceil['together_s']:.3f} s "
          f"in each of 2 processes at once: {ceil['parallelism']:.2f} cores' worth of work from 2", flush=True)
    over = overhead(args.overhead_units)
    for name, v in over.items():
        print(f"overhead {name}: start-up {v['startup_s']:.2f} s, {v['per_unit_s'] * 1e3:.3g} ms per unit "
              f"({v['units']} empty units)", flush=True)
    sw = sweep(args.points)
    for name, v in sw["backends"].items():
        print(f"sweep of {sw['points']} points on {name}: {v['seconds']:.1f} s, speed-up {v['speedup']:.2f}x "
              f"(a point: mean {v['unit_mean_s']:.3g} s, max {v['unit_max_s']:.3g} s; {v['gains']} gain energy)", flush=True)
    print(f"sweep documents identical on the three backends: {sw['identical_documents']}", flush=True)
    rep = None
    if not args.no_report:
        rep = quick_report()
        for name, v in rep["backends"].items():
            print(f"lightlab report --quick on {name}: {v['wall_s']:.1f} s wall (scenes phase {v['scenes_s'] or 0:.1f} s), "
                  f"speed-up {v['speedup']:.2f}x, {v['summary']}", flush=True)
        print(f"report verdicts identical on the three backends: {rep['identical_verdicts']}", flush=True)
    for line in estimate(over, sw):
        print(line)
    if args.json:
        Path(args.json).write_text(json.dumps({"ceiling": ceil, "overhead": over, "sweep": sw, "quick_report": rep},
                                              indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
