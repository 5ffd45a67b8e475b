"""
BRDFs
=====

lightlab's BRDF family, each a small frozen value type (:class:`lightlab.physics.brdfs.base.BRDF`) with
``eval(wi, wo)`` in the local shading frame, returning f in 1/sr (RGB), zero below the horizon:

========================  ============================================================  ========
name                      f                                                             module
========================  ============================================================  ========
lambert                   kd / pi                                                       lambert
phong                     kd / pi + ks (r.wo)^m                                          phong
modified-phong            kd / pi + ks (m+2)/(2 pi) (r.wo)^m                             phong
blinn-phong               kd / pi + ks (n.h)^m                                           blinn_phong
normalized-blinn-phong    kd / pi + ks (m+8)/(8 pi) (n.h)^m                              blinn_phong
blinn-phong-exact         kd / pi + ks (m+2)(m+4)/(8 pi (2^(-m/2)+m)) (n.h)^m            blinn_phong
beckmann                  kd / pi + ks F D G1 G1 / (4 cos_i cos_o)                       beckmann
ggx                       kd / pi + ks F D G2 / (4 cos_i cos_o), GGX D, Smith G2         ggx
========================  ============================================================  ========

The microfacet BRDFs (beckmann, ggx) take a Fresnel term F (:mod:`.fresnel`; F = 1 by default):
``fresnel = "schlick"`` with ``f0`` or ``"conductor"`` with ``eta``, ``k``.

- :data:`BRDFS` the registry (name -> class); :func:`make_brdf` the dispatcher;
  :func:`parameter_names`, :func:`parameter_kind` (how a scene file gives each parameter).

Units: lightlab works in physical units. The lecture's ``L = kd (n.l) E_L`` folds a factor 1/pi
into the light's "E_L": its E_L is the physical irradiance of a perpendicular surface divided by
pi (E_perp = pi E_L, :func:`lightlab.physics.illumination.physical_irradiance`); here
``L = f E_perp cos(theta_i)`` with f = kd / pi and E_perp in W/m^2.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from lightlab.physics.brdfs.base import BRDF
from lightlab.physics.brdfs.beckmann import Beckmann
from lightlab.physics.brdfs.blinn_phong import BlinnPhong, BlinnPhongExact, NormalizedBlinnPhong
from lightlab.physics.brdfs.ggx import GGX
from lightlab.physics.brdfs.lambert import Lambert
from lightlab.physics.brdfs.phong import ModifiedPhong, Phong

__all__ = ["BRDF", "BRDFS", "make_brdf", "parameter_names", "parameter_kind"]

BRDFS: dict[str, type[BRDF]] = {
    cls.name: cls
    for cls in (Lambert, Phong, ModifiedPhong, BlinnPhong, NormalizedBlinnPhong, BlinnPhongExact, Beckmann, GGX)
}
"""Built-in BRDFs by name."""


def parameter_names(name: str) -> tuple[str, ...]:
    """Parameters a built-in BRDF accepts.

    Examples
    --------
    >>> parameter_names("blinn-phong")
    ('kd', 'ks', 'exponent')
    """
    return tuple(f.name for f in dataclasses.fields(BRDFS[name]))


def parameter_kind(name: str, key: str) -> str | tuple[str, ...]:
    """How a parameter of a built-in BRDF is given: ``"colour"`` (kd, ks: scalar, RGB or, in a scene
    file, a spectrum), ``"rgb"`` (a scalar or RGB triple that is no colour of light: f0, eta, k),
    ``"positive"`` (> 0: alpha), ``"number"`` (>= 0: exponent), or the tuple of allowed strings.

    Examples
    --------
    >>> parameter_kind("ggx", "masking"), parameter_kind("ggx", "eta"), parameter_kind("phong", "exponent")
    (('separable', 'height-correlated'), 'rgb', 'number')
    """
    cls = BRDFS[name]
    choices = getattr(cls, "choices", {})
    if key in choices:
        return tuple(choices[key])
    if key in ("kd", "ks"):
        return "colour"
    if key in getattr(cls, "rgb_parameters", ()):
        return "rgb"
    return "positive" if key == "alpha" else "number"


def make_brdf(name: str, **params: Any) -> BRDF:
    """Build a built-in BRDF by name.

    Parameters
    ----------
    name
        One of :data:`BRDFS`.
    **params
        ``kd``, ``ks`` (scalar or RGB) and ``exponent`` or ``alpha`` as the family takes; the
        microfacet BRDFs also ``fresnel``, ``f0``, ``eta``, ``k``, and ggx ``masking``.

    Raises
    ------
    ValueError
        Unknown name, unknown parameter or an out-of-range value (one line naming it).

    Examples
    --------
    >>> make_brdf("modified-phong", exponent=1e6).exponent
    1000000.0
    >>> make_brdf("lambert", exponent=3)
    Traceback (most recent call last):
    ...
    ValueError: lambert: unknown parameter 'exponent' (allowed: kd, ks)
    """
    if name not in BRDFS:
        raise ValueError(f"unknown BRDF {name!r} (allowed: {', '.join(BRDFS)})")
    allowed = parameter_names(name)
    for key in params:
        if key not in allowed:
            raise ValueError(f"{name}: unknown parameter {key!r} (allowed: {', '.join(allowed)})")
    try:
        return BRDFS[name](**params)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None
