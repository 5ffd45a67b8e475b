"""
Error against run time
======================

How fast does each method's error fall as it spends more time? For every image scene with a
Mitsuba counterpart, and for the energy (directional albedo) table, this module measures error
against wall time for lightlab's deterministic quadrature and for Mitsuba 3's Monte Carlo, against
one common truth, and derives the time each side needs to reach 1e-2, 1e-3 and 1e-4.

Images
------
- **Truth.** The closed form where the scene has one for the pixel *footprint average* (a single
  Lambertian rectangle under point lights seen perpendicularly: the average of
  ``kd I cos / (pi r^2)`` over a pixel's patch is ``kd I Omega / (pi A)``, Omega the solid angle of
  the patch from the light; see :func:`closed_form_image`). Otherwise a converged Mitsuba render
  from seeds *disjoint* from the sweep's: the committed reference (``reference_scenes/refs``; used
  when its provenance is fresh and its pass seeds are disjoint) topped up to ``truth_spp`` with
  passes seeded from :data:`TRUTH_SEED_BASE`. The truth's own standard error
  ``sqrt(sum var / N) / ||truth||`` (rel L2 units) is reported: it floors every error measured
  against it.
- **Mitsuba.** spp = 1, 4, 16, ... up to ``budget_spp``, ``seeds`` independent renders per point
  (seeds from :data:`SWEEP_SEED_BASE`), the plain direct-lighting integrator (no moment AOVs),
  passes of at most :data:`~lightlab.mitsuba_bridge.render.PASS_SPP` samples accumulated in
  float64. Timed: ``mi.render`` plus the conversion to numpy (which synchronises; scene loading
  excluded), median over the seeds, after one untimed warm-up render per point (each sample count
  compiles its own kernel). Compilation = warm-up time minus the warm median, summed over the
  points, reported apart (``compile_seconds``; kernels may come from Dr.Jit's disk cache).
  ``error`` is the RMS over seeds of the rel L2 against the truth; ``error_debiased`` removes the
  truth's own noise, ``sqrt(max(error^2 - standard_error^2, 0))`` (exact in expectation for
  independent seeds); ``efficiency`` = 1 / (variance x seconds) with variance the mean per-pixel
  variance of the estimate, in (W/m^2/sr)^2 (XYZ): across seeds when there are two or more, else
  the truth's per-sample variance / spp.
- **lightlab.** The footprint rule and the edge refinement swept together
  (:data:`LIGHTLAB_SETTINGS`: spp 1, 4, 9, 16, 36, 64 with 0, 4, 6, 8, 12, 16 edge sub-pixels),
  timed as the median of up to ``repeats`` renders after one warm-up. Its error against the same
  truth is reported, and also against its own converged result (:data:`LIGHTLAB_CONVERGED`,
  ``self_error``): against a Monte Carlo truth lightlab's measurable error stops at the truth's
  standard error, so lightlab's times to thresholds below that come from self-convergence (said
  so in ``basis``), and its agreement with the truth is stated as the ratio of its error to the
  truth's standard error (about 1 when lightlab equals the converged Mitsuba mean).

Errors are computed in CIE XYZ (Mitsuba records its variances there): relative L2 (primary,
``rel_l2``) and relMSE with epsilon :data:`lightlab.checks.compare.RELMSE_EPSILON`.

Energy
------
lightlab's directional albedo (:func:`lightlab.checks.energy.engine.directional_albedo`: the production call, and
the same call with its Gauss orders per panel swept, :data:`ENERGY_ORDERS`) and Mitsuba's
estimate of the same quantity: the mean sample weight ``f cos / pdf`` of lightlab's own BRDF
running as a Mitsuba BSDF (:func:`lightlab.mitsuba_bridge.plugin.bsdf_object`; its sampler draws
cosine-weighted directions), at 1e3 .. 1e7 samples and several seeds (uniforms from Dr.Jit's PCG32;
timed: sampling, the weights and their float64 mean). Error: |estimate - closed form|
(:func:`lightlab.checks.energy.engine.closed_form_albedo`).

Derived figures
---------------
Time to reach a threshold: the first crossing, interpolated log-log between measured points
(:func:`time_to_threshold`); where Mitsuba never reaches it within the budget, its time is
extrapolated with the fitted line of log error against log time
(:func:`lightlab.checks.statistics.fit_slope`; expect about
-0.5 for Monte Carlo) and marked ``extrapolated``. lightlab's curve is never extrapolated (it is
not a power law). Targets: lightlab reaches 1e-4 rel L2 at least 100x sooner than Mitsuba (per
image), and the energy table to 1e-6 at least 1000x sooner than Mitsuba's sample weights.

Timing hygiene: both sides run in one process, one after the other on the same machine state;
Mitsuba's Dr.Jit thread count is recorded (``threads``); lightlab is numpy in one thread. Tests
check shapes, never timing values.

- :func:`run_bench`, :func:`main_lines`, :func:`time_to_threshold`,
  :func:`extrapolate_time`, :func:`closed_form_image`, :func:`bench_image`, :func:`bench_energy`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

import lightlab.scene
from lightlab.checks.compare import RELMSE_EPSILON, rel_l2, relmse
from lightlab.checks.energy.engine import RULE_HIGH, closed_form_albedo, directional_albedo, lobe_layout
from lightlab.checks.statistics import fit_slope, positive_pairs
from lightlab.checks.validation import comparable_scene
from lightlab.errors import LightlabError
from lightlab.execution import Session, Unit
from lightlab.mitsuba_bridge import translate
from lightlab.mitsuba_bridge.bsdfs import albedo_sampler
from lightlab.mitsuba_bridge.plugin import bsdf_object
from lightlab.mitsuba_bridge.references import load_reference, provenance
from lightlab.mitsuba_bridge.render import PASS_SPP, pass_counts, render_image, timed_renderer
from lightlab.mitsuba_bridge.runtime import active_variant, mitsuba, set_threads, threads as thread_count, versions
from lightlab.mitsuba_bridge.translate import Untranslatable
from lightlab.physics.brdfs import make_brdf
from lightlab.physics.brdfs.lambert import Lambert
from lightlab.physics.colour import rgb_to_xyz
from lightlab.physics.arrays import FLOAT64_MAX
from lightlab.physics.lights import PointLight
from lightlab.physics.radiometry import solid_angle_polygon
from lightlab.render.camera import pixel_directions
from lightlab.render.renderer import Renderer
from lightlab.results.environment import inspect_environment
from lightlab.scene.schema import Camera, Rectangle, Scene

__all__ = [
    "run_bench", "main_lines", "time_to_threshold", "extrapolate_time", "closed_form_image",
    "bench_image", "bench_energy", "THRESHOLDS", "IMAGE_TARGET", "DEEP_TARGET", "ENERGY_TARGET",
    "LIGHTLAB_TOLERANCES", "LIGHTLAB_CONVERGED", "REPORT_TOLERANCES", "REPORT_CONVERGED", "fixed_cost", "ENERGY_CASES", "ENERGY_ORDERS", "ENERGY_SAMPLES", "SWEEP_SEED_BASE",
    "TRUTH_SEED_BASE",
]

THRESHOLDS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
"""Relative L2 errors whose time to reach is reported for images."""
IMAGE_TARGET = (1e-4, 1000.0)
"""lightlab reaches 1e-4 relative L2 at least 1000x sooner than Mitsuba."""
DEEP_TARGET = (1e-6, 10.0)
"""lightlab reaches 1e-6 within 10x of its own time to :data:`IMAGE_TARGET`'s 1e-4."""
ENERGY_TARGET = (1e-6, 1000.0)
"""The energy table to 1e-6 at least 1000x sooner than Mitsuba's sample weights."""

LIGHTLAB_TOLERANCES = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
"""The tolerances lightlab renders to (:func:`lightlab.render.tolerance.render_to_tolerance`)."""
LIGHTLAB_CONVERGED = 1e-7
"""lightlab's converged tolerance: its own truth for the self-convergence curve, rendered only
where the truth is a Monte Carlo one."""
REPORT_TOLERANCES = (1e-2, 1e-3, 1e-4)
"""The report's shorter ladder (its error-against-time section shows 1e-2 .. 1e-4), with
:data:`REPORT_CONVERGED`."""
REPORT_CONVERGED = 1e-6
TINY_TOLERANCES = (1e-2, 1e-3)
TINY_CONVERGED = 1e-4

