"""
Rendering to a tolerance
========================

``lightlab render SCENE --tolerance 1e-5``: the renderer chooses its own work per pixel so that the
image's relative L2 error, ``sqrt(sum |L - L_true|^2) / sqrt(sum |L_true|^2)`` over every pixel
and RGB channel (the bench's measure), is at most the tolerance, and it says how far it believes
each pixel is from the truth: an a-posteriori error estimate per pixel and channel, written to the
EXR as the layer ``error`` beside the radiance. Mitsuba gives a variance; lightlab gives a bound.

Each pixel's footprint integral is computed by a pair of rules, and the difference of the pair
is the estimate of the better one's error (the embedded-rule practice of adaptive cubature, as in
QUADPACK's Gauss-Kronrod pairs: the lower rule's error, which the difference measures, bounds the
higher one's for an integrand the rules resolve):

- every pixel first gets k x k Gauss-Legendre rules of orders 2 and 3 (13 nodes);
- a pixel whose nodes see different surfaces (a silhouette, a flat-shaded face edge, a shadow
  boundary of a point, spot or directional light), or whose neighbour's nodes see something its
  own do not, holds a discontinuity: Gauss rules converge slowly there, so it is integrated with
  its edges resolved (:meth:`lightlab.render.renderer.Renderer.refine_pixels`: a grid of n x n
  cells, each cell a discontinuity crosses split along the edge located by bisection) at
  n = 4 and 8, the estimate being the difference;
- the pixels whose estimate exceeds their share of the budget are refined, the rest are left
  alone: smooth ones get the next Gauss order (k + 1 against k), edge pixels the next grid
  (2n against n), until the image's estimated error is within the tolerance or every pixel left
  above its share has reached :data:`MAX_ORDER` or :data:`EDGE_LEVELS`' last grid.

The budget: the image meets the tolerance tau when ``sqrt(sum e_p^2) <= tau sqrt(sum L_p^2)``
(e_p the estimate of pixel p, a 3-vector); a pixel's share is ``tau sqrt(sum L^2 / N)``, so that
every pixel within its share puts the sum within the budget. The refinement stops as soon as the
sum is within it, so pixels already far below their share cost nothing more.

The bisection that locates edges runs to ``2^-b`` of a cell side with ``b`` from
:func:`bisection_steps`, so that the coverage error it leaves is far below the tolerance and the
difference of two grids measures what remains (the edge's curvature within a cell, the radiance's
variation across the two parts of a split cell).

What the estimate does not cover: the quadrature of area lights over their emitters (a fixed
``samples`` rule per light, exact for Lambertian receivers without occluders, where the closed
form is used) and soft shadows within a pixel are integrated by the Gauss orders like any smooth
variation, which they are only piecewise; ``tests/render/test_tolerance.py`` measures the estimate
against the true error on closed-form images (it must bound it on at least 99 % of pixels).

- :func:`render_to_tolerance`, :func:`bisection_steps`, :data:`MAX_ORDER`, :data:`EDGE_LEVELS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from lightlab.render.camera import footprint_rule
from lightlab.scene.schema import Camera, Mesh

__all__ = ["render_to_tolerance", "bisection_steps", "MAX_ORDER", "EDGE_LEVELS", "FIRST_ORDERS", "TOLERANCE_RANGE"]

FIRST_ORDERS = (2, 3)
"""Gauss-Legendre orders per axis of the first pass over every pixel (the pair's difference is
the first estimate)."""

MAX_ORDER = 16
"""Highest Gauss-Legendre order per axis a smooth pixel is raised to (256 nodes)."""

EDGE_LEVELS = (4, 8, 16, 32)
"""Cells per axis of the edge-resolved grids, in the order they are tried (each against the one
before)."""

TOLERANCE_RANGE = (1e-12, 0.5)
"""Tolerances accepted (relative L2): below 1e-12 float64's own rounding over a pixel's nodes is
of that order."""

PIXELS_PER_PASS = 4096
"""Pixels whose footprint nodes are traced at once (meshes: 64, an 8 x 8 block, for culling)."""

Progress = Callable[[int, int], None]


def bisection_steps(tolerance: float) -> int:
    """Bisection steps locating an edge on a cell side: ``ceil(log2(1 / tolerance)) + 6``, in [12, 48].

    An edge located to ``2^-b`` of the cell side moves the split's area by at most that fraction
    of the cell per crossing, so the coverage error stays ``2^-6 = 1/64`` of the tolerance or less.

    Examples
    --------
    >>> bisection_steps(1e-4), bisection_steps(1e-6), bisection_steps(0.1)
    (20, 26, 12)
    """
    return int(min(48, max(12, math.ceil(math.log2(1.0 / tolerance)) + 6)))


def _tile_order(rr: np.ndarray, cc: np.ndarray) -> np.ndarray:
    """Pixel order by 8 x 8 block (row-major within it): consecutive pixels form narrow cones."""
    return np.lexsort((cc, rr, cc // 8, rr // 8))


def _gauss_pixels(renderer, camera: Camera, rr: np.ndarray, cc: np.ndarray, k: int,
                  mesh: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """k x k Gauss-Legendre footprint values (P, 3) of pixels (rr, cc), and the smallest and largest
    surface key their nodes see (P,) each."""
    x, w = (a.astype(renderer.dtype, copy=False) for a in footprint_rule(k * k))
    nu, nv = (a.ravel() for a in np.meshgrid(x, x, indexing="xy"))
    weights = np.outer(w, w).ravel()
    P = rr.size
    value = np.zeros((P, 3), dtype=renderer.dtype)
    kmin = np.zeros(P, dtype=np.int64)
    kmax = np.zeros(P, dtype=np.int64)
    order = _tile_order(rr, cc) if mesh else np.arange(P)
    step = 64 if mesh else max(1, PIXELS_PER_PASS * 16 // (k * k))
    W, H = camera.width, camera.height
    for i0 in range(0, P, step):
        sel = order[i0:i0 + step]
        r = rr[sel].astype(renderer.dtype)
        c = cc[sel].astype(renderer.dtype)
        u = (c[:, None] + nu[None, :]) / W
        v = (r[:, None] + nv[None, :]) / H
        L, key = renderer.film_radiance(camera, u, v)
        value[sel] = np.einsum("pnc,n->pc", L, weights)
        kmin[sel] = key.min(axis=1)
        kmax[sel] = key.max(axis=1)
    return value, kmin, kmax


def _rough(kmin: np.ndarray, kmax: np.ndarray) -> np.ndarray:
    """(H, W) pixels holding a discontinuity: their nodes disagree, or a neighbour's nodes see
    something their own do not (as :meth:`Renderer.render` decides)."""
    rough = kmin != kmax
    pad_min = np.pad(kmin, 1, mode="edge")
    pad_max = np.pad(kmax, 1, mode="edge")
    h, w = kmin.shape
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            nmin = pad_min[1 + dr:1 + dr + h, 1 + dc:1 + dc + w]
            nmax = pad_max[1 + dr:1 + dr + h, 1 + dc:1 + dc + w]
            rough |= (nmin != kmin) | (nmax != kmax)
    return rough


def render_to_tolerance(renderer, camera: Camera, tolerance: float,
                        progress: Progress | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Render ``camera`` so that the image's relative L2 error is at most ``tolerance``.

    Parameters
    ----------
    renderer
        A :class:`lightlab.render.renderer.Renderer` of the scene.
    camera
        One of its cameras.
    tolerance
        The relative L2 error asked for (dimensionless), in :data:`TOLERANCE_RANGE`.
    progress
        Called as ``progress(pixels_within_their_share, pixels)`` after each pass: the work left is
        the pixels not yet within their share.

    Returns
    -------
    radiance, error, stats
        (H, W, 3) radiance (W/(m^2 sr)), (H, W, 3) its error estimate per channel (same unit,
        >= 0), and ``stats``: ``estimated_error`` (relative L2 of the estimates), ``met``
        (estimated_error <= tolerance), ``nodes`` (radiance evaluations along camera rays, edge
        bisections included), ``nodes_per_pixel``, ``edge_pixels``, ``max_order`` (the highest
        Gauss order used), ``passes``.
    """
    H, W = camera.height, camera.width
    N = H * W
    mesh = any(isinstance(s, Mesh) for s in renderer.shapes)
    rr, cc = (a.ravel() for a in np.indices((H, W)))
    k_lo, k_hi = FIRST_ORDERS
    lo, lo_min, lo_max = _gauss_pixels(renderer, camera, rr, cc, k_lo, mesh)
    value, hi_min, hi_max = _gauss_pixels(renderer, camera, rr, cc, k_hi, mesh)
    error = np.abs(value - lo)
    nodes = N * (k_lo * k_lo + k_hi * k_hi)
    rough = _rough(np.minimum(lo_min, hi_min).reshape(H, W), np.maximum(lo_max, hi_max).reshape(H, W)).ravel()
    order = np.full(N, k_hi)             # Gauss order of each smooth pixel's value
    level = np.full(N, -1)               # index into EDGE_LEVELS of each edge pixel's value
    passes = 1
    bis = bisection_steps(tolerance)

    def edge_pass(idx: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, int]:
        vals, uniform = renderer.refine_pixels(camera, rr[idx], cc[idx], n, bis)
        # corners (n+1)^2, cell centroids and bisection points: counted as the grid and its splits
        return vals, uniform, idx.size * ((n + 1) ** 2)

    if rough.any():
        idx = np.nonzero(rough)[0]
        first, uniform0, w0 = edge_pass(idx, EDGE_LEVELS[0])
        second, uniform1, w1 = edge_pass(idx, EDGE_LEVELS[1])
        nodes += w0 + w1
        passes += 2
        edge = ~uniform1  # an edge seen by the finer grid; the others are smooth within their footprint
        e_idx = idx[edge]
        value[e_idx] = second[edge]
        error[e_idx] = np.abs(second[edge] - first[edge])
        level[e_idx] = 1
    is_edge = level >= 0

    def estimated() -> tuple[float, float]:
        norm = float(np.sqrt(np.sum(value * value)))
        return float(np.sqrt(np.sum(error * error))), norm

    def share() -> float:
        return tolerance * estimated()[1] / math.sqrt(N)

    def report() -> None:
        if progress:
            progress(int(np.count_nonzero(np.sqrt(np.sum(error * error, axis=1)) <= share())), N)

    report()
    while True:
        total, norm = estimated()
        if total <= tolerance * norm:
            break
        limit = tolerance * norm / math.sqrt(N)
        above = np.sqrt(np.sum(error * error, axis=1)) > limit
        smooth_todo = np.nonzero(above & ~is_edge & (order < MAX_ORDER))[0]
        edge_todo = np.nonzero(above & is_edge & (level < len(EDGE_LEVELS) - 1))[0]
        if smooth_todo.size == 0 and edge_todo.size == 0:
            break  # every pixel above its share is at the highest order or grid: not met
        if smooth_todo.size:
            # the pixels at the lowest order first, one order up (all at once when they share it)
            k = int(order[smooth_todo].min()) + 1
            todo = smooth_todo[order[smooth_todo] == k - 1]
            q, qmin, qmax = _gauss_pixels(renderer, camera, rr[todo], cc[todo], k, mesh)
            nodes += todo.size * k * k
            error[todo] = np.abs(q - value[todo])
            value[todo] = q
            order[todo] = k
            sliver = qmin != qmax  # a higher order saw a discontinuity the lower ones missed
            if sliver.any():
                s_idx = todo[sliver]
                first, _, w0 = edge_pass(s_idx, EDGE_LEVELS[0])
                second, _, w1 = edge_pass(s_idx, EDGE_LEVELS[1])
                nodes += w0 + w1
                value[s_idx] = second
                error[s_idx] = np.abs(second - first)
                level[s_idx] = 1
                is_edge[s_idx] = True
        if edge_todo.size:
            j = int(level[edge_todo].min()) + 1
            todo = edge_todo[level[edge_todo] == j - 1]
            vals, _, w = edge_pass(todo, EDGE_LEVELS[j])
            nodes += w
            error[todo] = np.abs(vals - value[todo])
            value[todo] = vals
            level[todo] = j
        passes += 1
        report()
    total, norm = estimated()
    stats = {
        "tolerance": float(tolerance),
        "estimated_error": total / norm if norm > 0 else 0.0,
        "met": bool(total <= tolerance * norm),
        "nodes": int(nodes),
        "nodes_per_pixel": nodes / N,
        "edge_pixels": int(np.count_nonzero(is_edge)),
        "max_order": int(order[~is_edge].max()) if (~is_edge).any() else 0,
        "max_edge_cells": int(EDGE_LEVELS[int(level.max())]) if is_edge.any() else 0,
        "passes": passes,
        "bisections": bis,
    }
    return value.reshape(H, W, 3), error.reshape(H, W, 3), stats

