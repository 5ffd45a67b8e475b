"""
Ray intersection
================

Exact, vectorised float64 ray/shape intersection for lightlab's ray caster. Every function takes rays
with origins ``o`` and directions ``d`` (arrays of shape (..., 3) that broadcast against each other,
in metres; ``d`` unit length) and returns the distance ``t`` (...) in metres along the ray to the
*nearest* hit with ``t > t_min``, or ``inf`` where there is none; what shading needs besides comes
with it.

- :func:`intersect_sphere` sphere (centre, radius); normal ``(p - centre) / radius``.
- :func:`intersect_plane` infinite plane (point, normal).
- :func:`intersect_rectangle` rectangle (centre, normal, u axis, half extents) and the local
  coordinates ``(u, v)`` in [-1, 1]^2 of the hit, as a :class:`RectangleHit`.
- :func:`intersect_disk` disk (centre, normal, radius).
- :func:`intersect_triangles` nearest of T triangles (Moller-Trumbore), the index of the triangle
  hit and its barycentric coordinates, as a :class:`TriangleHit`; chunked over rays (and over
  triangles when there are many) so that memory stays bounded.
- :data:`EDGE_TOLERANCE`, :data:`PARALLEL_COSINE`, :data:`DEGENERATE_SINE`,
  :data:`CHUNK_ELEMENTS` the named tolerances and the chunk size.

Conventions
-----------
- ``t`` is a distance in metres when ``d`` is unit length (in general, a multiple of ``d``); the
  hit point is ``p = o + t d``. A miss is ``t = inf``, never NaN; the other outputs of a miss are 0
  (or -1 for a triangle index). ``t_min`` (metres, scalar or one per ray) excludes hits at
  ``t <= t_min``: a shadow or continuation ray that starts on a surface passes a small positive
  ``t_min`` (a relative epsilon such as ``1e-9 * scene size``) so it cannot hit that surface again
  at t = 0. A caller wanting "any hit before distance L" tests ``t < L``.
- All shapes are two-sided: a ray hits from either side; the caller orients the normal.
- Rays parallel to a planar shape (within :data:`PARALLEL_COSINE` of its plane, as a cosine) miss,
  including rays lying in the plane. Degenerate shapes (zero normal, zero area, non-positive radius
  or half extent, a ``u_axis`` parallel to the normal) never hit.
- Boundaries are inclusive with a tolerance :data:`EDGE_TOLERANCE`, relative to the shape's size
  (barycentric units for a triangle, local coordinates for a rectangle, radius for a disk), so a ray
  aimed exactly at an edge or a vertex shared by two triangles of a mesh hits at least one of them
  despite rounding: meshes are watertight, at the cost of enlarging every shape by a relative
  ``1e-10``.
- No function emits numpy floating-point warnings (they are suppressed internally); inputs with NaN
  give misses.
- Precision: every function takes ``dtype`` (``np.float64`` by default, or ``np.float32``, the
  renderer's float32 mode): all arithmetic then runs in that precision and the outputs have it.
  float32 uses its own boundary tolerances (:data:`EDGE_TOLERANCE_FLOAT32` for triangles,
  :data:`EDGE_TOLERANCE_FLOAT32_PLANAR` for rectangles and disks), since 1e-10 is below its
  resolution.

References
----------
- E. Haines, J. Guenther, T. Akenine-Moller, "Precision Improvements for Ray/Sphere Intersection",
  in *Ray Tracing Gems*, chapter 7, Apress 2019 (the discriminant as ``r^2 - |f - (f.d) d|^2`` and
  the roots ``c / q`` and ``q / a``).
- T. Moller, B. Trumbore, "Fast, Minimum Storage Ray/Triangle Intersection", *Journal of Graphics
  Tools* 2(1), 21-28, 1997.
- M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering*, 4th ed., section 6.8 (managing
  rounding error; self-intersection of spawned rays).
- Mitsuba 3 plugin documentation, shapes ``rectangle`` and ``disk`` (local frame: the shape spans
  [-1, 1]^2 or the unit disk in the local xy plane with normal +z).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from lightlab.physics.arrays import float_dtype

__all__ = [
    "EDGE_TOLERANCE",
    "EDGE_TOLERANCE_FLOAT32",
    "EDGE_TOLERANCE_FLOAT32_PLANAR",
    "PARALLEL_COSINE",
    "DEGENERATE_SINE",
    "CHUNK_ELEMENTS",
    "RectangleHit",
    "TriangleHit",
    "intersect_triangles_clustered",
    "prepare_triangles",
    "triangle_clusters",
    "intersect_sphere",
    "intersect_plane",
    "intersect_rectangle",
    "intersect_disk",
    "intersect_triangles",
    "intersect_triangles_culled",
]

EDGE_TOLERANCE = 1e-10
"""Inclusive boundary tolerance, relative to the shape's size (dimensionless)."""

EDGE_TOLERANCE_FLOAT32 = 2.0**-16
"""float32 counterpart of :data:`EDGE_TOLERANCE` for triangles: 1.5e-5, 256 float32 ulps of 1.
Barycentrics of a ray through a shared edge come out within a few ulps (times the conditioning
|T||P| / |det|) of 0 on one side and 1 on the other; 256 ulps keep meshes watertight in float32
at any angle short of grazing."""

