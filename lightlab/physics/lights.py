"""
Lights
======

The seed lecture's light sources in physical (SI) units, each a small frozen value type with
vectorised methods over (..., 3) arrays of world points:

- :class:`PointLight` positional light (homogeneous w = 1) of radiant intensity I (W/sr).
- :class:`DirectionalLight` light at infinity (homogeneous w = 0): irradiance E (W/m^2) on a
  surface perpendicular to the beam; ``direction`` is the direction the light *travels*
  (Mitsuba's ``directional`` emitter).
- :class:`SpotLight` positional light of peak intensity I (W/sr) shaped by a profile:

  - :class:`CosineProfile` the seed's ``max(-l.s, 0)^m`` (s the spot axis, l the unit direction
    from the lit point to the light, so ``-l.s`` is the cosine of the angle off the axis).
  - :class:`MitsubaProfile` Mitsuba 3's ``spot``: 1 up to ``beam_width``, then linear *in angle*
    down to 0 at ``cutoff_angle`` (half-angles in degrees).

- :class:`AmbientLight` the seed's uniform ambient irradiance E_amb (W/m^2).
- :class:`Attenuation` the seed's ``1 / (kc + kl d + kq d^2)`` distance falloff.
- :class:`Illumination` what a light delivers at a point: ``wi``, ``distance``, ``E_perp``.
- :func:`light_from_homogeneous` a point or directional light from an OpenGL-style 4-vector.

Conventions
-----------
``illuminate(x)`` returns, for world points x (..., 3):

- ``wi`` (..., 3) the unit direction *from x towards the light* (for a directional light
  ``-direction``);
- ``distance`` (...) the distance d to the light in metres (``inf`` for a directional light);
- ``E_perp`` (..., 3) the irradiance (W/m^2, RGB) on a surface at x perpendicular to ``wi``:
  ``I * profile / d^2`` (inverse-square law), or ``I * profile / (kc + kl d + kq d^2)`` when an
  :class:`Attenuation` is given.

The irradiance on a surface with unit normal n is ``E_perp * max(n.wi, 0)`` (the cosine law), see
``irradiance_at(x, n)``. (The method is not called ``irradiance`` because that is the name of the
directional and ambient lights' parameter, as in Mitsuba.)

Physical inverse square is the default: no attenuation object means ``E_perp = I / d^2``, which
equals ``Attenuation(0, 0, 1)``. With an attenuation, the light's intensity is divided by
``kc + kl d + kq d^2`` instead of ``d^2``; that models no physical emitter (its flux through a
sphere of radius d depends on d), so ``flux()`` always reports the flux of the physical light.

Singular limit: at a point exactly at a positional light (d = 0) the direction is undefined and the
irradiance infinite. lightlab returns ``wi = (0, 0, 1)`` there and divides by
``max(d^2, D2_MIN)`` (or ``max(kc + kl d + kq d^2, D2_MIN)``) with ``D2_MIN = 1e-300``, capping the
result at the largest float: huge but finite, never NaN or Inf, and no floating-point warnings.

Precision: ``illuminate`` and ``irradiance_at`` take ``dtype=np.float32`` (float64 by default);
every operation then runs in float32, D2_MIN becomes float32's smallest normal (1.2e-38) and
results are capped at the largest float32 (3.4e38). A light whose intensity or irradiance is
itself beyond float32's range saturates: every nonzero E_perp is that largest float (saturated
values stay saturated downstream, and the renderer reports ``overflow``). The profiles follow the
precision of the arrays they are given.

Units relative to the lecture: the lecture's ``L = kd (n.l) E_L`` folds the Lambertian 1/pi into
its light value, ``E_L = E_perp / pi``; here ``L = kd / pi * E_perp * cos(theta_i)`` (see
:mod:`lightlab.physics.illumination`).

References
----------
- Mitsuba 3 plugin documentation, emitters ``point``, ``directional``, ``spot``, ``constant``
  (https://mitsuba.readthedocs.io/en/stable/src/generated/plugins_emitters.html).
- Mitsuba 3 source, ``src/emitters/spot.cpp``, ``falloff_curve`` (1 for cos theta >= cos b,
  ``(c - acos(cos theta)) / (c - b)`` otherwise, 0 unless cos theta > cos c).
- M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering*, 4th ed., chapter 12
  (point and spot lights, their power).
- D. R. Warn, "Lighting controls for synthetic images", SIGGRAPH 1983 (the cos^m spot).
- OpenGL 2.1 specification, section 2.14.1 (``GL_POSITION``: w = 0 is a directional light whose
  xyz points towards the light).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple

import numpy as np

from lightlab.physics.arrays import as_float_array, dot_rows, float_dtype, float_dtype_of, float_max, max_abs_rows, norm_rows
from lightlab.physics.brdfs.base import as_colour, pow_cosine

__all__ = [
    "D2_MIN",
    "Illumination",
    "Attenuation",
    "Light",
    "PointLight",
    "DirectionalLight",
    "SpotProfile",
    "CosineProfile",
    "MitsubaProfile",
    "SpotLight",
    "AmbientLight",
    "light_from_homogeneous",
]

D2_MIN = 1e-300
"""Smallest denominator of the inverse-square law (m^2): distances below 1e-150 m count as 1e-150 m."""

_FLOAT_MAX = float(np.finfo(float).max)
_WI_AT_LIGHT = (0.0, 0.0, 1.0)


# -- parameter validation -------------------------------------------------------------------------
def _as_point(value: Any, name: str) -> tuple[float, float, float]:
    try:
        items = [float(c) for c in value]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of three numbers, got {value!r}") from None
    if len(items) != 3 or not all(math.isfinite(c) for c in items):
        raise ValueError(f"{name} must be three finite numbers, got {value!r}")
    return (items[0], items[1], items[2])


def _as_direction(value: Any, name: str) -> tuple[float, float, float]:
    v = _as_point(value, name)
    s = max(abs(c) for c in v)
    if s == 0.0:
        raise ValueError(f"{name} must have a non-zero length, got {value!r}")
    u = [c / s for c in v]  # scaled first: no overflow or underflow in the length
    r = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    return (u[0] / r, u[1] / r, u[2] / r)


def _as_scalar(value: Any, name: str, *, lower: float = 0.0, upper: float = math.inf) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and lower <= v <= upper):
        bound = f"in [{lower:g}, {upper:g}]" if math.isfinite(upper) else f">= {lower:g}"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return v


D2_MIN_FLOAT32 = float(np.finfo(np.float32).tiny)
"""float32 counterpart of :data:`D2_MIN` (float32's smallest normal, 1.2e-38 m^2)."""


def _typed(x: Any) -> np.ndarray:
    """x as an array of its own precision (float32 stays float32; anything else float64)."""
    return np.asarray(x, dtype=float_dtype_of(x))


def _points(x: Any, dtype: Any = np.float64) -> np.ndarray:
    x = np.asarray(x, dtype=float_dtype(dtype))
    if x.shape[-1:] != (3,):
        raise ValueError(f"expected points of shape (..., 3), got {x.shape}")
    return x


def _towards(position: tuple[float, float, float], x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit direction from x to ``position`` and the distance, free of overflow and 0/0.

    The difference is scaled by its largest component before taking the length; where x is the
    position itself the direction is ``(0, 0, 1)`` and the distance 0.
    """
    delta = np.asarray(position, dtype=x.dtype) - x
    s = max_abs_rows(delta)
    at_light = s == 0.0
    safe_s = np.where(at_light, 1.0, s)
    u = delta / safe_s[..., None]
    r = norm_rows(u)  # in [1, sqrt(3)] away from the light
    wi = np.where(at_light[..., None], np.asarray(_WI_AT_LIGHT, dtype=x.dtype), u / np.where(at_light, 1.0, r)[..., None])
    with np.errstate(over="ignore"):
        d = np.where(at_light, 0.0, s * r)
    return wi, d


def _inverse_square(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """``numerator / max(denominator, D2_MIN)`` capped at the largest float (never Inf)."""
    if float_dtype_of(denominator) == np.float32:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            e = numerator / np.maximum(denominator, D2_MIN_FLOAT32)
        return np.minimum(e, float_max(np.float32))
    with np.errstate(over="ignore", invalid="ignore"):
        e = numerator / np.maximum(denominator, D2_MIN)
    return np.minimum(e, _FLOAT_MAX)


def _saturate(E: np.ndarray, magnitude: Any, dtype: np.dtype) -> np.ndarray:
    """float32: where the light's own magnitude (intensity, irradiance) lies beyond the precision's
    range, every nonzero E is saturated at its largest float (its true value cannot be known there:
    it may lie in range or beyond). float64 (every valid magnitude fits): E unchanged."""
    if dtype == np.float64:
        return E
    big = float_max(dtype)
    sat = np.asarray([abs(float(c)) > big for c in magnitude])
    if not sat.any():
        return E
    return np.where(sat & (E > 0), big, E).astype(dtype, copy=False)


# -- value types ----------------------------------------------------------------------------------
class Illumination(NamedTuple):
    """What a light delivers at points x.

    Attributes
    ----------
    wi
        (..., 3) unit direction from x towards the light.
    distance
        (...) distance to the light in m (``inf`` for a directional light, 0 at the light).
    E_perp
        (..., 3) irradiance in W/m^2 (RGB) on a surface at x perpendicular to ``wi``.

    Examples
    --------
    >>> wi, d, E = PointLight((0, 0, 2), intensity=8.0).illuminate([0.0, 0.0, 0.0])
    >>> [float(c) for c in wi], float(d), float(E[0])
    ([0.0, 0.0, 1.0], 2.0, 2.0)
    """

    wi: np.ndarray
    distance: np.ndarray
    E_perp: np.ndarray


@dataclass(frozen=True)
class Attenuation:
    """The seed's distance attenuation ``1 / (kc + kl d + kq d^2)``.

    With an attenuation a positional light's E_perp is ``I / (kc + kl d + kq d^2)`` instead of the
    physical ``I / d^2``; ``Attenuation(0, 0, 1)`` is the inverse-square law.

    Parameters
    ----------
    kc
        Constant term, dimensionless, >= 0.
    kl
        Linear term, 1/m, >= 0.
    kq
        Quadratic term, 1/m^2, >= 0. Not all three may be 0.

    Examples
    --------
    >>> a = Attenuation(1.0, 0.5, 0.25)
    >>> float(a.denominator(2.0)), float(a.factor(2.0))
    (3.0, 0.3333333333333333)
    """

    kc: float = 0.0
    kl: float = 0.0
    kq: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kc", "kl", "kq"):
            object.__setattr__(self, name, _as_scalar(getattr(self, name), name))
        if self.kc == 0.0 and self.kl == 0.0 and self.kq == 0.0:
            raise ValueError("attenuation: kc, kl and kq must not all be 0")

    def denominator(self, d: Any) -> np.ndarray:
        """``kc + kl d + kq d^2`` for distances d (m); ``inf`` for d = inf.

        Examples
        --------
        >>> float(Attenuation(0, 0, 1).denominator(3.0))
        9.0
        """
        d = _typed(d)
        den = np.full(d.shape, self.kc, dtype=d.dtype)
        with np.errstate(over="ignore"):
            # zero coefficients are skipped, so that 0 * inf never makes a NaN
            if self.kl:
                den = den + self.kl * d
            if self.kq:
                den = den + self.kq * (d * d)
        return den

    def factor(self, d: Any) -> np.ndarray:
        """``1 / (kc + kl d + kq d^2)``, with the denominator clamped to :data:`D2_MIN`.

        Examples
        --------
        >>> float(Attenuation(2.0, 0.0, 0.0).factor(10.0))
        0.5
        """
        return _inverse_square(np.ones_like(_typed(d)), self.denominator(d))


@dataclass(frozen=True)
class Light:
    """Common interface of the non-ambient lights (not instantiated itself).

    Subclasses implement :meth:`illuminate` and :attr:`homogeneous`.

    Examples
    --------
    >>> isinstance(PointLight((0, 0, 1)), Light)
    True
    """

    kind: ClassVar[str] = "light"

    def illuminate(self, x: Any, dtype: Any = np.float64) -> Illumination:
        """Direction to the light, distance and perpendicular irradiance at world points x
        (computed in ``dtype``: np.float64 or np.float32)."""
        raise NotImplementedError

    @property
    def homogeneous(self) -> np.ndarray:
        """The light's homogeneous 4-vector (OpenGL ``GL_POSITION`` convention)."""
        raise NotImplementedError

    def irradiance_at(self, x: Any, n: Any, dtype: Any = np.float64) -> np.ndarray:
        """Irradiance E = E_perp max(n.wi, 0) (W/m^2, RGB) on surfaces at x with unit normals n.

        Parameters
        ----------
        x
            (..., 3) world points, m.
        n
            (..., 3) unit surface normals (not normalised here; a zero normal gives 0).
        dtype
            np.float64 (default) or np.float32: the precision of every operation.

        Returns
        -------
        numpy.ndarray
            (..., 3) irradiance, W/m^2.

        Examples
        --------
        >>> light = PointLight((0.0, 0.0, 1.0), intensity=2.0)
        >>> round(float(light.irradiance_at([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])[0]), 12)  # 2 cos45 / 2
        0.707106781187
        """
        dt = float_dtype(dtype)
        ill = self.illuminate(x) if dt == np.float64 else self.illuminate(x, dtype=dt)
        n = np.asarray(n, dtype=dt)
        cos = np.maximum(dot_rows(n, ill.wi), 0.0)
        return ill.E_perp * cos[..., None]


@dataclass(frozen=True)
class PointLight(Light):
    """Isotropic point light (positional, homogeneous w = 1).

    Parameters
    ----------
    position
        World position, m.
    intensity
        Radiant intensity I, W/sr, scalar or RGB (Mitsuba's ``point`` ``intensity``).
    attenuation
        None (default) for the physical inverse-square law ``E_perp = I / d^2``, or an
        :class:`Attenuation` for the seed's ``I / (kc + kl d + kq d^2)``.

    Examples
    --------
    >>> light = PointLight((0.0, 0.0, 2.0), intensity=[4.0, 8.0, 0.0])
    >>> [float(e) for e in light.illuminate([0.0, 0.0, 0.0]).E_perp]
    [1.0, 2.0, 0.0]
    >>> round(float(light.flux()[0]), 9)  # 4 pi I
    50.265482457
    """

    position: Any = (0.0, 0.0, 0.0)
    intensity: Any = 1.0
    attenuation: Attenuation | None = None

    kind: ClassVar[str] = "point"

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _as_point(self.position, "position"))
        object.__setattr__(self, "intensity", as_colour(self.intensity, "intensity"))
        if self.attenuation is not None and not isinstance(self.attenuation, Attenuation):
            raise ValueError(f"attenuation must be an Attenuation or None, got {self.attenuation!r}")

    def _denominator(self, d: np.ndarray) -> np.ndarray:
        if self.attenuation is None:
            with np.errstate(over="ignore"):
                return d * d
        return self.attenuation.denominator(d)

    def illuminate(self, x: Any, dtype: Any = np.float64) -> Illumination:
        """Direction, distance and perpendicular irradiance ``I / d^2`` at world points x.

        Parameters
        ----------
        x
            (..., 3) world points, m.
        dtype
            np.float64 (default) or np.float32: the precision of every operation (float32:
            an intensity beyond its range enters as 3.4e38, and E_perp is capped there).

        Returns
        -------
        Illumination
            ``wi`` (..., 3), ``distance`` (...) in m, ``E_perp`` (..., 3) in W/m^2. At the light
            itself (d = 0): ``wi = (0, 0, 1)`` and ``E_perp = I / D2_MIN`` (capped, finite).

        Examples
        --------
        >>> ill = PointLight((0.0, 3.0, 4.0), intensity=25.0).illuminate([[0.0, 0.0, 0.0]])
        >>> float(ill.distance[0]), float(ill.E_perp[0, 0])
        (5.0, 1.0)
        """
        x = _points(x, dtype)
        wi, d = _towards(self.position, x)
        E = _inverse_square(as_float_array(self.intensity, x.dtype), self._denominator(d)[..., None])
        return Illumination(wi, d, _saturate(E, self.intensity, x.dtype))

    @property
    def homogeneous(self) -> np.ndarray:
        """``(px, py, pz, 1)``: a positional light.

        Examples
        --------
        >>> [float(c) for c in PointLight((1, 2, 3)).homogeneous]
        [1.0, 2.0, 3.0, 1.0]
        """
        return np.array([*self.position, 1.0])

    def flux(self) -> np.ndarray:
        """Radiant flux ``Phi = 4 pi I`` (W, RGB) of the physical light.

        Independent of :attr:`attenuation` (which models no physical emitter).

        Examples
        --------
        >>> round(float(PointLight(intensity=1.0).flux()[1] / math.pi), 12)
        4.0
        """
        return 4.0 * math.pi * np.asarray(self.intensity)


@dataclass(frozen=True)
class DirectionalLight(Light):
    """Light from infinitely far away (homogeneous w = 0), Mitsuba's ``directional`` emitter.

    Parameters
    ----------
    direction
        Direction the light travels (from the light towards the scene); normalised here; a zero
        vector raises ValueError.
    irradiance
        Irradiance E, W/m^2, scalar or RGB, on a surface perpendicular to the beam.

    Examples
    --------
    >>> sun = DirectionalLight((0.0, 0.0, -2.0), irradiance=3.0)
    >>> sun.direction
    (0.0, 0.0, -1.0)
    >>> ill = sun.illuminate([0.0, 0.0, 0.0])
    >>> [float(c) for c in ill.wi], float(ill.distance)
    ([0.0, 0.0, 1.0], inf)
    """

    direction: Any = (0.0, 0.0, -1.0)
    irradiance: Any = 1.0

    kind: ClassVar[str] = "directional"

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", _as_direction(self.direction, "direction"))
        object.__setattr__(self, "irradiance", as_colour(self.irradiance, "irradiance"))

    def illuminate(self, x: Any, dtype: Any = np.float64) -> Illumination:
        """``wi = -direction``, ``distance = inf``, ``E_perp = irradiance`` at every point x.

        Parameters
        ----------
        x
            (..., 3) world points (only their shape matters).
        dtype
            np.float64 (default) or np.float32.

        Examples
        --------
        >>> ill = DirectionalLight((1.0, 0.0, 0.0), 2.0).illuminate(np.zeros((4, 3)))
        >>> ill.wi.shape, ill.distance.shape, ill.E_perp.shape
        ((4, 3), (4,), (4, 3))
        """
        x = _points(x, dtype)
        shape = x.shape[:-1]
        wi = np.broadcast_to(0.0 - np.asarray(self.direction, dtype=x.dtype), shape + (3,)).copy()  # no -0.0
        d = np.full(shape, np.inf, dtype=x.dtype)
        E = np.broadcast_to(as_float_array(self.irradiance, x.dtype), shape + (3,)).copy()
        return Illumination(wi, d, _saturate(E, self.irradiance, x.dtype))

    @property
    def homogeneous(self) -> np.ndarray:
        """``(-direction, 0)``: OpenGL's w = 0, xyz pointing *towards* the light.

        Examples
        --------
        >>> [float(c) for c in DirectionalLight((0, 0, -1)).homogeneous]
        [0.0, 0.0, 1.0, 0.0]
        """
        return np.array([*(0.0 - c for c in self.direction), 0.0])


# -- spot profiles --------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpotProfile:
    """Angular profile of a spot light: the factor multiplying its peak intensity.

    The angle theta is measured between the spot axis s and the emission direction (from the
    light towards the lit point); ``cos theta = -l.s`` in the seed's notation.

    Examples
    --------
    >>> isinstance(CosineProfile(2.0), SpotProfile)
    True
    """

    name: ClassVar[str] = "profile"

    def factor_at_angle(self, theta: Any) -> np.ndarray:
        """Profile factor (dimensionless, in [0, 1]) at angles theta (rad) off the axis."""
        raise NotImplementedError

    def factor(self, cos_angle: Any) -> np.ndarray:
        """Profile factor at the cosine of the angle off the axis."""
        raise NotImplementedError

    def factor_from_directions(self, d: Any, axis: Any) -> np.ndarray:
        """Profile factor for unit emission directions d (..., 3) and unit spot axes (..., 3)."""
        raise NotImplementedError

    def solid_angle(self) -> float:
        """``integral of factor d omega`` over the sphere (sr): flux = I * solid_angle()."""
        raise NotImplementedError

    @property
    def kinks_deg(self) -> tuple[float, ...]:
        """Angles off the axis (degrees) inside the lit cone where the factor's slope jumps (the
        factor is smooth between them): none by default."""
        return ()


@dataclass(frozen=True)
class CosineProfile(SpotProfile):
    """The seed's spot profile ``max(cos theta, 0)^m`` (Warn 1983).

    ``m = 0`` is a hemisphere of uniform intensity (the limit m -> 0: 0 for cos theta <= 0).
    ``cos^m`` is computed from an accurately formed ``1 - cos theta``, so huge exponents keep full
    precision near the axis.

    Parameters
    ----------
    exponent
        m >= 0, finite.

    Examples
    --------
    >>> p = CosineProfile(2.0)
    >>> float(p.factor(0.5)), float(p.factor(-0.5))
    (0.25, 0.0)
    >>> round(p.solid_angle() / math.pi, 12)  # 2 pi / (m + 1)
    0.666666666667
    """

    exponent: float = 1.0

    name: ClassVar[str] = "cosine"

    def __post_init__(self) -> None:
        object.__setattr__(self, "exponent", _as_scalar(self.exponent, "exponent"))

    def _from_one_minus_cos(self, t: Any) -> np.ndarray:
        t = _typed(t)
        return np.where(t < 1.0, pow_cosine(t, self.exponent), 0.0)

    def factor(self, cos_angle: Any) -> np.ndarray:
        """``max(cos, 0)^m`` for cosines of the angle off the axis.

        Examples
        --------
        >>> float(CosineProfile(0.0).factor(0.0))
        0.0
        """
        return self._from_one_minus_cos(1.0 - _typed(cos_angle))

    def factor_at_angle(self, theta: Any) -> np.ndarray:
        """``max(cos theta, 0)^m`` for angles theta (rad), with ``1 - cos = 2 sin^2(theta / 2)``.

        Examples
        --------
        >>> round(float(CosineProfile(1.0).factor_at_angle(math.pi / 3)), 12)
        0.5
        """
        s = np.sin(0.5 * _typed(theta))
        return self._from_one_minus_cos(2.0 * s * s)

    def factor_from_directions(self, d: Any, axis: Any) -> np.ndarray:
        """``max(d.s, 0)^m`` with ``1 - d.s = |d - s|^2 / 2`` (exact for unit vectors).

        Examples
        --------
        >>> float(CosineProfile(1e8).factor_from_directions([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]))
        1.0
        """
        d = _typed(d)
        diff = d - np.asarray(axis, dtype=d.dtype)
        return self._from_one_minus_cos(0.5 * dot_rows(diff, diff))

    def solid_angle(self) -> float:
        """``2 pi / (m + 1)`` sr.

        Examples
        --------
        >>> round(CosineProfile(0.0).solid_angle() / math.pi, 12)  # a hemisphere
        2.0
        """
        return 2.0 * math.pi / (self.exponent + 1.0)


def _one_minus_sinc_term(w: float) -> float:
    """``(w - sin w) / w`` without cancellation (w >= 0; 0 at w = 0)."""
    if w == 0.0:
        return 0.0
    if w < 1e-2:  # series w^2/6 (1 - w^2/20 (1 - w^2/42 (1 - w^2/72)))
        w2 = w * w
        return w2 / 6.0 * (1.0 - w2 / 20.0 * (1.0 - w2 / 42.0 * (1.0 - w2 / 72.0)))
    return (w - math.sin(w)) / w


@dataclass(frozen=True)
class MitsubaProfile(SpotProfile):
    """Mitsuba 3's ``spot`` falloff: 1 inside the beam, linear in angle to 0 at the cutoff.

    ``factor(theta) = 1`` for theta <= b, ``(c - theta) / (c - b)`` for b < theta < c, and 0 for
    theta >= c (exactly 0 at the cutoff), with b = ``beam_width`` and c = ``cutoff_angle``.
    ``beam_width == cutoff_angle`` is a hard edge (1 inside, 0 from the cutoff on).

    Parameters
    ----------
    cutoff_angle
        Half-angle c of the cone in degrees, in [0, 90]; Mitsuba's default 20.
    beam_width
        Half-angle b of the fully lit core in degrees, in [0, c]; None gives Mitsuba's default
        ``0.75 * cutoff_angle``.

    Examples
    --------
    >>> p = MitsubaProfile(20.0)
    >>> p.beam_width
    15.0
    >>> [round(float(p.factor_at_angle(math.radians(a))), 12) for a in (10.0, 17.5, 20.0, 30.0)]
    [1.0, 0.5, 0.0, 0.0]
    """

    cutoff_angle: float = 20.0
    beam_width: float | None = None

    name: ClassVar[str] = "mitsuba"

    def __post_init__(self) -> None:
        c = _as_scalar(self.cutoff_angle, "cutoff_angle", upper=90.0)
        b = 0.75 * c if self.beam_width is None else _as_scalar(self.beam_width, "beam_width")
        if b > c:
            raise ValueError(f"beam_width must be <= cutoff_angle ({c:g}), got {b:g}")
        object.__setattr__(self, "cutoff_angle", c)
        object.__setattr__(self, "beam_width", b)

    @property
    def _radians(self) -> tuple[float, float]:
        return math.radians(float(self.beam_width)), math.radians(self.cutoff_angle)

    @property
    def kinks_deg(self) -> tuple[float, ...]:
        """The beam width, where the ramp starts (when it is below the cutoff).

        Examples
        --------
        >>> MitsubaProfile(20.0, 15.0).kinks_deg, MitsubaProfile(10.0, 10.0).kinks_deg
        ((15.0,), ())
        """
        return (float(self.beam_width),) if float(self.beam_width) < self.cutoff_angle else ()

    def _ramp(self, theta: np.ndarray) -> np.ndarray:
        b, c = self._radians
        if c > b:
            return np.clip((c - theta) / (c - b), 0.0, 1.0)
        return np.ones_like(theta)

    def factor_at_angle(self, theta: Any) -> np.ndarray:
        """The factor at angles theta (rad) off the axis.

        Examples
        --------
        >>> float(MitsubaProfile(10.0, 10.0).factor_at_angle(math.radians(9.999)))  # hard edge
        1.0
        """
        theta = _typed(theta)
        b, c = self._radians
        return np.where(theta >= c, 0.0, np.where(theta <= b, 1.0, self._ramp(theta)))

    def factor(self, cos_angle: Any) -> np.ndarray:
        """The factor at cosines of the angle off the axis (compared as cosines, like Mitsuba).

        Examples
        --------
        >>> float(MitsubaProfile(20.0).factor(math.cos(math.radians(20.0))))
        0.0
        """
        cos = _typed(cos_angle)
        b, c = self._radians
        theta = np.arccos(np.clip(cos, -1.0, 1.0))
        return np.where(cos <= math.cos(c), 0.0, np.where(cos >= math.cos(b), 1.0, self._ramp(theta)))

    def factor_from_directions(self, d: Any, axis: Any) -> np.ndarray:
        """The factor for unit emission directions d and unit axes, theta = atan2(|d x s|, d.s).

        Examples
        --------
        >>> t = math.radians(17.5)
        >>> round(float(MitsubaProfile(20.0).factor_from_directions([math.sin(t), 0, math.cos(t)], [0, 0, 1])), 12)
        0.5
        """
        d = _typed(d)
        axis = np.asarray(axis, dtype=d.dtype)
        sin = norm_rows(np.cross(d, axis))
        cos = dot_rows(d, axis)
        return self.factor_at_angle(np.arctan2(sin, cos))

    def solid_angle(self) -> float:
        """``2 pi [(1 - cos b) + ((c - b) cos b + sin b - sin c) / (c - b)]`` sr (b, c in rad).

        Evaluated as ``2 pi [2 sin^2(b/2) + cos b (w - sin w)/w + sin b (2 sin^2(w/2))/w]`` with
        w = c - b, free of cancellation; the hard-edge limit b = c is ``2 pi (1 - cos c)``.

        Examples
        --------
        >>> round(MitsubaProfile(90.0, 90.0).solid_angle() / math.pi, 12)  # a hemisphere
        2.0
        """
        b, c = self._radians
        w = c - b
        sb = math.sin(0.5 * b)
        core = 2.0 * sb * sb
        if w > 0.0:
            sw = math.sin(0.5 * w)
            ramp = math.cos(b) * _one_minus_sinc_term(w) + math.sin(b) * 2.0 * sw * sw / w
        else:
            ramp = 0.0
        return 2.0 * math.pi * (core + ramp)


@dataclass(frozen=True)
class SpotLight(Light):
    """Spot light: a point light whose intensity is shaped by a :class:`SpotProfile`.

    ``I(theta) = intensity * profile.factor(theta)``, theta the angle between the spot axis and the
    direction from the light to the lit point.

    Parameters
    ----------
    position
        World position, m.
    target
        A world point on the spot axis (give ``target`` or ``direction``, not both).
    intensity
        Peak radiant intensity I on the axis, W/sr, scalar or RGB.
    profile
        :class:`MitsubaProfile` (default, Mitsuba's defaults) or :class:`CosineProfile`.
    attenuation
        None for the inverse-square law, or an :class:`Attenuation`.
    direction
        Keyword-only alternative to ``target``: the axis direction (normalised here).

    Examples
    --------
    >>> spot = SpotLight((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), intensity=4.0, profile=CosineProfile(1.0))
    >>> spot.direction
    (0.0, 0.0, -1.0)
    >>> float(spot.illuminate([0.0, 0.0, 0.0]).E_perp[0])
    1.0
    >>> round(float(spot.flux()[0] / math.pi), 12)  # 2 pi I / (m + 1)
    4.0
    """

    position: Any = (0.0, 0.0, 0.0)
    target: Any = None
    intensity: Any = 1.0
    profile: SpotProfile = field(default_factory=lambda: MitsubaProfile())
    attenuation: Attenuation | None = None
    direction: Any = field(default=None, kw_only=True)

    kind: ClassVar[str] = "spot"

    def __post_init__(self) -> None:
        position = _as_point(self.position, "position")
        object.__setattr__(self, "position", position)
        if self.target is not None and self.direction is not None:
            # both given: consistent when direction is the unit vector towards target (what a light
            # built from a target stores, so dataclasses.replace works), else ambiguous
            axis = np.subtract(_as_point(self.target, "target"), position)
            given = np.asarray(_as_direction(self.direction, "direction"))
            if not np.allclose(axis / max(np.linalg.norm(axis), 1e-300), given, rtol=0.0, atol=1e-12):
                raise ValueError("spot light: give exactly one of target and direction")
            object.__setattr__(self, "direction", None)
        if (self.target is None) == (self.direction is None):
            raise ValueError("spot light: give exactly one of target and direction")
        if self.target is not None:
            target = _as_point(self.target, "target")
            object.__setattr__(self, "target", target)
            axis = tuple(t - p for t, p in zip(target, position))
            if not any(axis):
                raise ValueError(f"target must differ from position, got {target!r}")
            object.__setattr__(self, "direction", _as_direction(axis, "target - position"))
        else:
            object.__setattr__(self, "direction", _as_direction(self.direction, "direction"))
        object.__setattr__(self, "intensity", as_colour(self.intensity, "intensity"))
        if not isinstance(self.profile, SpotProfile):
            raise ValueError(f"profile must be a CosineProfile or MitsubaProfile, got {self.profile!r}")
        if self.attenuation is not None and not isinstance(self.attenuation, Attenuation):
            raise ValueError(f"attenuation must be an Attenuation or None, got {self.attenuation!r}")

    def illuminate(self, x: Any, dtype: Any = np.float64) -> Illumination:
        """Direction, distance and ``E_perp = I profile / d^2`` at world points x (in ``dtype``,
        np.float64 or np.float32).

        At the light itself (d = 0) ``wi = (0, 0, 1)``, the profile is taken in the direction
        ``-wi`` and the division is clamped as for :class:`PointLight`.

        Examples
        --------
        >>> spot = SpotLight((0, 0, 1), direction=(0, 0, -1), profile=MitsubaProfile(30.0, 30.0))
        >>> [float(e[0]) for e in spot.illuminate([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]).E_perp]
        [1.0, 0.0]
        """
        x = _points(x, dtype)
        wi, d = _towards(self.position, x)
        k = self.profile.factor_from_directions(-wi, np.asarray(self.direction, dtype=x.dtype))
        if self.attenuation is None:
            with np.errstate(over="ignore"):
                den = d * d
        else:
            den = self.attenuation.denominator(d)
        with np.errstate(over="ignore"):
            E = _inverse_square(as_float_array(self.intensity, x.dtype) * k[..., None], den[..., None])
        return Illumination(wi, d, _saturate(E, self.intensity, x.dtype))

    @property
    def homogeneous(self) -> np.ndarray:
        """``(px, py, pz, 1)``: a positional light.

        Examples
        --------
        >>> [float(c) for c in SpotLight((1, 2, 3), direction=(0, 0, 1)).homogeneous]
        [1.0, 2.0, 3.0, 1.0]
        """
        return np.array([*self.position, 1.0])

    def flux(self) -> np.ndarray:
        """Radiant flux ``Phi = I * profile.solid_angle()`` (W, RGB) of the physical light.

        Cosine profile: ``2 pi I / (m + 1)``; Mitsuba profile:
        ``2 pi I [(1 - cos b) + ((c - b) cos b + sin b - sin c) / (c - b)]``, ``2 pi I (1 - cos c)``
        for a hard edge. Independent of :attr:`attenuation`.

        Examples
        --------
        >>> spot = SpotLight(direction=(0, 0, -1), profile=MitsubaProfile(60.0, 60.0))
        >>> round(float(spot.flux()[0] / math.pi), 12)  # 2 pi (1 - cos 60)
        1.0
        """
        return self.profile.solid_angle() * np.asarray(self.intensity)


@dataclass(frozen=True)
class AmbientLight:
    """The seed's ambient light: a uniform irradiance E_amb (W/m^2, RGB) from nowhere in particular.

    A surface of ambient reflectance c_amb reflects ``c_amb E_amb / pi`` (W/m^2/sr), whatever its
    orientation. For a Lambertian surface (c_amb = kd) that is exactly what a constant environment
    of radiance ``E_amb / pi`` gives (its irradiance on an unoccluded surface is pi L): Mitsuba
    reproduces the ambient term with a ``constant`` emitter of radiance :attr:`radiance`. The
    equivalence holds for Lambertian, unoccluded, front-facing surfaces only (in Mitsuba the
    environment also feeds specular lobes and is shadowed by other geometry).

    Parameters
    ----------
    irradiance
        E_amb, W/m^2, scalar or RGB.

    Examples
    --------
    >>> amb = AmbientLight(math.pi)
    >>> [round(float(c), 12) for c in amb.radiance]
    [1.0, 1.0, 1.0]
    >>> [round(float(c), 12) for c in amb.reflected_radiance(0.5)]
    [0.5, 0.5, 0.5]
    """

    irradiance: Any = 1.0

    kind: ClassVar[str] = "ambient"

    def __post_init__(self) -> None:
        object.__setattr__(self, "irradiance", as_colour(self.irradiance, "irradiance"))

    @property
    def radiance(self) -> np.ndarray:
        """``E_amb / pi`` (W/m^2/sr, RGB): the equivalent constant environment's radiance.

        Examples
        --------
        >>> float(AmbientLight(0.0).radiance[0])
        0.0
        """
        return np.asarray(self.irradiance) / math.pi

    def reflected_radiance(self, c_amb: Any, dtype: Any = np.float64) -> np.ndarray:
        """``c_amb E_amb / pi`` (W/m^2/sr, RGB) for an ambient reflectance c_amb (scalar or RGB),
        computed in ``dtype`` (np.float64 or np.float32).

        Examples
        --------
        >>> [round(float(c) * math.pi, 12) for c in AmbientLight(2.0).reflected_radiance([1, 0.5, 0])]
        [2.0, 1.0, 0.0]
        """
        dt = float_dtype(dtype)
        if dt == np.float64:
            return np.asarray(as_colour(c_amb, "c_amb")) * self.radiance
        return as_float_array(as_colour(c_amb, "c_amb"), dt) * (as_float_array(self.irradiance, dt) / math.pi)


def light_from_homogeneous(h: Any, colour: Any, attenuation: Attenuation | None = None) -> Light:
    """A point light (w != 0) or a directional light (w = 0) from a homogeneous 4-vector.

    OpenGL's ``GL_POSITION`` convention: ``(x, y, z, w)`` with w != 0 is a point light at
    ``(x, y, z) / w``; w = 0 is a directional light whose xyz points *towards* the light (it
    travels along ``-(x, y, z)``).

    Parameters
    ----------
    h
        The 4-vector.
    colour
        Intensity I (W/sr) for a point light, irradiance E (W/m^2) for a directional light.
    attenuation
        For a point light only (a directional light with an attenuation raises ValueError).

    Examples
    --------
    >>> light_from_homogeneous([2, 4, 6, 2], 1.0).position
    (1.0, 2.0, 3.0)
    >>> light_from_homogeneous([0, 0, 1, 0], 1.0).direction
    (0.0, 0.0, -1.0)
    """
    try:
        items = [float(c) for c in h]
    except (TypeError, ValueError):
        raise ValueError(f"homogeneous light vector must be four numbers, got {h!r}") from None
    if len(items) != 4 or not all(math.isfinite(c) for c in items):
        raise ValueError(f"homogeneous light vector must be four finite numbers, got {h!r}")
    *xyz, w = items
    if w == 0.0:
        if attenuation is not None:
            raise ValueError("attenuation: directional lights (w = 0) take no attenuation")
        return DirectionalLight(direction=tuple(0.0 - c for c in xyz), irradiance=colour)
    return PointLight(position=tuple(c / w for c in xyz), intensity=colour, attenuation=attenuation)

