"""
Planted faults
==============

Realistic errors planted in what a check judges, to prove that its verdict can fail. Each
:class:`Fault` names the shipped scene it is planted in, the check and the renderer whose record
must flip, and how it is planted: as another scene handed to lightlab's renderer (a light 1 %
brighter, the wrong fog density, a spot cutoff 1 degree off, 1/d instead of 1/d^2, the seed's
(m+8)/(8 pi) in place of the exact normalisation), or as a transform of what lightlab produced or of
the reference (a missing cosine in the probes, sRGB-encoded instead of linear values, the camera
shifted by one pixel, a reference rendered from a different scene).

:data:`FAULTS` is the matrix ``lightlab selftest`` runs (:mod:`lightlab.checks.selftest`) and
``tests/checks/test_faults.py`` asserts. :data:`SCALE_FAULTS` says, per check, how a brightness
error of relative size e is planted cheaply (without a new render) for the sensitivity search.

- :class:`Fault`, :data:`FAULTS`, :data:`SCALE_FAULTS`, :func:`brighter`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lightlab.physics.brdfs.blinn_phong import NormalizedBlinnPhong
from lightlab.physics.lights import Attenuation, MitsubaProfile, PointLight, SpotLight
from lightlab.scene.schema import LIGHT_COLOUR_FIELDS, AreaLight, Scene

__all__ = ["Fault", "FAULTS", "SCALE_FAULTS", "brighter"]


def brighter(scene: Scene, factor: float) -> Scene:
    """``scene`` with every light's colour (intensity, irradiance, radiance) times ``factor``.

    >>> from lightlab.scene import load_scene
    >>> s = brighter(load_scene("inverse_square"), 1.01)
    >>> s.lights[0].intensity[1] / load_scene("inverse_square").lights[0].intensity[1]
    1.01
    """
    lights = []
    for light in scene.lights:
        attr = LIGHT_COLOUR_FIELDS[type(light)]
        value = tuple(float(c) * factor for c in getattr(light, attr))
        lights.append(dataclasses.replace(light, **{attr: value}))
    return dataclasses.replace(scene, lights=tuple(lights))


def _point_lights_one_over_d(scene: Scene) -> Scene:
    """Point lights falling off as 1/d (attenuation [0, 1, 0]) instead of 1/d^2."""
    return dataclasses.replace(scene, lights=tuple(
        dataclasses.replace(lt, attenuation=Attenuation(0.0, 1.0, 0.0)) if isinstance(lt, PointLight) else lt
        for lt in scene.lights))


def _spot_cutoff_plus_one_degree(scene: Scene) -> Scene:
    lights = []
    for lt in scene.lights:
        if isinstance(lt, SpotLight) and isinstance(lt.profile, MitsubaProfile):
            p = lt.profile
            lt = dataclasses.replace(lt, profile=MitsubaProfile(p.cutoff_angle + 1.0, p.beam_width), target=None)
        lights.append(lt)
    return dataclasses.replace(scene, lights=tuple(lights))


def _fog_density_times(factor: float) -> Callable[[Scene], Scene]:
    def plant(scene: Scene) -> Scene:
        return dataclasses.replace(scene, fog=dataclasses.replace(scene.fog, density=scene.fog.density * factor))
    return plant


def _rtr_for_exact(scene: Scene) -> Scene:
    """Every blinn-phong-exact BRDF replaced by the seed's (m+8)/(8 pi) normalisation."""
    shapes = []
    for s in scene.shapes:
        b = s.bsdf
        if getattr(b, "name", "") == "blinn-phong-exact":
            s = dataclasses.replace(s, bsdf=NormalizedBlinnPhong(kd=b.kd, ks=b.ks, exponent=b.exponent))
        shapes.append(s)
    return dataclasses.replace(scene, shapes=tuple(shapes))


def _phong_shaded_as_flat(scene: Scene) -> Scene:
    """Phong-shaded meshes rendered with flat normals (normals not interpolated)."""
    return dataclasses.replace(scene, shapes=tuple(
        dataclasses.replace(s, shading="flat") if getattr(s, "shading", None) == "phong" else s for s in scene.shapes))


