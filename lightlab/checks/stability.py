"""
Numerical stability suite
=========================

lightlab's float64 formulas at the edges of their domains (huge exponents, grazing angles, tiny
and huge distances, intensities near the ends of the floating-point range), each compared against
an independent high-precision truth (mpmath at 50 significant digits, or a closed form evaluated
at that precision), and -- where Mitsuba 3 has the quantity -- against Mitsuba's float32 value.

Every case is one dict (:func:`run_stability`)::

    {"group", "name", "quantity", "lightlab", "truth", "mitsuba", "lightlab_rel_error",
     "mitsuba_rel_error", "tolerance", "verdict", "overflow", "finding", "extra"}

- ``lightlab_rel_error`` is ``|lightlab - truth| / |truth|`` (``|lightlab - truth|`` where the
  truth is 0); ``verdict`` is ``"ok"`` when it is at most ``tolerance`` and lightlab's value is
  finite, ``"fail"`` otherwise. Mitsuba-only cases (accumulation, huge planes) have the verdict
  ``"data"``: what Mitsuba does there is a finding, not pass/fail.
- ``overflow`` is true where the true value lies beyond the largest float64 (lightlab then returns
  the largest float, by contract: never Inf, never a silent 0); ``finding`` says what was seen,
  with the threshold where a Mitsuba effect starts.
- Every number is a finite float (the results document's one rule, :mod:`lightlab.results`): a
  truth beyond float64 is written as its nearest float64, ``0.0`` below the smallest subnormal
  (``extra["truth_underflow"]``) or the largest float 1.7976931348623157e308 above the largest
  (``extra["truth_overflow"]``, and ``overflow``), with its decimal exponent ``extra["truth_log10"]``
  (``log10 |truth|`` from mpmath) and ``extra["truth_mantissa"]`` / ``extra["truth_exponent"]``
  (``truth = mantissa 10^exponent``, 1 <= |mantissa| < 10); an infinite ``tolerance`` (no bound:
  the verdict is an exact comparison, stated in ``finding``) is ``null``; a renderer's value that
  is not finite (Mitsuba's float32 overflow) is ``null`` with its error, and
  ``extra["mitsuba_overflow"]`` (or ``"mitsuba_nan"``, ``"lightlab_overflow"``, ``"lightlab_nan"``)
  says what it was. A relative error beyond float64 (of finite values) is capped at the largest
  float. The result is JSON-ready.

Groups: ``exponents`` (pow of a cosine near 1, Blinn-Phong normalisations up to m = 1e300,
Beckmann D and G1, GGX D, Lambda and G1, the Fresnel terms), ``geometry`` (grazing and degenerate directions for every BRDF, tiny normals,
point lights at 1e-8 and 1e8 m, the spot cutoff, disk lights of radius -> 0 and -> infinity),
``magnitudes`` (intensities 1e-30, 1e30, a denormal, overflow), ``accumulation`` (Mitsuba's
float32 film at up to 1M samples in one pass), ``huge_planes`` (float32 hit points on a
1e4 m rectangle seen at grazing angles) and ``float32`` (:func:`float32_cases`).

The ``float32`` group runs the same kinds of quantities in lightlab's own float32 mode
(``dtype=np.float32`` of the renderer, the BRDFs, lights and the energy engine): ``lightlab`` is
the float32 value and ``extra["float64"]`` / ``extra["float64_rel_error"]`` the float64 one, both
against the mpmath truth; ``verdict`` is ``"ok"`` within a stated float32 tolerance (a few to 64
float32 ulps, :data:`TOL32_ROUNDING`, :data:`TOL32_BRDF`, :data:`TOL32_ALBEDO`, or
:data:`TOL32_IMAGE` for whole images against float64), ``"data"`` where the case shows a loss:
pow of a cosine rounded to float32 (1 - cos = 1e-6, 1e-9), the cosine law on a tilted plane at
grazing angles (and the cosine below which it errs by 1 %), normals below float32's smallest
normal, albedo at 89.9 degrees. ``overflow`` there means outside float32's range (above: capped at
its largest float; below its smallest subnormal: 0; ``extra["range"]``).

Mitsuba cases beside the thresholds above (each Mitsuba value is data, with the threshold where
its effect starts; every Mitsuba scene is built and measured by :mod:`lightlab.mitsuba_bridge.meters`
and :func:`lightlab.mitsuba_bridge.render.render_image`, from plain numbers, and judged here): vertex
normals of length 1 .. 0 on a one-triangle ``mi.Mesh``, a ``spot`` at
and just inside (and outside) its cutoff against :class:`~lightlab.physics.lights.MitsubaProfile`, ``disk``
area lights of radius 1e-20 .. 1e20 against the closed form, and a Lambert plane under a
``directional`` light at grazing cosines down to 1e-8 (axis-aligned and tilted).

A report of given scenes runs only the cases of their features: :func:`scene_features` reads
them from the scenes (BRDF families, light kinds, meshes, Mitsuba images, far geometry, fog),
:data:`FEATURE_CASES` maps each feature to named case sets (:data:`CASE_SETS`, which together are
the full suite), and ``run_stability(features=...)`` runs those sets and says which feature selected
each (the result's ``selection``; each case's ``extra["case_set"]``).

Public names: :func:`run_stability`, :func:`lightlab_cases`, :func:`float32_cases`,
:func:`mitsuba_cases`, :func:`summary_lines`, :func:`rel_error`, :data:`MP_DIGITS`, :data:`EPS`,
:data:`EPS32` and the float32 tolerances; the selection: :func:`scene_features`,
:data:`FEATURE_CASES`, :data:`CASE_SETS`, :class:`CaseSet`, :func:`brdf_feature`,
:data:`FAR_GEOMETRY_M`.

References
----------
- F. Giesen, "Derivation of Phong and Blinn-Phong BRDF normalization factors", 2009.
- B. Walter et al., "Microfacet models for refraction through rough surfaces", EGSR 2007.
- E. Heitz, "Understanding the Masking-Shadowing Function in Microfacet-Based BRDFs", JCGT 3(2), 2014
  (GGX Lambda, separable and height-correlated G2).
- C. Schlick, "An inexpensive BRDF model for physically-based rendering", CGF 13(3), 1994; the exact
  conductor Fresnel term as pbrt-v4's FrComplex (complex arithmetic).
- N. J. Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., SIAM 2002 (ulp
  error bounds, conditioning).
- IEEE 754-2008 (binary32: largest 3.4e38, smallest normal 1.18e-38; binary64: 1.8e308, 2.2e-308).
- F. Johansson et al., mpmath (https://mpmath.org).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
from typing import Any, Callable

import mpmath
import numpy as np

from lightlab.checks.energy.engine import directional_albedo
from lightlab.execution import Session, Unit
from lightlab.mitsuba_bridge.cpu import cpu_features
from lightlab.mitsuba_bridge.render import PASS_SPP, render_image
from lightlab.physics.brdfs import BRDFS, make_brdf
from lightlab.physics.brdfs.base import pow_cosine
from lightlab.physics.brdfs.beckmann import beckmann_D, smith_g1_walter
from lightlab.physics.brdfs.blinn_phong import normalisation_exact, normalisation_rtr
from lightlab.physics.brdfs.fresnel import fresnel_conductor, fresnel_schlick
from lightlab.physics.brdfs.ggx import ggx_D, smith_g1_ggx, smith_lambda_ggx
from lightlab.physics.brdfs.user import UserBRDF
from lightlab.physics.illumination import phong_illumination
from lightlab.physics.lights import AmbientLight, DirectionalLight, MitsubaProfile, PointLight, SpotLight
from lightlab.physics.radiometry import irradiance_disk, irradiance_point
from lightlab.physics.arrays import FLOAT64_MAX
from lightlab.mitsuba_bridge import meters
from lightlab.render.renderer import Renderer
from lightlab.scene.loader import load_scene
from lightlab.scene.schema import AreaLight, Disk, Mesh, Rectangle, Sphere

__all__ = [
    "MP_DIGITS",
    "EPS",
    "TOL_ULP",
    "EXPONENTS",
    "ACCUMULATION_SPP",
    "DISK_NAN_RADIUS",
    "EPS32",
    "TOL32_ROUNDING",
    "TOL32_BRDF",
    "TOL32_ALBEDO",
    "TOL32_IMAGE",
    "rel_error",
    "lightlab_cases",
    "float32_cases",
    "mitsuba_cases",
    "run_stability",
    "summary_lines",
    "CaseSet",
    "CASE_SETS",
    "FEATURE_CASES",
    "FAR_GEOMETRY_M",
    "brdf_feature",
    "scene_features",
]

MP_DIGITS = 50
"""mpmath working precision (significant decimal digits) of every truth."""

EPS = float(np.finfo(float).eps)
"""float64 machine epsilon, 2.2e-16."""

TOL_ULP = 16 * EPS
"""Tolerance of a well-conditioned formula of a few operations: 16 ulp (3.6e-15). Each rounding
contributes at most eps/2; a dozen operations (log1p, exp, sqrt, divisions) with condition number
about 1 stay below 16 ulp (Higham 2002, ch. 3)."""

TOL_EXP = 64 * EPS
"""exp(m log1p(-t)) and exp(-tan^2/alpha^2): the exponent's relative rounding error (a few ulp)
becomes an absolute error of |exponent| * eps in the result's log, so the relative error is about
(1 + |exponent|) * eps; the cases keep |exponent| < 30, hence 64 ulp (1.4e-14)."""

EXPONENTS = (0.0, 1e-3, 1.0, 1e3, 1e5, 1e6, 1e8)
"""Lobe exponents m of the exponent cases."""

ACCUMULATION_SPP = (65536, 262144, 1048576)
"""Samples per pixel of the float32 film accumulation cases (one pass vs passes of 4096)."""

_F32_MAX = float(np.finfo(np.float32).max)
_F32_TINY = float(np.finfo(np.float32).tiny)
_F64_MAX = float(np.finfo(float).max)
_F64_TINY = float(np.finfo(float).tiny)
_DENORM_MIN = 5e-324


def _mp(x: Any) -> Any:
    """A float64 as an exact mpmath number."""
    return mpmath.mpf(float(x))


def rel_error(value: Any, truth: Any) -> float:
    """Relative error ``|value - truth| / |truth|`` (absolute where truth = 0), evaluated in mpmath.

    Non-finite values give ``inf``.

    Examples
    --------
    >>> rel_error(1.0 + 2**-52, 1.0) == 2**-52
    True
    >>> rel_error(1e-320, 0.0) == 1e-320
    True
    >>> rel_error(0.0, mpmath.mpf("1e-400"))  # a truth below the smallest subnormal
    0.0
    >>> rel_error(float("nan"), 1.0)
    inf
    """
    if value is None:
        return math.inf
    v = float(value)
    if not math.isfinite(v):
        return math.inf
    with mpmath.workdps(MP_DIGITS):
        t = truth if isinstance(truth, mpmath.mpf) else _mp(truth)
        if v == 0.0 and abs(t) < mpmath.mpf(2) ** -1075:
            return 0.0  # the truth underflows float64: 0 is its correctly rounded value
        d = abs(_mp(v) - t)
        return float(d / abs(t)) if t != 0 else float(d)


def _json_number(x: Any) -> float | None:
    """A finite float for JSON: an mpmath number beyond float64 as its nearest float64 (0.0 below
    the smallest subnormal, +-1.7976931348623157e308 above the largest), a float's +-inf capped at
    +-1.7976931348623157e308, NaN as None (no such value: the caller says what it was).

    Examples
    --------
    >>> _json_number(mpmath.mpf("1e400")), _json_number(mpmath.mpf("-1e-400")), _json_number(float("-inf"))
    (1.7976931348623157e+308, -0.0, -1.7976931348623157e+308)
    >>> _json_number(float("nan")) is None
    True
    """
    if x is None:
        return None
    f = float(x)
    if math.isnan(f):
        return None
    if math.isinf(f):
        return math.copysign(FLOAT64_MAX, f)
    return f


def _beyond_float64(x: Any) -> dict:
    """``extra`` entries of a truth beyond float64 (an mpmath number that rounds to 0 or to inf):
    ``truth_overflow`` or ``truth_underflow``, ``truth_log10`` (log10 |x|) and ``truth_mantissa`` /
    ``truth_exponent`` (x = mantissa 10^exponent); ``{}`` for a truth float64 holds.

    Examples
    --------
    >>> _beyond_float64(mpmath.mpf("1.5e316"))
    {'truth_overflow': True, 'truth_log10': 316.1760912590557, 'truth_mantissa': 1.5, 'truth_exponent': 316}
    >>> _beyond_float64(mpmath.mpf(2.0)), _beyond_float64(1e-320)
    ({}, {})
    """
    if not isinstance(x, mpmath.mpf) or x == 0 or not mpmath.isfinite(x):
        return {}
    f = float(x)
    if f != 0.0 and math.isfinite(f):
        return {}
    with mpmath.workdps(MP_DIGITS):
        lg = mpmath.log10(abs(x))
        e = int(mpmath.floor(lg))
        m = x / mpmath.power(10, e)
        if abs(m) >= 10:  # log10 rounded up to the next integer
            e, m = e + 1, m / 10
        elif abs(m) < 1:
            e, m = e - 1, m * 10
        return {("truth_underflow" if f == 0.0 else "truth_overflow"): True, "truth_log10": float(lg),
                "truth_mantissa": float(m), "truth_exponent": e}


def _non_finite(who: str, x: Any) -> dict:
    """``extra`` flag of a renderer's value that is not finite (written as null): ``{who}_overflow``
    (+-inf) or ``{who}_nan``; ``{}`` for None or a finite value."""
    if x is None or math.isfinite(float(x)):
        return {}
    return {f"{who}_nan" if math.isnan(float(x)) else f"{who}_overflow": True}


def _case(group: str, name: str, quantity: str, lightlab: Any, truth: Any, tolerance: float,
          mitsuba: Any = None, overflow: bool = False, finding: str = "", verdict: str | None = None,
          extra: dict | None = None) -> dict:
    """One case dict (JSON-ready: finite numbers or null, see the module docstring)."""
    ll = None if lightlab is None else float(lightlab)
    ms = None if mitsuba is None else float(mitsuba)
    err = None if ll is None else rel_error(ll, truth)
    m_err = None if ms is None else rel_error(ms, truth)
    if verdict is None:
        verdict = "ok" if (ll is not None and math.isfinite(ll) and err <= tolerance) else "fail"
    more = dict(extra or {})
    beyond = _beyond_float64(truth)
    more.update(beyond)
    flags = {**_non_finite("lightlab", ll), **_non_finite("mitsuba", ms)}
    more.update(flags)
    for key, what in (("mitsuba_overflow", "mitsuba's value is inf (written as null)"),
                      ("mitsuba_nan", "mitsuba's value is NaN (written as null)"),
                      ("lightlab_overflow", "lightlab's value is inf (written as null)"),
                      ("lightlab_nan", "lightlab's value is NaN (written as null)")):
        if key in flags and key not in finding:  # the finding states it, or is told here
            finding = f"{finding}; {what}" if finding else what

    def value(v: float | None) -> float | None:
        return v if v is None or math.isfinite(v) else None  # not finite: null, flagged in extra

    def error(v: float | None, e: float | None) -> float | None:
        # the error of a non-finite value is no number; a finite value's error beyond float64 is capped
        return None if e is None or value(v) is None else _json_number(e)

    tol = float(tolerance)
    return {
        "group": group, "name": name, "quantity": quantity,
        "lightlab": value(ll), "truth": _json_number(truth), "mitsuba": value(ms),
        "lightlab_rel_error": error(ll, err), "mitsuba_rel_error": error(ms, m_err),
        "tolerance": None if math.isinf(tol) else tol,  # inf: no bound (an exact comparison decides)
        "verdict": verdict, "overflow": bool(overflow or beyond.get("truth_overflow")), "finding": finding,
        "extra": more,
    }


# -- mpmath truths ------------------------------------------------------------------------------
def truth_pow_cosine(t: float, m: float) -> Any:
    """(1 - t)^m in mpmath for the float t (exactly), m = 0 giving 1 where t < 1.

    Examples
    --------
    >>> float(truth_pow_cosine(1e-12, 1e8))
    0.999900004999833
    """
    with mpmath.workdps(MP_DIGITS):
        c = 1 - _mp(t)
        if c <= 0:
            return mpmath.mpf(0)
        return c ** _mp(m)


def truth_normalisation_exact(m: float) -> Any:
    """(m+2)(m+4) / (8 pi (2^(-m/2) + m)) in mpmath (no overflow: mpmath exponents are unbounded).

    Examples
    --------
    >>> float(truth_normalisation_exact(0.0) * mpmath.pi)
    1.0
    """
    with mpmath.workdps(MP_DIGITS):
        M = _mp(m)
        return (M + 2) * (M + 4) / (8 * mpmath.pi * (mpmath.power(2, -M / 2) + M))


def truth_normalisation_rtr(m: float) -> Any:
    """(m + 8) / (8 pi) in mpmath."""
    with mpmath.workdps(MP_DIGITS):
        return (_mp(m) + 8) / (8 * mpmath.pi)


def truth_beckmann_D(tan2: float, alpha: float) -> Any:
    """exp(-tan^2/alpha^2) / (pi alpha^2 cos^4), cos^2 = 1 / (1 + tan^2), in mpmath."""
    with mpmath.workdps(MP_DIGITS):
        return _beckmann_D_mp(_mp(tan2), _mp(alpha))


def truth_g1_walter(c: float, alpha: float) -> Any:
    """Walter's rational G1 in mpmath, a = c / (alpha sqrt(1 - c^2))."""
    with mpmath.workdps(MP_DIGITS):
        C = _mp(c)
        return mpmath.mpf(0) if C <= 0 else _g1_mp(C, _mp(alpha))