EDGE_TOLERANCE_FLOAT32_PLANAR = 2.0**-20
"""float32 tolerance of rectangles and disks (9.5e-7, 8 ulps of 1): their local coordinates are a
dot product and a division (a few ulps), and no neighbour shares their edges, so the rim needs no
more; a larger one would move the edges of thin slivers of a shape visibly (1e-5 of a shape's size
is 1e-2 of a pixel a shape covers by 1 %)."""

PARALLEL_COSINE = 1e-12
"""A ray whose |cosine| with a planar shape's normal is at most this is parallel to it: a miss."""

DEGENERATE_SINE = 1e-12
"""A triangle with |e1 x e2| <= this * |e1| |e2| (collinear or coincident vertices) never hits."""

CHUNK_ELEMENTS = 1 << 16
"""Ray-triangle pairs evaluated at once by :func:`intersect_triangles` (about 100 bytes of scratch
each; chunks of this size stay in cache and run about twice as fast as chunks of 1e6)."""

_BOUNDS_MARGIN = 1e-6
"""Relative enlargement of a caller's bounding sphere, so the pre-test is conservative."""


class RectangleHit(NamedTuple):
    """Result of :func:`intersect_rectangle`.

    Attributes
    ----------
    t
        Distance to the hit (m), ``inf`` for a miss.
    u, v
        Local coordinates of the hit in [-1, 1] (dimensionless; 0 for a miss): ``u`` along
        ``u_axis``, ``v`` along ``normal x u_axis``, in units of the half extents.
    """

    t: np.ndarray
    u: np.ndarray
    v: np.ndarray


class TriangleHit(NamedTuple):
    """Result of :func:`intersect_triangles`.

    Attributes
    ----------
    t
        Distance to the nearest hit (m), ``inf`` for a miss.
    index
        Index of the triangle hit (int), -1 for a miss.
    b1, b2
        Barycentric coordinates of the hit for ``v1`` and ``v2`` (dimensionless; 0 for a miss); the
        weight of ``v0`` is ``1 - b1 - b2``, the hit point ``(1 - b1 - b2) v0 + b1 v1 + b2 v2``.
        Within :data:`EDGE_TOLERANCE` of an edge they may lie that far outside [0, 1].
    """

    t: np.ndarray
    index: np.ndarray
    b1: np.ndarray
    b2: np.ndarray


def _edge_tolerance(dt: Any, planar: bool = False) -> float:
    if dt == np.float64:
        return EDGE_TOLERANCE
    return EDGE_TOLERANCE_FLOAT32_PLANAR if planar else EDGE_TOLERANCE_FLOAT32


def _rays(o: Any, d: Any, dtype: Any = np.float64) -> tuple[np.ndarray, np.ndarray]:
    """Origins and directions as arrays of the precision, of one shape (..., 3)."""
    dt = float_dtype(dtype)
    o, d = np.broadcast_arrays(np.asarray(o, dtype=dt), np.asarray(d, dtype=dt))
    if o.shape[-1:] != (3,):
        raise ValueError(f"rays must have shape (..., 3), got {o.shape}")
    return o, d


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis (length 3)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _unit(v: Any, dtype: Any = np.float64) -> tuple[np.ndarray, bool]:
    """A 3-vector scaled to unit length, and whether that was possible (non-zero, finite)."""
    v = np.asarray(v, dtype=dtype).reshape(3)
    n = float(np.sqrt(_dot(v, v)))
    if not (n > 0 and np.isfinite(n)):
        return np.array([0.0, 0.0, 1.0], dtype=dtype), False
    return v / n, True


def _t_min(t_min: Any, shape: tuple[int, ...], dtype: Any = np.float64) -> np.ndarray:
    """``t_min`` broadcast to the rays' shape."""
    return np.broadcast_to(np.asarray(t_min, dtype=dtype), shape)


