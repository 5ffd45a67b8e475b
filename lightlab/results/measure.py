"""
The validation suite
====================

What ``lightlab report`` measures: every reference scene through lightlab and Mitsuba (images and
probes against the cached references, and the scene's analytic checks), and the energy table of the
built-in BRDFs. It writes ``results.json`` and the EXR artefacts it references; publishing the HTML
is :mod:`lightlab.report`'s job.

A report of given scenes (``--scenes``) runs what those scenes need: their checks, their colours and
photometry, the energy of their own BRDFs (:func:`scene_energy`: each distinct BRDF once, its rows'
``used_by`` naming the scenes and surfaces) and the stability cases of their features
(:func:`lightlab.checks.stability.scene_features`, :data:`lightlab.checks.stability.FEATURE_CASES`).
The global sections (:data:`GLOBAL_SECTIONS`) run in the full report or when named; ``options.left_out``
says what was left out, why, and how to add it (:data:`IN_A_REPORT_OF_SCENES`).

Phases (each with its progress on stderr, lightlab.progress): ``scenes`` (lightlab renders, the Mitsuba comparisons
against the cached references, rendering those missing or stale, and the analytic checks),
``energy`` (the energy table or the scenes' BRDFs, and Mitsuba's white furnace), ``stability``, and in
full runs ``error vs time`` (:mod:`lightlab.results.bench` on :data:`lightlab.results.bench.REPORT_SCENES`).

- :func:`run_suite`, :func:`energy_table`, :func:`scene_energy`, :data:`ENERGY_CASES`, :data:`QUICK_ENERGY_CASES`,
  :data:`GLOBAL_SECTIONS`, :data:`IN_A_REPORT_OF_SCENES`.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.checks.audit import audit_brdf
from lightlab.checks.colour_values import colour_document, colourless_surfaces
from lightlab.checks.energy.engine import ENERGY_TOLERANCE, analyse_brdf
from lightlab.checks.furnace import white_furnace
from lightlab.checks.record import CheckRecord
from lightlab.checks.selftest import selftest
from lightlab.checks.stability import FEATURE_CASES, run_stability, scene_features
from lightlab.checks.summary import summarise
from lightlab.mitsuba_bridge.runtime import active_variant
from lightlab.errors import LightlabError
from lightlab.progress import Phases, progress_bar
from lightlab.render.spectral import scene_nodes
from lightlab.results import SCHEMA_VERSION
from lightlab.results.environment import inspect_environment
from lightlab.scene import load_scene, reference_scene_paths
from lightlab.scene.schema import Scene
from lightlab.render.cache import run_cache
from lightlab.results.bench import REPORT_CONVERGED, REPORT_SCENES, REPORT_TOLERANCES, run_bench
from lightlab.execution import RunOutcome, Session, Unit
from lightlab.results.work import energy_unit, furnace_unit, scene_source, scene_unit, store_references, worker_setup, write_artefacts

__all__ = ["run_suite", "energy_table", "scene_energy", "ENERGY_CASES", "QUICK_ENERGY_CASES", "GLOBAL_SECTIONS",
           "IN_A_REPORT_OF_SCENES"]

ENERGY_CASES: list[tuple[str, dict]] = (
    [("lambert", {"kd": 1.0})]
    + [(name, {"exponent": m}) for name in ("phong", "modified-phong", "blinn-phong", "normalized-blinn-phong",
                                            "blinn-phong-exact")
       for m in (1.0, 8.0, 32.0, 128.0, 1024.0, 1e4, 1e6)]
    + [("beckmann", {"alpha": a}) for a in (1.0, 0.3, 0.1, 0.03, 0.01, 0.001)]
    + [("ggx", {"alpha": a, "masking": m}) for m in ("separable", "height-correlated") for a in (1.0, 0.3, 0.1, 0.001)]
)
"""Built-in BRDFs and parameters of the full energy table."""

QUICK_ENERGY_CASES: list[tuple[str, dict]] = (
    [("lambert", {"kd": 1.0})]
    + [(name, {"exponent": m}) for name in ("modified-phong", "normalized-blinn-phong", "blinn-phong-exact")
       for m in (1.0, 8.0, 128.0, 1e4)]
    + [("beckmann", {"alpha": a}) for a in (1.0, 0.1, 0.01)]
)
"""The smaller table of ``--quick``."""

QUICK_ANGLES = [float(a) for a in np.linspace(0.0, 89.9, 19)]

FURNACE_CASES: list[tuple[str, dict]] = [
    ("lambert", {"kd": 1.0}),
    ("normalized-blinn-phong", {"exponent": 8.0}),
    ("blinn-phong-exact", {"exponent": 32.0}),
    ("modified-phong", {"exponent": 8.0}),
    ("beckmann", {"alpha": 0.5}),
    ("ggx", {"alpha": 0.5}),
]
"""BRDFs rendered in Mitsuba's white furnace (:mod:`lightlab.mitsuba_bridge.furnace`)."""

