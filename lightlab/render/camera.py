"""
Camera rays
===========

Primary rays of a perspective pinhole camera with a box pixel filter, the conventions of Mitsuba 3's
``perspective`` sensor: horizontal field of view, film u along image columns (left to right), v
along rows (row 0 at the top), image right = forward x up.

A pixel's value is the average radiance over its footprint on the film. lightlab integrates the
footprint with a deterministic tensor Gauss-Legendre rule of ``k x k`` nodes,
``k = ceil(sqrt(spp))``: for a smooth integrand the error falls faster than any power of 1/k, where
Monte Carlo falls as spp^(-1/2). A pinhole maps the film linearly onto the image plane, so uniform
weights in film coordinates are exactly the box filter.

- :func:`footprint_rule` nodes and weights on [0, 1]; :func:`primary_rays`.

Precision: :func:`pixel_directions`, :func:`primary_rays` and :func:`subpixel_rays` take ``dtype``
(np.float64 by default, or np.float32): the camera frame, the film coordinates and the ray
directions are then float32 and computed in float32 (the rule's nodes are rounded to it).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from lightlab.physics.arrays import float_dtype, norm_rows
from lightlab.scene.schema import Camera

__all__ = ["footprint_rule", "primary_rays", "pixel_directions", "subpixel_rays"]


def footprint_rule(spp: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] for ``k = ceil(sqrt(spp))`` points per axis.

    Examples
    --------
    >>> x, w = footprint_rule(4)
    >>> x.round(6).tolist(), float(w.sum())
    ([0.211325, 0.788675], 1.0)
    """
    x, w = _gauss_legendre(max(1, math.ceil(math.sqrt(spp) - 1e-9)))
    return x.copy(), w.copy()


@functools.lru_cache(maxsize=64)
def _gauss_legendre(k: int) -> tuple[np.ndarray, np.ndarray]:
    """k Gauss-Legendre nodes and weights on [0, 1] (computed once per k: leggauss costs more
    than a small render's arithmetic)."""
    x, w = np.polynomial.legendre.leggauss(k)
    return 0.5 * (x + 1.0), 0.5 * w


def pixel_directions(camera: Camera, u: np.ndarray, v: np.ndarray, dtype=np.float64) -> np.ndarray:
    """Unit world directions through film coordinates u, v in [0, 1] (u right, v down), in
    ``dtype`` (np.float64 or np.float32).

    Examples
    --------
    >>> cam = Camera(origin=(0.0, 0.0, 0.0), target=(0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0), fov=90.0)
    >>> pixel_directions(cam, np.array([0.5]), np.array([0.5])).round(12).tolist()
    [[0.0, 1.0, 0.0]]
    """
    dt = float_dtype(dtype)
    right, up, forward = (np.asarray(a, dtype=dt) for a in camera.frame())
    u = np.asarray(u, dtype=dt)
    v = np.asarray(v, dtype=dt)
    tan_half = math.tan(math.radians(camera.fov) / 2.0)
    aspect = camera.height / camera.width
    x = (2.0 * u - 1.0) * tan_half
    y = (1.0 - 2.0 * v) * tan_half * aspect
    d = x[..., None] * right + y[..., None] * up + forward
    return d / norm_rows(d)[..., None]


def primary_rays(camera: Camera, spp: int | None = None, rows: slice | None = None,
                 cols: slice | None = None, dtype=np.float64):
    """Rays for every footprint node of every pixel (of a tile of rows x columns).

    Parameters
    ----------
    camera
        The camera.
    spp
        Footprint samples (default ``camera.spp``).
    rows, cols
        Optional tile of image rows and columns (for progress, memory and ray coherence).
    dtype
        np.float64 (default) or np.float32.

    Returns
    -------
    origins, directions, weights
        (R, 3), (R, 3) and the (k*k,) node weights (summing to 1); rays are ordered
        (row, column, node), so ``radiance.reshape(h, w, k*k, 3) @ weights`` gives pixels.
    """
    dt = float_dtype(dtype)
    x, w = (a.astype(dt, copy=False) for a in footprint_rule(camera.spp if spp is None else spp))
    rows = rows or slice(0, camera.height)
    r = np.arange(camera.height)[rows]
    c = np.arange(camera.width)[cols or slice(0, camera.width)]
    if dt != np.float64:  # integer + float32 arrays would promote to float64
        r, c = r.astype(dt), c.astype(dt)
    nu, nv = np.meshgrid(x, x, indexing="xy")
    weights = np.outer(w, w).ravel()
    u = (c[None, :, None] + nu.ravel()[None, None, :]) / camera.width
    v = (r[:, None, None] + nv.ravel()[None, None, :]) / camera.height
    u, v = np.broadcast_arrays(u, v)
    d = pixel_directions(camera, u.reshape(-1), v.reshape(-1), dt)
    o = np.broadcast_to(np.asarray(camera.origin, dtype=dt), d.shape)
    return o, d, weights


def subpixel_rays(camera: Camera, rows: np.ndarray, cols: np.ndarray, n: int, dtype=np.float64):
    """Rays through the centres of an ``n x n`` grid of sub-pixels of the given pixels.

    Used where a pixel's footprint holds a discontinuity (an edge, a shadow boundary): there the
    Gauss rule loses its fast convergence, while the midpoint grid's error is at most about 1/(2n)
    of the jump and typically ~n^(-3/2).

    Returns
    -------
    origins, directions
        (P * n * n, 3), ordered (pixel, sub-pixel).

    Examples
    --------
    >>> cam = Camera(origin=(0.0, 0.0, 0.0), target=(0.0, 1.0, 0.0), width=2, height=2)
    >>> o, d = subpixel_rays(cam, np.array([0]), np.array([1]), 3)
    >>> d.shape
    (9, 3)
    """
    dt = float_dtype(dtype)
    g = ((np.arange(n) + 0.5) / n).astype(dt, copy=False)
    gu, gv = np.meshgrid(g, g, indexing="xy")
    if dt != np.float64:
        rows, cols = np.asarray(rows).astype(dt), np.asarray(cols).astype(dt)
    u = (cols[:, None] + gu.ravel()[None, :]) / camera.width
    v = (rows[:, None] + gv.ravel()[None, :]) / camera.height
    d = pixel_directions(camera, u.reshape(-1), v.reshape(-1), dt)
    o = np.broadcast_to(np.asarray(camera.origin, dtype=dt), d.shape)
    return o, d