SWEEP_SEED_BASE = 1_000_000
"""Mitsuba sweep seeds: point p, repeat j, pass i uses SWEEP_SEED_BASE + 10000 p + 1000 j + i."""
TRUTH_SEED_BASE = 10_000
"""Seeds of the Mitsuba truth's own passes (the committed references use 0, 1, ...)."""
WARMUP_SEED_BASE = 900_000
"""Seeds of the untimed warm-up renders (never used for an error)."""

ENERGY_CASES: tuple[tuple[str, dict, float], ...] = (
    ("lambert", {"kd": 0.5}, 0.0),
    ("modified-phong", {"kd": 0.0, "ks": 1.0, "exponent": 100.0}, 0.0),
    ("modified-phong", {"kd": 0.0, "ks": 1.0, "exponent": 100.0}, 30.0),
    ("blinn-phong-exact", {"kd": 0.0, "ks": 1.0, "exponent": 100.0}, 0.0),
    ("normalized-blinn-phong", {"kd": 0.0, "ks": 1.0, "exponent": 8.0}, 0.0),
    ("beckmann", {"kd": 0.0, "ks": 1.0, "alpha": 0.1}, 0.0),
)
"""(BRDF, parameters, incidence in degrees) with a closed-form directional albedo."""
ENERGY_ORDERS = (1, 2, 3, 4, 6, 8, 12, 16)
"""Gauss-Legendre nodes per panel (every axis of :data:`lightlab.checks.energy.engine.RULE_HIGH`) of the sweep of
lightlab's albedo quadrature (its error estimate uses 3/4 of that order; production: RULE_HIGH)."""
ENERGY_SAMPLES = (10**3, 10**4, 10**5, 10**6, 10**7)
"""Sample counts of Mitsuba's sample-weight estimate."""
ENERGY_CHUNK = 1 << 22
"""Samples per Dr.Jit launch."""

LIGHTLAB_MAX_SECONDS = 60.0
"""A lightlab render slower than this ends its sweep (the rest is noted as skipped)."""
REPEAT_BUDGET_S = 4.0
"""lightlab renders are repeated (up to ``repeats``) while their total stays below this."""

Progress = Callable[[int, int], None]


# ---------------------------------------------------------------------------------------------
# Curve analysis
# ---------------------------------------------------------------------------------------------
def _fit_line(seconds: Sequence[float], errors: Sequence[float]) -> tuple[float, float] | None:
    """(slope, intercept) of log e = intercept + slope log t, or None."""
    t, e = positive_pairs(seconds, errors)
    try:
        slope, _ = fit_slope(t, e)
    except ValueError:
        return None
    return slope, float(np.mean(np.log(e)) - slope * np.mean(np.log(t)))


def time_to_threshold(seconds: Sequence[float], errors: Sequence[float], threshold: float
                      ) -> tuple[float | None, str | None]:
    """When a measured curve first reaches ``error <= threshold``.

    Points are taken in order of time. Between the last point above the threshold and the first
    at or below it, log(time) is interpolated linearly in log(error); a first point already at or
    below gives its own time (``"first point"``: reached no later than that); an exact zero error
    gives that point's time.

    Returns
    -------
    (seconds, how)
        how is ``"interpolated"`` or ``"first point"``; (None, None) when never reached.

    Examples
    --------
    >>> t = [1.0, 4.0, 16.0, 64.0]
    >>> e = [3.0 / math.sqrt(x) for x in t]  # 3 t^-0.5: reaches 0.5 at t = 36
    >>> s, how = time_to_threshold(t, e, 0.5)
    >>> round(s, 9), how
    (36.0, 'interpolated')
    >>> time_to_threshold(t, e, 0.01)
    (None, None)
    """
    pts = sorted((float(a), float(b)) for a, b in zip(seconds, errors)
                 if b is not None and a is not None and math.isfinite(a) and math.isfinite(b))
    for k, (t, e) in enumerate(pts):
        if e <= threshold:
            if k == 0:
                return t, "first point"
            t0, e0 = pts[k - 1]
            if e <= 0 or t0 <= 0 or t <= 0 or e0 <= e:
                return t, "interpolated"
            f = (math.log(threshold) - math.log(e0)) / (math.log(e) - math.log(e0))
            return math.exp(math.log(t0) + f * (math.log(t) - math.log(t0))), "interpolated"
    return None, None


def extrapolate_time(seconds: Sequence[float], errors: Sequence[float], threshold: float) -> float | None:
    """Time at which the fitted line log e = a + s log t reaches ``threshold`` (None unless s < 0).

    Examples
    --------
    >>> round(extrapolate_time([1.0, 4.0], [3.0, 1.5], 0.003), 6)  # 3 t^-0.5 = 3e-3 at t = 1e6
    1000000.0
    """
    line = _fit_line(seconds, errors)
    if line is None or not line[0] < 0:
        return None
    slope, intercept = line
    return _exp_capped((math.log(threshold) - intercept) / slope)


def _exp_capped(x: float) -> float:
    """exp(x), capped at the largest float where it overflows (a nearly flat fit's time or count is
    unbounded: lightlab writes no inf, :mod:`lightlab.results`).

    Examples
    --------
    >>> _exp_capped(0.0), _exp_capped(1e4)
    (1.0, 1.7976931348623157e+308)
    """
    try:
        return float(math.exp(x))
    except OverflowError:
        return FLOAT64_MAX


FIT_RULE = ("Monte Carlo slopes are fit on the points where sampling dominates the time (at most twice what "
            "scaling the largest point's time by the sample count predicts: per-render overhead below half) and whose "
            "error is above twice the truth's standard error (the last two points when fewer than two qualify)")


def _fit_points(seconds: Sequence[float], counts: Sequence[float], errors: Sequence[float], floor: float) -> list[int]:
    """Indices of the Monte Carlo points fit for the slope (see :data:`FIT_RULE`).

    Examples
    --------
    >>> _fit_points([0.001, 0.0025, 0.004, 0.016], [1, 4, 16, 64], [0.4, 0.2, 0.1, 0.05], 0.0)
    [2, 3]
    """
    pos = [k for k, (t, e) in enumerate(zip(seconds, errors)) if t and t > 0 and e and e > 0]
    if not pos:
        return []
    top = max(pos, key=lambda k: counts[k])
    keep = [k for k in pos if seconds[k] <= 2.0 * seconds[top] * counts[k] / counts[top] and errors[k] > 2.0 * floor]
    return keep if len(keep) >= 2 else pos[-2:]


def _count_model_time(seconds: Sequence[float], counts: Sequence[float], errors: Sequence[float],
                      keep: Sequence[int], threshold: float) -> dict | None:
    """Cross-check of an extrapolation: the count needed from the fit of log error against log count,
    times the largest point's time per sample.

    Examples
    --------
    >>> d = _count_model_time([1.0, 4.0], [100, 400], [0.1, 0.05], [0, 1], 0.001)
    >>> round(d["count"]), round(d["seconds"], 6), round(d["slope"], 12)
    (1000000, 10000.0, -0.5)
    """
    line = _fit_line([counts[k] for k in keep], [errors[k] for k in keep])
    if line is None or not line[0] < 0:
        return None
    slope, intercept = line
    n = _exp_capped((math.log(threshold) - intercept) / slope)
    top = max(keep, key=lambda k: counts[k])
    return {"count": n, "seconds": min(seconds[top] * n / counts[top], FLOAT64_MAX), "slope": slope}


def _key(threshold: float) -> str:
    return f"{threshold:g}"


def _times(seconds: Sequence[float], errors: Sequence[float], thresholds: Sequence[float],
           extrapolate: bool, fit: tuple[Sequence[float], Sequence[float]] | None = None) -> dict:
    """{threshold: {"seconds", "how"}} with optional extrapolation along the fitted line of ``fit``."""
    out = {}
    for thr in thresholds:
        t, how = time_to_threshold(seconds, errors, thr)
        if t is None and extrapolate:
            fs, fe = fit if fit is not None else (seconds, errors)
            t = extrapolate_time(fs, fe, thr)
            how = "extrapolated" if t is not None else None
        out[_key(thr)] = {"seconds": t, "how": how}
    return out


def _slope(seconds: Sequence[float], errors: Sequence[float]) -> dict:
    try:
        s, se = fit_slope(seconds, errors)
    except ValueError as exc:
        return {"slope": None, "standard_error": None, "points": 0, "note": str(exc)}
    out = {"slope": s, "standard_error": se if math.isfinite(se) else None,
           "points": int(positive_pairs(seconds, errors)[0].size)}
    if out["standard_error"] is None:  # fit_slope's NaN: two points leave no residual
        out["standard_error_note"] = "null: two points leave no residual to estimate it from"
    return out


