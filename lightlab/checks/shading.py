"""
The shading check
=================

Flat, Gouraud and Phong shading of UV-sphere meshes against the analytic sphere each one
tessellates, shaded here: pixel-centre rays intersect the analytic spheres (written here), the
exact normal at the hit, point and directional lights by their textbook irradiance (I cos / d^2,
E_perp cos), times the mesh's BRDF. The truth shares one piece of code with what it judges, and the
record says so: the BRDF's ``eval`` (the check judges shading, the interpolation of normals and
colours, not the BRDF, which the energy and images checks judge).

Verdict: for each shading mode with two or more meshes, the relative RMS error over each sphere's
inner pixels falls with tessellation; Phong shading converges at second order (observed order at
the finest step at least :data:`PHONG_MIN_ORDER`); and the finest Phong-shaded mesh is closer to
the sphere than the finest flat-shaded one. Silhouettes are left out (pixels whose 4-neighbourhood is not the
same sphere: the tessellation's outline differs from the sphere's), and shadows are off (a convex
shape's own terminator is the cosine's clamp).

- :func:`check_shading`, :func:`uv_sphere_params`.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from lightlab.checks.context import SceneRun
from lightlab.checks.geometry import distance_to, pinhole_rays
from lightlab.checks.record import CheckRecord
from lightlab.physics.lights import DirectionalLight, PointLight
from lightlab.scene.schema import Mesh, Sphere

__all__ = ["check_shading", "uv_sphere_params"]

PHONG_MIN_ORDER = 1.5
"""Smallest observed order of convergence of Phong shading (interpolated normals: error O(h^2), order
2; flat normals: O(h), order 1). Measured on shading_models: 2.08 at the finest step; the same meshes
rendered with flat normals give 0.57."""

_UV_SPHERE = re.compile(r"uv_sphere\(center=\[([^\]]*)\], radius=([^,]*), rings=(\d+), segments=(\d+)\)")


def uv_sphere_params(source: str) -> tuple[np.ndarray, float, int, int] | None:
    """(centre, radius, rings, segments) of a generated UV sphere's source text, else None.

    >>> c, r, n, m = uv_sphere_params("uv_sphere(center=[0, 1, 2], radius=0.5, rings=6, segments=12)")
    >>> c.tolist(), r, n, m
    ([0.0, 1.0, 2.0], 0.5, 6, 12)
    """
    m = _UV_SPHERE.match(source)
    if not m:
        return None
    return np.array([float(c) for c in m.group(1).split(",")]), float(m.group(2)), int(m.group(3)), int(m.group(4))


def _local(n: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` in a frame whose z is ``n`` (per row)."""
    a = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    t = np.cross(n, a)
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    b = np.cross(n, t)
    return np.stack([np.sum(v * t, -1), np.sum(v * b, -1), np.sum(v * n, -1)], axis=-1)


