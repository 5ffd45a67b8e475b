"""
Rendering with Mitsuba
======================

Per-pixel mean and variance of Mitsuba renders, accumulated safely: a render's film accumulates in
float32 and drifts by about 1e-3 beyond 65k spp in one pass, so a budget is split into passes of at
most :data:`PASS_SPP` samples with independent seeds, accumulated in float64.

Each pass runs Mitsuba's ``moment`` integrator around the direct-lighting integrator. It records
per-pixel first and second moments of the samples, in CIE XYZ (Mitsuba converts AOVs to XYZ), so
the per-sample variance is known in X, Y, Z; the mean is also kept in linear RGB. Comparisons are
done in XYZ, a linear invertible map of RGB (:data:`lightlab.physics.colour.SRGB_TO_XYZ`).

- :class:`MitsubaImage`, :func:`render_image`; :class:`MitsubaProbe`, :func:`render_probes`;
  :func:`render_face_flux`, :func:`render_interreflection`; :func:`moments`;
  :func:`spp_for_standard_error`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any
from dataclasses import dataclass, field

import numpy as np

from lightlab.mitsuba_bridge import translate
from lightlab.mitsuba_bridge.runtime import active_variant, mitsuba, threads
from lightlab.physics.lights import AmbientLight
from lightlab.scene.schema import AreaLight, Camera, Scene

__all__ = ["MitsubaImage", "MitsubaProbe", "render_image", "render_probes", "spp_for_standard_error", "PASS_SPP", "render_face_flux", "moments",
           "render_interreflection",
           "pass_counts", "measure_sensor", "timed_renderer"]

PASS_SPP = 4096
"""Largest sample count of one pass (float32 film accumulation stays below ~1e-5 there)."""


@dataclass(frozen=True)
class MitsubaImage:
    """A Mitsuba render: per-pixel mean (RGB and XYZ) and per-sample variance (XYZ).

    Attributes
    ----------
    camera
        Camera name.
    mean
        (H, W, 3) mean radiance, linear RGB, W/m^2/sr (float64 accumulation of passes).
    mean_xyz, var_xyz
        (H, W, 3) mean and per-sample variance of X, Y, Z; the variance of the mean is
        ``var_xyz / spp``.
    spp
        Total samples per pixel; ``seeds`` the pass seeds; ``pass_spp`` samples per pass.
    seconds
        Wall time of the passes after the first (kernels cached); ``first_pass_seconds`` includes
        JIT compilation.
    variant, threads
        Mitsuba variant and Dr.Jit thread count.
    """

    camera: str
    mean: np.ndarray
    mean_xyz: np.ndarray
    var_xyz: np.ndarray
    spp: int
    pass_spp: int
    seeds: tuple[int, ...]
    seconds: float
    first_pass_seconds: float
    variant: str
    threads: int


def spectral_y_bias(mi: Any) -> float:
    """How much brighter Mitsuba's spectral variants render than their own CMF table says: the
    integral of Mitsuba's ybar over 360..830 nm times ``MI_CIE_Y_NORMALIZATION``.

    Mitsuba 3.9.1 normalises by 1/106.7502594 while its tabulated CIE 1931 ybar (5 nm, linearly
    interpolated) integrates to 106.857, so a flat spectrum of radiance 1 renders Y = 1.0010 instead
    of 1: every spectral render is 0.1 % too bright in X, Y and Z alike. lightlab divides Mitsuba's
    spectral results by this factor (and variances by its square) and says so in the comparison's
    notes; RGB variants are not affected (1.0 there).
    """
    variant = mi.variant()
    if "spectral" not in variant:
        return 1.0
    if variant not in _Y_BIAS:
        _Y_BIAS[variant] = _y_bias(mi)
    return _Y_BIAS[variant]


_Y_BIAS: dict[str, float] = {}
"""spectral_y_bias per variant: computed once per process (a 9401-point table walk)."""


def _y_bias(mi: Any) -> float:
    wl = np.linspace(360.0, 830.0, 9401)  # 0.05 nm: the table is piecewise linear at 5 nm, trapezoid is exact
    if mi.variant().startswith("scalar_"):
        y = np.array([float(mi.cie1931_y(float(w))) for w in wl])
    else:
        y = np.array(mi.cie1931_y(mi.Float(wl.astype(np.float32))), dtype=np.float64).reshape(-1)
    integral = float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(wl)))
    return integral * float(mi.MI_CIE_Y_NORMALIZATION)


def pass_counts(spp: int, pass_spp: int) -> list[int]:
    """The samples per pass of a ``spp`` render in passes of at most ``pass_spp`` (equal to within 1)."""
    n = max(1, math.ceil(spp / pass_spp))
    base = spp // n
    return [base + (1 if i < spp - base * n else 0) for i in range(n)]


def render_image(scene: Scene, camera: Camera, spp: int, seed: int = 0, pass_spp: int = PASS_SPP,
                 variant: str | None = None) -> MitsubaImage:
    """Render ``camera`` with Mitsuba at ``spp`` samples per pixel, in float64-accumulated passes.

    Parameters
    ----------
    seed
        Seed of the first pass; pass i uses ``seed + i`` (independent streams).

    Raises
    ------
    lightlab.mitsuba_bridge.translate.Untranslatable
        The scene has no Mitsuba counterpart.
    """
    mi = mitsuba(variant, spectral=scene.is_spectral)
    counts = pass_counts(spp, pass_spp)
    scenes: dict[int, object] = {}
    total = np.zeros((camera.height, camera.width, 9))
    seeds = []
    first = None
    t_rest = 0.0
    for i, n in enumerate(counts):
        if n not in scenes:
            scenes[n] = mi.load_dict(translate.scene_dict(mi, scene, camera, n, moment=True))
        t0 = time.perf_counter()
        img = np.array(mi.render(scenes[n], seed=seed + i), dtype=np.float64)  # converts: synchronises
        dt = time.perf_counter() - t0
        if first is None:
            first = dt
        else:
            t_rest += dt
        total += img * n
        seeds.append(seed + i)
    total /= sum(counts)
    mean, mean_xyz, var_xyz = moments(mi, total)
    return MitsubaImage(camera.name, mean, mean_xyz, var_xyz, int(sum(counts)), pass_spp, tuple(seeds),
                        t_rest, float(first or 0.0), active_variant() or "", threads())


@dataclass(frozen=True)
class MitsubaProbe:
    """One probe measured by Mitsuba radiancemeters.

    Attributes
    ----------
    E, L
        Irradiance (W/m^2, RGB; pi times the radiance of a white diffuse stand-in) and outgoing
        radiance (W/m^2/sr, RGB).
    E_var_xyz, L_var_xyz
        Per-sample variances in XYZ (0 for probes lit only by delta lights: deterministic).
    spp
        Samples per measurement.
    """

    name: str
    E: np.ndarray
    L: np.ndarray
    E_xyz: np.ndarray
    L_xyz: np.ndarray
    E_var_xyz: np.ndarray
    L_var_xyz: np.ndarray
    spp: int
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready fields (the shapes of ``lightlab probe --json``)."""
        return {"name": self.name, "E": [float(v) for v in self.E], "L": [float(v) for v in self.L],
                "E_var_xyz": [float(v) for v in self.E_var_xyz], "L_var_xyz": [float(v) for v in self.L_var_xyz],
                "spp": self.spp}


