"""
Validation against Mitsuba
==========================

One scene file, rendered by lightlab and by Mitsuba 3, compared with statistics that know Mitsuba
is Monte Carlo (:mod:`lightlab.checks.compare`). Images: lightlab's deterministic image against the
reference's per-pixel mean and variance. Probes: Mitsuba's radiancemeters; deterministic under
delta lights (relative tolerance), z-tested under area lights and ambient.

Where the scene has no Mitsuba counterpart (linear fog, lecture attenuation, ...) the result says
``"analytic only"`` with the reason. Gouraud shading has none either: such meshes are compared as
Phong shading (the same vertex normals), and said so.

- :class:`ImageResult`, :class:`SceneValidation`, :func:`validate_scene`, :func:`comparable_scene`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lightlab.checks.compare import ImageComparison, ProbeComparison, compare_image, compare_probe
from lightlab.errors import LightlabError
from lightlab.mitsuba_bridge.references import ensure_probe_reference, ensure_reference
from lightlab.mitsuba_bridge.translate import Untranslatable, translation_tolerance
from lightlab.render.renderer import Renderer
from lightlab.render.spectral import probe_spectral, render_spectral, scene_nodes
from lightlab.scene.schema import Camera, Mesh, Scene

__all__ = ["ImageResult", "SceneValidation", "validate_scene", "comparable_scene", "compare_probes", "spectral_note"]


def spectral_note(scene: Scene) -> str:
    """How a spectral scene is compared (for the report and ``lightlab compare``)."""
    return (f"spectral scene: lightlab renders images by their spectral terms (geometric factors times spectral "
            f"products integrated exactly against the CIE 1931 CMFs) and probes at {len(scene_nodes(scene))} wavelengths "
            f"(a {scene.spectral_step:g} nm grid over 360-830 nm and the samples of sampled spectra); Mitsuba renders "
            "in its spectral variant; compared in CIE XYZ. Every colour goes to Mitsuba as a spectrum (grey RGB "
            "as a 'uniform' spectrum), so Mitsuba's RGB upsampling (Jakob & Hanika 2019; emitters also "
            "multiplied by D65) never applies. Mitsuba's spectral results are divided by 1.0010 "
            "(lightlab.mitsuba_bridge.render.spectral_y_bias): its MI_CIE_Y_NORMALIZATION = 1/106.7503 while its own "
            "CMF table integrates to 106.857, so a flat spectrum renders Y = 1.0010 there")


def comparable_scene(scene: Scene) -> tuple[Scene, list[str]]:
    """The scene as Mitsuba can render it, and notes on what was changed (Gouraud -> Phong)."""
    notes = []
    shapes = []
    for s in scene.shapes:
        if isinstance(s, Mesh) and s.shading == "gouraud":
            shapes.append(dataclasses.replace(s, shading="phong"))
            notes.append(f"{s.name}: Gouraud shading has no Mitsuba counterpart; compared as Phong shading")
        else:
            shapes.append(s)
    return (dataclasses.replace(scene, shapes=tuple(shapes)) if notes else scene), notes


@dataclass
class ImageResult:
    """One camera's comparison."""

    camera: str
    comparison: ImageComparison
    lightlab: np.ndarray
    mitsuba: np.ndarray
    reference_status: str
    lightlab_seconds: float
    mitsuba_seconds: float
    reference_spp: int


@dataclass
class SceneValidation:
    """Everything ``lightlab compare`` found for one scene."""

    scene: str
    images: list[ImageResult] = field(default_factory=list)
    probes: list[ProbeComparison] = field(default_factory=list)
    analytic_only: str | None = None
    notes: list[str] = field(default_factory=list)
    probe_reference_status: str | None = None
    timings: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """Every image and probe comparison passed (vacuously true when analytic only)."""
        return all(r.comparison.passed for r in self.images) and all(p.passed for p in self.probes)

    def to_dict(self) -> dict:
        """JSON-ready results."""
        return {
            "scene": self.scene,
            "passed": self.passed,
            "analytic_only": self.analytic_only,
            "notes": self.notes,
            "images": [{"camera": r.camera, "reference": r.reference_status, "reference_spp": r.reference_spp,
                        "lightlab_s": r.lightlab_seconds, "mitsuba_s": r.mitsuba_seconds} | r.comparison.to_dict()
                       for r in self.images],
            "probes": [p.to_dict() for p in self.probes],
            "probe_reference": self.probe_reference_status,
            "timings": self.timings,
        }


