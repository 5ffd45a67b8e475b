"""
The self-test
=============

``lightlab selftest``: proof that every verdict can fail, outside pytest.

1. **The fault matrix** (:data:`lightlab.checks.faults.FAULTS`): for each planted fault, the
   check it targets is evaluated on the unperturbed shipped scene (its records of that renderer
   must pass) and with the fault planted (at least one must fail).
2. **Sensitivity**: for each check that a brightness error reaches without a new render
   (:data:`~lightlab.checks.faults.SCALE_FAULTS`), on each shipped scene that declares it, the
   smallest relative brightness error e of lightlab's output (images or probes times 1 + e) that
   the check's verdict detects, found by bisection on log10(e) between 1e-15 and 0.5 (to a factor
   of 1.05). For images, the analytic detection power of each of the comparison's tests on that
   reference (:func:`lightlab.checks.compare.detectable_bias`) stands beside it.

- :func:`fault_row`, :func:`run_matrix`, :func:`sensitivity_row`, :func:`sensitivity`, :func:`selftest`,
  :func:`selftest_lines`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from lightlab.checks.compare import detectable_bias
from lightlab.checks.context import SceneRun
from lightlab.checks.faults import FAULTS, SCALE_FAULTS, Fault
from lightlab.checks.record import Status
from lightlab.checks.registry import REGISTRY, evaluate
from lightlab.execution import Session, Unit
from lightlab.scene import load_scene, reference_scene_paths
from lightlab.scene.schema import Scene

__all__ = ["fault_row", "run_matrix", "sensitivity_row", "sensitivity", "selftest", "selftest_lines"]

E_LOW, E_HIGH = 1e-15, 0.5
"""The brightness errors the sensitivity search spans."""
E_FACTOR = 1.05
"""The search stops when its bracket is narrower than this factor."""


def _records(run: SceneRun, check: str, renderer: str):
    return [r for r in evaluate(run, (check,)) if r.renderer == renderer]


def _verdict(records) -> str:
    """fail when any record fails or errs, not_evaluated when none was evaluated, else pass."""
    if not records:
        return "no record"
    if any(r.status in (Status.FAIL, Status.ERROR) for r in records):
        return "fail"
    if all(r.status is Status.NOT_EVALUATED for r in records):
        return "not_evaluated"
    return "pass" if all(r.status is Status.PASS for r in records) else "not_evaluated"


def fault_row(fault: Fault | int, with_mitsuba: bool = True) -> dict:
    """One fault's row (a unit of work; ``fault`` a :class:`Fault`, or its position in
    :data:`FAULTS`: a fault holds functions, which do not travel to another process, and two
    faults may share a name): the unperturbed verdict, the planted one, and whether it was detected."""
    t0 = time.perf_counter()
    if isinstance(fault, int):
        fault = FAULTS[fault]
    scene = load_scene(fault.scene)
    row = {"fault": fault.name, "scene": fault.scene, "check": fault.check, "renderer": fault.renderer}
    if fault.mitsuba and not with_mitsuba:
        return row | {"clean": "not_evaluated", "planted": "not_evaluated", "detected": False,
                      "reason": "Mitsuba is not usable here", "seconds": 0.0}
    base = SceneRun(scene, with_mitsuba=with_mitsuba)
    clean = _records(base, fault.check, fault.renderer)
    planted = _records(SceneRun(scene, with_mitsuba=with_mitsuba, **fault.run_kwargs(scene)), fault.check,
                       fault.renderer)
    flipped = [r for r in planted if r.status is not Status.PASS]
    return row | {"clean": _verdict(clean), "planted": _verdict(planted),
                  "detected": _verdict(clean) == "pass" and _verdict(planted) == "fail",
                  "figure": None if not flipped else {"metric": flipped[0].metric, "value": flipped[0].value,
                                                      "tolerance": flipped[0].tolerance, "unit": flipped[0].unit},
                  "seconds": time.perf_counter() - t0}


def run_matrix(faults: tuple[Fault, ...] = FAULTS, with_mitsuba: bool = True) -> list[dict]:
    """Each fault's row (:func:`fault_row`), in this process."""
    return [fault_row(f, with_mitsuba) for f in faults]


def _smallest_detected(base: SceneRun, check: str, renderer: str, make: Callable[[float], dict]) -> float | None:
    """Smallest e in [E_LOW, E_HIGH] whose brightness error 1 + e the check detects (None: none)."""
    def detects(e: float) -> bool:
        return _verdict(_records(base.with_faults(**make(1.0 + e)), check, renderer)) == "fail"

    if not detects(E_HIGH):
        return None
    if detects(E_LOW):
        return E_LOW
    lo, hi = math.log10(E_LOW), math.log10(E_HIGH)
    while hi - lo > math.log10(E_FACTOR):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if detects(10.0 ** mid) else (mid, hi)
    return 10.0 ** hi


def _sensitivity_cases(scenes: list[Scene]) -> list[tuple[Scene, str]]:
    return [(scene, check) for scene in scenes for check in scene.checks if check in SCALE_FAULTS]