def intersect_sphere(o: Any, d: Any, centre: Any, radius: Any, t_min: Any = 0.0, dtype: Any = np.float64) -> np.ndarray:
    """Distance to the nearest intersection of rays with a sphere.

    Solves ``|o + t d - centre|^2 = radius^2``, written ``a t^2 + 2 b t + c = 0`` with
    ``f = o - centre``, ``a = d.d``, ``b = f.d``, ``c = f.f - radius^2``, in the robust form of
    Haines et al. (2019): the discriminant is ``b^2 - a c = a (radius^2 - |f - (b / a) d|^2)``
    (no cancellation of two large squares for a small distant sphere) and the roots are ``c / q`` and
    ``q / a`` with ``q = -b - sign(b) sqrt(b^2 - a c)`` (no cancellation of ``b`` against the square
    root). The nearest root above ``t_min`` is returned: the far root when the origin is inside the
    sphere. A tangent ray (discriminant 0) hits once.

    Parameters
    ----------
    o, d
        Ray origins (m) and unit directions, shape (..., 3), broadcast against each other.
    centre
        Centre of the sphere (m), shape (3,).
    radius
        Radius (m), > 0; a non-positive radius never hits.
    t_min
        Hits at ``t <= t_min`` (m) are ignored; scalar or one per ray.

    Returns
    -------
    numpy.ndarray
        ``t`` (...), metres; ``inf`` where the ray misses. The outward unit normal at
        ``p = o + t d`` is ``(p - centre) / radius``.

    Examples
    --------
    >>> o = np.array([[0.0, 0.0, -5.0], [0.0, 0.0, 0.0], [0.0, 2.0, -5.0]])
    >>> d = np.array([0.0, 0.0, 1.0])
    >>> intersect_sphere(o, d, [0.0, 0.0, 0.0], 1.0).tolist()
    [4.0, 1.0, inf]
    """
    o, d = _rays(o, d, dtype)
    shape = o.shape[:-1]
    t_lo = _t_min(t_min, shape, o.dtype)
    centre = np.asarray(centre, dtype=o.dtype)
    r = np.asarray(radius, dtype=o.dtype)
    with np.errstate(all="ignore"):
        f = o - centre
        a = _dot(d, d)
        a_safe = np.where(a > 0, a, 1.0)
        b = _dot(f, d)
        c = _dot(f, f) - r * r
        # Discriminant b^2 - a c from the distance of the centre to the ray's line (Haines eq. 7.5).
        ell = f - (b / a_safe)[..., None] * d
        disc = a * (r * r - _dot(ell, ell))
        hit = (disc >= 0) & (a > 0) & (r > 0)
        # q = -(b + sign(b) sqrt(disc)); the roots are c / q and q / a (Haines eq. 7.7).
        q = -(b + np.copysign(np.sqrt(np.where(hit, disc, 0.0)), b))
        q_zero = q == 0  # b = 0 and disc = 0: a double root at t = 0
        t0 = np.where(q_zero, 0.0, c / np.where(q_zero, 1.0, q))
        t1 = q / a_safe
        near = np.minimum(t0, t1)
        far = np.maximum(t0, t1)
        t = np.where(hit & (near > t_lo), near, np.where(hit & (far > t_lo), far, np.inf))
    return t


def _plane_t(o: np.ndarray, d: np.ndarray, point: Any, n_hat: np.ndarray, t_min: np.ndarray) -> np.ndarray:
    """Distance along rays to the plane through ``point`` with unit normal ``n_hat`` (inf: miss)."""
    point = np.asarray(point, dtype=o.dtype)
    with np.errstate(all="ignore"):
        denom = _dot(d, n_hat)
        parallel = ~(np.abs(denom) > PARALLEL_COSINE * np.sqrt(_dot(d, d)))
        t = _dot(point - o, n_hat) / np.where(parallel, 1.0, denom)
        hit = ~parallel & (t > t_min) & np.isfinite(t)
        return np.where(hit, t, np.inf)


def intersect_plane(o: Any, d: Any, point: Any, normal: Any, t_min: Any = 0.0, dtype: Any = np.float64) -> np.ndarray:
    """Distance to the intersection of rays with an infinite plane.

    ``t = ((point - o).n) / (d.n)``; rays parallel to the plane (``|d.n| <= PARALLEL_COSINE``, n the
    unit normal) miss, also when they lie in it.

    Parameters
    ----------
    o, d
        Ray origins (m) and unit directions, shape (..., 3), broadcast against each other.
    point
        A point of the plane (m), shape (3,).
    normal
        Normal of the plane, shape (3,), any non-zero length (a zero normal never hits).
    t_min
        Hits at ``t <= t_min`` (m) are ignored; scalar or one per ray.

    Returns
    -------
    numpy.ndarray
        ``t`` (...), metres; ``inf`` where the ray misses.

    Examples
    --------
    >>> o = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, -2.0], [0.0, 0.0, 3.0]])
    >>> d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    >>> intersect_plane(o, d, [5.0, 5.0, 0.0], [0.0, 0.0, 2.0]).tolist()
    [3.0, 2.0, inf]
    """
    o, d = _rays(o, d, dtype)
    n_hat, ok = _unit(normal, o.dtype)
    t_lo = _t_min(t_min, o.shape[:-1], o.dtype)
    if not ok:
        return np.full(o.shape[:-1], np.inf, dtype=o.dtype)
    return _plane_t(o, d, point, n_hat, t_lo)


