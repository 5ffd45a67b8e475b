"""
Illumination
============

The seed lecture's Phong illumination model (ambient term + a sum over lights, optionally clamped)
in physical units:

.. math::

    L_o(x, \\omega_o) = c_{amb} \\odot E_{amb} / \\pi
        + \\sum_k V_k(x) \\, f(\\omega_{i,k}, \\omega_o) \\odot E_{\\perp,k}(x) \\max(n \\cdot \\omega_{i,k}, 0),

with L_o in W/m^2/sr (RGB), f the BRDF in 1/sr, E_perp the irradiance (W/m^2) each light delivers
on a surface perpendicular to its direction (:mod:`lightlab.physics.lights`) and V_k in [0, 1] an optional
visibility (shadow) factor. The seed's "clamping of the result" to [0, clamp] per channel is
optional and off by default: physical radiance is unbounded.

Which specular model (Phong, Blinn-Phong, their normalised variants, Beckmann) is chosen by the
BRDF object passed in (:mod:`lightlab.physics.brdfs`); this module only gathers the light.

- :func:`phong_illumination` the model, vectorised over (..., 3) points.
- :class:`Frame`, :func:`shading_frame` a robust orthonormal frame around a normal (Duff et al.
  2017); :func:`to_local` world directions into that frame.
- :func:`lecture_light_value`, :func:`physical_irradiance` the lecture's light value E_L and the
  physical E_perp.

Units relative to the lecture
-----------------------------
The lecture writes the diffuse term as ``L = kd (n.l) E_L``; lightlab writes
``L = kd / pi * E_perp * (n.l)``. The two agree when ``E_L = E_perp / pi``, i.e.
``E_perp = pi * E_L``: the lecture's light value folds the 1/pi of the Lambertian BRDF into the
light, so a lecture scene's light values must be multiplied by pi to give physical irradiances.
Likewise its ambient term ``c_amb * E_L,amb`` is ``c_amb * E_amb / pi`` here
(``E_amb = pi * E_L,amb``).

References
----------
- B. T. Phong, "Illumination for computer generated pictures", CACM 18(6), 1975.
- T. Duff, J. Burgess, P. Christensen, C. Hery, A. Kensler, M. Liani, R. Villemin,
  "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Sequence

import numpy as np

from lightlab.physics.arrays import dot_rows, float_dtype, float_dtype_of, float_max, max_abs_rows, norm_rows
from lightlab.physics.brdfs.base import BRDF, as_colour
from lightlab.physics.lights import AmbientLight

__all__ = [
    "N_MIN",
    "Frame",
    "shading_frame",
    "to_local",
    "phong_illumination",
    "lecture_light_value",
    "physical_irradiance",
]

N_MIN = 1e-300
"""Normals shorter than this are zero normals: no hemisphere, no direct light (ambient only)."""

N_MIN_FLOAT32 = float(np.finfo(np.float32).tiny)
"""float32 counterpart of :data:`N_MIN`: its smallest normal number, 1.2e-38 (a shorter normal
could not be scaled to unit length without losing its direction to subnormal rounding)."""

_FLOAT_MAX = float(np.finfo(float).max)


class Frame(NamedTuple):
    """Orthonormal, right-handed shading frame (s, t, n) with s x t = n; each (..., 3).

    Examples
    --------
    >>> f = shading_frame([0.0, 0.0, 1.0])
    >>> [float(c) for c in f.to_local([0.0, 0.0, 1.0])]
    [0.0, 0.0, 1.0]
    """

    s: np.ndarray
    t: np.ndarray
    n: np.ndarray

    def to_local(self, v: Any) -> np.ndarray:
        """World vectors (..., 3) into frame coordinates ``(v.s, v.t, v.n)``.

        Examples
        --------
        >>> f = shading_frame([1.0, 0.0, 0.0])
        >>> float(f.to_local([1.0, 0.0, 0.0])[2])
        1.0
        """
        v = np.asarray(v, dtype=self.n.dtype)
        return np.stack(
            [dot_rows(v, self.s), dot_rows(v, self.t), dot_rows(v, self.n)], axis=-1
        )

    def to_world(self, v: Any) -> np.ndarray:
        """Frame coordinates (..., 3) back into world vectors ``v_x s + v_y t + v_z n``.

        Examples
        --------
        >>> f = shading_frame([0.0, 1.0, 0.0])
        >>> [round(float(c), 12) + 0.0 for c in f.to_world([0.0, 0.0, 2.0])]
        [0.0, 2.0, 0.0]
        """
        v = np.asarray(v, dtype=self.n.dtype)
        return v[..., 0:1] * self.s + v[..., 1:2] * self.t + v[..., 2:3] * self.n


def shading_frame(n: Any, dtype: Any = np.float64) -> Frame:
    """Orthonormal frame around normals n (Duff et al. 2017, branchless, no singularity).

    ``sign = copysign(1, n_z)``, ``a = -1 / (sign + n_z)``, ``b = n_x n_y a``,
    ``s = (1 + sign n_x^2 a, sign b, -sign n_x)``, ``t = (b, sign + n_y^2 a, -n_y)``. The
    copysign makes n_z = -0.0 and n = (0, 0, -1) safe (|sign + n_z| >= 1 always).

    Parameters
    ----------
    n
        (..., 3) normals; normalised here. Normals shorter than :data:`N_MIN` are replaced by
        (0, 0, 1) (the returned ``n`` is then (0, 0, 1), not the zero vector).
    dtype
        np.float64 (default) or np.float32: the precision of the frame (and of ``to_local``).

    Returns
    -------
    Frame
        ``s, t, n`` each (..., 3), orthonormal to rounding, right-handed (s x t = n).

    Examples
    --------
    >>> f = shading_frame([0.0, 0.0, -1.0])
    >>> [float(c) + 0.0 for c in f.s], [float(c) + 0.0 for c in f.t]  # + 0.0: print -0.0 as 0.0
    ([1.0, 0.0, 0.0], [0.0, -1.0, 0.0])
    """
    n = np.asarray(n, dtype=float_dtype(dtype))
    n = _normalise(n)[0]
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    sign = np.copysign(1.0, z)
    a = -1.0 / (sign + z)
    b = x * y * a
    s = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], axis=-1)
    t = np.stack([b, sign + y * y * a, -y], axis=-1)
    return Frame(s, t, n)


def to_local(n: Any, v: Any, dtype: Any = np.float64) -> np.ndarray:
    """World directions v (..., 3) in the shading frame of normals n (z = normal).

    Examples
    --------
    >>> [round(float(c), 12) + 0.0 for c in to_local([0.0, 0.0, -1.0], [0.0, 0.6, -0.8])]
    [0.0, -0.6, 0.8]
    """
    return shading_frame(n, dtype).to_local(v)


def _normalise(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (scaled first, no overflow/underflow) and a mask of zero normals."""
    low = float_dtype_of(n) == np.float32
    s = max_abs_rows(n)
    zero = ~(s >= (N_MIN_FLOAT32 if low else N_MIN))
    safe = np.where(zero, 1.0, s)
    u = n / safe[..., None]
    r = norm_rows(u)
    unit = u / np.where(zero, 1.0, r)[..., None]
    return np.where(zero[..., None], np.array([0.0, 0.0, 1.0], dtype=n.dtype), unit), zero