def _analytic_image(scene, spheres: list[tuple[int, np.ndarray, float]], cam) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) radiance of the analytic spheres at pixel centres and (H, W) index of the sphere hit
    (-1: none)."""
    d = pinhole_rays(cam).reshape(-1, 3)
    o = np.asarray(cam.origin, float)
    t_best = np.full(len(d), np.inf)
    which = np.full(len(d), -1)
    for k, c, r in spheres:  # the nearest analytic sphere (checks.geometry's ray-sphere distance)
        t = distance_to(o, d, Sphere(scene.shapes[k].name, scene.shapes[k].bsdf, tuple(c), r))
        closer = t < t_best
        t_best = np.where(closer, t, t_best)
        which = np.where(closer, k, which)
    L = np.zeros((len(d), 3))
    for k, c, r in spheres:
        sel = which == k
        if not sel.any():
            continue
        p = o + t_best[sel, None] * d[sel]
        n = (p - c) / r
        wo = -d[sel]
        bsdf = scene.shapes[k].bsdf
        for light in scene.lights:
            if isinstance(light, PointLight):
                to = np.asarray(light.position, float) - p
                dist = np.linalg.norm(to, axis=-1, keepdims=True)
                wi = to / dist
                E = np.asarray(light.intensity) * np.maximum(np.sum(n * wi, -1, keepdims=True), 0.0) / dist ** 2
            elif isinstance(light, DirectionalLight):
                wi = np.broadcast_to(-np.asarray(light.direction, float), p.shape)
                E = np.asarray(light.irradiance) * np.maximum(np.sum(n * wi, -1, keepdims=True), 0.0)
            else:
                continue
            f = bsdf.eval(_local(n, wi), _local(n, wo))
            L[sel] += f * E
    return L.reshape(cam.height, cam.width, 3), which.reshape(cam.height, cam.width)


def check_shading(run: SceneRun) -> list[CheckRecord]:
    """Each UV-sphere mesh's relative RMS error against its analytic sphere; convergence with
    tessellation, Phong below flat."""
    scene = run.scene
    if not scene.cameras:
        return [CheckRecord.not_evaluated("shading", "needs a camera")]
    params = {k: uv_sphere_params(s.source) for k, s in enumerate(scene.shapes) if isinstance(s, Mesh)}
    params = {k: p for k, p in params.items() if p is not None}
    if not params:
        return [CheckRecord.not_evaluated("shading", "needs meshes generated by uv_sphere")]
    others = [s.name for k, s in enumerate(scene.shapes) if k not in params]
    if others or not all(isinstance(lt, (PointLight, DirectionalLight)) for lt in scene.lights):
        return [CheckRecord.not_evaluated("shading", "the analytic truth covers scenes of UV spheres under point and "
                                          "directional lights only" + (f" (other shapes: {', '.join(others)})"
                                                                       if others else ""))]
    cam = scene.cameras[0]
    truth, which = _analytic_image(scene, [(k, p[0], p[1]) for k, p in params.items()], cam)
    img = run.centre_image(cam, "no shadows", dataclasses.replace(run.subject, shadows=False))
    rows = []
    for k, (c, r, rings, segments) in params.items():
        s = scene.shapes[k]
        mask = which == k
        inner = mask.copy()
        inner[1:] &= mask[:-1]
        inner[:-1] &= mask[1:]
        inner[:, 1:] &= mask[:, :-1]
        inner[:, :-1] &= mask[:, 1:]
        a, b = img[inner], truth[inner]
        err = float(np.sqrt(np.mean((a - b) ** 2)) / max(float(np.sqrt(np.mean(b ** 2))), 1e-300)) if a.size else math.nan
        rows.append({"shape": s.name, "shading": s.shading, "rings": rings, "segments": segments,
                     "triangles": int(len(s.mesh.faces)), "pixels": int(inner.sum()), "rel_rms_error": err,
                     "peak": float(a[..., 1].max()) if a.size else 0.0,
                     "analytic_peak": float(b[..., 1].max()) if b.size else 0.0})
    if any(not math.isfinite(r["rel_rms_error"]) for r in rows):
        empty = [r["shape"] for r in rows if not math.isfinite(r["rel_rms_error"])]
        return [CheckRecord.not_evaluated("shading", f"no inner pixels of {', '.join(empty)} in the camera",
                                          data={"meshes": rows})]
    verdicts = {}
    for mode in ("phong", "gouraud", "flat"):
        errs = [r["rel_rms_error"] for r in sorted((r for r in rows if r["shading"] == mode), key=lambda r: r["triangles"])]
        if len(errs) >= 2:
            verdicts[mode] = all(e2 < e1 for e1, e2 in zip(errs, errs[1:]))
    finest = {mode: min((r for r in rows if r["shading"] == mode), key=lambda r: -r["triangles"])["rel_rms_error"]
              for mode in {r["shading"] for r in rows}}
    if "phong" not in finest:
        return [CheckRecord.not_evaluated("shading", "needs a Phong-shaded mesh", data={"meshes": rows})]
    below_flat = finest["phong"] < finest["flat"] if "flat" in finest else True
    phong = sorted((r for r in rows if r["shading"] == "phong"), key=lambda r: r["triangles"])
    order = None
    if len(phong) >= 2:  # observed order of convergence at the finest step (h ~ 1 / segments)
        a, b = phong[-2], phong[-1]
        order = math.log(a["rel_rms_error"] / b["rel_rms_error"]) / math.log(b["segments"] / a["segments"])
    ok_order = order is None or order >= PHONG_MIN_ORDER
    detail = "; ".join([f"{m} error falls with tessellation: {'yes' if ok else 'NO'}" for m, ok in verdicts.items()]
                       + ([f"finest Phong below finest flat: {'yes' if below_flat else 'NO'}"] if "flat" in finest else [])
                       + ([f"Phong's order of convergence {order:.2f} (at least {PHONG_MIN_ORDER:g})"] if order else []))
    return [CheckRecord.judge("shading", finest["phong"], finest.get("flat"),
                              passed=all(verdicts.values()) and below_flat and ok_order,
                              metric="relative RMS error of the finest Phong-shaded mesh vs the analytic sphere "
                                     "(judged: convergence, order, below flat)",
                              unit="1", detail=detail, data={"meshes": rows, "phong_order": order})]