def truth_brdf(brdf: Any, wi: Any, wo: Any) -> Any:
    """The grey value f(wi, wo) of a built-in BRDF in mpmath, from the float inputs (normalised in
    mpmath): 0 unless both directions are strictly above the horizon."""
    with mpmath.workdps(MP_DIGITS):
        a = [_mp(c) for c in wi]
        b = [_mp(c) for c in wo]
        na, nb = mpmath.sqrt(sum(c * c for c in a)), mpmath.sqrt(sum(c * c for c in b))
        a = [c / na for c in a]
        b = [c / nb for c in b]
        if a[2] <= 0 or b[2] <= 0:
            return mpmath.mpf(0)
        kd, ks = _mp(brdf.kd[1]), _mp(brdf.ks[1])
        f = kd / mpmath.pi
        name = brdf.name
        if name == "lambert":
            return f
        if name in ("phong", "modified-phong"):
            m = _mp(brdf.exponent)
            cos = -a[0] * b[0] - a[1] * b[1] + a[2] * b[2]
            lobe = (cos**m if m != 0 else mpmath.mpf(1)) if cos > 0 else mpmath.mpf(0)
            C = (m + 2) / (2 * mpmath.pi) if name == "modified-phong" else 1
            return f + ks * C * lobe
        s = [x + y for x, y in zip(a, b)]
        ns = mpmath.sqrt(sum(c * c for c in s))
        if name in ("blinn-phong", "normalized-blinn-phong", "blinn-phong-exact"):
            m = _mp(brdf.exponent)
            cos_h = s[2] / ns
            lobe = cos_h**m if m != 0 else mpmath.mpf(1)
            C = {"blinn-phong": 1, "normalized-blinn-phong": truth_normalisation_rtr(brdf.exponent),
                 "blinn-phong-exact": truth_normalisation_exact(brdf.exponent)}[name]
            return f + ks * C * lobe
        if name in ("beckmann", "ggx"):
            al = _mp(brdf.alpha)
            tan2 = (s[0] ** 2 + s[1] ** 2) / s[2] ** 2
            F = _fresnel_mp(brdf, sum(x * y for x, y in zip(a, s)) / ns)  # at wi.h
            if name == "beckmann":
                D = _beckmann_D_mp(tan2, al)
                G = _g1_mp(a[2], al) * _g1_mp(b[2], al)
            else:
                D = _ggx_D_mp(tan2, al)
                li, lo = _lambda_ggx_mp(a[2], al), _lambda_ggx_mp(b[2], al)
                G = 1 / ((1 + li) * (1 + lo)) if brdf.masking == "separable" else 1 / (1 + li + lo)
            return f + ks * F * D * G / (4 * a[2] * b[2])
        raise ValueError(f"no mpmath truth for BRDF {name!r}")


def _beckmann_D_mp(tan2: Any, a: Any) -> Any:
    cos2 = 1 / (1 + tan2)
    return mpmath.exp(-tan2 / a**2) / (mpmath.pi * a**2 * cos2**2)


def _g1_mp(C: Any, al: Any) -> Any:
    s = mpmath.sqrt(1 - C * C)
    if C >= mpmath.mpf(1.6) * al * s:
        return mpmath.mpf(1)
    a = C / (al * s)
    return (mpmath.mpf(3.535) * a + mpmath.mpf(2.181) * a**2) / (1 + mpmath.mpf(2.276) * a + mpmath.mpf(2.577) * a**2)


def truth_ggx_D(cos2: float, sin2: float, alpha: float) -> Any:
    """GGX D = alpha^2 / (pi cos^4 (alpha^2 + tan^2)^2) in mpmath (Walter 2007, eq. 33) at the half
    vector whose tan^2 is sin2 / cos2 (the float inputs, exactly)."""
    with mpmath.workdps(MP_DIGITS):
        return _ggx_D_mp(_mp(sin2) / _mp(cos2), _mp(alpha))


def truth_lambda_ggx(c: float, alpha: float) -> Any:
    """GGX Smith Lambda = (-1 + sqrt(1 + alpha^2 tan^2)) / 2 in mpmath (Heitz 2014)."""
    with mpmath.workdps(MP_DIGITS):
        return _lambda_ggx_mp(_mp(c), _mp(alpha))


def truth_fresnel_conductor(c: float, eta: float, k: float) -> Any:
    """Unpolarised conductor Fresnel reflectance in mpmath's complex arithmetic, as pbrt-v4's FrComplex:
    n = eta + i k, cos_t = sqrt(1 - sin^2 / n^2), r_par = (n c - cos_t) / (n c + cos_t),
    r_perp = (c - n cos_t) / (c + n cos_t), F = (|r_par|^2 + |r_perp|^2) / 2."""
    with mpmath.workdps(MP_DIGITS):
        return _conductor_mp(_mp(c), _mp(eta), _mp(k))


def _ggx_D_mp(tan2: Any, a: Any) -> Any:
    cos2 = 1 / (1 + tan2)
    return a**2 / (mpmath.pi * cos2**2 * (a**2 + tan2) ** 2)


def _lambda_ggx_mp(C: Any, a: Any) -> Any:
    if C <= 0:
        return mpmath.inf
    return (-1 + mpmath.sqrt(1 + a**2 * (1 - C * C) / (C * C))) / 2


def _conductor_mp(C: Any, eta: Any, k: Any) -> Any:
    n = mpmath.mpc(eta, k)
    cos_t = mpmath.sqrt(1 - (1 - C * C) / n**2)
    r_par = (n * C - cos_t) / (n * C + cos_t)
    r_perp = (C - n * cos_t) / (C + n * cos_t)
    return (abs(r_par) ** 2 + abs(r_perp) ** 2) / 2


def _fresnel_mp(brdf: Any, C: Any) -> Any:
    """F (channel G) of a microfacet BRDF at wi.h = C, in mpmath."""
    if brdf.fresnel == "schlick":
        f0 = _mp(brdf.f0[1])
        return f0 + (1 - f0) * (1 - C) ** 5
    if brdf.fresnel == "conductor":
        return _conductor_mp(C, _mp(brdf.eta[1]), _mp(brdf.k[1]))
    return mpmath.mpf(1)


def truth_inverse_square(I: float, light: Any, x: Any) -> Any:
    """I / d^2 in mpmath, d from the float coordinates."""
    with mpmath.workdps(MP_DIGITS):
        d2 = sum((_mp(p) - _mp(q)) ** 2 for p, q in zip(light, x))
        return _mp(I) / d2


def truth_disk_on_axis(Le: float, h: float, R: float) -> Any:
    """pi Le R^2 / (h^2 + R^2): a disk of radius R seen on its axis at height h, in mpmath."""
    with mpmath.workdps(MP_DIGITS):
        return mpmath.pi * _mp(Le) * _mp(R) ** 2 / (_mp(h) ** 2 + _mp(R) ** 2)


# -- lightlab cases -----------------------------------------------------------------------------
def _direction_at(t: float) -> tuple[float, float, float]:
    """A float unit-ish direction (sin theta, 0, cos theta) with 1 - cos theta ~ t."""
    s = math.sqrt(t * (2.0 - t))
    return (s, 0.0, math.sqrt(max(1.0 - s * s, 0.0)) if t > 1e-8 else 1.0 - t)


def _exponent_cases() -> list[dict]:
    """The ``exponents`` group: the Phong family's lobes and normalisations, Beckmann's D and G1, GGX's
    D, Lambda and G1, the Fresnel terms."""
    return _phong_exponent_cases() + _beckmann_cases() + _ggx_cases() + _fresnel_cases()


def _phong_exponent_cases() -> list[dict]:
    """pow of a cosine near 1, Phong and Blinn-Phong lobes via eval at m = 0 .. 1e8, the Blinn-Phong
    normalisations up to m = 1e300 (group ``exponents``)."""
    out = []
    g = "exponents"
    for m in EXPONENTS:
        for label, t in (("peak", 0.0), ("1-cos=1e-12", 1e-12)):
            v = float(pow_cosine(np.array(t), m))
            out.append(_case(g, f"pow_cosine m={m:g} {label}", "cos^m from 1 - cos", v, truth_pow_cosine(t, m),
                             TOL_EXP))
        # Blinn-Phong through eval: wi = wo = (sin, 0, cos), so h = wi and 1 - n.h = 1 - cos
        w = _direction_at(1e-12)
        v = float(make_brdf("blinn-phong", kd=0.0, ks=1.0, exponent=m).eval_grey(w, w))
        out.append(_case(g, f"blinn-phong m={m:g} 1-cos(h)=1e-12", "(n.h)^m via eval", v,
                         truth_brdf(make_brdf("blinn-phong", kd=0.0, ks=1.0, exponent=m), w, w), TOL_EXP))
        # Phong: wi on the normal (r = n), wo 1e-12 off it; the float wo is unit only to an ulp, so
        # 1 - r.wo carries an absolute error ~eps that m amplifies: tolerance (1 + m) 16 eps
        wo = _direction_at(1e-12)
        brdf = make_brdf("phong", kd=0.0, ks=1.0, exponent=m)
        v = float(brdf.eval_grey((0.0, 0.0, 1.0), wo))
        out.append(_case(g, f"phong m={m:g} 1-cos(r)=1e-12", "(r.wo)^m via eval", v,
                         truth_brdf(brdf, (0.0, 0.0, 1.0), wo), max(TOL_EXP, (1.0 + m) * 16 * EPS)))
    for m in (1e3, 1e8, 1e15, 1e300):
        out.append(_case(g, f"normalisation_rtr m={m:g}", "(m+8)/(8 pi)", normalisation_rtr(m),
                         truth_normalisation_rtr(m), TOL_ULP))
        out.append(_case(g, f"normalisation_exact m={m:g}", "(m+2)(m+4)/(8 pi (2^(-m/2)+m))",
                         normalisation_exact(m), truth_normalisation_exact(m), TOL_ULP,
                         finding="2^(-m/2) underflows to 0 harmlessly; no overflow of (m+2)(m+4)" if m > 1e150 else ""))
    return out