GLOBAL_SECTIONS: dict[str, str] = {
    "energy": "the energy table of the built-in BRDFs",
    "furnace": "Mitsuba's white furnace of the built-in BRDFs",
    "stability": "the full numerical-stability suite",
    "colour-values": "the published colour and photometric values",
    "bench": "error against run time (the benchmark)",
}
"""The sections that belong to no scene: a full report (every reference scene) runs them all, a
report of given scenes only those named with ``--sections`` (``bench`` also with ``--bench``)."""

IN_A_REPORT_OF_SCENES: dict[str, str] = {
    "energy": "a report of given scenes runs the energy of the scenes' own BRDFs",
    "furnace": "it belongs to no scene (Mitsuba's furnace renders of the built-in BRDFs)",
    "stability": "a report of given scenes runs the stability cases of its features",
    "colour-values": "a report of given scenes checks its own colours and photometry; the published values "
                     "belong to no scene",
    "bench": "it measures the benchmark's own scenes",
}
"""What a report of given scenes runs instead of each global section it leaves out (the start of
that section's ``options.left_out`` reason)."""

SLOW_SCENES = ("shading_models", "blinn_phong_exponents", "area_shadow", "cie171_5_8_interreflection")
"""Scenes ``--quick`` leaves out unless named (their lightlab renders take seconds to tens of
seconds: many silhouette and face edges, each integrated exactly, or an area light's shadow rays;
or, for CIE 171's case 5.8, Mitsuba's interreflection sweep, measured live: about 10 s)."""


def energy_table(cases: list[tuple[str, dict]], angles: list[float] | None = None) -> list[dict]:
    """Energy analysis of each case (see :mod:`lightlab.checks.energy.engine`), in this process."""
    return [energy_unit(name, params, angles) for name, params in cases]


def _units_or_raise(outcome: RunOutcome, what: str) -> list[dict]:
    """The results of a phase whose every unit must succeed: a unit that failed is a bug of
    lightlab's (the checks record their own failures), reported with its message."""
    if outcome.errors:
        e = outcome.errors[0]
        raise RuntimeError(f"{what}: unit {e['id']} failed on {e.get('worker') or 'its worker'}: {e['error']}")
    return outcome.results()


def _brdf_key(name: str, params: dict) -> str:
    """One string per BRDF family and parameter values (identical BRDFs share it)."""
    return json.dumps([name, params], sort_keys=True)


def _brdf_label(name: str, params: dict) -> str:
    """``"blinn-phong (kd 0.2, ks 0.5, exponent 32)"``."""
    def value(v: Any) -> str:
        if isinstance(v, str):  # masking, fresnel
            return v
        return f"{v:g}" if isinstance(v, (int, float)) else "[" + ", ".join(f"{x:g}" for x in v) + "]"
    return f"{name} ({', '.join(f'{k} {value(v)}' for k, v in params.items())})"


