"""
Fog
===

The seed lecture's depth cueing: the radiance L reaching the eye from distance d is blended with
a fog colour c_fog,

.. math:: L' = f(d) \\, L + (1 - f(d)) \\, c_{fog},

with a fog factor f in [0, 1] (1: no fog, 0: only fog) that falls with the distance d (m):

- :func:`linear_fog_factor` ``f = (d_end - d) / (d_end - d_start)`` clamped to [0, 1].
- :func:`exponential_fog_factor` ``f = exp(-density d)`` (Beer-Lambert transmittance of a
  homogeneous absorbing medium, density = sigma_t in 1/m).
- :func:`apply_fog` the blend, broadcast over (..., 3).
- :class:`LinearFog`, :class:`ExponentialFog` the two as small value types with ``factor(d)``
  and ``apply(L, d)``.

Precision: float32 distances and radiances give float32 results, computed in float32 (the
renderer's float32 mode); anything else is computed in float64.

``c_fog`` is a radiance (W/m^2/sr, RGB) like L. Distances d are >= 0 (negative ones count as 0);
``d = inf`` gives f = 0 exactly (f = 1 for density 0), never NaN.

The exponential factor is the transmittance Mitsuba's ``homogeneous`` medium with albedo 0 gives
(exp(-sigma_t d)); the blend towards c_fog has no Mitsuba counterpart (that medium emits nothing).

References
----------
- OpenGL 2.1 specification, section 3.10 (``GL_LINEAR`` and ``GL_EXP`` fog).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lightlab.physics.arrays import float_dtype_of
from lightlab.physics.brdfs.base import as_colour

__all__ = [
    "linear_fog_factor",
    "exponential_fog_factor",
    "apply_fog",
    "LinearFog",
    "ExponentialFog",
]


def _number(value: Any, name: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def _check_linear(start: Any, end: Any) -> tuple[float, float]:
    start, end = _number(start, "start"), _number(end, "end")
    if not (math.isfinite(start) and start >= 0.0):
        raise ValueError(f"start must be finite and >= 0, got {start!r}")
    if not (math.isfinite(end) and end > start):
        raise ValueError(f"end must be finite and > start ({start:g}), got {end!r}")
    return start, end


def _check_density(density: Any) -> float:
    density = _number(density, "density")
    if not (math.isfinite(density) and density >= 0.0):
        raise ValueError(f"density must be finite and >= 0, got {density!r}")
    return density


def linear_fog_factor(d: Any, start: float, end: float) -> np.ndarray:
    """Linear fog factor ``(end - d) / (end - start)`` clamped to [0, 1].

    Parameters
    ----------
    d
        Distances (...) from the eye, m.
    start, end
        Distances where the fog begins (f = 1) and where it is total (f = 0), m;
        ``0 <= start < end``, both finite.

    Returns
    -------
    numpy.ndarray
        (...) factor: 1 for d <= start, 0 for d >= end (and d = inf).

    Examples
    --------
    >>> [float(f) for f in linear_fog_factor([0.0, 1.0, 2.0, 3.0, np.inf], 1.0, 3.0)]
    [1.0, 1.0, 0.5, 0.0, 0.0]
    """
    start, end = _check_linear(start, end)
    d = np.asarray(d, dtype=float_dtype_of(d))
    return np.clip((end - d) / (end - start), 0.0, 1.0)


def exponential_fog_factor(d: Any, density: float) -> np.ndarray:
    """Exponential fog factor ``exp(-density d)``.

    Parameters
    ----------
    d
        Distances (...) from the eye, m (negative ones count as 0).
    density
        Extinction coefficient, 1/m, finite and >= 0. Density 0 gives 1 everywhere, also at
        d = inf (no fog; the product 0 * inf is not formed).

    Examples
    --------
    >>> [round(float(f), 12) for f in exponential_fog_factor([0.0, 1.0, np.inf], math.log(2.0))]
    [1.0, 0.5, 0.0]
    >>> float(exponential_fog_factor(np.inf, 0.0))
    1.0
    """
    density = _check_density(density)
    d = np.asarray(d, dtype=float_dtype_of(d))
    if density == 0.0:
        return np.ones_like(d)
    return np.exp(-density * np.maximum(d, 0.0))


def apply_fog(L: Any, f: Any, colour: Any) -> np.ndarray:
    """Blend radiance with the fog colour: ``f L + (1 - f) c_fog``.

    Parameters
    ----------
    L
        (..., 3) radiance, W/m^2/sr.
    f
        (...) fog factor in [0, 1] (broadcast against ``L[..., 0]``).
    colour
        c_fog, W/m^2/sr, scalar or RGB (finite, >= 0).

    Returns
    -------
    numpy.ndarray
        (..., 3). Where f = 0 the result is exactly c_fog (even for an infinite L), where f = 1
        exactly L.

    Examples
    --------
    >>> [float(c) for c in apply_fog([1.0, 0.0, 0.5], 0.5, [0.0, 1.0, 0.5])]
    [0.5, 0.5, 0.5]
    """
    L = np.asarray(L, dtype=float_dtype_of(L))
    c = np.asarray(as_colour(colour, "colour"), dtype=L.dtype)
    if L.shape[-1:] != (3,):
        raise ValueError(f"L must have shape (..., 3), got {L.shape}")
    f = np.asarray(f, dtype=L.dtype)[..., None]
    with np.errstate(invalid="ignore"):
        fL = np.where(f > 0.0, f * L, 0.0)
    if L.dtype == np.float64:
        return fL + (1.0 - f) * c
    # float32: a radiance saturated at the largest float stays saturated where it shows through
    big = float(np.finfo(L.dtype).max)
    with np.errstate(over="ignore"):
        return np.where((L >= big) & (f > 0.0), big, np.minimum(fL + (1.0 - f) * c, big))


@dataclass(frozen=True)
class LinearFog:
    """Linear fog between ``start`` and ``end`` (m) towards ``colour`` (W/m^2/sr).

    Parameters
    ----------
    start, end
        ``0 <= start < end``, m, finite.
    colour
        c_fog, scalar or RGB, W/m^2/sr.

    Examples
    --------
    >>> fog = LinearFog(10.0, 20.0, colour=1.0)
    >>> float(fog.factor(15.0)), [float(c) for c in fog.apply([0.0, 0.0, 0.0], 15.0)]
    (0.5, [0.5, 0.5, 0.5])
    """

    start: float
    end: float
    colour: Any = 1.0

    def __post_init__(self) -> None:
        start, end = _check_linear(self.start, self.end)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)
        object.__setattr__(self, "colour", as_colour(self.colour, "colour"))

    def factor(self, d: Any) -> np.ndarray:
        """:func:`linear_fog_factor` at distances d (m).

        Examples
        --------
        >>> float(LinearFog(0.0, 1.0).factor(np.inf))
        0.0
        """
        return linear_fog_factor(d, self.start, self.end)

    def apply(self, L: Any, d: Any) -> np.ndarray:
        """Fogged radiance (..., 3) for radiance L (..., 3) seen from distances d (...).

        Examples
        --------
        >>> [float(c) for c in LinearFog(1.0, 2.0, colour=0.25).apply([1.0, 1.0, 1.0], 5.0)]
        [0.25, 0.25, 0.25]
        """
        return apply_fog(L, self.factor(d), self.colour)


@dataclass(frozen=True)
class ExponentialFog:
    """Exponential fog ``exp(-density d)`` towards ``colour`` (W/m^2/sr).

    Parameters
    ----------
    density
        1/m, finite and >= 0.
    colour
        c_fog, scalar or RGB, W/m^2/sr.

    Examples
    --------
    >>> fog = ExponentialFog(math.log(2.0), colour=0.0)
    >>> [round(float(c), 12) for c in fog.apply([1.0, 2.0, 4.0], 1.0)]
    [0.5, 1.0, 2.0]
    """

    density: float
    colour: Any = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "density", _check_density(self.density))
        object.__setattr__(self, "colour", as_colour(self.colour, "colour"))

    def factor(self, d: Any) -> np.ndarray:
        """:func:`exponential_fog_factor` at distances d (m).

        Examples
        --------
        >>> float(ExponentialFog(1.0).factor(np.inf))
        0.0
        """
        return exponential_fog_factor(d, self.density)

    def apply(self, L: Any, d: Any) -> np.ndarray:
        """Fogged radiance (..., 3) for radiance L (..., 3) seen from distances d (...).

        Examples
        --------
        >>> [float(c) for c in ExponentialFog(1.0, colour=2.0).apply([0.0, 0.0, 0.0], np.inf)]
        [2.0, 2.0, 2.0]
        """
        return apply_fog(L, self.factor(d), self.colour)