def _beckmann_cases() -> list[dict]:
    """Beckmann D near its peak, in its tail and at a grazing half vector, and Walter's G1, for
    alpha = 1e-4 .. 1 (group ``exponents``)."""
    out = []
    g = "exponents"
    for alpha in (1e-4, 1e-3, 1.0):
        for label, x in (("near peak tan=alpha/2", 0.25), ("tail tan^2=20 alpha^2", 20.0)):
            tan2 = x * alpha * alpha
            v = float(beckmann_D(np.array(tan2), np.array(1.0 / (1.0 + tan2)), alpha))
            out.append(_case(g, f"beckmann D alpha={alpha:g} {label}", "Beckmann D(h)", v,
                             truth_beckmann_D(tan2, alpha), TOL_EXP))
        # grazing half vector: cos theta_h = 1e-8, tan^2 = 1e16: exp(-1e16 / alpha^2) underflows
        c = 1e-8
        tan2 = (1.0 - c * c) / (c * c)
        v = float(beckmann_D(np.array(tan2), np.array(c * c), alpha))
        tr = truth_beckmann_D(tan2, alpha)
        out.append(_case(g, f"beckmann D alpha={alpha:g} cos(h)=1e-8", "Beckmann D(h)", v, tr, TOL_ULP,
                         finding=f"true value {mpmath.nstr(tr, 3)} underflows float64: 0 is the correctly rounded result"))
        for cl in (0.5, 1e-8):
            v = float(smith_g1_walter(np.array(cl), alpha))
            out.append(_case(g, f"smith G1 alpha={alpha:g} cos={cl:g}", "Walter G1", v, truth_g1_walter(cl, alpha),
                             TOL_ULP))
    return out


def _ggx_cases() -> list[dict]:
    """GGX D at and near its peak, in its tail and at a grazing half vector, Lambda and G1 at grazing and
    at small alpha tan theta, and f at the mirror direction, for alpha = 1e-4 .. 1 (group ``exponents``)."""
    out = []
    g = "exponents"
    for alpha in (1e-4, 1e-3, 1.0):
        for label, x in (("peak", 0.0), ("near peak tan=alpha/2", 0.25), ("tail tan^2=20 alpha^2", 20.0)):
            tan2 = x * alpha * alpha
            # cos^2 = 1 / (1 + tan^2), sin^2 = tan^2 / (1 + tan^2): the floats lightlab is handed
            cos2, sin2 = 1.0 / (1.0 + tan2), tan2 / (1.0 + tan2)
            v = float(ggx_D(np.array(cos2), np.array(sin2), alpha))
            out.append(_case(g, f"ggx D alpha={alpha:g} {label}", "GGX D(h)", v, truth_ggx_D(cos2, sin2, alpha), TOL_ULP))
        # a grazing half vector: D -> alpha^2 / pi, finite (a heavy tail, unlike Beckmann's)
        c = 1e-8
        v = float(ggx_D(np.array(c * c), np.array(1.0 - c * c), alpha))
        out.append(_case(g, f"ggx D alpha={alpha:g} cos(h)=1e-8", "GGX D(h)", v, truth_ggx_D(c * c, 1.0 - c * c, alpha),
                         TOL_ULP,
                         finding="alpha cos^2 + sin^2 / alpha: no tan^2 = 1e16 and no cos^4 = 1e-32 formed"))
        for cl in (0.5, 1e-4, 1e-8):
            lam = float(smith_lambda_ggx(np.array(cl), alpha))
            tr = truth_lambda_ggx(cl, alpha)
            x2 = alpha * alpha * (1.0 - cl * cl) / (cl * cl)
            naive = (-1.0 + math.sqrt(1.0 + x2)) / 2.0
            err = rel_error(naive, tr)
            note = (f"alpha^2 tan^2 = {x2:.2g}: the textbook (-1 + sqrt(1 + alpha^2 tan^2)) / 2 errs by {err:.2g} "
                    "here; lightlab's alpha^2 sin^2 / (2 c (c + q)) has no cancellation") if err > TOL_ULP else ""
            out.append(_case(g, f"ggx Lambda alpha={alpha:g} cos={cl:g}", "GGX Smith Lambda", lam, tr, TOL_ULP,
                             finding=note))
            with mpmath.workdps(MP_DIGITS):
                g1 = 1 / (1 + tr)
            out.append(_case(g, f"ggx G1 alpha={alpha:g} cos={cl:g}", "GGX Smith G1 = 1 / (1 + Lambda)",
                             float(smith_g1_ggx(np.array(cl), alpha)), g1, TOL_ULP))
        # f at the mirror direction (h = n exactly: D at its peak 1 / (pi alpha^2)), both maskings
        wi, wo = (0.6, 0.0, 0.8), (-0.6, 0.0, 0.8)
        for masking in ("separable", "height-correlated"):
            brdf = make_brdf("ggx", kd=0.0, ks=1.0, alpha=alpha, masking=masking)
            out.append(_case(g, f"ggx {masking} alpha={alpha:g} mirror theta=36.87deg", "f (1/sr) via eval",
                             float(brdf.eval_grey(wi, wo)), truth_brdf(brdf, wi, wo), TOL_GEOMETRY))
    return out


FRESNEL_CONDUCTORS = ((0.2, 3.0, "gold-like"), (0.05, 4.0, "silver-like"), (1.5, 0.0, "dielectric eta=1.5"))
"""(eta, k, label) of the conductor Fresnel cases (one channel each)."""


def _fresnel_cases() -> list[dict]:
    """The conductor and Schlick Fresnel terms at normal, oblique and grazing incidence on the microfacet
    (cos = wi.h = 1 .. 1e-8), against pbrt-v4's complex FrComplex in mpmath (group ``exponents``)."""
    out = []
    g = "exponents"
    for eta, k, label in FRESNEL_CONDUCTORS:
        for c in (1.0, 0.5, 1e-4, 1e-8):
            v = float(fresnel_conductor(np.array(c), eta, k))
            out.append(_case(g, f"fresnel conductor {label} cos={c:g}", "exact conductor Fresnel F (unpolarised)", v,
                             truth_fresnel_conductor(c, eta, k), TOL_ULP,
                             finding="Moeller's real form as sums of squares: no cancellation" if c == 1e-8 else ""))
    for c in (1.0, 0.5, 1e-8):
        with mpmath.workdps(MP_DIGITS):
            tr = _mp(0.04) + (1 - _mp(0.04)) * (1 - _mp(c)) ** 5
        out.append(_case(g, f"fresnel schlick f0=0.04 cos={c:g}", "Schlick F = f0 + (1 - f0)(1 - cos)^5",
                         float(fresnel_schlick(np.array(c), 0.04)), tr, TOL_ULP))
    return out


_GRAZING_BRDFS = (
    ("lambert", {"kd": 0.5}),
    ("phong", {"kd": 0.2, "ks": 0.5, "exponent": 100.0}),
    ("modified-phong", {"kd": 0.2, "ks": 0.5, "exponent": 100.0}),
    ("blinn-phong", {"kd": 0.2, "ks": 0.5, "exponent": 100.0}),
    ("normalized-blinn-phong", {"kd": 0.2, "ks": 0.5, "exponent": 100.0}),
    ("blinn-phong-exact", {"kd": 0.2, "ks": 0.5, "exponent": 100.0}),
    ("beckmann", {"kd": 0.2, "ks": 0.5, "alpha": 0.3}),
    ("ggx", {"kd": 0.2, "ks": 0.5, "alpha": 0.3, "masking": "height-correlated", "fresnel": "conductor", "eta": 0.2,
             "k": 3.0}),
)

TOL_GEOMETRY = 1e-12
"""BRDFs at grazing and mirror configurations: the float inputs are unit only to an ulp and the
lobe exponent (m = 100) amplifies that by m (1e-14); Beckmann's G1 at cos = 1e-8 has relative
conditioning ~1 but D divides by cos^4 of a half vector built from rounded sums: 1e-12 leaves
margin for both."""

DISK_NAN_RADIUS = 1e-100
"""A disk radius (h = 1) where ``radiometry.irradiance_disk`` once returned NaN (its squares
overflowed in units of the radius); kept as a regression case of the far-field branch."""

TOL_RADIOMETRY = 1e-13
"""Closed-form irradiances (inverse square, disk on axis): a few dozen roundings, 1e-13."""


def _geometry_cases() -> list[dict]:
    """The ``geometry`` group: grazing BRDFs, tiny normals, point lights near and far, the spot
    cutoff, disk lights of radius -> 0 and -> infinity."""
    return (_brdf_grazing_cases() + _normal_cases() + _point_distance_cases() + _spot_cutoff_cases()
            + _disk_light_cases())


def _grazing_brdfs(families: tuple[str, ...] | None) -> tuple[tuple[str, dict], ...]:
    """The rows of :data:`_GRAZING_BRDFS` of the given families (None: all)."""
    return tuple(row for row in _GRAZING_BRDFS if families is None or row[0] in families)


def _brdf_grazing_cases(families: tuple[str, ...] | None = None) -> list[dict]:
    """Each BRDF of :data:`_GRAZING_BRDFS` (of ``families``; None: all) at grazing, horizon, mirror
    and retro-reflection configurations against its mpmath value."""
    g = "geometry"
    out = []
    c = 1e-8
    s = math.sqrt(1.0 - c * c)
    configs = {
        "wi cos=1e-8, wo normal": ((s, 0.0, c), (0.0, 0.0, 1.0)),
        "both cos=1e-8 mirror": ((s, 0.0, c), (-s, 0.0, c)),
        "wi cos=0 (horizon)": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
        "l=-v on the horizon": ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
        "l=-v below": ((0.6, 0.0, 0.8), (-0.6, 0.0, -0.8)),
        "l=v": ((0.6, 0.0, 0.8), (0.6, 0.0, 0.8)),
        "l=v at cos=1e-8": ((s, 0.0, c), (s, 0.0, c)),
    }
    for name, params in _grazing_brdfs(families):
        brdf = make_brdf(name, **params)
        for label, (wi, wo) in configs.items():
            v = float(brdf.eval_grey(wi, wo))
            tr = truth_brdf(brdf, wi, wo)
            lim = "documented limit: 0 at/below the horizon" if tr == 0 else ""
            out.append(_case(g, f"{name} {label}", "f (1/sr)", v, tr, TOL_GEOMETRY, finding=lim))
    return out


def _normal_cases() -> list[dict]:
    """Tiny and zero normals in phong_illumination: a Lambert plane under a point light."""
    g = "geometry"
    out = []
    # tiny and zero normals in phong_illumination: a Lambert plane under a point light 2 m up
    light = PointLight((0.0, 0.0, 2.0), intensity=4.0 * math.pi)
    for label, n in (("1e-30", (0.0, 0.0, 1e-30)), ("1e-200", (0.0, 0.0, 1e-200)), ("0", (0.0, 0.0, 0.0))):
        L = float(phong_illumination([0.0, 0.0, 0.0], n, [0.0, 0.0, 1.0], make_brdf("lambert", kd=0.5), [light])[1])
        with mpmath.workdps(MP_DIGITS):
            tr = mpmath.mpf(0) if label == "0" else _mp(0.5) / mpmath.pi * _mp(4.0 * math.pi) / 4
        out.append(_case(g, f"phong_illumination normal length {label}", "L (W/m^2/sr)", L, tr, TOL_RADIOMETRY,
                         finding="documented limit: a zero normal (< N_MIN = 1e-300) gets no direct light"
                         if label == "0" else "normal rescaled before normalising: no underflow"))
    return out


def _point_distance_cases() -> list[dict]:
    """A point light 1e-8 m and 1e8 m away: E_perp = I / d^2 and the oblique E = I cos / d^2."""
    g = "geometry"
    out = []
    for d in (1e-8, 1e8):
        pos = (0.0, 0.0, d)
        v = float(PointLight(pos, intensity=1.0).illuminate([0.0, 0.0, 0.0]).E_perp[1])
        out.append(_case(g, f"point light at d={d:g}", "E_perp = I / d^2", v, truth_inverse_square(1.0, pos, (0, 0, 0)),
                         TOL_RADIOMETRY))
        v = float(irradiance_point(1.0, (0.3 * d, 0.4 * d, 1.2 * d), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
        with mpmath.workdps(MP_DIGITS):
            tr = _mp(1.2 * d) / mpmath.sqrt(_mp(0.3 * d) ** 2 + _mp(0.4 * d) ** 2 + _mp(1.2 * d) ** 2) ** 3
        out.append(_case(g, f"irradiance_point oblique d={1.3 * d:g}", "E = I cos / d^2", v, tr, TOL_RADIOMETRY))
    return out


def _spot_cutoff_cases() -> list[dict]:
    """Mitsuba's spot profile at, and 1e-6 / 1e-3 rad inside, its cutoff."""
    g = "geometry"
    out = []
    # spot light at the cutoff (Mitsuba profile, c = 20 deg, b = 15 deg)
    prof = MitsubaProfile(20.0)
    c_rad = math.radians(20.0)
    out.append(_case(g, "spot mitsuba profile at cutoff", "falloff factor", float(prof.factor_at_angle(c_rad)),
                     mpmath.mpf(0), 0.0, finding="exactly 0 at the cutoff (Mitsuba: 0 unless cos > cos c)"))
    out.append(_case(g, "spot mitsuba profile cos at cutoff", "falloff factor",
                     float(prof.factor(math.cos(c_rad))), mpmath.mpf(0), 0.0))
    for delta in (1e-6, 1e-3):
        theta = c_rad - delta
        with mpmath.workdps(MP_DIGITS):
            cm, bm = mpmath.radians(20), mpmath.radians(15)
            tr = (cm - _mp(theta)) / (cm - bm)
        # theta and c are rounded to float64: an absolute ulp(c) error in c - theta, 4 eps c / delta relative
        out.append(_case(g, f"spot mitsuba profile {delta:g} rad inside cutoff", "falloff factor (linear ramp)",
                         float(prof.factor_at_angle(theta)), tr, max(TOL_ULP, 4 * EPS * c_rad / delta)))
    return out


def _disk_light_cases() -> list[dict]:
    """Disk lights of radius 1e-100 .. 1e200 m on their axis, 1 m away, against the closed form."""
    g = "geometry"
    out = []
    # disk lights of radius -> 0 (-> a point light of intensity pi R^2 Le) and -> infinity (-> pi Le)
    Le, h = 2.0, 1.0
    for R in (1e-3, 1e-8, 1e-77, DISK_NAN_RADIUS, 1e3, 1e8, 1e100, 1e200):
        with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):  # no overflow or NaN
            v = float(irradiance_disk(Le, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, h], [0.0, 0.0, -1.0], R))
        tr = truth_disk_on_axis(Le, h, R)
        with mpmath.workdps(MP_DIGITS):
            lim = mpmath.pi * _mp(R) ** 2 * Le / h**2 if R < 1 else mpmath.pi * Le
        finding = (f"limit {'pi R^2 Le / h^2 (point light)' if R < 1 else 'pi Le'}: "
                   f"rel. distance {float(abs(tr - lim) / lim):.1e}")
        if not math.isfinite(v):
            finding = ("BUG: radiometry.irradiance_disk returns NaN for R / h below about 1e-77 "
                       "(overflow/0-0 in w = sqrt(a - rho)(a + rho)); " + finding)
        out.append(_case(g, f"disk light R={R:g} on axis", "E = pi Le R^2 / (h^2 + R^2)", v, tr, TOL_RADIOMETRY,
                         finding=finding))
    return out