def _scene_brdfs(scenes: list[Scene]) -> dict[str, dict]:
    """The distinct BRDFs of the scenes' surfaces: key -> ``{"brdf", "note", "used_by"}``, in order
    of first use. A spectral ``kd`` or ``ks`` is analysed at its largest value over the scene's
    wavelength nodes: the albedo kd + ks rho_lobe grows with both, so that BRDF bounds the albedo at
    every wavelength (``note`` says so)."""
    found: dict[str, dict] = {}
    for scene in scenes:
        nodes = scene_nodes(scene) if scene.is_spectral else None
        for index, shape in enumerate(scene.shapes):
            brdf, notes = shape.bsdf, []
            for attr in ("kd", "ks"):
                spectrum = scene.spectrum_of("shapes", index, attr)
                if spectrum is None:
                    continue
                values = np.asarray(spectrum(nodes), dtype=float)
                k = int(np.argmax(values))
                brdf = dataclasses.replace(brdf, **{attr: float(values[k])})
                notes.append(f"{attr} is a spectrum: analysed at its largest value over the scene's wavelength "
                             f"nodes, {values[k]:.6g} at {nodes[k]:g} nm (an upper bound of the albedo at every "
                             "wavelength)")
            note = "; ".join(notes) or None
            key = _brdf_key(brdf.name, brdf.params) + (note or "")
            entry = found.setdefault(key, {"brdf": brdf, "note": note, "used_by": []})
            entry["used_by"].append({"scene": scene.name, "surface": shape.name})
    return found


def scene_energy(scenes: list[Scene], angles: list[float] | None = None, table: list[dict] | None = None,
                 progress: Any = None) -> tuple[list[dict], list[dict]]:
    """The energy of the scenes' own BRDFs: each distinct BRDF (family and parameter values) of
    their surfaces analysed once (:func:`lightlab.checks.energy.engine.analyse_brdf`).

    Parameters
    ----------
    scenes
        The loaded scenes.
    angles
        Incidences to report (degrees; None: the engine's default sweep).
    table
        Rows of the built-in table already measured in this run (:func:`energy_table`): a scene
        BRDF equal to one of them is not analysed again, that row gets its ``used_by``.
    progress
        ``update(done, total)`` after each BRDF, or None.

    Returns
    -------
    rows, left_out
        ``rows``: :meth:`~lightlab.checks.energy.engine.EnergyReport.to_dict` of each new BRDF, plus
        ``"used_by": [{"scene", "surface"}]`` (every surface with that BRDF, in file order) and,
        for a spectral colour, ``"note"`` (how it was analysed). ``left_out``: ``{"scene", "why"}``
        for a BRDF the engine could not analyse (its error), never dropped silently.
    """
    found = _scene_brdfs(scenes)
    by_key = {_brdf_key(r["brdf"], r["params"]): r for r in table or []}
    rows, left_out = [], []
    todo = []
    for key, entry in found.items():
        if key in by_key:  # the built-in table's row already holds it (no note: not spectral)
            by_key[key].setdefault("used_by", []).extend(entry["used_by"])
        else:
            todo.append(entry)
    if progress is not None:
        progress(0, len(todo))
    for i, entry in enumerate(todo):
        brdf = entry["brdf"]
        try:
            row = analyse_brdf(brdf, angles_deg=angles).to_dict()
        except (LightlabError, ValueError, ArithmeticError) as exc:
            where = ", ".join(f"{u['scene']}/{u['surface']}" for u in entry["used_by"])
            left_out.append({"scene": f"the energy of {_brdf_label(brdf.name, brdf.params)}",
                             "why": f"the energy engine cannot analyse it: {exc} (used by {where})"})
        else:
            rows.append(row | {"used_by": entry["used_by"]} | ({"note": entry["note"]} if entry["note"] else {}))
        if progress is not None:
            progress(i + 1, len(todo))
    return rows, left_out


