"""
The energy check
================

For each distinct BRDF of the scene, two records:

1. **The albedo at normal incidence** computed by lightlab's energy engine
   (:func:`lightlab.checks.energy.engine.analyse_brdf`, a 2-D adaptive quadrature over the hemisphere) against a
   truth written here: closed forms for the Phong family with ``f = kd / pi + ks lobe``
   (rho(0) = kd + ks a(m)):

   - lambert: a = 0; phong (r.wo)^m: a = 2 pi / (m + 2); modified-phong (m+2)/(2 pi) (r.wo)^m:
     a = 1 (Lafortune & Willems 1994);
   - blinn-phong (n.h)^m: a = 8 pi (2^(-m/2) + m) / ((m + 2)(m + 4)); blinn-phong-exact: a = 1;
     normalized-blinn-phong (m+8)/(8 pi) (n.h)^m: a = (m+8)(2^(-m/2)+m) / ((m+2)(m+4)) (Giesen
     2009, "Derivation of Phong and Blinn-Phong BRDF normalization factors");
   - beckmann (Walter et al. 2007, eqs. 25 and 27): at normal incidence G1(wi) = 1 and wo is the
     mirror of n about h, so rho(0) = kd + ks 2 pi int_0^{pi/4} D(theta_h) G1(2 theta_h)
     cos(theta_h) sin(theta_h) d theta_h, a 1-D integral evaluated here by Gauss-Legendre (256
     nodes on each of 16 panels, split at G1's branch point a = 1.6; converged to ~1e-15), independent of the engine's 2-D quadrature;
   - ggx (Walter et al. 2007, eq. 33; Heitz 2014): the same 1-D integral with the GGX D and
     G1(2 theta_h) = 2 cos 2t / (cos 2t + sqrt(cos^2 2t + alpha^2 sin^2 2t)) (either masking: at
     normal incidence Lambda(wi) = 0), Gauss-Legendre on panels graded geometrically towards both
     ends (GGX's peak of width alpha at 0, G1's turn-on within ~alpha of pi/4);
   - the microfacet BRDFs with a Fresnel term: no truth here (the verdict alone is judged).

   Tolerance :data:`lightlab.checks.energy.engine.ENERGY_TOLERANCE` (1e-7), the engine's own promise.
2. **The energy verdict**: lightlab's maximum albedo over incidence, and whether it conserves
   (max <= 1 + tolerance). Where the truth of record 1 exists, the record judges lightlab's verdict
   against the truth's: a BRDF whose closed-form albedo at normal incidence exceeds 1 must be found
   to gain energy (the seed's (m+8)/(8 pi) does, for every m); one whose closed form does not must be
   found to conserve. The row says which verdict was expected, so a PASS beside "gains energy"
   reads as "lightlab found the energy gain the closed form predicts". Without a truth (a user's
   BRDF) the record is the verdict itself: pass only when the BRDF conserves.

The BRDFs lightlab analyses are those of the rendered scene (``run.subject``), the truths those of
the declared one (``run.scene``), shape by shape.

- :func:`check_energy`, :func:`albedo_normal_incidence`.
"""

from __future__ import annotations

import math

import numpy as np

from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord
from lightlab.checks.energy.engine import ENERGY_TOLERANCE, analyse_brdf

__all__ = ["check_energy", "albedo_normal_incidence"]

_ANGLES = [float(a) for a in np.linspace(0.0, 89.9, 19)]


def _lobe_albedo_beckmann(alpha: float) -> float:
    """2 pi int_0^{pi/4} D(t) G1(2t) cos t sin t dt, Beckmann D and Walter's G1 written here."""
    x, w = np.polynomial.legendre.leggauss(256)
    kink = 0.5 * math.atan(1.0 / (1.6 * alpha))  # G1's branch point a = 1.6: a panel edge
    edges = np.unique(np.concatenate([np.linspace(0.0, kink, 9), np.linspace(kink, math.pi / 4, 9)]))
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        t = 0.5 * (b - a) * x + 0.5 * (a + b)
        tan2 = np.tan(t) ** 2
        D = np.exp(-tan2 / alpha ** 2) / (math.pi * alpha ** 2 * np.cos(t) ** 4)
        with np.errstate(divide="ignore"):
            aa = 1.0 / (alpha * np.tan(2 * t))
        G1 = np.where(aa < 1.6, (3.535 * aa + 2.181 * aa ** 2) / (1 + 2.276 * aa + 2.577 * aa ** 2), 1.0)
        total += 0.5 * (b - a) * float(np.sum(w * D * G1 * np.cos(t) * np.sin(t)))
    return 2 * math.pi * total