# ---------------------------------------------------------------------------------------------
# The closed-form truth
# ---------------------------------------------------------------------------------------------
def closed_form_image(scene: Scene, camera: Camera) -> tuple[np.ndarray, str] | None:
    """The exact pixel-footprint image where the scene has one, with its formula; else None.

    Applies to one Lambertian rectangle lit only by point lights (inverse-square law), with no
    ambient, fog or clamping, seen by a camera looking along its normal with every pixel's
    footprint on it: the film then maps linearly onto the plane, so the box-filtered pixel is the
    area average over its patch of ``L = kd I cos(theta) / (pi r^2)``, and since
    ``cos(theta) dA / r^2 = d omega``, that average is ``kd I Omega / (pi A)`` with Omega the solid
    angle of the patch (a planar quadrilateral) from the light
    (:func:`lightlab.physics.radiometry.solid_angle_polygon`) and A its area.

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> s = load_scene("radiance_invariance")
    >>> img, formula = closed_form_image(s, s.cameras[0])
    >>> img.shape, formula
    ((32, 32, 3), 'kd I Omega / (pi A)')
    >>> closed_form_image(load_scene("lambert_sphere"), load_scene("lambert_sphere").cameras[0]) is None
    True
    """
    if len(scene.shapes) != 1 or not isinstance(scene.shapes[0], Rectangle):
        return None
    s = scene.shapes[0]
    if not isinstance(s.bsdf, Lambert) or scene.fog is not None or scene.clamp is not None:
        return None
    if scene.ambient is not None or scene.area_lights or not scene.delta_lights:
        return None
    if len(scene.delta_lights) != len(scene.lights):
        return None
    lights = scene.delta_lights
    if not all(isinstance(light, PointLight) and light.attenuation is None for light in lights):
        return None
    n = np.asarray(s.normal, dtype=float)
    centre = np.asarray(s.centre, dtype=float)
    origin = np.asarray(camera.origin, dtype=float)
    _, _, forward = camera.frame()
    if float(np.dot(forward, -n)) < 1.0 - 1e-12 or float(np.dot(origin - centre, n)) <= 0:
        return None
    W, H = camera.width, camera.height
    u, v = np.meshgrid(np.arange(W + 1) / W, np.arange(H + 1) / H, indexing="xy")
    d = pixel_directions(camera, u.ravel(), v.ravel())
    t = np.dot(centre - origin, n) / (d @ n)
    p = (origin + t[:, None] * d).reshape(H + 1, W + 1, 3)
    local = p - centre
    a = local @ np.asarray(s.tangent, dtype=float)
    b = local @ s.bitangent
    tol = 1e-12 * (1.0 + max(s.size))
    if np.any(np.abs(a) > s.size[0] / 2 + tol) or np.any(np.abs(b) > s.size[1] / 2 + tol):
        return None  # some footprint leaves the rectangle
    p00, p01, p11, p10 = p[:-1, :-1], p[:-1, 1:], p[1:, 1:], p[1:, :-1]
    area = 0.5 * (np.linalg.norm(np.cross(p01 - p00, p11 - p00), axis=-1)
                  + np.linalg.norm(np.cross(p11 - p00, p10 - p00), axis=-1))
    img = np.zeros((H, W, 3))
    kd = np.asarray(s.bsdf.kd, dtype=float)
    for light in lights:
        q = np.asarray(light.position, dtype=float)
        if float(np.dot(q - centre, n)) <= 0:
            continue  # behind the one-sided surface: no light
        omega = solid_angle_polygon(q, np.stack([p00, p01, p11, p10], axis=-2))
        img += (omega / area)[..., None] * np.asarray(light.intensity, dtype=float)
    return img * kd / math.pi, "kd I Omega / (pi A)"


# ---------------------------------------------------------------------------------------------
# Mitsuba: truth and sweep
# ---------------------------------------------------------------------------------------------
def _spp_points(budget_spp: int) -> list[int]:
    """1, 4, 16, ... up to budget_spp (and budget_spp itself).

    Examples
    --------
    >>> _spp_points(100)
    [1, 4, 16, 64, 100]
    """
    pts, n = [], 1
    while n <= budget_spp:
        pts.append(n)
        n *= 4
    if pts[-1] != budget_spp and budget_spp > 0:
        pts.append(int(budget_spp))
    return pts


def _sweep_seed(point: int, repeat: int) -> int:
    return SWEEP_SEED_BASE + 10_000 * point + 1000 * repeat


def _passes(spp: int) -> list[int]:
    return pass_counts(spp, PASS_SPP)


def _sweep_seed_set(points: Sequence[int], seeds: int) -> set[int]:
    return {_sweep_seed(p, j) + i for p, n in enumerate(points) for j in range(seeds) for i in range(len(_passes(n)))}


def _fresh(scene: Scene, meta: dict) -> str | None:
    """Why a committed reference is stale (None: fresh)."""
    for key, value in provenance(scene).items():
        if str(meta.get(key)) != str(value):
            return f"{key} changed ({meta.get(key)} -> {value})"
    return None


def _mitsuba_truth(scene: Scene, camera: Camera, truth_spp: int, forbidden: set[int], variant: str | None,
                   use_committed: bool = True) -> dict:
    """Converged Mitsuba mean and per-sample variance (XYZ) from seeds disjoint from ``forbidden``."""
    parts: list[tuple[str, Any]] = []
    notes: list[str] = []
    if use_committed:
        try:
            loaded = load_reference(scene, camera)
        except LightlabError as exc:
            loaded = None
            notes.append(f"committed reference unreadable: {exc}")
        if loaded is not None:
            image, meta = loaded
            why = _fresh(scene, meta)
            seeds = set(image.seeds)
            if why is not None:
                notes.append(f"committed reference not used: stale ({why})")
            elif seeds & forbidden or seeds & set(range(TRUTH_SEED_BASE, TRUTH_SEED_BASE + 1000)):
                notes.append("committed reference not used: its seeds overlap the sweep's")
            else:
                parts.append(("committed reference", image))
    have = sum(img.spp for _, img in parts)
    t_render = 0.0
    if have < truth_spp:
        t0 = time.perf_counter()
        img = render_image(scene, camera, truth_spp - have, seed=TRUTH_SEED_BASE, variant=variant)
        t_render = time.perf_counter() - t0
        parts.append((f"rendered from seed {TRUTH_SEED_BASE}", img))
    n = np.array([img.spp for _, img in parts], dtype=float)
    w = n / n.sum()
    mean = sum(wk * img.mean_xyz for wk, (_, img) in zip(w, parts))
    m2 = sum(wk * (img.var_xyz + img.mean_xyz ** 2) for wk, (_, img) in zip(w, parts))
    var = np.maximum(m2 - mean * mean, 0.0)
    spp = int(n.sum())
    se = math.sqrt(float(np.sum(var)) / spp) / max(float(np.linalg.norm(mean)), 1e-300)
    seeds = sorted(s for _, img in parts for s in img.seeds)
    return {"mean_xyz": mean, "var_xyz": var, "spp": spp, "standard_error": se,
            "relmse_floor": float(np.mean(var / spp / (mean * mean + RELMSE_EPSILON))),
            "sources": [f"{name} ({img.spp} spp, seeds {min(img.seeds)}..{max(img.seeds)})" for name, img in parts],
            "seeds": seeds, "render_seconds": t_render, "notes": notes}