def _run_line(phase: str, outcome: RunOutcome) -> dict:
    """A phase's execution record: its units, where they ran, how many failed or were resumed."""
    timed = [r for r in outcome.records if r.get("seconds") is not None]
    slowest = max(timed, key=lambda r: r["seconds"], default=None)
    return {"phase": phase.partition(" ")[2].partition(" ")[2] or phase, "units": len(outcome.records),
            "worker_processes": len(outcome.workers), "failed": len(outcome.errors), "resumed": outcome.resumed,
            "seconds": outcome.seconds, "work_s": sum(r["seconds"] for r in timed),
            "slowest": {"unit": slowest["id"], "seconds": slowest["seconds"]} if slowest else None}


def _left_out_sections(wanted: set[str], energy: list[dict], features: dict[str, list[str]] | None,
                       stability_ran: bool) -> list[dict]:
    """``options.left_out`` entries of the global sections a report of given scenes did not run:
    what it ran instead (:data:`IN_A_REPORT_OF_SCENES`, with the BRDFs and the features with
    stability cases it found) and how to add the section."""
    out = []
    for key, label in GLOBAL_SECTIONS.items():
        if key in wanted:
            continue
        why = IN_A_REPORT_OF_SCENES[key]
        if key == "energy":
            names = [_brdf_label(r["brdf"], r["params"]) for r in energy if r.get("used_by")]
            why += f" ({len(names)}: {'; '.join(names)})" if names else " (they have none)"
        elif key == "stability":
            named = [f for f in features or {} if FEATURE_CASES[f]]
            why += f" ({', '.join(named)})" if named else " (none of its features has stability cases)"
            if named and not stability_ran:
                why += "; none of them ran here (Mitsuba's only, and Mitsuba is not usable)"
        hint = f"add --sections {key}" + (" for all" if key == "stability" else "")
        if key == "bench":
            hint += " (or --bench)"
        out.append({"scene": label, "why": f"{why}; {hint}"})
    return out


def _attach_bench(results: list[dict], bench: dict) -> dict | None:
    """Put each scene's error-against-time curves into its entry; the energy curves at the top."""
    by_name = {r["name"]: r for r in results}
    for key, entry in bench.get("scenes", {}).items():
        name = key.split("/")[0]
        if name in by_name and "error_vs_time" not in by_name[name]:
            evt = dict(entry["error_vs_time"])
            # lightlab's curve against its own converged image (the Mitsuba truth's noise floors the
            # other); the page reads "error"
            evt["lightlab"] = [dict(p, error=p.get("self_error", p["error"])) for p in evt.get("lightlab", [])]
            evt["camera"] = entry.get("camera")
            evt["derived"] = entry.get("derived")
            evt["target"] = entry.get("target")
            evt["notes"] = entry.get("notes")
            by_name[name]["error_vs_time"] = evt
    energy = bench.get("energy") or {}
    cases = energy.get("cases") or []
    if not cases:
        return None
    # the energy table's curve: the case with the most Mitsuba points
    case = cases[-1] if len(cases) == 1 else max(cases, key=lambda c: len(c.get("mitsuba") or []))
    return {"metric": "absolute albedo error", "case": f"{case['brdf']} {case['params']} at {case['theta_deg']} deg",
            "lightlab": [{"samples": p.get("order"), "seconds": p["seconds"], "error": p["error"]} for p in case["lightlab"]],
            "mitsuba": [{"spp": p["samples"], "seconds": p["seconds"], "error": p["error"], "seeds": p.get("seeds")}
                        for p in case["mitsuba"]],
            "target": energy.get("target"), "threshold": energy.get("threshold")}


NAMED = {"scene": "command line", "surface": "--brdf"}
"""The ``used_by`` entry of an energy row for a BRDF named on the command line (``lightlab report --brdf``)."""


