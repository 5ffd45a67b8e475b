"""
GGX (Trowbridge-Reitz) microfacet
=================================

Single-scattering microfacet BRDF with the GGX distribution (Trowbridge & Reitz 1975; Walter et al.
2007, "Microfacet models for refraction through rough surfaces", eqs. 33-34) and Smith masking
(E. Heitz, "Understanding the Masking-Shadowing Function in Microfacet-Based BRDFs", JCGT 3(2),
2014):

.. math:: f = k_d / \\pi + k_s \\, F(\\omega_i \\cdot h) \\, D(h) \\, G_2(\\omega_i, \\omega_o) / (4 \\cos\\theta_i \\cos\\theta_o)

- D(h) = alpha^2 / (pi cos^4 theta_h (alpha^2 + tan^2 theta_h)^2) (Walter 2007, eq. 33).
- Smith Lambda of GGX: Lambda(w) = (-1 + sqrt(1 + alpha^2 tan^2 theta)) / 2 (Heitz 2014);
  G1 = 1 / (1 + Lambda).
- ``masking = "separable"``: G2 = G1(wi) G1(wo) (Heitz 2014; what Mitsuba 3's
  ``roughconductor`` uses); ``"height-correlated"``: G2 = 1 / (1 + Lambda(wi) + Lambda(wo))
  (Heitz 2014).
- F: :mod:`lightlab.physics.brdfs.fresnel` (F = 1 by default).

Precision (no trigonometric round trip, no 0 / 0): with the unnormalised half vector s = wi + wo,
t2 = s_x^2 + s_y^2 and |s|^2 = t2 + s_z^2,

.. math:: D = 1 / (\\pi q_h^2), \\qquad q_h = \\alpha \\cos^2\\theta_h + \\sin^2\\theta_h / \\alpha
          = (\\alpha s_z^2 + t_2 / \\alpha) / |s|^2,

a sum of positive terms that is alpha at the peak (D = 1 / (pi alpha^2)) and 1 / alpha on the
horizon (D = alpha^2 / pi), finite for every half vector. Per direction w (cosine c = w_z,
r^2 = w_x^2 + w_y^2), q = sqrt(c^2 + alpha^2 r^2) = c sqrt(1 + alpha^2 tan^2 theta), so
c (1 + Lambda) = (c + q) / 2 and c Lambda = alpha^2 r^2 / (2 (c + q)); the masking term divided by
4 cos_i cos_o becomes

.. math:: \\frac{G_1(\\omega_i) G_1(\\omega_o)}{4 c_i c_o} = \\frac{1}{(c_i + q_i)(c_o + q_o)}, \\qquad
          \\frac{G_2^{hc}}{4 c_i c_o} = \\frac{1}{2 (c_o q_i + c_i q_o)}

(the second is the familiar "visibility" form of the height-correlated Smith GGX term), sums of
positive terms that stay finite at grazing angles where tan theta and Lambda diverge.

- :class:`GGX`, :func:`ggx_D`, :func:`smith_lambda_ggx`, :func:`smith_g1_ggx`, :data:`MASKINGS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from lightlab.physics.arrays import NUMPY, Vec3, float_dtype_of, float_max, float_tiny
from lightlab.physics.brdfs.fresnel import FRESNEL_MODES
from lightlab.physics.brdfs.microfacet import Microfacet

__all__ = ["GGX", "ggx_D", "smith_lambda_ggx", "smith_g1_ggx", "MASKINGS"]

MASKINGS = ("separable", "height-correlated")
"""The values of the GGX ``masking`` parameter (Heitz 2014: separable and height-correlated Smith G2)."""

def ggx_D(cos2: Any, sin2: Any, alpha: float, xp: Any = NUMPY) -> Any:
    """GGX normal distribution D(h), 1/sr (the integral of D cos theta_h over the hemisphere is 1).

    D = 1 / (pi (alpha cos^2 + sin^2 / alpha)^2) = alpha^2 / (pi cos^4 (alpha^2 + tan^2)^2).

    Parameters
    ----------
    cos2, sin2
        cos^2 theta_h and sin^2 theta_h (both given, so that neither is computed from the other:
        finite on the horizon and accurate near the peak).
    alpha
        Roughness, > 0.

    Examples
    --------
    >>> round(float(ggx_D(1.0, 0.0, 0.5)) * math.pi * 0.25, 12)  # the peak, 1 / (pi alpha^2)
    1.0
    >>> round(float(ggx_D(0.0, 1.0, 0.5)) * math.pi / 0.25, 12)  # the horizon, alpha^2 / pi
    1.0
    """
    q = alpha * cos2 + sin2 / alpha
    return 1.0 / (math.pi * q * q)


def _q(c: Any, r2: Any, alpha: float, xp: Any) -> Any:
    """q = sqrt(c^2 + alpha^2 r^2) = c sqrt(1 + alpha^2 tan^2 theta) of a direction (c = cos, r^2 = sin^2)."""
    return xp.sqrt(c * c + (alpha * alpha) * r2)


def smith_lambda_ggx(cos_theta: Any, alpha: float, xp: Any = NUMPY) -> Any:
    """Smith Lambda of GGX, (-1 + sqrt(1 + alpha^2 tan^2 theta)) / 2 (Heitz 2014).

    Computed as alpha^2 sin^2 / (2 c (c + q)), q = sqrt(c^2 + alpha^2 sin^2) (no cancellation where
    alpha tan theta is small); sin^2 = (1 - c)(1 + c). 0 at normal incidence; inf at (and below) the
    horizon.

    Examples
    --------
    >>> float(smith_lambda_ggx(1.0, 0.3))
    0.0
    >>> c = 0.6  # tan = 4/3: Lambda = (sqrt(1 + 16/9) - 1) / 2 at alpha = 1
    >>> round(float(smith_lambda_ggx(c, 1.0)), 12) == round((math.sqrt(1 + 16 / 9) - 1) / 2, 12)
    True
    """
    c = xp.clip(cos_theta, 0.0, 1.0)
    r2 = (1.0 - c) * (1.0 + c)
    q = _q(c, r2, alpha, xp)
    den = 2.0 * c * (c + q)
    with np.errstate(divide="ignore"):
        return xp.where(c > 0, (alpha * alpha) * r2 / xp.where(c > 0, den, 1.0), np.inf)


def smith_g1_ggx(cos_theta: Any, alpha: float, xp: Any = NUMPY) -> Any:
    """Smith masking of GGX, G1 = 1 / (1 + Lambda) = 2 c / (c + q), q = sqrt(c^2 + alpha^2 sin^2).

    1 at normal incidence, 0 at (or below) the horizon.

    Examples
    --------
    >>> float(smith_g1_ggx(1.0, 0.3)), float(smith_g1_ggx(0.0, 0.3))
    (1.0, 0.0)
    """
    c = xp.clip(cos_theta, 0.0, 1.0)
    r2 = (1.0 - c) * (1.0 + c)
    q = _q(c, r2, alpha, xp)
    return xp.where(c > 0, 2.0 * c / xp.where(c > 0, c + q, 1.0), 0.0)


@dataclass(frozen=True)
class GGX(Microfacet):
    """GGX (Trowbridge-Reitz) microfacet conductor with Smith masking.

    Parameters
    ----------
    alpha
        Roughness, > 0 (the width of D; alpha = 1 makes D uniform, 1 / pi).
    masking
        ``"separable"`` (G1(wi) G1(wo), the default, as Mitsuba's roughconductor) or
        ``"height-correlated"`` (1 / (1 + Lambda(wi) + Lambda(wo))).
    fresnel, f0, eta, k
        The Fresnel option (:class:`lightlab.physics.brdfs.microfacet.Microfacet`).

    Examples
    --------
    >>> g = GGX(kd=0.0, alpha=0.5)
    >>> f = float(g.eval_grey([0, 0, 1.0], [0, 0, 1.0]))  # D(0) / 4 = 1 / (4 pi alpha^2)
    >>> round(f * 4 * math.pi * 0.25, 12)
    1.0
    """

    masking: str = "separable"

    name: ClassVar[str] = "ggx"
    choices: ClassVar[dict[str, tuple[str, ...]]] = {"fresnel": FRESNEL_MODES, "masking": MASKINGS}

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.masking, str) or self.masking not in MASKINGS:
            raise ValueError(f"masking must be one of {', '.join(MASKINGS)}, got {self.masking!r}")

    def lobe(self, wi: Vec3, wo: Vec3, xp: Any = NUMPY) -> Any:
        """F D G2 / (4 cos_i cos_o), 1/sr, for wi, wo above the horizon (a tuple of three for a
        chromatic F)."""
        a = self.alpha
        sx, sy, sz = wi.x + wo.x, wi.y + wo.y, wi.z + wo.z
        ok = (sz > 0) & (wi.z > 0) & (wo.z > 0)
        # D depends on the direction of s only: s / max |s_k| keeps its squares from underflowing
        # (wi ~ -wo near the horizon); wi.h = |s| / 2 from the unscaled length
        m = xp.where(ok, xp.maximum(xp.maximum(xp.abs(sx), xp.abs(sy)), sz), 1.0)
        ux, uy, uz = sx / m, sy / m, sz / m
        t2 = ux * ux + uy * uy
        sz2 = uz * uz
        n2 = t2 + sz2  # >= 1 where ok
        cos_h = 0.5 * m * xp.sqrt(n2)
        if xp is NUMPY:
            return self.with_fresnel(self._lobe_numpy(wi, wo, t2, sz2, n2, ok), cos_h, xp)
        ci, co = wi.z, wo.z
        qi = _q(ci, wi.x * wi.x + wi.y * wi.y, a, xp)
        qo = _q(co, wo.x * wo.x + wo.y * wo.y, a, xp)
        qh = (a * sz2 + t2 / a) / n2
        D = 1.0 / (math.pi * xp.where(ok, qh * qh, 1.0))
        if self.masking == "separable":
            den = (ci + qi) * (co + qo)
        else:
            den = 2.0 * (co * qi + ci * qo)
        V = 1.0 / xp.where(ok, den, 1.0)
        return self.with_fresnel(xp.where(ok, D * V, 0.0), cos_h, xp)

    def _lobe_numpy(self, wi: Vec3, wo: Vec3, t2: np.ndarray, sz2: np.ndarray, n2: np.ndarray,
                    ok: np.ndarray) -> np.ndarray:
        """D G2 / (4 cos cos) in numpy, in the precision of the arrays (float64 or float32): the
        array-namespace formula where it stays in range; where it overflows (a peak 1 / (pi alpha^2)
        beyond range, alpha < 1e-154 in float64 or 3e-20 in float32, or a visibility term beyond it
        where both cosines are tiny) the same product in logarithms, capped at the largest float of the
        precision: never Inf or NaN. q = c sqrt(1 + alpha^2 tan^2) is formed as hypot(c, alpha r): no
        overflow of alpha^2 and no underflow of the squares."""
        ci, co = wi.z, wo.z
        dt = float_dtype_of(ci)
        big = float_max(dt)
        # an alpha beyond the precision's range enters as its largest float or smallest normal (the
        # peak, 1 / (pi alpha^2), is then beyond range too: capped)
        a = min(max(self.alpha, float_tiny(dt)), big)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore", under="ignore"):
            qi = np.hypot(ci, a * np.sqrt(wi.x * wi.x + wi.y * wi.y))
            qo = np.hypot(co, a * np.sqrt(wo.x * wo.x + wo.y * wo.y))
            qh = (a * sz2 + t2 / a) / n2
            if self.masking == "separable":
                bi, bo = ci + qi, co + qo
                direct = (1.0 / (math.pi * (qh * qh))) * ((1.0 / bi) * (1.0 / bo))
            else:
                den = 2.0 * (co * qi + ci * qo)
                direct = (1.0 / (math.pi * (qh * qh))) * (1.0 / den)
            v = np.minimum(direct, big)
            bad = ok & ~np.isfinite(direct)
            if np.any(bad):  # the product in logarithms where the direct one left the range
                q, c_i, c_o, q_i, q_o = (np.broadcast_to(x, bad.shape)[bad] for x in (qh, ci, co, qi, qo))
                if self.masking == "separable":
                    log_den = np.log(c_i + q_i) + np.log(c_o + q_o)
                else:
                    log_den = np.log(2.0 * c_o) + np.log(q_i + c_i * (q_o / c_o))  # 2 (c_o q_i + c_i q_o)
                log_v = -(math.log(math.pi) + 2.0 * np.log(q) + log_den)
                log_big = math.log(big)
                beyond = np.where(log_v >= log_big, big, np.minimum(np.exp(np.minimum(log_v, log_big)), big))
                v = np.array(np.broadcast_to(v, bad.shape))
                v[bad] = np.where(np.isnan(log_v), 0.0, beyond)
        return np.where(ok, v, 0.0).astype(dt, copy=False)
