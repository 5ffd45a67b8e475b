"""
The radiance-invariance check
=============================

Radiance does not change along a ray: a Lambertian plane seen from any distance shows the same
radiance L = kd E / pi. Two records:

1. the cameras' images of the plane agree (the images the images check compares with Mitsuba,
   rendered once): max relative difference between any camera's image and the first's;
2. each camera's pixel-centre image against L = kd E / pi at the point its centre ray hits,
   with E = I cos(theta) / d^2 (point lights) or E_perp cos(theta) (directional), written here
   (rays and hits by :mod:`lightlab.checks.geometry`).

- :func:`check_radiance_invariance`.
"""

from __future__ import annotations

import math

import numpy as np

from lightlab.physics.brdfs.lambert import Lambert
from lightlab.checks.context import SceneRun
from lightlab.checks.fog import IMAGE_RTOL
from lightlab.checks.geometry import nearest, pinhole_rays
from lightlab.checks.record import CheckRecord
from lightlab.physics.lights import DirectionalLight, PointLight
from lightlab.scene.schema import Rectangle

__all__ = ["check_radiance_invariance"]


def _closed_form(scene, cam) -> np.ndarray:
    d = pinhole_rays(cam)
    o = np.asarray(cam.origin, float)
    t, which = nearest(scene, o, d)
    L = np.zeros(d.shape)
    for k, s in enumerate(scene.shapes):
        sel = which == k
        n = np.asarray(s.normal, float)
        sel &= (d @ n) < 0
        p = o + t[sel, None] * d[sel]
        E = np.zeros((len(p), 3))
        for light in scene.lights:
            if isinstance(light, PointLight):
                to = np.asarray(light.position, float) - p
                dist = np.linalg.norm(to, axis=-1, keepdims=True)
                E += np.asarray(light.intensity) * np.maximum(to @ n, 0.0)[:, None] / dist ** 3
            elif isinstance(light, DirectionalLight):
                E += np.asarray(light.irradiance) * max(-float(np.dot(light.direction, n)), 0.0)
        L[sel] = np.asarray(s.bsdf.kd) / math.pi * E
    return L


def check_radiance_invariance(run: SceneRun) -> list[CheckRecord]:
    """The cameras agree, and each equals kd E / pi."""
    scene = run.scene
    if len(scene.cameras) < 2:
        return [CheckRecord.not_evaluated("radiance_invariance", "needs two cameras or more")]
    images = {cam.name: run.image(cam) for cam in scene.cameras}
    first = next(iter(images.values()))
    scale = max(float(np.max(np.abs(first))), 1e-300)
    spread = max(float(np.max(np.abs(a - first))) for a in list(images.values())[1:]) / scale
    means = {k: float(v[..., 1].mean()) for k, v in images.items()}
    out = [CheckRecord.judge("radiance_invariance", spread, IMAGE_RTOL, metric="max relative difference between cameras",
                             unit="1", detail=f"cameras: {', '.join(images)}", data={"mean_radiance": means})]
    if not all(isinstance(s, Rectangle) and isinstance(s.bsdf, Lambert) for s in scene.shapes) or not all(
            isinstance(lt, (PointLight, DirectionalLight)) for lt in scene.lights):
        out.append(CheckRecord.not_evaluated("radiance_invariance", "the closed form covers Lambertian rectangles under "
                                             "point and directional lights", metric="radiance vs kd E / pi"))
        return out
    worst = 0.0
    for cam in scene.cameras:
        img = run.centre_image(cam)
        truth = _closed_form(scene, cam)
        worst = max(worst, float(np.max(np.abs(img - truth))) / max(float(np.max(np.abs(truth))), 1e-300))
    out.append(CheckRecord.judge("radiance_invariance", worst, IMAGE_RTOL,
                                 metric="max relative error of pixel-centre radiance vs kd E / pi", unit="1",
                                 detail="every camera, pixel centres, shadows as the scene says (nothing occludes)"))
    return out
