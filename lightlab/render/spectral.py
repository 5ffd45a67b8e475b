"""
Spectral rendering
==================

Scenes whose lights or surfaces are given as spectra are rendered spectrally and integrated against
the CIE 1931 colour-matching functions; RGB scenes never come here. Two methods, which the tests
hold against each other:

- ``"terms"`` (images, the default): direct lighting is a sum of terms, each the product of a
  geometric factor and of spectra: ``L(lambda) = sum_(l, s) G_ls,d kd_s(lambda) I_l(lambda) +
  G_ls,s ks_s(lambda) I_l(lambda) + G_e Le(lambda) + ...``. The geometric factors do not depend on
  the wavelength, so the RGB renderer computes them, three per pass (each channel switched on for
  one light and one BRDF component only), and ``XYZ = sum_t G_t int S_t(lambda) cmf(lambda) dl /
  int ybar dl`` with each term's spectral product sampled on the union of its factors' breakpoints and
  a 1 nm grid and integrated exactly against the CMF table (the product of two linear pieces is
  quadratic: about 1e-5 at 1 nm). No render grid; a scene with a light and two shapes takes one pass.
- ``"nodes"`` (probes, and images on request): per-wavelength radiance at wavelength nodes, as
  described next.

Direct lighting is linear in every colour of the scene, channel by channel, so lightlab's RGB
renderer computes spectral radiance exactly when its three channels carry three wavelengths
(:meth:`lightlab.scene.schema.Scene.at_wavelengths`). The scene is rendered at the nodes
``360, 360 + step, ..., 830`` nm (``spectral_step`` of the scene, 5 nm by default: the CIE's
recommended interval, and the spacing of Mitsuba 3's own CMF table), three nodes per pass, and

    XYZ = sum_k L(lambda_k) W_k

with the weights of :func:`lightlab.physics.colour.node_weights`: the exact integral of the piecewise-linear
interpolant of L through the nodes times the CMFs, normalised so that a flat spectrum of radiance 1
has Y = 1 (Mitsuba's convention, ``MI_CIE_Y_NORMALIZATION``). The linear-RGB image of a spectral
render is that XYZ through the matrix Mitsuba 3 uses (:func:`lightlab.physics.colour.xyz_to_rgb`), so the
two renderers' RGB images are comparable channel by channel.

The nodes are the regular grid plus every sample wavelength of the scene's sampled spectra
(``type = "samples"``) inside 360..830 nm, and a node just outside each non-zero end of one (a
sampled spectrum is 0 outside its samples: a step), so a spectrum given by a few samples -- a narrow
line, a reflectance with a sharp edge -- is represented exactly by the interpolant: with one sampled
spectrum times smooth ones the only error is the grid's on the smooth factors. Measured in
``tests/render/test_spectral.py``: a 3000 K blackbody light on a sampled reflectance, 3.6e-4 of the
continuous integral at 5 nm, 1.9e-5 at 1 nm (the error falls as the step squared).

- :class:`SpectralImage`, :func:`render_spectral`, :func:`probe_spectral`, :func:`scene_nodes`,
  :func:`wavelength_passes`, :class:`Term`, :func:`scene_terms`, :data:`METHODS`.

References
----------
- CIE 015:2018, *Colorimetry*, 4th ed., section 7 (tristimulus values by summation at 5 nm or finer).
- Mitsuba 3 source, ``include/mitsuba/core/spectrum.h`` (``spectrum_to_xyz``, ``MI_CIE_Y_NORMALIZATION``).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lightlab.physics.colour import CMF_RANGE, node_weights, spectral_nodes
from lightlab.physics.colour import Spectrum, spectrum_to_XYZ, xyz_to_rgb
from lightlab.physics.lights import AmbientLight
from lightlab.render.renderer import Image, ProbeResult, Progress, Renderer
from lightlab.scene.schema import LIGHT_COLOUR_FIELDS, AreaLight, Camera, Scene

if TYPE_CHECKING:
    from lightlab.physics.colour import Spectrum

__all__ = ["SpectralImage", "render_spectral", "probe_spectral", "wavelength_passes", "scene_nodes", "Term",
           "scene_terms", "METHODS"]

METHODS = ("terms", "nodes")
"""The spectral image methods (see the module docstring)."""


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
        Number of wavelength nodes (``"nodes"`` method; 0 for ``"terms"``).
    method, passes
        How it was computed, and how many RGB renders it took.
    """

    xyz: np.ndarray | None = None
    nodes: int = 0
    method: str = "terms"
    passes: int = 0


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


