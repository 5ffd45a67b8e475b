"""
BRDF value type
===============

:class:`BRDF` is the shape every lightlab BRDF shares: a diffuse part ``kd / pi`` plus a specular
lobe scaled by ``ks``,

.. math:: f(\\omega_i, \\omega_o) = k_d / \\pi + k_s \\, \\mathrm{lobe}(\\omega_i, \\omega_o),

evaluated in the local shading frame (z = surface normal, both directions pointing away from the
surface) and zero unless both directions lie strictly above the horizon. ``f`` is in 1/sr; it never
contains the cosine of either direction (renderers multiply by cos theta_i themselves).

``lobe`` is written against an array namespace (:mod:`lightlab.physics.arrays`) so the same formula runs in
numpy and inside Mitsuba's JIT.

- :class:`BRDF` base value type; :func:`as_colour` parameter normalisation.
- :func:`pow_cosine` cos^m from an accurately computed ``1 - cos`` (no loss near cos = 1);
  :func:`scaled_pow_cosine` a normalisation times it.

Precision: ``eval`` takes ``dtype=np.float32`` (:mod:`lightlab.physics.arrays`); every operation then runs
in float32 and f is capped at the largest float32 (a huge normalisation or a tiny roughness can
make the true f exceed it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from lightlab.physics.arrays import NUMPY, Vec3, as_float_array, float_dtype, float_dtype_of, float_max, vec3

__all__ = ["BRDF", "Colour", "as_colour", "as_parameter", "pow_cosine", "scaled_pow_cosine"]

Colour = tuple[float, float, float]


def as_colour(value: Any, name: str) -> Colour:
    """Normalise a scalar or an RGB triple to an RGB tuple of floats.

    Parameters
    ----------
    value
        A number (grey) or a sequence of three numbers (linear RGB, dimensionless).
    name
        The parameter's name, for the error message.

    Examples
    --------
    >>> as_colour(0.5, "kd")
    (0.5, 0.5, 0.5)
    >>> as_colour([1, 0, 0], "ks")
    (1.0, 0.0, 0.0)
    """
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name} must be a number or an RGB triple, got {value!r}")
    if isinstance(value, (int, float, np.floating, np.integer)):
        v = float(value)
        rgb = (v, v, v)
    else:
        try:
            items = [float(c) for c in value]
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number or an RGB triple, got {value!r}") from None
        if len(items) != 3:
            raise ValueError(f"{name} must be a number or an RGB triple, got {len(items)} values")
        rgb = (items[0], items[1], items[2])
    for c in rgb:
        if not math.isfinite(c) or c < 0:
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return rgb


def as_parameter(value: Any, name: str, *, positive: bool = False) -> float:
    """A finite real parameter (``exponent``, ``alpha``): >= 0, or > 0 when ``positive``.

    Examples
    --------
    >>> as_parameter("1e6", "exponent")
    1000000.0
    >>> as_parameter(True, "exponent")
    Traceback (most recent call last):
    ...
    ValueError: exponent must be a finite number >= 0, got True
    """
    bound = "> 0" if positive else ">= 0"
    if isinstance(value, (bool, np.bool_)) or value is None:
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return v


def pow_cosine(one_minus_c: Any, m: float, xp: Any = NUMPY) -> Any:
    """cos^m computed from ``1 - cos`` without cancellation.

    ``c^m = exp(m log1p(-(1 - c)))``: accurate to a few ulp even when ``c`` is within 1e-12 of 1 and
    ``m`` is 1e8, where ``c ** m`` computed from a rounded ``c`` would be off by ``m`` ulp.

    Parameters
    ----------
    one_minus_c
        ``1 - cos``, in [0, 1] (values outside are clamped: cosines below 0 give 0).
    m
        Exponent, >= 0. ``m = 0`` gives the limit m -> 0 of max(c, 0)^m: 1 where c > 0, 0 where
        c <= 0.

    Examples
    --------
    >>> float(pow_cosine(np.array(1e-12), 1e8))  # exp(-1e-4)
    0.9999000049998
    >>> float(pow_cosine(np.array(0.5), 0.0)), float(pow_cosine(np.array(1.0), 0.0))
    (1.0, 0.0)
    """
    t = xp.clip(one_minus_c, 0.0, 1.0)
    if m == 0:
        if xp is NUMPY:
            return np.where(t < 1.0, 1.0, 0.0).astype(float_dtype_of(t), copy=False)
        return xp.where(t < 1.0, 1.0, 0.0)
    if xp is NUMPY:
        if float_dtype_of(t) != np.float64 and m > _F32_MAX:
            return _pow_cosine_log(t, m, 0.0)  # m itself is beyond float32: log domain
        with np.errstate(divide="ignore", over="ignore"):
            return np.where(t < 1.0, np.exp(m * np.log1p(-t)), 0.0)
    return xp.where(t < 1.0, xp.exp(m * xp.log1p(-xp.minimum(t, 1.0 - 1e-7))), 0.0)


_F32_MAX = float(np.finfo(np.float32).max)


def _pow_cosine_log(t: np.ndarray, m: float, log_scale: float) -> np.ndarray:
    """``exp(log_scale) (1 - t)^m`` in float32 with ``m`` or the scale beyond float32's range.

    ``m log1p(-t) = -exp(log m + log(-log1p(-t)))`` for 0 < t < 1 (no overflow of m itself), the
    scale enters through its logarithm, and the result is capped at the largest float32.
    """
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        lt = np.log1p(-np.minimum(t, 1.0))  # <= 0; -inf at t = 1
        x = np.where(t > 0.0, -np.exp(math.log(m) + np.log(np.where(t > 0.0, -lt, 1.0))), 0.0)
        v = np.exp(x + log_scale)
    return np.where(t < 1.0, np.minimum(v, _F32_MAX), 0.0).astype(t.dtype, copy=False)


def scaled_pow_cosine(scale: float, one_minus_c: Any, m: float, xp: Any = NUMPY) -> Any:
    """``scale * cos^m`` (:func:`pow_cosine`), the normalised lobes' value.

    In float64 (and inside Mitsuba) exactly ``scale * pow_cosine(one_minus_c, m, xp)``. In float32 a
    scale beyond float32's range (a normalisation of m > 1e39) is applied through its logarithm, so
    the product is capped at the largest float32 rather than becoming Inf (or NaN where the lobe is 0).

    Examples
    --------
    >>> float(scaled_pow_cosine(4e298, np.float32(0.0), 1e300))  # the true value 4e298 is capped
    3.4028234663852886e+38
    >>> float(scaled_pow_cosine(4e298, np.float32(1e-3), 1e300))
    0.0
    """
    if xp is NUMPY and scale > _F32_MAX and float_dtype_of(np.asarray(one_minus_c)) != np.float64:
        t = np.clip(one_minus_c, 0.0, 1.0)
        return _pow_cosine_log(t, m, math.log(scale))
    return scale * pow_cosine(one_minus_c, m, xp)


def _lobe_channels(lobe: Any) -> np.ndarray:
    """A lobe value (array, or a tuple of three for a chromatic lobe) as (..., 1) or (..., 3)."""
    if isinstance(lobe, tuple):
        return np.stack(np.broadcast_arrays(*lobe), axis=-1)
    return np.asarray(lobe)[..., None]


@dataclass(frozen=True)
class BRDF:
    """``kd / pi + ks * lobe``: the common shape of lightlab's BRDFs.

    Parameters
    ----------
    kd
        Diffuse reflectance (albedo of the diffuse part), dimensionless, scalar or RGB.
    ks
        Specular scale, dimensionless, scalar or RGB. With a lobe normalised to albedo 1 at normal
        incidence, ``kd + ks <= 1`` is the energy condition at normal incidence.
    """

    kd: Any = 0.0
    ks: Any = 1.0

    name: ClassVar[str] = "brdf"
    has_lobe: ClassVar[bool] = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "kd", as_colour(self.kd, "kd"))
        object.__setattr__(self, "ks", as_colour(self.ks, "ks"))

    # -- the formula (array-namespace code) ---------------------------------------------------
    def lobe(self, wi: Vec3, wo: Vec3, xp: Any = NUMPY) -> Any:
        """Specular lobe (1/sr) for directions above the horizon; overridden by each family.

        An array of the directions' shape, or -- for a chromatic lobe (a microfacet BRDF with an
        RGB Fresnel term) -- a tuple of three such arrays, one per RGB channel.
        """
        raise NotImplementedError

    # -- numpy conveniences ------------------------------------------------------------------
    @property
    def params(self) -> dict[str, Any]:
        """The parameters as plain Python values (scalars where achromatic)."""
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if isinstance(value, tuple) and len(set(value)) == 1:
                value = value[0]
            elif isinstance(value, tuple):
                value = list(value)
            out[key] = value
        return out

    @property
    def is_achromatic(self) -> bool:
        """True when every colour parameter is grey (the BRDF is the same in R, G and B)."""
        return len(set(self.kd)) == 1 and len(set(self.ks)) == 1

    def eval(self, wi: Any, wo: Any, dtype: Any = np.float64) -> np.ndarray:
        """BRDF value f(wi, wo) in 1/sr, linear RGB.

        Parameters
        ----------
        wi, wo
            Unit directions, (..., 3), in the local frame (z = normal), pointing away from the
            surface. Broadcast against each other.
        dtype
            ``np.float64`` (default) or ``np.float32``: the precision every operation runs in.

        Returns
        -------
        numpy.ndarray
            (..., 3): f for R, G, B; 0 where either direction is on or below the horizon. In
            float32, values beyond its range are capped at the largest float32 (never Inf).

        Examples
        --------
        >>> from lightlab.physics.brdfs import make_brdf
        >>> f = make_brdf("blinn-phong", exponent=10.0).eval([0, 0, 1.0], [0, 0, 1.0], dtype=np.float32)
        >>> f.dtype, f.tolist()
        (dtype('float32'), [1.0, 1.0, 1.0])
        """
        dt = float_dtype(dtype)
        wi = np.asarray(wi, dtype=dt)
        wo = np.asarray(wo, dtype=dt)
        wi, wo = np.broadcast_arrays(wi, wo)
        a, b = vec3(wi), vec3(wo)
        above = (a.z > 0) & (b.z > 0)
        f = np.broadcast_to(as_float_array(self.kd, dt) / math.pi, wi.shape).copy()
        if self.has_lobe and any(self.ks):
            if dt == np.float64:
                lobe = np.where(above[..., None], _lobe_channels(self.lobe(a, b, NUMPY)), 0.0)
                f = f + np.asarray(self.ks) * lobe
            else:
                big = float_max(dt)
                ks = as_float_array(self.ks, dt)
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                    lobe = np.where(above[..., None], _lobe_channels(self.lobe(a, b, NUMPY)), 0.0)
                    # a lobe capped at the largest float stays capped (its true value is beyond it)
                    f = np.where((lobe >= big) & (ks > 0), big, np.minimum(f + ks * lobe, big))
        return np.where(above[..., None], f, 0.0)

    def eval_grey(self, wi: Any, wo: Any, dtype: Any = np.float64) -> np.ndarray:
        """f for an achromatic BRDF as (...,) (the G channel; equal to R and B when grey)."""
        return self.eval(wi, wo, dtype)[..., 1]
