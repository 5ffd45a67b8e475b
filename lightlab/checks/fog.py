"""
The fog check
=============

Fog against its closed form at pixel centres: L = f(t) L_surface + (1 - f(t)) c_fog, with
t the distance along each view ray to the plane (intersected by :mod:`lightlab.checks.geometry`:
nothing of the renderer's camera or intersection code), f(t) = (end - t) /
(end - start) clamped to [0, 1] (linear fog) or exp(-density t) (exponential fog), L_surface =
kd E cos / pi of a Lambertian rectangle under directional lights; rays that miss the plane see
the fog colour exactly (f = 0).

- :func:`check_fog`, :data:`IMAGE_RTOL`.
"""

from __future__ import annotations

import math

import numpy as np

from lightlab.physics.brdfs.lambert import Lambert
from lightlab.checks.context import SceneRun
from lightlab.checks.geometry import distance_to, pinhole_rays
from lightlab.checks.record import CheckRecord
from lightlab.physics.fog import LinearFog
from lightlab.physics.lights import DirectionalLight
from lightlab.scene.schema import Rectangle

__all__ = ["check_fog", "IMAGE_RTOL"]

IMAGE_RTOL = 1e-9
"""lightlab's pixel-centre images against closed forms: float64 rounding of two independent ray
set-ups (the renderer's and the check's), measured at ~1e-15 of the image's peak."""


def check_fog(run: SceneRun) -> list[CheckRecord]:
    """lightlab's pixel-centre image against the fog's closed form; the sky equals the fog colour."""
    scene = run.scene
    fog = scene.fog
    shapes = [s for s in scene.shapes if isinstance(s, Rectangle) and isinstance(s.bsdf, Lambert)]
    if (fog is None or len(shapes) != len(scene.shapes) or len(shapes) != 1
            or not all(isinstance(lt, DirectionalLight) for lt in scene.lights) or not scene.cameras):
        return [CheckRecord.not_evaluated("fog", "the closed form needs one Lambertian rectangle under directional "
                                          "lights and a camera")]
    cam = scene.cameras[0]
    img = run.centre_image(cam)
    s = shapes[0]
    d = pinhole_rays(cam)
    t = distance_to(np.asarray(cam.origin, float), d, s)
    n = np.asarray(s.normal, float)
    E = sum(np.asarray(lt.irradiance) * max(-float(np.dot(lt.direction, n)), 0.0) for lt in scene.lights)
    Ls = np.asarray(s.bsdf.kd) / math.pi * E
    hit = np.isfinite(t)
    if isinstance(fog, LinearFog):
        f = np.where(hit, np.clip((fog.end - np.where(hit, t, 0.0)) / (fog.end - fog.start), 0.0, 1.0), 0.0)
    else:
        f = np.where(hit, np.exp(-fog.density * np.where(hit, t, 0.0)), 0.0)
    front = hit & (-(d @ n) > 0)
    expected = np.where(front[..., None], f[..., None] * Ls, 0.0) + (1 - f)[..., None] * np.asarray(fog.colour)
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    err = float(np.max(np.abs(img - expected))) / scale
    sky = ~hit
    sky_err = float(np.max(np.abs(img[sky] - np.asarray(fog.colour)))) / scale if sky.any() else 0.0
    kind = "linear" if isinstance(fog, LinearFog) else "exponential"
    worst = max(err, sky_err)
    return [CheckRecord.judge("fog", worst, IMAGE_RTOL, metric=f"max relative error, {kind} fog vs closed form",
                              unit="1", detail=f"{int(hit.sum())} pixels see the plane, {int(sky.sum())} the sky "
                              f"(sky error {sky_err:.1e})", data={"sky_error": sky_err, "plane_error": err})]
