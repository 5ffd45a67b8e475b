"""
White furnace
=============

A BRDF on a unit sphere inside a constant environment of radiance 1, rendered by Mitsuba's path
tracer with one bounce (``path``, max_depth 2): the radiance leaving a point whose normal makes the
angle theta with the view direction is the BRDF's directional albedo rho(theta) (for a reciprocal
BRDF, integral of f(wi, wo) cos(theta_i) d omega_i = rho(theta_o); the sphere is convex, so nothing
but the environment is above any point). lightlab's quadrature gives rho(theta) directly; the
comparison is a z-test with Mitsuba's per-sample variance (moment integrator, XYZ). A lossless BRDF
must read 1 (Heitz 2014, "Understanding the masking-shadowing function in microfacet-based BRDFs").

The same plugin that renders lightlab's BRDFs in scenes renders them here, so a user BRDF written
for lightlab is measured by Mitsuba too (Beckmann with kd = 0 uses Mitsuba's roughconductor).

- :func:`white_furnace`, :class:`FurnaceRow`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from lightlab.mitsuba_bridge.runtime import mitsuba
from lightlab.results.schema import FLOAT64_MAX

__all__ = ["FurnaceRow", "white_furnace"]


@dataclass(frozen=True)
class FurnaceRow:
    """One viewing angle of the white furnace."""

    theta_deg: float
    mitsuba: float
    standard_error: float
    lightlab: float
    z: float
    passed: bool
    spp: int

    def to_dict(self) -> dict:
        """JSON-ready fields."""
        return asdict(self)


def white_furnace(brdf, angles_deg=(0.0, 30.0, 60.0, 80.0), spp: int = 65536, z_limit: float = 4.0,
                  variant: str | None = None) -> list[FurnaceRow]:
    """Mitsuba's white-furnace radiance of ``brdf`` at each viewing angle against lightlab's albedo.

    ``z_limit`` 4: with a handful of angles a family-wise 1 % test needs |z| < ~3.3; 4 leaves room
    for the float32 evaluation (~1e-6 relative).
    """
    from lightlab.energy import directional_albedo
    from lightlab.mitsuba_bridge.render import PASS_SPP, _measure
    from lightlab.mitsuba_bridge.translate import _bsdf

    mi = mitsuba(variant)
    rows = []
    for deg in angles_deg:
        t = math.radians(deg)
        # a point of the unit sphere at the origin whose normal is (sin t, 0, cos t), seen along -z
        n = np.array([math.sin(t), 0.0, math.cos(t)])
        view = np.array([0.0, 0.0, 1.0])
        origin = n + view * 1e-2
        d = {"type": "scene", "integrator": {"type": "moment", "nested": {"type": "path", "max_depth": 2}},
             "ball": {"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 1.0, "bsdf": _bsdf(mi, brdf)},
             "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}},
             "sensor": {"type": "radiancemeter", "origin": [float(c) for c in origin],
                        "direction": [0.0, 0.0, -1.0],
                        "film": {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"},
                                 "pixel_format": "rgb", "component_format": "float32"},
                        "sampler": {"type": "independent", "sample_count": min(spp, PASS_SPP)}}}
        rgb, xyz, var = _measure(mi, d, spp, PASS_SPP, seed=0)
        # the view direction in the point's local frame makes the angle t with the normal
        albedo, _ = directional_albedo(brdf, t)
        a = float(np.max(albedo)) if np.ndim(albedo) else float(albedo)
        value = float(xyz[1])  # Y of a grey result equals its value
        se = math.sqrt(max(float(var[1]), (1e-6 * value) ** 2) / spp)
        # z of the difference; a zero standard error (no variance, value 0) leaves it unbounded unless
        # the difference is 0 too: capped at the largest float with the difference's sign (lightlab
        # writes no inf, lightlab.results), 0 only for no difference
        diff = value - a
        z = diff / se if se > 0 else (math.copysign(FLOAT64_MAX, diff) if diff != 0 else 0.0)
        z = max(-FLOAT64_MAX, min(FLOAT64_MAX, z))  # a tiny se can overflow the division too
        rows.append(FurnaceRow(deg, value, se, a, z, abs(z) <= z_limit, spp))
    return rows
