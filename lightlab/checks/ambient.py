"""
The ambient check
=================

The ambient term of the Phong illumination model by linearity: lightlab's image with the ambient
light minus its image without equals c_amb E_amb / pi (c_amb = kd) on every pixel whose centre ray
hits a shape's front side, and 0 elsewhere. Which shape each ray hits is found by the check's own
geometry (:mod:`lightlab.checks.geometry`), not by the renderer's intersection.

- :func:`check_ambient`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lightlab.checks.context import SceneRun
from lightlab.checks.fog import IMAGE_RTOL
from lightlab.checks.geometry import nearest, pinhole_rays
from lightlab.checks.record import CheckRecord
from lightlab.physics.lights import AmbientLight
from lightlab.scene.schema import Sphere

__all__ = ["check_ambient"]


def check_ambient(run: SceneRun) -> list[CheckRecord]:
    """max |(image with ambient - image without) - kd E_amb / pi| over the image, relative."""
    scene = run.scene
    amb = scene.ambient
    if amb is None or not scene.cameras:
        return [CheckRecord.not_evaluated("ambient", "needs an ambient light and a camera")]
    if scene.clamp is not None:
        return [CheckRecord.not_evaluated("ambient", "clamping breaks the linearity the check relies on")]
    cam = scene.cameras[0]
    subject = run.subject
    without = dataclasses.replace(subject, lights=tuple(lt for lt in subject.lights if not isinstance(lt, AmbientLight)))
    a = run.centre_image(cam)
    b = run.centre_image(cam, "without ambient", without)
    d = pinhole_rays(cam)
    o = np.asarray(cam.origin, float)
    t, which = nearest(scene, o, d)
    expected = np.zeros(d.shape)
    for k, s in enumerate(scene.shapes):
        sel = which == k
        if not isinstance(s, Sphere):
            sel &= (d @ np.asarray(s.normal, float)) < 0
        expected[sel] = np.asarray(s.bsdf.kd) * np.asarray(amb.irradiance) / math.pi
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    err = float(np.max(np.abs((a - b) - expected))) / scale
    return [CheckRecord.judge("ambient", err, IMAGE_RTOL, metric="max relative error of the ambient term vs kd E_amb / pi",
                              unit="1", detail=f"E_amb = {', '.join(f'{c:g}' for c in amb.irradiance)} W/m^2; "
                              f"{int((which >= 0).sum())} pixels see a shape")]