def _probes_without_cosine(scene: Scene) -> Callable[[list], list]:
    """lightlab's E divided by the cosine of each probe's first light (a renderer that forgot
    cos(theta) at the receiver)."""
    def plant(probes: list) -> list:
        out = []
        for p in probes:
            light = scene.lights[0]
            n = np.asarray(p.normal, float)
            if hasattr(light, "position"):
                w = np.asarray(light.position, float) - np.asarray(p.position, float)
                w /= np.linalg.norm(w)
            else:
                w = -np.asarray(light.direction, float)
            cos = max(float(w @ n), 1e-300)
            out.append(dataclasses.replace(p, E=np.asarray(p.E) / cos))
        return out
    return plant


def _srgb_encoded(img: np.ndarray) -> np.ndarray:
    """The sRGB transfer curve applied to linear values (IEC 61966-2-1), as a renderer writing
    display values where radiance belongs would."""
    x = np.clip(img, 0.0, None)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def _shift_one_pixel(img: np.ndarray) -> np.ndarray:
    """The image moved right by one pixel (a camera off by one pixel; the first column repeated)."""
    out = np.empty_like(img)
    out[:, 1:] = img[:, :-1]
    out[:, 0] = img[:, 0]
    return out


def _reference_from_another_scene(image: Any) -> Any:
    """The reference of another scene: this one's, upside down and mirrored (the same pixel
    statistics, another scene's picture; a cache entry overwritten by the wrong render)."""
    flip = lambda a: a[::-1, ::-1].copy()  # noqa: E731
    return dataclasses.replace(image, mean=flip(image.mean), mean_xyz=flip(image.mean_xyz), var_xyz=flip(image.var_xyz))


def _scaled_probes(factor: float) -> Callable[[list], list]:
    return lambda probes: [dataclasses.replace(p, E=np.asarray(p.E) * factor, L=np.asarray(p.L) * factor)
                           for p in probes]


def _scaled_mitsuba_probes(factor: float) -> Callable[[list], list]:
    return lambda probes: [dict(p, E=[v * factor for v in p["E"]], L=[v * factor for v in p["L"]]) for p in probes]


def _scaled_reference(factor: float) -> Callable[[Any], Any]:
    return lambda image: dataclasses.replace(image, mean=image.mean * factor, mean_xyz=image.mean_xyz * factor)


@dataclass(frozen=True)
class Fault:
    """A planted fault: where, what must flip, and how.

    Attributes
    ----------
    name
        The fault in words.
    scene
        The shipped scene it is planted in.
    check, renderer
        The check whose record of that renderer must flip to fail.
    scene_fault
        Another scene for lightlab's renderer (None: the declared one).
    run_faults
        Keyword arguments of :class:`~lightlab.checks.context.SceneRun` (``image_fault``,
        ``probe_fault``, ``reference_fault``, ``mitsuba_probe_fault``); callables of the declared
        scene returning the transform.
    mitsuba
        Whether the fault needs Mitsuba's references.
    """

    name: str
    scene: str
    check: str
    renderer: str
    scene_fault: Callable[[Scene], Scene] | None = None
    run_faults: dict = dataclasses.field(default_factory=dict)
    mitsuba: bool = False

    def run_kwargs(self, scene: Scene) -> dict:
        """SceneRun keyword arguments planting the fault in ``scene``."""
        kw = {k: make(scene) for k, make in self.run_faults.items()}
        if self.scene_fault is not None:
            kw["lightlab_scene"] = self.scene_fault(scene)
        return kw


def _const(f: Callable) -> Callable[[Scene], Callable]:
    return lambda scene: f


