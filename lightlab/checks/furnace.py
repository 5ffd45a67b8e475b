"""
The white-furnace check
=======================

Mitsuba's white-furnace radiance of a BRDF (:func:`lightlab.mitsuba_bridge.furnace.furnace_radiance`)
at each viewing angle against lightlab's directional albedo (:mod:`lightlab.checks.energy.engine`),
by a z-test with Mitsuba's per-sample variance. Mitsuba's value is the luminance Y of the sky's
reflection, so an RGB albedo enters as its Y too (Mitsuba's sRGB -> XYZ row, which sums to 1: a grey
albedo is its own Y).

- :func:`white_furnace`, :class:`FurnaceRow`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from lightlab.checks.energy.engine import directional_albedo
from lightlab.mitsuba_bridge.furnace import furnace_radiance
from lightlab.physics.arrays import FLOAT64_MAX
from lightlab.physics.colour import SRGB_TO_XYZ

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
    rows = []
    for deg in angles_deg:
        t = math.radians(deg)
        value, se = furnace_radiance(brdf, t, spp, variant)
        # the view direction in the point's local frame makes the angle t with the normal
        albedo, _ = directional_albedo(brdf, t)
        a = float(np.asarray(albedo, dtype=float) @ SRGB_TO_XYZ[1]) if np.ndim(albedo) else float(albedo)
        # z of the difference; a zero standard error (no variance, value 0) leaves it unbounded unless
        # the difference is 0 too: capped at the largest float with the difference's sign (lightlab
        # writes no inf, lightlab.results), 0 only for no difference
        diff = value - a
        z = diff / se if se > 0 else (math.copysign(FLOAT64_MAX, diff) if diff != 0 else 0.0)
        z = max(-FLOAT64_MAX, min(FLOAT64_MAX, z))  # a tiny se can overflow the division too
        rows.append(FurnaceRow(deg, value, se, a, z, abs(z) <= z_limit, spp))
    return rows