def _mitsuba_sweep(scene: Scene, camera: Camera, points: Sequence[int], seeds: int, truth_xyz: np.ndarray,
                   truth_se: float | None, per_sample_var: np.ndarray | None, variant: str | None,
                   progress: Callable[[], None] | None = None) -> tuple[list[dict], dict]:
    rows = []
    compile_total = 0.0
    compile_first = None
    load_seconds = 0.0
    for p, n in enumerate(points):
        render, loading = timed_renderer(scene, camera, _passes(n), variant)
        load_seconds += loading

        _, t_warm = render(WARMUP_SEED_BASE + 1000 * p)
        estimates, times = [], []
        for j in range(seeds):
            img, dt = render(_sweep_seed(p, j))
            estimates.append(rgb_to_xyz(img))
            times.append(dt)
        med = statistics.median(times)
        compile_p = max(t_warm - med, 0.0)
        compile_total += compile_p
        if compile_first is None:
            compile_first = compile_p
        errs = [rel_l2(x, truth_xyz) for x in estimates]
        rels = [relmse(x, truth_xyz) for x in estimates]
        err = math.sqrt(float(np.mean(np.square(errs))))
        row = {"spp": int(n), "seconds": med, "seconds_min": min(times), "error": err,
               "errors": [float(e) for e in errs], "relmse": float(np.mean(rels)), "seeds": seeds}
        if truth_se is not None:
            row["error_debiased"] = math.sqrt(max(err * err - truth_se * truth_se, 0.0))
        if per_sample_var is not None:
            # what the per-sample variance predicts: sqrt(sum var / spp) / ||truth||, with the truth's noise
            own = math.sqrt(float(np.sum(per_sample_var)) / n) / max(float(np.linalg.norm(truth_xyz)), 1e-300)
            row["error_expected"] = math.sqrt(own * own + (truth_se or 0.0) ** 2)
        if seeds >= 2:
            variance = float(np.mean(np.var(np.stack(estimates), axis=0, ddof=1)))
            row["variance_source"] = "across seeds"
        elif per_sample_var is not None:
            variance = float(np.mean(per_sample_var)) / n
            row["variance_source"] = "truth's per-sample variance / spp"
        else:
            variance = None
        row["variance"] = variance
        row["efficiency"] = 1.0 / (variance * med) if variance and med > 0 else None
        rows.append(row)
        if progress:
            progress()
    return rows, {"compile_seconds": compile_total, "compile_seconds_first_point": compile_first or 0.0,
                  "load_seconds": load_seconds}


# ---------------------------------------------------------------------------------------------
# lightlab sweep
# ---------------------------------------------------------------------------------------------
def _time_render(renderer: Any, camera: Camera, tolerance: float, repeats: int) -> tuple[Any, float, int]:
    times = []
    image = None
    while len(times) < max(1, repeats):
        t0 = time.perf_counter()
        image = renderer.render(camera, tolerance=tolerance)
        times.append(time.perf_counter() - t0)
        if sum(times) > REPEAT_BUDGET_S:
            break
    return image, statistics.median(times), len(times)


def fixed_cost(scene: Scene, camera: Camera, budget_s: float = 0.5) -> dict:
    """The renderer's fixed cost on this scene: the median wall time of a 1 x 1 render of the
    camera's placement (one footprint node), repeated for about ``budget_s`` after a warm-up.

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> s = load_scene("radiance_invariance")
    >>> f = fixed_cost(s, s.cameras[0], budget_s=0.01)
    >>> sorted(f), f["seconds"] > 0
    (['repeats', 'seconds'], True)
    """
    renderer = Renderer(scene)
    one = dataclasses.replace(camera, width=1, height=1)
    renderer.render(one, 1, edge_subpixels=0)
    times: list[float] = []
    while not times or (sum(times) < budget_s and len(times) < 200):
        t0 = time.perf_counter()
        renderer.render(one, 1, edge_subpixels=0)
        times.append(time.perf_counter() - t0)
    return {"seconds": statistics.median(times), "repeats": len(times)}


def _lightlab_sweep(scene: Scene, camera: Camera, tolerances: Sequence[float], converged: float,
                    truth_xyz: np.ndarray, truth_se: float | None, repeats: int,
                    progress: Callable[[], None] | None = None) -> tuple[list[dict], dict, list[str]]:
    renderer = Renderer(scene)
    notes = []
    renderer.render(camera, 1, edge_subpixels=0)  # warm-up (per-shape caches)
    measured = []
    for tol in tolerances:
        image, t, k = _time_render(renderer, camera, tol, repeats)
        measured.append((tol, image, rgb_to_xyz(image.radiance), t, k))
        if progress:
            progress()
        if t > LIGHTLAB_MAX_SECONDS:
            rest = [x for x in tolerances if x < tol]
            if rest:
                notes.append(f"lightlab sweep stopped after tolerance {tol:g} ({t:.1f} s > {LIGHTLAB_MAX_SECONDS:g} s): "
                             f"skipped {', '.join(f'{x:g}' for x in rest)}")
            break
    t0 = time.perf_counter()
    conv_img = conv_image = None
    if truth_se is None:
        conv_tol = None  # a closed-form truth: no self-convergence needed
    elif measured and measured[-1][3] * 10 > 4 * LIGHTLAB_MAX_SECONDS:
        conv_tol, conv_image, conv_img = measured[-1][0], measured[-1][1], measured[-1][2]
        notes.append("lightlab's converged setting would exceed the time cap: its tightest measured tolerance "
                     "stands for it (self-convergence of that point is 0 by construction)")
    else:
        conv_tol = converged
        conv_image = renderer.render(camera, tolerance=converged)
        conv_img = rgb_to_xyz(conv_image.radiance)
    conv_seconds = time.perf_counter() - t0
    if progress:
        progress()
    rows = []
    for tol, image, img, t, k in measured:
        itself = img is conv_img  # the stand-in converged point: no self-convergence figure
        stats = image.tolerance
        row = {"tolerance": tol, "samples": int(round(stats["nodes_per_pixel"])),
               "nodes_per_pixel": stats["nodes_per_pixel"], "seconds": t, "repeats": k,
               "estimated_error": stats["estimated_error"], "met": stats["met"], "edge_pixels": stats["edge_pixels"],
               "error": rel_l2(img, truth_xyz), "relmse": relmse(img, truth_xyz),
               "self_error": None if itself or conv_img is None else rel_l2(img, conv_img),
               "self_relmse": None if itself or conv_img is None else relmse(img, conv_img)}
        if truth_se is not None:
            row["error_debiased"] = math.sqrt(max(row["error"] ** 2 - truth_se ** 2, 0.0))
        rows.append(row)
    conv = None if conv_img is None else {
        "tolerance": conv_tol, "estimated_error": conv_image.tolerance["estimated_error"], "seconds": conv_seconds,
        "error": rel_l2(conv_img, truth_xyz), "relmse": relmse(conv_img, truth_xyz)}
    return rows, conv, notes


# ---------------------------------------------------------------------------------------------
# One image
# ---------------------------------------------------------------------------------------------
def _image_target(ll: dict, mi: dict) -> dict:
    thr, factor = IMAGE_TARGET
    name = f"lightlab reaches {thr:g} relative L2 at least {factor:g}x sooner than Mitsuba"
    a = ll["time_to"][_key(thr)]
    b = mi["time_to"][_key(thr)]
    out = {"name": name, "threshold": thr, "factor": factor, "lightlab_seconds": a["seconds"],
           "mitsuba_seconds": b["seconds"], "mitsuba_how": b["how"], "lightlab_basis": ll["basis"]}
    if a["seconds"] is None:
        out.update(met=None, speedup=None,
                   verdict=f"not measurable: lightlab did not reach {thr:g} within its settings "
                           + (f"(best {ll['best_error']:.2g} against {ll['basis']})" if ll["best_error"] is not None
                              else f"(no error measured against {ll['basis']})"))
    elif b["seconds"] is None:
        out.update(met=None, speedup=None,
                   verdict=f"not measurable: Mitsuba's curve neither reached {thr:g} nor gives a falling fit "
                           "to extrapolate")
    else:
        s = min(b["seconds"] / a["seconds"], FLOAT64_MAX)  # a capped (unbounded) time stays capped
        met = s >= factor
        extra = " (Mitsuba's time extrapolated with its fitted slope)" if b["how"] == "extrapolated" else ""
        verdict = f"{'met' if met else 'missed'}: speed-up {s:.3g}x {'>=' if met else '<'} {factor:g}x{extra}"
        model = b.get("spp_model")
        if model:
            s2 = min(model["seconds"] / a["seconds"], FLOAT64_MAX)
            out.update(speedup_spp_model=s2, met_spp_model=s2 >= factor)
            verdict += f"; the spp model gives {s2:.3g}x"
            if (s2 >= factor) != met:
                verdict += " (borderline: the two disagree)"
        out.update(met=met, speedup=s, verdict=verdict)
    return out


