"""
Polygon lamps shadowed by polygons
==================================

The irradiance at a point from a uniform Lambertian planar polygon (a rectangle lamp) that planar
convex polygons (rectangles) may hide in part: exact, with no quadrature. The part of the lamp a
point p sees is the lamp minus the union of the occluders' shadows on it, and each shadow is an
intersection of half-spaces:

- a lamp point y is hidden by the convex polygon Q when the segment from p to y crosses Q, that is
  when y lies on the far side of Q's plane from p and inside the cone from p over Q;
- that cone is bounded by the planes through p and each edge of Q (p off Q's plane: a convex
  polygon seen from a point off its plane spans a convex cone).

So the lamp's part inside any set of shadows is the lamp clipped by all their half-spaces
(Sutherland & Hodgman 1974, one plane at a time), a convex polygon, and by inclusion-exclusion

.. math:: E_{visible} = E(P) - \\sum_i E(P \\cap S_i) + \\sum_{i<j} E(P \\cap S_i \\cap S_j) - \\dots

each term Lambert's contour formula over a polygon
(:func:`lightlab.physics.radiometry.irradiance_polygon`, which clips to the receiver's horizon).
Subsets whose intersection is empty end their branch (their supersets are empty too), so a few
overlapping occluders cost a few terms. Clipping keeps the lamp's vertex order, so every piece
emits to the same side as the lamp.

- :func:`clip_to_halfspace`, :func:`shadow_halfspaces`, :func:`shadowed_polygon_irradiance`;
  :data:`MAX_OCCLUDERS`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lightlab.physics.radiometry import irradiance_polygon

__all__ = ["clip_to_halfspace", "shadow_halfspaces", "shadowed_polygon_irradiance", "MAX_OCCLUDERS"]

MAX_OCCLUDERS = 8
"""Most occluders of one point integrated this way (inclusion-exclusion has up to 2^k - 1 terms;
a point behind more falls back to the renderer's quadrature)."""


def clip_to_halfspace(poly: np.ndarray, a: np.ndarray, b: float) -> np.ndarray:
    """The part of the planar polygon ``poly`` (M, 3) where ``a . y >= b``, in the same order.

    Each edge keeps its endpoints on the kept side and gains its crossing point; a crossing point
    is computed from the edge's end nearer the plane (the smaller |a . y - b|), so it lies on the
    plane to rounding.

    Examples
    --------
    >>> sq = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]], float)
    >>> clip_to_halfspace(sq, np.array([1.0, 0, 0]), 1.0).tolist()
    [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0], [1.0, 2.0, 0.0]]
    >>> clip_to_halfspace(sq, np.array([1.0, 0, 0]), 3.0).shape
    (0, 3)
    """
    s = poly @ a - b
    out = []
    m = len(poly)
    for i in range(m):
        j = (i + 1) % m
        if s[i] >= 0:
            out.append(poly[i])
        if (s[i] >= 0) != (s[j] >= 0) and s[i] != s[j]:
            if abs(s[i]) <= abs(s[j]):
                out.append(poly[i] + (s[i] / (s[i] - s[j])) * (poly[j] - poly[i]))
            else:
                out.append(poly[j] + (s[j] / (s[j] - s[i])) * (poly[i] - poly[j]))
    return np.asarray(out, float).reshape(-1, 3)


def shadow_halfspaces(p: Any, occluder: Any, rel_eps: float = 1e-12) -> list[tuple[np.ndarray, float]] | None:
    """The half-spaces ``a . y >= b`` whose intersection is the set of points y that the convex
    planar polygon ``occluder`` (K, 3) hides from ``p``; None when p lies in its plane (to
    ``rel_eps`` of its size): it hides nothing then.

    Examples
    --------
    A unit square 1 m above p hides the points above it, in the cone over it:

    >>> Q = np.array([[-0.5, -0.5, 1], [0.5, -0.5, 1], [0.5, 0.5, 1], [-0.5, 0.5, 1]], float)
    >>> H = shadow_halfspaces(np.zeros(3), Q)
    >>> hidden = lambda y: all(a @ y >= b for a, b in H)
    >>> hidden(np.array([0.9, 0.0, 2.0])), hidden(np.array([1.1, 0.0, 2.0])), hidden(np.array([0.1, 0.0, 0.5]))
    (True, False, False)
    """
    p = np.asarray(p, float)
    Q = np.asarray(occluder, float)
    g = Q.mean(axis=0)
    nq = np.cross(Q[1] - Q[0], Q[2] - Q[0])
    size = float(np.max(np.linalg.norm(Q - g, axis=1)))
    length = float(np.linalg.norm(nq))
    if not length > 0.0:  # a degenerate occluder (no area) hides nothing
        return None
    nq = nq / length
    side = float(nq @ (p - Q[0]))
    eps = rel_eps * max(size, float(np.linalg.norm(p - g)))
    if abs(side) <= eps:
        return None
    out = [(-np.sign(side) * nq, float(-np.sign(side) * nq @ Q[0]))]  # beyond Q's plane, seen from p
    for i in range(len(Q)):
        a = np.cross(Q[i] - p, Q[(i + 1) % len(Q)] - p)
        if a @ (g - p) < 0:
            a = -a
        out.append((a, float(a @ p)))
    return out


def _coplanar(Q: Any, P: np.ndarray, rel_eps: float = 1e-12) -> bool:
    """Whether the occluder Q lies in the lamp P's plane: a segment from a point off that plane to
    the lamp meets it only at its end, so such an occluder hides nothing (the half-spaces would
    count the lamp's own plane as beyond it)."""
    Q = np.asarray(Q, float)
    n = np.cross(P[1] - P[0], P[2] - P[0])
    length = float(np.linalg.norm(n))
    if not length > 0.0:
        return False
    size = float(np.max(np.abs(P - P.mean(axis=0)))) + float(np.max(np.abs(Q - P.mean(axis=0))))
    return bool(np.all(np.abs((Q - P[0]) @ (n / length)) <= rel_eps * size))


def shadowed_polygon_irradiance(lamp: Any, p: Any, n: Any, occluders: list[Any]) -> float:
    """E / Le (sr) at ``p`` (receiver normal ``n``) from the uniform Lambertian planar polygon
    ``lamp`` (its vertices counter-clockwise seen from its lit side, as
    :meth:`lightlab.scene.schema.Rectangle.corners`), with the convex planar polygons
    ``occluders`` (each (K, 3)) hiding part of it (inclusion-exclusion over their shadows, above).

    Examples
    --------
    A 2 m square lamp 2 m above p, facing down, half hidden by a plate at 1 m covering x > 0 over
    the whole lamp (its shadow is the lamp's half x > 0): by symmetry, half the unshadowed value.

    >>> lamp = np.array([[-1, 1, 2], [1, 1, 2], [1, -1, 2], [-1, -1, 2]], float)
    >>> plate = np.array([[0, -1, 1], [1, -1, 1], [1, 1, 1], [0, 1, 1]], float)
    >>> E = shadowed_polygon_irradiance(lamp, [0, 0, 0], [0, 0, 1], [plate])
    >>> E0 = shadowed_polygon_irradiance(lamp, [0, 0, 0], [0, 0, 1], [])
    >>> abs(E / E0 - 0.5) < 1e-14
    True
    """
    p = np.asarray(p, float)
    n = np.asarray(n, float)
    P = np.asarray(lamp, float)
    spaces = [h for h in (shadow_halfspaces(p, Q) for Q in occluders if not _coplanar(Q, P)) if h is not None]

    def E(poly: np.ndarray) -> float:
        return float(irradiance_polygon(1.0, p, n, poly))

    hidden = 0.0

    def add(start: int, poly: np.ndarray, sign: float) -> None:
        nonlocal hidden
        for j in range(start, len(spaces)):
            q = poly
            for a, b in spaces[j]:
                q = clip_to_halfspace(q, a, b)
                if len(q) < 3:
                    break
            if len(q) >= 3:
                hidden += sign * E(q)
                add(j + 1, q, -sign)

    add(0, P, 1.0)
    return E(P) - hidden
