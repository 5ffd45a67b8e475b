"""Lambert's contour formula written once for the tests (an independent reference: no lightlab
code): E / L at a point from a uniform Lambertian planar polygon wholly in front of the receiver.

E / L = 1/2 sum_i beta_i n . g_i, with beta_i the angle the edge (r_i, r_{i+1}) subtends at p and
g_i the unit normal of the plane through p and the edge, the vertices ordered so that the polygon's
right-hand normal points away from p (either order is accepted: the function orders them). No
horizon clipping: the polygon must lie in front of the receiver (asserted).
"""

from __future__ import annotations

import math

import numpy as np


def lambert_polygon(p, n, vertices) -> float:
    """E / L (sr) at ``p`` (receiver normal ``n``, any length) from the polygon ``vertices`` (K, 3)."""
    p = np.asarray(p, float)
    n = np.asarray(n, float)
    n = n / np.linalg.norm(n)
    v = np.asarray(vertices, float)
    if np.cross(v[1] - v[0], v[2] - v[0]) @ (v[0] - p) < 0:
        v = v[::-1]
    assert np.all((v - p) @ n >= -1e-12), "the formula needs the polygon in front of the receiver (no clipping)"
    total = 0.0
    for i in range(len(v)):
        a, b = v[i] - p, v[(i + 1) % len(v)] - p
        a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
        c = np.cross(a, b)
        s = float(np.linalg.norm(c))
        total += math.atan2(s, float(a @ b)) * float(n @ c) / s
    return 0.5 * total