def _magnitude_cases() -> list[dict]:
    g = "magnitudes"
    out = []
    for I in (1e-30, 1e30, 1e-310, 1e300):
        for d in (1e-8, 1.0, 1e8):
            pos = (0.0, 0.0, d)
            v = float(PointLight(pos, intensity=I).illuminate([0.0, 0.0, 0.0]).E_perp[1])
            tr = truth_inverse_square(I, pos, (0, 0, 0))
            over = tr > _F64_MAX
            under = tr < _F64_TINY
            if over:
                # contract: capped at the largest float, never Inf
                tol, verdict = math.inf, ("ok" if v == _F64_MAX else "fail")
                finding = f"true E = {mpmath.nstr(tr, 3)} beyond float64: capped at the largest float {_F64_MAX:.3g}"
            elif under:
                # denormal or underflowing result: the absolute rounding of a subnormal is 2^-1075
                tol, verdict = max(TOL_ULP, 2.0**-1074 / float(max(tr, mpmath.mpf(2) ** -1074))), None
                if tr < _DENORM_MIN / 2:
                    tol = math.inf
                    verdict = "ok" if v == 0.0 else "fail"
                finding = (f"true E = {mpmath.nstr(tr, 3)} below the smallest float64: 0 (underflow)"
                           if tr < _DENORM_MIN / 2 else "subnormal result: precision of the subnormal range")
            else:
                tol, verdict, finding = TOL_ULP, None, ""
            case = _case(g, f"point light I={I:g} d={d:g}", "E_perp = I / d^2", v, tr, tol, overflow=bool(over),
                         finding=finding, verdict=verdict)
            out.append(case)
    return out


def lightlab_cases() -> list[dict]:
    """Every lightlab-only case (no Mitsuba): exponents, geometry, magnitudes.

    Examples
    --------
    >>> cases = lightlab_cases()
    >>> [c["name"] for c in cases if c["verdict"] != "ok"]
    []
    """
    return _exponent_cases() + _geometry_cases() + _magnitude_cases()


# -- float32 ------------------------------------------------------------------------------------
EPS32 = float(np.finfo(np.float32).eps)
"""float32 machine epsilon, 1.19e-7 (2^-23)."""

TOL32_ROUNDING = 8 * EPS32
"""A handful of float32 roundings (inverse square: the intensity's own rounding, d^2, a division;
each at most eps32 / 2): 8 ulps, 9.5e-7."""

TOL32_BRDF = 64 * EPS32
"""A float32 BRDF value from float32 directions at grazing and mirror configurations: the
directions are rounded (2^-24 each), the half vector and its length add a few roundings, G1 and
D a dozen more; 64 ulps (7.6e-6) bound them with margin (Higham 2002, ch. 3)."""

TOL32_ALBEDO = 64 * EPS32
"""Directional albedo in float32 (7.6e-6): the engine's own float32 rounding floor
(:data:`lightlab.checks.energy.engine.ROUNDING_FLOAT32`). The sums run over ~5e3 positive terms, each with a few
ulps of error; their mean error adds up as sqrt(N) ulps (~70), their quadrature error is 1e-14."""

TOL32_IMAGE = 1e-4
"""Largest |L32 - L64| of an image, relative to its brightest pixel: a pixel's radiance is a
few hundred float32 operations (ray, hit point, shading, a weighted sum of nodes), about 1e-5 of
it; shadow and silhouette edges move by float32's ray offset (Mitsuba's 8.9e-5 (1 + |p|)) and
its edge tolerance, which changes the coverage of the pixels they cross by up to a few 1e-5 of
the peak. 1e-4 leaves margin for both."""

FLOAT32_EXPONENTS = (1e3, 1e4, 1e5, 1e6)
"""Blinn-Phong exponents of the float32 group."""

_F32_MIN_SUB = float(np.finfo(np.float32).smallest_subnormal)


def _f32_case(name: str, quantity: str, v32: Any, v64: Any, truth: Any, tolerance: float, *,
              verdict: str | None = None, overflow: bool = False, finding: str = "", extra: dict | None = None) -> dict:
    """A float32-group case: lightlab's float32 value, with its float64 value in ``extra``."""
    e64 = None if v64 is None else rel_error(v64, truth)
    more = {"float64": _json_number(v64), "float64_rel_error": _json_number(e64)}
    more.update(extra or {})
    return _case("float32", name, quantity, v32, truth, tolerance, overflow=overflow, finding=finding,
                 verdict=verdict, extra=more)


def _f32_pow_cases() -> list[dict]:
    out = []
    for t in (1e-6, 1e-9):
        for m in (1e3, 1e6):
            tr = truth_pow_cosine(t, m)
            x = m * t
            v32 = float(pow_cosine(np.float32(t), m))
            v64 = float(pow_cosine(np.float64(t), m))
            # inputs rounded to float32 (2^-24 of t: |x| 2^-24), log1p, product and exp: ~(1 + 3|x|) eps32
            out.append(_f32_case(f"pow_cosine m={m:g} 1-cos={t:g}", "cos^m from 1 - cos (lightlab: exp(m log1p(-t)))",
                                 v32, v64, tr, 8 * (1.0 + x) * EPS32,
                                 finding="survives float32: the cancellation-free 1 - cos carries the angle"))
            c32 = np.float32(1.0) - np.float32(t)
            naive32 = float(c32 ** np.float32(m))
            naive64 = float((1.0 - t) ** m)
            err = rel_error(naive32, tr)
            out.append(_f32_case(f"naive c**m m={m:g} 1-cos={t:g}", "c^m of a cosine rounded to float32 (what lightlab avoids)",
                                 naive32, naive64, tr, 0.0, verdict="data",
                                 finding=(f"float32 collapses: 1 - {t:g} rounds to {float(c32):.9g}, "
                                          f"so c^m errs by {err:.2g}" + (" (c = 1 exactly)" if float(c32) == 1.0 else ""))))
    return out


def _f32_blinn_cases() -> list[dict]:
    out = []
    for name in ("blinn-phong", "blinn-phong-exact"):
        for m in FLOAT32_EXPONENTS:
            brdf = make_brdf(name, kd=0.0, ks=1.0, exponent=m)
            for label, t in (("1-cos(h)=1/m", 1.0 / m), ("1-cos(h)=1e-9", 1e-9)):
                w = _direction_at(t)
                v32 = float(brdf.eval_grey(w, w, dtype=np.float32))
                v64 = float(brdf.eval_grey(w, w))
                tr = truth_brdf(brdf, w, w)
                x = m * t
                # direction rounding (a few 2^-24 in 1 - n.h) becomes |x| times that in the exponent
                out.append(_f32_case(f"{name} m={m:g} {label}", "(n.h)^m via eval (float32 directions)", v32, v64, tr,
                                     16 * (1.0 + x) * EPS32,
                                     finding="survives float32: 1 - n.h from the half vector, no cancellation"))
    return out


def _f32_grazing_cases() -> list[dict]:
    """Grazing BRDFs in float32, then the cosine law on a Lambert plane at grazing light."""
    return _f32_brdf_grazing_cases() + _f32_cosine_law_cases()


def _f32_brdf_grazing_cases(families: tuple[str, ...] | None = None) -> list[dict]:
    """Each BRDF of :data:`_GRAZING_BRDFS` (of ``families``; None: all) at cos = 1e-8 in float32."""
    out = []
    c = 1e-8
    s = math.sqrt(1.0 - c * c)
    configs = {"wi cos=1e-8, wo normal": ((s, 0.0, c), (0.0, 0.0, 1.0)),
               "both cos=1e-8 mirror": ((s, 0.0, c), (-s, 0.0, c))}
    for name, params in _grazing_brdfs(families):
        brdf = make_brdf(name, **params)
        for label, (wi, wo) in configs.items():
            v32 = float(brdf.eval_grey(wi, wo, dtype=np.float32))
            v64 = float(brdf.eval_grey(wi, wo))
            tr = truth_brdf(brdf, wi, wo)
            out.append(_f32_case(f"{name} {label}", "f (1/sr), float32 directions", v32, v64, tr, TOL32_BRDF,
                                 finding="survives float32: the cosine is a coordinate of the local frame"))
    return out


def _f32_cosine_law_cases() -> list[dict]:
    """L = E cos / pi on a Lambert plane under a directional light at cos = 1e-4, 1e-8 in float32
    (axis-aligned and tilted normal), and the cosine below which the tilted plane errs by 1 %."""
    out = []
    # the cosine law on a Lambert plane (kd = 1) under a directional light of 1 W/m^2 at cos = c:
    # axis-aligned normal (the cosine is a coordinate) and tilted by 36.87 deg (a dot product)
    brdf = make_brdf("lambert", kd=1.0)
    for tilt_label, n in (("normal (0,0,1)", (0.0, 0.0, 1.0)), ("normal (0.6,0,0.8)", (0.6, 0.0, 0.8))):
        for cos in (1e-4, 1e-8):
            v32, v64, tr = _lambert_grazing(brdf, n, cos)
            if n[0] == 0.0:
                out.append(_f32_case(f"cosine law {tilt_label} cos={cos:g}", "L = E cos / pi on a Lambert plane",
                                     v32, v64, tr, TOL32_BRDF, finding="survives float32"))
            else:
                err = rel_error(v32, tr)
                out.append(_f32_case(f"cosine law {tilt_label} cos={cos:g}", "L = E cos / pi on a Lambert plane",
                                     v32, v64, tr, 0.0, verdict="data",
                                     finding=(f"float32 loses the cosine: n.wi = {cos:g} is a sum of O(1) products, "
                                              f"absolute error ~eps32 = {EPS32:.1e}: relative error {err:.2g}")))
    # where float32's cosine law on the tilted plane starts to err by more than 1 %
    n = (0.6, 0.0, 0.8)

    def errs(cos: float, k: int) -> bool:
        v = _lambert_grazing(brdf, n, cos)
        return rel_error(v[k], v[2]) > 1e-2

    thr = _bisect_log(1e-1, 1e-9, lambda cos: errs(cos, 0), steps=20)
    thr64 = _bisect_log(1e-6, 1e-18, lambda cos: errs(cos, 1), steps=20)
    out.append(_f32_case("cosine law threshold, tilted plane", "cos where float32's L errs by > 1 %", None, None,
                         mpmath.mpf(thr), 0.0, verdict="data",
                         finding=f"on a plane whose normal is not an axis float32 errs by > 1 % below cos = {thr:.2g} "
                                 f"(float64 below cos = {thr64:.2g})", extra={"float64_threshold": thr64}))
    return out


def _lambert_grazing(brdf: Any, n: tuple[float, float, float], cos: float) -> tuple[float, float, Any]:
    """(float32 L, float64 L, truth) on a Lambert plane with normal n under a directional light
    of 1 W/m^2 whose direction makes cosine ``cos`` with n (from float64 vectors)."""
    nv = np.asarray(n)
    tang = np.array([nv[2], 0.0, -nv[0]])
    wi = cos * nv + math.sqrt(1.0 - cos * cos) * tang
    light = DirectionalLight(tuple(-wi), irradiance=1.0)
    args = ([0.0, 0.0, 0.0], n, n, brdf, [light])
    v32 = float(phong_illumination(*args, dtype=np.float32)[1])
    v64 = float(phong_illumination(*args)[1])
    with mpmath.workdps(MP_DIGITS):
        d = [_mp(c) for c in light.direction]
        N = [_mp(c) for c in n]
        cos_t = -sum(a * b for a, b in zip(d, N)) / mpmath.sqrt(sum(b * b for b in N))
        tr = max(cos_t, mpmath.mpf(0)) / mpmath.pi
    return v32, v64, tr


def _f32_point_light_cases() -> list[dict]:
    out = []
    big = float(np.finfo(np.float32).max)
    for I, d in ((1.0, 1e-8), (1.0, 1e8), (1e30, 1.0), (1e-30, 1.0), (1e30, 1e8), (1e-30, 1e-8),
                 (1e30, 1e-8), (1e-30, 1e8), (1e-30, 1e6)):
        pos = (0.0, 0.0, d)
        light = PointLight(pos, intensity=I)
        v32 = float(light.illuminate([0.0, 0.0, 0.0], dtype=np.float32).E_perp[1])
        v64 = float(light.illuminate([0.0, 0.0, 0.0]).E_perp[1])
        tr = truth_inverse_square(I, pos, (0, 0, 0))
        over = tr > big
        under = tr < _F32_MIN_SUB / 2
        if over:
            tol, verdict = math.inf, ("ok" if v32 == big else "fail")
            finding = (f"true E = {mpmath.nstr(tr, 3)} beyond float32 (3.4e38): capped at its largest float, "
                       f"flagged overflow (float64: {v64:.3g})")
        elif under:
            tol, verdict = math.inf, ("ok" if v32 == 0.0 else "fail")
            finding = (f"true E = {mpmath.nstr(tr, 3)} below float32's smallest subnormal (1.4e-45): 0, "
                       f"flagged overflow (float64: {v64:.3g})")
        elif tr < float(np.finfo(np.float32).tiny):
            tol, verdict = max(TOL32_ROUNDING, _F32_MIN_SUB / float(tr)), None
            finding = f"subnormal float32 result: its spacing 1.4e-45 is {_F32_MIN_SUB / float(tr):.1g} of E"
        else:
            tol, verdict, finding = TOL32_ROUNDING, None, "survives float32"
        case = _f32_case(f"point light I={I:g} d={d:g}", "E_perp = I / d^2", v32, v64, tr, tol,
                         overflow=bool(over or under), verdict=verdict, finding=finding,
                         extra={"range": "above" if over else "below" if under else "inside"})
        out.append(case)
    return out


