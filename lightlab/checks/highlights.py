"""
Highlights
==========

Where the specular highlight of each Phong-family lobe lies and how bright it is, against the
closed form of the mirror geometry, for lightlab and for Mitsuba.

For every (shape with a specular lobe, point or directional light, camera) the check solves for
the *mirror point*: the surface point whose normal bisects the directions to the light and to the
eye. There r.v = 1 and n.h = 1, so the specular factor is exactly the lobe's peak value f_peak
(:data:`PEAK_LOBE`), and the radiance towards the eye is, for a point light of intensity I at
distance d (E_perp = I / d^2) or a directional light (E_perp its irradiance),

.. math:: L = (k_d / \\pi + k_s f_\\mathrm{peak}) \\, E_\\perp \\cos\\theta_i

plus what the scene's other lights add there (the same BRDF written in the check, :func:`lobe`).

- Plane (rectangle, disk): reflect the eye across the plane; the line light -> mirrored eye meets
  the plane at the mirror point (:func:`mirror_point_plane`).
- Sphere: Alhazen's problem, solved by bisection on the great circle through the sphere in the plane
  of its centre, the light and the eye, to 1e-13 rad (:func:`mirror_point_sphere`).

A mirror point counts when it lies on the shape's extent, in front of the camera and inside the
image, and is neither hidden from the eye nor shadowed from its light by any sphere, rectangle or
disk of the scene (the check's own ray tests, :func:`nearest_hit`); otherwise the lobe is listed
with the reason and skipped.

Records (name ``highlights``):

- lightlab, peak radiance: the renderer's radiance (its ``intersect`` and ``shade`` along the eye
  ray through the mirror point) against L above, relative error, tolerance
  :data:`RADIANCE_RTOL`.
- lightlab, flank radiance (the highlight's width): the same at the points, one each way along
  two tangents, where the lobe has fallen to half its peak. An unnormalised lobe's peak does not
  depend on its exponent; its flanks do ((1/2)^(33/32) = 0.489 for m = 32 -> 33).
- lightlab and Mitsuba, peak location: the maximum of the image's luminance Y in a window of
  :data:`WINDOW` pixels around the projected mirror point, refined by a parabola through the
  maximum and its neighbours along each axis, against the same fit of the closed form's pixel
  values (footprint averages by a :data:`FOOTPRINT_NODES`-point Gauss-Legendre rule per axis over
  the same window). Comparing fits of like data cancels the fit's own bias and the displacement of
  the total radiance's maximum from the mirror point (the kd and cos / d^2 gradients).
- Mitsuba, peak radiance: the reference pixel holding the projected mirror point against the
  closed form's average over that pixel's footprint, z-tested per XYZ channel with the reference's
  variance of the mean (var_xyz / spp), Sidak-corrected over the lobes and channels.

References
----------
- B. T. Phong, "Illumination for computer generated pictures", CACM 18(6), 1975.
- J. F. Blinn, "Models of light reflection for computer synthesized pictures", SIGGRAPH 1977.
- E. P. Lafortune, Y. D. Willems, "Using the modified Phong reflectance model for physically based
  rendering", 1994: (m + 2) / (2 pi).
- T. Akenine-Moller, E. Haines, N. Hoffman, *Real-Time Rendering*: (m + 8) / (8 pi).
- F. Giesen, "Derivation of Phong and Blinn-Phong BRDF normalization factors", 2009:
  (m + 2)(m + 4) / (8 pi (2^(-m/2) + m)).
- B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet models for refraction through rough
  surfaces", EGSR 2007: Beckmann D (eq. 25) and the rational Smith G1 (eq. 27).
- Alhazen's problem: the point of a spherical mirror that reflects a given source to a given eye
  (Ibn al-Haytham, *Kitab al-Manazir*, c. 1021).

- :func:`check_highlights`; the truths :func:`mirror_point_plane`, :func:`mirror_point_sphere`,
  :func:`peak_lobe`, :func:`lobe`, :func:`project`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord
from lightlab.checks.compare import sidak_alpha, z_critical
from lightlab.mitsuba_bridge.translate import Untranslatable
from lightlab.physics.colour import rgb_to_xyz
from lightlab.physics.lights import AmbientLight, DirectionalLight, PointLight
from lightlab.scene.schema import Camera, Disk, Mesh, Rectangle, Scene, Shape, Sphere

__all__ = [
    "TRUTH", "LOBE_NAMES", "PEAK_LOBE", "RADIANCE_RTOL", "LOCATION_TOL_PX", "SIGNIFICANCE",
    "check_highlights", "mirror_point_plane", "mirror_point_sphere", "peak_lobe", "lobe", "project",
    "film_directions", "nearest_hit", "parabola_peak",
]

NAME = "highlights"

TRUTH = ("the mirror point of each lobe (plane: the eye reflected across it; sphere: Alhazen's problem "
         "solved by bisection) and L = (kd/pi + ks f_peak) E_perp cos(theta_i) there, f_peak from the "
         "literature (Phong 1975, Blinn 1977, Lafortune & Willems 1994, Real-Time Rendering, Giesen 2009, "
         "Walter 2007); pixel values by quadrature of that closed form; all written in the check")

LOBE_NAMES = ("phong", "modified-phong", "blinn-phong", "normalized-blinn-phong", "blinn-phong-exact", "beckmann")
"""The BRDFs whose highlight this check locates (lightlab's names; beckmann with F = 1 only: a surface
with a Fresnel term is listed as skipped)."""

RADIANCE_RTOL = 1e-12
"""Relative error allowed between lightlab's radiance at a mirror (or flank) point and the closed
form. Both evaluate the same formula in float64 at the same point: the differences are rounding
(r.v and n.h are 1 to a few ulp at the peak; the intersection moves the point by ~1e-16 m, which at
the flank, where the lobe's relative slope is ~sqrt(m) per radian, changes it by ~sqrt(m) 1e-16:
3e-15 at m = 1024) and cos^m of a cosine rounded to 1 ulp (m 1e-16: 1e-13 at m = 1024). Measured
on the shipped scenes: at most 3e-16 at the peaks, 5e-14 on the flanks. A 1 % brighter light gives 1e-2; a normalisation or an
exponent change of an unnormalised lobe's flank gives >= 1e-2."""

WINDOW = 3
"""Half-width in pixels of the window searched for the highlight's maximum (7 x 7 pixels)."""

FOOTPRINT_NODES = 16
"""Gauss-Legendre nodes per axis of a pixel footprint for the closed form's pixel values; the peak
pixel of the Mitsuba radiance record uses twice as many, and its change from this rule is reported
(``quadrature_change``) so that the rule's error is shown to lie far below the reference's noise."""

