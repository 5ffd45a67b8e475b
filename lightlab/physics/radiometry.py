"""
Radiometry
==========

Solid angles, irradiance closed forms and emitted flux: the exact, float64 ground truth that the
renderers are validated against.

Solid angles (sr)

- :func:`solid_angle_cap`      spherical cap of a given half-angle.
- :func:`solid_angle_disk`     disk seen from any point (Paxton's elliptic-integral form).
- :func:`solid_angle_polygon`  planar polygon seen from any point (Van Oosterom & Strackee).

Irradiance (W m^-2) on a receiver at ``x`` with unit normal ``n``

- :func:`irradiance_point`        isotropic point source (inverse-square and cosine laws).
- :func:`irradiance_directional`  directional (collimated) source.
- :func:`irradiance_polygon`      uniform Lambertian planar polygon (Lambert's contour formula).
- :func:`irradiance_rectangle`    uniform Lambertian rectangle (centre and half-edge vectors).
- :func:`irradiance_disk`         uniform Lambertian disk (closed-form contour integral).
- :func:`irradiance_sphere`       uniform Lambertian sphere (Snyder's horizon-clipped form).

The area emitters are exact for every receiver orientation, including the *horizon-cut* case where
the emitter straddles the receiver's tangent plane and only its part above the plane contributes
(:math:`E = L_e \\int \\max(\\cos\\theta, 0)\\, d\\omega`).

Lambertian reflection and emission

- :func:`radiance_lambertian`   radiance reflected by a Lambertian surface.
- :func:`intensity_lambertian`  radiant intensity of a Lambertian emitter.

Flux (W) of point-like sources

- :func:`flux_point`          isotropic point source.
- :func:`flux_spot_cosine`    spot light with a :math:`\\cos^m` profile.
- :func:`flux_spot_mitsuba`   Mitsuba 3's ``spot`` profile (flat core, falloff linear in angle).

Conventions
-----------
- Points, normals and directions are ``(..., 3)`` arrays; scalars broadcast; every function is
  vectorised over the leading axes and returns float64 arrays of the broadcast shape.
- The irradiance functions the renderer uses (:func:`irradiance_point`, :func:`irradiance_polygon`,
  :func:`irradiance_rectangle`, :func:`irradiance_disk`, :func:`irradiance_sphere`) take
  ``dtype=np.float32`` too: every operation then runs in float32 (inputs beyond its range enter
  as its largest float) and they return float32 arrays.
- Normals and directions need not be unit length (they are normalised); a zero-length one raises
  :class:`ValueError`.
- An area emitter is one-sided: it emits into the open half-space its normal points into; a receiver
  behind it *or in its plane* receives 0.
- Polygons emit along their right-hand (area) normal: seen from the lit side their vertices run
  counter-clockwise.
- :func:`irradiance_directional` takes the direction in which the light *travels* (as Mitsuba's
  ``directional`` emitter does), not the direction towards the light.

References
----------
-   :cite:`Lambert1760` Lambert, J. H. (1760). Photometria, sive de mensura et gradibus luminis,
    colorum et umbrae. (The contour formula for the irradiance due to a uniform polygon.)
-   :cite:`Arvo1995` Arvo, J. (1995). Applications of irradiance tensors to the simulation of
    non-Lambertian phenomena. Proceedings of SIGGRAPH 95, 335-342.
-   :cite:`Baum1989` Baum, D. R., Rushmeier, H. E., & Winget, J. M. (1989). Improving radiosity
    solutions through the use of analytically determined form-factors. Computer Graphics
    (SIGGRAPH 89), 23(3), 325-334.
-   :cite:`Sutherland1974` Sutherland, I. E., & Hodgman, G. W. (1974). Reentrant polygon clipping.
    Communications of the ACM, 17(1), 32-42.
-   :cite:`VanOosterom1983` Van Oosterom, A., & Strackee, J. (1983). The solid angle of a plane
    triangle. IEEE Transactions on Biomedical Engineering, BME-30(2), 125-126.
-   :cite:`Paxton1959` Paxton, F. (1959). Solid angle calculation for a circular disk. Review of
    Scientific Instruments, 30(4), 254.
-   :cite:`Carlson1995` Carlson, B. C. (1995). Numerical computation of real or complex elliptic
    integrals. Numerical Algorithms, 10(1), 13-26.
-   :cite:`Howell` Howell, J. R. A catalog of radiation heat transfer configuration factors,
    section B (differential element to finite area: element to disk, element to sphere),
    http://www.thermalradiation.net/.
-   :cite:`Snyder1996` Snyder, J. M. (1996). Area light sources for real-time graphics. Microsoft
    Research technical report MSR-TR-96-11.
-   :cite:`Lagarde2014` Lagarde, S., & de Rousiers, C. (2014). Moving Frostbite to physically based
    rendering 3.0. SIGGRAPH 2014 course notes, section 4.7.
-   :cite:`Duff2017` Duff, T., Burgess, J., Christensen, P., Hery, C., Kensler, A., Liani, M., &
    Villemin, R. (2017). Building an orthonormal basis, revisited. Journal of Computer Graphics
    Techniques, 6(1), 1-8.
-   :cite:`Jakob2022` Jakob, W., et al. (2022). Mitsuba 3 renderer, plugin reference: ``spot``,
    ``directional``. https://mitsuba.readthedocs.io/.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.polynomial.legendre import leggauss

from lightlab.physics.arrays import as_float_array, float_dtype

__all__ = [
    "solid_angle_cap",
    "solid_angle_disk",
    "solid_angle_polygon",
    "irradiance_point",
    "irradiance_directional",
    "radiance_lambertian",
    "intensity_lambertian",
    "irradiance_polygon",
    "irradiance_rectangle",
    "irradiance_disk",
    "irradiance_sphere",
    "flux_point",
    "flux_spot_cosine",
    "flux_spot_mitsuba",
]

_PI = np.pi

# Gauss-Legendre rule on [0, 1] for the far-field branch of :func:`solid_angle_disk`. The integrand
# is analytic inside a Bernstein ellipse of parameter >= 4.2 there (its nearest singularities,
# s = r0 +/- iL where the distance to the ring of radius s vanishes, lie at least one disk radius
# from the interval of radii), so 20 nodes leave a truncation error of order 4.2**-40 = 1e-25.
_GL_NODES, _GL_WEIGHTS = leggauss(20)
_GL_NODES = 0.5 * (_GL_NODES + 1.0)
_GL_WEIGHTS = 0.5 * _GL_WEIGHTS

# Carlson's duplication stops once every argument is within this relative distance of their mean;
# the fifth-order series that follows then errs by about _CARLSON_TOLERANCE**6 = 1e-18.
_CARLSON_TOLERANCE = 1e-3
_CARLSON_MAX_ITERATIONS = 100


# --------------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------------


def _f64(a: Any, dtype: Any = np.float64) -> np.ndarray:
    """An array of the working precision (float64, or float32 in the renderer's float32 mode;
    float32 values beyond its range are clipped to its largest float)."""
    return np.asarray(a, dtype=np.float64) if dtype is np.float64 else as_float_array(a, dtype)


def _vector(a: Any, name: str, dtype: Any = np.float64) -> np.ndarray:
    a = _f64(a, dtype)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name}: expected an array of shape (..., 3), got shape {a.shape}")
    return a


def _dtype(dtype: Any) -> Any:
    """np.float64 or np.float32 (the scalar types, compared with ``is`` above), else ValueError."""
    return np.float64 if float_dtype(dtype) == np.float64 else np.float32


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(a, a))


def _unit(a: Any, name: str, dtype: Any = np.float64) -> np.ndarray:
    a = _vector(a, name, dtype)
    length = _norm(a)
    if np.any(length == 0) or not np.all(np.isfinite(length)):
        raise ValueError(f"{name}: directions and normals must be finite and non-zero")
    return a / length[..., None]


def _non_negative(a: Any, name: str, dtype: Any = np.float64) -> np.ndarray:
    a = _f64(a, dtype)
    if np.any(a < 0) or np.any(np.isnan(a)):
        raise ValueError(f"{name}: must be >= 0")
    return a


def _basis(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors ``u, v`` with ``(u, v, w)`` right-handed orthonormal (Duff et al. 2017)."""
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    sign = np.where(z >= 0, 1.0, -1.0).astype(w.dtype, copy=False)
    a = -1.0 / (sign + z)
    b = x * y * a
    u = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], axis=-1)
    v = np.stack([b, sign + y * y * a, -y], axis=-1)
    return u, v