def _f32_normal_cases() -> list[dict]:
    out = []
    light = PointLight((0.0, 0.0, 2.0), intensity=4.0 * math.pi)
    brdf = make_brdf("lambert", kd=0.5)
    for label, n in (("1e-30", (0.0, 0.0, 1e-30)), ("1e-40", (0.0, 0.0, 1e-40)), ("0", (0.0, 0.0, 0.0))):
        args = ([0.0, 0.0, 0.0], n, [0.0, 0.0, 1.0], brdf, [light])
        v32 = float(phong_illumination(*args, dtype=np.float32)[1])
        v64 = float(phong_illumination(*args)[1])
        with mpmath.workdps(MP_DIGITS):
            tr = mpmath.mpf(0) if label == "0" else _mp(0.5) / mpmath.pi * _mp(4.0 * math.pi) / 4
        if label == "1e-40":
            out.append(_f32_case(f"phong_illumination normal length {label}", "L (W/m^2/sr)", v32, v64, tr, 0.0,
                                 verdict="data",
                                 finding="float32 limit: a normal below its smallest normal number (1.2e-38) is a zero "
                                         "normal (no direct light); float64 rescales it"))
        else:
            out.append(_f32_case(f"phong_illumination normal length {label}", "L (W/m^2/sr)", v32, v64, tr, TOL32_BRDF,
                                 finding="documented limit: a zero normal gets no direct light" if label == "0"
                                 else "survives float32: the normal is rescaled before it is normalised"))
    return out


def _f32_disk_cases() -> list[dict]:
    out = []
    Le, h = 2.0, 1.0
    for R in (1e-8, 1e-20, 1e3, 1e20):
        args = (Le, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, h], [0.0, 0.0, -1.0], R)
        v32 = float(irradiance_disk(*args, dtype=np.float32))
        v64 = float(irradiance_disk(*args))
        tr = truth_disk_on_axis(Le, h, R)
        tol = max(TOL32_BRDF, _F32_MIN_SUB / float(tr))
        out.append(_f32_case(f"disk light R={R:g} on axis", "E = pi Le R^2 / (h^2 + R^2)", v32, v64, tr, tol,
                             finding="survives float32 (in units of the radius; far field as a point source)"
                             + (f"; subnormal float32 result, spacing {_F32_MIN_SUB / float(tr):.1g} of E"
                                if tr < float(np.finfo(np.float32).tiny) else "")))
    return out


_F32_SCENES = ("lambert_sphere", "phong_vs_blinn")
"""Reference scenes rendered in both precisions (at 32 pixels across, 4 footprint nodes)."""


def _f32_image_cases(scenes: tuple[str, ...] = _F32_SCENES) -> list[dict]:
    out = []
    for name in scenes:
        scene = load_scene(name)
        cam = scene.cameras[0]
        cam = dataclasses.replace(cam, width=32, height=max(1, round(cam.height * 32 / cam.width)))
        t0 = time.perf_counter()
        img64 = Renderer(scene).render(cam, 4).radiance
        t1 = time.perf_counter()
        im32 = Renderer(scene, np.float32).render(cam, 4)
        t2 = time.perf_counter()
        img32 = im32.radiance
        peak = float(img64.max())
        diff = np.abs(img32.astype(np.float64) - img64)
        worst = float(diff.max()) / peak
        lit = img64 > 1e-3 * peak
        per_pixel = diff[lit] / img64[lit]
        k = np.unravel_index(int(np.argmax(np.where(lit, diff / np.where(lit, img64, 1.0), 0.0))), img64.shape)
        # a cast of float64 results would differ by at most half a float32 ulp of each value
        ulp = np.spacing(np.abs(img32)).astype(np.float64)
        beyond_cast = float(np.mean(diff > 0.5 * ulp))
        out.append(_f32_case(f"image {name} {cam.width}x{cam.height}", "max |L32 - L64| / max L64 over pixels",
                             worst, None, mpmath.mpf(0), TOL32_IMAGE,
                             finding=(f"largest difference {worst:.2g} of the peak; per pixel (lit, > 1e-3 of the peak) "
                                      f"up to {float(per_pixel.max()):.2g} (pixel {tuple(int(i) for i in k[:2])}, typically an edge "
                                      f"or shadow sliver); {beyond_cast:.0%} of values beyond a float32 cast of float64's"),
                             extra={"max_rel_per_pixel": float(per_pixel.max()), "p99_rel_per_pixel": float(np.percentile(per_pixel, 99)),
                                    "worst_pixel": [int(i) for i in k[:2]], "fraction_beyond_cast": beyond_cast,
                                    "dtype": im32.dtype, "overflow": im32.overflow,
                                    "seconds_float64": t1 - t0, "seconds_float32": t2 - t1}))
    return out


def _f32_albedo_cases(families: tuple[str, ...] | None = None) -> list[dict]:
    """Directional albedo in float32 against closed forms (of ``families``; None: all)."""
    out = []
    with mpmath.workdps(MP_DIGITS):
        def exact_blinn(m, t):  # (m cos^2 + 2 sin^2) / (m + 2^(-m/2)) while the horizon does not cut the lobe
            M, T = _mp(m), mpmath.radians(t)
            return (M * mpmath.cos(T) ** 2 + 2 * mpmath.sin(T) ** 2) / (M + mpmath.power(2, -M / 2))

        table = [
            ("lambert", {"kd": 0.5}, 60.0, mpmath.mpf("0.5"), "kd"),
            ("modified-phong", {"kd": 0.0, "exponent": 100.0}, 0.0, mpmath.mpf(1), "1 (Lafortune & Willems)"),
            ("modified-phong", {"kd": 0.0, "exponent": 1e4}, 30.0, mpmath.cos(mpmath.radians(30)), "cos theta_i"),
            ("blinn-phong-exact", {"kd": 0.0, "exponent": 1e4}, 0.0, mpmath.mpf(1), "1 (Giesen)"),
            ("blinn-phong-exact", {"kd": 0.0, "exponent": 1e4}, 60.0, exact_blinn(1e4, 60.0),
             "(m cos^2 + 2 sin^2) / (m + 2^(-m/2))"),
            ("normalized-blinn-phong", {"kd": 0.0, "exponent": 8.0}, 0.0,
             mpmath.mpf(16) * (mpmath.power(2, -4) + 8) / (10 * 12), "(m+8)(2^(-m/2)+m)/((m+2)(m+4))"),
            ("beckmann", {"kd": 0.0, "alpha": 0.05}, 0.0, 1 - mpmath.exp(-1 / mpmath.mpf(0.05) ** 2), "1 - exp(-1/alpha^2)"),
            ("beckmann", {"kd": 0.0, "alpha": 0.05}, 30.0, mpmath.mpf(1), "1 (int D (wi.h) d omega_h = cos theta_i)"),
            ("ggx", {"kd": 0.0, "alpha": 1.0}, 0.0, 1 - mpmath.log(2), "1 - ln 2 (alpha = 1: D = 1 / pi)"),
        ]
    for name, params, deg, tr, formula in table:
        if families is not None and name not in families:
            continue
        brdf = make_brdf(name, **params)
        theta = np.radians([deg])
        r32, e32 = directional_albedo(brdf, theta, dtype=np.float32)
        r64, _ = directional_albedo(brdf, theta)
        label = ", ".join(f"{k}={v:g}" for k, v in params.items() if k != "kd")
        out.append(_f32_case(f"albedo {name}{' ' + label if label else ''} at {deg:g} deg", f"directional albedo = {formula}",
                             float(r32[0]), float(r64[0]), tr, TOL32_ALBEDO,
                             finding=f"float32 quadrature (dtype {r32.dtype}); its error estimate {float(e32[0]):.1e}",
                             extra={"error_estimate_float32": float(e32[0])}))
    if families is not None and "blinn-phong-exact" not in families:
        return out
    # a lobe 2e-5 rad wide (m = 1e10) at 60 deg: the directions' float32 rounding (6e-8) is no longer
    # small against the lobe, the closed form still holds
    m = 1e10
    brdf = make_brdf("blinn-phong-exact", kd=0.0, ks=1.0, exponent=m)
    r32, e32 = directional_albedo(brdf, np.radians([60.0]), dtype=np.float32)
    r64, _ = directional_albedo(brdf, np.radians([60.0]))
    with mpmath.workdps(MP_DIGITS):
        tr = exact_blinn(m, 60.0)
    err = rel_error(float(r32[0]), tr)
    out.append(_f32_case("albedo blinn-phong-exact exponent=1e+10 at 60 deg", "directional albedo = (m cos^2 + 2 sin^2) / (m + 2^(-m/2))",
                         float(r32[0]), float(r64[0]), tr, TOL32_ALBEDO, verdict="data",
                         finding=(f"float32 errs by {err:.2g} ({'beyond' if err > TOL32_ALBEDO else 'within'} its 64 ulps): "
                                  "a lobe 2e-5 rad wide against float32 directions rounded to 6e-8"),
                         extra={"error_estimate_float32": float(e32[0])}))
    # grazing incidence, no closed form: lightlab's float64 quadrature (accurate to 1e-14 against
    # independent references in tests/checks/test_energy.py) is the reference
    brdf = make_brdf("blinn-phong-exact", kd=0.0, ks=1.0, exponent=1e6)
    theta = np.radians([89.9])
    r32, e32 = directional_albedo(brdf, theta, dtype=np.float32)
    r64, _ = directional_albedo(brdf, theta)
    err = rel_error(float(r32[0]), float(r64[0]))
    out.append(_f32_case("albedo blinn-phong-exact exponent=1e+06 at 89.9 deg", "directional albedo (truth: float64 quadrature)",
                         float(r32[0]), float(r64[0]), float(r64[0]), 0.0, verdict="data",
                         finding=(f"float32 loses {err:.1g} at grazing incidence (wo.z = 2 (wi.h) h_z - wi_z cancels); "
                                  f"its error estimate {float(e32[0]):.1e} does not see it"),
                         extra={"error_estimate_float32": float(e32[0])}))
    return out


def float32_cases(images: bool = True) -> list[dict]:
    """The ``float32`` group: the same quantities in lightlab's float32 mode and in float64 against
    the mpmath truth (``lightlab`` is the float32 value, ``extra["float64"]`` the float64 one).

    ``verdict`` is ``"ok"`` within the case's stated float32 tolerance, ``"data"`` where the case
    is there to show a loss (naive cosines, dot products at grazing angles, subnormal normals).
    ``overflow`` is true where the true value lies outside float32's range: above its largest
    float (lightlab returns that float) or below its smallest subnormal (lightlab returns 0, and
    says so here); ``extra["range"]`` tells which.

    Examples
    --------
    >>> cases = float32_cases(images=False)
    >>> [c["name"] for c in cases if c["verdict"] == "fail"]
    []
    """
    cases = (_f32_pow_cases() + _f32_blinn_cases() + _f32_grazing_cases() + _f32_point_light_cases()
             + _f32_normal_cases() + _f32_disk_cases() + _f32_albedo_cases())
    if images:
        cases += _f32_image_cases()
    return cases


# -- Mitsuba cases ------------------------------------------------------------------------------
def _meter_point(I: float, d: float) -> float:
    """Mitsuba's irradiance pi L on a white Lambertian plane z = 0 under a point light at height d,
    measured by a radiancemeter at height 0.5 looking straight down (deterministic: 4 samples)."""
    return meters.point_light_irradiance((0.0, 0.0, d), I, origin=(0.0, 0.0, 0.5), spp=4)


def _bisect_log(lo: float, hi: float, bad: Callable[[float], bool], steps: int = 24) -> float:
    """Where ``bad`` starts between lo (not bad) and hi (bad), to 2^-steps of the log range."""
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        if bad(mid):
            hi = mid
        else:
            lo = mid
    return hi


def _mitsuba_magnitudes() -> list[dict]:
    g = "magnitudes"
    out = []
    for I in (1e-30, 1e30, 1e-310, 1e38, 1e39):
        ll = float(PointLight((0.0, 0.0, 1.0), intensity=I).illuminate([0.0, 0.0, 0.0]).E_perp[1])
        ms = _meter_point(I, 1.0)
        tr = truth_inverse_square(I, (0, 0, 1.0), (0, 0, 0))
        if ms == 0.0 and I > 0:
            finding = "mitsuba flushes to 0 (float32)"
        elif not math.isfinite(ms):
            finding = "mitsuba overflows to inf (float32): its value is written as null (extra: mitsuba_overflow)"
        else:
            finding = "mitsuba finite"
        out.append(_case(g, f"mitsuba point light I={I:g} d=1", "E = I / d^2 on a Lambert plane", ll, tr, TOL_ULP,
                         mitsuba=ms, finding=finding))
    # thresholds: E where Mitsuba's value becomes inf, and where it becomes 0
    over = _bisect_log(1e36, 1e39, lambda I: not math.isfinite(_meter_point(I, 1.0)))
    under = _bisect_log(1e-36, 1e-40, lambda I: _meter_point(I, 1.0) == 0.0)
    out.append(_case(g, "mitsuba overflow threshold", "E = I / d^2 where Mitsuba returns inf", None, over, 0.0,
                     verdict="data", finding=f"mitsuba overflows to inf at E = I/d^2 > {over:.3g} W/m^2 "
                     f"(L = E/pi > {over / math.pi:.3g}; float32 max {_F32_MAX:.3g})"))
    out.append(_case(g, "mitsuba underflow threshold", "E = I / d^2 where Mitsuba returns 0", None, under, 0.0,
                     verdict="data", finding=f"mitsuba flushes to 0 below E = {under:.3g} W/m^2 "
                     f"(L = E/pi = {under / math.pi:.3g}; float32 smallest normal {_F32_TINY:.3g}): "
                     "1e-30 survives, denormals (1e-310) and anything below flush to 0"))
    # distance: the light close to / far from the plane
    for d in (1e-8, 1e8):
        ms = _meter_point(1.0, d)
        ll = float(PointLight((0.0, 0.0, d), intensity=1.0).illuminate([0.0, 0.0, 0.0]).E_perp[1])
        tr = truth_inverse_square(1.0, (0, 0, d), (0, 0, 0))
        out.append(_case("geometry", f"mitsuba point light at d={d:g}", "E = I / d^2 on a Lambert plane", ll, tr,
                         TOL_RADIOMETRY, mitsuba=ms,
                         finding=f"mitsuba rel. error {rel_error(ms, tr):.2g} (E = {float(tr):.3g}, sensor 0.5 m above)"))
    return out