@dataclass(frozen=True)
class Term:
    """One term of a spectral scene's direct lighting: a light, what it meets, and their spectrum.

    Attributes
    ----------
    kind
        ``"kd"`` / ``"ks"`` (light ``light`` reflected by the diffuse or specular part of shape
        ``shape``), ``"emission"`` (area light ``light`` seen directly) or ``"fog"`` (the fog colour).
    light, shape
        Indices into ``Scene.lights`` / ``Scene.shapes`` (-1 where none).
    spectrum
        The term's spectral product (light times component), :class:`lightlab.physics.colour.Spectrum`.
    """

    kind: str
    light: int
    shape: int
    spectrum: "Spectrum"


def _colour_spectrum(scene: Scene, owner: str, index: int, attr: str, value) -> "Spectrum | None":
    """A colour of a spectral scene as a spectrum (its own, or the flat spectrum of a grey value);
    None for black."""
    s = scene.spectrum_of(owner, index, attr)
    if s is not None:
        return s if any(s.values) else None
    g = float(value[0])
    return Spectrum.constant(g) if g != 0.0 else None


def _product(a: "Spectrum", b: "Spectrum") -> "Spectrum":
    """a(lambda) b(lambda) sampled on both spectra's breakpoints and a 1 nm grid, within their common
    range (each is 0 outside its own). The product of two piecewise-linear functions is quadratic
    between breakpoints: sampled at 1 nm or finer its interpolant errs by h^2 |a' b'| / 4 at most."""
    lo = max(a.wavelengths[0], b.wavelengths[0], CMF_RANGE[0])
    hi = min(a.wavelengths[-1], b.wavelengths[-1], CMF_RANGE[1])
    if not hi > lo:
        return Spectrum.from_samples([CMF_RANGE[0], CMF_RANGE[1]], [0.0, 0.0])
    grid = np.union1d(np.union1d(a.wavelengths, b.wavelengths), np.arange(np.ceil(lo), hi, 1.0))
    grid = grid[(grid >= lo) & (grid <= hi)]
    return Spectrum.from_samples(grid, a(grid) * b(grid))


def scene_terms(scene: Scene) -> list[Term]:
    """Every non-zero term of a spectral scene's direct lighting (see :class:`Term`).

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> [(t.kind, t.light, t.shape) for t in scene_terms(load_scene("spectral_blackbody"))]
    [('kd', 0, 0), ('kd', 0, 1), ('ks', 0, 1)]
    """
    terms: list[Term] = []
    for k, light in enumerate(scene.lights):
        attr = LIGHT_COLOUR_FIELDS[type(light)]
        emitted = _colour_spectrum(scene, "lights", k, attr, getattr(light, attr))
        if emitted is None:
            continue
        if isinstance(light, AreaLight):
            terms.append(Term("emission", k, -1, emitted))
        for j, shape in enumerate(scene.shapes):
            if isinstance(light, AreaLight) and shape.name == light.shape:
                continue  # an emitter does not light itself
            parts = ("kd",) if isinstance(light, AmbientLight) or not shape.bsdf.has_lobe else ("kd", "ks")
            for part in parts:
                c = _colour_spectrum(scene, "shapes", j, part, getattr(shape.bsdf, part))
                if c is not None:
                    terms.append(Term(part, k, j, _product(emitted, c)))
    if scene.fog is not None and any(scene.fog.colour):
        terms.append(Term("fog", -1, -1, Spectrum.constant(float(scene.fog.colour[0]))))
    return terms


def _term_pass(scene: Scene, terms: list[Term]) -> Scene:
    """An RGB scene whose channel c renders the geometric factor of ``terms[c]`` alone: its light on
    in channel c (every other light off there), only its BRDF component on (every other off)."""
    def unit(hit: list[bool]) -> tuple[float, float, float]:
        return tuple(1.0 if h else 0.0 for h in hit) + (0.0,) * (3 - len(hit))  # type: ignore[return-value]

    lights = []
    for k, light in enumerate(scene.lights):
        attr = LIGHT_COLOUR_FIELDS[type(light)]
        lights.append(dataclasses.replace(light, **{attr: unit([t.light == k for t in terms])}))
    shapes = []
    for j, shape in enumerate(scene.shapes):
        bsdf = dataclasses.replace(shape.bsdf, kd=unit([t.kind == "kd" and t.shape == j for t in terms]),
                                   ks=unit([t.kind == "ks" and t.shape == j for t in terms]))
        shapes.append(dataclasses.replace(shape, bsdf=bsdf))
    fog = scene.fog
    if fog is not None:
        fog = dataclasses.replace(fog, colour=unit([t.kind == "fog" for t in terms]))
    return dataclasses.replace(scene, lights=tuple(lights), shapes=tuple(shapes), fog=fog, spectra=())