def named_brdfs(brdfs: list[Any], angles: list[float] | None, furnace_spp: int | None, variant: str | None,
                progress: Any = None, audit_samples: int = 1_000_000) -> tuple[list[dict], list[dict], list[dict], list[dict]]:
    """The energy of BRDFs named on the command line (``lightlab report --brdf SPEC --param k=v``):
    each one's :func:`~lightlab.checks.energy.engine.analyse_brdf` row (``used_by``: :data:`NAMED`)
    and, where Mitsuba can run it (a built-in, or a user BRDF written against the array namespace)
    and ``furnace_spp`` is given, its white furnace; a BRDF with ``sample`` and ``pdf`` gets the
    sampling audit (:func:`lightlab.checks.audit.audit_brdf`, ``audit_samples`` per incidence).

    Parameters
    ----------
    brdfs
        Loaded BRDFs (:func:`lightlab.physics.brdfs.user.load_brdf`), with ``spec`` and ``params``
        as named: ``[(spec, params, brdf)]``.

    Returns
    -------
    rows, furnace, audits, left_out
        Energy rows, white-furnace rows (``brdf``, ``params`` and the :class:`FurnaceRow` fields),
        the audits (:meth:`~lightlab.checks.audit.BRDFAudit.to_dict`, ``brdf`` the spec as named), and
        ``{"scene", "why"}`` for what could not run (a numpy-only BRDF's furnace).
    """
    rows, furnace, audits, left_out = [], [], [], []
    for i, (spec, params, brdf) in enumerate(brdfs):
        row = analyse_brdf(brdf, angles_deg=angles).to_dict()
        row["brdf"], row["params"] = spec, dict(params)
        row["used_by"] = [dict(NAMED)]
        rows.append(row)
        if furnace_spp:
            numpy_only = getattr(brdf, "numpy_only", None)
            if numpy_only:
                left_out.append({"scene": f"white furnace of {spec}", "why": numpy_only})
            else:
                for r in white_furnace(brdf, spp=furnace_spp, variant=variant):
                    furnace.append({"brdf": spec, "params": dict(params)} | r.to_dict())
        impl = getattr(brdf, "impl", brdf)
        if callable(getattr(impl, "sample", None)) and callable(getattr(impl, "pdf", None)):
            result = audit_brdf(brdf, samples=audit_samples).to_dict()
            result["brdf"], result["params"] = spec, dict(params)
            audits.append(result)
        if progress is not None:
            progress(i + 1, len(brdfs))
    return rows, furnace, audits, left_out


def named_checks(rows: list[dict], furnace: list[dict], audits: list[dict]) -> list[dict]:
    """The verdicts on the BRDFs named with ``--brdf``, as check records counted in the run's summary
    (the user asked about them: a BRDF that gains energy, a furnace that disagrees or a sampling
    audit that fails makes the report fail, as ``lightlab energy`` and ``lightlab audit`` exit 1):
    one ``energy`` record per BRDF (max albedo - 1 against max(quadrature error,
    ENERGY_TOLERANCE)), one ``furnace`` record per BRDF that ran it (max |z| against its limit 4)
    and one ``audit`` record per audited BRDF (failed tests against 0)."""
    def largest(x: Any) -> float:
        return float(max(x)) if isinstance(x, (list, tuple)) else float(x)

    out = []
    for r in rows:
        label = _brdf_label(r["brdf"], r["params"]) if r["params"] else r["brdf"]
        err = max(largest(e) for e in r["albedo_error_estimate"])
        out.append(CheckRecord.judge(
            "energy", largest(r["excess"]), max(err, ENERGY_TOLERANCE), metric=f"{label}: max directional albedo - 1",
            unit="1", detail=f"max albedo {largest(r['max_albedo']):.6g} at {r['argmax_deg']:.3g} deg ({r['verdict']})",
            truth="lightlab's deterministic quadrature of f cos over the hemisphere; conserving when max albedo <= "
                  "1 + max(its error estimate, 1e-7), the rule of 'lightlab energy'").to_dict())
    for spec in dict.fromkeys(f["brdf"] for f in furnace):
        mine = [f for f in furnace if f["brdf"] == spec]
        worst = max(mine, key=lambda f: abs(f["z"]))
        out.append(CheckRecord.judge(
            "furnace", abs(worst["z"]), 4.0, passed=all(f["passed"] for f in mine), renderer="mitsuba",
            metric=f"{spec}: max |z| of Mitsuba's white furnace against lightlab's albedo", unit="ratio",
            detail=f"worst at {worst['theta_deg']:g} deg: Mitsuba {worst['mitsuba']:.6g} +- {worst['standard_error']:.2g}, "
                   f"lightlab {worst['lightlab']:.6g} ({len(mine)} angles, {worst['spp']} spp)",
            truth="lightlab's quadrature of the albedo; Mitsuba renders the BRDF under uniform white light").to_dict())
    for a in audits:
        failed = [t for i in a["incidences"] for t in i["tests"] if t["passed"] is False]
        total = sum(len(i["tests"]) for i in a["incidences"])
        out.append(CheckRecord.judge(
            "audit", float(len(failed)), 0.0, metric=f"{a['brdf']}: failed tests of the sampling audit", unit="count",
            detail=("; ".join(f"{t['label']}: {t['detail']}" for t in failed[:2]) if failed else
                    f"{total} of {total} tests pass ({a['samples']} samples per incidence)"),
            truth="the BRDF's own pdf and eval (chi-square, pdf integral, pdf support, mean weight)").to_dict())
    return out