_ACC_TOML = """
name = "stability_accumulation"
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
irradiance = {E}
[[shapes]]
name = "plane"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [100.0, 100.0]
bsdf = {{ type = "lambert", kd = {kd} }}
[camera]
origin = [0.0, 0.0, 1.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = 10.0
width = 1
height = 1
spp = 16
"""


def _accumulation_cases(spp_list: tuple[int, ...]) -> list[dict]:
    E, kd = 3.0, 0.5
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "stability_accumulation.toml")
        with open(path, "w") as fh:
            fh.write(_ACC_TOML.format(E=E, kd=kd))
        scene = load_scene(path)
    camera = scene.cameras[0]
    with mpmath.workdps(MP_DIGITS):
        tr = _mp(kd) / mpmath.pi * _mp(E)
    ll = float(phong_illumination([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], make_brdf("lambert", kd=kd),
                                  [DirectionalLight((0.0, 0.0, -1.0), irradiance=E)])[1])
    out = []
    for spp in (PASS_SPP,) + tuple(spp_list):
        t0 = time.perf_counter()
        one = float(render_image(scene, camera, spp, pass_spp=spp).mean[0, 0, 1])
        t1 = time.perf_counter()
        passes = float(render_image(scene, camera, spp, pass_spp=PASS_SPP).mean[0, 0, 1])
        t2 = time.perf_counter()
        e1, e2 = rel_error(one, tr), rel_error(passes, tr)
        out.append(_case("accumulation", f"float32 film {spp} spp one pass", "L of a uniformly lit Lambert plane",
                         ll, tr, TOL_ULP, mitsuba=one, verdict="data",
                         finding=f"one pass of {spp} spp drifts {e1:.2g}; passes of {PASS_SPP} in float64: {e2:.2g}",
                         extra={"spp": spp, "mitsuba_passes": passes, "mitsuba_passes_rel_error": e2,
                                "seconds_one_pass": t1 - t0, "seconds_passes": t2 - t1}))
    return out


def _grazing_plane_cases(cosines: tuple[float, ...]) -> list[dict]:
    """A white Lambert rectangle of size 1e4 m, a point light 1 m above and 1 m beside a target
    4000 m from the centre, seen by a radiancemeter 10 m away at grazing cosines."""
    X0 = 4000.0
    p = np.array([X0, 0.0, 0.0])
    lpos = (X0 - 1.0, 0.0, 1.0)
    I = 1.0
    out = []
    with mpmath.workdps(MP_DIGITS):
        tr = _mp(1.0) / mpmath.sqrt(2) ** 3  # I h / r^3 with h = 1, r = sqrt(2)
    ll = float(irradiance_point(I, lpos, p, (0.0, 0.0, 1.0)))
    for c in cosines:
        s = math.sqrt(1.0 - c * c)
        view = np.array([s, 0.0, c])  # from the target towards the sensor
        origin = p + 10.0 * view
        ms = meters.point_light_irradiance(lpos, I, origin=origin, direction=-view, plane_half_size=5000.0, spp=16)
        err = rel_error(ms, tr)
        out.append(_case("huge_planes", f"1e4 m plane at x=4000, cos={c:g}", "E = I h / r^3 at the aimed point",
                         ll, tr, TOL_RADIOMETRY, mitsuba=ms,
                         finding=f"mitsuba rel. error {err:.2g} at grazing cos {c:g} (float32 hit point)"))
    return out


def _threshold(lo: float, hi: float, bad: Callable[[float], bool], steps: int) -> float | None:
    """:func:`_bisect_log` when ``bad`` is false at lo and true at hi, else None (no crossing)."""
    if bad(lo) or not bad(hi):
        return None
    return _bisect_log(lo, hi, bad, steps)


def _fmt_threshold(x: float | None, lo: float, hi: float) -> str:
    return f"{x:.3g}" if x is not None else f"none between {lo:g} and {hi:g}"


MITSUBA_NORMAL_LENGTHS = (1.0, 1e-20, 1e-30, 0.0)
"""Vertex-normal lengths of the one-triangle Mitsuba mesh."""


def _meter_normals(length: float) -> float:
    """E = pi L on a white one-triangle mesh (z = 0, vertex normals (0, 0, length)) under a point
    light of 4 pi W/sr 2 m above: pi W/m^2 with any normal of positive length."""
    return meters.mesh_irradiance([[-10.0, -10.0, 0.0], [10.0, -10.0, 0.0], [0.0, 10.0, 0.0]], (0.0, 0.0, length),
                                  (0.0, 0.0, 2.0), 4.0 * math.pi, origin=(0.0, 0.0, 0.5), spp=4)


def _mitsuba_normal_cases(steps: int) -> list[dict]:
    g = "geometry"
    out = []
    light = PointLight((0.0, 0.0, 2.0), intensity=4.0 * math.pi)
    for length in MITSUBA_NORMAL_LENGTHS:
        ll = math.pi * float(phong_illumination([0.0, 0.0, 0.0], (0.0, 0.0, length), [0.0, 0.0, 1.0],
                                                make_brdf("lambert", kd=1.0), [light])[1])
        ms = _meter_normals(length)
        with mpmath.workdps(MP_DIGITS):
            tr = mpmath.mpf(0) if length == 0 else mpmath.pi  # I / d^2 = 4 pi / 4
        if length == 0:
            seen = "0 (no direct light: lightlab's documented limit too)" if ms == 0 else f"{ms:.6g}"
        else:
            seen = "0 (the normal is lost)" if ms == 0 else f"{ms:.6g} (rel. error {rel_error(ms, tr):.2g})"
        out.append(_case(g, f"mitsuba vertex normals of length {length:g}", "E = pi L on a white triangle mesh", ll, tr,
                         TOL_RADIOMETRY, mitsuba=ms, finding=f"mitsuba reads {seen}"))
    # where Mitsuba's interpolated normal starts to lose precision, and where it is lost
    worse = _threshold(1.0, 1e-30, lambda s: rel_error(_meter_normals(s), mpmath.pi) > 1e-5, steps)
    zero = _threshold(1.0, 1e-30, lambda s: _meter_normals(s) == 0.0, steps)
    out.append(_case(g, "mitsuba normal length threshold", "normal length where Mitsuba's E errs by > 1e-5",
                     None, worse or 0.0, 0.0, verdict="data",
                     finding=(f"mitsuba errs by > 1e-5 below a vertex-normal length of {_fmt_threshold(worse, 1.0, 1e-30)} "
                              f"(its squared length leaves float32's normal range, 1.2e-38, at 1.1e-19) and reads 0 below "
                              f"{_fmt_threshold(zero, 1.0, 1e-30)} (the squared length rounds to 0: no NaN reaches the "
                              "image); lightlab rescales before normalising: exact down to 1e-300")))
    out[-1]["extra"] = {"zero_below": zero}
    return out


SPOT_CUTOFF_DEG, SPOT_BEAM_DEG = 20.0, 15.0
"""The Mitsuba spot of the cutoff cases (Mitsuba's default cutoff, beam width 0.75 of it)."""


def _spot_point(delta: float) -> float:
    """x (float32-exact) of the point on z = 0 at angle c - delta from a spot 1 m above, pointing down."""
    return float(np.float32(math.tan(math.radians(SPOT_CUTOFF_DEG) - delta)))


def _truth_spot(x: float) -> Any:
    """E = I f(theta) cos / d^2 on the plane at (x, 0, 0), I = 1, h = 1, Mitsuba's linear-in-angle ramp."""
    with mpmath.workdps(MP_DIGITS):
        X = _mp(x)
        theta = mpmath.atan(X)
        cm, bm = mpmath.radians(SPOT_CUTOFF_DEG), mpmath.radians(SPOT_BEAM_DEG)
        f = mpmath.mpf(0) if theta >= cm else mpmath.mpf(1) if theta <= bm else (cm - theta) / (cm - bm)
        return f / (1 + X * X) ** mpmath.mpf(1.5)


def _meter_spot(x: float) -> float:
    """E = pi L at (x, 0, 0) on a white plane under Mitsuba's spot 1 m above, pointing down."""
    return meters.spot_irradiance((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), SPOT_CUTOFF_DEG, SPOT_BEAM_DEG,
                                  1.0, origin=(x, 0.0, 0.5), spp=4)


def _mitsuba_spot_cases(steps: int) -> list[dict]:
    g = "geometry"
    out = []
    spot = SpotLight((0.0, 0.0, 1.0), direction=(0.0, 0.0, -1.0), intensity=1.0,
                     profile=MitsubaProfile(SPOT_CUTOFF_DEG, SPOT_BEAM_DEG))
    c_rad = math.radians(SPOT_CUTOFF_DEG)
    for label, delta in (("at its cutoff", 0.0), ("1e-06 rad inside its cutoff", 1e-6),
                         ("1e-03 rad inside its cutoff", 1e-3), ("1e-06 rad beyond its cutoff", -1e-6)):
        x = _spot_point(delta)
        tr = _truth_spot(x)
        ll = float(spot.irradiance_at([x, 0.0, 0.0], [0.0, 0.0, 1.0])[1])
        ms = _meter_spot(x)
        # the point is float32-exact; theta = atan(x) carries ulp(c) absolutely: 4 eps c / (c - theta)
        eff = abs(c_rad - math.atan(x))
        tol = max(TOL_RADIOMETRY, 4 * EPS * c_rad / eff) if eff > 0 else TOL_RADIOMETRY
        out.append(_case(g, f"mitsuba spot {label}", "E = I f(theta) cos / d^2 (Mitsuba's profile)", ll, tr, tol,
                         mitsuba=ms, finding=(f"mitsuba {ms:.4g} against {float(tr):.4g} "
                                              f"(float32 point at theta = c - {c_rad - math.atan(x):.2g} rad)")))
    # Mitsuba's float32 acos resolves the angle to ~1.7e-7 rad near 20 deg: the ramp (c - theta)/(c - b)
    # carries that error absolutely, so its relative error grows as the cutoff approaches
    def inside_bad(d: float) -> bool:
        x = _spot_point(d)
        return rel_error(_meter_spot(x), _truth_spot(x)) > 1e-2

    def beyond_lit(d: float) -> bool:
        return _meter_spot(_spot_point(-d)) == 0.0

    inside = _threshold(1e-2, 1e-8, inside_bad, steps)
    beyond = _threshold(1e-9, 1e-4, beyond_lit, steps)
    out.append(_case(g, "mitsuba spot cutoff threshold", "angle inside the cutoff where Mitsuba errs by > 1 %",
                     None, inside or 0.0, 0.0, verdict="data",
                     finding=(f"mitsuba's spot errs by > 1 % closer than {_fmt_threshold(inside, 1e-2, 1e-8)} rad to its cutoff "
                              f"and still lights points up to {_fmt_threshold(beyond, 1e-9, 1e-4)} rad beyond it "
                              "(float32 cosines: acos resolves ~1.7e-7 rad at 20 deg); lightlab's profile is exact "
                              "to 4 eps c / (c - theta)")))
    out[-1]["extra"] = {"lit_beyond_cutoff_rad": beyond}
    return out


MITSUBA_DISK_RADII = (1e-20, 1e-8, 1e-3, 1e3, 1e8, 1e20)
"""Radii (m) of the Mitsuba disk-light cases (1 m above the receiver)."""


def _meter_disk(R: float, spp: int, seed: int = 0) -> float:
    """E = pi L on a white plane under a disk emitter (radiance 2, facing down, 1 m up), MIS direct."""
    return meters.disk_light_irradiance(R, 1.0, 2.0, spp, seed=seed, origin=(0.0, 0.0, 0.5))


def _mitsuba_disk_cases(steps: int, seeds: int = 8, spp: int = 256) -> list[dict]:
    g = "geometry"
    out = []
    Le, h = 2.0, 1.0
    for R in MITSUBA_DISK_RADII:
        ll = float(irradiance_disk(Le, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, h], [0.0, 0.0, -1.0], R))
        tr = truth_disk_on_axis(Le, h, R)
        vals = np.array([_meter_disk(R, spp, s) for s in range(seeds)])
        ms = float(vals.mean())
        se = float(vals.std(ddof=1) / math.sqrt(seeds))
        z = (ms - float(tr)) / se if se > 0 else (0.0 if ms == float(tr) else math.inf)
        seen = ("0: the disk is lost" if ms == 0 else
                f"rel. error {rel_error(ms, tr):.2g} ({seeds} x {spp} spp, standard error {se / float(tr):.1g} relative, "
                f"z {z:.1f})" if math.isfinite(z) else f"rel. error {rel_error(ms, tr):.2g}, no sample variance")
        out.append(_case(g, f"mitsuba disk light R={R:g}", "E = pi Le R^2 / (h^2 + R^2) on a white plane", ll, tr,
                         TOL_RADIOMETRY, mitsuba=ms, finding=f"mitsuba {seen}",
                         extra={"mitsuba_standard_error": se, "mitsuba_z": z if math.isfinite(z) else None,
                                "spp": seeds * spp}))
    small = _threshold(1e-8, 1e-20, lambda R: _meter_disk(R, 16) == 0.0, steps)
    large = _threshold(1e15, 1e20, lambda R: _meter_disk(R, 16) == 0.0, steps)
    out.append(_case(g, "mitsuba disk light radius thresholds", "radius (m, 1 m away) below which Mitsuba reads 0",
                     None, small or 0.0, 0.0, verdict="data",
                     finding=(f"mitsuba's disk emitter reads 0 below R = {_fmt_threshold(small, 1e-8, 1e-20)} m and above "
                              f"R = {_fmt_threshold(large, 1e15, 1e20)} m at 1 m (between, it converges to the closed form: "
                              "-> pi Le R^2 / h^2 and -> pi Le); lightlab's closed form holds from 1e-100 to 1e200")))
    out[-1]["extra"] = {"zero_above_m": large}
    return out