def _polygon_plane(V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid ``g``, unit area normal (right-hand rule) and ``has_area`` of (..., k, 3) polygons.

    The area vector ``1/2 sum_i (v_i - g) x (v_{i+1} - g)`` is formed from vertices scaled to unit
    size, so that neither huge nor tiny coordinates overflow or underflow.
    """
    g = np.mean(V, axis=-2)
    rg = V - g[..., None, :]
    size = np.max(_norm(rg), axis=-1)
    rg = rg / np.where(size > 0, size, 1.0)[..., None, None]
    area_vector = 0.5 * np.sum(np.cross(rg, np.roll(rg, -1, axis=-2)), axis=-2)
    area = _norm(area_vector)
    has_area = area > 0
    return g, area_vector / np.where(has_area, area, 1.0)[..., None], has_area


def _scaled_to_unit(r: np.ndarray) -> np.ndarray:
    """(..., k, 3) vectors divided by the largest length in their group (0 stays 0)."""
    size = np.max(_norm(r), axis=-1)
    return r / np.where(size > 0, size, 1.0)[..., None, None]


def _carlson(x: Any, y: Any, z: Any, kind: str) -> np.ndarray:
    """Carlson's (1995) symmetric elliptic integrals R_F (``kind="F"``) and R_D (``kind="D"``).

    Duplication until every argument is within ``_CARLSON_TOLERANCE`` of the mean, then the
    fifth-order Taylor series. R_F needs at most one zero argument, R_D needs ``z > 0`` and at most
    one of ``x, y`` zero.
    """
    x, y, z = (np.array(t, dtype=np.float64) for t in np.broadcast_arrays(x, y, z))
    total = np.zeros_like(x)  # R_D's accumulated sum
    factor = 1.0
    weight = 3.0 if kind == "D" else 1.0
    for _ in range(_CARLSON_MAX_ITERATIONS):
        mean = (x + y + weight * z) / (2.0 + weight)
        spread = np.maximum(np.maximum(np.abs(mean - x), np.abs(mean - y)), np.abs(mean - z))
        if np.all(spread <= _CARLSON_TOLERANCE * mean):
            break
        sx, sy, sz = np.sqrt(x), np.sqrt(y), np.sqrt(z)
        lam = sx * sy + sy * sz + sz * sx
        if kind == "D":
            total = total + factor / (sz * (z + lam))
            factor *= 0.25
        x, y, z = 0.25 * (x + lam), 0.25 * (y + lam), 0.25 * (z + lam)
    mean = (x + y + weight * z) / (2.0 + weight)
    dx, dy = 1.0 - x / mean, 1.0 - y / mean
    if kind == "F":
        dz = -(dx + dy)
        e2 = dx * dy - dz * dz
        e3 = dx * dy * dz
        return (1.0 - e2 / 10.0 + e3 / 14.0 + e2 * e2 / 24.0 - 3.0 * e2 * e3 / 44.0) / np.sqrt(mean)
    dz = -(dx + dy) / 3.0
    ea = dx * dy
    eb = dz * dz
    ec = ea - eb
    ed = ea - 6.0 * eb
    ee = ed + ec + ec
    series = (
        1.0
        + ed * (-3.0 / 14.0 + 9.0 / 88.0 * ed - 9.0 / 52.0 * dz * ee)
        + dz * (ee / 6.0 + dz * (-9.0 / 22.0 * ec + dz * 3.0 / 26.0 * ea))
    )
    return 3.0 * total + factor * series / (mean * np.sqrt(mean))


def _carlson_rf(x: Any, y: Any, z: Any) -> np.ndarray:
    return _carlson(x, y, z, "F")


def _carlson_rd(x: Any, y: Any, z: Any) -> np.ndarray:
    return _carlson(x, y, z, "D")


def _ellipe_agm(m: np.ndarray, one_minus_m: np.ndarray) -> np.ndarray:
    """Complete elliptic integral of the second kind E(m) by the arithmetic-geometric mean.

    Quadratically convergent; accurate to rounding for ``m`` bounded away from 1 (the far branch of
    :func:`solid_angle_disk` has ``1 - m >= 1/9``, where ``1 - sum`` below is at least 0.5).
    """
    a = np.ones_like(m)
    b = np.sqrt(one_minus_m)
    total = 0.5 * m  # sum_j 2^(j - 1) c_j^2, c_0^2 = m
    weight = 1.0
    for _ in range(_CARLSON_MAX_ITERATIONS):
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), np.sqrt(a * b)
        total = total + weight * c * c
        weight *= 2.0
        # After a step with |c| <= 1e-9 a the next c is below 1e-18 a (quadratic convergence), so
        # a and the sum are final; a tighter test could wait forever on last-bit differences.
        if np.all(np.abs(c) <= 1e-9 * a):
            break
    return 0.5 * _PI / a * (1.0 - total)


def _atan_ratio(z: np.ndarray) -> np.ndarray:
    """arctan(z) / z, continuous at z = 0."""
    small = np.abs(z) < 1e-4
    safe = np.where(small, 1.0, z)
    return np.where(small, 1.0 - z * z / 3.0 + z**4 / 5.0, np.arctan(safe) / safe)


def _log1p_ratio(y: np.ndarray) -> np.ndarray:
    """log1p(y) / y, continuous at y = 0 (y > -1; callers mask y <= -1, evaluated here as if just above)."""
    small = np.abs(y) < 1e-4
    safe = np.where(small, 1.0, np.maximum(y, np.nextafter(y.dtype.type(-1.0), y.dtype.type(0.0))))
    return np.where(small, 1.0 - y / 2.0 + y * y / 3.0 - y**3 / 4.0, np.log1p(safe) / safe)


def _edge_term(a: np.ndarray, b: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Lambert's edge term Theta * (n . g) for the segment a -> b seen from the origin.

    ``Theta`` is the angle between ``a`` and ``b`` and ``g = (b x a) / |b x a|`` the unit normal of
    the plane through the origin, ``a`` and ``b``; a degenerate segment (``|b x a| = 0`` with
    ``a . b >= 0``) contributes 0.
    """
    c = np.cross(b, a)
    s = _norm(c)
    positive = s > 0
    s_safe = np.where(positive, s, 1.0)
    return np.where(positive, np.arctan2(s, _dot(a, b)) * _dot(n, c) / s_safe, 0.0)


# --------------------------------------------------------------------------------------------------
# Solid angles
# --------------------------------------------------------------------------------------------------


def solid_angle_cap(half_angle: Any) -> np.ndarray:
    """Solid angle of a spherical cap (a right circular cone) of the given half-angle.

    :math:`\\Omega = 2\\pi (1 - \\cos\\alpha) = 4\\pi \\sin^2(\\alpha / 2)`, evaluated in the second,
    cancellation-free form so that tiny caps keep full relative precision.

    Parameters
    ----------
    half_angle
        Half-angle :math:`\\alpha` of the cone, in rad, ``0 <= half_angle <= pi``.

    Returns
    -------
    numpy.ndarray
        Solid angle, in sr, in ``[0, 4 pi]``.

    Raises
    ------
    ValueError
        If a half-angle lies outside ``[0, pi]``.

    Examples
    --------
    >>> float(solid_angle_cap(np.pi / 2))  # a hemisphere
    6.28318530717959
    >>> float(solid_angle_cap(1e-8))  # pi alpha^2, where 2 pi (1 - cos(alpha)) gives 0
    3.14159265358979e-16
    """
    alpha = _f64(half_angle)
    if np.any(~((alpha >= 0) & (alpha <= _PI))):
        raise ValueError("half_angle: must lie in [0, pi] rad")
    return 4.0 * _PI * np.sin(0.5 * alpha) ** 2


def solid_angle_disk(p: Any, centre: Any, normal: Any, radius: Any) -> np.ndarray:
    """Solid angle subtended by a disk, seen from any point.

    Exact, in closed form: with the point at height :math:`L = |(p - c) \\cdot \\hat N|` above the
    disk's plane and at distance :math:`r_0` from its axis, Paxton (1959) gives, with
    :math:`R_{max} = \\sqrt{L^2 + (r_0 + R)^2}`, :math:`k^2 = 4 r_0 R / R_{max}^2` and
    :math:`\\xi = \\arctan(L / |R - r_0|)`,

    .. math::

        \\Omega = 2\\pi\\,[r_0 < R] - \\frac{2 L}{R_{max}} K(k)
                  \\mp \\pi \\Lambda_0(\\xi, k)\\qquad(- \\text{ if } r_0 < R,\\ +\\text{ else}),

    with :math:`K` the complete elliptic integral of the first kind and :math:`\\Lambda_0` Heuman's
    lambda function, both evaluated through Carlson's (1995) :math:`R_F, R_D`. On the axis this is
    :math:`2\\pi(1 - L / \\sqrt{L^2 + R^2})`.

    Paxton's terms cancel where the disk looks small; there (the point at least ``radius`` away from
    the disk) the function integrates instead, with 20-point Gauss-Legendre quadrature over the
    disk's radius, the exact azimuthal integral
    :math:`\\int_0^{2\\pi} L\\,d\\phi / (a - b\\cos\\phi)^{3/2} = 4 L E(m) / ((a - b)\\sqrt{a + b})`,
    whose integrand is analytic and positive (no cancellation). Both branches agree with brute-force
    quadrature to about 1e-14 relative.

    Parameters
    ----------
    p
        Viewpoint, in m, (..., 3).
    centre
        Centre of the disk, in m, (..., 3).
    normal
        Normal of the disk's plane (either sense; need not be unit), (..., 3).
    radius
        Radius of the disk, in m, ``>= 0``.

    Returns
    -------
    numpy.ndarray
        Solid angle (unsigned: the same from either side), in sr, in ``[0, 2 pi)``. A point in the
        disk's plane sees the disk edge-on: 0 (the limit from above the disk's interior is
        :math:`2\\pi`); a zero radius gives 0.

    Raises
    ------
    ValueError
        If a radius is negative or a normal is zero.

    Examples
    --------
    >>> float(solid_angle_disk([0, 0, 1], [0, 0, 0], [0, 0, 1], 1.0))  # 2 pi (1 - 1/sqrt(2))
    1.8403023690212
    >>> float(solid_angle_disk([1, 0, 1], [0, 0, 0], [0, 0, 1], 1.0))  # above the rim
    1.12268683361137
    """
    p = _vector(p, "p")
    c = _vector(centre, "centre")
    N = _unit(normal, "normal")
    R = _non_negative(radius, "radius")
    q = p - c
    height = np.abs(_dot(q, N))
    offset = _norm(np.cross(q, N))
    height, offset, R = np.broadcast_arrays(height, offset, R)
    valid = (height > 0) & (R > 0)
    R_safe = np.where(valid, R, 1.0)
    # Work in units of the radius.
    L = np.where(valid, height / R_safe, 1.0)
    r0 = np.where(valid, offset / R_safe, 0.0)
    rim2 = L * L + (r0 - 1.0) ** 2  # squared distance to the nearest rim point, >= L^2 > 0
    far = L * L + np.maximum(r0 - 1.0, 0.0) ** 2 >= 1.0  # at least a radius from the disk itself

    omega = np.zeros(L.shape)
    near = valid & ~far
    omega[near] = _disk_solid_angle_paxton(L[near], r0[near], rim2[near])
    far = valid & far
    omega[far] = _disk_solid_angle_rings(L[far], r0[far])
    return np.clip(omega, 0.0, 2.0 * _PI)


def _disk_solid_angle_paxton(L: np.ndarray, r0: np.ndarray, rim2: np.ndarray) -> np.ndarray:
    """Paxton's (1959) closed form for a unit disk, height L > 0, axis distance r0 (1-D arrays)."""
    rmax2 = L * L + (r0 + 1.0) ** 2
    rmax = np.sqrt(rmax2)
    k2 = 4.0 * r0 / rmax2
    kp2 = np.maximum(rim2 / rmax2, np.finfo(np.float64).tiny)  # 1 - k^2, without cancellation
    K = _carlson_rf(0.0, kp2, 1.0)
    E = K - k2 / 3.0 * _carlson_rd(0.0, kp2, 1.0)
    xi = np.arctan2(L, np.abs(1.0 - r0))
    s, c = np.sin(xi), np.cos(xi)
    arg = 1.0 - kp2 * s * s
    F_xi = s * _carlson_rf(c * c, arg, 1.0)
    E_xi = F_xi - kp2 / 3.0 * s**3 * _carlson_rd(c * c, arg, 1.0)
    heuman = 2.0 / _PI * (E * F_xi + K * E_xi - K * F_xi)
    inside = 2.0 * _PI - 2.0 * L / rmax * K - _PI * heuman
    outside = _PI * heuman - 2.0 * L / rmax * K
    return np.where(r0 < 1.0, inside, outside)


def _disk_solid_angle_rings(L: np.ndarray, r0: np.ndarray) -> np.ndarray:
    """Gauss-Legendre over the radius of exact ring solid angles, unit disk (1-D arrays)."""
    s = _GL_NODES[:, None]
    a_minus_b = L * L + (r0 - s) ** 2
    a_plus_b = L * L + (r0 + s) ** 2
    m = 4.0 * r0 * s / a_plus_b
    one_minus_m = a_minus_b / a_plus_b
    E_m = _ellipe_agm(m, one_minus_m)
    ring = 4.0 * L * E_m / (a_minus_b * np.sqrt(a_plus_b))
    return _GL_WEIGHTS @ (s * ring)


def solid_angle_polygon(p: Any, vertices: Any) -> np.ndarray:
    """Solid angle subtended by a planar polygon, seen from any point.

    Exact: the polygon is split into the fan of triangles :math:`(v_0, v_i, v_{i+1})` and each
    triangle's signed solid angle is Van Oosterom & Strackee's (1983)

    .. math::

        \\tan\\frac{\\Omega}{2} = \\frac{\\mathbf a \\cdot (\\mathbf b \\times \\mathbf c)}
            {abc + (\\mathbf a \\cdot \\mathbf b) c + (\\mathbf a \\cdot \\mathbf c) b
             + (\\mathbf b \\cdot \\mathbf c) a},

    evaluated with ``atan2`` (so each triangle's angle lies in :math:`(-2\\pi, 2\\pi)` with the right
    sign) where :math:`\\mathbf a, \\mathbf b, \\mathbf c` are the vertices relative to ``p``. The
    signed sum is exact for convex and non-convex simple polygons alike.

    Parameters
    ----------
    p
        Viewpoint, in m, (..., 3).
    vertices
        Vertices of a planar polygon, in m, (..., n, 3) with ``n >= 3``, in either order.

    Returns
    -------
    numpy.ndarray
        Solid angle (unsigned), in sr, in ``[0, 2 pi)``. A point in the polygon's plane (to within
        16 ulps, about 4e-15, of the distance to its farthest vertex) sees it edge-on: 0. A
        zero-area polygon gives 0.

    Raises
    ------
    ValueError
        If the polygon has fewer than three vertices.

    Examples
    --------
    >>> face = [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]  # a cube face, from the centre
    >>> float(solid_angle_polygon([0, 0, 0], face) / (4 * np.pi))
    0.16666666666666
    """
    V = _f64(vertices)
    if V.ndim < 2 or V.shape[-1] != 3 or V.shape[-2] < 3:
        raise ValueError(f"vertices: expected shape (..., n, 3) with n >= 3, got {V.shape}")
    p = _vector(p, "p")
    r = _scaled_to_unit(V - p[..., None, :])  # the solid angle is scale-free
    a = r[..., :1, :]
    b = r[..., 1:-1, :]
    c = r[..., 2:, :]
    la, lb, lc = _norm(a), _norm(b), _norm(c)
    numerator = _dot(a, np.cross(b, c))
    denominator = la * lb * lc + _dot(a, b) * lc + _dot(a, c) * lb + _dot(b, c) * la
    omega = np.abs(np.sum(2.0 * np.arctan2(numerator, denominator), axis=-1))
    # Edge-on viewpoints: the height above the plane against the distance to the farthest vertex.
    g, N_hat, has_area = _polygon_plane(V)
    offsets = V - p[..., None, :]
    scale = np.max(_norm(offsets), axis=-1)
    height = np.abs(_dot(N_hat, (p - g) / np.where(scale > 0, scale, 1.0)[..., None]))
    edge_on = ~has_area | (scale == 0) | (height <= 16.0 * np.finfo(np.float64).eps)
    return np.where(edge_on, 0.0, omega)


# --------------------------------------------------------------------------------------------------
# Point-like and directional sources, Lambertian surfaces
# --------------------------------------------------------------------------------------------------


def irradiance_point(I: Any, light_position: Any, x: Any, n: Any, dtype: Any = np.float64) -> np.ndarray:
    """Irradiance due to an isotropic point source: the inverse-square and cosine laws.

    :math:`E = I \\max(\\cos\\theta, 0) / d^2`, with :math:`d` the distance from the receiver to the
    source and :math:`\\theta` the angle between the receiver's normal and the direction to the
    source.

    Parameters
    ----------
    I
        Radiant intensity of the source, in W sr^-1.
    light_position
        Position of the source, in m, (..., 3).
    x
        Position of the receiver, in m, (..., 3).
    n
        Receiver's surface normal (need not be unit), (..., 3).
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of every operation and of the result.

    Returns
    -------
    numpy.ndarray
        Irradiance, in W m^-2. A receiver facing away (or edge-on) gets 0. At ``d = 0`` (receiver
        at the source) the point source is singular: the result is capped at the largest float for
        ``I > 0`` (as :class:`lightlab.physics.lights.PointLight` does), never ``inf`` or NaN; so is a result
        beyond the float range (d^2 below the smallest normal float, or I cos / d^2 overflowing).

    Examples
    --------
    >>> float(irradiance_point(100.0, [0, 0, 2], [0, 0, 0], [0, 0, 1]))  # 100 / 2**2
    25.0
    >>> float(irradiance_point(100.0, [0, 2, 2], [0, 0, 0], [0, 0, 1]))  # 100 cos(45 deg) / 8
    8.838834764831
    """
    dt = _dtype(dtype)
    I = _f64(I, dt)
    n = _unit(n, "n", dt)
    to_light = _vector(light_position, "light_position", dt) - _vector(x, "x", dt)
    d = _norm(to_light)
    d_safe = np.where(d > 0, d, 1.0)
    cos_theta = np.maximum(_dot(n, to_light) / d_safe, 0.0)
    big = np.finfo(dt).max
    with np.errstate(over="ignore", under="ignore"):
        E = np.minimum(I * cos_theta / np.maximum(d_safe * d_safe, np.finfo(dt).tiny), big)
    return np.where(d > 0, E, np.where(I > 0, big, 0.0).astype(dt, copy=False))


def irradiance_directional(E_perp: Any, direction: Any, n: Any) -> np.ndarray:
    """Irradiance due to a directional (collimated) source.

    :math:`E = E_\\perp \\max(-\\hat d \\cdot \\hat n, 0)`, where :math:`\\hat d` is the direction in
    which the light **travels** (Mitsuba's ``directional`` emitter convention): a receiver whose
    normal points against ``direction`` is lit head-on.

    Parameters
    ----------
    E_perp
        Irradiance on a surface perpendicular to the beam, in W m^-2.
    direction
        Direction of propagation of the light (need not be unit), (..., 3).
    n
        Receiver's surface normal (need not be unit), (..., 3).

    Returns
    -------
    numpy.ndarray
        Irradiance, in W m^-2; 0 for a receiver facing away from the light or edge-on to it.

    Examples
    --------
    >>> float(irradiance_directional(3.0, [0, 0, -1], [0, 0, 1]))  # light going down, floor up
    3.0
    >>> float(irradiance_directional(3.0, [0, -1, -1], [0, 0, 1]))  # 3 cos(45 deg)
    2.121320343559
    >>> float(irradiance_directional(3.0, [0, 0, 1], [0, 0, 1]))  # lit from behind
    0.0
    """
    d = _unit(direction, "direction")
    n = _unit(n, "n")
    return _f64(E_perp) * np.maximum(-_dot(d, n), 0.0)


def radiance_lambertian(rho: Any, E: Any) -> np.ndarray:
    """Radiance reflected by a Lambertian surface: :math:`L = \\rho E / \\pi`.

    Parameters
    ----------
    rho
        Diffuse reflectance (albedo), unitless, in ``[0, 1]`` for a physical surface.
    E
        Irradiance on the surface, in W m^-2.

    Returns
    -------
    numpy.ndarray
        Reflected radiance, the same in every direction, in W m^-2 sr^-1.

    Examples
    --------
    >>> float(radiance_lambertian(0.5, np.pi))
    0.5
    """
    return _f64(rho) * _f64(E) / _PI


def intensity_lambertian(I0: Any, theta: Any) -> np.ndarray:
    """Radiant intensity of a Lambertian (cosine) emitter: :math:`I = I_0 \\max(\\cos\\theta, 0)`.

    Parameters
    ----------
    I0
        Intensity along the emitter's normal, in W sr^-1.
    theta
        Angle from the emitter's normal, in rad.

    Returns
    -------
    numpy.ndarray
        Radiant intensity, in W sr^-1; 0 behind the emitter (``theta >= pi/2``).

    Examples
    --------
    >>> intensity_lambertian(2.0, np.array([0.0, np.pi / 3, np.pi]))
    array([2., 1., 0.])
    """
    return _f64(I0) * np.maximum(np.cos(_f64(theta)), 0.0)


# --------------------------------------------------------------------------------------------------
# Area emitters
# --------------------------------------------------------------------------------------------------


def irradiance_polygon(Le: Any, x: Any, n: Any, vertices: Any, dtype: Any = np.float64) -> np.ndarray:
    """Irradiance due to a uniform, one-sided Lambertian planar polygon.

    Lambert's contour formula (Lambert 1760; Baum et al. 1989; Arvo 1995),

    .. math::

        E = \\frac{L_e}{2} \\sum_i \\Theta_i\\, (\\hat n \\cdot \\hat g_i),

    where :math:`\\Theta_i` is the angle the edge :math:`v_i v_{i+1}` subtends at :math:`x` and
    :math:`\\hat g_i` the unit normal of the plane through :math:`x, v_i, v_{i+1}`, oriented as
    :math:`(v_{i+1} - x) \\times (v_i - x)`. It is exact for convex and non-convex simple polygons.

    Horizon: only the part of the polygon above the receiver's tangent plane
    :math:`\\hat n \\cdot (y - x) \\ge 0` contributes. The polygon is clipped against that plane
    edge by edge as in Sutherland & Hodgman (1974): the kept part of every edge enters the sum, and
    the clipped boundary's pieces along the plane (from each exit point to an entry point) add the
    signed angle they subtend at :math:`x`, which telescopes to a sum over the crossing points, so
    the result is exact for any polygon partly below the horizon.

    Orientation: the polygon emits along its right-hand area normal
    :math:`\\tfrac12 \\sum_i v_i \\times v_{i+1}` (for a convex polygon the direction of
    :math:`(v_1 - v_0) \\times (v_2 - v_0)`): seen from the lit side, its vertices run
    counter-clockwise.

    Parameters
    ----------
    Le
        Radiance of the emitter (uniform, Lambertian), in W m^-2 sr^-1.
    x
        Position of the receiver, in m, (..., 3).
    n
        Receiver's surface normal (need not be unit), (..., 3).
    vertices
        Vertices of the planar emitter, in m, (..., k, 3) with ``k >= 3``.
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of every operation and of the result.

    Returns
    -------
    numpy.ndarray
        Irradiance, in W m^-2. 0 for a receiver behind the emitter, in its plane, or facing away
        from all of it, and for a zero-area polygon.

    Raises
    ------
    ValueError
        If the polygon has fewer than three vertices, or a normal is zero.

    Notes
    -----
    The sum's terms are of the order of the polygon's angular size while the result is of the order
    of its solid angle, so the relative rounding error grows like (distance / size) * 1e-16.

    Examples
    --------
    A square of half-side 1 at height 1, emitting downwards onto a receiver facing up:

    >>> square = [[-1, -1, 1], [-1, 1, 1], [1, 1, 1], [1, -1, 1]]
    >>> float(irradiance_polygon(1.0, [0, 0, 0], [0, 0, 1], square))  # 4 arctan(1/sqrt(2))/sqrt(2)
    1.74083950273
    >>> float(irradiance_polygon(1.0, [0, 0, 2], [0, 0, -1], square))  # behind it
    0.0
    """
    dt = _dtype(dtype)
    V = _f64(vertices, dt)
    if V.ndim < 2 or V.shape[-1] != 3 or V.shape[-2] < 3:
        raise ValueError(f"vertices: expected shape (..., k, 3) with k >= 3, got {V.shape}")
    x = _vector(x, "x", dt)
    n = _unit(n, "n", dt)
    Le = _f64(Le, dt)

    g, N_hat, has_area = _polygon_plane(V)
    in_front = has_area & (_dot(N_hat, x - g) > 0)

    # Only directions matter (Lambert's formula is scale-free): vertices relative to x, scaled.
    n_e = n[..., None, :]
    r_i = _scaled_to_unit(V - x[..., None, :])
    r_j = np.roll(r_i, -1, axis=-2)
    d_i = _dot(r_i, n_e)
    d_j = _dot(r_j, n_e)
    in_i = d_i >= 0
    in_j = d_j >= 0
    crossing = in_i != in_j
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(crossing, d_i / np.where(crossing, d_i - d_j, 1.0), 0.0)
    point = r_i + t[..., None] * (r_j - r_i)
    start = np.where(in_i[..., None], r_i, point)
    end = np.where(in_j[..., None], r_j, point)
    edges = np.where(in_i | in_j, _edge_term(start, end, n_e), 0.0)
    total = np.sum(edges, axis=-1)

    # Pieces of the clipped boundary along the horizon plane: they lie on the line where the
    # emitter's plane meets it, which subtends less than pi at x; measuring each crossing point's
    # angle about n from the direction m towards that line, a piece from an exit point to an entry
    # point contributes phi(exit) - phi(entry).
    m = _dot(N_hat, n)[..., None] * n - N_hat
    m_e = m[..., None, :]
    phi = np.arctan2(_dot(n_e, np.cross(m_e, point)), _dot(m_e, point))
    exits = in_i & ~in_j
    entries = ~in_i & in_j
    total = total + np.sum(np.where(exits, phi, 0.0), axis=-1) - np.sum(np.where(entries, phi, 0.0), axis=-1)

    E = 0.5 * Le * np.maximum(total, 0.0)
    return np.where(in_front, E, 0.0)


def irradiance_rectangle(Le: Any, x: Any, n: Any, centre: Any, u_half: Any, v_half: Any,
                         dtype: Any = np.float64) -> np.ndarray:
    """Irradiance due to a uniform, one-sided Lambertian rectangle (parallelogram).

    The emitter has vertices ``centre -/+ u_half -/+ v_half`` and emits along ``u_half x v_half``;
    see :func:`irradiance_polygon` (exact, horizon clipping included).

    Parameters
    ----------
    Le
        Radiance of the emitter, in W m^-2 sr^-1.
    x
        Position of the receiver, in m, (..., 3).
    n
        Receiver's surface normal (need not be unit), (..., 3).
    centre
        Centre of the rectangle, in m, (..., 3).
    u_half, v_half
        Half-edge vectors, in m, (..., 3); the rectangle is lit on the side of ``u_half x v_half``.
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of every operation and of the result.

    Returns
    -------
    numpy.ndarray
        Irradiance, in W m^-2 (0 behind the emitter or in its plane).

    Examples
    --------
    The receiver at a corner's normal of a 1 m x 2 m rectangle 1 m away, parallel to it:

    >>> E = irradiance_rectangle(1.0, [0, 0, 0], [0, 0, 1], [0.5, 1, 1], [0.5, 0, 0], [0, -1, 0])
    >>> float(E)  # pi times Howell's element-to-parallel-rectangle factor
    0.525824101542
    """
    dt = _dtype(dtype)
    c = _vector(centre, "centre", dt)
    u = _vector(u_half, "u_half", dt)
    v = _vector(v_half, "v_half", dt)
    vertices = np.stack([c - u - v, c + u - v, c + u + v, c - u + v], axis=-2)
    return irradiance_polygon(Le, x, n, vertices, dt)


FAR_DISK = 1e60
"""Beyond this many radii a disk emitter is evaluated as the point source it then is."""

FAR_DISK_FLOAT32 = 1e6
"""float32 counterpart of :data:`FAR_DISK`: the exact form's w (a + w) grows as |q|^4 (in radii)
and overflows float32 beyond about 1e9 radii; at 1e6 radii the point-source form is exact to
(R / d)^2 = 1e-12, far below float32's rounding (6e-8)."""


@np.errstate(over="ignore", invalid="ignore")  # the exact form overflows only where E_far replaces it
def irradiance_disk(Le: Any, x: Any, n: Any, centre: Any, disk_normal: Any, radius: Any,
                    dtype: Any = np.float64) -> np.ndarray:
    """Irradiance due to a uniform, one-sided Lambertian disk.

    The disk emits into the half-space ``disk_normal`` points into. On its axis, for a receiver
    facing it, :math:`E = \\pi L_e R^2 / (h^2 + R^2)`. In general (any receiver position and tilt) the
    function evaluates Lambert's contour formula (Arvo 1995) along the rim in closed form: with the
    rim at :math:`\\mathbf r(t) = \\mathbf c - \\mathbf x + R(\\cos t\\, \\hat u + \\sin t\\, \\hat v)`,

    .. math::

        E = \\frac{L_e}{2} \\oint \\frac{\\hat n \\cdot (\\mathbf r' \\times \\mathbf r)}
            {|\\mathbf r|^2}\\, dt
          = \\frac{L_e}{2} \\int \\frac{P + Q\\cos t + S \\sin t}{a + b\\cos t + c\\sin t}\\, dt,

    a rational trigonometric integral with an elementary antiderivative (an arctangent, a logarithm
    and a linear term). Over the whole rim, with the receiver at height :math:`h` above the disk's
    plane and at distance :math:`r_0` from its axis, :math:`\\mathbf q_\\parallel` the in-plane part of
    :math:`\\mathbf c - \\mathbf x`, :math:`a = h^2 + r_0^2 + R^2`,
    :math:`w = \\sqrt{(h^2 + (r_0 - R)^2)(h^2 + (r_0 + R)^2)}` and :math:`X = h^2 + R^2 - r_0^2`,

    .. math::

        E = \\pi L_e R^2 \\frac{2 h\\, (\\hat n \\cdot \\mathbf q_\\parallel)
            - (\\hat n \\cdot \\hat N)(w + X)}{w (a + w)},

    written so that nothing cancels near the rim (:math:`w + X = 4 r_0^2 h^2 / (w - X)` where
    :math:`X < 0`). For a receiver parallel to the disk and facing it this is Howell's
    element-to-parallel-disk factor (catalogue, section B),
    :math:`E = \\tfrac{\\pi L_e}{2}[1 - (h^2 + r_0^2 - R^2) / w]`.

    Horizon: when the disk straddles the receiver's tangent plane, the contour is the arc above the
    plane plus the chord along it (the chord's term is the angle it subtends at ``x``), so the
    horizon-cut case is exact too.

    Accuracy: agrees with brute-force quadrature of :math:`L_e \\cos\\theta_x \\cos\\theta_e / r^2`
    over the disk to about 1e-14 (relative, or relative to :math:`\\pi L_e` for tiny horizon-cut
    values), also close to the rim (checked down to heights of 1e-6 R in horizon-cut cases and
    1e-10 R otherwise).

    Parameters
    ----------
    Le
        Radiance of the emitter, in W m^-2 sr^-1.
    x
        Position of the receiver, in m, (..., 3).
    n
        Receiver's surface normal (need not be unit), (..., 3).
    centre
        Centre of the disk, in m, (..., 3).
    disk_normal
        Normal of the disk, pointing to the side it emits into (need not be unit), (..., 3).
    radius
        Radius of the disk, in m, ``>= 0``.
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of every operation and of the result.

    Returns
    -------
    numpy.ndarray
        Irradiance, in W m^-2. 0 for a receiver behind the disk or in its plane (its rim
        included), for a disk entirely below the receiver's horizon, and for a zero radius.

    Raises
    ------
    ValueError
        If a radius is negative or a normal is zero.

    Examples
    --------
    >>> float(irradiance_disk(1.0, [0, 0, 1], [0, 0, -1], [0, 0, 0], [0, 0, 1], 1.0))  # pi/2
    1.5707963267949
    >>> float(irradiance_disk(1.0, [0, 0, 1], [1, 0, 0], [0, 0, 0], [0, 0, 1], 1.0))  # (pi - 2)/4
    0.285398163397
    """
    dt = _dtype(dtype)
    x = _vector(x, "x", dt)
    n = _unit(n, "n", dt)
    c = _vector(centre, "centre", dt)
    N = _unit(disk_normal, "disk_normal", dt)
    R = _non_negative(radius, "radius", dt)
    Le = _f64(Le, dt)

    u, v = _basis(N)
    q = c - x
    shape = np.broadcast_shapes(q.shape[:-1], n.shape[:-1], N.shape[:-1], R.shape, Le.shape)
    q, n, u, v, N = (np.broadcast_to(t, shape + (3,)) for t in (q, n, u, v, N))
    has_radius = np.broadcast_to(R > 0, shape)
    # E depends on ratios only: work in units of the radius (no overflow or underflow of squares).
    q = q / np.where(has_radius, np.broadcast_to(R, shape), 1.0)[..., None]
    R = np.where(has_radius, 1.0, 0.0).astype(dt, copy=False)
    h = -_dot(q, N)  # height of the receiver above the disk's plane
    in_front = h > 0
    qu, qv = _dot(q, u), _dot(q, v)
    r0 = np.hypot(qu, qv)  # distance of the receiver from the disk's axis
    a_minus_rho = h * h + (r0 - R) ** 2  # squared distance to the nearest rim point
    a_plus_rho = h * h + (r0 + R) ** 2  # ... and to the farthest
    a = 0.5 * (a_minus_rho + a_plus_rho)
    rho = 2.0 * R * r0
    safe = in_front & (a_minus_rho > 0)
    a_minus_rho = np.where(safe, a_minus_rho, 1.0)
    a_plus_rho = np.where(safe, a_plus_rho, 1.0)
    w = np.sqrt(a_minus_rho) * np.sqrt(a_plus_rho)

    # Numerator P + Q cos t + S sin t, P = -R^2 n.N (P enters only through G below).
    Q = R * _dot(n, np.cross(v, q))
    S = -R * _dot(n, np.cross(u, q))
    beta = np.arctan2(qv, qu)  # phase of the denominator: a + rho cos(t - beta)
    cb, sb = np.cos(beta), np.sin(beta)
    Qs = Q * cb + S * sb
    Ss = S * cb - Q * sb

    # Whole rim: pi (P - Qs rho / (a + w)) / w, rearranged so that no terms cancel near the rim:
    # with X = h^2 + R^2 - r0^2, w + X = 4 r0^2 h^2 / (w - X).
    X = h * h + (R - r0) * (R + r0)
    w_plus_X = np.where(X >= 0, w + X, 4.0 * r0 * r0 * h * h / np.where(X >= 0, 1.0, w - X))
    q_plane_n = _dot(n, q) + h * _dot(n, N)  # n . (in-plane part of q)
    G = R * R * (2.0 * h * q_plane_n - _dot(n, N) * w_plus_X) / (a + w)  # P - Qs rho / (a + w)
    E_full = _PI * G / w

    # Horizon: n . r(t) = d0 + A cos(t - t0).
    d0 = _dot(n, q)
    nu, nv = _dot(n, u), _dot(n, v)
    A = R * np.hypot(nu, nv)
    full = d0 >= A
    cut = (d0 > -A) & ~full
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = np.arccos(np.clip(np.where(cut, -d0 / np.where(cut, A, 1.0), 0.0), -1.0, 1.0))
    t0 = np.arctan2(nv, nu)
    centre_s = np.mod(t0 - beta + _PI, 2.0 * _PI) - _PI  # arc centre in s = t - beta, in [-pi, pi)
    s1 = centre_s - alpha
    s2 = centre_s + alpha

    sq_apr = np.sqrt(a_plus_rho)
    kappa = 2.0 / (sq_apr * (np.sqrt(a_minus_rho) + sq_apr))  # (1 - k) / rho
    k = np.sqrt(a_minus_rho / a_plus_rho)

    def antiderivatives(s):
        # With tan(psi/2) = k tan(s/2): psi / w is an antiderivative of 1 / (a + rho cos s), and
        # (s - psi) / rho - psi rho / (w (a + w)) one of cos s / (a + rho cos s). The difference
        # s - psi = 2 arctan(kappa rho sin s / (2 Y)), Y = cos^2(s/2) + k sin^2(s/2), is formed
        # directly (its ratio to rho stays finite on the axis, rho = 0).
        half = 0.5 * s
        Y = np.cos(half) ** 2 + k * np.sin(half) ** 2
        z = kappa * rho * np.sin(s) / (2.0 * Y)
        delta_over_rho = kappa * np.sin(s) / Y * _atan_ratio(z)
        psi = s - rho * delta_over_rho
        return psi, delta_over_rho

    psi1, d1 = antiderivatives(s1)
    psi2, d2 = antiderivatives(s2)
    t1 = t0 - alpha  # the rim enters the upper half-space here...
    t2 = t0 + alpha  # ... and leaves it here
    r1 = q + R[..., None] * (np.cos(t1)[..., None] * u + np.sin(t1)[..., None] * v)
    r2 = q + R[..., None] * (np.cos(t2)[..., None] * u + np.sin(t2)[..., None] * v)
    r1_sq = np.where(safe, _dot(r1, r1), 1.0)
    cos_diff = -2.0 * np.sin(centre_s) * np.sin(alpha)  # cos s2 - cos s1
    f3 = -(cos_diff / r1_sq) * _log1p_ratio(rho * cos_diff / r1_sq)
    arc = G * (psi2 - psi1) / w + Qs * (d2 - d1) + Ss * f3
    chord = _edge_term(r2, r1, n)  # along the horizon, from the exit point back to the entry point
    E_cut = 0.5 * (arc + chord)

    E = np.where(full, E_full, np.where(cut, E_cut, 0.0))
    # Far from a small disk (|q| > FAR_DISK radii) the squares above overflow; there the disk is a
    # point source of intensity pi R^2 Le cos(theta_e) to far below rounding ((R/d)^2 < 1e-120):
    # E = pi cos_e cos_r / |q|^2 in units of R, divided step by step (no overflow, clean underflow).
    if dt is np.float64:
        qn = np.sqrt(_dot(q, q))
    else:  # |q| scaled by its largest component: (1e20 radii)^2 would overflow float32
        qm = np.max(np.abs(q), axis=-1)
        qm_safe = np.where(qm > 0, qm, 1.0)
        qn = qm * np.sqrt(_dot(q / qm_safe[..., None], q / qm_safe[..., None]))
    far = qn > (FAR_DISK if dt is np.float64 else FAR_DISK_FLOAT32)
    qs = np.where(far, qn, 1.0)
    E_far = _PI * (np.maximum(h, 0.0) / qs) * (np.maximum(_dot(n, q), 0.0) / qs) / qs / qs
    E = np.where(far, E_far, E)
    return Le * np.where((safe | far) & has_radius, np.maximum(E, 0.0), 0.0)


def irradiance_sphere(Le: Any, x: Any, n: Any, centre: Any, radius: Any, dtype: Any = np.float64) -> np.ndarray:
    """Irradiance due to a uniform Lambertian sphere.

    From a receiver at distance :math:`d` from the centre the sphere fills a cone of half-angle
    :math:`\\gamma`, :math:`\\sin\\gamma = r / d`; let :math:`\\theta` be the angle between the
    receiver's normal and the direction to the centre. If the cone is entirely above the horizon
    (:math:`\\cos\\theta \\ge \\sin\\gamma`),

    .. math:: E = \\pi L_e \\sin^2\\gamma \\cos\\theta = \\pi L_e (r/d)^2 \\cos\\theta,

    the inverse-square law of a point source of intensity :math:`\\pi r^2 L_e`. If the horizon cuts
    it (:math:`|\\cos\\theta| < \\sin\\gamma`), Snyder's (1996) exact form (as in Lagarde &
    de Rousiers 2014; see also the element-to-sphere entries of Howell's catalogue, section B) with
    :math:`x = \\cot\\gamma` and :math:`y = -x \\cot\\theta`:

    .. math::

        E = L_e\\left[\\left(\\cos\\theta \\arccos y - x \\sin\\theta\\sqrt{1 - y^2}\\right)
            \\sin^2\\gamma + \\arctan\\frac{\\sin\\theta \\sqrt{1 - y^2}}{x}\\right];

    and 0 if the cone is entirely below the horizon (:math:`\\cos\\theta \\le -\\sin\\gamma`).

    Parameters
    ----------
    Le
        Radiance of the sphere's surface, in W m^-2 sr^-1.
    x
        Position of the receiver, in m, (..., 3).
    n
        Receiver's surface normal (need not be unit), (..., 3).
    centre
        Centre of the sphere, in m, (..., 3).
    radius
        Radius of the sphere, in m, ``>= 0``.
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of every operation and of the result.

    Returns
    -------
    numpy.ndarray
        Irradiance, in W m^-2. A receiver on the sphere's surface gets the limit
        :math:`\\pi L_e (1 + \\cos\\theta) / 2`; a receiver inside the sphere (which emits outwards)
        and a zero radius give 0.

    Raises
    ------
    ValueError
        If a radius is negative or a normal is zero.

    Examples
    --------
    >>> float(irradiance_sphere(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 2], 1.0))  # pi / 4
    0.7853981633974
    >>> float(irradiance_sphere(1.0, [0, 0, 0], [1, 0, 0], [0, 0, 2], 1.0))  # horizon-cut
    0.0905860737061
    """
    dt = _dtype(dtype)
    x = _vector(x, "x", dt)
    n = _unit(n, "n", dt)
    q = _vector(centre, "centre", dt) - x
    r = _non_negative(radius, "radius", dt)
    Le = _f64(Le, dt)
    shape = np.broadcast_shapes(q.shape[:-1], n.shape[:-1], r.shape, Le.shape)
    q, n = np.broadcast_to(q, shape + (3,)), np.broadcast_to(n, shape + (3,))
    r = np.broadcast_to(r, shape)
    d = _norm(q)
    outside = (d >= r) & (r > 0)
    d_safe = np.where(outside, d, 1.0)
    r_safe = np.where(outside, r, 1.0)
    cos_theta = _dot(n, q) / d_safe
    sin_theta = _norm(np.cross(n, q)) / d_safe
    sin_gamma = r_safe / d_safe
    sin2_gamma = sin_gamma * sin_gamma
    full = outside & (cos_theta >= sin_gamma)
    cut = outside & (cos_theta > -sin_gamma) & ~full
    cot_gamma = np.sqrt(np.maximum(d_safe - r_safe, 0.0) / r_safe * ((d_safe + r_safe) / r_safe))
    sin_theta_safe = np.where(cut, sin_theta, 1.0)  # sin(theta) > cos(gamma) >= 0 in the cut case
    y = np.clip(-cot_gamma * cos_theta / sin_theta_safe, -1.0, 1.0)
    sy = np.sqrt((1.0 - y) * (1.0 + y))
    E_cut = (cos_theta * np.arccos(y) - cot_gamma * sin_theta * sy) * sin2_gamma + np.arctan2(
        sin_theta * sy, cot_gamma
    )
    E_full = _PI * sin2_gamma * cos_theta
    E = np.where(full, E_full, np.where(cut, np.maximum(E_cut, 0.0), 0.0))
    return Le * np.where(outside, E, 0.0)


# --------------------------------------------------------------------------------------------------
# Flux
# --------------------------------------------------------------------------------------------------


def flux_point(I: Any) -> np.ndarray:
    """Radiant flux of an isotropic point source: :math:`\\Phi = 4\\pi I`.

    Parameters
    ----------
    I
        Radiant intensity, in W sr^-1.

    Returns
    -------
    numpy.ndarray
        Radiant flux, in W.

    Examples
    --------
    >>> float(flux_point(1.0 / (4 * np.pi)))
    1.0
    """
    return 4.0 * _PI * _f64(I)


def flux_spot_cosine(I: Any, m: Any) -> np.ndarray:
    """Radiant flux of a spot light with the profile :math:`I(\\theta) = I \\max(\\cos\\theta, 0)^m`.

    :math:`\\Phi = 2\\pi \\int_0^{\\pi/2} I \\cos^m\\theta \\sin\\theta\\, d\\theta = 2\\pi I / (m + 1)`.

    Parameters
    ----------
    I
        On-axis radiant intensity, in W sr^-1.
    m
        Exponent of the profile, unitless, ``m >= 0`` (``m = 0``: a hemisphere of constant
        intensity; ``m = 1``: a Lambertian emitter).

    Returns
    -------
    numpy.ndarray
        Radiant flux, in W.

    Raises
    ------
    ValueError
        If an exponent is negative.

    Examples
    --------
    >>> float(flux_spot_cosine(1.0, 1.0))  # a Lambertian emitter: pi I
    3.14159265358979
    """
    m = _non_negative(m, "m")
    return 2.0 * _PI * _f64(I) / (m + 1.0)


def flux_spot_mitsuba(I: Any, cutoff_angle_deg: Any, beam_width_deg: Any) -> np.ndarray:
    """Radiant flux of Mitsuba 3's ``spot`` emitter.

    Mitsuba's profile is :math:`I` inside the beam width :math:`b`, falls *linearly in angle* to 0
    at the cutoff angle :math:`c` (:math:`I (c - \\theta)/(c - b)`), and is 0 beyond (both
    half-angles from the axis). With :math:`\\int (c - t)\\sin t\\,dt = -(c - t)\\cos t - \\sin t`,

    .. math::

        \\Phi = 2\\pi I\\left[(1 - \\cos b) + \\frac{(c - b)\\cos b + \\sin b - \\sin c}{c - b}\\right],

    evaluated as :math:`2\\sin^2(b/2) + \\sin b\\,\\frac{2\\sin^2(\\delta/2)}{\\delta} +
    \\cos b\\,\\frac{\\delta - \\sin\\delta}{\\delta}` (:math:`\\delta = c - b`, the last ratio by its
    series for small :math:`\\delta`) so that a narrow transition loses no precision. A hard edge
    (:math:`b = c`) gives the limit :math:`2\\pi I (1 - \\cos c)`.

    Parameters
    ----------
    I
        Radiant intensity inside the beam (Mitsuba's ``intensity``), in W sr^-1.
    cutoff_angle_deg
        Cutoff half-angle :math:`c`, in degrees, ``0 <= c <= 180``.
    beam_width_deg
        Beam-width half-angle :math:`b`, in degrees, ``0 <= b <= c``.

    Returns
    -------
    numpy.ndarray
        Radiant flux, in W.

    Raises
    ------
    ValueError
        If the angles are outside ``0 <= beam_width <= cutoff <= 180``.

    Examples
    --------
    >>> float(flux_spot_mitsuba(1.0, 90.0, 90.0))  # a hard-edged hemisphere: 2 pi
    6.28318530717959
    >>> float(flux_spot_mitsuba(1.0, 20.0, 15.0))  # Mitsuba's defaults
    0.292706235113
    """
    c = _f64(cutoff_angle_deg)
    b = _f64(beam_width_deg)
    if np.any(~((0 <= b) & (b <= c) & (c <= 180))):
        raise ValueError("cutoff_angle_deg, beam_width_deg: need 0 <= beam_width <= cutoff <= 180")
    c = np.deg2rad(c)
    b = np.deg2rad(b)
    delta = c - b
    small = delta < 0.5
    delta_safe = np.where(delta > 0, delta, 1.0)
    # (delta - sin delta) / delta = sum_k (-1)^(k+1) delta^(2k) / (2k + 1)!, k >= 1
    d2 = delta * delta
    series = d2 / 6.0 * (1 - d2 / 20.0 * (1 - d2 / 42.0 * (1 - d2 / 72.0 * (1 - d2 / 110.0 * (1 - d2 / 156.0)))))
    ratio_sin = np.where(small, series, (delta - np.sin(delta)) / delta_safe)
    ratio_cos = np.where(delta > 0, 2.0 * np.sin(0.5 * delta) ** 2 / delta_safe, 0.0)
    core = 2.0 * np.sin(0.5 * b) ** 2
    transition = np.sin(b) * ratio_cos + np.cos(b) * ratio_sin
    return 2.0 * _PI * _f64(I) * (core + transition)