def run_suite(out: Path, scenes: list[str] | None = None, quick: bool = False, refresh: bool = False,
              variant: str | None = None, refs: Path | None = None, progress: bool | None = None,
              bench: bool | None = None, sections: list[str] | None = None, brdfs: list[Any] | None = None,
              session: Session | None = None) -> dict:
    """Measure everything and return the results document (artefacts written under ``out``).

    Parameters
    ----------
    out
        Folder receiving ``artefacts/`` (the caller writes results.json and the page).
    scenes
        Names or files of scenes (default: every reference scene).
    quick
        Leave out :data:`SLOW_SCENES` (unless named), the small energy table, two white-furnace
        cases at 4096 spp, no error-against-time; references are used from the cache when fresh.
    bench
        Measure error against run time (:mod:`lightlab.results.bench`) for the scenes of
        :data:`lightlab.results.bench.REPORT_SCENES` in the run; default: in full runs, not with ``quick``.
    brdfs
        BRDFs named on the command line, ``[(spec, params, brdf)]`` (:func:`named_brdfs`): added to
        the energy section with their white furnace.
    session
        How the units of the scenes, the energy table, the white furnace, the stability suite, the
        self-test and the benchmark run (:class:`lightlab.execution.Session`: backend, store of
        ``--resume``; default: this process); its pool is opened once for every phase.
    """
    t_start = time.perf_counter()
    skipped = []
    unknown = sorted(set(sections or ()) - set(GLOBAL_SECTIONS))
    if unknown:
        raise LightlabError(f"--sections: unknown section {unknown[0]!r} (allowed: {', '.join(GLOBAL_SECTIONS)})")
    # a report of given scenes runs what those scenes need; the global sections only when named
    wanted = set(GLOBAL_SECTIONS) if not scenes else set(sections or ())
    if bench:
        wanted.add("bench")
    if scenes:
        paths = scenes
    else:
        paths = [str(p) for p in reference_scene_paths()]
        if quick:
            skipped = [p for p in paths if Path(p).stem in SLOW_SCENES]
            paths = [p for p in paths if Path(p).stem not in SLOW_SCENES]
    loaded = [load_scene(p) for p in paths]  # every scene validated before anything runs
    env = inspect_environment()
    with_mitsuba = env.ok
    # what this run will do, decided once: the phases' progress labels count them (phase 2/7 ...)
    cases = (QUICK_ENERGY_CASES if quick else ENERGY_CASES) if "energy" in wanted else []
    cases_wf = (FURNACE_CASES[:2] if quick else FURNACE_CASES) if with_mitsuba and "furnace" in wanted else []
    # the full suite where named (or in the full report), else the cases of the scenes' features
    features = None if "stability" in wanted else scene_features(loaded)
    bench_scenes = [s for s in loaded if s.name in REPORT_SCENES]  # the Scene objects measured below
    with_bench = bool((not quick if bench is None else bench) and "bench" in wanted and bench_scenes and with_mitsuba)
    phase = Phases(["scenes", "energy" if cases else None, "energy of the scenes' BRDFs" if scenes else None,
                    "BRDFs named with --brdf" if brdfs else None,
                    "white furnace" if cases_wf else None, "stability" if features is None or features else None,
                    "colour", "self-test", "error vs time" if with_bench else None])
    session = session or Session()
    if session.backend.kind != "serial" and session.init is None:
        session.init = worker_setup(variant, session.threads_per_worker(), with_mitsuba)
    # one pool for every phase: its workers start (and load Mitsuba) once, inheriting the run's
    # render cache (lightlab.render.cache), through which the units share lightlab's renders
    with run_cache(), session.opened():
        return _measure(session, out, loaded, paths, skipped, quick, refresh, variant, refs, progress, brdfs, env,
                        with_mitsuba, wanted, cases, cases_wf, features, bench_scenes, with_bench, phase, scenes,
                        t_start)