def compare_probes(scene: Scene, ours: list, mitsuba_probes: list[dict]) -> tuple[list[ProbeComparison], list[str]]:
    """lightlab's probes (:class:`~lightlab.render.renderer.ProbeResult`) against Mitsuba's (the
    cached probe reference's entries), E and L of each: to a relative tolerance under delta lights,
    z-tested (Sidak over every value) under area lights, ambient, and in spectral scenes (Mitsuba
    samples wavelengths there). Returns the comparisons and the notes on the translation's own
    error (a baked spot profile).

    Raises
    ------
    LightlabError
        The reference lacks one of the scene's probes (it is stale: regenerate it).
    """
    deterministic = not scene.area_lights and scene.ambient is None and not scene.is_spectral
    extra, why = translation_tolerance(scene)
    n = 2 * len(ours)
    scales = {q: max([float(np.max(np.abs(t[q]))) for t in mitsuba_probes] or [0.0]) for q in ("E", "L")}
    by_name = {t["name"]: t for t in mitsuba_probes}
    missing = [p.name for p in ours if p.name not in by_name]
    if missing:
        raise LightlabError(f"{scene.name}: the Mitsuba probe reference has no probe {missing[0]!r}; "
                            f"regenerate it with 'lightlab reference {scene.name}'")
    out = []
    for mine, theirs in ((p, by_name[p.name]) for p in ours):
        for q in ("E", "L"):
            out.append(compare_probe(mine.name, q, getattr(mine, q), np.asarray(theirs[q]),
                                     np.asarray(theirs[f"{q}_var_xyz"]), int(theirs["spp"]), deterministic,
                                     n_tests=n, extra_rtol=2.0 * extra, scene_scale=scales[q]))
    return out, why


def validate_scene(scene: Scene, refresh: bool = False, spp: int | None = None, refs: Path | None = None,
                   variant: str | None = None, cameras: tuple[Camera, ...] | None = None,
                   lightlab_spp: int | None = None) -> SceneValidation:
    """Compare lightlab with Mitsuba on every camera and probe of ``scene``.

    Parameters
    ----------
    refresh
        Re-render references even when the cached ones are fresh.
    spp
        Reference samples per pixel (default: chosen for the target standard error).
    refs
        A chosen reference folder (``--refs``); None: the scene's own, by the rule of
        :func:`lightlab.mitsuba_bridge.references.refs_dir`.
    """
    result = SceneValidation(scene.name)
    comparable, notes = comparable_scene(scene)
    result.notes.extend(notes)
    renderer = Renderer(comparable)
    if comparable.is_spectral:
        result.notes.append(spectral_note(comparable))
    t_ll = t_mi = 0.0
    try:
        for camera in cameras if cameras is not None else comparable.cameras:
            ref = ensure_reference(comparable, camera, spp, refresh, refs, variant)
            t0 = time.perf_counter()
            image = (render_spectral(comparable, camera, lightlab_spp) if comparable.is_spectral
                     else renderer.render(camera, lightlab_spp))
            t_ll += time.perf_counter() - t0
            t_mi += ref.image.seconds + ref.image.first_pass_seconds
            cmp = compare_image(image.radiance, ref.image.mean, ref.image.mean_xyz, ref.image.var_xyz, ref.image.spp)
            result.images.append(ImageResult(camera.name, cmp, image.radiance, ref.image.mean, ref.status,
                                             image.seconds, ref.image.seconds + ref.image.first_pass_seconds,
                                             ref.image.spp))
        if comparable.probes:
            mitsuba_probes, meta, status = ensure_probe_reference(comparable, refresh, refs, variant)
            result.probe_reference_status = status
            t0 = time.perf_counter()
            ours = probe_spectral(comparable) if comparable.is_spectral else renderer.probes()
            t_ll += time.perf_counter() - t0
            t_mi += float(meta.get("seconds", 0.0))
            comparisons, why = compare_probes(comparable, ours, mitsuba_probes)
            result.notes.extend(why)
            result.probes.extend(comparisons)
    except Untranslatable as exc:
        result.images.clear()
        result.probes.clear()
        result.analytic_only = str(exc)
    result.timings = {"lightlab_s": t_ll, "mitsuba_s": t_mi}
    return result
