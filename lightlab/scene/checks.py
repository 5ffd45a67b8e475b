"""
Checks a scene can ask for
==========================

A scene's ``checks`` list names the validations that apply to it; lightlab evaluates, renders and
reports only those. :data:`CHECKS` maps each name to what it verifies and what the scene must
contain for it to make sense (the loader enforces the latter).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from lightlab.physics.brdfs.user import UserBRDF
from lightlab.physics.fog import ExponentialFog, LinearFog
from lightlab.physics.lights import PointLight, SpotLight
from lightlab.scene.schema import AreaLight, Mesh

if TYPE_CHECKING:
    from lightlab.scene.schema import Scene

__all__ = ["Check", "CHECKS", "CIE171_CASES", "mitsuba_counterpart_missing"]


@dataclass(frozen=True)
class Check:
    """A validation: its description and what it needs in the scene."""

    description: str
    needs_probes: bool = False
    needs_camera: bool = False
    needs_fog: bool = False
    needs_lights: tuple[str, ...] = ()
    """At least one light of one of these types (empty: no requirement)."""
    needs_mitsuba: bool = False
    """The scene must have a Mitsuba counterpart (:func:`mitsuba_counterpart_missing`)."""


CHECKS: dict[str, Check] = {
    "inverse_square": Check("probe irradiance E = I cos(theta) / d^2 from a point light", needs_probes=True,
                            needs_lights=("point", "spot")),
    "cosine_law": Check("probe irradiance E = E_perp cos(theta)", needs_probes=True,
                        needs_lights=("directional", "point")),
    "radiance_invariance": Check("pixel radiance of a surface does not change with viewing distance",
                                 needs_camera=True),
    "images": Check("radiance images against the Mitsuba reference", needs_camera=True, needs_mitsuba=True),
    "probes": Check("probe irradiance and radiance against Mitsuba's radiancemeters", needs_probes=True,
                    needs_mitsuba=True),
    "falloff": Check("spot-light falloff profile along the lit surface", needs_probes=True, needs_lights=("spot",)),
    "attenuation": Check("the seed's 1/(kc + kl d + kq d^2) attenuation at probes", needs_probes=True,
                         needs_lights=("point", "spot")),
    "fog": Check("linear and exponential fog along the view ray", needs_fog=True),
    "shading": Check("flat, Gouraud and Phong shading of tessellated surfaces", needs_camera=True),
    "area_light": Check("irradiance from area emitters against closed forms", needs_probes=True,
                        needs_lights=("area",)),
    "ambient": Check("ambient term of the Phong illumination model", needs_lights=("ambient",)),
    "energy": Check("energy conservation of the scene's BRDFs: the directional albedo's maximum over incidence, "
                    "and the albedo at normal incidence against its closed form where one exists"),
    "highlights": Check("specular highlights of the Phong family", needs_camera=True),
    "cie171": Check("a CIE 171:2006 analytical test case: the standard's points against the exact values and its "
                    "printed tables", needs_probes=True),
}
"""The known checks, by name."""

CIE171_CASES = ("5.2-lambertian", "5.2-isotropic", "5.3", "5.4", "5.6", "5.7", "5.8")
"""The CIE 171:2006 cases a scene's ``[cie171] case`` may name (their definitions and published
tables: :mod:`lightlab.checks.cie171.cases`, which must define exactly these)."""


def mitsuba_counterpart_missing(scene: "Scene") -> str | None:
    """Why Mitsuba cannot render ``scene`` as lightlab does, or None when it can.

    The features of the seed's lecture models that have no physical counterpart in Mitsuba 3:
    linear fog, a fog colour, the lecture's attenuation with kc or kl, ambient light where anything
    occludes the sky or reflects it specularly, area lights on meshes, exponential fog with meshes;
    and a numpy-only user BRDF (its ``eval`` does not take the array namespace ``xp``, so Mitsuba's
    plugin cannot run it). The Mitsuba bridge refuses exactly these (one home for the rule), and the
    loader refuses the checks that need Mitsuba (``images``, ``probes``) on such a scene.
    """
    for k, s in enumerate(scene.shapes):
        if isinstance(s.bsdf, UserBRDF) and s.bsdf.numpy_only:
            return f"shapes[{k}].bsdf: {s.bsdf.numpy_only}"
    if isinstance(scene.fog, LinearFog):
        return "linear fog has no Mitsuba counterpart (the fog check is analytic only)"
    if isinstance(scene.fog, ExponentialFog) and any(scene.fog.colour):
        return ("exponential fog with a fog colour: Mitsuba reproduces only the absorption "
                "(set color = [0, 0, 0]; the colour term follows by linearity)")
    if isinstance(scene.fog, ExponentialFog) and any(isinstance(s, Mesh) for s in scene.shapes):
        return "exponential fog with meshes is not supported by the Mitsuba translation"
    for light in scene.lights:
        if isinstance(light, (PointLight, SpotLight)) and light.attenuation is not None:
            a = light.attenuation
            if a.kc != 0 or a.kl != 0:
                return (f"attenuation [kc, kl, kq] = [{a.kc:g}, {a.kl:g}, {a.kq:g}] has no physical counterpart in "
                        "Mitsuba (only [0, 0, kq] is an inverse square)")
    meshes = {s.name for s in scene.shapes if isinstance(s, Mesh)}
    if any(isinstance(light, AreaLight) and light.shape in meshes for light in scene.lights):
        return "area lights on meshes are not supported"
    if scene.ambient is not None:
        if len(scene.shapes) > 1 or meshes:
            return ("ambient light: Mitsuba's constant environment equals lightlab's ambient term only where "
                    "nothing occludes the sky (one convex shape); this scene has several shapes")
        for s in scene.shapes:
            if isinstance(s.bsdf, UserBRDF) or (s.bsdf.has_lobe and any(s.bsdf.ks)):
                return (f"ambient light: shape {s.name!r} is not Lambertian, and a constant environment is reflected "
                        "by its specular lobe too, unlike the seed's ambient term kd E_amb / pi")
    return None