def _measure(session: Session, out: Path, loaded: list, paths: list, skipped: list, quick: bool, refresh: bool,
             variant: str | None, refs: Path | None, progress: bool | None, brdfs: list | None, env: Any,
             with_mitsuba: bool, wanted: set, cases: list, cases_wf: list, features: Any, bench_scenes: list,
             with_bench: bool, phase: Phases, scenes: list[str] | None, t_start: float) -> dict:
    """:func:`run_suite`'s phases once it has decided what to run: each phase's units run by ``session``."""
    t0 = time.perf_counter()
    sources = [scene_source(p) for p in paths]
    reason = env.fix or "Mitsuba is not usable here (see 'lightlab doctor')"
    outcome = session.run([Unit(f"scenes/{i:03d} {scene.name}", scene_unit,
                                (source, refresh, variant, str(refs) if refs else None, with_mitsuba, reason))
                           for i, (scene, source) in enumerate(zip(loaded, sources))], phase("scenes"), progress=progress)
    scene_outputs = _units_or_raise(outcome, "scenes")
    for source, done in zip(sources, scene_outputs):  # written here, by the client, once every scene is done
        store_references(source, done["references"], str(refs) if refs else None)
        write_artefacts(out, done["artefacts"])
    results = [done["entry"] for done in scene_outputs]
    variants_used = [done["variant"] for done in scene_outputs if done["variant"]]
    t_scenes = time.perf_counter() - t0
    t0 = time.perf_counter()
    energy: list[dict] = []
    if cases:
        outcome = session.run([Unit(f"energy/{i:03d} {_brdf_label(name, params)}", energy_unit,
                                    (name, params, QUICK_ANGLES if quick else None))
                               for i, (name, params) in enumerate(cases)], phase("energy"), progress=progress)
        energy += _units_or_raise(outcome, "energy")
    energy_left_out: list[dict] = []
    if scenes:  # a report of given scenes: the energy of their own BRDFs (beside the table where named)
        with progress_bar(phase("energy of the scenes' BRDFs"), len(loaded), progress) as update:
            rows, energy_left_out = scene_energy(loaded, QUICK_ANGLES if quick else None, table=energy,
                                                 progress=update)
        energy += rows
    furnace = []
    audits: list[dict] = []
    brdf_checks: list[dict] = []
    if brdfs:
        with progress_bar(phase("BRDFs named with --brdf"), len(brdfs), progress) as update:
            rows, named_furnace, audits, named_left_out = named_brdfs(
                brdfs, QUICK_ANGLES if quick else None, (4096 if quick else 65536) if with_mitsuba else None,
                variant, progress=update, audit_samples=200_000 if quick else 1_000_000)
        energy += rows
        furnace += named_furnace
        brdf_checks = named_checks(rows, named_furnace, audits)
        energy_left_out += named_left_out
        if not with_mitsuba:
            energy_left_out.append({"scene": "white furnace of the BRDFs named with --brdf",
                                    "why": env.fix or "Mitsuba is not usable here (see 'lightlab doctor')"})
    if cases_wf:
        outcome = session.run([Unit(f"furnace/{i:03d} {_brdf_label(name, params)}", furnace_unit,
                                    (name, params, 4096 if quick else 65536, variant))
                               for i, (name, params) in enumerate(cases_wf)], phase("white furnace"), progress=progress)
        furnace += [row for done in _units_or_raise(outcome, "white furnace") for row in done["rows"]]
    t_energy = time.perf_counter() - t0
    t0 = time.perf_counter()

    stability_doc = None
    if features is None or features:
        # quick runs keep Mitsuba's accumulation cases to one pass size (65536 spp)
        stability_doc = run_stability(with_mitsuba=with_mitsuba, features=features,
                                      **({"spp_list": (65536,)} if quick else {}), session=session,
                                      progress=progress, label=phase("stability"))
        if features is not None and not stability_doc["cases"]:
            stability_doc = None  # no case of theirs ran: the left-out entry says which features they have
    t_stability = time.perf_counter() - t0
    t0 = time.perf_counter()

    with progress_bar(phase("colour"), 1, progress) as update:
        colour_doc = colour_document(loaded, published="colour-values" in wanted)
        update(1, 1)
    t_colour = time.perf_counter() - t0
    t0 = time.perf_counter()

    # full runs plant the whole fault matrix; quick runs measure the sensitivity table only
    selftest_doc = selftest(with_mitsuba=with_mitsuba, scenes=[s for s in loaded if not s.is_spectral],
                            matrix=not quick, session=session, progress=progress, label=phase("self-test"))
    t_selftest = time.perf_counter() - t0
    t0 = time.perf_counter()
    energy_curve = None
    if with_bench:
        # in this process, whatever the backend: a benchmark's times mean the same only when each
        # measurement has the machine (and Mitsuba its usual threads) to itself, as in 'lightlab bench'
        alone = Session(store=session.store, times=session.times, journal=session.journal)
        measured = run_bench(scenes=bench_scenes, budget_spp=1024, seeds=2, variant=variant,
                             tolerances=REPORT_TOLERANCES, converged=REPORT_CONVERGED,
                             environment=env.to_dict(), session=alone, label=phase("error vs time"),
                             show_progress=progress)
        energy_curve = _attach_bench(results, measured)
    t_bench = time.perf_counter() - t0
    doc = {
        "version": SCHEMA_VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "environment": env.to_dict(),
        "options": {"quick": quick, "refresh": refresh, "variant": variant, "scenes": [s.name for s in loaded],
                    "left_out": [{"scene": Path(p).stem, "why": "--quick leaves out the slowest scenes; run "
                                  "without --quick (or name them with --scenes)"} for p in skipped]
                    + _left_out_sections(wanted, energy, features, stability_doc is not None)
                    + energy_left_out
                    + [entry for scene in loaded for entry in colourless_surfaces(scene)],
                    "sections": sorted(wanted)},
        "summary": summarise(results, colour_doc["checks"] + brdf_checks),
        "scenes": results,
        "energy": energy,
        "colour": colour_doc,
        "phases": {"scenes_s": t_scenes, "energy_s": t_energy, "stability_s": t_stability, "colour_s": t_colour,
                   "error_vs_time_s": t_bench, "selftest_s": t_selftest,
                   "total_s": time.perf_counter() - t_start},
    }
    used = active_variant() or (variants_used[0] if variants_used else None)
    if with_mitsuba and used is not None:  # None: every reference was cached, Mitsuba never started
        doc["options"]["variant_used"] = used
    doc["execution"] = {"backend": session.backend.to_dict(), "where": session.backend.describe(),
                        "phases": [_run_line(label, o) for label, o in session.journal]}
    if energy_curve:
        doc["error_vs_time"] = energy_curve
    if furnace:
        doc["white_furnace"] = furnace
    if audits:
        doc["audit"] = audits
    if brdf_checks:
        doc["brdf_checks"] = brdf_checks
    doc["selftest"] = selftest_doc
    if stability_doc is not None:
        doc["stability"] = stability_doc
    return doc