def intersect_rectangle(
    o: Any, d: Any, centre: Any, normal: Any, u_axis: Any, half_extents: Any, t_min: Any = 0.0,
    dtype: Any = np.float64,
) -> RectangleHit:
    """Distance to, and local coordinates of, the intersection of rays with a rectangle.

    The rectangle is ``centre + u hu u_hat + v hv v_hat`` for ``(u, v)`` in [-1, 1]^2, where
    ``n_hat`` is the unit normal, ``u_hat`` the unit part of ``u_axis`` perpendicular to the normal,
    ``v_hat = n_hat x u_hat`` (so ``(u_hat, v_hat, n_hat)`` is right-handed, as Mitsuba's rectangle's
    local x, y, z) and ``(hu, hv) = half_extents``. Edges are inclusive, with a tolerance
    :data:`EDGE_TOLERANCE` in ``u`` and ``v``.

    Parameters
    ----------
    o, d
        Ray origins (m) and unit directions, shape (..., 3), broadcast against each other.
    centre
        Centre of the rectangle (m), shape (3,).
    normal
        Normal, shape (3,), any non-zero length.
    u_axis
        Direction of the local u axis, shape (3,), not parallel to ``normal``; any length, and its
        component along ``normal`` is discarded.
    half_extents
        ``(hu, hv)``, half the side lengths along ``u_hat`` and ``v_hat`` (m), both > 0.
    t_min
        Hits at ``t <= t_min`` (m) are ignored; scalar or one per ray.

    Returns
    -------
    RectangleHit
        ``t`` (...) in metres (``inf`` for a miss) and ``u``, ``v`` (...) in [-1, 1] (0 for a miss).

    Examples
    --------
    >>> hit = intersect_rectangle([[0.5, 0.25, 2.0], [3.0, 0.0, 2.0]], [0.0, 0.0, -1.0],
    ...                           [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 0.5])
    >>> hit.t.tolist(), hit.u.tolist(), hit.v.tolist()
    ([2.0, inf], [0.5, 0.0], [0.5, 0.0])
    """
    o, d = _rays(o, d, dtype)
    dt = o.dtype
    shape = o.shape[:-1]
    t_lo = _t_min(t_min, shape, dt)
    n_hat, ok_n = _unit(normal, dt)
    u_axis = np.asarray(u_axis, dtype=dt).reshape(3)
    u_perp = u_axis - _dot(u_axis, n_hat) * n_hat
    u_hat, ok_u = _unit(u_perp, dt)
    ok_u = ok_u and float(np.sqrt(_dot(u_perp, u_perp))) > PARALLEL_COSINE * float(np.sqrt(_dot(u_axis, u_axis)))
    hu, hv = (float(x) for x in np.asarray(half_extents, dtype=np.float64).reshape(2))
    if not (ok_n and ok_u and hu > 0 and hv > 0 and np.isfinite(hu) and np.isfinite(hv)):
        zeros = np.zeros(shape, dtype=dt)
        return RectangleHit(np.full(shape, np.inf, dtype=dt), zeros, zeros.copy())
    v_hat = np.cross(n_hat, u_hat)
    centre = np.asarray(centre, dtype=dt)
    tol = _edge_tolerance(dt, planar=True)
    t = _plane_t(o, d, centre, n_hat, t_lo)
    with np.errstate(all="ignore"):
        finite = np.isfinite(t)
        rel = (o - centre) + np.where(finite, t, 0.0)[..., None] * d  # p - centre
        u = _dot(rel, u_hat) / hu
        v = _dot(rel, v_hat) / hv
        inside = finite & (np.abs(u) <= 1 + tol) & (np.abs(v) <= 1 + tol)
        return RectangleHit(np.where(inside, t, np.inf), np.where(inside, u, 0.0), np.where(inside, v, 0.0))


def intersect_disk(o: Any, d: Any, centre: Any, normal: Any, radius: Any, t_min: Any = 0.0,
                   dtype: Any = np.float64) -> np.ndarray:
    """Distance to the intersection of rays with a disk.

    The disk is the part of the plane through ``centre`` with the given normal within ``radius`` of
    the centre; its rim is inclusive, with a tolerance ``EDGE_TOLERANCE * radius``.

    Parameters
    ----------
    o, d
        Ray origins (m) and unit directions, shape (..., 3), broadcast against each other.
    centre
        Centre of the disk (m), shape (3,).
    normal
        Normal, shape (3,), any non-zero length.
    radius
        Radius (m), > 0; a non-positive radius never hits.
    t_min
        Hits at ``t <= t_min`` (m) are ignored; scalar or one per ray.

    Returns
    -------
    numpy.ndarray
        ``t`` (...), metres; ``inf`` where the ray misses.

    Examples
    --------
    >>> o = np.array([[0.0, 0.6, 1.0], [0.0, 1.2, 1.0]])
    >>> intersect_disk(o, [0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0).tolist()
    [1.0, inf]
    """
    o, d = _rays(o, d, dtype)
    dt = o.dtype
    shape = o.shape[:-1]
    t_lo = _t_min(t_min, shape, dt)
    n_hat, ok = _unit(normal, dt)
    r = float(radius)
    if not (ok and r > 0 and np.isfinite(r)):
        return np.full(shape, np.inf, dtype=dt)
    centre = np.asarray(centre, dtype=dt)
    tol = _edge_tolerance(dt, planar=True)
    t = _plane_t(o, d, centre, n_hat, t_lo)
    with np.errstate(all="ignore"):
        finite = np.isfinite(t)
        rel = (o - centre) + np.where(finite, t, 0.0)[..., None] * d  # p - centre
        inside = finite & (_dot(rel, rel) <= (r * (1 + tol)) ** 2)
        return np.where(inside, t, np.inf)