def _passes_of(terms: list[Term]) -> list[list[Term]]:
    """Terms packed three to a pass, the kd and ks terms of one (light, shape) pair always together.

    The renderer picks how it integrates an area light over a receiver from the receiver's BRDF (the
    closed form when it is Lambertian, quadrature when it has a specular part): a pass that carried a
    shape's kd term without its ks term would see a Lambertian receiver and integrate that term
    differently from the scene itself.

    Examples
    --------
    >>> from lightlab.physics.colour import Spectrum
    >>> flat = Spectrum.constant(1.0)
    >>> ts = [Term("emission", 0, -1, flat), Term("kd", 0, 1, flat), Term("kd", 0, 2, flat), Term("ks", 0, 2, flat)]
    >>> [[(t.kind, t.shape) for t in p] for p in _passes_of(ts)]
    [[('emission', -1), ('kd', 1)], [('kd', 2), ('ks', 2)]]
    """
    units: list[list[Term]] = []
    for t in terms:
        if t.kind == "ks" and units and units[-1][0].kind == "kd" and (units[-1][0].light, units[-1][0].shape) == (
                t.light, t.shape):
            units[-1].append(t)
        else:
            units.append([t])
    passes: list[list[Term]] = []
    for unit in units:
        for p in passes:
            if len(p) + len(unit) <= 3:
                p.extend(unit)
                break
        else:
            passes.append(list(unit))
    return passes


def _render_terms(scene: Scene, camera: Camera, spp: int | None, progress: Progress | None) -> tuple[np.ndarray, int, int]:
    """XYZ image by the term decomposition; (xyz, footprint nodes used, passes)."""
    terms = scene_terms(scene)
    # a channel lighting through an area light also sees that emitter's front directly: its emission
    # term is rendered too and subtracted from those channels
    emission = {t.light: t for t in terms if t.kind == "emission"}
    groups = _passes_of(terms)
    G: dict[int, np.ndarray] = {}
    used = 0
    for i, group in enumerate(groups):
        image = Renderer(_term_pass(scene, group)).render(camera, spp)
        used = image.spp
        for c, t in enumerate(group):
            G[id(t)] = image.radiance[..., c]
        if progress is not None:
            progress(i + 1, len(groups))
    xyz = np.zeros((camera.height, camera.width, 3))
    for t in terms:
        g = G[id(t)]
        if t.kind in ("kd", "ks") and t.light in emission:
            g = g - G[id(emission[t.light])]
        xyz += g[..., None] * spectrum_to_XYZ(t.spectrum)
    return xyz, used, len(groups)


def render_spectral(scene: Scene, camera: Camera | None = None, spp: int | None = None,
                    progress: Progress | None = None, method: str = "terms") -> SpectralImage:
    """Render a spectral scene's camera to XYZ (and linear RGB).

    Parameters
    ----------
    scene
        A scene with spectra (``scene.is_spectral``).
    camera, spp, progress
        As :meth:`lightlab.render.renderer.Renderer.render`; ``progress(done, total)`` counts passes.
    method
        ``"terms"`` (exact, one pass per three terms) or ``"nodes"`` (per-wavelength radiance at
        :func:`scene_nodes`, one pass per three wavelengths); see the module docstring.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if scene.clamp is not None:
        raise ValueError("a spectral scene cannot be clamped (the seed's clamp acts per RGB channel)")
    camera = camera or scene.cameras[0]
    t0 = time.perf_counter()
    if method == "terms":
        xyz, used, passes = _render_terms(scene, camera, spp, progress)
        return SpectralImage(camera.name, xyz_to_rgb(xyz), used, time.perf_counter() - t0, xyz=xyz, nodes=0,
                             method="terms", passes=passes)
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
    return SpectralImage(camera.name, xyz_to_rgb(xyz), used, time.perf_counter() - t0, xyz=xyz, nodes=len(nodes),
                         method="nodes", passes=len(passes))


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