def _meter_grazing(cos: float, tilt_deg: float) -> float:
    """E = pi L on a white plane tilted by tilt_deg about y under a directional light of 1 W/m^2
    whose direction makes cosine ``cos`` with the plane's normal."""
    t = math.radians(tilt_deg)
    n = np.array([math.sin(t), 0.0, math.cos(t)])
    wi = cos * n + math.sqrt(1.0 - cos * cos) * np.array([math.cos(t), 0.0, -math.sin(t)])
    return meters.directional_irradiance(-wi, 1.0, tilt_deg, origin=0.5 * n, direction=-n, spp=4)


def _mitsuba_grazing_cases(steps: int) -> list[dict]:
    g = "geometry"
    out = []
    brdf = make_brdf("lambert", kd=1.0)
    for tilt, n in ((0.0, (0.0, 0.0, 1.0)), (36.86989764584402, (0.6, 0.0, 0.8))):
        for cos in (1e-4, 1e-8):
            _, v64, tr = _lambert_grazing(brdf, n, cos)
            ms = _meter_grazing(cos, tilt)
            with mpmath.workdps(MP_DIGITS):
                trE = tr * mpmath.pi
            # lightlab (float64): the cosine is a dot product of O(1) terms: 8 eps / cos relative
            tol = TOL_GEOMETRY if n[0] == 0.0 else max(TOL_GEOMETRY, 8 * EPS / cos)
            out.append(_case(g, f"mitsuba directional light at cos={cos:g}, plane tilted {tilt:.4g} deg",
                             "E = E_perp cos on a white Lambert plane", math.pi * v64, trE, tol, mitsuba=ms,
                             finding=f"mitsuba rel. error {rel_error(ms, trE):.2g}"))
    bad = lambda c: rel_error(_meter_grazing(c, 36.86989764584402), c) > 1e-2  # noqa: E731
    thr = _threshold(1e-1, 1e-9, bad, steps)
    flat = _threshold(1e-1, 1e-12, lambda c: rel_error(_meter_grazing(c, 0.0), c) > 1e-2, steps)
    out.append(_case(g, "mitsuba grazing threshold", "cos below which Mitsuba's E on a tilted plane errs by > 1 %",
                     None, thr or 0.0, 0.0, verdict="data",
                     finding=(f"tilted plane: mitsuba errs by > 1 % below cos = {_fmt_threshold(thr, 1e-1, 1e-9)} (float32 "
                              f"dot products); axis-aligned plane: {_fmt_threshold(flat, 1e-1, 1e-12)} (the cosine is a "
                              "float32 coordinate); lightlab (float64) holds to 8 eps / cos")))
    out[-1]["extra"] = {"axis_aligned_threshold": flat}
    return out


def mitsuba_cases(spp_list: tuple[int, ...] = ACCUMULATION_SPP,
                  grazing: tuple[float, ...] = (1e-1, 1e-2, 1e-3, 1e-4), steps: int = 16) -> list[dict]:
    """Cases that need Mitsuba: magnitudes, accumulation, huge planes, normals, the spot cutoff,
    disk lights and grazing directional light (and their thresholds, bisected in ``steps`` halvings
    of the log range). Each record's ``extra["cpu"]`` is the CPU they were measured on
    (:func:`lightlab.mitsuba_bridge.cpu.cpu_features`): the thresholds depend on it (Dr.Jit compiles for
    the host CPU: e.g. the vertex-normal length below which Mitsuba reads 0 was measured below 1e-21
    on an AVX-512 machine and at 1.08e-19 -- where float32's squared length leaves the normal range --
    on an AVX2 one).

    Raises whatever importing Mitsuba raises when it is not usable (:func:`run_stability` catches it).
    """
    cases = (_mitsuba_magnitudes() + _accumulation_cases(spp_list) + _grazing_plane_cases(grazing)
             + _mitsuba_normal_cases(steps) + _mitsuba_spot_cases(steps) + _mitsuba_disk_cases(steps)
             + _mitsuba_grazing_cases(steps))  # the order of MITSUBA_PARTS
    # Dr.Jit compiles Mitsuba's kernels for the host CPU (AVX2 or AVX-512, FMA or not, denormals kept
    # or flushed), so Mitsuba's values and thresholds are data of the machine they were measured on:
    # every Mitsuba record says which (model and features, lightlab.mitsuba_bridge.cpu.cpu_features)
    cpu = cpu_features()
    for c in cases:
        c["extra"] = dict(c["extra"]) | {"cpu": cpu}
    return cases


def _mitsuba_part(name: str) -> Callable[[tuple[int, ...]], list[dict]]:
    parts: dict[str, Callable[[tuple[int, ...]], list[dict]]] = {
        "point lights": lambda spp: _mitsuba_magnitudes(),
        "float32 film": _accumulation_cases,
        "huge planes": lambda spp: _grazing_plane_cases((1e-1, 1e-2, 1e-3, 1e-4)),
        "normals": lambda spp: _mitsuba_normal_cases(16),
        "spot cutoff": lambda spp: _mitsuba_spot_cases(16),
        "disk lights": lambda spp: _mitsuba_disk_cases(16),
        "grazing light": lambda spp: _mitsuba_grazing_cases(16),
    }
    return parts[name]


MITSUBA_PARTS: dict[str, Callable[[tuple[int, ...]], list[dict]]] = {
    name: _mitsuba_part(name) for name in ("point lights", "float32 film", "huge planes", "normals", "spot cutoff",
                                           "disk lights", "grazing light")}
"""The parts of :func:`mitsuba_cases` (its default arguments), in its order: each one unit of the
full suite (``spp_list`` -> cases)."""


# -- a selection by scene features ---------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class CaseSet:
    """A named set of stability cases that a scene feature can select (:data:`CASE_SETS`).

    Attributes
    ----------
    description
        What the cases measure, in a line (for the page).
    kind
        ``"float64"`` (lightlab), ``"float32"`` (lightlab's float32 mode; left out with
        ``with_float32=False``) or ``"mitsuba"`` (needs Mitsuba; left out with ``with_mitsuba=False``).
    build
        ``build(families, spp_list)`` -> the cases: ``families`` are the BRDF families whose features
        selected the set (read only where ``per_brdf``), ``spp_list`` the samples per pixel of the
        float32 film cases.
    per_brdf
        The set runs only the rows of the BRDF families that selected it (one row per family).
    """

    description: str
    kind: str
    build: Callable[[tuple[str, ...], tuple[int, ...]], list[dict]]
    per_brdf: bool = False


CASE_SETS: dict[str, CaseSet] = {
    # float64 (lightlab_cases)
    "Phong exponents": CaseSet("pow of a cosine near 1, the Phong and Blinn-Phong lobes at m = 0 .. 1e8, the "
                               "Blinn-Phong normalisations up to m = 1e300", "float64",
                               lambda fam, spp: _phong_exponent_cases()),
    "Beckmann D and G1": CaseSet("Beckmann D near its peak, in its tail and at a grazing half vector, Walter's G1, "
                                 "alpha = 1e-4 .. 1", "float64", lambda fam, spp: _beckmann_cases()),
    "GGX D and Lambda": CaseSet("GGX D at its peak, in its tail and at a grazing half vector, Smith Lambda and G1 at "
                                "grazing and at small alpha tan theta, f at the mirror direction, alpha = 1e-4 .. 1",
                                "float64", lambda fam, spp: _ggx_cases()),
    "Fresnel terms": CaseSet("the exact conductor and Schlick Fresnel terms at cos = 1 .. 1e-8", "float64",
                             lambda fam, spp: _fresnel_cases()),
    "grazing BRDFs": CaseSet("each BRDF family at grazing, horizon, mirror and retro-reflection directions", "float64",
                             lambda fam, spp: _brdf_grazing_cases(fam), per_brdf=True),
    "tiny normals": CaseSet("normals of length 1e-30, 1e-200 and 0 in the illumination model", "float64",
                            lambda fam, spp: _normal_cases()),
    "point light distances": CaseSet("a point light 1e-8 m and 1e8 m away (E = I / d^2, oblique E = I cos / d^2)",
                                     "float64", lambda fam, spp: _point_distance_cases()),
    "spot cutoff": CaseSet("Mitsuba's spot profile at and just inside its cutoff", "float64",
                           lambda fam, spp: _spot_cutoff_cases()),
    "disk lights": CaseSet("disk lights of radius 1e-100 .. 1e200 m on their axis", "float64",
                           lambda fam, spp: _disk_light_cases()),
    "point light magnitudes": CaseSet("point-light intensities 1e-310 .. 1e300 W/sr at 1e-8 .. 1e8 m (underflow, "
                                      "subnormals, the cap at the largest float)", "float64",
                                      lambda fam, spp: _magnitude_cases()),
    # float32 (float32_cases)
    "float32 pow_cosine": CaseSet("pow of a cosine near 1 in float32, and the naive power it avoids", "float32",
                                  lambda fam, spp: _f32_pow_cases()),
    "float32 Blinn-Phong lobes": CaseSet("Blinn-Phong lobes at m = 1e3 .. 1e6 from float32 directions", "float32",
                                         lambda fam, spp: _f32_blinn_cases()),
    "float32 grazing BRDFs": CaseSet("each BRDF family at cos = 1e-8 in float32", "float32",
                                     lambda fam, spp: _f32_brdf_grazing_cases(fam), per_brdf=True),
    "float32 cosine law": CaseSet("the cosine law on a Lambert plane under a directional light at cos = 1e-4, 1e-8 "
                                  "in float32, and where a tilted plane errs by 1 %", "float32",
                                  lambda fam, spp: _f32_cosine_law_cases()),
    "float32 point lights": CaseSet("point lights in float32: E = I / d^2 over and under float32's range", "float32",
                                    lambda fam, spp: _f32_point_light_cases()),
    "float32 normals": CaseSet("normals of length 1e-30, 1e-40 and 0 in float32", "float32",
                               lambda fam, spp: _f32_normal_cases()),
    "float32 disk lights": CaseSet("disk lights of radius 1e-20 .. 1e20 m in float32", "float32",
                                   lambda fam, spp: _f32_disk_cases()),
    "float32 albedo": CaseSet("directional albedo in float32 against closed forms", "float32",
                              lambda fam, spp: _f32_albedo_cases(fam), per_brdf=True),
    "float32 images": CaseSet("two reference scenes rendered in float32 against float64", "float32",
                              lambda fam, spp: _f32_image_cases()),
    # Mitsuba (mitsuba_cases)
    "Mitsuba point lights": CaseSet("Mitsuba's point light at intensities 1e-310 .. 1e39 W/sr and 1e-8 .. 1e8 m "
                                    "(its float32 overflow and flush to 0)", "mitsuba",
                                    lambda fam, spp: _mitsuba_magnitudes()),
    "Mitsuba float32 film": CaseSet("Mitsuba's float32 film accumulating many samples in one pass", "mitsuba",
                                    lambda fam, spp: _accumulation_cases(spp)),
    "Mitsuba huge planes": CaseSet("float32 hit points on a 1e4 m plane at grazing angles", "mitsuba",
                                   lambda fam, spp: _grazing_plane_cases((1e-1, 1e-2, 1e-3, 1e-4))),
    "Mitsuba vertex normals": CaseSet("Mitsuba's mesh vertex normals of length 1 .. 0", "mitsuba",
                                      lambda fam, spp: _mitsuba_normal_cases(16)),
    "Mitsuba spot cutoff": CaseSet("Mitsuba's spot at and near its cutoff", "mitsuba",
                                   lambda fam, spp: _mitsuba_spot_cases(16)),
    "Mitsuba disk lights": CaseSet("Mitsuba's disk emitters of radius 1e-20 .. 1e20 m", "mitsuba",
                                   lambda fam, spp: _mitsuba_disk_cases(16)),
    "Mitsuba grazing directional light": CaseSet("a Lambert plane under Mitsuba's directional light at cos down to "
                                                 "1e-8", "mitsuba", lambda fam, spp: _mitsuba_grazing_cases(16)),
}
"""Every case of the full suite (:func:`run_stability` without ``features``), in sets a scene feature
can select, in the full suite's order. ``"float32 images"`` (reference scenes, not the user's) is
selected by no feature: only the full suite runs it."""


def brdf_feature(family: str) -> str:
    """The feature of a scene surface with the BRDF family ``family`` (``"beckmann BRDF"``)."""
    return f"{family} BRDF"


_PHONG_FLOAT64 = ("Phong exponents", "grazing BRDFs")
_PHONG_FLOAT32 = ("float32 pow_cosine", "float32 grazing BRDFs")

FEATURE_CASES: dict[str, tuple[str, ...]] = {
    brdf_feature("lambert"): ("grazing BRDFs", "float32 grazing BRDFs", "float32 albedo"),
    brdf_feature("phong"): _PHONG_FLOAT64 + _PHONG_FLOAT32,
    brdf_feature("modified-phong"): _PHONG_FLOAT64 + _PHONG_FLOAT32 + ("float32 albedo",),
    brdf_feature("blinn-phong"): _PHONG_FLOAT64 + _PHONG_FLOAT32 + ("float32 Blinn-Phong lobes",),
    brdf_feature("normalized-blinn-phong"): _PHONG_FLOAT64 + _PHONG_FLOAT32 + ("float32 albedo",),
    brdf_feature("blinn-phong-exact"): _PHONG_FLOAT64 + _PHONG_FLOAT32 + ("float32 Blinn-Phong lobes",
                                                                           "float32 albedo"),
    brdf_feature("beckmann"): ("Beckmann D and G1", "Fresnel terms", "grazing BRDFs", "float32 grazing BRDFs",
                               "float32 albedo"),
    brdf_feature("ggx"): ("GGX D and Lambda", "Fresnel terms", "grazing BRDFs", "float32 grazing BRDFs",
                          "float32 albedo"),
    "point light": ("point light distances", "point light magnitudes", "float32 point lights", "Mitsuba point lights"),
    "spot light": ("spot cutoff", "Mitsuba spot cutoff"),
    "directional light": ("float32 cosine law", "Mitsuba grazing directional light"),
    "disk area light": ("disk lights", "float32 disk lights", "Mitsuba disk lights"),
    "rectangle area light": (),
    "sphere area light": (),
    "ambient light": (),
    brdf_feature("user"): (),  # a user BRDF: its own code, no built-in family's cases
    "mesh": ("tiny normals", "float32 normals", "Mitsuba vertex normals"),
    "Mitsuba images": ("Mitsuba float32 film",),
    "far geometry": ("Mitsuba huge planes",),
    "fog": (),
}
"""The one map from a scene feature to the stability case sets (:data:`CASE_SETS`) it selects; a
report of given scenes runs the sets of its features (:func:`scene_features`), the full report
every set. Features:

- ``"<family> BRDF"`` (:func:`brdf_feature`): a surface with that BRDF. The Phong family (phong,
  modified-phong and the three Blinn-Phongs) selects the exponent cases, Beckmann its D and G1, GGX
  its D, Lambda and G1, both microfacet families the Fresnel terms;
  every family its own grazing rows (``per_brdf`` sets) and, in float32, its albedo rows.
- ``"point light"``, ``"spot light"``, ``"directional light"``, ``"disk area light"``,
  ``"rectangle area light"``, ``"sphere area light"``, ``"ambient light"``: a light of that kind.
- ``"mesh"``: a triangle mesh (its vertex normals: the tiny-normal cases).
- ``"Mitsuba images"``: the scene's ``images`` check (Mitsuba renders it: its float32 film).
- ``"far geometry"``: a shape or light farther than :data:`FAR_GEOMETRY_M` from the origin (or
  that large): float32 hit points on huge planes.
- ``"fog"``: linear or exponential fog.

A feature with no sets (an empty tuple) has no stability cases of its own; the document says so."""

