"""
Area-light check
================

The ``area_light`` check: irradiance E (W/m^2) at the scene's probes from its uniform Lambertian
area emitters (disks, rectangles, spheres), judged against truths written here and never taken
from :mod:`lightlab.physics.radiometry` (whose closed forms lightlab's renderer uses):

- rectangles (any polygon): Lambert's (1760) contour formula, the polygon first clipped to the
  receiver's horizon by Sutherland & Hodgman (1974) (:func:`clip_polygon_to_horizon`,
  :func:`irradiance_polygon_lambert`; Arvo 1995, "Applications of irradiance tensors to the
  simulation of non-Lambertian phenomena", eq. 2);
- disks: on the axis, the view factor of a coaxial parallel disk (Siegel & Howell, "Thermal
  Radiation Heat Transfer", catalogue of configuration factors, differential element to a coaxial
  parallel disk) (:func:`irradiance_disk_on_axis`); elsewhere, and where the receiver's horizon
  cuts the disk, Gauss-Legendre quadrature over exactly the part of the disk above the horizon
  (:func:`irradiance_disk_quadrature`);
- spheres: wholly above the horizon, pi Le (R/d)^2 cos(theta) (Siegel & Howell, differential
  element to a sphere) (:func:`irradiance_sphere_above_horizon`); where the horizon cuts the
  sphere, Gauss-Legendre quadrature over exactly the part of the sphere's cone of directions above
  the horizon (:func:`irradiance_sphere_quadrature`).

Both quadratures integrate a smooth integrand over a disk cut by a straight line
(:func:`integrate_disk_segment`), so they converge exponentially in the order; the check states
the accuracy it reached (the change from order :data:`QUADRATURE_ORDER` / 2 to
:data:`QUADRATURE_ORDER`, an upper bound of the error at the higher order).

The truths assume that nothing occludes an emitter from a probe (the scene says ``shadows =
false``; Mitsuba, which always traces shadow rays, would disagree if something did).

Records: lightlab's E against the truths (max relative error, :data:`LIGHTLAB_RTOL`), and
Mitsuba's cached radiancemeter E against the truths, z-tested in CIE XYZ with the reference's
per-sample variance (Sidak-corrected over probes and channels at family-wise
:data:`lightlab.checks.compare.SIGNIFICANCE`; value = worst |z| / z_critical, tolerance 1).

- :func:`clip_polygon_to_horizon`, :func:`irradiance_polygon_lambert`,
  :func:`irradiance_disk_on_axis`, :func:`irradiance_disk_quadrature`,
  :func:`irradiance_sphere_above_horizon`, :func:`irradiance_sphere_quadrature`,
  :func:`integrate_disk_segment`, :func:`emitter_truth`, :func:`check_area_light`;
  :data:`TRUTH`, :data:`LIGHTLAB_RTOL`, :data:`QUADRATURE_ORDER`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord
from lightlab.checks.compare import ABS_FLOOR, PROBE_FLOOR, SIGNIFICANCE, TAU, sidak_alpha, z_critical
from lightlab.physics.colour import rgb_to_xyz
from lightlab.scene.checks import mitsuba_counterpart_missing
from lightlab.scene.schema import Disk, Rectangle, Scene, Sphere

__all__ = ["clip_polygon_to_horizon", "irradiance_polygon_lambert", "irradiance_disk_on_axis",
           "irradiance_disk_quadrature", "irradiance_sphere_above_horizon", "irradiance_sphere_quadrature",
           "integrate_disk_segment", "EmitterTruth", "emitter_truth", "check_area_light", "TRUTH", "LIGHTLAB_RTOL",
           "QUADRATURE_ORDER"]

TRUTH = ("written in the check: Lambert's polygon formula clipped to the receiver's horizon (Sutherland-Hodgman), "
         "the on-axis disk and the above-horizon sphere in closed form (Siegel & Howell), Gauss-Legendre quadrature "
         "over the visible part of a disk or of a sphere's cone elsewhere; none of lightlab.physics.radiometry is called")

LIGHTLAB_RTOL = 1e-12
"""lightlab's E against the truths: both are float64 evaluations of exact expressions (lightlab's
closed forms; the check's formulas and converged quadratures), so only rounding separates them
(measured at 5.0e-15 on the shipped scene, worst at the horizon-cut sphere). The bound is raised to
10 x the truths' stated accuracy where a quadrature states one worse than 1e-13 (on the shipped scene
it states at most 9.1e-15: rounding over its 96^2 nodes, the truncation error is below that)."""

QUADRATURE_ORDER = 96
"""Gauss-Legendre points per axis of the quadrature truths (the accuracy is measured against
order QUADRATURE_ORDER // 2 at every use)."""

_ON_AXIS_TOL = 1e-12
"""Relative tolerance of the geometric tests 'on the axis' and 'the receiver faces along it'."""


# ---- polygons ------------------------------------------------------------------------------------
def clip_polygon_to_horizon(vertices: Any, p: Any, n: Any) -> np.ndarray:
    """The part of a planar polygon on the front side of the plane through ``p`` with normal ``n``.

    Sutherland & Hodgman (1974), "Reentrant polygon clipping", against one plane: each edge keeps
    its endpoints in front or on the plane (``n . (v - p) >= 0``) and gains the point where it
    crosses the plane from one side to the other.

    Parameters
    ----------
    vertices
        (N, 3) polygon, m, in order.
    p, n
        A point of the receiver's tangent plane (m) and its normal (need not be unit).

    Returns
    -------
    numpy.ndarray
        (M, 3) clipped polygon in the same order (M = 0 when it lies wholly behind).

    Examples
    --------
    >>> sq = [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]
    >>> clip_polygon_to_horizon(sq, [0, 0, 0], [1, 0, 0]).tolist()
    [[0.0, -1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]]
    """
    v = np.asarray(vertices, float)
    p = np.asarray(p, float)
    n = np.asarray(n, float)
    s = (v - p) @ n
    out = []
    for i in range(len(v)):
        j = (i + 1) % len(v)
        if s[i] >= 0:
            out.append(v[i])
        if s[i] * s[j] < 0:  # the edge crosses the plane strictly: keep the crossing (a vertex on it is kept once)
            t = s[i] / (s[i] - s[j])
            x = v[i] + t * (v[j] - v[i])
            x = x - ((x - p) @ n) / (n @ n) * n  # exactly on the plane (no front/back rounding)
            out.append(x)
    return np.asarray(out, float).reshape(-1, 3)


def irradiance_polygon_lambert(Le: float, p: Any, n: Any, vertices: Any, front: Any) -> float:
    """Irradiance (W/m^2) at ``p`` (receiver normal ``n``) from a uniform one-sided planar polygon.

    Lambert's formula (Lambert 1760, "Photometria"; Arvo 1995, eq. 2): with r_i the unit vectors
    from the receiver to the vertices of the part of the polygon above the receiver's horizon,
    ordered counter-clockwise seen from the receiver,

    .. math:: E = \\frac{L_e}{2} \\sum_i \\beta_i \\, n \\cdot \\frac{r_{i+1} \\times r_i}{|r_{i+1} \\times r_i|},
              \\qquad \\beta_i = \\angle(r_i, r_{i+1})
              = \\operatorname{atan2}(|r_i \\times r_{i+1}|, r_i \\cdot r_{i+1}).

    Only the part above the horizon counts (the formula integrates cos(theta) over the polygon's
    solid angle and cos(theta) < 0 below): the polygon is clipped first
    (:func:`clip_polygon_to_horizon`).

    Parameters
    ----------
    Le
        The polygon's radiance, W/(m^2 sr).
    p, n
        Receiver point (m) and normal (need not be unit).
    vertices
        (N, 3) polygon, m, in either order.
    front
        The emitter's front normal (it radiates into that side only).

    Examples
    --------
    A 2 m square 1 m above the receiver, facing it: 4 corner rectangles of a = b = c = 1
    (Siegel & Howell: E / Le = 4 x 2 (1/sqrt 2) atan(1/sqrt 2) / 2):

    >>> sq = [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]
    >>> round(irradiance_polygon_lambert(1.0, [0, 0, 0], [0, 0, 1], sq, [0, 0, -1]), 12)
    1.740839502734
    >>> round(4 / math.sqrt(2) * math.atan(1 / math.sqrt(2)), 12)
    1.740839502734
    """
    p = np.asarray(p, float)
    n = np.asarray(n, float) / np.linalg.norm(n)
    v = np.asarray(vertices, float)
    front = np.asarray(front, float)
    if (p - v[0]) @ front <= 0:  # the receiver is behind the emitter's plane: one-sided, no light
        return 0.0
    # order the vertices counter-clockwise seen from the receiver (vector area towards p)
    area = 0.5 * sum(np.cross(v[i], v[(i + 1) % len(v)]) for i in range(len(v)))
    if area @ front < 0:
        v = v[::-1]
    v = clip_polygon_to_horizon(v, p, n)
    if len(v) < 3:
        return 0.0
    r = v - p
    r = r / np.linalg.norm(r, axis=1)[:, None]
    total = 0.0
    for i in range(len(r)):
        a, b = r[i], r[(i + 1) % len(r)]
        c = np.cross(b, a)
        s = float(np.linalg.norm(c))
        if s == 0.0:  # coincident vertices (a clip point on a vertex): an empty edge
            continue
        total += math.atan2(s, float(a @ b)) * float(n @ c) / s
    return 0.5 * Le * total


# ---- the quadrature over a disk cut by a line ---------------------------------------------------
def integrate_disk_segment(f: Callable[[np.ndarray, np.ndarray], np.ndarray], R: float, A: float, B: float,
                           C: float, order: int) -> float:
    """Integral of ``f(x, y)`` over ``{x^2 + y^2 <= R^2, A + B x + C y >= 0}`` (a disk cut by a line).

    In the frame (xi, eta) with xi along (B, C) the region is xi >= xi_0 = -A / |(B, C)|; with
    xi = R cos t, eta = s R sin t it is the rectangle t in [0, arccos(xi_0 / R)], s in [-1, 1], and
    d(xi) d(eta) = R^2 sin^2 t dt ds. The integrand stays smooth (the square-root ends of the
    chords are absorbed by the substitution), so Gauss-Legendre of ``order`` points in t and s
    converges exponentially for an analytic ``f``.

    Examples
    --------
    The area of a half disk, and of the whole disk:

    >>> round(integrate_disk_segment(lambda x, y: np.ones_like(x), 1.0, 0.0, 1.0, 0.0, 8) / math.pi, 14)
    0.5
    >>> abs(integrate_disk_segment(lambda x, y: x * x, 2.0, 1.0, 0.0, 0.0, 24) / (4 * math.pi) - 1) < 1e-14
    True
    """
    g = math.hypot(B, C)
    if A >= g * R:  # the whole disk lies on the kept side
        k, T = np.array([1.0, 0.0]), math.pi
    elif A <= -g * R:  # none of it
        return 0.0
    else:
        k = np.array([B, C]) / g
        T = math.acos(max(-1.0, min(1.0, -A / (g * R))))
    x, w = np.polynomial.legendre.leggauss(order)
    t = 0.5 * T * (x + 1.0)
    wt = 0.5 * T * w
    st = np.sin(t)
    xi = R * np.cos(t)[:, None] * np.ones(order)[None, :]
    eta = R * st[:, None] * x[None, :]
    X = xi * k[0] - eta * k[1]
    Y = xi * k[1] + eta * k[0]
    weights = (wt * R * R * st * st)[:, None] * w[None, :]
    return float(np.sum(weights * f(X, Y)))


def _basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``a`` to a right-handed orthonormal frame."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


# ---- disks --------------------------------------------------------------------------------------
def irradiance_disk_on_axis(Le: float, h: float, R: float) -> float:
    """Irradiance (W/m^2) on the axis of a uniform disk, at distance ``h`` (m), facing it.

    Siegel & Howell, differential element to a coaxial parallel disk: F = R^2 / (h^2 + R^2), so
    E = pi Le R^2 / (h^2 + R^2).

    Examples
    --------
    >>> round(irradiance_disk_on_axis(1.0, 1.0, 1.0) / math.pi, 15)
    0.5
    """
    return math.pi * Le * R * R / (h * h + R * R)


def irradiance_disk_quadrature(Le: float, p: Any, n: Any, centre: Any, normal: Any, R: float,
                               order: int = QUADRATURE_ORDER) -> float:
    """Irradiance (W/m^2) at ``p`` (normal ``n``) from a uniform one-sided disk, any placement.

    E = Le integral over the disk's part above the receiver's horizon of
    cos(theta_e) cos(theta_r) / |y - p|^2 dA; with the disk's frame (e1, e2), h = n_e . (p - c)
    and y = c + x e1 + y e2 the integrand is Le h (A + B x + C y) / |y - p|^4, A = n . (c - p),
    B = n . e1, C = n . e2, and the horizon is the line A + B x + C y = 0: integrated exactly over
    the kept part by :func:`integrate_disk_segment`.

    Examples
    --------
    On the axis (the closed form of :func:`irradiance_disk_on_axis`), and a receiver whose horizon
    halves the disk:

    >>> E = irradiance_disk_quadrature(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, -1], 1.0, 48)
    >>> abs(E / (math.pi / 2) - 1) < 1e-14
    True
    >>> E = irradiance_disk_quadrature(1.0, [0, 0, 0], [1, 0, 0], [0, 0, 1], [0, 0, -1], 1.0, 32)
    >>> round(E, 12)
    0.285398163397
    """
    p = np.asarray(p, float)
    n = np.asarray(n, float) / np.linalg.norm(n)
    c = np.asarray(centre, float)
    ne = np.asarray(normal, float) / np.linalg.norm(normal)
    h = float(ne @ (p - c))
    if h <= 0:
        return 0.0
    e1, e2 = _basis(ne)
    q = c - p  # from the receiver to the centre
    qx, qy = float(q @ e1), float(q @ e2)
    A, B, C = float(n @ q), float(n @ e1), float(n @ e2)

    def integrand(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        d2 = (qx + x) ** 2 + (qy + y) ** 2 + h * h
        return h * (A + B * x + C * y) / (d2 * d2)

    return Le * integrate_disk_segment(integrand, R, A, B, C, order)


# ---- spheres ------------------------------------------------------------------------------------
def irradiance_sphere_above_horizon(Le: float, p: Any, n: Any, centre: Any, R: float) -> float:
    """Irradiance (W/m^2) from a uniform sphere wholly above the receiver's horizon.

    Siegel & Howell, differential element to a sphere: E = pi Le (R/d)^2 cos(theta), d the
    distance to the centre and theta the angle between the normal and the direction to it; valid
    when cos(theta) >= R / d (raises ``ValueError`` otherwise: use
    :func:`irradiance_sphere_quadrature`).

    Examples
    --------
    >>> round(irradiance_sphere_above_horizon(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 2], 1.0) / math.pi, 15)
    0.25
    """
    q = np.asarray(centre, float) - np.asarray(p, float)
    d = float(np.linalg.norm(q))
    cos = float(np.asarray(n, float) @ q) / (d * float(np.linalg.norm(n)))
    if cos < R / d:
        raise ValueError("the receiver's horizon cuts the sphere")
    return math.pi * Le * (R / d) ** 2 * cos


def irradiance_sphere_quadrature(Le: float, p: Any, n: Any, centre: Any, R: float,
                                 order: int = QUADRATURE_ORDER) -> float:
    """Irradiance (W/m^2) from a uniform sphere, the horizon cutting it or not.

    E = Le integral of cos(theta_r) d(omega) over the sphere's cone of directions (half-angle
    gamma, sin gamma = R / d, axis a towards the centre) above the horizon. In gnomonic
    coordinates, omega = (a + x e1 + y e2) / sqrt(1 + x^2 + y^2), the cone is the disk
    x^2 + y^2 <= tan^2 gamma, d(omega) = dx dy / (1 + rho^2)^(3/2), and cos(theta_r) =
    (A + B x + C y) / sqrt(1 + rho^2) with A = n . a, B = n . e1, C = n . e2: the horizon is a line
    of that disk and the integrand Le (A + B x + C y) / (1 + rho^2)^2 is smooth on the kept part
    (:func:`integrate_disk_segment`).

    Examples
    --------
    Above the horizon it agrees with :func:`irradiance_sphere_above_horizon`; the horizon through
    the centre:

    >>> E = irradiance_sphere_quadrature(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 2], 1.0, 32)
    >>> abs(E / (math.pi / 4) - 1) < 1e-14
    True
    >>> round(irradiance_sphere_quadrature(1.0, [0, 0, 0], [1, 0, 0], [0, 0, 2], 1.0, 48), 12)
    0.090586073706
    """
    p = np.asarray(p, float)
    n = np.asarray(n, float) / np.linalg.norm(n)
    q = np.asarray(centre, float) - p
    d = float(np.linalg.norm(q))
    if d <= R:  # inside the sphere (which radiates outwards): no light
        return 0.0
    a = q / d
    e1, e2 = _basis(a)
    A, B, C = float(n @ a), float(n @ e1), float(n @ e2)
    tan_gamma = R / math.sqrt(d * d - R * R)

    def integrand(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        s = 1.0 + x * x + y * y
        return (A + B * x + C * y) / (s * s)

    return Le * integrate_disk_segment(integrand, tan_gamma, A, B, C, order)


# ---- one emitter at one probe ---------------------------------------------------------------------
@dataclass(frozen=True)
class EmitterTruth:
    """The truth of one emitter at one probe.

    Attributes
    ----------
    E
        Irradiance per unit radiance, E / Le (sr), float64.
    kind
        "on axis", "off axis", "horizon" (the receiver's horizon cuts the emitter) or "behind"
        (no part of the emitter radiates towards the receiver above its horizon).
    method
        Which truth: "closed form", "Lambert, clipped" or "quadrature".
    accuracy
        Relative accuracy of ``E``: 0 for closed forms (rounding only), else the change from half
        the order to the full order.
    """

    E: float
    kind: str
    method: str
    accuracy: float


def _relative_change(hi: float, lo: float) -> float:
    return abs(hi - lo) / abs(hi) if hi != 0 else abs(lo)


def emitter_truth(shape: Any, p: Any, n: Any, order: int = QUADRATURE_ORDER) -> EmitterTruth:
    """E / Le (sr) of one uniform emitter ``shape`` (Rectangle, Disk or Sphere) at ``p``, normal ``n``.

    Examples
    --------
    >>> t = emitter_truth(Disk("lamp", None, (0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 1.0), [0, 0, 0], [0, 0, 1])
    >>> t.kind, t.method, round(t.E / math.pi, 15)
    ('on axis', 'closed form', 0.5)
    """
    p = np.asarray(p, float)
    n = np.asarray(n, float) / np.linalg.norm(n)
    if isinstance(shape, Rectangle):
        v = shape.corners()
        front = np.asarray(shape.normal, float)
        s = (v - p) @ n
        in_front = (p - np.asarray(shape.centre)) @ front > 0
        if not in_front or s.max() <= 0:
            kind = "behind"
        elif s.min() < 0:
            kind = "horizon"
        else:
            kind = "on axis" if _on_axis(p, n, shape.centre, front) else "off axis"
        return EmitterTruth(irradiance_polygon_lambert(1.0, p, n, v, front), kind, "Lambert, clipped", 0.0)
    if isinstance(shape, Disk):
        c = np.asarray(shape.centre, float)
        ne = np.asarray(shape.normal, float)
        A = float(n @ (c - p))
        g = float(np.linalg.norm(n - (n @ ne) * ne))  # |(B, C)|: the in-plane part of n
        if ne @ (p - c) <= 0 or A + g * shape.radius <= 0:
            return EmitterTruth(0.0, "behind", "closed form", 0.0)
        if _on_axis(p, n, c, ne):
            return EmitterTruth(irradiance_disk_on_axis(1.0, float(ne @ (p - c)), shape.radius), "on axis",
                                "closed form", 0.0)
        kind = "horizon" if A - g * shape.radius < 0 else "off axis"
        hi = irradiance_disk_quadrature(1.0, p, n, c, ne, shape.radius, order)
        lo = irradiance_disk_quadrature(1.0, p, n, c, ne, shape.radius, order // 2)
        return EmitterTruth(hi, kind, "quadrature", _relative_change(hi, lo))
    if isinstance(shape, Sphere):
        q = np.asarray(shape.centre, float) - p
        d = float(np.linalg.norm(q))
        cos, sin_gamma = float(n @ q) / d, shape.radius / d
        if cos <= -sin_gamma:
            return EmitterTruth(0.0, "behind", "closed form", 0.0)
        if cos >= sin_gamma:
            kind = "on axis" if abs(cos - 1.0) <= _ON_AXIS_TOL else "off axis"
            return EmitterTruth(irradiance_sphere_above_horizon(1.0, p, n, shape.centre, shape.radius), kind,
                                "closed form", 0.0)
        hi = irradiance_sphere_quadrature(1.0, p, n, shape.centre, shape.radius, order)
        lo = irradiance_sphere_quadrature(1.0, p, n, shape.centre, shape.radius, order // 2)
        return EmitterTruth(hi, "horizon", "quadrature", _relative_change(hi, lo))
    raise TypeError(f"an area light on a {type(shape).__name__} has no truth here")


def _on_axis(p: np.ndarray, n: np.ndarray, centre: Any, front: np.ndarray) -> bool:
    """Whether ``p`` lies on the emitter's axis and its normal looks straight back along it."""
    q = p - np.asarray(centre, float)
    h = float(q @ front)
    off = float(np.linalg.norm(q - h * front))
    return h > 0 and off <= _ON_AXIS_TOL * h and float(n @ front) <= -1.0 + _ON_AXIS_TOL


# ---- the check ------------------------------------------------------------------------------------
def _truths(scene: Scene, order: int) -> list[dict]:
    """Per probe: its truth E (RGB, W/m^2) and the emitters' parts."""
    rows = []
    for probe in scene.probes:
        E = np.zeros(3)
        parts = []
        for light in scene.area_lights:
            if light.shape == probe.shape:  # a probe on an emitter: lightlab counts no self-lighting
                continue
            t = emitter_truth(scene.shape(light.shape), probe.position, probe.normal, order)
            E = E + t.E * np.asarray(light.radiance, float)
            parts.append((light.shape, t, float(np.max(light.radiance))))
        rows.append({"probe": probe, "E": E, "parts": parts})
    return rows


def _mitsuba_record(run: SceneRun, truths: list[dict], rows: list[dict]) -> CheckRecord:
    if not run.with_mitsuba:
        return CheckRecord.not_evaluated("area_light", run.mitsuba_reason, renderer="mitsuba")
    missing = mitsuba_counterpart_missing(run.scene)
    if missing is not None:
        return CheckRecord.not_evaluated("area_light", f"no Mitsuba counterpart: {missing}", renderer="mitsuba")
    probes, meta, status = run.mitsuba_probes
    by_name = {m["name"]: m for m in probes}
    n_tests = 3 * len(truths)
    alpha = sidak_alpha(SIGNIFICANCE, n_tests)
    z_crit = z_critical(alpha)
    worst, worst_name, detectable = 0.0, "", math.inf
    for t, row in zip(truths, rows):
        m = by_name[t["probe"].name]
        ref = np.asarray(m["E"], float)
        rx, tx = rgb_to_xyz(ref), rgb_to_xyz(t["E"])
        # the variance floor of lightlab.checks.compare.compare_probe (float32 accumulation)
        scale = max(float(np.max(np.abs(ref))), 1e-300)
        floor = (TAU * np.abs(rx)) ** 2 + (ABS_FLOOR * scale) ** 2
        sd = np.sqrt(np.maximum(np.asarray(m["E_var_xyz"], float), floor) / int(m["spp"]))
        z = (rx - tx) / sd
        k = int(np.argmax(np.abs(z)))
        if abs(z[k]) >= worst:
            worst, worst_name = float(abs(z[k])), t["probe"].name
        # a brightness bias b moves the luminance by b E_Y: detected (half the time) from b = z_crit sd_Y / E_Y
        rel_sd = float(sd[1] / tx[1]) if tx[1] > 0 else math.inf
        detectable = min(detectable, z_crit * rel_sd)
        row |= {"E_mitsuba": float(ref[1]), "z": float(z[1]), "z_max_xyz": float(z[k]), "sigma_rel_mitsuba": rel_sd}
    ratio = worst / z_crit
    return CheckRecord.judge(
        "area_light", ratio, 1.0, metric="worst |z| of Mitsuba's E vs the truths / z critical", unit="ratio",
        renderer="mitsuba",
        detail=(f"worst |z| {worst:.2f} at '{worst_name}' (z critical {z_crit:.2f}: Sidak over {n_tests} probe "
                f"channels at {SIGNIFICANCE:g}); {int(meta.get('spp', 0))} spp, reference {status}; "
                f"a brightness bias from {detectable:.2%} is detected"),
        data={"z_critical": z_crit, "alpha": alpha, "n_tests": n_tests, "detectable_bias": detectable,
              "worst_probe": worst_name})


def check_area_light(run: SceneRun) -> list[CheckRecord]:
    """lightlab's and Mitsuba's probe irradiance under the scene's area lights against the truths.

    Returns two records: lightlab's (max relative error over the probes, :data:`LIGHTLAB_RTOL` or
    the truths' stated accuracy if larger) and Mitsuba's (worst |z| / z critical; not evaluated
    without Mitsuba). ``data["probes"]`` is the per-probe table (name, emitters, kind, truth E,
    lightlab E, relative error, and Mitsuba E and z; ``emitter``/``kind`` name the brightest
    emitter at the probe and its case, ``horizon_cuts`` the emitters the probe's horizon cuts);
    ``data["emitters"]`` has one row per (probe, emitter).
    """
    scene = run.scene
    if not scene.probes:
        return [CheckRecord.not_evaluated("area_light", "the scene has no probes")]
    if scene.shadows and len(scene.shapes) > 1:
        return [CheckRecord.not_evaluated(
            "area_light", "the truths assume nothing occludes the emitters; declare 'shadows = false' in a scene "
                          "where nothing does (with shadows lightlab integrates area lights by quadrature)")]
    truths = _truths(scene, QUADRATURE_ORDER)
    ours = {p.name: p for p in run.probes}
    accuracy = max((t.accuracy for row in truths for _, t, _ in row["parts"]), default=0.0)
    tolerance = max(LIGHTLAB_RTOL, 10.0 * accuracy)  # the change from half the order bounds the error (tests)
    rows, parts = [], []
    worst, worst_name = 0.0, ""
    for t in truths:
        name = t["probe"].name
        E_ll = np.asarray(ours[name].E, float)
        scale = max(float(np.max(np.abs(t["E"]))), 1e-300)
        err = float(np.max(np.abs(E_ll - t["E"]))) / scale
        if err >= worst:
            worst, worst_name = err, name
        lit = [(shape, part, part.E * Le) for shape, part, Le in t["parts"]]
        dominant = max(lit, key=lambda x: x[2]) if lit else ("", EmitterTruth(0.0, "behind", "", 0.0), 0.0)
        rows.append({
            "name": name,
            "emitter": dominant[0], "kind": dominant[1].kind,
            "horizon_cuts": ", ".join(shape for shape, part, _ in lit if part.kind == "horizon") or "none",
            "emitters": "; ".join(f"{shape}: {part.kind} ({part.method})" for shape, part, _ in lit),
            "E_truth": float(t["E"][1]), "E_lightlab": float(E_ll[1]), "rel_error_lightlab": err,
            "truth_accuracy": max((part.accuracy for _, part, _ in t["parts"]), default=0.0),
        })
        parts += [{"probe": name, "emitter": shape, "kind": part.kind, "method": part.method,
                   "E_per_radiance": part.E, "accuracy": part.accuracy} for shape, part, _ in lit]
    mitsuba = _mitsuba_record(run, truths, rows)
    out = [CheckRecord.judge(
        "area_light", worst, tolerance, metric="max relative error of E vs the truths", unit="1",
        detail=(f"{len(rows)} probes, worst at '{worst_name}'; quadrature truths converged to {accuracy:.1e} "
                f"(order {QUADRATURE_ORDER // 2} to {QUADRATURE_ORDER})"),
        truth=TRUTH, data={"probes": rows, "emitters": parts, "truth_accuracy": accuracy})]
    out.append(mitsuba)
    return out