def _lobe_albedo_ggx(alpha: float) -> float:
    """2 pi int_0^{pi/4} D(t) G1(2t) cos t sin t dt, GGX D and Smith G1 written here."""
    x, w = np.polynomial.legendre.leggauss(64)
    steps = [alpha * 2.0**k for k in range(-2, 64) if alpha * 2.0**k < math.pi / 8]
    edges = np.unique([0.0, math.pi / 8, math.pi / 4] + steps + [math.pi / 4 - s for s in steps])
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        t = 0.5 * (b - a) * x + 0.5 * (a + b)
        c, s = np.cos(t), np.sin(t)
        D = alpha**2 / (math.pi * (alpha**2 * c * c + s * s) ** 2)  # alpha^2 / (pi cos^4 (alpha^2 + tan^2)^2)
        c2, s2 = np.cos(2 * t), np.sin(2 * t)
        G1 = 2 * c2 / (c2 + np.sqrt(c2 * c2 + alpha**2 * s2 * s2))
        total += 0.5 * (b - a) * float(np.sum(w * D * G1 * c * s))
    return 2 * math.pi * total


def albedo_normal_incidence(brdf) -> np.ndarray | None:
    """rho(0) per RGB channel from the closed forms above, or None for a BRDF without one.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> float(albedo_normal_incidence(make_brdf("normalized-blinn-phong", exponent=8.0))[1])  # 16 * 8.0625 / 120
    1.075
    >>> round(float(albedo_normal_incidence(make_brdf("phong", exponent=2.0, ks=0.5))[1]), 12)  # 0.5 * 2 pi / 4
    0.785398163397
    >>> round(float(albedo_normal_incidence(make_brdf("ggx", alpha=1.0))[1]), 12)  # 1 - ln 2
    0.30685281944
    """
    name = getattr(brdf, "name", None)
    m = getattr(brdf, "exponent", None)
    lobes = {
        "lambert": lambda: 0.0,
        "phong": lambda: 2 * math.pi / (m + 2),
        "modified-phong": lambda: 1.0,
        "blinn-phong": lambda: 8 * math.pi * (2 ** (-m / 2) + m) / ((m + 2) * (m + 4)),
        "blinn-phong-exact": lambda: 1.0,
        "normalized-blinn-phong": lambda: (m + 8) * (2 ** (-m / 2) + m) / ((m + 2) * (m + 4)),
        "beckmann": lambda: _lobe_albedo_beckmann(float(brdf.alpha)),
        "ggx": lambda: _lobe_albedo_ggx(float(brdf.alpha)),
    }
    if name not in lobes or not hasattr(brdf, "kd") or getattr(brdf, "fresnel", "none") != "none":
        return None
    a = lobes[name]()
    return np.asarray(brdf.kd, float) + (np.asarray(brdf.ks, float) * a if brdf.has_lobe else 0.0)


def _label(brdf) -> str:
    params = ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}"
                       for k, v in sorted(getattr(brdf, "params", {}).items()))
    return f"{getattr(brdf, 'name', type(brdf).__name__)} ({params})" if params else str(getattr(brdf, "name", "BRDF"))


def check_energy(run: SceneRun) -> list[CheckRecord]:
    """Two records per distinct BRDF: the albedo at normal incidence against its truth, and the
    energy verdict (against the truth's where there is one)."""
    out = []
    seen = set()
    for declared, rendered in zip(run.scene.shapes, run.subject.shapes):
        key = (repr(declared.bsdf), repr(rendered.bsdf))
        if key in seen:
            continue
        seen.add(key)
        rep = analyse_brdf(rendered.bsdf, angles_deg=_ANGLES)
        a0 = np.atleast_1d(np.asarray(rep.albedo[0], float))
        label = _label(declared.bsdf)
        data = {"shape": declared.name, "brdf": getattr(declared.bsdf, "name", ""),
                "params": dict(getattr(declared.bsdf, "params", {})), "report": rep.to_dict()}
        truth = albedo_normal_incidence(declared.bsdf)
        if truth is not None:
            err = float(np.max(np.abs(a0 - truth)))
            out.append(CheckRecord.judge("energy", err, ENERGY_TOLERANCE,
                                         metric=f"{label}: |albedo at normal incidence - closed form|", unit="1",
                                         detail=f"lightlab {float(np.max(a0)):.9f}, closed form "
                                                f"{float(np.max(truth)):.9f}", data=data | {"closed_form": truth.tolist()}))
            expected = "gains energy" if float(np.max(truth)) > 1.0 + ENERGY_TOLERANCE else "conserving"
            out.append(CheckRecord.judge(
                "energy", rep.max_albedo, 1.0 + rep.tolerance, passed=rep.verdict == expected,
                metric=f"{label}: lightlab's energy verdict matches the closed form's", unit="1",
                detail=f"lightlab: {rep.verdict} (max albedo {rep.max_albedo:.6f} at {rep.argmax_deg:.1f} deg); "
                       f"expected: {expected} (closed form at normal incidence {float(np.max(truth)):.6f})",
                truth="the closed-form albedo at normal incidence: above 1 must be found to gain energy",
                data={"shape": declared.name, "expected": expected, "verdict": rep.verdict}))
        else:
            out.append(CheckRecord.judge(
                "energy", rep.max_albedo, 1.0 + rep.tolerance, metric=f"{label}: max directional albedo over incidence",
                unit="1", detail=f"{rep.verdict} (max at {rep.argmax_deg:.1f} deg); no closed form: the BRDF itself is "
                                 "judged (conserving passes)",
                truth="energy conservation: the directional albedo may not exceed 1 at any incidence", data=data))
    return out
