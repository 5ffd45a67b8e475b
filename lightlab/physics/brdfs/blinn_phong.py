"""
Blinn-Phong
===========

Lobes around the normal in half-vector space, cos theta_h = n.h with h = (wi + wo) / |wi + wo|
(Blinn 1977). Three normalisations of ``(n.h)^m``:

- :class:`BlinnPhong` unnormalised, ``(n.h)^m``.
- :class:`NormalizedBlinnPhong` the seed's ``(m + 8) / (8 pi)`` (Akenine-Moller et al.,
  *Real-Time Rendering*). Its normal-incidence albedo is ``(m+8)(2^(-m/2)+m) / ((m+2)(m+4))``:
  above 1 for every m > 0, up to about 1.075 near m = 8 (the normalisation gains energy).
- :class:`BlinnPhongExact` ``(m + 2)(m + 4) / (8 pi (2^(-m/2) + m))``, exact at normal
  incidence (F. Giesen, "Derivation of Phong and Blinn-Phong BRDF normalization factors", 2009).
  At oblique incidence the albedo falls, towards about cos^2(theta_i) for large m.

The half vector is defined whenever both directions are strictly above the horizon
(wi_z + wo_z > 0); at wi = -wo (only possible on the horizon, where f = 0) the lobe is 0.
``1 - n.h`` is computed as ``(s_x^2 + s_y^2) / (|s| (|s| + s_z))`` for s = wi + wo, free of
cancellation near the normal.

Related: the Beckmann roughness with the same lobe width is alpha^2 = 2 / (m + 2)
(Walter et al. 2007), :func:`lightlab.physics.brdfs.beckmann.alpha_from_exponent`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from lightlab.physics.arrays import NUMPY, Vec3
from lightlab.physics.brdfs.base import BRDF, scaled_pow_cosine
from lightlab.physics.brdfs.phong import check_exponent

__all__ = [
    "BlinnPhong",
    "NormalizedBlinnPhong",
    "BlinnPhongExact",
    "one_minus_cos_half",
    "normalisation_rtr",
    "normalisation_exact",
    "albedo_normal_incidence_rtr",
]


def one_minus_cos_half(wi: Vec3, wo: Vec3, xp: Any = NUMPY) -> Any:
    """``1 - n.h`` for the half vector of wi and wo, without cancellation.

    Returns 1 (n.h = 0) where wi + wo = 0.

    Examples
    --------
    >>> float(one_minus_cos_half(Vec3(0.6, 0.0, 0.8), Vec3(-0.6, 0.0, 0.8)))
    0.0
    >>> round(float(one_minus_cos_half(Vec3(1.0, 0.0, 0.0), Vec3(0.0, 0.0, 1.0))), 12)  # 1 - cos 45 deg
    0.292893218813
    """
    sx, sy, sz = wi.x + wo.x, wi.y + wo.y, wi.z + wo.z
    t2 = sx * sx + sy * sy
    s = xp.sqrt(t2 + sz * sz)
    denom = s * (s + sz)
    safe = xp.where(denom > 0, denom, 1.0)
    return xp.where(denom > 0, t2 / safe, 1.0)


def normalisation_rtr(m: float) -> float:
    """The seed's Blinn-Phong normalisation (m + 8) / (8 pi), 1/sr (Real-Time Rendering).

    Examples
    --------
    >>> round(normalisation_rtr(0.0) * math.pi, 12)
    1.0
    """
    return (m + 8.0) / (8.0 * math.pi)


def normalisation_exact(m: float) -> float:
    """Exact normal-incidence normalisation (m+2)(m+4) / (8 pi (2^(-m/2) + m)), 1/sr (Giesen 2009).

    Written as ((m+2)/(8 pi)) ((m+4)/(2^(-m/2)+m)) so that neither factor overflows for huge m;
    2^(-m/2) underflows harmlessly to 0 for m > 2100.

    Examples
    --------
    >>> round(normalisation_exact(0.0) * math.pi, 12)  # m = 0 is Lambert
    1.0
    >>> round(normalisation_exact(1e300) / normalisation_rtr(1e300), 12)
    1.0
    """
    return ((m + 2.0) / (8.0 * math.pi)) * ((m + 4.0) / (2.0 ** (-m / 2.0) + m))


def albedo_normal_incidence_rtr(m: float) -> float:
    """Directional albedo at normal incidence of ``(m+8)/(8 pi) (n.h)^m``: (m+8)(2^(-m/2)+m)/((m+2)(m+4)).

    Examples
    --------
    >>> round(albedo_normal_incidence_rtr(8.0), 12)  # 16 * 8.0625 / 120
    1.075
    """
    return normalisation_rtr(m) / normalisation_exact(m)


@dataclass(frozen=True)
class BlinnPhong(BRDF):
    """Unnormalised Blinn-Phong, f = kd / pi + ks (n.h)^m.

    Parameters
    ----------
    exponent
        Blinn-Phong exponent m >= 0 (any float, e.g. 1e6).

    Examples
    --------
    >>> float(BlinnPhong(exponent=100).eval_grey([0.6, 0, 0.8], [-0.6, 0, 0.8]))
    1.0
    """

    exponent: float = 32.0

    name: ClassVar[str] = "blinn-phong"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "exponent", check_exponent(self.exponent))

    def normalisation(self) -> float:
        """Factor in front of (n.h)^m, 1/sr: 1 for the unnormalised model."""
        return 1.0

    def lobe(self, wi: Vec3, wo: Vec3, xp: Any = NUMPY) -> Any:
        """``C (n.h)^m`` (1/sr)."""
        return scaled_pow_cosine(self.normalisation(), one_minus_cos_half(wi, wo, xp), self.exponent, xp)


@dataclass(frozen=True)
class NormalizedBlinnPhong(BlinnPhong):
    """The seed's normalised Blinn-Phong, f = kd / pi + ks (m + 8) / (8 pi) (n.h)^m.

    Examples
    --------
    >>> round(float(NormalizedBlinnPhong(exponent=8).eval_grey([0, 0, 1.0], [0, 0, 1.0])) * math.pi, 12)
    2.0
    """

    name: ClassVar[str] = "normalized-blinn-phong"

    def normalisation(self) -> float:
        """(m + 8) / (8 pi)."""
        return normalisation_rtr(self.exponent)


@dataclass(frozen=True)
class BlinnPhongExact(BlinnPhong):
    """Blinn-Phong with the exact normal-incidence normalisation (Giesen 2009).

    Examples
    --------
    >>> round(float(BlinnPhongExact(exponent=0).eval_grey([0, 0, 1.0], [0.6, 0, 0.8])) * math.pi, 12)
    1.0
    """

    name: ClassVar[str] = "blinn-phong-exact"

    def normalisation(self) -> float:
        """(m+2)(m+4) / (8 pi (2^(-m/2) + m))."""
        return normalisation_exact(self.exponent)
