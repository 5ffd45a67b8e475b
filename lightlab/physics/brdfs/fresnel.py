"""
Fresnel reflectance
===================

The Fresnel factor F of lightlab's microfacet BRDFs (:mod:`lightlab.physics.brdfs.microfacet`),
evaluated at the microfacet normal: ``cos = wi.h`` (for a reflection wi.h = wo.h). Closed forms,
written against the array namespace (:mod:`lightlab.physics.arrays`) so they run in numpy, numpy
float32 and Mitsuba's JIT:

- ``"none"``: F = 1 (a perfect reflector; Mitsuba's ``roughconductor`` with ``material = "none"``).
- ``"schlick"``: F = f0 + (1 - f0) (1 - cos)^5 (C. Schlick, "An inexpensive BRDF model for
  physically-based rendering", Computer Graphics Forum 13(3), 1994, eq. 24): f0 at normal incidence,
  1 at grazing incidence.
- ``"conductor"``: the exact unpolarised reflectance of a conductor of complex index of refraction
  eta + i k (relative to the outside medium), (R_s + R_p) / 2. The same quantity as pbrt-v4's
  ``FrComplex`` (complex arithmetic, src/pbrt/util/scattering.h) and Mitsuba 3's
  ``fresnel_conductor`` (include/mitsuba/render/fresnel.h, after K. D. Moeller, *Optics*, 1988),
  which Mitsuba's ``roughconductor`` with ``eta`` / ``k`` uses. At normal incidence it is
  ((eta - 1)^2 + k^2) / ((eta + 1)^2 + k^2); at grazing incidence 1.

The conductor form is Moeller's in real arithmetic, rearranged so that no step cancels: with
a + i b = sqrt((eta + i k)^2 - sin^2), t = eta^2 - k^2 - sin^2 (formed as (eta^2 - k^2 - 1) + cos^2, exact
for eta ~ 1) and A = a^2 + b^2 = sqrt(t^2 + 4 eta^2 k^2),

.. math:: a^2 = (A + t) / 2 = 2 \\eta^2 k^2 / (A - t), \\qquad b^2 = (A - t) / 2 = 2 \\eta^2 k^2 / (A + t)

(each taken in the form without cancellation, by the sign of t), and

.. math:: R_s = \\frac{(a - c)^2 + b^2}{(a + c)^2 + b^2}, \\qquad
          R_p = R_s \\frac{(a c - s^2)^2 + b^2 c^2}{(a c + s^2)^2 + b^2 c^2}

with c = cos, s^2 = 1 - c^2: Moeller's ``A + c^2 - 2 a c`` and ``A c^2 + s^4 - 2 a c s^2`` written as
sums of squares (they cancel badly near R = 1, e.g. silver or grazing incidence, in float32).

Parameters are RGB triples (:func:`lightlab.physics.brdfs.base.as_colour`); where all three channels
are equal F is computed once (an array), else once per channel (a tuple of three arrays, which
:meth:`lightlab.physics.brdfs.base.BRDF.lobe` returns as a chromatic lobe).

- :data:`FRESNEL_MODES`; :func:`fresnel_schlick`, :func:`fresnel_conductor` (the closed forms);
  :func:`check_fresnel` (parameter validation); :func:`fresnel_reflectance` (F of a mode, per channel).
"""

from __future__ import annotations

from typing import Any

from lightlab.physics.arrays import NUMPY
from lightlab.physics.brdfs.base import Colour, as_colour

__all__ = ["FRESNEL_MODES", "fresnel_schlick", "fresnel_conductor", "check_fresnel", "fresnel_reflectance"]

FRESNEL_MODES = ("none", "schlick", "conductor")
"""The values of a microfacet BRDF's ``fresnel`` parameter; "none" (F = 1) is the default."""

_USES = {"f0": "schlick", "eta": "conductor", "k": "conductor"}


def fresnel_schlick(cos: Any, f0: float, xp: Any = NUMPY) -> Any:
    """Schlick's approximation F = f0 + (1 - f0) (1 - cos)^5 (Schlick 1994), dimensionless.

    Parameters
    ----------
    cos
        Cosine of the angle between the incident direction and the microfacet normal (wi.h),
        clamped to [0, 1].
    f0
        Reflectance at normal incidence, in [0, 1].

    Examples
    --------
    >>> float(fresnel_schlick(1.0, 0.04)), float(fresnel_schlick(0.0, 0.04))
    (0.04, 1.0)
    """
    u = 1.0 - xp.clip(cos, 0.0, 1.0)
    u2 = u * u
    return f0 + (1.0 - f0) * (u2 * u2 * u)