def _triangles_block(
    o: np.ndarray, d: np.ndarray, t_lo: np.ndarray, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray, n_len: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moller-Trumbore for m rays against k triangles: t (inf: miss), b1, b2, each (m, k)."""
    dx, dy, dz = (d[:, i : i + 1] for i in range(3))
    ox, oy, oz = (o[:, i : i + 1] for i in range(3))
    e1x, e1y, e1z = e1[:, 0], e1[:, 1], e1[:, 2]
    e2x, e2y, e2z = e2[:, 0], e2[:, 1], e2[:, 2]
    # P = d x e2; det = e1 . P (= -d . (e1 x e2)).
    px = dy * e2z - dz * e2y
    py = dz * e2x - dx * e2z
    pz = dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    # Parallel to the triangle's plane: |cos(d, n)| = |det| / (|d| |n|) <= PARALLEL_COSINE.
    ok = np.abs(det) > (PARALLEL_COSINE * np.sqrt(dx * dx + dy * dy + dz * dz)) * n_len
    det = np.where(ok, det, 1.0)
    # T = o - v0; b1 = T . P / det.
    tx = ox - v0[:, 0]
    ty = oy - v0[:, 1]
    tz = oz - v0[:, 2]
    b1 = (tx * px + ty * py + tz * pz) / det
    del px, py, pz
    # Q = T x e1; b2 = d . Q / det; t = e2 . Q / det.
    qx = ty * e1z - tz * e1y
    qy = tz * e1x - tx * e1z
    qz = tx * e1y - ty * e1x
    del tx, ty, tz
    b2 = (dx * qx + dy * qy + dz * qz) / det
    t = (e2x * qx + e2y * qy + e2z * qz) / det
    del qx, qy, qz
    # Inside the triangle, edges inclusive within EDGE_TOLERANCE (watertight shared edges).
    tol = _edge_tolerance(det.dtype)
    ok &= (b1 >= -tol) & (b2 >= -tol) & (b1 + b2 <= 1 + tol)
    ok &= (t > t_lo[:, None]) & (t < np.inf)
    return np.where(ok, t, np.inf), b1, b2


def intersect_triangles(
    o: Any,
    d: Any,
    v0: Any,
    v1: Any,
    v2: Any,
    t_min: Any = 0.0,
    bounds: tuple[Any, float] | None = None,
    chunk_elements: int = CHUNK_ELEMENTS,
    dtype: Any = np.float64,
) -> TriangleHit:
    """Nearest intersection of rays with a set of triangles (Moller-Trumbore 1997).

    For each ray and triangle, ``o + t d = (1 - b1 - b2) v0 + b1 v1 + b2 v2`` is solved by Cramer's
    rule with ``e1 = v1 - v0``, ``e2 = v2 - v0``, ``P = d x e2``, ``T = o - v0``, ``Q = T x e1``:
    ``det = e1.P``, ``b1 = T.P / det``, ``b2 = d.Q / det``, ``t = e2.Q / det``. A triangle is hit
    when ``b1, b2 >= -EDGE_TOLERANCE``, ``b1 + b2 <= 1 + EDGE_TOLERANCE`` and ``t > t_min``: two-sided
    (either sign of ``det``) and edge-inclusive, so rays through an edge or vertex shared by two
    triangles hit one of them (the lower index when both are hit at the same ``t``). Rays parallel
    to a triangle's plane (|cos| <= :data:`PARALLEL_COSINE`) and degenerate triangles
    (:data:`DEGENERATE_SINE`) are misses.

    The rays x triangles table is evaluated in chunks of at most ``chunk_elements`` pairs (whole
    rays, and blocks of triangles when there are more than ``chunk_elements`` of them), so scratch
    memory is about ``100 * chunk_elements`` bytes whatever N and T, plus up to about 130 bytes
    per triangle for the edges and normals; results do not depend on the chunking. Speed: about
    60 ns per ray-triangle pair on one core (1e8 pairs in about 6 s).

    Parameters
    ----------
    o, d
        Ray origins (m) and unit directions, shape (..., 3), broadcast against each other.
    v0, v1, v2
        Triangle vertices (m), each shape (T, 3) (or (3,) for one triangle).
    t_min
        Hits at ``t <= t_min`` (m) are ignored; scalar or one per ray.
    bounds
        Optional ``(centre, radius)`` (m) of a sphere containing all the triangles: rays that miss
        it (or meet it only at ``t <= t_min``) are skipped. It is enlarged by a relative ``1e-6``.
    chunk_elements
        Most ray-triangle pairs evaluated at once.

    Returns
    -------
    TriangleHit
        ``t`` (...) in metres (``inf`` for a miss), ``index`` (...) of the triangle (-1 for a miss),
        barycentrics ``b1``, ``b2`` (...) for ``v1``, ``v2`` (0 for a miss).

    Examples
    --------
    >>> v0, v1, v2 = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]
    >>> hit = intersect_triangles([[0.25, 0.5, 2.0], [1.0, 1.0, 2.0]], [0.0, 0.0, -1.0], v0, v1, v2)
    >>> hit.t.tolist(), hit.index.tolist(), hit.b1.tolist(), hit.b2.tolist()
    ([2.0, inf], [0, -1], [0.25, 0.0], [0.5, 0.0])
    """
    o, d = _rays(o, d, dtype)
    dt = o.dtype
    shape = o.shape[:-1]
    t_lo = np.ascontiguousarray(_t_min(t_min, shape, dt)).reshape(-1)
    o = o.reshape(-1, 3)
    d = d.reshape(-1, 3)
    n_rays = o.shape[0]
    v0, v1, v2 = (np.asarray(v, dtype=dt).reshape(-1, 3) for v in (v0, v1, v2))
    if not (v0.shape == v1.shape == v2.shape):
        raise ValueError(f"v0, v1, v2 must have one shape (T, 3), got {v0.shape}, {v1.shape}, {v2.shape}")

    t_best = np.full(n_rays, np.inf, dtype=dt)
    index = np.full(n_rays, -1, dtype=np.intp)
    b1_best = np.zeros(n_rays, dtype=dt)
    b2_best = np.zeros(n_rays, dtype=dt)

    with np.errstate(all="ignore"):
        e1 = v1 - v0
        e2 = v2 - v0
        n = np.cross(e1, e2)
        n_len = np.sqrt(_dot(n, n))
        scale = np.sqrt(_dot(e1, e1)) * np.sqrt(_dot(e2, e2))
        valid = (n_len > DEGENERATE_SINE * scale) & np.isfinite(n_len) & np.isfinite(v0).all(axis=1)
        del n, scale
        tri = np.flatnonzero(valid)
        if tri.size < valid.size:
            v0, e1, e2, n_len = v0[tri], e1[tri], e2[tri], n_len[tri]

        rays = np.arange(n_rays)
        if bounds is not None:
            b_centre, b_radius = bounds
            t_sphere = intersect_sphere(o, d, b_centre, float(b_radius) * (1 + _BOUNDS_MARGIN), t_lo, dtype=dt)
            rays = np.flatnonzero(np.isfinite(t_sphere))

        n_tri = tri.size
        block = max(1, min(n_tri, int(chunk_elements)))
        for j0 in range(0, n_tri, block):
            js = slice(j0, j0 + block)
            k = min(block, n_tri - j0)
            step = max(1, int(chunk_elements) // k)
            for i0 in range(0, rays.size, step):
                r = rays[i0 : i0 + step]
                t, b1, b2 = _triangles_block(o[r], d[r], t_lo[r], v0[js], e1[js], e2[js], n_len[js])
                jmin = np.argmin(t, axis=1)
                rows = np.arange(r.size)
                t_near = t[rows, jmin]
                # Strictly nearer only: ties keep the lower triangle index, as a single chunk would.
                better = t_near < t_best[r]
                rb = r[better]
                jb = jmin[better]
                t_best[rb] = t_near[better]
                index[rb] = tri[j0 + jb]
                b1_best[rb] = b1[rows[better], jb]
                b2_best[rb] = b2[rows[better], jb]

    return TriangleHit(t_best.reshape(shape), index.reshape(shape), b1_best.reshape(shape), b2_best.reshape(shape))


def intersect_triangles_culled(
    o: np.ndarray, d: np.ndarray, v0: np.ndarray, v1: np.ndarray, v2: np.ndarray,
    centres: np.ndarray, radii: np.ndarray, t_min: Any = 0.0, dtype: Any = np.float64,
) -> TriangleHit:
    """:func:`intersect_triangles` for many rays against many small triangles, testing each pair's
    bounding sphere first (7 flops against Moller-Trumbore's ~30) and solving only pairs whose ray
    passes within ``radii`` of ``centres`` (the triangles' bounding spheres, radius >= the farthest
    vertex). Same conventions and results as :func:`intersect_triangles`.

    Examples
    --------
    >>> v0, v1, v2 = np.array([[0., 0, 0]]), np.array([[1., 0, 0]]), np.array([[0., 1, 0]])
    >>> c = (v0 + v1 + v2) / 3; r = np.array([1.0])
    >>> hit = intersect_triangles_culled(np.array([[0.2, 0.2, 1.0]]), np.array([[0., 0, -1]]), v0, v1, v2, c, r)
    >>> float(hit.t[0]), int(hit.index[0])
    (1.0, 0)
    """
    dt = float_dtype(dtype)
    o = np.asarray(o, dtype=dt).reshape(-1, 3)
    d = np.asarray(d, dtype=dt).reshape(-1, 3)
    v0, v1, v2, centres, radii = (np.asarray(a, dtype=dt) for a in (v0, v1, v2, centres, radii))
    n = o.shape[0]
    t_lo = _t_min(t_min, (n,), dt).reshape(-1)
    t_best, index, b1_best, b2_best = _no_hits(n, dt)
    if v0.shape[0] == 0 or n == 0:
        return TriangleHit(t_best, index, b1_best, b2_best)
    e1 = v1 - v0
    e2 = v2 - v0
    nrm = np.cross(e1, e2)
    n_len = np.sqrt(_dot(nrm, nrm))
    scale = np.sqrt(_dot(e1, e1)) * np.sqrt(_dot(e2, e2))
    valid = (n_len > DEGENERATE_SINE * scale) & np.isfinite(n_len)
    step = max(1, CHUNK_ELEMENTS // max(v0.shape[0], 1))
    with np.errstate(all="ignore"):
        for a in range(0, n, step):
            r = slice(a, a + step)
            oc = centres[None, :, :] - o[r, None, :]            # (m, k, 3)
            along = np.einsum("mkc,mc->mk", oc, d[r])
            if dt == np.float64:
                perp2 = np.einsum("mkc,mkc->mk", oc, oc) - along * along
            else:  # |oc|^2 - along^2 cancels in float32: the distance from the line itself (Haines)
                ell = oc - along[..., None] * d[r][:, None, :]
                perp2 = np.einsum("mkc,mkc->mk", ell, ell)
            near = (perp2 <= radii[None, :] ** 2) & (along >= -radii[None, :]) & valid[None, :]
            ri, tj = np.nonzero(near)
            if ri.size == 0:
                continue
            t, b1, b2 = _pair_block(o[r][ri], d[r][ri], t_lo[r][ri], v0[tj], e1[tj], e2[tj], n_len[tj])
            _keep_nearest(a, ri, tj, t, b1, b2, t_best, index, b1_best, b2_best)
    return TriangleHit(t_best, index, b1_best, b2_best)


def _no_hits(n: int, dt: np.dtype) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """t = inf, index -1 and zero barycentrics for n rays: where the nearest hits are gathered."""
    return np.full(n, np.inf, dtype=dt), np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=dt), np.zeros(n, dtype=dt)


def _keep_nearest(a: int, ri, tj, t, b1, b2, t_best, index, b1_best, b2_best) -> None:
    """Write each ray's nearest hit among the pairs (ray a + ri, triangle tj) into the best arrays
    (ties: the lower triangle index, as :func:`intersect_triangles`)."""
    order = np.lexsort((tj, t, ri))
    ri, tj, t, b1, b2 = ri[order], tj[order], t[order], b1[order], b2[order]
    first = np.ones(ri.size, dtype=bool)
    first[1:] = ri[1:] != ri[:-1]
    rows = a + ri[first]
    hit = np.isfinite(t[first])
    rows = rows[hit]
    t_best[rows] = t[first][hit]
    index[rows] = tj[first][hit]
    b1_best[rows] = b1[first][hit]
    b2_best[rows] = b2[first][hit]


def intersect_triangles_clustered(
    o: np.ndarray, d: np.ndarray, v0: np.ndarray, v1: np.ndarray, v2: np.ndarray,
    centres: np.ndarray, radii: np.ndarray, cluster_centres: np.ndarray, cluster_radii: np.ndarray,
    members: np.ndarray, t_min: Any = 0.0, dtype: Any = np.float64,
    prepared: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> TriangleHit:
    """:func:`intersect_triangles_culled` with a level above the triangles: clusters of nearby
    triangles (``members`` (K, C) triangle indices, -1 padding) with bounding spheres that hold
    their triangles' spheres. Each ray is tested against the clusters first, and only the pairs
    (ray, triangle of a cluster it passes near) go on to the triangle's sphere and Moller-Trumbore,
    so the work grows with the triangles near each ray, not with all of them. The same pairs
    survive as in :func:`intersect_triangles_culled` (a cluster's sphere holds its triangles'
    spheres), so the same hits: returned triangle indices are the rows of v0, v1, v2.
    ``prepared``: :func:`prepare_triangles` of the same triangles, computed once by a caller that
    intersects them many times.

    Examples
    --------
    >>> v0, v1, v2 = np.array([[0., 0, 0]]), np.array([[1., 0, 0]]), np.array([[0., 1, 0]])
    >>> c = (v0 + v1 + v2) / 3; r = np.array([1.0])
    >>> hit = intersect_triangles_clustered(np.array([[0.2, 0.2, 1.0]]), np.array([[0., 0, -1]]), v0, v1, v2,
    ...                                     c, r, c, r, np.array([[0]]))
    >>> float(hit.t[0]), int(hit.index[0])
    (1.0, 0)
    """
    dt = float_dtype(dtype)
    o = np.asarray(o, dtype=dt).reshape(-1, 3)
    d = np.asarray(d, dtype=dt).reshape(-1, 3)
    n = o.shape[0]
    t_lo = _t_min(t_min, (n,), dt).reshape(-1)
    t_best, index, b1_best, b2_best = _no_hits(n, dt)
    if members.size == 0 or n == 0:
        return TriangleHit(t_best, index, b1_best, b2_best)
    e1, e2, n_len, valid = prepare_triangles(v0, v1, v2) if prepared is None else prepared

    def near(oc: np.ndarray, dd: np.ndarray, r: np.ndarray) -> np.ndarray:
        along = _dot(oc, dd)
        if dt == np.float64:
            perp2 = _dot(oc, oc) - along * along
        else:  # |oc|^2 - along^2 cancels in float32: the distance from the line itself (Haines)
            ell = oc - along[..., None] * dd
            perp2 = _dot(ell, ell)
        return (perp2 <= r * r) & (along >= -r)

    K, C = members.shape
    step = max(1, CHUNK_ELEMENTS // max(K, 1))
    with np.errstate(all="ignore"):
        for a in range(0, n, step):
            r = slice(a, a + step)
            oc = cluster_centres[None, :, :] - o[r, None, :]
            ri, cj = np.nonzero(near(oc, d[r][:, None, :], cluster_radii[None, :]))
            if ri.size == 0:
                continue
            ri = np.repeat(ri, C)
            tj = members[cj].reshape(-1)
            keep = tj >= 0
            ri, tj = ri[keep], tj[keep]
            keep = valid[tj] & near(centres[tj] - o[r][ri], d[r][ri], radii[tj])
            ri, tj = ri[keep], tj[keep]
            if ri.size == 0:
                continue
            t, b1, b2 = _pair_block(o[r][ri], d[r][ri], t_lo[r][ri], v0[tj], e1[tj], e2[tj], n_len[tj])
            _keep_nearest(a, ri, tj, t, b1, b2, t_best, index, b1_best, b2_best)
    return TriangleHit(t_best, index, b1_best, b2_best)


def prepare_triangles(v0: np.ndarray, v1: np.ndarray, v2: np.ndarray) -> tuple[np.ndarray, ...]:
    """Edges e1 = v1 - v0 and e2 = v2 - v0, the length of their cross product and whether the
    triangle is not degenerate (``|e1 x e2| > DEGENERATE_SINE |e1| |e2|``), per triangle.

    Examples
    --------
    >>> e1, e2, n_len, valid = prepare_triangles(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.array([[0, 2.0, 0]]))
    >>> float(n_len[0]), bool(valid[0])
    (2.0, True)
    """
    e1 = v1 - v0
    e2 = v2 - v0
    with np.errstate(all="ignore"):
        nrm = np.cross(e1, e2)
        n_len = np.sqrt(_dot(nrm, nrm))
        scale = np.sqrt(_dot(e1, e1)) * np.sqrt(_dot(e2, e2))
        valid = (n_len > DEGENERATE_SINE * scale) & np.isfinite(n_len)
    return e1, e2, n_len, valid


def triangle_clusters(centres: np.ndarray, radii: np.ndarray, size: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clusters of ``size`` nearby triangles for :func:`intersect_triangles_clustered`: the
    triangles in the Morton order of their bounding spheres' centres (10 bits per axis over the
    mesh's box), cut into runs of ``size``. Returns the clusters' centres (K, 3), radii (K,) (each
    holds its triangles' spheres, with a relative margin of 1e-9) and members (K, size), -1 padded.

    Examples
    --------
    >>> c = np.array([[0.0, 0, 0], [10.0, 0, 0], [0.1, 0, 0]]); r = np.full(3, 0.05)
    >>> cc, cr, m = triangle_clusters(c, r, size=2)
    >>> sorted(m[0].tolist()), m[1].tolist()
    ([0, 2], [1, -1])
    """
    centres = np.asarray(centres, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    lo = centres.min(axis=0)
    span = centres.max(axis=0) - lo
    span = np.where(span > 0, span, 1.0)  # a flat mesh: one Morton coordinate for that axis
    q = np.minimum((centres - lo) / span * 1023, 1023).astype(np.int64)
    code = np.zeros(len(centres), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    order = np.argsort(code, kind="stable")
    K = -(-len(order) // size)
    members = np.full(K * size, -1, dtype=np.int64)
    members[:len(order)] = order
    members = members.reshape(K, size)
    ok = members >= 0
    safe = np.where(ok, members, 0)
    w = ok.astype(centres.dtype)
    cc = (centres[safe] * w[..., None]).sum(axis=1) / w.sum(axis=1)[:, None]
    reach = np.sqrt(np.sum((centres[safe] - cc[:, None, :]) ** 2, axis=-1)) + radii[safe]
    cr = np.where(ok, reach, 0.0).max(axis=1) * (1 + 1e-9)
    return cc, cr, members


def _pair_block(o, d, t_lo, v0, e1, e2, n_len):
    """Moller-Trumbore for matched pairs (ray i, triangle i)."""
    px = d[:, 1] * e2[:, 2] - d[:, 2] * e2[:, 1]
    py = d[:, 2] * e2[:, 0] - d[:, 0] * e2[:, 2]
    pz = d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]
    det = e1[:, 0] * px + e1[:, 1] * py + e1[:, 2] * pz
    ok = np.abs(det) > PARALLEL_COSINE * np.sqrt(_dot(d, d)) * n_len
    det = np.where(ok, det, 1.0)
    tv = o - v0
    b1 = (tv[:, 0] * px + tv[:, 1] * py + tv[:, 2] * pz) / det
    q = np.cross(tv, e1)
    b2 = _dot(d, q) / det
    t = _dot(e2, q) / det
    tol = _edge_tolerance(det.dtype)
    ok &= (b1 >= -tol) & (b2 >= -tol) & (b1 + b2 <= 1 + tol)
    ok &= (t > t_lo) & (t < np.inf)
    return np.where(ok, t, np.inf), b1, b2
