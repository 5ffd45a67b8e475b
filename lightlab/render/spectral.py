"""
Spectral rendering
==================

Scenes whose lights or surfaces are given as spectra are rendered per wavelength and integrated
against the CIE 1931 colour-matching functions; RGB scenes never come here.

Direct lighting is linear in every colour of the scene, channel by channel, so lightlab's RGB
renderer computes spectral radiance exactly when its three channels carry three wavelengths
(:meth:`lightlab.scene.schema.Scene.at_wavelengths`). The scene is rendered at the nodes
``360, 360 + step, ..., 830`` nm (``spectral_step`` of the scene, 5 nm by default: the CIE's
recommended interval, and the spacing of Mitsuba 3's own CMF table), three nodes per pass, and

    XYZ = sum_k L(lambda_k) W_k

with the weights of :func:`lightlab.colour.node_weights`: the exact integral of the piecewise-linear
interpolant of L through the nodes times the CMFs, normalised so that a flat spectrum of radiance 1
has Y = 1 (Mitsuba's convention, ``MI_CIE_Y_NORMALIZATION``). The linear-RGB image of a spectral
render is that XYZ through the matrix Mitsuba 3 uses (:func:`lightlab.compare.xyz_to_rgb`), so the
two renderers' RGB images are comparable channel by channel.

The nodes are the regular grid plus every sample wavelength of the scene's sampled spectra
(``type = "samples"``) inside 360..830 nm, and a node just outside each non-zero end of one (a
sampled spectrum is 0 outside its samples: a step), so a spectrum given by a few samples -- a narrow
line, a reflectance with a sharp edge -- is represented exactly by the interpolant: with one sampled
spectrum times smooth ones the only error is the grid's on the smooth factors. Measured in
``tests/test_spectral.py``: a 3000 K blackbody light on a sampled reflectance, 3.6e-4 of the
continuous integral at 5 nm, 1.9e-5 at 1 nm (the error falls as the step squared).

- :class:`SpectralImage`, :func:`render_spectral`, :func:`probe_spectral`, :func:`scene_nodes`,
  :func:`wavelength_passes`.

References
----------
- CIE 015:2018, *Colorimetry*, 4th ed., section 7 (tristimulus values by summation at 5 nm or finer).
- Mitsuba 3 source, ``include/mitsuba/core/spectrum.h`` (``spectrum_to_xyz``, ``MI_CIE_Y_NORMALIZATION``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from lightlab.colour import CMF_RANGE, node_weights, spectral_nodes
from lightlab.compare import xyz_to_rgb
from lightlab.render.renderer import Image, ProbeResult, Progress, Renderer
from lightlab.scene.schema import Camera, Scene

__all__ = ["SpectralImage", "render_spectral", "probe_spectral", "wavelength_passes", "scene_nodes"]


@dataclass(frozen=True)
class SpectralImage(Image):
    """A spectral render: the :class:`~lightlab.render.renderer.Image` fields plus the XYZ image.

    Attributes
    ----------
    radiance
        (H, W, 3) linear RGB (Mitsuba's matrix) of ``xyz``, W/m^2/sr.
    xyz
        (H, W, 3) CIE XYZ of the spectral radiance, relative convention (flat 1 -> Y = 1).
    nodes
        Number of wavelength nodes.
    """

    xyz: np.ndarray | None = None
    nodes: int = 0


EDGE_NM = 1e-6
"""How far outside a sampled spectrum's non-zero end its extra node lies (nm)."""


def scene_nodes(scene: Scene) -> np.ndarray:
    """The wavelength nodes (nm) of a spectral scene: the ``spectral_step`` grid over 360..830 nm
    plus the sample wavelengths of its sampled spectra in that range.

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> nodes = scene_nodes(load_scene("spectral_area"))     # 10 nm grid + a line at 695, 700, 705 nm
    >>> len(nodes), [float(x) for x in nodes if 690 <= x <= 710]
    (50, [690.0, 695.0, 700.0, 705.0, 710.0])
    """
    extra = []
    for sc in scene.spectra:
        sp = sc.spectrum
        if sp.kind != "samples":
            continue
        extra += [float(w) for w in sp.wavelengths]
        # a spectrum is 0 outside its samples: a non-zero end is a step, which a node just outside it
        # (EDGE_NM beyond the end) reproduces to EDGE_NM x the value
        if sp.values[0] != 0.0:
            extra.append(float(sp.wavelengths[0]) - EDGE_NM)
        if sp.values[-1] != 0.0:
            extra.append(float(sp.wavelengths[-1]) + EDGE_NM)
    nodes = np.union1d(spectral_nodes(scene.spectral_step), np.asarray(extra, dtype=float))
    return nodes[(nodes >= CMF_RANGE[0]) & (nodes <= CMF_RANGE[1])]


def wavelength_passes(nodes: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Wavelength nodes in groups of three (the last padded by repetition) with their XYZ weights.

    Returns
    -------
    list of (wavelengths (3,), weights (3, 3))
        Padded entries carry zero weight.

    Examples
    --------
    >>> passes = wavelength_passes(spectral_nodes(10.0))
    >>> len(passes), passes[0][0].tolist()
    (16, [360.0, 370.0, 380.0])
    >>> round(float(sum(w[:, 1].sum() for _, w in passes)), 12)   # a flat spectrum has Y = 1
    1.0
    """
    weights = node_weights(nodes)
    out = []
    for k in range(0, len(nodes), 3):
        lam = nodes[k:k + 3]
        w = weights[k:k + 3]
        pad = 3 - len(lam)
        if pad:
            lam = np.concatenate([lam, np.repeat(lam[-1:], pad)])
            w = np.concatenate([w, np.zeros((pad, 3))])
        out.append((lam, w))
    return out


def render_spectral(scene: Scene, camera: Camera | None = None, spp: int | None = None,
                    progress: Progress | None = None) -> SpectralImage:
    """Render a spectral scene's camera: per-wavelength radiance integrated to XYZ.

    Parameters
    ----------
    scene
        A scene with spectra (``scene.is_spectral``); an RGB scene is rendered as it is, in RGB.
    camera, spp, progress
        As :meth:`lightlab.render.renderer.Renderer.render`; ``progress(done, total)`` counts passes.
    """
    camera = camera or scene.cameras[0]
    t0 = time.perf_counter()
    nodes = scene_nodes(scene)
    passes = wavelength_passes(nodes)
    xyz = np.zeros((camera.height, camera.width, 3))
    used = 0
    for i, (lam, w) in enumerate(passes):
        image = Renderer(scene.at_wavelengths(tuple(float(x) for x in lam))).render(camera, spp)
        xyz += image.radiance @ w  # (H, W, 3 wavelengths) x (3 wavelengths, XYZ)
        used = image.spp
        if progress is not None:
            progress(i + 1, len(passes))
    return SpectralImage(camera.name, xyz_to_rgb(xyz), used, time.perf_counter() - t0, xyz=xyz, nodes=len(nodes))


def probe_spectral(scene: Scene) -> list[ProbeResult]:
    """A spectral scene's probes: E and L integrated to XYZ per wavelength node, returned as linear
    RGB (Mitsuba's matrix, like :func:`render_spectral`)."""
    passes = wavelength_passes(scene_nodes(scene))
    acc: list[list[np.ndarray]] | None = None
    base: list[ProbeResult] = []
    for lam, w in passes:
        results = Renderer(scene.at_wavelengths(tuple(float(x) for x in lam))).probes()
        if acc is None:
            base = results
            acc = [[np.zeros(3), np.zeros(3)] for _ in results]
        for slot, r in zip(acc, results):
            slot[0] += np.asarray(r.E) @ w
            slot[1] += np.asarray(r.L) @ w
    out = []
    for r, (E, L) in zip(base, acc or []):
        out.append(ProbeResult(r.name, r.position, r.normal, r.view, xyz_to_rgb(E), xyz_to_rgb(L)))
    return out
