"""
The report's units of work
==========================

What ``lightlab report`` and ``lightlab reference`` hand to :mod:`lightlab.execution`: module-level
functions of plain arguments (scene names or file paths, BRDF names and parameters) that return
plain dicts, so that they run unchanged in this process, on local worker processes and on Dask
workers. A unit that renders a Mitsuba reference does not write it: it returns it
(:func:`lightlab.mitsuba_bridge.references.deferred_writes`), and the client writes it into its own
cache (:func:`store_references`) when the phase's units have all finished. A scene unit returns its
images as arrays; the client writes them as the report's EXR artefacts (:func:`write_artefacts`).

- :func:`scene_unit`, :func:`reference_unit`, :func:`energy_unit`, :func:`furnace_unit`,
  :func:`worker_setup`, :func:`store_references`, :func:`write_artefacts`, :func:`scene_source`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.checks.context import SceneRun
from lightlab.checks.energy.engine import analyse_brdf
from lightlab.checks.furnace import white_furnace
from lightlab.checks.registry import evaluate
from lightlab.checks.validation import comparable_scene, spectral_note
from lightlab.io.exr import write_exr
from lightlab.mitsuba_bridge.references import deferred_writes, ensure_probe_reference, make_reference, write_references
from lightlab.mitsuba_bridge.runtime import active_variant, choose_variant, prepare_worker
from lightlab.mitsuba_bridge.translate import Untranslatable
from lightlab.physics.brdfs import make_brdf
from lightlab.render.spectral import scene_nodes
from lightlab.scene import load_scene
from lightlab.scene.checks import mitsuba_counterpart_missing

__all__ = ["scene_unit", "reference_unit", "energy_unit", "furnace_unit", "worker_setup", "store_references",
           "write_artefacts", "scene_source"]


def scene_source(text: str) -> str:
    """How a unit names a scene: a reference scene by its name (found on every worker that has
    lightlab), a scene file by its absolute path (the workers must see the same file)."""
    path = Path(text)
    return str(path.resolve()) if path.suffix == ".toml" or path.is_file() else text


def worker_setup(variant: str | None, threads: int | None, with_mitsuba: bool) -> tuple:
    """The workers' set-up for :func:`lightlab.execution.run_units`: Mitsuba's variant (the one this
    process would choose, so that every worker renders alike) and Dr.Jit's threads."""
    chosen = None
    if with_mitsuba:
        chosen = choose_variant(variant)
    return (prepare_worker, (chosen, threads, with_mitsuba))


def _artefact_names(scene: str, camera: str, kinds: list[str]) -> dict[str, str]:
    stem = camera.replace(" ", "_").replace("/", "_")
    return {kind: f"artefacts/{scene}/{stem}.{kind}.exr" for kind in kinds}


