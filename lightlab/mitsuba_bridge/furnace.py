"""
White furnace
=============

Mitsuba's measurement of a BRDF in the white furnace: the BRDF on a unit sphere inside a constant
environment of radiance 1, rendered by Mitsuba's path tracer with one bounce (``path``,
max_depth 2). The radiance leaving a point whose normal makes the angle theta with the view
direction is the BRDF's directional albedo rho(theta) (for a reciprocal BRDF, integral of
f(wi, wo) cos(theta_i) d omega_i = rho(theta_o); the sphere is convex, so nothing but the
environment is above any point). A lossless BRDF must read 1 (Heitz 2014, "Understanding the
masking-shadowing function in microfacet-based BRDFs"). The verdict against lightlab's quadrature
is :mod:`lightlab.checks.furnace`'s.

The same plugin that renders lightlab's BRDFs in scenes renders them here, so a user BRDF written
for lightlab is measured by Mitsuba too (Beckmann with kd = 0 uses Mitsuba's roughconductor).

- :func:`furnace_radiance`.
"""

from __future__ import annotations

import math

import numpy as np

from lightlab.mitsuba_bridge.render import PASS_SPP, measure_sensor
from lightlab.mitsuba_bridge.runtime import mitsuba
from lightlab.mitsuba_bridge.translate import mitsuba_bsdf, radiancemeter

__all__ = ["furnace_radiance"]


def furnace_radiance(brdf, theta: float, spp: int = 65536, variant: str | None = None) -> tuple[float, float]:
    """Mitsuba's white-furnace radiance (Y) leaving the point of normal angle ``theta`` (radians)
    towards the viewer, and its standard error (the per-sample variance over ``spp``, floored at
    1e-6 of the value for the float32 evaluation)."""
    mi = mitsuba(variant)
    # a point of the unit sphere at the origin whose normal is (sin t, 0, cos t), seen along -z
    n = np.array([math.sin(theta), 0.0, math.cos(theta)])
    view = np.array([0.0, 0.0, 1.0])
    origin = n + view * 1e-2
    d = {"type": "scene", "integrator": {"type": "moment", "nested": {"type": "path", "max_depth": 2}},
         "ball": {"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 1.0, "bsdf": mitsuba_bsdf(mi, brdf)},
         "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}},
         "sensor": radiancemeter(origin, (0.0, 0.0, -1.0), min(spp, PASS_SPP))}
    rgb, xyz, var = measure_sensor(mi, d, spp, PASS_SPP, seed=0)
    value = float(xyz[1])  # Y of a grey result equals its value
    return value, math.sqrt(max(float(var[1]), (1e-6 * value) ** 2) / spp)