def sensitivity_row(scene: Scene, check: str, with_mitsuba: bool = True) -> dict:
    """One (scene, check) row of the sensitivity table (a unit of work): the smallest detected
    brightness error of :data:`SCALE_FAULTS` ``[check]``."""
    renderer, make = SCALE_FAULTS[check]
    t0 = time.perf_counter()
    row = {"scene": scene.name, "check": check, "renderer": renderer, "description": REGISTRY[check].description}
    if renderer != "lightlab" and not with_mitsuba:
        return row | {"smallest_error": None, "reason": "Mitsuba is not usable here", "seconds": 0.0}
    base = SceneRun(scene, with_mitsuba=with_mitsuba)
    if _verdict(_records(base, check, renderer)) != "pass":
        return row | {"smallest_error": None, "reason": "the unperturbed scene does not pass",
                      "seconds": time.perf_counter() - t0}
    e = _smallest_detected(base, check, renderer, make)
    row["smallest_error"] = e
    if e is None:
        row["reason"] = f"a brightness error of {E_HIGH:g} is not detected"
    if check == "images":
        row["analytic"] = {}
        for cam in scene.cameras:
            ref = base.reference(cam).image
            row["analytic"][cam.name] = {k: (v if math.isfinite(v) else None)
                                         for k, v in detectable_bias(ref.mean_xyz, ref.var_xyz, ref.spp).items()}
    row["seconds"] = time.perf_counter() - t0
    return row


def sensitivity(scenes: list[Scene], with_mitsuba: bool = True) -> list[dict]:
    """Per (scene, check) of :data:`SCALE_FAULTS`: the smallest detected brightness error
    (:func:`sensitivity_row`), in this process."""
    return [sensitivity_row(scene, check, with_mitsuba) for scene, check in _sensitivity_cases(scenes)]


def selftest(with_mitsuba: bool = True, scenes: list[Scene] | None = None, matrix: bool = True,
             session: Session | None = None, progress: bool | None = False, label: str = "self-test") -> dict:
    """The matrix (faults planted in the shipped scenes among ``scenes``) and the sensitivity table
    of ``scenes`` (default: every RGB reference scene) — ``lightlab selftest --json``'s document.
    Each fault and each (scene, check) of the table is a unit of work (:func:`fault_row`,
    :func:`sensitivity_row`), run by ``session`` (:class:`lightlab.execution.Session`; default: in
    this process)."""
    t0 = time.perf_counter()
    if scenes is None:
        scenes = [load_scene(p) for p in reference_scene_paths() if not p.stem.startswith("spectral")]
    shipped = {p.stem: p.resolve() for p in reference_scene_paths()}
    planted_in = {s.name for s in scenes if s.path is not None and shipped.get(s.name) == s.path}
    faults = tuple(i for i, f in enumerate(FAULTS) if f.scene in planted_in) if matrix else ()
    cases = _sensitivity_cases(scenes)
    units = ([Unit(f"selftest/faults/{i:03d} {FAULTS[i].scene} {FAULTS[i].name}", fault_row, (i, with_mitsuba))
              for i in faults]
             + [Unit(f"selftest/sensitivity/{i:03d} {scene.name} {check}", sensitivity_row, (scene, check, with_mitsuba))
                for i, (scene, check) in enumerate(cases)])
    outcome = (session or Session()).run(units, label, progress=progress)
    if outcome.errors:
        e = outcome.errors[0]
        raise RuntimeError(f"self-test: {e['id']}: {e['error']}")
    results = outcome.by_id()
    rows = [results[u.id]["result"] for u in units[:len(faults)]]
    table = [results[u.id]["result"] for u in units[len(faults):]]
    covered = {r["check"] for r in rows if r["detected"]}
    # every check must have a detected fault when the whole matrix ran (its scenes all in the run);
    # a run of some scenes plants only their faults, and says so instead
    whole = matrix and {f.scene for f in FAULTS} <= planted_in
    return {"faults": rows, "sensitivity": table,
            "summary": {"faults": len(rows), "detected": sum(1 for r in rows if r["detected"]),
                        "checks": sorted(REGISTRY), "checks_with_a_detected_fault": sorted(covered),
                        "checks_without": sorted(set(REGISTRY) - covered) if whole else [],
                        "whole_matrix": bool(whole)},
            "seconds": time.perf_counter() - t0}


def _percent(e: float | None) -> str:
    if e is None:
        return "not detected"
    return f"{100 * e:.3g} %" if e >= 1e-4 else f"{e:.2g} (relative)"


def selftest_lines(doc: dict) -> list[str]:
    """The self-test for a terminal: each fault, then each check's smallest detected error, then the
    verdict line."""
    lines = ["planted faults (each must pass unperturbed and fail planted):"]
    for r in doc["faults"]:
        mark = "detected" if r["detected"] else "NOT DETECTED"
        why = f" ({r['reason']})" if r.get("reason") else ""
        lines.append(f"  {mark:<12} {r['scene']:<22} {r['check']:<20} {r['renderer']:<20} {r['fault']}: "
                     f"unperturbed {r['clean']}, planted {r['planted']}{why}")
    lines.append("smallest brightness error each check detects (lightlab's output times 1 + e):")
    for r in doc["sensitivity"]:
        extra = ""
        if r.get("analytic"):
            best = [v.get("image") for v in r["analytic"].values() if v.get("image") is not None]
            if best:
                extra = f"; analytic power of the image tests: {_percent(max(best))}"
        why = f" ({r['reason']})" if r.get("reason") else ""
        lines.append(f"  {r['scene']:<22} {r['check']:<20} {_percent(r['smallest_error'])}{why}{extra}")
    s = doc["summary"]
    missing = f"; checks without a detected fault: {', '.join(s['checks_without'])}" if s["checks_without"] else ""
    if not s.get("whole_matrix", True):
        missing += " (the faults of the scenes in this run; the whole matrix plants one for every check)"
    head = "PASS" if s["detected"] == s["faults"] and not s["checks_without"] else "FAIL"
    lines.append(f"{head}: {s['detected']} of {s['faults']} planted faults detected{missing} ({doc['seconds']:.0f} s)")
    return lines