def scene_unit(source: str, refresh: bool, variant: str | None, refs: str | None, with_mitsuba: bool,
               mitsuba_reason: str) -> dict:
    """One scene's declared checks (:func:`lightlab.checks.registry.evaluate`) on one shared
    :class:`~lightlab.checks.context.SceneRun`.

    Returns ``{"entry", "artefacts", "references", "variant"}``: the scene's entry of the results
    document (artefact paths relative to the report folder), the images to write there
    (``{path: {"image", "scene", "camera", "kind"}}``), the Mitsuba references rendered for it (for
    :func:`store_references`) and the Mitsuba variant that rendered (None: none ran).
    """
    t0 = time.perf_counter()
    scene = load_scene(source)
    with deferred_writes() as pending:
        run = SceneRun(scene, with_mitsuba=with_mitsuba, mitsuba_reason=mitsuba_reason, refresh=refresh,
                       refs=Path(refs) if refs else None, variant=variant)
        records = evaluate(run)
        missing = mitsuba_counterpart_missing(scene)
        entry: dict[str, Any] = {"name": scene.name, "description": scene.description,
                                 "declared_checks": list(scene.checks), "images": [], "probes": [],
                                 "notes": list(run.comparable[2]), "analytic_only": missing}
        if scene.is_spectral:
            entry["spectral"] = True
            entry["notes"].append(spectral_note(scene))
            entry["spectral_info"] = {"nodes": len(scene_nodes(scene)), "step_nm": scene.spectral_step,
                                      "image_method": "spectral terms (exact integrals)",
                                      "mitsuba_variant": (choose_variant(None, spectral=True)
                                                          if with_mitsuba and missing is None else None),
                                      "note": "every colour is sent to Mitsuba as a spectrum (no RGB upsampling); "
                                              "Mitsuba's spectral results divided by its CMF normalisation bias 1.0010"}
        for r in records:
            if r.name == "probes" and r.data.get("comparisons"):
                entry["probes"] = r.data["comparisons"]
        artefacts: dict[str, dict] = {}
        for cam in scene.cameras:
            compared = cam.name in run._comparisons
            images = {"lightlab": run.image(cam) if compared else run.image(cam, comparable=False)}
            extra: dict[str, Any] = {}
            if compared:
                cmp = run.comparison(cam)
                ref = run.reference(cam)
                images |= {"mitsuba": ref.image.mean, "diff": cmp.diff, "z": cmp.z}
                extra = {"reference": ref.status, "reference_spp": ref.image.spp,
                         "mitsuba_s": ref.image.seconds + ref.image.first_pass_seconds, **cmp.to_dict()}
            paths = _artefact_names(scene.name, cam.name, list(images))
            for kind, img in images.items():
                artefacts[paths[kind]] = {"image": np.asarray(img, dtype=np.float64), "scene": scene.name,
                                          "camera": cam.name, "kind": kind}
            entry["images"].append({"camera": cam.name, **paths, "lightlab_s": run.image_seconds.get(cam.name, 0.0),
                                    **extra})
        entry["checks"] = [r.to_dict() for r in records]
        entry["timings"] = {"lightlab_s": run.timings["lightlab_s"], "mitsuba_s": run.timings["mitsuba_s"],
                            "wall_s": time.perf_counter() - t0}
    return {"entry": entry, "artefacts": artefacts, "references": pending, "variant": active_variant()}


def write_artefacts(out: Path, artefacts: dict[str, dict]) -> None:
    """Write a scene unit's images as EXR files under the report folder ``out``."""
    for rel, a in artefacts.items():
        path = out / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        write_exr(path, a["image"], {"lightlab_scene": a["scene"], "lightlab_camera": a["camera"],
                                     "lightlab_content": a["kind"]})


def store_references(source: str, pending: list[dict], refs: str | None) -> list[Path]:
    """Write the references a unit rendered for the scene ``source`` into this machine's cache
    (the comparable scene's folder, as the unit rendered them)."""
    if not pending:
        return []
    comparable, _ = comparable_scene(load_scene(source))
    return write_references(comparable, pending, refs)


def reference_unit(source: str, camera: str | None, spp: int | None, refs: str | None, variant: str | None) -> dict:
    """A fresh Mitsuba reference of one camera of a scene (``camera`` None: its probes), for
    ``lightlab reference``: ``{"references", "line"}``, the reference to store and the line to
    print (or ``{"untranslatable": why}``)."""
    scene = load_scene(source)
    comparable, _ = comparable_scene(scene)
    try:
        with deferred_writes() as pending:
            if camera is None:
                _, meta, _ = ensure_probe_reference(comparable, True, Path(refs) if refs else None, variant)
                line = f"{len(comparable.probes)} probes, {meta['seconds']:.2f} s"
            else:
                cam = next(c for c in comparable.cameras if c.name == camera)
                ref = make_reference(comparable, cam, spp, Path(refs) if refs else None, variant)
                line = (f"{ref.image.spp} spp, {ref.image.variant}, "
                        f"{ref.image.seconds + ref.image.first_pass_seconds:.2f} s; {ref.status}")
    except Untranslatable as exc:
        return {"untranslatable": str(exc)}
    return {"references": pending, "line": line}


def energy_unit(name: str, params: dict, angles: list[float] | None) -> dict:
    """The energy analysis of a built-in BRDF (one row of the report's energy table)."""
    return analyse_brdf(make_brdf(name, **params), angles_deg=angles).to_dict()


def furnace_unit(name: str, params: dict, spp: int, variant: str | None) -> dict:
    """Mitsuba's white furnace of a built-in BRDF: ``{"rows": [...]}``, one per viewing angle."""
    return {"rows": [{"brdf": name, "params": params} | r.to_dict()
                     for r in white_furnace(make_brdf(name, **params), spp=spp, variant=variant)]}
