"""
A scene's run
=============

:class:`SceneRun` holds what the checks of one scene share: lightlab's renders and probes, the
Mitsuba references and comparisons. Each is computed once, on first use, and shared by every
check that needs it (a render is never made twice in one run: across a report's units of work
through :mod:`lightlab.render.cache`).

A run may carry a planted fault (:mod:`lightlab.checks.faults`): a scene handed to lightlab's
renderer instead of the declared one, or a transform of lightlab's images or of the references.
The checks judge whatever the run hands them against truths computed from the declared scene; the
self-test (``lightlab selftest``) uses this to prove that each verdict can fail.

- :class:`SceneRun`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.checks.compare import ImageComparison, compare_image
from lightlab.mitsuba_bridge.references import ensure_probe_reference, ensure_reference
from lightlab.render.cache import cached_image, render_key, store_image
from lightlab.render.renderer import ProbeResult, Renderer
from lightlab.render.spectral import probe_spectral, render_spectral
from lightlab.scene.schema import Camera, Scene
from lightlab.checks.validation import comparable_scene

__all__ = ["SceneRun"]


@dataclasses.dataclass
class SceneRun:
    """The shared products of one scene's checks.

    Parameters
    ----------
    scene
        The declared scene: every truth is computed from it.
    with_mitsuba
        Whether Mitsuba is usable here (else Mitsuba's records are not evaluated, with
        ``mitsuba_reason``).
    refresh, refs, variant
        Reference handling, as ``lightlab report``'s options.
    lightlab_scene
        The scene lightlab renders (default: ``scene``); a planted fault hands another.
    image_fault, reference_fault, probe_fault, mitsuba_probe_fault
        Transforms of lightlab's images ((H, W, 3) -> (H, W, 3)), of the reference images
        (``MitsubaImage -> MitsubaImage``), of lightlab's probes and of Mitsuba's probe values, for
        planted faults.
    """

    scene: Scene
    with_mitsuba: bool = True
    mitsuba_reason: str = "Mitsuba is not usable here (see 'lightlab doctor')"
    refresh: bool = False
    refs: Path | None = None
    variant: str | None = None
    lightlab_scene: Scene | None = None
    image_fault: Callable[[np.ndarray], np.ndarray] | None = None
    reference_fault: Callable[[Any], Any] | None = None
    probe_fault: Callable[[list[ProbeResult]], list[ProbeResult]] | None = None
    mitsuba_probe_fault: Callable[[list[dict]], list[dict]] | None = None
    timings: dict = dataclasses.field(default_factory=lambda: {"lightlab_s": 0.0, "mitsuba_s": 0.0})
    notes: list[str] = dataclasses.field(default_factory=list)
    _images: dict = dataclasses.field(default_factory=dict, repr=False)
    image_seconds: dict = dataclasses.field(default_factory=dict, repr=False)
    """Seconds of lightlab's render of each camera (by name)."""
    _centre: dict = dataclasses.field(default_factory=dict, repr=False)
    _references: dict = dataclasses.field(default_factory=dict, repr=False)
    _comparisons: dict = dataclasses.field(default_factory=dict, repr=False)

    def with_faults(self, **faults: Any) -> "SceneRun":
        """The same run with other planted faults (``image_fault=``, ``probe_fault=``, ...), sharing
        its unfaulted renders and references, so that a planted error costs no render. Not for
        ``lightlab_scene``: a run of another rendered scene renders anew."""
        if "lightlab_scene" in faults:
            raise ValueError("with_faults shares the renders of the same scene: build a new SceneRun instead")
        return dataclasses.replace(self, _comparisons={}, **faults)

    # ---- lightlab ---------------------------------------------------------------------------
    @property
    def subject(self) -> Scene:
        """The scene lightlab renders."""
        return self.lightlab_scene if self.lightlab_scene is not None else self.scene

    @cached_property
    def renderer(self) -> Renderer:
        """lightlab's renderer of :attr:`subject` (built once)."""
        return Renderer(self.subject)

    @cached_property
    def comparable(self) -> tuple[Scene, Scene, list[str]]:
        """(declared, rendered) scenes as Mitsuba can render them, and the notes on the changes."""
        declared, notes = comparable_scene(self.scene)
        rendered, _ = comparable_scene(self.subject)
        return declared, rendered, notes

    @cached_property
    def _comparable_renderer(self) -> Renderer:
        rendered = self.comparable[1]
        return self.renderer if rendered is self.subject else Renderer(rendered)

    @cached_property
    def probes(self) -> list[ProbeResult]:
        """lightlab's probes of :attr:`subject` (spectral scenes: per-wavelength, in RGB)."""
        t0 = time.perf_counter()
        if self.subject.is_spectral:
            out = probe_spectral(self.subject)
        else:
            out = self.renderer.probes()
        self.timings["lightlab_s"] += time.perf_counter() - t0
        return self.probe_fault(out) if self.probe_fault else out

    def image(self, camera: Camera, comparable: bool = True) -> np.ndarray:
        """lightlab's (H, W, 3) radiance image of ``camera`` (W/m^2/sr, linear RGB), rendered once.

        ``comparable``: of the scene as Mitsuba renders it (Gouraud meshes as Phong); otherwise of the
        scene as declared.
        """
        key = (camera.name, comparable and self.comparable[1] is not self.subject)
        if key not in self._images:
            t0 = time.perf_counter()
            scene = self.comparable[1] if key[1] else self.subject
            # the run's render cache: only for the declared scene (a planted fault's scene of the
            # same file must be rendered as it is)
            cache_key = render_key(self.scene, camera, key[1]) if self.lightlab_scene is None else None
            img = cached_image(cache_key)
            if img is None:
                if scene.is_spectral:
                    img = render_spectral(scene, camera).radiance
                else:
                    img = (self._comparable_renderer if key[1] else self.renderer).render(camera).radiance
                store_image(cache_key, img)
            seconds = time.perf_counter() - t0
            self.timings["lightlab_s"] += seconds
            self.image_seconds[camera.name] = seconds
            self._images[key] = img
        img = self._images[key]
        return self.image_fault(img) if self.image_fault else img

    def centre_image(self, camera: Camera, variant: str = "", scene: Scene | None = None) -> np.ndarray:
        """lightlab's image of ``camera`` at pixel centres (one ray per pixel, no edge refinement),
        of :attr:`subject` or of a ``variant`` of it (``scene``: e.g. without its ambient light),
        rendered once per run."""
        key = (camera.name, variant)
        if key not in self._centre:
            t0 = time.perf_counter()
            renderer = self.renderer if scene is None else Renderer(scene)
            self._centre[key] = renderer.render(camera, spp=1, edge_subpixels=0).radiance
            self.timings["lightlab_s"] += time.perf_counter() - t0
        img = self._centre[key]
        return self.image_fault(img) if self.image_fault else img

    # ---- Mitsuba ----------------------------------------------------------------------------
    def reference(self, camera: Camera) -> Any:
        """The Mitsuba reference of ``camera`` of the declared scene (cached on disk when fresh;
        :class:`lightlab.mitsuba_bridge.references.Reference`). Raises ``Untranslatable`` where the
        scene has no Mitsuba counterpart."""
        if camera.name not in self._references:
            ref = ensure_reference(self.comparable[0], camera, None, self.refresh, self.refs, self.variant)
            self.timings["mitsuba_s"] += ref.image.seconds + ref.image.first_pass_seconds if ref.status != "cached" else 0.0
            self._references[camera.name] = ref
        ref = self._references[camera.name]
        if self.reference_fault is not None:
            ref = dataclasses.replace(ref, image=self.reference_fault(ref.image))
        return ref

    def comparison(self, camera: Camera) -> ImageComparison:
        """lightlab's image of ``camera`` against its Mitsuba reference (:func:`compare_image`)."""
        if camera.name not in self._comparisons:
            ref = self.reference(camera).image
            self._comparisons[camera.name] = compare_image(self.image(camera), ref.mean, ref.mean_xyz, ref.var_xyz,
                                                           ref.spp)
        return self._comparisons[camera.name]

    @cached_property
    def mitsuba_probes(self) -> tuple[list[dict], dict, str]:
        """Mitsuba's probe values of the declared scene, their provenance and cache status."""
        probes, meta, status = ensure_probe_reference(self.comparable[0], self.refresh, self.refs, self.variant)
        if status != "cached":
            self.timings["mitsuba_s"] += float(meta.get("seconds", 0.0))
        if self.mitsuba_probe_fault is not None:
            probes = self.mitsuba_probe_fault(probes)
        return probes, meta, status