FAR_GEOMETRY_M = 1e3
"""Distance from the origin (m) beyond which a scene's geometry selects the huge-plane cases
(float32 hit points 1e3 m out carry absolute errors of ~6e-5 m)."""

_BRDF_OF_FEATURE = {brdf_feature(name): name for name in BRDFS}

_undefined = sorted({n for sets in FEATURE_CASES.values() for n in sets} - set(CASE_SETS))
if _undefined:  # a typo in the map would select nothing, silently
    raise AssertionError(f"FEATURE_CASES names unknown case sets: {_undefined}")


def _extent(scene: Any) -> float:
    """The largest distance from the origin (m) of a point of the scene's shapes and lights."""
    far = 0.0
    for shape in scene.shapes:
        if isinstance(shape, Rectangle):
            far = max(far, float(np.linalg.norm(shape.centre)) + 0.5 * math.hypot(*shape.size))
        elif isinstance(shape, (Disk, Sphere)):
            far = max(far, float(np.linalg.norm(shape.centre)) + shape.radius)
        elif isinstance(shape, Mesh) and shape.mesh is not None:
            far = max(far, float(np.max(np.linalg.norm(shape.mesh.vertices, axis=1), initial=0.0)))
    for light in scene.lights:
        if isinstance(light, (PointLight, SpotLight)):
            far = max(far, float(np.linalg.norm(light.position)))
    return far


def scene_features(scenes: Any) -> dict[str, list[str]]:
    """The features of :data:`FEATURE_CASES` the scenes have: feature -> the names of the scenes
    that have it, in the map's order.

    Parameters
    ----------
    scenes
        :class:`lightlab.scene.schema.Scene` objects.

    Examples
    --------
    >>> for feature, names in scene_features([load_scene("lambert_sphere"), load_scene("spotlight")]).items():
    ...     print(f"{feature}: {', '.join(names)}")
    lambert BRDF: lambert_sphere, spotlight
    point light: lambert_sphere
    spot light: spotlight
    Mitsuba images: lambert_sphere, spotlight
    """
    found: dict[str, list[str]] = {}

    def add(feature: str, scene: Any) -> None:
        names = found.setdefault(feature, [])
        if scene.name not in names:
            names.append(scene.name)

    for scene in scenes:
        shapes = {s.name: s for s in scene.shapes}
        for shape in scene.shapes:
            add(brdf_feature("user" if isinstance(shape.bsdf, UserBRDF) else shape.bsdf.name), scene)
            if isinstance(shape, Mesh):
                add("mesh", scene)
        for light in scene.lights:
            if isinstance(light, SpotLight):
                add("spot light", scene)
            elif isinstance(light, PointLight):
                add("point light", scene)
            elif isinstance(light, DirectionalLight):
                add("directional light", scene)
            elif isinstance(light, AmbientLight):
                add("ambient light", scene)
            elif isinstance(light, AreaLight):
                add(f"{shapes[light.shape].type} area light", scene)
        if "images" in scene.checks:
            add("Mitsuba images", scene)
        if _extent(scene) > FAR_GEOMETRY_M:
            add("far geometry", scene)
        if scene.fog is not None:
            add("fog", scene)
    unknown = sorted(set(found) - set(FEATURE_CASES))
    if unknown:
        raise AssertionError(f"scene features missing from FEATURE_CASES: {unknown}")
    return {f: found[f] for f in FEATURE_CASES if f in found}


def _selected_sets(features: Any) -> dict[str, list[str]]:
    """Case set -> the features that select it, in :data:`CASE_SETS` order."""
    by: dict[str, list[str]] = {}
    for feature in features:
        if feature not in FEATURE_CASES:
            raise ValueError(f"unknown scene feature {feature!r} (known: {', '.join(FEATURE_CASES)})")
        for name in FEATURE_CASES[feature]:
            by.setdefault(name, []).append(feature)
    return {name: by[name] for name in CASE_SETS if name in by}


def _summary(cases: list[dict], status: str, t0: float) -> dict:
    verdicts = [c["verdict"] for c in cases]
    groups: dict[str, int] = {}
    for c in cases:
        groups[c["group"]] = groups.get(c["group"], 0) + 1
    return {
        "cases": len(cases), "ok": verdicts.count("ok"), "failed": verdicts.count("fail"),
        "data": verdicts.count("data"), "groups": groups, "mitsuba": status,
        "findings": [f"{c['name']}: {c['finding']}" for c in cases if _mitsuba_measured(c) or c["verdict"] == "data"],
        "seconds": time.perf_counter() - t0,
    }


def _part_cases(kind: str, name: str, families: tuple[str, ...], spp_list: tuple[int, ...]) -> list[dict]:
    if kind == "lightlab":
        return lightlab_cases()
    if kind == "float32":
        return float32_cases()
    if kind == "mitsuba":
        return MITSUBA_PARTS[name](spp_list)
    return CASE_SETS[name].build(families, spp_list)


def stability_unit(kind: str, name: str, families: tuple[str, ...], spp_list: tuple[int, ...]) -> dict:
    """One unit of the suite (:mod:`lightlab.execution`): ``kind`` ``"lightlab"`` (every float64
    case), ``"float32"``, ``"mitsuba"`` (the part ``name`` of :data:`MITSUBA_PARTS`) or ``"set"`` (the
    case set ``name`` of :data:`CASE_SETS`, for ``families``). Mitsuba's cases carry the CPU of the
    worker that measured them. Returns ``{"cases": [...]}``."""
    cases = _part_cases(kind, name, families, spp_list)
    if kind == "mitsuba" or (kind == "set" and CASE_SETS[name].kind == "mitsuba"):
        cpu = cpu_features()
        for c in cases:
            c["extra"] = dict(c["extra"]) | {"cpu": cpu}
    return {"cases": cases}


def run_stability(with_mitsuba: bool = True, spp_list: tuple[int, ...] = ACCUMULATION_SPP,
                  with_float32: bool = True, features: Any = None, session: Session | None = None,
                  progress: bool | None = False, label: str = "stability") -> dict:
    """Run the suite: ``{"cases": [...], "summary": {...}}`` (JSON-ready), and ``"selection"`` when
    ``features`` chose the cases.

    Parameters
    ----------
    with_mitsuba
        Also run the Mitsuba cases; if Mitsuba is unusable the summary says why
        (``summary["mitsuba"]``) and only lightlab's cases are run.
    spp_list
        Sample counts of the accumulation cases.
    with_float32
        Also run the ``float32`` group (:func:`float32_cases`, about 3 s).
    features
        None (default): the full suite. Otherwise a mapping feature -> scene names
        (:func:`scene_features`): only the case sets those features select (:data:`FEATURE_CASES`),
        each case tagged ``extra["case_set"]``; ``summary["mitsuba"]`` is ``"not selected"`` when no
        feature selects a Mitsuba set. The result's ``"selection"`` says why each ran::

            {"features": [{"feature", "scenes": [scene names], "case_sets": [set names]}],
             "case_sets": [{"name", "description", "kind": "float64"|"float32"|"mitsuba",
                            "selected_by": [features], "cases": number run}]}

        (``cases`` is 0 for a set left out: Mitsuba skipped or unusable, float32 off).
    session, progress, label
        Where the suite's units run (:func:`stability_unit`: lightlab's float64 cases, its float32
        cases, and each part of Mitsuba's, :data:`MITSUBA_PARTS`; with ``features``, each case set:
        :class:`lightlab.execution.Session`; default: this process) and their progress bar (default none).

    Raises
    ------
    ValueError
        A feature :data:`FEATURE_CASES` does not know.

    Examples
    --------
    >>> r = run_stability(with_mitsuba=False)
    >>> r["summary"]["failed"], r["summary"]["mitsuba"]
    (0, 'skipped')
    >>> r = run_stability(with_mitsuba=False, features={"spot light": ["spotlight"]})
    >>> [s["name"] for s in r["selection"]["case_sets"]], r["summary"]["mitsuba"]
    (['spot cutoff', 'Mitsuba spot cutoff'], 'skipped')
    """
    t0 = time.perf_counter()
    spp_list = tuple(spp_list)
    if features is not None:
        selected = _selected_sets(features)
        wants_mitsuba = any(CASE_SETS[n].kind == "mitsuba" for n in selected)
        status = "not selected" if not wants_mitsuba else "ran" if with_mitsuba else "skipped"
        parts = []
        for i, (name, by) in enumerate(selected.items()):
            cs = CASE_SETS[name]
            if cs.kind == "float64" or (cs.kind == "float32" and with_float32) or (cs.kind == "mitsuba" and with_mitsuba):
                families = tuple(_BRDF_OF_FEATURE[f] for f in by if f in _BRDF_OF_FEATURE) if cs.kind != "mitsuba" else ()
                parts.append((f"stability/{i:02d} {name}", "set", name, families))
    else:
        status = "ran" if with_mitsuba else "skipped"
        parts = [("stability/0 lightlab", "lightlab", "float64", ())]
        if with_float32:
            parts.append(("stability/1 float32", "float32", "float32", ()))
        if with_mitsuba:
            parts += [(f"stability/2.{i} Mitsuba {name}", "mitsuba", name, ()) for i, name in enumerate(MITSUBA_PARTS)]
    outcome = (session or Session()).run(
        [Unit(uid, stability_unit, (kind, name, families, spp_list)) for uid, kind, name, families in parts], label,
        progress=progress)
    by_part: dict[str, list[dict]] = {}
    for (uid, kind, name, _), record in zip(sorted(parts), outcome.records):
        if "error" in record:
            if kind == "mitsuba" or (kind == "set" and CASE_SETS[name].kind == "mitsuba"):
                if status == "ran":  # Mitsuba missing or unusable: report, keep lightlab's results
                    status = f"unavailable: {record['error']}"
                continue
            raise RuntimeError(f"stability: {name}: {record['error']}")
        by_part[uid] = record["result"]["cases"]
    cases = [c for uid, _, _, _ in sorted(parts) if uid in by_part for c in by_part[uid]]
    if features is None:
        return {"cases": cases, "summary": _summary(cases, status, t0)}
    rows = []
    ran = {name: len(by_part.get(uid, [])) for uid, _, name, _ in parts}
    for name, by in selected.items():
        cs = CASE_SETS[name]
        rows.append({"name": name, "description": cs.description, "kind": cs.kind, "selected_by": list(by),
                     "cases": ran.get(name, 0)})
    for uid, _, name, _ in parts:
        for c in by_part.get(uid, []):
            c["extra"] = dict(c["extra"]) | {"case_set": name}
    selection = {"features": [{"feature": f, "scenes": list(scenes), "case_sets": list(FEATURE_CASES[f])}
                              for f, scenes in features.items()],
                 "case_sets": rows}
    return {"cases": cases, "summary": _summary(cases, status, t0), "selection": selection}


def _mitsuba_measured(c: dict) -> bool:
    """Whether Mitsuba measured the case (its value may be null: an overflow, flagged in ``extra``)."""
    return c["mitsuba"] is not None or bool(c["extra"].get("mitsuba_overflow") or c["extra"].get("mitsuba_nan"))


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    return f"{x:.6g}"


def summary_lines(result: dict) -> list[str]:
    """One compact line per case, then a total line.

    Examples
    --------
    >>> r = {"cases": [_case("g", "x", "q", 1.0, 1.0, 1e-15)], "summary": {"cases": 1, "ok": 1, "failed": 0,
    ...      "data": 0, "mitsuba": "skipped"}}
    >>> summary_lines(r)[0]
    'ok   g/x: lightlab 1 truth 1 err 0 (tol 1e-15)'
    """
    lines = []
    for c in result["cases"]:
        line = (f"{c['verdict']:<4} {c['group']}/{c['name']}: lightlab {_fmt(c['lightlab'])} truth {_fmt(c['truth'])} "
                f"err {_fmt(c['lightlab_rel_error'])} (tol {'none' if c['tolerance'] is None else _fmt(c['tolerance'])})")
        if "truth_log10" in c["extra"]:
            line += (f" [truth {c['extra']['truth_mantissa']:.6g}e{c['extra']['truth_exponent']:+d}: "
                     f"{'above' if c['extra'].get('truth_overflow') else 'below'} float64]")
        if c["mitsuba"] is not None:
            line += f"; mitsuba {_fmt(c['mitsuba'])} err {_fmt(c['mitsuba_rel_error'])}"
        elif _mitsuba_measured(c):
            line += f"; mitsuba {'inf (overflow)' if c['extra'].get('mitsuba_overflow') else 'NaN'}"
        if c["group"] == "float32" and c["extra"].get("float64") is not None:
            line += f"; float64 {_fmt(c['extra']['float64'])} err {_fmt(c['extra'].get('float64_rel_error'))}"
        if c["overflow"]:
            line += "; overflow"
        if c["finding"]:
            line += f"; {c['finding']}"
        lines.append(line)
    s = result["summary"]
    lines.append(f"stability: {s['cases']} cases, {s['ok']} ok, {s['failed']} failed, {s['data']} data; "
                 f"mitsuba {s['mitsuba']}")
    return lines
