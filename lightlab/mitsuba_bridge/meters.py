"""
Mitsuba's meters
================

Mitsuba's measurement of small configurations, given as plain numbers: a white Lambertian
receiver (a ``rectangle``, or a one-triangle ``mi.Mesh``) under one light, seen by a 1x1
``radiancemeter`` (:func:`lightlab.mitsuba_bridge.translate.radiancemeter`) with the ``direct``
integrator. Each returns ``pi L`` of the render's G channel as a float64: the irradiance on the
receiver where the meter looks (W/m^2; the white receiver's radiance is E / pi). What is measured
there, and the verdicts, are :mod:`lightlab.checks.stability`'s.

Light parameters (positions, intensities, radii, normal lengths) reach Mitsuba with 7 significant
digits (:func:`float32_parameter`); sensor positions and directions as given.

- :func:`point_light_irradiance`, :func:`mesh_irradiance`, :func:`spot_irradiance`,
  :func:`disk_light_irradiance`, :func:`directional_irradiance`, :func:`float32_parameter`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from lightlab.mitsuba_bridge.runtime import mitsuba
from lightlab.mitsuba_bridge.translate import radiancemeter

__all__ = ["point_light_irradiance", "mesh_irradiance", "spot_irradiance", "disk_light_irradiance",
           "directional_irradiance", "float32_parameter"]

Vector = Sequence[float]
DOWN = (0.0, 0.0, -1.0)
"""The default meter direction: straight down onto the plane z = 0."""


def float32_parameter(x: float) -> float:
    """``x`` with 7 significant digits, as a light parameter is passed to Mitsuba: its parser rejects
    some 17-digit float strings, and float32 holds about 7.

    Examples
    --------
    >>> float32_parameter(1.0 / 3.0), float32_parameter(1e-310), float32_parameter(3999.0)
    (0.3333333, 1e-310, 3999.0)
    """
    return float(f"{x:.7g}")


def _white(mi: Any) -> dict:
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": 1.0}}


def _white_plane(mi: Any, half_size: float = 10.0, tilt_deg: float = 0.0) -> dict:
    """A white rectangle of half-size ``half_size`` m in the plane z = 0, tilted by ``tilt_deg`` about y."""
    to_world = mi.ScalarTransform4f().rotate([0.0, 1.0, 0.0], tilt_deg).scale([half_size, half_size, 1.0])
    return {"type": "rectangle", "to_world": to_world, "bsdf": _white(mi)}


def _read(mi: Any, scene: dict, seed: int = 0) -> float:
    """pi L of a 1x1 radiancemeter scene (the G channel), float64."""
    return math.pi * float(np.array(mi.render(mi.load_dict(scene), seed=seed), dtype=np.float64).reshape(-1)[1])


def _scene(light_name: str, light: dict, receiver: Any, origin: Vector, direction: Vector, spp: int) -> dict:
    return {"type": "scene", "integrator": {"type": "direct"}, "plane": receiver, light_name: light,
            "sensor": radiancemeter(origin, direction, spp)}


def point_light_irradiance(position: Vector, intensity: float, origin: Vector = (0.0, 0.0, 0.5),
                           direction: Vector = DOWN, plane_half_size: float = 10.0, spp: int = 4,
                           variant: str | None = None) -> float:
    """pi L on a white Lambertian rectangle z = 0 (half-size ``plane_half_size`` m) under a
    ``point`` light of ``intensity`` W/sr at ``position``, read by a radiancemeter at ``origin``
    looking along ``direction`` (deterministic: one delta light)."""
    mi = mitsuba(variant)
    light = {"type": "point", "position": [float32_parameter(c) for c in position],
             "intensity": {"type": "rgb", "value": float32_parameter(intensity)}}
    return _read(mi, _scene("light", light, _white_plane(mi, plane_half_size), origin, direction, spp))


def mesh_irradiance(vertices: Any, vertex_normal: Vector, light_position: Vector, intensity: float,
                    origin: Vector = (0.0, 0.0, 0.5), direction: Vector = DOWN, spp: int = 4,
                    variant: str | None = None) -> float:
    """pi L on a white one-triangle ``mi.Mesh`` (``vertices`` (3, 3), every vertex normal set to
    ``vertex_normal`` after the positions, so Mitsuba keeps it as given) under a ``point`` light."""
    mi = mitsuba(variant)
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(_white(mi))
    mesh = mi.Mesh("stability_triangle", 3, 1, props, True, False)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float([float(c) for c in np.asarray(vertices, dtype=float).reshape(-1)])
    params["faces"] = mi.UInt([0, 1, 2])
    params.update()  # positions first: an update of positions recomputes the normals
    params["vertex_normals"] = mi.Float([float32_parameter(c) for c in vertex_normal] * 3)
    params.update()
    light = {"type": "point", "position": [float32_parameter(c) for c in light_position],
             "intensity": {"type": "rgb", "value": float32_parameter(intensity)}}
    scene = {"type": "scene", "integrator": {"type": "direct"}, "triangle": mesh, "light": light,
             "sensor": radiancemeter(origin, direction, spp)}
    return _read(mi, scene)


def spot_irradiance(position: Vector, target: Vector, up: Vector, cutoff_deg: float, beam_deg: float,
                    intensity: float, origin: Vector, direction: Vector = DOWN, spp: int = 4,
                    variant: str | None = None) -> float:
    """pi L on a white rectangle z = 0 (half-size 10 m) under Mitsuba's ``spot`` (its own profile:
    ``cutoff_angle`` and ``beam_width`` in degrees) at ``position`` aimed at ``target``."""
    mi = mitsuba(variant)
    light = {"type": "spot",
             "to_world": mi.ScalarTransform4f().look_at(origin=[float(c) for c in position],
                                                        target=[float(c) for c in target], up=[float(c) for c in up]),
             "cutoff_angle": cutoff_deg, "beam_width": beam_deg,
             "intensity": {"type": "rgb", "value": float32_parameter(intensity)}}
    return _read(mi, _scene("light", light, _white_plane(mi), origin, direction, spp))


def disk_light_irradiance(radius: float, height: float, radiance: float, spp: int, seed: int = 0,
                          origin: Vector = (0.0, 0.0, 0.5), direction: Vector = DOWN,
                          variant: str | None = None) -> float:
    """pi L on a white rectangle z = 0 (half-size 10 m) under a black ``disk`` of ``radius`` m at
    ``height`` m on the z axis, facing down, with an ``area`` emitter of ``radiance`` (MIS direct
    lighting: Monte Carlo, ``spp`` samples from ``seed``)."""
    mi = mitsuba(variant)
    r = float32_parameter(radius)
    disk = {"type": "disk",
            "to_world": mi.ScalarTransform4f().translate([0.0, 0.0, float32_parameter(height)])
            .rotate([1.0, 0.0, 0.0], 180.0).scale([r, r, 1.0]),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}},
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": float32_parameter(radiance)}}}
    return _read(mi, _scene("disk", disk, _white_plane(mi), origin, direction, spp), seed=seed)


def directional_irradiance(light_direction: Vector, irradiance: float, tilt_deg: float, origin: Vector,
                           direction: Vector, spp: int = 4, variant: str | None = None) -> float:
    """pi L on a white rectangle (half-size 10 m) through the origin, tilted by ``tilt_deg`` about y
    (normal (sin t, 0, cos t)), under a ``directional`` light travelling along ``light_direction``
    with ``irradiance`` W/m^2 on a perpendicular surface."""
    mi = mitsuba(variant)
    light = {"type": "directional", "direction": [float(c) for c in light_direction],
             "irradiance": {"type": "rgb", "value": float32_parameter(irradiance)}}
    return _read(mi, _scene("light", light, _white_plane(mi, tilt_deg=tilt_deg), origin, direction, spp))