LOCATION_TOL_PX = 1e-3
"""Allowed distance, in pixels per axis, between the parabola-refined maximum of lightlab's image
and that of the closed form's pixel values. lightlab's pixels are a 4 x 4 Gauss rule (16 spp), the
truth's a 16 x 16 rule over the same footprints, so both fits see the same peak up to the rules'
difference: measured at most 9e-6 px on the shipped scenes (m = 1 to 1024). The bound is 100x that.
A one-pixel shift of the image gives 1 px; a shift by a blend of 0.01 px gives 0.0098 px; an
exponent 32 -> 33 of phong_vs_blinn's Blinn-Phong ball moves the fitted maximum by 0.010 px (the
kd and cos / d^2 gradients displace the total radiance's maximum from the mirror point by an
amount that scales as 1/m). For Mitsuba the bound adds z_crit times the fit's standard deviation
propagated from the reference's per-pixel variance (1e-3 to 5e-3 px on the shipped references)."""

SIGNIFICANCE = 0.01
"""Family-wise level of the Mitsuba z-tests (Sidak over lobes and channels, or lobes and axes)."""

SPHERE_TOLERANCE = 1e-13
"""Width in radians at which the bisection of Alhazen's problem stops (the brief asks 1e-12)."""


# ---- the lobes' closed forms ---------------------------------------------------------------------
def _giesen(m: float) -> float:
    """(m + 2)(m + 4) / (8 pi (2^(-m/2) + m)) written as a product of two ratios (no overflow)."""
    return ((m + 2.0) / (8.0 * math.pi)) * ((m + 4.0) / (2.0 ** (-m / 2.0) + m))