def fresnel_conductor(cos: Any, eta: float, k: float, xp: Any = NUMPY) -> Any:
    """Exact unpolarised Fresnel reflectance of a conductor, index eta + i k, dimensionless.

    (R_s + R_p) / 2 in the cancellation-free real form of the module docstring (the same quantity as
    Mitsuba's ``fresnel_conductor`` and pbrt-v4's ``FrComplex``).

    Parameters
    ----------
    cos
        wi.h, clamped to [0, 1].
    eta, k
        Real and imaginary parts of the relative index of refraction, >= 0, not both 0.

    Examples
    --------
    >>> eta, k = 0.2, 3.0
    >>> bool(abs(float(fresnel_conductor(1.0, eta, k)) - ((eta - 1)**2 + k**2) / ((eta + 1)**2 + k**2)) < 1e-15)
    True
    >>> float(fresnel_conductor(0.0, eta, k))
    1.0
    """
    c = xp.clip(cos, 0.0, 1.0)
    c2 = c * c
    s2 = 1.0 - c2
    ek2 = 2.0 * (eta * k) ** 2  # 2 eta^2 k^2 (A^2 = t^2 + 2 * ek2)
    t = ((eta * eta - k * k) - 1.0) + c2  # eta^2 - k^2 - sin^2, without cancellation for eta ~ 1
    A = xp.sqrt(t * t + 2.0 * ek2)
    pos = t > 0
    a2 = xp.where(pos, 0.5 * (A + t), ek2 / xp.where(pos, 1.0, A - t))
    b2 = xp.where(pos, ek2 / xp.where(pos, A + t, 1.0), 0.5 * (A - t))
    a = xp.sqrt(a2)
    d = a - c
    e = a + c
    den_s = e * e + b2
    rs = (d * d + b2) / xp.where(den_s > 0, den_s, 1.0)
    ac = a * c
    b2c2 = b2 * c2
    num_p = (ac - s2) * (ac - s2) + b2c2
    den_p = (ac + s2) * (ac + s2) + b2c2
    rp = rs * num_p / xp.where(den_p > 0, den_p, 1.0)
    return 0.5 * (rs + rp)


def check_fresnel(fresnel: Any, f0: Any, eta: Any, k: Any) -> tuple[str, Colour | None, Colour | None, Colour | None]:
    """The Fresnel parameters of a microfacet BRDF, checked: (mode, f0, eta, k) with the colours as
    RGB tuples and the parameters the mode does not use as None.

    Raises
    ------
    ValueError
        An unknown mode, a parameter the mode needs but lacks or does not use, or a value out of range
        (f0 in [0, 1]; eta, k >= 0 and not both 0).

    Examples
    --------
    >>> check_fresnel("schlick", 0.04, None, None)
    ('schlick', (0.04, 0.04, 0.04), None, None)
    >>> check_fresnel("none", 0.04, None, None)
    Traceback (most recent call last):
    ...
    ValueError: f0 is used only with fresnel = "schlick" (got fresnel = "none")
    """
    if not isinstance(fresnel, str) or fresnel not in FRESNEL_MODES:
        raise ValueError(f"fresnel must be one of {', '.join(FRESNEL_MODES)}, got {fresnel!r}")
    given = {"f0": f0, "eta": eta, "k": k}
    for name, value in given.items():
        if value is not None and _USES[name] != fresnel:
            raise ValueError(f'{name} is used only with fresnel = "{_USES[name]}" (got fresnel = "{fresnel}")')
    out: dict[str, Colour | None] = {"f0": None, "eta": None, "k": None}
    for name, mode in _USES.items():
        if mode != fresnel:
            continue
        if given[name] is None:
            needed = " and ".join(n for n, m in _USES.items() if m == fresnel)
            raise ValueError(f'fresnel = "{fresnel}" needs {needed} (scalar or RGB)')
        out[name] = as_colour(given[name], name)
    if out["f0"] is not None and max(out["f0"]) > 1.0:
        raise ValueError(f"f0 must lie in [0, 1], got {f0!r}")
    if out["eta"] is not None and any(e == 0.0 and kk == 0.0 for e, kk in zip(out["eta"], out["k"])):
        raise ValueError("eta and k must not both be 0 (in any channel)")
    return fresnel, out["f0"], out["eta"], out["k"]


def fresnel_reflectance(fresnel: str, f0: Colour | None, eta: Colour | None, k: Colour | None, cos: Any,
                        xp: Any = NUMPY) -> Any:
    """F at ``cos`` = wi.h for checked parameters (:func:`check_fresnel`).

    Returns
    -------
    None, array or tuple
        None for ``"none"`` (F = 1: nothing to multiply), an array where every channel is equal, else a
        tuple of three arrays (R, G, B).

    Examples
    --------
    >>> fresnel_reflectance("none", None, None, None, 0.5) is None
    True
    >>> [round(float(v), 6) for v in fresnel_reflectance("schlick", (0.0, 0.5, 1.0), None, None, 0.0)]
    [1.0, 1.0, 1.0]
    """
    if fresnel == "none":
        return None
    if fresnel == "schlick":
        assert f0 is not None
        if len(set(f0)) == 1:
            return fresnel_schlick(cos, f0[0], xp)
        return tuple(fresnel_schlick(cos, f, xp) for f in f0)
    assert eta is not None and k is not None
    pairs = tuple(zip(eta, k))
    if len(set(pairs)) == 1:
        return fresnel_conductor(cos, eta[0], k[0], xp)
    return tuple(fresnel_conductor(cos, e, kk, xp) for e, kk in pairs)