def bench_image(scene: Scene, camera: Camera, budget_spp: int = 4096, seeds: int = 3, truth_spp: int | None = None,
                tolerances: Sequence[float] = LIGHTLAB_TOLERANCES,
                converged: float = LIGHTLAB_CONVERGED,
                repeats: int = 3, variant: str | None = None, progress: Callable[[], None] | None = None) -> dict:
    """Error against time of both renderers on one camera (see the module docstring).

    Raises
    ------
    lightlab.mitsuba_bridge.translate.Untranslatable
        The scene has no Mitsuba counterpart.
    """
    mi = mitsuba(variant)
    translate.scene_dict(mi, scene, camera, 1, moment=False)  # raises Untranslatable early
    points = _spp_points(budget_spp)
    truth_spp = truth_spp or max(16 * budget_spp, 65536)
    notes: list[str] = []
    closed = closed_form_image(scene, camera)
    per_sample_var = None
    t_truth = time.perf_counter()
    if closed is not None:
        img, formula = closed
        truth_xyz = rgb_to_xyz(img)
        truth_se = None
        truth = {"kind": "closed form", "formula": formula, "spp": None, "standard_error": 0.0,
                 "note": "exact pixel-footprint averages (float64 rounding only)"}
        try:
            loaded = load_reference(scene, camera)
            if loaded is not None:
                per_sample_var = loaded[0].var_xyz
        except Exception:  # noqa: BLE001 - only an optional variance estimate
            pass
    else:
        forbidden = _sweep_seed_set(points, seeds)
        t = _mitsuba_truth(scene, camera, truth_spp, forbidden, variant)
        truth_xyz, truth_se, per_sample_var = t["mean_xyz"], t["standard_error"], t["var_xyz"]
        truth = {"kind": "mitsuba", "spp": t["spp"], "standard_error": truth_se, "relmse_floor": t["relmse_floor"],
                 "sources": t["sources"], "seeds_disjoint_from_sweep": True,
                 "note": "errors against it are floored at its standard error"}
        notes += t["notes"]
    truth["seconds"] = time.perf_counter() - t_truth
    if progress:
        progress()
    mi_rows, mi_meta = _mitsuba_sweep(scene, camera, points, seeds, truth_xyz, truth_se, per_sample_var, variant,
                                      progress)
    ll_rows, ll_conv, ll_notes = _lightlab_sweep(scene, camera, tolerances, converged, truth_xyz, truth_se, repeats,
                                                 progress)
    notes += ll_notes
    evt = {"mitsuba": mi_rows, "lightlab": ll_rows, "lightlab_converged": ll_conv, "metric": "rel_l2",
           "lightlab_fixed_cost": fixed_cost(scene, camera),
           "space": "CIE XYZ", "relmse_epsilon": RELMSE_EPSILON, "truth": truth,
           "compile_seconds": mi_meta["compile_seconds"],
           "compile_seconds_first_point": mi_meta["compile_seconds_first_point"],
           "load_seconds": mi_meta["load_seconds"], "threads": thread_count(), "lightlab_threads": 1,
           "variant": active_variant()}
    # derived figures
    mt = [r["seconds"] for r in mi_rows]
    me = [r["error"] if truth_se is None else r["error_debiased"] for r in mi_rows]
    spps = [r["spp"] for r in mi_rows]
    keep = _fit_points(mt, spps, [r["error"] for r in mi_rows], truth_se or 0.0)
    fit_t, fit_e = [mt[k] for k in keep], [me[k] for k in keep]
    mi_d = {"errors": "error_debiased" if truth_se is not None else "error",
            "fit_points": [spps[k] for k in keep], "fit_rule": FIT_RULE,
            **_slope(fit_t, fit_e), "time_to": _times(mt, me, THRESHOLDS, extrapolate=True, fit=(fit_t, fit_e))}
    spp_fit = _slope([spps[k] for k in keep], fit_e)
    mi_d["slope_vs_spp"] = spp_fit["slope"]
    mi_d["slope_vs_spp_standard_error"] = spp_fit["standard_error"]
    for thr in THRESHOLDS:
        entry = mi_d["time_to"][_key(thr)]
        if entry["how"] == "extrapolated":
            model = _count_model_time(mt, spps, me, keep, thr)
            if model is not None:
                entry["spp_model"] = {"spp": model["count"], "seconds": model["seconds"],
                                      "note": "spp needed from the error-vs-spp fit, times the largest point's "
                                              "time per spp"}
    lt = [r["seconds"] for r in ll_rows]
    if truth_se is None:
        basis, le = "closed form", [r["error"] for r in ll_rows]
    else:
        basis, le = "self-convergence", [r["self_error"] for r in ll_rows]
    ll_d = {"basis": basis, **_slope(lt, le), "time_to": _times(lt, le, THRESHOLDS, extrapolate=False),
            "best_error": min((e for e in le if e is not None), default=None),  # None: no error measured
            "estimate": _estimate_summary(ll_rows, le)}
    speedup = {}
    for thr in THRESHOLDS:
        a, b = ll_d["time_to"][_key(thr)], mi_d["time_to"][_key(thr)]
        speedup[_key(thr)] = (min(b["seconds"] / a["seconds"], FLOAT64_MAX)
                              if a["seconds"] and b["seconds"] is not None else None)
    derived = {"thresholds": list(THRESHOLDS), "mitsuba": mi_d, "lightlab": ll_d, "speedup": speedup}
    if truth_se is not None and truth_se > 0 and ll_conv is not None:
        e = ll_conv["error"]
        derived["lightlab_vs_truth"] = {
            "error": e, "truth_standard_error": truth_se, "ratio": e / truth_se,
            "error_debiased": math.sqrt(max(e * e - truth_se * truth_se, 0.0)),
            "note": "ratio ~1: lightlab's converged image equals Mitsuba's mean within the truth's noise"}
    elif ll_rows:
        derived["lightlab_vs_truth"] = {"error": ll_rows[-1]["error"], "truth_standard_error": 0.0,
                                        "note": "lightlab's tightest tolerance against the closed form"}
    return {"scene": scene.name, "camera": camera.name, "width": camera.width, "height": camera.height,
            "error_vs_time": evt, "derived": derived, "target": _image_target(ll_d, mi_d),
            "deep_target": _deep_target(ll_d), "notes": notes}


def _estimate_summary(rows: Sequence[dict], true_errors: Sequence[float | None]) -> dict:
    """lightlab's estimated error beside its true error (closed form or self-convergence) at each
    tolerance: how often the estimate bounds it, and how tight it is (estimate / true)."""
    pairs = [(r["tolerance"], r["estimated_error"], e) for r, e in zip(rows, true_errors) if e is not None]
    bounded = [est >= e for _, est, e in pairs]
    ratios = [est / e for _, est, e in pairs if e > 0]
    return {"points": [{"tolerance": t, "estimated": est, "true": e} for t, est, e in pairs],
            "measures": "estimated: relative L2 in linear RGB (the renderer's own); true: relative L2 in CIE XYZ "
                        "(the benchmark's), the two within a few per cent of each other for these images",
            "bounded": sum(bounded), "of": len(bounded),
            "tightness_median": statistics.median(ratios) if ratios else None}


def _deep_target(ll: dict) -> dict:
    """:data:`DEEP_TARGET`: lightlab's time to 1e-6 within 10x of its time to 1e-4."""
    deep, factor = DEEP_TARGET
    a = ll["time_to"][_key(IMAGE_TARGET[0])]["seconds"]
    b = ll["time_to"][_key(deep)]["seconds"]
    name = f"lightlab reaches {deep:g} within {factor:g}x of its time to {IMAGE_TARGET[0]:g}"
    if a is None or b is None:
        missing = deep if b is None else IMAGE_TARGET[0]
        return {"name": name, "met": None, "ratio": None,
                "verdict": f"not measurable: lightlab did not reach {missing:g} against {ll['basis']}"}
    ratio = b / a
    return {"name": name, "met": ratio <= factor, "ratio": ratio,
            "verdict": f"{'met' if ratio <= factor else 'missed'}: {ratio:.3g}x {'<=' if ratio <= factor else '>'} {factor:g}x"}


# ---------------------------------------------------------------------------------------------
# Energy
# ---------------------------------------------------------------------------------------------
def _median_time(fn: Callable[[], Any], budget_s: float = 0.3, max_repeats: int = 50) -> tuple[Any, float, int]:
    fn()  # warm-up
    times, out = [], None
    while len(times) < max_repeats and (sum(times) < budget_s or len(times) < 3):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times), len(times)