def _walter_g1(cos_theta: Any, alpha: float) -> Any:
    """Smith G1 for Beckmann in Walter's rational form (Walter et al. 2007, eq. 27): a = 1 / (alpha
    tan theta); (3.535 a + 2.181 a^2) / (1 + 2.276 a + 2.577 a^2) for a < 1.6, else 1."""
    c = np.clip(np.asarray(cos_theta, dtype=float), 0.0, 1.0)
    s = np.sqrt(np.maximum(1.0 - c * c, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(s > 0, c / (alpha * np.where(s > 0, s, 1.0)), np.inf)
        g = (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
    return np.where(a < 1.6, g, 1.0)


PEAK_LOBE = {
    "phong": lambda b, c: 1.0,                                   # Phong 1975: (r.v)^m, 1 at r.v = 1
    "modified-phong": lambda b, c: (b.exponent + 2.0) / (2.0 * math.pi),  # Lafortune & Willems 1994
    "blinn-phong": lambda b, c: 1.0,                             # Blinn 1977: (n.h)^m, 1 at n.h = 1
    "normalized-blinn-phong": lambda b, c: (b.exponent + 8.0) / (8.0 * math.pi),  # Real-Time Rendering
    "blinn-phong-exact": lambda b, c: _giesen(b.exponent),       # Giesen 2009
    # Walter 2007: D(n.h = 1) = 1 / (pi alpha^2), times G1(theta)^2 / (4 cos^2 theta) at theta_i = theta_o
    "beckmann": lambda b, c: float(_walter_g1(c, b.alpha)) ** 2 / (4.0 * math.pi * b.alpha ** 2 * c * c),
}
"""f_peak(brdf, cos theta_i) in 1/sr: the lobe (without ks) at the mirror configuration.

lightlab's Phong-family BRDFs are BRDFs f = kd / pi + ks lobe, the renderer multiplying by
cos(theta_i) (its phong.py: the lecture's term ks (r.v)^m E_L written as the BRDF ks (r.v)^m, not
ks (r.v)^m / cos(theta_i)), so the unnormalised lobes peak at 1 and the normalised ones at their
normalisation; only Beckmann's peak depends on the angle (through G1 and the 1 / (4 cos_i cos_o))."""


def peak_lobe(brdf: Any, cos_theta: float) -> float:
    """The lobe's value at the mirror configuration, 1/sr (:data:`PEAK_LOBE`).

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> round(peak_lobe(make_brdf("blinn-phong-exact", exponent=0.0), 1.0) * math.pi, 12)  # m = 0: 1/pi
    1.0
    >>> round(peak_lobe(make_brdf("normalized-blinn-phong", exponent=8.0), 0.5) * math.pi, 12)
    2.0
    >>> round(peak_lobe(make_brdf("beckmann", alpha=0.5), 1.0), 12) == round(1 / (math.pi * 0.25 * 4), 12)
    True
    """
    return float(PEAK_LOBE[brdf.name](brdf, cos_theta))


def _pow_from_one_minus(t: np.ndarray, m: float) -> np.ndarray:
    """c^m from t = 1 - c as exp(m log1p(-t)) (full precision for c near 1); 0 where c <= 0."""
    t = np.clip(t, 0.0, 1.0)
    if m == 0:
        return np.where(t < 1.0, 1.0, 0.0)
    with np.errstate(divide="ignore"):
        return np.where(t < 1.0, np.exp(m * np.log1p(-t)), 0.0)


def lobe(brdf: Any, n: np.ndarray, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """The specular lobe (1/sr, without ks) of a Phong-family BRDF, world directions (..., 3).

    Phong: C (r.wo)^m with r = 2 (n.wi) n - wi and 1 - r.wo = |r - wo|^2 / 2 for unit vectors.
    Blinn-Phong: C (n.h)^m with h = s / |s|, s = wi + wo and 1 - n.h = |s_t|^2 / (|s| (|s| + s.n)),
    s_t the tangential part of s. Beckmann: D G1(wi) G1(wo) / (4 cos_i cos_o) (Walter 2007).
    0 where either direction is on or below the horizon.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> n = np.array([0.0, 0.0, 1.0]); wi = np.array([0.6, 0.0, 0.8]); wo = np.array([-0.6, 0.0, 0.8])
    >>> float(lobe(make_brdf("phong", exponent=7.0), n, wi, wo)), float(lobe(make_brdf("blinn-phong"), n, wi, wo))
    (1.0, 1.0)
    """
    ci = np.sum(n * wi, axis=-1)
    co = np.sum(n * wo, axis=-1)
    above = (ci > 0) & (co > 0)
    name = brdf.name
    if name in ("phong", "modified-phong"):
        r = 2.0 * ci[..., None] * n - wi
        t = 0.5 * np.sum((r - wo) ** 2, axis=-1)
        val = PEAK_LOBE[name](brdf, 1.0) * _pow_from_one_minus(t, brdf.exponent)
    else:
        s = wi + wo
        sn = np.sum(s * n, axis=-1)
        st = s - sn[..., None] * n
        st2 = np.sum(st * st, axis=-1)
        slen = np.sqrt(st2 + sn * sn)
        with np.errstate(divide="ignore", invalid="ignore"):
            if name == "beckmann":
                a2 = brdf.alpha ** 2
                tan2 = st2 / np.where(sn > 0, sn * sn, 1.0)
                cos4 = (sn / np.where(slen > 0, slen, 1.0)) ** 4
                D = np.where(sn > 0, np.exp(-np.minimum(tan2 / a2, 700.0)) / (math.pi * a2 * np.maximum(cos4, 1e-300)), 0.0)
                G = _walter_g1(ci, brdf.alpha) * _walter_g1(co, brdf.alpha)
                val = D * G / (4.0 * np.where(above, ci * co, 1.0))
            else:
                denom = slen * (slen + sn)
                t = np.where(denom > 0, st2 / np.where(denom > 0, denom, 1.0), 1.0)
                val = PEAK_LOBE[name](brdf, 1.0) * _pow_from_one_minus(t, brdf.exponent)
    return np.where(above, val, 0.0)


# ---- mirror points -------------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def mirror_point_plane(centre: Any, normal: Any, eye: Any, light: Any = None, towards_light: Any = None
                       ) -> np.ndarray | None:
    """The point of a plane that reflects a point light (``light``) or a directional light (unit
    ``towards_light``, pointing to the light) into the eye; None when the eye or the light is
    behind the plane (its side opposite ``normal``).

    Point light: reflect the eye across the plane, E' = E - 2 h_E n (h the height above the plane);
    the segment light -> E' crosses the plane at P = L + h_L / (h_L + h_E) (E' - L). Directional:
    P = E - h_E / (n.w) r, r = 2 (n.w) n - w the mirror direction.

    Examples
    --------
    >>> mirror_point_plane((0, 0, 0), (0, 0, 1), eye=(4.0, 0, 1.0), light=(0, 0, 3.0)).tolist()
    [3.0, 0.0, 0.0]
    >>> mirror_point_plane((0, 0, 0), (0, 0, 1), eye=(2.0, 0, 2.0), towards_light=(-0.6, 0, 0.8)).round(12).tolist()
    [0.5, 0.0, 0.0]
    """
    c, n, e = (np.asarray(a, dtype=float) for a in (centre, normal, eye))
    h_e = float((e - c) @ n)
    if h_e <= 0:
        return None
    if light is not None:
        lp = np.asarray(light, dtype=float)
        h_l = float((lp - c) @ n)
        if h_l <= 0:
            return None
        e_mirror = e - 2.0 * h_e * n
        return lp + (h_l / (h_l + h_e)) * (e_mirror - lp)
    w = np.asarray(towards_light, dtype=float)
    cw = float(w @ n)
    if cw <= 0:
        return None
    r = 2.0 * cw * n - w
    return e - (h_e / cw) * r


def mirror_point_sphere(centre: Any, radius: float, eye: Any, light: Any = None, towards_light: Any = None,
                        tol: float = SPHERE_TOLERANCE) -> tuple[np.ndarray, int] | None:
    """Alhazen's problem: the point of a sphere whose normal bisects the directions to the light and
    to the eye, and the bisection's iteration count; None when there is none the eye can see lit.

    The point lies on the great circle in the plane of the centre C, the light and the eye, on the
    arc between the rays C -> light (angle 0) and C -> eye (angle theta_E). With a = the unit
    direction to the light, b its perpendicular towards the eye, P(theta) = C + R (cos theta a +
    sin theta b) and t(theta) the circle's tangent, g(theta) = t . (l(theta) + e(theta)) (l, e the
    unit directions from P to the light and the eye) is > 0 at 0 (l is radial, e leans towards
    the eye) and < 0 at theta_E; its root, bisected to ``tol`` rad, is the mirror point. Light and
    eye on one ray from the centre: the point on that ray.

    Examples
    --------
    >>> p, _ = mirror_point_sphere((0, 0, 0), 1.0, eye=(0, 0, 5.0), light=(0, 0, 3.0))
    >>> p.tolist()
    [0.0, 0.0, 1.0]
    >>> p, _ = mirror_point_sphere((0, 0, 0), 1.0, eye=(3.0, 0, 3.0), light=(-3.0, 0, 3.0))  # symmetric
    >>> p.round(12).tolist()
    [0.0, 0.0, 1.0]
    """
    c = np.asarray(centre, dtype=float)
    e = np.asarray(eye, dtype=float)
    to_e = e - c
    if float(np.linalg.norm(to_e)) <= radius:
        return None
    if light is not None:
        lp = np.asarray(light, dtype=float)
        if float(np.linalg.norm(lp - c)) <= radius:
            return None
        a = _unit(lp - c)
    else:
        lp = None
        a = _unit(np.asarray(towards_light, dtype=float))
    ue = _unit(to_e)
    perp = ue - float(ue @ a) * a
    if float(np.linalg.norm(perp)) < 1e-14:  # light and eye on one line through the centre
        return (c + radius * a, 0) if float(ue @ a) > 0 else None
    b = _unit(perp)
    theta_e = math.atan2(float(ue @ b), float(ue @ a))

    def g(theta: float) -> float:
        radial = math.cos(theta) * a + math.sin(theta) * b
        tangent = -math.sin(theta) * a + math.cos(theta) * b
        p = c + radius * radial
        dl = _unit(lp - p) if lp is not None else a
        de = _unit(e - p)
        return float(tangent @ (dl + de))

    lo, hi = 0.0, theta_e
    it = 0
    while hi - lo > tol and it < 200:
        mid = 0.5 * (lo + hi)
        if g(mid) > 0:
            lo = mid
        else:
            hi = mid
        it += 1
    theta = 0.5 * (lo + hi)
    p = c + radius * (math.cos(theta) * a + math.sin(theta) * b)
    n = _unit(p - c)
    dl = _unit(lp - p) if lp is not None else a
    if float(n @ (dl + _unit(e - p))) <= 0:
        return None
    return p, it


# ---- camera --------------------------------------------------------------------------------------
def _frame(camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, forward) of a pinhole: forward to the target, right = forward x up (Mitsuba's)."""
    forward = _unit(np.subtract(camera.target, camera.origin).astype(float))
    right = _unit(np.cross(forward, np.asarray(camera.up, dtype=float)))
    return right, np.cross(right, forward), forward


def project(camera: Camera, p: Any) -> tuple[float, float, float]:
    """(column, row, depth) of a world point: pixel coordinates with pixel (r, c) covering
    [c, c + 1) x [r, r + 1), row 0 at the top; ``fov`` is the horizontal field of view; depth is the
    distance along the camera's axis (<= 0: behind the camera).

    Examples
    --------
    >>> cam = Camera(origin=(0.0, 0.0, 0.0), target=(0.0, 1.0, 0.0), fov=90.0, width=64, height=32)
    >>> project(cam, (0.0, 2.0, 0.0))
    (32.0, 16.0, 2.0)
    >>> [round(v, 12) for v in project(cam, (1.0, 1.0, 0.25))]  # the right edge, a quarter of the way down
    [64.0, 8.0, 1.0]
    """
    right, up, forward = _frame(camera)
    d = np.asarray(p, dtype=float) - np.asarray(camera.origin, dtype=float)
    depth = float(d @ forward)
    if depth <= 0:
        return math.nan, math.nan, depth
    tan_half = math.tan(math.radians(camera.fov) / 2.0)
    x = float(d @ right) / depth / tan_half
    y = float(d @ up) / depth / (tan_half * camera.height / camera.width)
    return 0.5 * (x + 1.0) * camera.width, 0.5 * (1.0 - y) * camera.height, depth


def film_directions(camera: Camera, rows: np.ndarray, cols: np.ndarray, nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions through a ``nodes x nodes`` Gauss-Legendre rule on each pixel's footprint,
    (P, nodes^2, 3), and the (nodes^2,) weights (summing to 1): the inverse of :func:`project`."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    right, up, forward = _frame(camera)
    tan_half = math.tan(math.radians(camera.fov) / 2.0)
    aspect = camera.height / camera.width
    nu, nv = np.meshgrid(x, x, indexing="xy")
    u = (np.asarray(cols, dtype=float)[:, None] + nu.ravel()[None, :]) / camera.width
    v = (np.asarray(rows, dtype=float)[:, None] + nv.ravel()[None, :]) / camera.height
    d = ((2.0 * u - 1.0) * tan_half)[..., None] * right + ((1.0 - 2.0 * v) * tan_half * aspect)[..., None] * up + forward
    return _unit(d), np.outer(w, w).ravel()


# ---- the check's own ray tests -------------------------------------------------------------------
def _ray_shape(s: Shape, o: np.ndarray, d: np.ndarray, t_min: float) -> np.ndarray:
    """Distance along unit rays to the first hit of one analytic shape beyond t_min (inf: none)."""
    if isinstance(s, Sphere):
        c = np.asarray(s.centre, dtype=float)
        oc = o - c
        b = np.sum(oc * d, axis=-1)
        h = oc - b[:, None] * d                # the ray's closest approach to the centre
        disc = s.radius ** 2 - np.sum(h * h, axis=-1)
        root = np.sqrt(np.maximum(disc, 0.0))
        t0, t1 = -b - root, -b + root
        t = np.where(t0 > t_min, t0, np.where(t1 > t_min, t1, np.inf))
        return np.where(disc >= 0, t, np.inf)
    c, n = np.asarray(s.centre, dtype=float), np.asarray(s.normal, dtype=float)
    dn = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((c - o) @ n) / dn
    t = np.where((dn != 0) & (t > t_min), t, np.inf)
    q = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d - c
    if isinstance(s, Rectangle):
        inside = (np.abs(q @ np.asarray(s.tangent, dtype=float)) <= s.size[0] / 2) & \
                 (np.abs(q @ np.asarray(s.bitangent, dtype=float)) <= s.size[1] / 2)
    else:
        inside = np.sum(q * q, axis=-1) <= s.radius ** 2
    return np.where(inside, t, np.inf)


def nearest_hit(scene: Scene, o: Any, d: Any, t_min: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Distance to and index of the nearest shape along unit rays (index -1: none); analytic
    shapes only (the check refuses scenes with meshes).

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> s = Scene("s", shapes=(Sphere("a", make_brdf("lambert"), centre=(0.0, 0.0, 0.0), radius=1.0),))
    >>> t, k = nearest_hit(s, np.array([[0.0, 0.0, 5.0]]), np.array([[0.0, 0.0, -1.0]]))
    >>> t.tolist(), k.tolist()
    ([4.0], [0])
    """
    o = np.atleast_2d(np.asarray(o, dtype=float))
    d = np.atleast_2d(np.asarray(d, dtype=float))
    o = np.broadcast_to(o, d.shape)
    best = np.full(d.shape[0], np.inf)
    index = np.full(d.shape[0], -1)
    for k, s in enumerate(scene.shapes):
        t = _ray_shape(s, o, d, t_min)
        closer = t < best
        best = np.where(closer, t, best)
        index = np.where(closer, k, index)
    return best, index


def _normal(s: Shape, p: np.ndarray) -> np.ndarray:
    if isinstance(s, Sphere):
        return _unit(p - np.asarray(s.centre, dtype=float))
    return np.broadcast_to(np.asarray(s.normal, dtype=float), p.shape)


def _on_extent(s: Shape, p: np.ndarray) -> bool:
    if isinstance(s, Sphere):
        return True
    q = p - np.asarray(s.centre, dtype=float)
    if isinstance(s, Rectangle):
        return bool(abs(q @ np.asarray(s.tangent)) <= s.size[0] / 2 and abs(q @ s.bitangent) <= s.size[1] / 2)
    return bool(q @ q <= s.radius ** 2)


def _light_at(light: Any, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(towards the light (N, 3), distance (N,), E_perp (N, 3)): I / (kc + kl d + kq d^2) with the
    physical kq = 1 alone by default, or the directional light's irradiance."""
    if isinstance(light, PointLight):
        v = np.asarray(light.position, dtype=float) - p
        dist = np.linalg.norm(v, axis=-1)
        att = light.attenuation
        denom = dist * dist if att is None else att.kc + att.kl * dist + att.kq * dist * dist
        return v / dist[:, None], dist, np.asarray(light.intensity, dtype=float) / denom[:, None]
    w = np.broadcast_to(-np.asarray(light.direction, dtype=float), p.shape)
    return w, np.full(p.shape[0], np.inf), np.broadcast_to(np.asarray(light.irradiance, dtype=float), p.shape)


def _lit(scene: Scene, p: np.ndarray, n: np.ndarray, wi: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """True where the segment from p (lifted off the surface) towards a light is unblocked."""
    lift = 1e-9 * (1.0 + np.linalg.norm(p, axis=-1))
    t, _ = nearest_hit(scene, p + lift[:, None] * n, wi, 0.0)
    return t >= dist * (1.0 - 1e-9)


def _closed_form(scene: Scene, s: Shape, p: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radiance (N, 3) towards wo at points p of shape s: sum over the lights of (kd / pi + ks
    lobe) E_perp cos(theta_i) where lit, plus kd E_amb / pi; and whether every light's
    visibility is 1 (False marks a shadow, which the location fit must not straddle)."""
    n = _normal(s, p)
    bsdf = s.bsdf
    kd, ks = np.asarray(bsdf.kd, dtype=float), np.asarray(bsdf.ks, dtype=float)
    L = np.zeros(p.shape)
    all_lit = np.ones(p.shape[0], dtype=bool)
    for light in scene.lights:
        if isinstance(light, AmbientLight):
            L = L + kd * np.asarray(light.irradiance, dtype=float) / math.pi
            continue
        wi, dist, E = _light_at(light, p)
        cos = np.sum(n * wi, axis=-1)
        lit = (cos > 0) & _lit(scene, p, n, wi, dist) if scene.shadows else cos > 0
        all_lit &= lit | (cos <= 0)
        f = kd / math.pi + ks * lobe(bsdf, n, wi, wo)[:, None]
        L = L + np.where(lit[:, None], f * E * np.maximum(cos, 0.0)[:, None], 0.0)
    return L, all_lit


def _unsupported(scene: Scene) -> str | None:
    """Why the check's closed forms do not cover this scene, or None."""
    if scene.is_spectral:
        return "spectral scenes are not covered (the closed form is written per RGB channel)"
    if scene.fog is not None:
        return "fog changes the pixels' radiance; the closed form is the surface's"
    if scene.clamp is not None:
        return "the seed's clamping of the result is not part of the closed form"
    if any(isinstance(s, Mesh) for s in scene.shapes):
        return "the scene holds meshes: the check's own ray tests cover spheres, rectangles and disks"
    other = [light.kind for light in scene.lights if not isinstance(light, (PointLight, DirectionalLight, AmbientLight))]
    if other:
        return f"{', '.join(sorted(set(other)))} lights are not covered (point and directional lights are)"
    return None


# ---- the peak fit --------------------------------------------------------------------------------
def parabola_peak(f: np.ndarray) -> tuple[float, float, tuple[int, int]] | None:
    """Sub-pixel (row, column) of the maximum of a 2-D window, in pixel-centre coordinates of the
    window (pixel (i, j) is centred at (i, j)): the argmax refined by a parabola through it and its
    two neighbours along each axis, offset (f[-1] - f[+1]) / (2 (f[-1] - 2 f[0] + f[+1])). NaN marks
    pixels to leave out. None when the argmax has no usable neighbour on some side (the window's
    edge or a NaN: the peak is not inside the usable part).

    Examples
    --------
    >>> y, x = np.mgrid[0:5, 0:5]
    >>> r, c, _ = parabola_peak(-((y - 2.3) ** 2) - (x - 1.8) ** 2)
    >>> round(r, 12), round(c, 12)
    (2.3, 1.8)
    >>> parabola_peak(np.array([[0.0, 1.0, 2.0], [0.0, 1.0, 3.0], [0.0, 1.0, 2.0]])) is None  # on the edge
    True
    """
    g = np.where(np.isnan(f), -np.inf, f)
    i, j = np.unravel_index(int(np.argmax(g)), g.shape)
    if not (0 < i < g.shape[0] - 1 and 0 < j < g.shape[1] - 1):
        return None
    if not np.all(np.isfinite([g[i - 1, j], g[i + 1, j], g[i, j - 1], g[i, j + 1], g[i, j]])):
        return None

    def offset(a: float, b: float, c: float) -> float:
        den = a - 2.0 * b + c
        return 0.5 * (a - c) / den if den < 0 else 0.0

    return (float(i + offset(g[i - 1, j], g[i, j], g[i + 1, j])), float(j + offset(g[i, j - 1], g[i, j], g[i, j + 1])),
            (int(i), int(j)))


def _parabola_sigma(f: np.ndarray, sd: np.ndarray, ij: tuple[int, int]) -> tuple[float, float]:
    """Standard deviations of :func:`parabola_peak`'s two offsets from independent pixel noise sd
    (first-order propagation through (a - c) / (2 (a - 2 b + c)))."""
    i, j = ij
    out = []
    for (a, b, c), (sa, sb, sc) in (
        ((f[i - 1, j], f[i, j], f[i + 1, j]), (sd[i - 1, j], sd[i, j], sd[i + 1, j])),
        ((f[i, j - 1], f[i, j], f[i, j + 1]), (sd[i, j - 1], sd[i, j], sd[i, j + 1])),
    ):
        D = 2.0 * (a - 2.0 * b + c)
        N = a - c
        if D >= 0:
            out.append(math.inf)
            continue
        da = 1.0 / D - 2.0 * N / D ** 2
        dc = -1.0 / D - 2.0 * N / D ** 2
        db = 4.0 * N / D ** 2
        out.append(math.sqrt((da * sa) ** 2 + (db * sb) ** 2 + (dc * sc) ** 2))
    return out[0], out[1]


# ---- the per-lobe cases --------------------------------------------------------------------------
@dataclasses.dataclass
class _Case:
    """One (shape, light, camera) whose mirror point is visible."""

    shape: Shape
    light_index: int
    camera: Camera
    point: np.ndarray
    normal: np.ndarray
    cos_theta: float
    f_peak: float
    L_truth: np.ndarray
    pixel: tuple[float, float]              # (column, row) of the projected mirror point
    row: dict
    flanks: list = dataclasses.field(default_factory=list)   # (point, L_truth)
    window: tuple[slice, slice] | None = None
    truth_pixels: np.ndarray | None = None   # (h, w, 3) closed-form footprint averages
    truth_peak: tuple[float, float] | None = None


def _mirror(scene: Scene, s: Shape, light: Any, eye: np.ndarray) -> tuple[np.ndarray | None, str, int]:
    if isinstance(light, PointLight):
        kw = {"light": light.position}
    else:
        kw = {"towards_light": -np.asarray(light.direction, dtype=float)}
    if isinstance(s, Sphere):
        got = mirror_point_sphere(s.centre, s.radius, eye, **kw)
        return (None, "no mirror point the eye sees lit", 0) if got is None else (got[0], "", got[1])
    p = mirror_point_plane(s.centre, s.normal, eye, **kw)
    return (None, "the eye or the light is behind the plane", 0) if p is None else (p, "", 0)


def _visible_from(scene: Scene, k: int, eye: np.ndarray, p: np.ndarray) -> bool:
    """The eye ray towards p first meets shape k at p."""
    d = _unit(p - eye)
    t, idx = nearest_hit(scene, eye[None, :], d[None, :])
    return bool(idx[0] == k and abs(t[0] - float(np.linalg.norm(p - eye))) <= 1e-9 * (1.0 + float(np.linalg.norm(p))))


def _surface_path(s: Shape, p0: np.ndarray, tangent: np.ndarray, x: float) -> np.ndarray:
    """The point a distance x (m) from p0 along the surface in the direction ``tangent``: a great
    circle on a sphere, a straight line on a plane."""
    if isinstance(s, Sphere):
        c = np.asarray(s.centre, dtype=float)
        a = x / s.radius
        return c + math.cos(a) * (p0 - c) + math.sin(a) * s.radius * tangent
    return p0 + x * tangent


def _flank_points(scene: Scene, s: Shape, k: int, light: Any, eye: np.ndarray, case: _Case) -> list[np.ndarray]:
    """Points, one each way along two surface tangents (in and across the plane of reflection),
    where the lobe towards the eye has fallen to half its peak (bisection on the distance)."""
    n0 = case.normal
    to_light = _light_at(light, case.point[None, :])[0][0]
    t1 = to_light - float(to_light @ n0) * n0
    t1 = _unit(t1) if float(np.linalg.norm(t1)) > 1e-9 else _unit(np.cross(n0, [1.0, 0.0, 0.0]) + np.cross(n0, [0.0, 1.0, 0.0]))
    t2 = np.cross(n0, t1)
    scale = s.radius if isinstance(s, Sphere) else float(np.linalg.norm(eye - case.point))

    def ratio(p: np.ndarray) -> float:
        n = _normal(s, p[None, :])
        wi = _light_at(light, p[None, :])[0]
        return float(lobe(s.bsdf, n, wi, _unit(eye - p)[None, :])[0]) / case.f_peak

    out = []
    for tangent in (t1, -t1, t2, -t2):
        hi = 1e-3 * scale
        while ratio(_surface_path(s, case.point, tangent, hi)) > 0.5 and hi < 0.5 * scale:
            hi *= 2.0
        if ratio(_surface_path(s, case.point, tangent, hi)) > 0.5:
            continue  # the lobe is too broad to fall to half its peak here
        lo = 0.0
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ratio(_surface_path(s, case.point, tangent, mid)) > 0.5 else (lo, mid)
        p = _surface_path(s, case.point, tangent, 0.5 * (lo + hi))
        wi, dist, _ = _light_at(light, p[None, :])
        n = _normal(s, p[None, :])
        if not (_on_extent(s, p) and _visible_from(scene, k, eye, p) and bool(_lit(scene, p[None, :], n, wi, dist)[0])):
            continue
        out.append(p)
    return out


def _cases(scene: Scene) -> tuple[list[_Case], list[dict]]:
    """The visible mirror points of every lobe, and the rows of the ones skipped (with reasons)."""
    cases, skipped = [], []
    for camera in scene.cameras:
        eye = np.asarray(camera.origin, dtype=float)
        for k, s in enumerate(scene.shapes):
            if s.bsdf.name not in LOBE_NAMES or not any(s.bsdf.ks):
                continue
            for li, light in enumerate(scene.lights):
                if not isinstance(light, (PointLight, DirectionalLight)):
                    continue
                row = {"camera": camera.name, "shape": s.name, "brdf": s.bsdf.name, "light": li,
                       "exponent": getattr(s.bsdf, "exponent", None), "alpha": getattr(s.bsdf, "alpha", None)}
                if getattr(s.bsdf, "fresnel", "none") != "none":
                    skipped.append({**row, "skipped": f"a Fresnel term ({s.bsdf.fresnel}): the closed forms here have F = 1"})
                    continue
                p, why, iterations = _mirror(scene, s, light, eye)
                if p is None:
                    skipped.append({**row, "skipped": why})
                    continue
                row["mirror_point"] = [float(v) for v in p]
                if isinstance(s, Sphere):
                    row["bisection_steps"] = iterations
                col, r, depth = project(camera, p)
                n = _normal(s, p[None, :])[0]
                wi, dist, E = _light_at(light, p[None, :])
                reason = None
                if not _on_extent(s, p):
                    reason = "the mirror point lies off the shape's extent"
                elif depth <= 0 or not (0 <= col < camera.width and 0 <= r < camera.height):
                    reason = "the mirror point lies outside the image"
                elif not _visible_from(scene, k, eye, p):
                    reason = "the mirror point is hidden from the eye"
                elif scene.shadows and not bool(_lit(scene, p[None, :], n[None, :], wi, dist)[0]):
                    reason = "the mirror point is in shadow"
                if reason:
                    skipped.append({**row, "skipped": reason})
                    continue
                cos = float(n @ wi[0])
                f_peak = peak_lobe(s.bsdf, cos)
                wo = _unit(eye - p)[None, :]
                # the mirror light's term from f_peak; every other light's from the general formula
                others = dataclasses.replace(scene, lights=tuple(x for j, x in enumerate(scene.lights) if j != li))
                L_rest, _ = _closed_form(others, s, p[None, :], wo)
                kd, ks = np.asarray(s.bsdf.kd, dtype=float), np.asarray(s.bsdf.ks, dtype=float)
                L_truth = (kd / math.pi + ks * f_peak) * E[0] * cos + L_rest[0]
                # the general formula at the mirror point must give f_peak (n.h = r.v = 1 to rounding)
                row["lobe_formula_vs_f_peak"] = float(lobe(s.bsdf, n[None, :], wi, wo)[0] / f_peak - 1.0)
                row.update(f_peak=f_peak, cos_theta_i=cos, pixel=[col, r], L_truth=[float(v) for v in L_truth])
                case = _Case(s, li, camera, p, n, cos, f_peak, L_truth, (col, r), row)
                for q in _flank_points(scene, s, k, light, eye, case):
                    Lq, _ = _closed_form(scene, s, q[None, :], _unit(eye - q)[None, :])
                    case.flanks.append((q, Lq[0]))
                row["flank_points"] = len(case.flanks)
                cases.append(case)
    return cases, skipped


def _truth_window(scene: Scene, case: _Case) -> str | None:
    """Closed-form footprint averages over the window around the projected mirror point, and their
    fitted peak; the reason when the fit cannot be made. Pixels whose footprint holds anything but
    the lit lobe's shape (its silhouette, an occluder, a shadow boundary) are left out (NaN), in the
    truth and in the images compared with it."""
    cam = case.camera
    c0, r0 = int(math.floor(case.pixel[0])), int(math.floor(case.pixel[1]))
    rows = slice(max(r0 - WINDOW, 0), min(r0 + WINDOW + 1, cam.height))
    cols = slice(max(c0 - WINDOW, 0), min(c0 + WINDOW + 1, cam.width))
    rr, cc = np.mgrid[rows, cols]
    d, w = film_directions(cam, rr.ravel(), cc.ravel(), FOOTPRINT_NODES)
    eye = np.asarray(cam.origin, dtype=float)
    t, idx = nearest_hit(scene, eye[None, :], d.reshape(-1, 3))
    k = scene.shapes.index(case.shape)
    on_shape = np.all((idx == k).reshape(d.shape[:2]), axis=1)
    p = eye + np.where(np.isfinite(t), t, 0.0)[:, None] * d.reshape(-1, 3)
    L, lit = _closed_form(scene, case.shape, p, -d.reshape(-1, 3))
    clean = on_shape & np.all(lit.reshape(d.shape[:2]), axis=1)
    pixels = np.einsum("pnk,n->pk", L.reshape(d.shape[0], -1, 3), w)
    pixels[~clean] = np.nan
    case.window = (rows, cols)
    case.truth_pixels = pixels.reshape(*rr.shape, 3)
    case.row["window_pixels_left_out"] = int(np.sum(~clean))
    fit = parabola_peak(rgb_to_xyz(case.truth_pixels)[..., 1])
    if fit is None:
        return ("the closed form's maximum lies on the edge of the window's usable pixels (a lobe too broad "
                "to locate, or one beside the shape's silhouette or a shadow)")
    case.truth_peak = (fit[0], fit[1])
    return None


def _masked(case: _Case, Y: np.ndarray) -> np.ndarray:
    """An image's window with the pixels the truth leaves out set to NaN."""
    return np.where(np.isnan(case.truth_pixels[..., 1]), np.nan, Y)


# ---- the check -----------------------------------------------------------------------------------
def check_highlights(run: SceneRun) -> list[CheckRecord]:
    """The highlight of every Phong-family lobe: its peak radiance and location (lightlab), its
    flank radiance (lightlab), and its peak radiance and location in the Mitsuba reference.

    Returns the records described in the module docstring; lobes whose mirror point is not visible
    are listed in each record's ``data["skipped"]`` with the reason.
    """
    t_start = time.perf_counter()
    scene = run.scene
    why = _unsupported(scene)
    if why:
        return [CheckRecord.not_evaluated(NAME, why), CheckRecord.not_evaluated(NAME, why, renderer="mitsuba")]
    cases, skipped = _cases(scene)
    if not cases:
        reason = "no Phong-family lobe has a visible mirror point" + (
            f" ({'; '.join(sorted({r['skipped'] for r in skipped}))})" if skipped else "")
        return [CheckRecord.not_evaluated(NAME, reason, data={"skipped": skipped}),
                CheckRecord.not_evaluated(NAME, reason, renderer="mitsuba", data={"skipped": skipped})]
    for case in cases:
        reason = _truth_window(scene, case)
        if reason:
            case.row["location_skipped"] = reason
    t_truth = time.perf_counter() - t_start
    records = _lightlab_radiance(run, cases, skipped)
    records.append(_lightlab_location(run, cases, skipped))
    records += _mitsuba(run, cases, skipped)
    seconds = time.perf_counter() - t_start
    for r in records:
        r.data.setdefault("truth_seconds", t_truth)
        r.data.setdefault("check_seconds", seconds)
    return records


def _lightlab_radiance(run: SceneRun, cases: list[_Case], skipped: list[dict]) -> list[CheckRecord]:
    """lightlab's radiance along the eye rays through the mirror and flank points (its own
    intersection and shading), against the closed form."""
    renderer = run.renderer
    names = [s.name for s in run.subject.shapes]
    peak_err, flank_err, table = [], [], []
    for case in cases:
        eye = np.asarray(case.camera.origin, dtype=float)
        pts = [case.point] + [q for q, _ in case.flanks]
        truths = [case.L_truth] + [L for _, L in case.flanks]
        d = _unit(np.asarray(pts) - eye)
        hits = renderer.intersect(np.broadcast_to(eye, d.shape).copy(), d)
        L = renderer.shade(hits, d, case.camera)
        errs = []
        for i, (p, truth) in enumerate(zip(pts, truths)):
            hit_name = names[hits.shape[i]] if hits.shape[i] >= 0 else None
            rel = float(np.max(np.abs(L[i] - truth) / np.maximum(np.abs(truth), 1e-300)))  # a black channel: 0 / tiny
            errs.append(rel if hit_name == case.shape.name else math.inf)
        peak_err.append(errs[0])
        flank_err.extend(errs[1:])
        case.row.update(L_lightlab=[float(v) for v in L[0]], rel_error=errs[0],
                        flank_max_rel_error=max(errs[1:]) if errs[1:] else None)
        table.append(case.row)
    data = {"lobes": table, "skipped": skipped}
    worst = max(peak_err)
    out = [CheckRecord.judge(
        NAME, worst, RADIANCE_RTOL, metric="max relative error of the radiance at the mirror points", unit="1",
        renderer="lightlab", truth=TRUTH, data=data,
        detail=f"peak radiance of {len(cases)} lobe(s) against (kd/pi + ks f_peak) E cos(theta_i): worst {worst:.1e}")]
    if flank_err:
        worst_f = max(flank_err)
        out.append(CheckRecord.judge(
            NAME, worst_f, RADIANCE_RTOL, metric="max relative error of the radiance where the lobe is half its peak",
            unit="1", renderer="lightlab", truth=TRUTH, data=data,
            detail=f"highlight width: {len(flank_err)} flank point(s) of {len(cases)} lobe(s), worst {worst_f:.1e}"))
    else:
        out.append(CheckRecord.not_evaluated(NAME, "no lobe falls to half its peak on a visible, lit part of its shape",
                                             metric="highlight width (flank radiance)", data=data))
    return out


def _located(cases: list[_Case]) -> list[_Case]:
    return [c for c in cases if c.truth_peak is not None]


def _lightlab_location(run: SceneRun, cases: list[_Case], skipped: list[dict]) -> CheckRecord:
    """The fitted maximum of lightlab's image in each window against the closed form's."""
    located = _located(cases)
    table = [c.row for c in cases]
    if not located:
        return CheckRecord.not_evaluated(NAME, "no lobe's highlight could be located in a clean window",
                                         metric="peak location", data={"lobes": table, "skipped": skipped})
    worst = 0.0
    for case in located:
        rows, cols = case.window
        img = run.image(case.camera)[rows, cols]
        fit = parabola_peak(_masked(case, rgb_to_xyz(img)[..., 1]))
        err = math.inf if fit is None else max(abs(fit[0] - case.truth_peak[0]), abs(fit[1] - case.truth_peak[1]))
        case.row["location_error_px"] = float(err)
        case.row["truth_peak_px"] = [float(cols.start + case.truth_peak[1] + 0.5), float(rows.start + case.truth_peak[0] + 0.5)]
        case.row["mirror_to_peak_px"] = math.hypot(case.row["truth_peak_px"][0] - case.pixel[0],
                                                   case.row["truth_peak_px"][1] - case.pixel[1])
        worst = max(worst, err)
    return CheckRecord.judge(
        NAME, worst, LOCATION_TOL_PX, metric="max distance per axis of the image's highlight maximum from the "
        "closed form's", unit="px", renderer="lightlab", truth=TRUTH, data={"lobes": table, "skipped": skipped},
        detail=f"{len(located)} highlight(s) located by a parabola fit in a {2 * WINDOW + 1}-pixel window: worst "
               f"{worst:.2g} px")


def _mitsuba(run: SceneRun, cases: list[_Case], skipped: list[dict]) -> list[CheckRecord]:
    """The reference's pixel at each mirror point (z-test) and its fitted highlight maximum."""
    table = [c.row for c in cases]
    data = {"lobes": table, "skipped": skipped}
    if not run.with_mitsuba:
        return [CheckRecord.not_evaluated(NAME, run.mitsuba_reason, renderer="mitsuba", metric="peak radiance z"),
                CheckRecord.not_evaluated(NAME, run.mitsuba_reason, renderer="mitsuba", metric="peak location")]

    refs = {}
    try:
        for case in cases:
            if case.camera.name not in refs:
                refs[case.camera.name] = run.reference(case.camera).image
    except Untranslatable as exc:
        reason = f"no Mitsuba counterpart: {exc}"
        return [CheckRecord.not_evaluated(NAME, reason, renderer="mitsuba", metric="peak radiance z"),
                CheckRecord.not_evaluated(NAME, reason, renderer="mitsuba", metric="peak location")]
    scene = run.scene
    eye_cache = {}
    zs, rad_cases = [], []
    for case in cases:
        ref = refs[case.camera.name]
        col, row = int(math.floor(case.pixel[0])), int(math.floor(case.pixel[1]))
        eye = eye_cache.setdefault(case.camera.name, np.asarray(case.camera.origin, dtype=float))
        truth = {}
        for nodes in (FOOTPRINT_NODES, 2 * FOOTPRINT_NODES):
            d, w = film_directions(case.camera, np.array([row]), np.array([col]), nodes)
            d = d.reshape(-1, 3)
            t, idx = nearest_hit(scene, eye[None, :], d)
            if not np.all(idx == scene.shapes.index(case.shape)):
                truth = None
                break
            L, lit = _closed_form(scene, case.shape, eye + t[:, None] * d, -d)
            if not np.all(lit):
                truth = None
                break
            truth[nodes] = w @ L
        if truth is None:
            case.row["mitsuba_skipped"] = "the mirror point's pixel holds an edge or a shadow boundary"
            continue
        truth_xyz = rgb_to_xyz(truth[2 * FOOTPRINT_NODES])
        sd = np.sqrt(np.maximum(ref.var_xyz[row, col], 1e-300) / ref.spp)
        z = np.abs(ref.mean_xyz[row, col] - truth_xyz) / sd
        case.row.update(mitsuba_pixel=[col, row], pixel_truth_xyz=truth_xyz.tolist(),
                        mitsuba_xyz=ref.mean_xyz[row, col].tolist(), mitsuba_sd_xyz=sd.tolist(), z=z.tolist(),
                        quadrature_change=float(np.max(np.abs(truth[FOOTPRINT_NODES] - truth[2 * FOOTPRINT_NODES])
                                                       / np.abs(truth[2 * FOOTPRINT_NODES]))))
        zs.append(float(np.max(z)))
        rad_cases.append(case)
    out = []
    if zs:
        z_crit = z_critical(sidak_alpha(SIGNIFICANCE, 3 * len(zs)))
        out.append(CheckRecord.judge(
            NAME, max(zs), z_crit, metric="max |z| of the reference pixel at the mirror points (XYZ)", unit="z",
            renderer="mitsuba", truth=TRUTH, data=data,
            detail=f"{len(zs)} peak pixel(s) against the closed form's footprint average; Sidak alpha "
                   f"{SIGNIFICANCE} over {3 * len(zs)}: |z| <= {z_crit:.2f}"))
    else:
        out.append(CheckRecord.not_evaluated(NAME, "no mirror point's pixel is free of edges and shadows",
                                             renderer="mitsuba", metric="peak radiance z", data=data))
    located = _located(cases)
    if not located:
        out.append(CheckRecord.not_evaluated(NAME, "no lobe's highlight could be located in a clean window",
                                             renderer="mitsuba", metric="peak location", data=data))
        return out
    z_loc = z_critical(sidak_alpha(SIGNIFICANCE, 2 * len(located)))
    worst_ratio, worst, bound_of_worst, ok = -1.0, 0.0, LOCATION_TOL_PX, True
    for case in located:
        ref = refs[case.camera.name]
        rows, cols = case.window
        Y = _masked(case, ref.mean_xyz[rows, cols, 1])
        sdY = np.sqrt(np.maximum(ref.var_xyz[rows, cols, 1], 0.0) / ref.spp)
        fit = parabola_peak(Y)
        if fit is None:
            err, bound = math.inf, LOCATION_TOL_PX
        else:
            sr, sc = _parabola_sigma(Y, sdY, fit[2])
            er, ec = abs(fit[0] - case.truth_peak[0]), abs(fit[1] - case.truth_peak[1])
            br, bc = LOCATION_TOL_PX + z_loc * sr, LOCATION_TOL_PX + z_loc * sc
            err, bound = (er, br) if er / br >= ec / bc else (ec, bc)
            case.row.update(mitsuba_location_error_px=[float(ec), float(er)], mitsuba_location_sd_px=[float(sc), float(sr)])
        ok &= err <= bound
        if err / bound > worst_ratio:
            worst_ratio, worst, bound_of_worst = err / bound, err, bound
    out.append(CheckRecord.judge(
        NAME, worst, bound_of_worst, passed=ok, unit="px", renderer="mitsuba", truth=TRUTH, data=data,
        metric="distance per axis of the reference's highlight maximum from the closed form's (worst against its bound)",
        detail=f"{len(located)} highlight(s); bound {LOCATION_TOL_PX} px + {z_loc:.2f} sd of the fit (Sidak over "
               f"{2 * len(located)} axes)"))
    return out