def moments(mi: Any, total: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``moment`` integrator's channels (..., 9) as the mean RGB, the mean XYZ and the per-sample
    XYZ variance (m2 - m1^2, at least 0), the spectral variants' Y bias divided out
    (:func:`spectral_y_bias`)."""
    bias = spectral_y_bias(mi)
    mean_xyz = total[..., 3:6] / bias
    return (total[..., 0:3] / bias, mean_xyz,
            np.maximum(total[..., 6:9] / (bias * bias) - mean_xyz * mean_xyz, 0.0))


def measure_sensor(mi, d: dict, spp: int, pass_spp: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render the 1x1 sensor of scene dict ``d`` (a moment integrator) in passes, accumulated in float64:
    the mean RGB, the mean XYZ and the per-sample XYZ variance."""
    counts = pass_counts(spp, pass_spp)
    scenes: dict[int, object] = {}
    total = np.zeros(9)
    for i, n in enumerate(counts):
        if n not in scenes:
            d["sensor"]["sampler"]["sample_count"] = n
            scenes[n] = mi.load_dict(d)
        total += np.array(mi.render(scenes[n], seed=seed + i), dtype=np.float64).reshape(-1)[:9] * n
    total /= sum(counts)
    return moments(mi, total)


def render_probes(scene: Scene, spp: int | None = None, seed: int = 0, pass_spp: int = PASS_SPP,
                  variant: str | None = None) -> list[MitsubaProbe]:
    """Measure every probe: L on the real surface, E = pi L on a white diffuse stand-in.

    Mitsuba's integrators pick one emitter at random per sample, so each delta light (point, spot,
    directional) is measured in a scene of its own, where every sample gives the same value
    (deterministic, 16 samples), and the results are summed (radiance is linear in the lights).
    Area lights and ambient are measured together with ``spp`` samples (default 65536), and so is
    every light of a spectral scene (the spectral variants sample wavelengths: nothing is
    deterministic there).
    """
    mi = mitsuba(variant, spectral=scene.is_spectral)
    delta = [k for k, light in enumerate(scene.lights) if not isinstance(light, (AreaLight, AmbientLight))]
    stochastic = [k for k, light in enumerate(scene.lights) if isinstance(light, (AreaLight, AmbientLight))]
    if scene.is_spectral:  # wavelengths are sampled: every light is Monte Carlo, measured together with its variance
        delta, stochastic = [], list(range(len(scene.lights)))
    spp_mc = spp or 65536
    out = []
    for probe in scene.probes:
        acc = {q: [np.zeros(3), np.zeros(3), np.zeros(3)] for q in ("L", "W")}
        groups = [({k}, 16) for k in delta] + ([(set(stochastic), spp_mc)] if stochastic else [])
        for lights, n in groups:
            for q, irradiance in (("L", False), ("W", True)):
                d = translate.probe_scene_dict(mi, scene, probe, n, irradiance, lights)
                rgb, xyz, var = measure_sensor(mi, d, n, pass_spp, seed)
                acc[q][0] += rgb
                acc[q][1] += xyz
                acc[q][2] += var if lights is not None and n == spp_mc and stochastic and lights == set(stochastic) else 0.0
        L, L_xyz, L_var = acc["L"]
        W, W_xyz, W_var = acc["W"]
        out.append(MitsubaProbe(probe.name, math.pi * W, L, math.pi * W_xyz, L_xyz, math.pi ** 2 * W_var, L_var,
                                spp_mc if stochastic else 16, {"deterministic": not stochastic}))
    return out


def render_face_flux(scene: Scene, shape: str, resolution: int = 64, spp: int = 16, seed: int = 0,
                     variant: str | None = None) -> tuple[np.ndarray, float]:
    """The radiant flux (W, RGB) the rectangle ``shape`` receives, measured by Mitsuba:
    an orthographic sensor whose film is the rectangle, on a white diffuse stand-in
    (:func:`lightlab.mitsuba_bridge.translate.face_scene_dict`), Phi = pi mean(L) A; and the
    variance of its Y (W^2) from the per-pixel moments: var(mean) = pi^2 A^2 sum(var_pixel) /
    (spp N^2) over the N pixels (the samples' positions are uniform over each pixel, so the
    pixels' mean is an unbiased estimate of the mean over the rectangle).
    """
    mi = mitsuba(variant, spectral=scene.is_spectral)
    rect = scene.shape(shape)
    img = np.array(mi.render(mi.load_dict(translate.face_scene_dict(mi, scene, rect, resolution, spp)), seed=seed),
                   dtype=np.float64)
    rgb, _, var_xyz = moments(mi, img)
    mean_rgb = rgb.reshape(-1, 3).mean(axis=0)
    var_pix = var_xyz[..., 1]
    area = float(rect.size[0] * rect.size[1])
    n = var_pix.size
    flux = math.pi * area * mean_rgb
    var = (math.pi * area) ** 2 * float(var_pix.sum()) / (spp * n * n)
    return flux, var


def render_interreflection(scene: Scene, reflectance: float, batches: int = 16, spp: int = 8192, seed: int = 0,
                           variant: str | None = None) -> dict[str, tuple[float, float]]:
    """Mitsuba's mean interreflected irradiance (W/m^2, the G channel) over each rectangle of a
    closed room whose surfaces all have ``reflectance``
    (:func:`lightlab.mitsuba_bridge.translate.interreflection_scene`), and its standard error:
    ``batches`` independent renders of ``spp`` samples per rectangle (seeds ``seed + i``), the
    error from the spread of the batch means (a long-path estimator's tail makes the per-sample
    moment's variance an underestimate at high reflectances: measured 3x at rho = 0.95)."""
    mi = mitsuba(variant)
    loaded, names = translate.interreflection_scene(mi, scene, reflectance, spp)
    out = {}
    for k, name in enumerate(names):
        means = np.array([float(np.array(mi.render(loaded, sensor=k, seed=seed + 1000 * k + i),
                                         dtype=np.float64).reshape(-1)[1]) for i in range(batches)])
        out[name] = (float(means.mean()), float(means.std(ddof=1) / math.sqrt(batches)))
    return out


def spp_for_standard_error(pilot: MitsubaImage, relative_error: float, quantile: float = 0.95,
                           lo: int = 256, hi: int = 1 << 18) -> int:
    """Samples per pixel so that the standard error of the mean reaches ``relative_error`` of the
    pixel value in the given quantile of lit pixels (from a pilot render's variance).

    ``N = Q_q(var / mean^2) / relative_error^2`` over pixels with Y above 1 % of the brightest,
    clamped to [lo, hi] and rounded up to a multiple of the pass size where it exceeds one pass.

    Examples
    --------
    >>> z = np.zeros((2, 2, 3))
    >>> img = MitsubaImage("c", z + 1, z + 1, z + 0.04, 64, 64, (0,), 0.0, 0.0, "scalar_rgb", 1)
    >>> spp_for_standard_error(img, 0.01)  # 0.04 / 0.01^2
    400
    """
    y = pilot.mean_xyz[..., 1]
    lit = y > 0.01 * max(float(y.max()), 1e-300)
    if not lit.any():
        return lo
    ratio = pilot.var_xyz[..., 1][lit] / (y[lit] ** 2)
    n = float(np.quantile(ratio, quantile)) / relative_error ** 2
    n = int(min(max(math.ceil(n), lo), hi))
    if n > PASS_SPP:
        n = math.ceil(n / PASS_SPP) * PASS_SPP
    return n


def timed_renderer(scene: Scene, camera: Camera, counts: list[int], variant: str | None = None
                   ) -> tuple[Callable[[int], tuple[np.ndarray, float]], float]:
    """Mitsuba's plain (not moment) renders of ``camera`` in passes of ``counts`` samples, for
    timing: the scenes are loaded once, and the returned ``render(seed)`` gives the pass-weighted
    mean RGB image and the seconds spent in ``mi.render`` alone (synchronised by the conversion to
    numpy); also the loading seconds."""
    mi = mitsuba(variant)
    t0 = time.perf_counter()
    scenes = {c: mi.load_dict(translate.scene_dict(mi, scene, camera, c, moment=False)) for c in set(counts)}
    loading = time.perf_counter() - t0

    def render(seed: int) -> tuple[np.ndarray, float]:
        total = np.zeros((camera.height, camera.width, 3))
        dt = 0.0
        for i, c in enumerate(counts):
            t1 = time.perf_counter()
            img = np.array(mi.render(scenes[c], seed=seed + i), dtype=np.float64)  # synchronises
            dt += time.perf_counter() - t1
            total += img * c
        return total / sum(counts), dt

    return render, loading