LL, MI, VS = "lightlab", "mitsuba", "lightlab vs mitsuba"
FAULTS: tuple[Fault, ...] = (
    Fault("a light 1 % brighter", "inverse_square", "inverse_square", LL, lambda s: brighter(s, 1.01)),
    Fault("1/d instead of 1/d^2", "inverse_square", "inverse_square", LL, _point_lights_one_over_d),
    Fault("a missing cosine at the receiver", "cosine_law", "cosine_law", LL,
          run_faults={"probe_fault": _probes_without_cosine}),
    Fault("the lecture's attenuation 1 % brighter", "attenuation", "attenuation", LL, lambda s: brighter(s, 1.01)),
    Fault("a spot cutoff 1 degree off", "spotlight", "falloff", LL, _spot_cutoff_plus_one_degree),
    Fault("a spot cutoff 1 degree off", "spotlight", "images", VS, _spot_cutoff_plus_one_degree, mitsuba=True),
    Fault("a light 1 % brighter", "spotlight", "probes", VS, lambda s: brighter(s, 1.01), mitsuba=True),
    Fault("Mitsuba's probes 1 % brighter", "inverse_square", "inverse_square", MI,
          run_faults={"mitsuba_probe_fault": _const(_scaled_mitsuba_probes(1.01))}, mitsuba=True),
    Fault("an area light 1 % brighter", "area_light", "area_light", LL, lambda s: brighter(s, 1.01)),
    Fault("a light 1 % brighter", "lambert_sphere", "images", VS, lambda s: brighter(s, 1.01), mitsuba=True),
    Fault("a reference 1 % brighter", "spotlight", "images", VS,
          run_faults={"reference_fault": _const(_scaled_reference(1.01))}, mitsuba=True),
    Fault("sRGB-encoded instead of linear values", "lambert_sphere", "images", VS,
          run_faults={"image_fault": _const(_srgb_encoded)}, mitsuba=True),
    Fault("the camera shifted by one pixel", "lambert_sphere", "images", VS,
          run_faults={"image_fault": _const(_shift_one_pixel)}, mitsuba=True),
    Fault("a reference rendered from a different scene", "area_light", "images", VS,
          run_faults={"reference_fault": _const(_reference_from_another_scene)}, mitsuba=True),
    Fault("the wrong fog density (+1 %)", "fog_exponential", "fog", LL, _fog_density_times(1.01)),
    Fault("the wrong fog density (+1 %)", "fog_exponential", "images", VS, _fog_density_times(1.01), mitsuba=True),
    Fault("sRGB-encoded instead of linear values", "fog_linear", "fog", LL,
          run_faults={"image_fault": _const(_srgb_encoded)}),
    Fault("a light 1 % brighter", "ambient_phong", "ambient", LL, lambda s: brighter(s, 1.01)),
    Fault("1/d instead of 1/d^2", "radiance_invariance", "radiance_invariance", LL, _point_lights_one_over_d),
    Fault("the camera shifted by one pixel", "radiance_invariance", "radiance_invariance", LL,
          run_faults={"image_fault": _const(_shift_one_pixel)}),
    Fault("Phong shading without interpolated normals", "shading_models", "shading", LL, _phong_shaded_as_flat),
    Fault("(m+8)/(8 pi) swapped for the exact normalisation", "blinn_phong_exponents", "energy", LL, _rtr_for_exact),
    Fault("a light 1 % brighter", "phong_vs_blinn", "highlights", LL, lambda s: brighter(s, 1.01)),
    Fault("the camera shifted by one pixel", "phong_vs_blinn", "highlights", LL,
          run_faults={"image_fault": _const(_shift_one_pixel)}),
    Fault("an area light 1 % brighter", "cie171_5_3_area", "cie171", LL, lambda s: brighter(s, 1.01)),
    Fault("1/d instead of 1/d^2", "cie171_5_4_flux", "cie171", LL, _point_lights_one_over_d),
    Fault("Mitsuba's probes 1 % brighter", "cie171_5_3_area", "cie171", MI,
          run_faults={"mitsuba_probe_fault": _const(_scaled_mitsuba_probes(1.01))}, mitsuba=True),
)
"""The planted-fault matrix: every check of the registry has at least one."""


SCALE_FAULTS: dict[str, tuple[str, Callable[[float], dict]]] = {
    "inverse_square": (LL, lambda f: {"probe_fault": _scaled_probes(f)}),
    "cosine_law": (LL, lambda f: {"probe_fault": _scaled_probes(f)}),
    "attenuation": (LL, lambda f: {"probe_fault": _scaled_probes(f)}),
    "falloff": (LL, lambda f: {"probe_fault": _scaled_probes(f)}),
    "area_light": (LL, lambda f: {"probe_fault": _scaled_probes(f)}),
    "probes": (VS, lambda f: {"probe_fault": _scaled_probes(f)}),
    "images": (VS, lambda f: {"image_fault": lambda img: img * f}),
    "fog": (LL, lambda f: {"image_fault": lambda img: img * f}),
    "ambient": (LL, lambda f: {"image_fault": lambda img: img * f}),
    "radiance_invariance": (LL, lambda f: {"image_fault": lambda img: img * f}),
}
"""Per check: whose record judges, and the SceneRun faults of a brightness error ``f = 1 + e``
planted without a new render (lightlab's images or probes scaled). The checks absent here (energy,
shading, highlights) judge quantities a brightness scale does not reach cheaply: their sensitivity
is the matrix's fault sizes."""
