"""
Beckmann microfacet
===================

Single-scattering microfacet BRDF with the Beckmann distribution; Fresnel = 1 by default (a perfect
conductor, Mitsuba's ``roughconductor`` with ``material = "none"``), or Schlick's or the exact
conductor Fresnel term (:class:`lightlab.physics.brdfs.microfacet.Microfacet`):

.. math:: f = F(\\omega_i \\cdot h) D(h) G_1(\\omega_i) G_1(\\omega_o) / (4 \\cos\\theta_i \\cos\\theta_o)

- D(h) = exp(-tan^2 theta_h / alpha^2) / (pi alpha^2 cos^4 theta_h) (Beckmann & Spizzichino 1963;
  Walter et al. 2007, "Microfacet models for refraction through rough surfaces", eq. 25).
- G1 in Walter's rational approximation of the Smith Beckmann masking (Walter et al. 2007,
  eq. 27), the one Mitsuba 3 uses: a = 1 / (alpha tan theta);
  G1 = (3.535 a + 2.181 a^2) / (1 + 2.276 a + 2.577 a^2) for a < 1.6, else 1. The exact Smith
  form 1 / (1 + Lambda) differs by up to about 0.4 %; :func:`smith_g1_exact` gives it.
- Beckmann <-> Blinn-Phong: alpha^2 = 2 / (m + 2), :func:`alpha_from_exponent`.

tan^2 theta_h is computed from the unnormalised half vector s = wi + wo as (s_x^2 + s_y^2) / s_z^2,
cos^4 theta_h as s_z^4 / |s|^4, with no trigonometric round trip.

- :class:`Beckmann`, :func:`beckmann_D`, :func:`smith_g1_walter`, :func:`smith_g1_exact`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from lightlab.physics.arrays import NUMPY, Vec3, float_dtype_of
from lightlab.physics.brdfs.microfacet import Microfacet

__all__ = ["Beckmann", "beckmann_D", "smith_g1_walter", "smith_g1_exact", "alpha_from_exponent"]


def alpha_from_exponent(m: float) -> float:
    """Beckmann roughness matching a Blinn-Phong exponent: alpha = sqrt(2 / (m + 2)) (Walter 2007).

    Examples
    --------
    >>> alpha_from_exponent(0.0)
    1.0
    """
    return math.sqrt(2.0 / (m + 2.0))


def beckmann_D(tan2: Any, cos2: Any, alpha: float, xp: Any = NUMPY) -> Any:
    """Beckmann normal distribution D(h), 1/sr (normalised so that the integral of D cos theta_h over the hemisphere of h is 1).

    Parameters
    ----------
    tan2
        tan^2 theta_h.
    cos2
        cos^2 theta_h.
    alpha
        RMS slope, > 0.

    Examples
    --------
    >>> round(float(beckmann_D(0.0, 1.0, 1.0)) * math.pi, 12)
    1.0
    """
    a2 = alpha * alpha
    if xp is NUMPY and float_dtype_of(tan2) == np.float32:
        return _beckmann_D_float32(tan2, cos2, a2)
    # exp(-x) underflows for x > 745; cut at 700 so that 0 / (tiny cos^4) never forms 0 / 0
    inside = tan2 < 700.0 * a2
    x = xp.where(inside, tan2 / a2, 0.0)
    cos4 = xp.maximum(cos2 * cos2, 1e-300)
    return xp.where(inside, xp.exp(-x) / (math.pi * a2 * cos4), 0.0)


_F32_MAX = float(np.finfo(np.float32).max)
_F32_TINY = float(np.finfo(np.float32).tiny)


def _beckmann_D_float32(tan2: np.ndarray, cos2: np.ndarray, a2: float) -> np.ndarray:
    """:func:`beckmann_D` in float32: exp(-x) underflows for x > 103, so the cut is at 87
    (exp(-87) = 1.6e-38, float32's smallest normal); cos^4 is floored there, and the peak
    1 / (pi alpha^2), beyond float32 for alpha < 3e-20, is capped at the largest float32."""
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        inside = tan2 < 87.0 * a2
        x = np.where(inside, tan2 / a2, 0.0)
        cos4 = np.maximum(cos2 * cos2, _F32_TINY)
        # exp(-x) / (pi alpha^2 cos^4) = exp(-x - log(pi alpha^2) - log(cos^4)): no 0 / 0, no inf / inf
        d = np.exp(-x - math.log(math.pi * a2) - np.log(cos4)) if a2 > 0 else np.full(tan2.shape, np.inf, np.float32)
        return np.where(inside, np.minimum(d, _F32_MAX), 0.0).astype(np.float32, copy=False)


def smith_g1_walter(cos_theta: Any, alpha: float, xp: Any = NUMPY) -> Any:
    """Smith masking G1 of a direction with polar cosine ``cos_theta``, Walter's rational form.

    Returns 1 at normal incidence and 0 at (or below) the horizon.

    Examples
    --------
    >>> float(smith_g1_walter(1.0, 0.3))
    1.0
    >>> float(smith_g1_walter(0.0, 0.3))
    0.0
    """
    c = xp.clip(cos_theta, 0.0, 1.0)
    s = xp.sqrt(xp.maximum(1.0 - c * c, 0.0))
    # a = 1 / (alpha tan theta) = c / (alpha s); a >= 1.6 -> 1 (includes s = 0)
    big = c >= 1.6 * alpha * s
    a = c / xp.where(big, 1.0, alpha * s)
    g = (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
    return xp.where(big, 1.0, g)


def smith_g1_exact(cos_theta: Any, alpha: float) -> np.ndarray:
    """Exact Smith masking for Beckmann, 1 / (1 + Lambda(a)), numpy only.

    Lambda = (erf(a) - 1) / 2 + exp(-a^2) / (2 a sqrt(pi)), a = 1 / (alpha tan theta).

    Examples
    --------
    >>> float(smith_g1_exact(1.0, 0.5))
    1.0
    >>> abs(float(smith_g1_exact(0.3, 0.5) - smith_g1_walter(0.3, 0.5))) < 5e-3
    True
    """
    c = np.clip(np.asarray(cos_theta, dtype=float), 0.0, 1.0)
    s = np.sqrt(np.maximum(1.0 - c * c, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(s > 0, c / (alpha * np.where(s > 0, s, 1.0)), np.inf)
        erf = np.vectorize(math.erf, otypes=[float])(np.where(np.isfinite(a), a, 0.0))
        lam = np.where(
            np.isfinite(a) & (a > 0),
            (erf - 1.0) / 2.0 + np.exp(-a * a) / (2.0 * np.where(a > 0, a, 1.0) * math.sqrt(math.pi)),
            0.0,
        )
        g = np.where(a > 0, 1.0 / (1.0 + lam), 0.0)
    return np.where(np.isinf(a), 1.0, g)


@dataclass(frozen=True)
class Beckmann(Microfacet):
    """Beckmann microfacet conductor; F = 1 by default (Mitsuba roughconductor, material "none").

    Parameters
    ----------
    alpha
        RMS microfacet slope (roughness), > 0; ``alpha_from_exponent(m)`` matches Blinn-Phong m.
    fresnel, f0, eta, k
        The Fresnel option (:class:`lightlab.physics.brdfs.microfacet.Microfacet`).

    Examples
    --------
    >>> b = Beckmann(alpha=0.5)
    >>> f = float(b.eval_grey([0, 0, 1.0], [0, 0, 1.0]))  # D(0) / 4 = 1 / (4 pi alpha^2)
    >>> round(f * 4 * math.pi * 0.25, 12)
    1.0
    """

    name: ClassVar[str] = "beckmann"

    def lobe(self, wi: Vec3, wo: Vec3, xp: Any = NUMPY) -> Any:
        """F D G1(wi) G1(wo) / (4 cos_i cos_o), 1/sr, for wi, wo above the horizon (a tuple of three
        for a chromatic F)."""
        sx, sy, sz = wi.x + wo.x, wi.y + wo.y, wi.z + wo.z
        t2 = sx * sx + sy * sy
        sz2 = sz * sz
        ok = (sz > 0) & (wi.z > 0) & (wo.z > 0)
        sz2_safe = xp.where(ok, sz2, 1.0)
        tan2 = t2 / sz2_safe
        cos2 = sz2_safe / (t2 + sz2_safe)
        D = beckmann_D(tan2, cos2, self.alpha, xp)
        G = smith_g1_walter(wi.z, self.alpha, xp) * smith_g1_walter(wo.z, self.alpha, xp)
        if xp is NUMPY and float_dtype_of(sz) == np.float32:
            # G1 / cos per direction (finite even where cos_i cos_o underflows float32), capped
            with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
                gi = smith_g1_walter(wi.z, self.alpha, xp) / xp.where(ok, wi.z, 1.0)
                go = smith_g1_walter(wo.z, self.alpha, xp) / xp.where(ok, wo.z, 1.0)
                v = np.minimum(np.minimum(D, _F32_MAX) * np.minimum(gi * go, _F32_MAX) / 4.0, _F32_MAX)
                return self.with_fresnel(xp.where(ok & (D > 0) & (gi * go > 0), v, 0.0),
                                         0.5 * xp.sqrt(t2 + sz2), xp)
        cos_io = xp.where(ok, wi.z * wo.z, 1.0)
        return self.with_fresnel(xp.where(ok, D * G / (4.0 * cos_io), 0.0), 0.5 * xp.sqrt(t2 + sz2), xp)