def _energy_rules(order: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The ``rules`` argument of :func:`lightlab.checks.energy.engine.directional_albedo` for Gauss
    order ``order`` per panel (every axis of :data:`lightlab.checks.energy.engine.RULE_HIGH`) and
    ``3 order / 4`` for its error estimate (the production pair is about that ratio).

    Examples
    --------
    >>> _energy_rules(8)
    ((8, 8, 8), (6, 6, 6))
    """
    axes = len(tuple(RULE_HIGH))
    return (int(order),) * axes, (max(1, (3 * int(order)) // 4),) * axes


def _albedo_g(value: Any) -> float:
    v = np.asarray(value, dtype=float).reshape(-1)
    return float(v[min(1, v.size - 1)])


def bench_energy(cases: Sequence[tuple[str, dict, float]] = ENERGY_CASES, samples: Sequence[int] = ENERGY_SAMPLES,
                 seeds: int = 3, orders: Sequence[int] = ENERGY_ORDERS, variant: str | None = None,
                 progress: Callable[[], None] | None = None) -> dict:
    """Albedo error against time: lightlab's quadrature and Mitsuba's sample weights (module docstring)."""
    thr, factor = ENERGY_TARGET
    mi = mitsuba(variant)
    rows = []
    for name, params, deg in cases:
        brdf = make_brdf(name, **params)
        theta = math.radians(deg)
        cf = closed_form_albedo(brdf, theta)
        if cf is None:
            rows.append({"brdf": name, "params": dict(params), "theta_deg": deg, "skipped": "no closed form"})
            continue
        truth, formula = float(np.asarray(cf[0])[1]), cf[1]
        # lightlab: the production call, and the fixed rule swept over orders
        (rho, est), t_prod, k_prod = _median_time(lambda: directional_albedo(brdf, theta))
        rho = _albedo_g(rho)
        est = float(np.max(est))
        production = {"seconds": t_prod, "repeats": k_prod, "albedo": rho, "error": abs(rho - truth),
                      "error_estimate": est}
        curve = []
        if lobe_layout(brdf) is not None:
            try:
                for order in orders:
                    rules = _energy_rules(order)
                    (val, _), t, k = _median_time(lambda: directional_albedo(brdf, theta, rules=rules))
                    val = _albedo_g(val)
                    curve.append({"order": int(order), "seconds": t, "repeats": k, "albedo": val,
                                  "error": abs(val - truth)})
            except (AttributeError, TypeError, ValueError) as exc:  # the rules changed shape: production only
                curve = []
                production["note"] = f"order sweep unavailable ({exc})"
        if not curve:
            curve = [{"order": None, "seconds": t_prod, "repeats": k_prod, "albedo": rho, "error": abs(rho - truth)}]
        # Mitsuba: lightlab's BRDF as a Mitsuba BSDF, mean sample weight
        bsdf = bsdf_object(mi, brdf)
        estimate = albedo_sampler(mi, bsdf, theta, ENERGY_CHUNK)
        mrows = []
        compile_s = None
        for p, n in enumerate(samples):
            t0 = time.perf_counter()
            estimate(n, 7 + 1000 * p)  # warm-up: compiles the kernel of this size
            t_warm = time.perf_counter() - t0
            errs, times, sds = [], [], []
            for j in range(seeds):
                t0 = time.perf_counter()
                mean, sd = estimate(n, 1 + j + 1000 * p + 100)
                times.append(time.perf_counter() - t0)
                errs.append(abs(mean - truth))
                sds.append(sd)
            med = statistics.median(times)
            if compile_s is None:
                compile_s = max(t_warm - med, 0.0)
            mrows.append({"samples": int(n), "seconds": med, "error": math.sqrt(float(np.mean(np.square(errs)))),
                          "errors": errs, "seeds": seeds, "sd": float(np.mean(sds)),
                          "standard_error": float(np.mean(sds)) / math.sqrt(n)})
        lt, le = [r["seconds"] for r in curve], [r["error"] for r in curve]
        mt, me = [r["seconds"] for r in mrows], [r["error"] for r in mrows]
        ll_t = _times(lt, le, [thr], extrapolate=False)[_key(thr)]
        counts = [r["samples"] for r in mrows]
        keep = _fit_points(mt, counts, me, 0.0)
        fit = ([mt[k] for k in keep], [me[k] for k in keep])
        mi_t = _times(mt, me, [thr], extrapolate=True, fit=fit)[_key(thr)]
        if mi_t["how"] == "extrapolated":
            # cross-check: samples for a standard error of thr from the measured sd, at the largest
            # point's time per sample (much less noisy than a slope fitted to a few |mean - truth|)
            top = mrows[-1]
            n_star = (top["sd"] / thr) ** 2
            mi_t["variance_model"] = {"samples": n_star, "seconds": top["seconds"] * n_star / top["samples"],
                                      "note": "(sd / threshold)^2 samples at the largest point's time per sample"}
        if ll_t["seconds"] is None and production["error"] <= thr:
            ll_t = {"seconds": t_prod, "how": "production call"}
        derived = {"lightlab": {**_slope(lt, le), "time_to": {_key(thr): ll_t}},
                   "mitsuba": {**_slope(*fit), "fit_points": [mrows[k]["samples"] for k in keep],
                               "slope_vs_samples": _slope([mrows[k]["samples"] for k in keep], fit[1])["slope"],
                               "time_to": {_key(thr): mi_t}}}
        derived["speedup"] = (min(mi_t["seconds"] / ll_t["seconds"], FLOAT64_MAX)
                              if ll_t["seconds"] and mi_t["seconds"] is not None else None)
        derived["speedup_production"] = (min(mi_t["seconds"] / t_prod, FLOAT64_MAX)
                                         if production["error"] <= thr and mi_t["seconds"] is not None else None)
        rows.append({"brdf": name, "params": dict(params), "theta_deg": deg, "closed_form": truth, "formula": formula,
                     "lightlab": curve, "lightlab_production": production, "mitsuba": mrows,
                     "compile_seconds": compile_s, "derived": derived})
        if progress:
            progress()
    measured = [r for r in rows if "skipped" not in r]
    ll_sum = mi_sum = prod_sum = model_sum = 0.0
    complete = bool(measured)
    extrapolated = False
    for r in measured:
        a = r["derived"]["lightlab"]["time_to"][_key(thr)]
        b = r["derived"]["mitsuba"]["time_to"][_key(thr)]
        if a["seconds"] is None or b["seconds"] is None:
            complete = False
            continue
        ll_sum += a["seconds"]
        mi_sum += b["seconds"]
        model_sum += b.get("variance_model", {}).get("seconds", b["seconds"])
        prod_sum += r["lightlab_production"]["seconds"]
        extrapolated |= b["how"] == "extrapolated"
    target = {"name": f"the energy table to {thr:g} at least {factor:g}x sooner than Mitsuba's sample weights",
              "threshold": thr, "factor": factor, "lightlab_seconds": ll_sum if complete else None,
              "lightlab_production_seconds": prod_sum if complete else None,
              "mitsuba_seconds": mi_sum if complete else None, "mitsuba_extrapolated": extrapolated}
    if not complete:
        target.update(met=None, speedup=None, verdict="not measurable: some case reached no time to the threshold "
                                                      "(see the cases' derived figures)")
    else:
        # a zero time of lightlab's (not measurable in practice) makes the speed-up unbounded: capped
        s = min(mi_sum / ll_sum, FLOAT64_MAX) if ll_sum > 0 else FLOAT64_MAX
        s_prod = min(mi_sum / prod_sum, FLOAT64_MAX) if prod_sum > 0 else FLOAT64_MAX
        s_model = min(model_sum / ll_sum, FLOAT64_MAX) if ll_sum > 0 else FLOAT64_MAX
        met = s >= factor
        target.update(met=met, speedup=s, speedup_production=s_prod, mitsuba_seconds_variance_model=model_sum,
                      speedup_variance_model=s_model, met_variance_model=s_model >= factor,
                      verdict=f"{'met' if met else 'missed'}: speed-up {s:.3g}x over the table "
                              f"({s_prod:.3g}x counting lightlab's full production call)"
                              + (", Mitsuba's time extrapolated with its fitted slope" if extrapolated else "")
                              + f"; the variance model gives {s_model:.3g}x"
                              + ("" if (s_model >= factor) == met else " (borderline: the two disagree)"))
        weakest = min(measured, key=lambda r: r["derived"]["speedup"] or math.inf)
        target["weakest_case"] = {"brdf": weakest["brdf"], "theta_deg": weakest["theta_deg"],
                                  "speedup": weakest["derived"]["speedup"]}
    return {"cases": rows, "threshold": thr, "target": target, "threads": thread_count(), "variant": active_variant(),
            "samples": [int(n) for n in samples], "seeds": seeds, "orders": [int(o) for o in orders]}


# ---------------------------------------------------------------------------------------------
# The whole benchmark
# ---------------------------------------------------------------------------------------------
def _clean(v: Any) -> Any:
    """JSON-ready: numpy scalars to Python; a remaining +-inf (an unbounded value: a ratio over a
    zero time, an error against a zero truth) capped at +-1.7976931348623157e308, the results
    document's one rule (:mod:`lightlab.results`); NaN as None ("no such value": the producers
    write None themselves where a figure cannot be formed, with a note).

    Examples
    --------
    >>> _clean({"a": np.float64("inf"), "b": [float("-inf"), float("nan"), np.int64(2)]})
    {'a': 1.7976931348623157e+308, 'b': [-1.7976931348623157e+308, None, 2]}
    """
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        if math.isnan(f):
            return None
        return f if math.isfinite(f) else math.copysign(FLOAT64_MAX, f)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    return v


def _scenes(scenes: Sequence[Scene | str | os.PathLike] | None, tiny: bool) -> list[Scene]:
    """The benchmark's scenes as Scene objects: a Scene as it is, a name or path loaded once here
    (default: lambert_sphere and radiance_invariance with ``tiny``, else every shipped scene)."""
    items = list(scenes) if scenes is not None else (
        ["lambert_sphere", "radiance_invariance"] if tiny else list(lightlab.scene.reference_scene_paths()))
    # the loader looked up on the package when called (a test wraps lightlab.scene.load_scene)
    return [s if isinstance(s, Scene) else lightlab.scene.load_scene(s) for s in items]


REPORT_SCENES = ("lambert_sphere", "radiance_invariance", "spotlight", "area_light", "phong_vs_blinn",
                 "fog_exponential")
"""The image scenes the full report's error-against-time section measures (the two slowest lightlab
scenes, shading_models and blinn_phong_exponents, and area_shadow left out)."""

DEFAULT_SCENES = REPORT_SCENES + ("area_shadow",)
"""The image scenes ``lightlab bench`` measures by default: the report's and area_shadow, a user's
scene with an area light, a soft shadow and a glossy ball (its renders to 1e-4 and below take
minutes: the emitter rule's shadow rays)."""


def run_bench(scenes: Sequence[Scene | str | os.PathLike] | None = None, budget_spp: int = 4096, seeds: int = 3,
              tiny: bool = False, progress: Progress | None = None, *, truth_spp: int | None = None,
              energy: bool = True, energy_samples: Sequence[int] | None = None, repeats: int = 3,
              variant: str | None = None, threads: int | None = None, environment: dict | None = None,
              session: Session | None = None, label: str = "bench", show_progress: bool | None = None,
              tolerances: Sequence[float] | None = None, converged: float | None = None) -> dict:
    """Run the error-against-time benchmark.

    Parameters
    ----------
    scenes
        Scene objects (measured as they are, e.g. the ones a suite run already loaded), or names or
        paths of scene files (loaded once, here); default: every shipped scene with a camera. Those
        without a Mitsuba counterpart are listed under ``skipped`` with the reason.
    budget_spp
        Largest Mitsuba spp of the sweep (1, 4, 16, ... up to it).
    seeds
        Independent Mitsuba renders (and sample-weight estimates) per point.
    tiny
        A very small run for tests: at most two scenes (lambert_sphere and radiance_invariance's
        first camera by default), spp up to 16, one seed, lightlab tolerances 1e-2 and 1e-3 with 1e-4
        as converged, truth 1024 spp (the committed reference where fresh), two energy cases to 1e4
        samples.
    progress
        Called as ``progress(done, total)`` after each unit (a camera, the energy part).
    truth_spp
        Samples of the Mitsuba truth (default max(16 budget_spp, 65536)).
    energy
        Run the energy part.
    energy_samples
        Mitsuba sample counts for the energy part (default :data:`ENERGY_SAMPLES`).
    repeats
        Timed lightlab renders per setting (median; fewer for slow ones).
    variant, threads
        Mitsuba variant, and a Dr.Jit thread count to set (default: leave as is).
    environment
        The run's environment (:meth:`lightlab.results.environment.Environment.to_dict`; default:
        :func:`~lightlab.results.environment.inspect_environment`'s), recorded as ``machine``.
    tolerances, converged
        lightlab's tolerance ladder and its converged tolerance (default :data:`LIGHTLAB_TOLERANCES`
        and :data:`LIGHTLAB_CONVERGED`; the report passes :data:`REPORT_TOLERANCES`).
    session, label, show_progress
        Where the units run (one per camera, :func:`bench_image_unit`, and the energy part,
        :func:`bench_energy_unit`: :class:`lightlab.execution.Session`; default: this process) and the
        progress bar over them (without a ``progress`` callback).

    Returns
    -------
    dict
        JSON-ready: ``scenes`` (per image: ``error_vs_time``, ``derived``, ``target``), ``skipped``,
        ``energy``, ``targets``, ``machine`` (the environment, as a results document records it),
        ``parameters``, ``seconds``.
    """
    start = time.perf_counter()
    given = scenes is not None
    scenes = _scenes(scenes, tiny)  # names and paths loaded once, before anything runs
    mitsuba(variant)
    if threads:
        set_threads(threads)
    if tiny:
        tolerances, converged = TINY_TOLERANCES, TINY_CONVERGED
    else:
        tolerances = tuple(LIGHTLAB_TOLERANCES if tolerances is None else tolerances)
        if not tolerances:
            raise ValueError("run_bench: tolerances must name at least one tolerance")
        if converged is None:
            converged = LIGHTLAB_CONVERGED if min(tolerances) > LIGHTLAB_CONVERGED else min(tolerances) / 10
    if tiny:
        budget_spp = min(budget_spp, 16)
        seeds = 1
        truth_spp = truth_spp or 1024
        repeats = 1
        cases = ENERGY_CASES[:2]
        esamples = tuple(energy_samples or (10**3, 10**4))
        orders = (2, 4, 8)
    else:
        cases = ENERGY_CASES
        esamples = tuple(energy_samples or ENERGY_SAMPLES)
        orders = ENERGY_ORDERS
    loaded = []
    skipped: dict[str, str] = {}
    for s in scenes:
        if not s.cameras:
            if given:
                skipped[s.name] = "no camera (probes only)"
            continue
        s, notes = comparable_scene(s)
        cams = s.cameras[:1] if tiny else s.cameras
        loaded.append((s, cams, notes))
    if tiny:
        loaded = loaded[:2]
    # one unit of work per camera, and the energy part as one more (lightlab.execution): on several
    # workers the units share the machine, so each unit's lightlab and Mitsuba times are measured side by
    # side under the same load, with the Dr.Jit threads its worker has (recorded in "mitsuba")
    work: list[tuple[Unit, str, Scene, list[str]]] = []
    for s, cams, notes in loaded:
        for cam in cams:
            name = s.name if len(s.cameras) == 1 else f"{s.name}/{cam.name}"
            work.append((Unit(f"bench/{len(work):03d} {name}", bench_image_unit,
                              (s, cam.name, budget_spp, seeds, truth_spp, tuple(tolerances), converged,
                               repeats, variant)), name, s, notes))
    units = [w[0] for w in work] + ([Unit("bench/energy", bench_energy_unit,
                                          (tuple(cases), tuple(esamples), seeds, tuple(orders), variant))] if energy else [])
    done = [0]

    def tick(record: dict) -> None:
        done[0] += 1
        if progress:
            progress(done[0], len(units))

    session = session or Session()
    outcome = session.run(units, label, progress=False if progress is not None else show_progress, on_result=tick,
                          summary=progress is None and show_progress is not False)
    by_id = outcome.by_id()
    images: dict[str, dict] = {}
    for unit, name, s, notes in work:
        record = by_id[unit.id]
        if "error" in record:
            skipped[name] = f"failed: {record['error']}"
        elif "untranslatable" in record["result"]:
            skipped[s.name] = f"no Mitsuba counterpart: {record['result']['untranslatable']}"
        else:
            entry = record["result"]
            entry["notes"] = list(notes) + entry["notes"]
            images[name] = entry
    energy_result = None
    if energy:
        record = by_id["bench/energy"]
        if "error" in record:
            raise RuntimeError(f"bench: the energy part failed: {record['error']}")
        energy_result = record["result"]
    targets = {"images": {label: e["target"] for label, e in images.items()},
               "deep": {label: e["deep_target"] for label, e in images.items()},
               "energy": energy_result["target"] if energy_result else None}
    met = [t["met"] for t in targets["images"].values()]
    targets["images_summary"] = {
        "met": sum(1 for m in met if m is True), "missed": sum(1 for m in met if m is False),
        "not_measurable": sum(1 for m in met if m is None), "total": len(met)}
    if environment is None:
        environment = inspect_environment().to_dict()
    result = {
        "version": 1,
        "machine": dict(environment),
        "mitsuba": {"variant": active_variant(), "threads": session.threads_per_worker() or thread_count(), **versions()},
        "parameters": {"budget_spp": budget_spp, "seeds": seeds, "tiny": tiny,
                       "truth_spp": truth_spp or max(16 * budget_spp, 65536),
                       "lightlab_tolerances": list(tolerances), "lightlab_converged": converged,
                       "thresholds": list(THRESHOLDS), "image_target": list(IMAGE_TARGET),
                       "energy_target": list(ENERGY_TARGET), "relmse_epsilon": RELMSE_EPSILON,
                       "metric": "rel_l2", "space": "CIE XYZ"},
        "scenes": images,
        "skipped": skipped,
        "energy": energy_result,
        "targets": targets,
        "seconds": time.perf_counter() - start,
    }
    return _clean(result)


def bench_image_unit(scene: Scene, camera: str, budget_spp: int, seeds: int, truth_spp: int | None,
                     tolerances: Sequence[float], converged: float, repeats: int,
                     variant: str | None) -> dict:
    """One camera's :func:`bench_image` (a unit of work), or ``{"untranslatable": why}``."""
    cam = next(c for c in scene.cameras if c.name == camera)
    try:
        return bench_image(scene, cam, budget_spp, seeds, truth_spp, tolerances, converged, repeats, variant)
    except Untranslatable as exc:
        return {"untranslatable": str(exc)}


def bench_energy_unit(cases: Sequence[tuple[str, dict, float]], samples: Sequence[int], seeds: int,
                      orders: Sequence[int], variant: str | None) -> dict:
    """The energy part, :func:`bench_energy` (a unit of work)."""
    return bench_energy(cases, samples, seeds, orders, variant)


# ---------------------------------------------------------------------------------------------
# Summary lines
# ---------------------------------------------------------------------------------------------
def _fmt_s(t: float | None) -> str:
    """Seconds for humans.

    Examples
    --------
    >>> _fmt_s(0.000123), _fmt_s(0.21), _fmt_s(312.4), _fmt_s(4.2e7), _fmt_s(None)
    ('123 us', '0.21 s', '312 s', '4.2e+07 s', 'never')
    """
    if t is None:
        return "never"
    if t < 1e-3:
        return f"{t * 1e6:.3g} us"
    if t < 1e5:
        return f"{t:.3g} s"
    return f"{t:.2g} s"


def _fmt_x(s: float | None) -> str:
    if s is None:
        return "n/a"
    return f"{s:.3g}x" if s < 1e5 else f"{s:.2g}x"


def _model_note(target: dict) -> str:
    s2 = target.get("speedup_spp_model")
    if s2 is None or target.get("met") is None:
        return ""
    same = target.get("met_spp_model") == target["met"]
    return "" if same else f"; borderline: {_fmt_x(s2)} by the spp model"


def _energy_how(b: dict) -> str:
    if b["how"] != "extrapolated":
        return ""
    model = b.get("variance_model")
    return f" (extrapolated; variance model {_fmt_s(model['seconds'])})" if model else " (extrapolated)"


def main_lines(result: dict) -> list[str]:
    """Human-readable summary: a header, one line per image, skipped scenes, the energy table.

    Examples
    --------
    >>> main_lines({"mitsuba": {"variant": "v", "threads": 2}, "parameters": {"budget_spp": 16, "seeds": 1},
    ...             "scenes": {}, "skipped": {"fog_linear": "no Mitsuba counterpart"}, "energy": None})[1]
    'fog_linear: skipped (no Mitsuba counterpart)'
    """
    m = result.get("mitsuba", {})
    p = result.get("parameters", {})
    lines = [f"bench: Mitsuba {m.get('mitsuba', '?')} {m.get('variant')} on {m.get('threads')} threads, lightlab numpy "
             f"on 1; Mitsuba sweep to {p.get('budget_spp')} spp x {p.get('seeds')} seeds; rel L2 in XYZ; "
             f"JIT compilation excluded"]
    for label, e in result.get("scenes", {}).items():
        d = e["derived"]
        thr = _key(IMAGE_TARGET[0])
        a = d["lightlab"]["time_to"][thr]
        b = d["mitsuba"]["time_to"][thr]
        tgt = e["target"]
        mi_how = ""
        if b["how"] == "extrapolated":
            model = b.get("spp_model")
            mi_how = (f" (extrapolated; {model['spp']:.2g} spp at its time per spp: {_fmt_s(model['seconds'])})"
                      if model else " (extrapolated)")
        truth = e["error_vs_time"]["truth"]
        if truth["kind"] == "closed form":
            tdesc = "truth: closed form"
        else:
            tdesc = f"truth: Mitsuba {truth['spp']} spp (standard error {truth['standard_error']:.1e})"
            vs = d.get("lightlab_vs_truth")
            if vs:
                tdesc += f", lightlab/truth error ratio {vs['ratio']:.2f}"
        status = "met" if tgt["met"] else ("missed" if tgt["met"] is False else "not measurable")
        slope = d["mitsuba"]["slope"]
        others = "; ".join(
            f"{k}: {_fmt_s(d['lightlab']['time_to'][k]['seconds'])} vs {_fmt_s(d['mitsuba']['time_to'][k]['seconds'])}"
            for k in (_key(t) for t in THRESHOLDS if t != IMAGE_TARGET[0]))
        deep = e.get("deep_target") or {}
        fixed = (e["error_vs_time"].get("lightlab_fixed_cost") or {}).get("seconds")
        est = d["lightlab"].get("estimate") or {}
        est_text = ", ".join(f"{p['tolerance']:g}: {p['estimated']:.1e}/{p['true']:.1e}" for p in est.get("points", []))
        lines.append(
            f"{label}: lightlab {thr} in {_fmt_s(a['seconds'])} ({d['lightlab']['basis']}), Mitsuba {thr} in "
            f"{_fmt_s(b['seconds'])}{mi_how}, speed-up {_fmt_x(tgt['speedup'])} (target {IMAGE_TARGET[1]:g}x: "
            f"{status}{_model_note(tgt)}); slope {'n/a' if slope is None else f'{slope:.2f}'}; {others}; {tdesc}")
        lines.append(
            f"  {label}: lightlab fixed cost (1x1 render) {_fmt_s(fixed)}; {DEEP_TARGET[0]:g} within "
            f"{DEEP_TARGET[1]:g}x of {IMAGE_TARGET[0]:g}: {deep.get('verdict', 'n/a')}; estimated/true error per "
            f"tolerance: {est_text or 'n/a'} (bounded {est.get('bounded', 0)} of {est.get('of', 0)})")
    for name, why in result.get("skipped", {}).items():
        lines.append(f"{name}: skipped ({why})")
    en = result.get("energy")
    if en:
        thr = _key(en["threshold"])
        for c in en["cases"]:
            if "skipped" in c:
                lines.append(f"energy {c['brdf']} at {c['theta_deg']:g} deg: skipped ({c['skipped']})")
                continue
            d = c["derived"]
            a, b = d["lightlab"]["time_to"][thr], d["mitsuba"]["time_to"][thr]
            params = ", ".join(f"{k}={v:g}" for k, v in c["params"].items())
            slope = d["mitsuba"]["slope"]
            lines.append(f"energy {c['brdf']} ({params}) at {c['theta_deg']:g} deg: lightlab {thr} in "
                         f"{_fmt_s(a['seconds'])}"
                         f" (production call {_fmt_s(c['lightlab_production']['seconds'])}, error "
                         f"{c['lightlab_production']['error']:.1e}), Mitsuba {thr} in {_fmt_s(b['seconds'])}"
                         f"{_energy_how(b)}, speed-up {_fmt_x(d['speedup'])}; "
                         f"slope {'n/a' if slope is None else f'{slope:.2f}'}")
        t = en["target"]
        status = "met" if t["met"] else ("missed" if t["met"] is False else "not measurable")
        model = (f"; variance model: Mitsuba {_fmt_s(t['mitsuba_seconds_variance_model'])}, "
                 f"{_fmt_x(t['speedup_variance_model'])}" if t.get("speedup_variance_model") else "")
        lines.append(f"energy table: lightlab {thr} in {_fmt_s(t['lightlab_seconds'])}, Mitsuba sample weights {thr} "
                     f"in "
                     f"{_fmt_s(t['mitsuba_seconds'])}{' (extrapolated)' if t.get('mitsuba_extrapolated') else ''}, "
                     f"speed-up {_fmt_x(t['speedup'])} (target {ENERGY_TARGET[1]:g}x: {status}){model}")
    return lines
