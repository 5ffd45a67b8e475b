"""
The checks' own geometry
========================

Pinhole camera rays and ray-shape distances written for the checks, apart from the renderer's
camera and intersection code (:mod:`lightlab.render`), so that a truth computed with them is
independent of what it judges. Plain closed forms: the pinhole model, the ray-plane distance and
the smaller root of the ray-sphere quadratic.

- :func:`pinhole_rays`, :func:`distance_to`, :func:`nearest`.
"""

from __future__ import annotations

import math

import numpy as np

from lightlab.scene.schema import Camera, Disk, Rectangle, Scene, Sphere

__all__ = ["pinhole_rays", "distance_to", "nearest"]


def pinhole_rays(camera: Camera) -> np.ndarray:
    """(H, W, 3) unit directions through the pixel centres of a pinhole camera: horizontal field of
    view ``fov``, u = column to the right, v = row downwards, square pixels.

    Examples
    --------
    >>> cam = Camera(origin=(0.0, 0.0, 0.0), target=(0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0), fov=90.0, width=2, height=1)
    >>> pinhole_rays(cam)[0].round(6).tolist()
    [[-0.447214, 0.894427, 0.0], [0.447214, 0.894427, 0.0]]
    """
    w = np.subtract(camera.target, camera.origin).astype(float)
    w /= math.sqrt(float(w @ w))
    r = np.cross(w, np.asarray(camera.up, float))
    r /= math.sqrt(float(r @ r))
    up = np.cross(r, w)
    half_w = math.tan(math.radians(camera.fov) / 2.0)
    half_h = half_w * camera.height / camera.width
    x = ((np.arange(camera.width) + 0.5) / camera.width * 2.0 - 1.0) * half_w
    y = (1.0 - (np.arange(camera.height) + 0.5) / camera.height * 2.0) * half_h
    d = x[None, :, None] * r + y[:, None, None] * up + w
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def distance_to(o: np.ndarray, d: np.ndarray, shape) -> np.ndarray:
    """Distance along rays ``o + t d`` (d unit, (..., 3)) to a rectangle, disk or sphere (its near
    side); inf where the ray misses.

    Examples
    --------
    >>> from lightlab.physics.brdfs.lambert import Lambert
    >>> s = Sphere("s", Lambert(), (0.0, 0.0, 5.0), 1.0)
    >>> float(distance_to(np.zeros(3), np.array([0.0, 0.0, 1.0]), s))
    4.0
    """
    o = np.asarray(o, float)
    d = np.asarray(d, float)
    if isinstance(shape, Sphere):
        oc = o - np.asarray(shape.centre, float)
        b = np.sum(d * oc, -1)
        disc = b * b - (np.sum(oc * oc, -1) - shape.radius ** 2)
        with np.errstate(invalid="ignore"):
            t = -b - np.sqrt(disc)
        return np.where((disc > 0) & (t > 0), t, np.inf)
    n = np.asarray(shape.normal, float)
    c = np.asarray(shape.centre, float)
    dn = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((c - o) @ n) / dn
    ok = np.isfinite(t) & (t > 0)
    p = o + np.where(ok, t, 0.0)[..., None] * d - c
    if isinstance(shape, Rectangle):
        tangent = np.asarray(shape.tangent, float)
        inside = (np.abs(p @ tangent) <= shape.size[0] / 2) & (np.abs(p @ np.cross(n, tangent)) <= shape.size[1] / 2)
    elif isinstance(shape, Disk):
        inside = np.sum(p * p, -1) <= shape.radius ** 2
    else:
        raise TypeError(f"no closed-form distance to a {type(shape).__name__}")
    return np.where(ok & inside, t, np.inf)


def nearest(scene: Scene, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance to and index of the nearest shape of ``scene`` along each ray (-1 where none)."""
    t_best = np.full(np.shape(d)[:-1], np.inf)
    which = np.full(np.shape(d)[:-1], -1)
    for k, s in enumerate(scene.shapes):
        t = distance_to(o, d, s)
        closer = t < t_best
        t_best = np.where(closer, t, t_best)
        which = np.where(closer, k, which)
    return t_best, which