def phong_illumination(
    x: Any,
    n: Any,
    view_dir: Any,
    brdf: BRDF,
    lights: Sequence[Any],
    ambient: AmbientLight | None = None,
    c_amb: Any = None,
    visibility: Sequence[Any] | None = None,
    clamp: float | None = None,
    dtype: Any = np.float64,
) -> np.ndarray:
    """Outgoing radiance of the seed's Phong illumination model, W/m^2/sr (RGB).

    ``L = c_amb E_amb / pi + sum_k V_k f(wi_k, wo) E_perp,k max(n.wi_k, 0)``, clamped to
    [0, clamp] per channel when ``clamp`` is given.

    Parameters
    ----------
    x
        (..., 3) world points, m.
    n
        (..., 3) surface normals (normalised here). A zero normal (length < :data:`N_MIN`) has no
        hemisphere: it receives no direct light, only the ambient term (documented limit).
    view_dir
        (..., 3) unit directions from x towards the viewer (wo). Seen from behind (n.wo <= 0) the
        BRDF, and so the direct term, is 0; the ambient term is view-independent, as in the seed.
    brdf
        A :class:`lightlab.physics.brdfs.base.BRDF`; evaluated in the local frame of :func:`shading_frame`.
    lights
        Light objects with ``illuminate(x)`` (:mod:`lightlab.physics.lights`). An
        :class:`~lightlab.physics.lights.AmbientLight` in the list adds to the ambient term.
    ambient
        Optional :class:`~lightlab.physics.lights.AmbientLight` (E_amb in W/m^2).
    c_amb
        Ambient reflectance, dimensionless, scalar or RGB; default ``brdf.kd`` (then the ambient
        term is what a constant environment of radiance E_amb / pi gives a Lambertian surface).
    visibility
        Optional sequence, one entry per light, of (...) arrays (or scalars) in [0, 1] multiplying
        that light's contribution (shadows; for an ambient entry, its ambient term).
    clamp
        Optional upper bound of the seed's clamping, W/m^2/sr (e.g. 1.0), >= 0; None: no clamping.
    dtype
        np.float64 (default) or np.float32: the precision every operation runs in (lights and
        BRDF included). Radiance beyond the precision's range is capped at its largest float; in
        float32 a saturated factor (an E_perp or f at the largest float) saturates its term.

    Returns
    -------
    numpy.ndarray
        (..., 3) radiance, the broadcast shape of x, n and view_dir.

    Raises
    ------
    ValueError
        ``visibility`` of the wrong length, ``clamp`` negative or NaN, a bad ``c_amb``; an ambient
        light without ``c_amb`` on a BRDF that has no ``kd`` (a user BRDF).

    Examples
    --------
    >>> from lightlab.physics.brdfs.lambert import Lambert
    >>> from lightlab.physics.lights import PointLight
    >>> L = phong_illumination([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], Lambert(kd=0.5),
    ...                        [PointLight((0.0, 0.0, 2.0), intensity=4.0 * math.pi)])
    >>> round(float(L[0]), 12)  # kd / pi * I / d^2 = 0.5 / pi * 4 pi / 4
    0.5
    >>> L = phong_illumination([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], Lambert(kd=0.5),
    ...                        [], ambient=AmbientLight(math.pi))
    >>> round(float(L[1]), 12)  # kd E_amb / pi
    0.5
    """
    dt = float_dtype(dtype)
    wide = dt == np.float64  # float64: the calls below keep their float64 defaults
    x = np.asarray(x, dtype=dt)
    n = np.asarray(n, dtype=dt)
    wo = np.asarray(view_dir, dtype=dt)
    for name, a in (("x", x), ("n", n), ("view_dir", wo)):
        if a.shape[-1:] != (3,):
            raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    x, n, wo = np.broadcast_arrays(x, n, wo)
    lights = list(lights)
    if visibility is not None:
        visibility = list(visibility)
        if len(visibility) != len(lights):
            raise ValueError(f"visibility must have one entry per light ({len(lights)}), got {len(visibility)}")
    if clamp is not None:
        clamp = float(clamp)
        if not clamp >= 0.0:
            raise ValueError(f"clamp must be >= 0 or None, got {clamp!r}")
    c_amb_rgb = None if c_amb is None else np.asarray(as_colour(c_amb, "c_amb"))

    big = _FLOAT_MAX if wide else float_max(dt)
    frame = shading_frame(n, dt)
    zero_normal = _normalise(n)[1]
    lit = ~zero_normal
    wo_local = frame.to_local(wo)

    L = np.zeros(x.shape, dtype=dt)
    ambients = [(ambient, None)] if ambient is not None else []
    for k, light in enumerate(lights):
        vis = None if visibility is None else np.asarray(visibility[k], dtype=dt)
        if isinstance(light, AmbientLight):
            ambients.append((light, vis))
            continue
        ill = light.illuminate(x) if wide else light.illuminate(x, dtype=dt)
        wi_local = frame.to_local(ill.wi)
        cos = np.maximum(wi_local[..., 2], 0.0)
        weight = np.where(lit, cos, 0.0)
        if vis is not None:
            weight = weight * vis
        f = brdf.eval(wi_local, wo_local) if wide else np.asarray(brdf.eval(wi_local, wo_local, dtype=dt), dtype=dt)
        with np.errstate(invalid="ignore", over="ignore"):
            term = f * ill.E_perp * weight[..., None]
            if not wide:  # float32: a saturated factor (at the largest float) saturates the term
                term = np.where((ill.E_perp >= big) | (f >= big), big, term)
            # where the BRDF or the cosine is 0 the light contributes 0, even if E_perp is huge;
            # a sum beyond the largest float (a point at a light) stays at the largest float
            L = np.minimum(L + np.where((weight[..., None] > 0) & (f > 0), term, 0.0), big)
    for amb, vis in ambients:
        if c_amb_rgb is None:
            if getattr(brdf, "kd", None) is None:
                raise ValueError("an ambient term needs c_amb: this BRDF has no kd (a user BRDF's eval is the whole BRDF)")
            c_amb_rgb = np.asarray(brdf.kd)
        if wide:
            term = amb.reflected_radiance(tuple(c_amb_rgb)) * np.ones(x.shape)
        else:
            term = amb.reflected_radiance(tuple(c_amb_rgb), dtype=dt) * np.ones(x.shape, dtype=dt)
            beyond = np.asarray([abs(e) > big for e in amb.irradiance]) & (c_amb_rgb > 0)
            term = np.where(beyond, big, term)  # an ambient irradiance beyond float32 saturates
        with np.errstate(over="ignore"):
            L = np.minimum(L + (term if vis is None else term * vis[..., None]), big)
    if clamp is not None:
        L = np.clip(L, 0.0, clamp)
    return L


def lecture_light_value(E_perp: Any) -> np.ndarray:
    """The lecture's light value ``E_L = E_perp / pi`` for a physical irradiance E_perp (W/m^2).

    The lecture's ``kd (n.l) E_L`` then equals lightlab's ``kd / pi * E_perp * (n.l)``.

    Examples
    --------
    >>> round(float(lecture_light_value(math.pi)), 12)
    1.0
    """
    return np.asarray(E_perp, dtype=float) / math.pi


def physical_irradiance(E_L: Any) -> np.ndarray:
    """The physical irradiance ``E_perp = pi E_L`` (W/m^2) behind a lecture light value E_L.

    Examples
    --------
    >>> round(float(physical_irradiance(1.0 / math.pi)), 12)
    1.0
    """
    return math.pi * np.asarray(E_L, dtype=float)
