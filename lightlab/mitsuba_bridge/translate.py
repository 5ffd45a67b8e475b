"""
Scene translation
=================

lightlab scene -> the dictionary ``mi.load_dict`` takes. This module owns every Mitsuba plugin and
parameter name lightlab uses; nothing else spells them.

=====================  ===========================================================================
lightlab               Mitsuba 3
=====================  ===========================================================================
camera                 ``perspective`` (fov_axis x, look_at), ``hdrfilm`` RGB float32, ``box``
                       rfilter, ``independent`` sampler
probe (radiance L)     ``radiancemeter`` (1x1 film, box filter) just off the surface, aimed at it
probe (irradiance E)   the same radiancemeter on a white ``diffuse`` stand-in of the probed shape:
                       E = pi L (Mitsuba's irradiancemeter sees no delta lights)
point                  ``point`` (intensity W/sr)
directional            ``directional`` (irradiance W/m^2 on a perpendicular surface)
spot, mitsuba profile  ``spot`` (cutoff_angle, beam_width, look_at)
spot, cosine profile   ``spot`` with beam_width = cutoff_angle and the lobe cos^m baked into its
                       ``texture`` (:data:`SPOT_TEXELS` texels; the cutoff where cos^m < 1e-7)
area                   ``area`` emitter on the shape (one-sided, along the shape's normal)
ambient                ``constant`` environment of radiance E_amb / pi (exact only for unoccluded
                       Lambertian response)
attenuation [0,0,kq]   a point/spot of intensity I / kq (the physical inverse square)
exponential fog        ``homogeneous`` absorbing medium (albedo 0, sigma_t = density) around the
                       camera, ``volpath``; only the transmittance part (black fog colour)
lambert                ``diffuse``
beckmann (kd = 0)      ``roughconductor``, material "none", distribution beckmann (an independent
                       implementation: a true cross-check of lightlab's formula)
ggx (kd = 0,           ``roughconductor``, distribution ggx (Mitsuba's G is the separable Smith
separable masking)     G1(wi) G1(wo))
  fresnel "none"       material "none" (F = 1)
  fresnel "conductor"  ``eta``, ``k`` (Mitsuba's exact fresnel_conductor at wi.h), also for beckmann
Schlick Fresnel,       the Python plugin (Mitsuba has no counterpart)
height-correlated ggx
Phong family, others   the Python plugin of :mod:`lightlab.mitsuba_bridge.plugin`
rectangle / disk       ``rectangle`` / ``disk`` with a to_world mapping local z to the normal
sphere                 ``sphere``
mesh                   a ``mi.Mesh`` built in memory: vertex normals for phong and gouraud
                       shading, face normals for flat
=====================  ===========================================================================

What has no counterpart raises :class:`Untranslatable` with the reason (linear fog, attenuation
with kc or kl, exponential fog with a fog colour); those checks are analytic only.

- :func:`scene_dict`, :func:`probe_scene_dicts`, :func:`radiancemeter`, :class:`Untranslatable`,
  :data:`BRIDGE_VERSION`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lightlab.errors import LightlabError
from lightlab.mitsuba_bridge.plugin import bsdf_object
from lightlab.physics.brdfs import BRDF
from lightlab.physics.brdfs.beckmann import Beckmann
from lightlab.physics.brdfs.ggx import GGX
from lightlab.physics.brdfs.lambert import Lambert
from lightlab.physics.brdfs.user import UserBRDF
from lightlab.physics.fog import ExponentialFog, LinearFog
from lightlab.physics.lights import AmbientLight, CosineProfile, DirectionalLight, MitsubaProfile, PointLight, SpotLight
from lightlab.render.renderer import Renderer
from lightlab.scene.checks import mitsuba_counterpart_missing
from lightlab.scene.schema import AreaLight, Camera, Disk, Mesh, Probe, Rectangle, Scene, Sphere, orthonormal_basis

__all__ = ["Untranslatable", "scene_dict", "probe_scene_dict", "radiancemeter", "BRIDGE_VERSION", "SPOT_TEXELS",
           "integrator", "face_scene_dict", "interreflection_scene", "spot_cutoff", "spot_texture_error", "translation_tolerance"]

BRIDGE_VERSION = 1
"""Bumped whenever the translation changes: references made by an older one are stale."""

SPOT_TEXELS = 2049
"""Resolution of the baked cosine-power spot texture (odd, so the axis is a texel centre; bilinear
lookup errs by about m (tan(cutoff) / texels)^2 / 2 of the peak, :func:`spot_texture_error`)."""

SPOT_TAIL = 1e-7
"""The baked cosine spot is cut where cos^m falls below this (relative to the peak)."""


class Untranslatable(Exception):
    """The scene uses something Mitsuba has no counterpart for; ``str()`` says what and why."""


def _rgb(c: Any) -> dict:
    return {"type": "rgb", "value": [float(v) for v in c]}


def spectrum_dict(spectrum: Any, scale: float = 1.0) -> dict:
    """A :class:`lightlab.physics.colour.Spectrum` as Mitsuba's ``irregular`` spectrum (linear interpolation
    between samples, 0 outside them: the same rule as lightlab's). Values go as 7 significant digits
    (float32 holds about 7; Mitsuba's parser rejects some 17-digit strings)."""
    wl = [float(w) for w in spectrum.wavelengths]
    values = [float(v) * scale for v in spectrum.values]
    return {"type": "irregular", "wavelengths": ", ".join(f"{w:.9g}" for w in wl),
            "values": ", ".join(f"{v:.7g}" for v in values)}


def _colour(scene: Scene, owner: str, index: int, attr: str, rgb: Any, scale: float = 1.0) -> dict:
    """A colour of the scene for Mitsuba: RGB in RGB scenes; in spectral scenes the spectrum, or a grey
    value as a ``uniform`` spectrum (not ``rgb``: Mitsuba's spectral variants would upsample an RGB value
    with Jakob & Hanika's sigmoid model and, for emitters, multiply it by D65)."""
    if not scene.is_spectral:
        return _rgb(np.asarray(rgb, dtype=float) * scale)
    spectrum = scene.spectrum_of(owner, index, attr)
    if spectrum is not None:
        return spectrum_dict(spectrum, scale)
    return {"type": "uniform", "value": float(rgb[0]) * scale}


def _matrix(columns: tuple[np.ndarray, np.ndarray, np.ndarray], origin: Any) -> list[list[float]]:
    x, y, z = (np.asarray(c, dtype=float) for c in columns)
    o = np.asarray(origin, dtype=float)
    return [[x[0], y[0], z[0], o[0]], [x[1], y[1], z[1], o[1]], [x[2], y[2], z[2], o[2]], [0.0, 0.0, 0.0, 1.0]]


def _native_microfacet(brdf: Any) -> bool:
    """Whether Mitsuba's ``roughconductor`` is this microfacet BRDF's lobe: F = 1 or the exact conductor
    Fresnel term, and (GGX) the separable Smith masking roughconductor uses."""
    return brdf.fresnel in ("none", "conductor") and getattr(brdf, "masking", "separable") == "separable"


def _roughconductor(brdf: Any, ks: dict, spectral: bool) -> dict:
    """``roughconductor`` with the BRDF's distribution and Fresnel term, ``specular_reflectance`` = ks."""
    d = {"type": "roughconductor", "distribution": brdf.name, "alpha": float(brdf.alpha), "sample_visible": True,
         "specular_reflectance": ks}
    if brdf.fresnel == "none":
        return {"type": "roughconductor", "material": "none", **{k: v for k, v in d.items() if k != "type"}}
    for attr in ("eta", "k"):
        value = getattr(brdf, attr)
        if spectral and len(set(value)) != 1:
            raise Untranslatable(f"an RGB {attr} {list(value)} in a spectral scene: Mitsuba's spectral variant needs "
                                 "it as a spectrum (give a grey value)")
        d[attr] = {"type": "uniform", "value": float(value[0])} if spectral else _rgb(value)
    return d


def _chromatic_fresnel(brdf: Any) -> bool:
    """A microfacet BRDF whose Fresnel parameters differ between R, G and B (a chromatic lobe)."""
    return any(v is not None and len(set(v)) != 1 for v in (getattr(brdf, a, None) for a in ("f0", "eta", "k")))


def mitsuba_bsdf(mi: Any, brdf: BRDF, scene: Scene | None = None, index: int = -1) -> Any:
    """The Mitsuba BSDF of a lightlab BRDF: ``diffuse`` for Lambert, ``roughconductor`` for Beckmann and
    GGX with kd = 0 (F = 1 or the conductor Fresnel term; GGX with separable masking), lightlab's plugin (:mod:`lightlab.mitsuba_bridge.plugin`) for the rest; the colours of a
    scene's shape ``index`` as that scene gives them (spectra in spectral scenes). A portable user BRDF
    runs in the plugin too; a numpy-only one raises :class:`Untranslatable` with the reason."""
    if isinstance(brdf, UserBRDF):  # no kd or ks: the user's eval is the whole BRDF
        if brdf.numpy_only:
            raise Untranslatable(brdf.numpy_only)
        try:
            return bsdf_object(mi, brdf)
        except LightlabError as exc:  # its formula fails under Dr.Jit: name the scene and the shape
            if scene is None:
                raise
            raise LightlabError(f"{scene.path or scene.name}: shapes[{index}].bsdf: {exc}") from None

    def colour(attr: str) -> dict:
        value = getattr(brdf, attr)
        return _rgb(value) if scene is None else _colour(scene, "shapes", index, attr, value)

    spectral = scene is not None and scene.is_spectral
    kd_zero = not any(brdf.kd) and not (spectral and scene.spectrum_of("shapes", index, "kd") is not None)
    ks_zero = not any(brdf.ks) and not (spectral and scene.spectrum_of("shapes", index, "ks") is not None)
    if isinstance(brdf, Lambert) or (not brdf.has_lobe):
        return {"type": "diffuse", "reflectance": colour("kd")}
    if isinstance(brdf, (Beckmann, GGX)) and kd_zero and _native_microfacet(brdf):
        return _roughconductor(brdf, colour("ks"), spectral)
    if ks_zero:
        return {"type": "diffuse", "reflectance": colour("kd")}

    if spectral and _chromatic_fresnel(brdf):
        raise Untranslatable("an RGB Fresnel term (f0, eta or k) in a spectral scene: the plugin evaluates the lobe "
                             "per wavelength, where an RGB triple has no meaning (give grey values)")
    if spectral:  # the plugin evaluates kd and ks as Mitsuba spectra at the sampled wavelengths
        return bsdf_object(mi, brdf, {attr: mi.load_dict(colour(attr)) for attr in ("kd", "ks")})
    return bsdf_object(mi, brdf)


def _mesh_object(mi: Any, shape: Mesh) -> Any:
    import drjit as dr

    m = shape.mesh
    with_normals = shape.shading in ("phong", "gouraud")
    obj = mi.Mesh(shape.name, len(m.vertices), len(m.faces), has_vertex_normals=with_normals)
    params = mi.traverse(obj)
    params["vertex_positions"] = dr.ravel(mi.Point3f(*[m.vertices[:, i].astype(np.float32) for i in range(3)]))
    params["faces"] = dr.ravel(mi.Vector3u(*[m.faces[:, i].astype(np.uint32) for i in range(3)]))
    if with_normals:
        params["vertex_normals"] = dr.ravel(mi.Normal3f(*[m.vertex_normals[:, i].astype(np.float32) for i in range(3)]))
    params.update()
    return obj


def _shape(mi: Any, s: Any, bsdf: Any) -> Any:
    if isinstance(s, Sphere):
        return {"type": "sphere", "center": [float(c) for c in s.centre], "radius": float(s.radius), "bsdf": bsdf}
    if isinstance(s, Rectangle):
        u = np.asarray(s.tangent) * s.size[0] / 2
        v = s.bitangent * s.size[1] / 2
        return {"type": "rectangle", "to_world": mi.ScalarTransform4f(_matrix((u, v, np.asarray(s.normal)), s.centre)),
                "bsdf": bsdf}
    if isinstance(s, Disk):
        a, b = orthonormal_basis(s.normal)
        u = np.asarray(a) * s.radius
        v = np.asarray(b) * s.radius
        return {"type": "disk", "to_world": mi.ScalarTransform4f(_matrix((u, v, np.asarray(s.normal)), s.centre)),
                "bsdf": bsdf}
    obj = _mesh_object(mi, s)
    return obj


def spot_cutoff(m: float) -> float:
    """Cutoff (degrees) of the baked cosine-power spot: where cos^m falls to :data:`SPOT_TAIL`, at most 89."""
    return min(89.0, math.degrees(math.acos(SPOT_TAIL ** (1.0 / m)))) if m > 0 else 89.0


def _spot_values(m: float, n: int) -> tuple[np.ndarray, float]:
    cutoff = spot_cutoff(m)
    tan_c = math.tan(math.radians(cutoff))
    g = (np.arange(n) + 0.5) / n
    x = (2 * g - 1) * tan_c
    X, Y = np.meshgrid(x, x, indexing="xy")
    return np.power(1.0 / np.sqrt(1.0 + X * X + Y * Y), m), cutoff


def spot_texture_error(m: float) -> float:
    """Largest error of the baked cos^m profile under bilinear lookup, relative to the peak.

    Measured along the texture's central row (through the axis, which falls exactly on a texel
    centre since :data:`SPOT_TEXELS` is odd) at the midpoints between texels, where bilinear
    interpolation errs most, plus the cut tail :data:`SPOT_TAIL`.

    Examples
    --------
    >>> spot_texture_error(20.0) < 2e-5
    True
    """
    cutoff = spot_cutoff(m)
    tan_c = math.tan(math.radians(cutoff))
    n = SPOT_TEXELS
    x = (2 * (np.arange(n) + 0.5) / n - 1) * tan_c
    v = np.power(1.0 / np.sqrt(1.0 + x * x), m)
    mid_x = 0.5 * (x[1:] + x[:-1])
    exact = np.power(1.0 / np.sqrt(1.0 + mid_x * mid_x), m)
    return float(np.max(np.abs(0.5 * (v[1:] + v[:-1]) - exact))) + SPOT_TAIL


def _spot_texture(mi: Any, m: float) -> tuple[dict, float]:
    """A bitmap texture holding cos^m of the angle off the axis, and the cutoff angle (degrees)."""
    value, cutoff = _spot_values(m, SPOT_TEXELS)
    tex = {"type": "bitmap", "bitmap": mi.Bitmap(value.astype(np.float32)[..., None]), "raw": True,
           "filter_type": "bilinear", "wrap_mode": "clamp"}
    return tex, cutoff


def _light(mi: Any, light: Any, scene: Scene | None = None, index: int = -1) -> dict:
    if isinstance(light, (PointLight, SpotLight)) and light.attenuation is not None:
        a = light.attenuation
        if a.kc != 0 or a.kl != 0:
            raise Untranslatable(f"attenuation [kc, kl, kq] = [{a.kc:g}, {a.kl:g}, {a.kq:g}] has no physical "
                                 "counterpart in Mitsuba (only [0, 0, kq] is an inverse square)")
        scale = 1.0 / a.kq
    else:
        scale = 1.0

    def colour(attr: str, factor: float = 1.0) -> dict:
        value = getattr(light, attr)
        if scene is None:
            return _rgb(np.asarray(value, dtype=float) * factor)
        return _colour(scene, "lights", index, attr, value, factor)

    if isinstance(light, PointLight):
        return {"type": "point", "position": [float(c) for c in light.position],
                "intensity": colour("intensity", scale)}
    if isinstance(light, DirectionalLight):
        return {"type": "directional", "direction": [float(c) for c in light.direction],
                "irradiance": colour("irradiance")}
    if isinstance(light, SpotLight):
        target = np.asarray(light.position) + np.asarray(light.direction)
        up = np.asarray(orthonormal_basis(light.direction)[0])
        to_world = mi.ScalarTransform4f().look_at(origin=[float(c) for c in light.position],
                                                  target=[float(c) for c in target], up=[float(c) for c in up])
        d = {"type": "spot", "to_world": to_world, "intensity": colour("intensity", scale)}
        if isinstance(light.profile, MitsubaProfile):
            d["cutoff_angle"] = float(light.profile.cutoff_angle)
            d["beam_width"] = float(light.profile.beam_width)
        else:
            assert isinstance(light.profile, CosineProfile)
            tex, cutoff = _spot_texture(mi, light.profile.exponent)
            d.update({"cutoff_angle": cutoff, "beam_width": cutoff, "texture": tex})
        return d
    if isinstance(light, AmbientLight):
        return {"type": "constant", "radiance": colour("irradiance", 1.0 / math.pi)}
    raise Untranslatable(f"light {light!r} has no Mitsuba counterpart")


def integrator(scene: Scene, moment: bool = False) -> dict:
    """Direct illumination only (``direct``; ``volpath`` with max_depth 2 when there is a medium)."""
    if isinstance(scene.fog, ExponentialFog):
        inner = {"type": "volpath", "max_depth": 2}
    else:
        inner = {"type": "direct"}
    return {"type": "moment", "nested": inner} if moment else inner




def _scene_extent(scene: Scene) -> tuple[np.ndarray, float]:
    pts = []
    for s in scene.shapes:
        if isinstance(s, Mesh):
            c, r = s.mesh.bounding_sphere
            pts += [np.asarray(c) - r, np.asarray(c) + r]
        elif isinstance(s, Rectangle):
            pts += list(s.corners())
        else:
            r = s.radius
            pts += [np.asarray(s.centre) - r, np.asarray(s.centre) + r]
    for c in scene.cameras:
        pts.append(np.asarray(c.origin))
    pts = np.asarray(pts) if pts else np.zeros((1, 3))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    return centre, float(np.linalg.norm(hi - lo)) + 1.0




def _base(mi: Any, scene: Scene, replace_bsdf: dict[str, Any] | None = None,
          lights: set[int] | None = None) -> dict:
    missing = mitsuba_counterpart_missing(scene)
    if missing:
        raise Untranslatable(missing)
    d: dict[str, Any] = {"type": "scene"}
    def wanted(k: int) -> bool:
        return lights is None or k in lights

    emitters = {light.shape: (k, light) for k, light in enumerate(scene.lights)
                if isinstance(light, AreaLight) and wanted(k)}
    for k, s in enumerate(scene.shapes):
        bsdf = (replace_bsdf or {}).get(s.name) or mitsuba_bsdf(mi, s.bsdf, scene, k)
        entry = _shape(mi, s, bsdf)
        if isinstance(entry, dict):
            if s.name in emitters:
                j, emitter = emitters[s.name]
                entry["emitter"] = {"type": "area", "radiance": _colour(scene, "lights", j, "radiance", emitter.radiance)}
        else:  # an in-memory mesh: BSDF and emitter are set through a dict wrapper
            if s.name in emitters:
                raise Untranslatable("area lights on meshes are not supported")
            entry = _mesh_with_bsdf(mi, s, bsdf)
        d[f"shape_{k}"] = entry
    for k, light in enumerate(scene.lights):
        if isinstance(light, AreaLight) or not wanted(k):
            continue
        d[f"light_{k}"] = _light(mi, light, scene, k)
    if isinstance(scene.fog, ExponentialFog):
        # The seed's fog attenuates the camera ray only (L = f(d) L_surface + ...), not the light's
        # path to the surface: the camera sits in an absorbing medium, and every surface hands the
        # reflected ray (and so its shadow rays) to a clear medium of zero density.
        centre, size = _scene_extent(scene)
        d["fog_medium"] = {"type": "homogeneous", "sigma_t": float(scene.fog.density), "albedo": 0.0}
        d["clear_medium"] = {"type": "homogeneous", "sigma_t": 0.0, "albedo": 0.0}
        for k, s in enumerate(scene.shapes):
            if not isinstance(d[f"shape_{k}"], dict):
                raise Untranslatable("exponential fog with meshes is not supported by the Mitsuba translation")
            d[f"shape_{k}"]["exterior"] = {"type": "ref", "id": "clear_medium"}
        d["fog_volume"] = {"type": "sphere", "center": [float(c) for c in centre], "radius": size,
                           "bsdf": {"type": "null"}, "interior": {"type": "ref", "id": "fog_medium"}}
    return d


def _mesh_with_bsdf(mi: Any, s: Mesh, bsdf: Any) -> Any:
    """Build the in-memory mesh with its BSDF set through Properties."""
    m = s.mesh
    with_normals = s.shading in ("phong", "gouraud")
    props = mi.Properties("mesh")
    if not isinstance(bsdf, dict):
        props["bsdf"] = bsdf
    else:
        props["bsdf"] = mi.load_dict(bsdf)
    obj = mi.Mesh(s.name, len(m.vertices), len(m.faces), props=props, has_vertex_normals=with_normals)
    import drjit as dr

    params = mi.traverse(obj)
    params["vertex_positions"] = dr.ravel(mi.Point3f(*[m.vertices[:, i].astype(np.float32) for i in range(3)]))
    params["faces"] = dr.ravel(mi.Vector3u(*[m.faces[:, i].astype(np.uint32) for i in range(3)]))
    if with_normals:
        params["vertex_normals"] = dr.ravel(mi.Normal3f(*[m.vertex_normals[:, i].astype(np.float32) for i in range(3)]))
    params.update()
    return obj


def _film_and_sampler(width: int, height: int, spp: int) -> dict:
    """The ``film`` and ``sampler`` of every sensor lightlab builds: a float32 RGB ``hdrfilm`` with a
    ``box`` filter (a pixel is the mean over its footprint) and ``spp`` independent samples."""
    return {"film": {"type": "hdrfilm", "width": int(width), "height": int(height), "rfilter": {"type": "box"},
                     "pixel_format": "rgb", "component_format": "float32"},
            "sampler": {"type": "independent", "sample_count": int(spp)}}


def _sensor(mi: Any, camera: Camera, spp: int, medium: bool) -> dict:
    to_world = mi.ScalarTransform4f().look_at(origin=[float(c) for c in camera.origin],
                                              target=[float(c) for c in camera.target],
                                              up=[float(c) for c in camera.up])
    d = {"type": "perspective", "fov": float(camera.fov), "fov_axis": "x", "to_world": to_world,
         "near_clip": 1e-4, "far_clip": 1e7,
         **_film_and_sampler(camera.width, camera.height, spp)}
    if medium:
        d["medium"] = {"type": "ref", "id": "fog_medium"}
    return d


def scene_dict(mi: Any, scene: Scene, camera: Camera, spp: int, moment: bool = True) -> dict:
    """The ``mi.load_dict`` dictionary rendering ``camera`` of ``scene`` at ``spp`` samples per pixel."""
    d = _base(mi, scene)
    d["integrator"] = integrator(scene, moment)
    d["sensor"] = _sensor(mi, camera, spp, isinstance(scene.fog, ExponentialFog))
    return d


def _probe_offset(scene: Scene, probe: Probe) -> float:
    """How far off the surface the radiancemeter sits: beyond Mitsuba's ray epsilon (hits closer
    than ~1e-4 m relative are ignored), within the probed shape, and well before anything else along
    the view direction."""
    s = scene.shape(probe.shape)
    size = s.radius if isinstance(s, (Disk, Sphere)) else min(s.size)
    p = np.asarray(probe.position, dtype=float)
    offset = min(max(1e-3 * (1.0 + float(np.linalg.norm(p))), 2e-4), 0.25 * size)
    o = p + np.asarray(probe.view) * 1e-9 * (1.0 + float(np.linalg.norm(p)))
    hit = Renderer(scene).intersect(o[None, :], np.asarray(probe.view, dtype=float)[None, :])
    if np.isfinite(hit.t[0]):
        offset = min(offset, 0.25 * float(hit.t[0]))
    return offset


def radiancemeter(origin: Any, direction: Any, spp: int) -> dict:
    """A ``radiancemeter`` sensor at ``origin`` looking along ``direction``: a 1x1 float32 RGB
    ``hdrfilm`` with a ``box`` filter and an ``independent`` sampler of ``spp`` samples (every
    radiancemeter lightlab builds: probes, the white furnace, the stability suite's meters).

    Examples
    --------
    >>> m = radiancemeter((0, 0, 0.5), np.array([0.0, 0.0, -1.0]), 4)
    >>> m["type"], m["origin"], m["direction"], m["sampler"]["sample_count"], m["film"]["width"]
    ('radiancemeter', [0.0, 0.0, 0.5], [0.0, 0.0, -1.0], 4, 1)
    """
    return {"type": "radiancemeter", "origin": [float(c) for c in origin],
            "direction": [float(c) for c in direction], **_film_and_sampler(1, 1, spp)}


def probe_scene_dict(mi: Any, scene: Scene, probe: Probe, spp: int, irradiance: bool,
                     lights: set[int] | None = None) -> dict:
    """A scene measuring one probe with a radiancemeter: L of the real surface, or (``irradiance``)
    L of a white diffuse stand-in, from which E = pi L. ``lights``: indices of the scene's lights
    to include (default all). Mitsuba picks one emitter at random per sample, so a probe under
    several delta lights is deterministic only when each light is measured on its own."""
    white = {"type": "uniform", "value": 1.0} if scene.is_spectral else 1.0
    replace = {probe.shape: {"type": "diffuse", "reflectance": white}} if irradiance else None
    d = _base(mi, scene, replace, lights)
    d["integrator"] = integrator(scene, moment=True)
    view = np.asarray(probe.view)
    origin = np.asarray(probe.position) + view * _probe_offset(scene, probe)
    d["sensor"] = radiancemeter(origin, -view, spp)
    return d


def face_scene_dict(mi: Any, scene: Scene, shape: Rectangle, resolution: int, spp: int) -> dict:
    """A scene measuring the mean irradiance over the rectangle ``shape``: the rectangle a white
    diffuse stand-in, seen straight on by an ``orthographic`` sensor whose film is exactly the
    rectangle (a square film of ``resolution``^2 pixels, the transform's scale giving the half
    sides), 0.1 m in front of it, with the ``box`` filter and the moment integrator: the image's
    mean is the mean of L = E / pi over the rectangle (Mitsuba's orthographic film maps [-1, 1]^2
    through ``to_world``)."""
    white = {"type": "uniform", "value": 1.0} if scene.is_spectral else 1.0
    d = _base(mi, scene, {shape.name: {"type": "diffuse", "reflectance": white}})
    d["integrator"] = integrator(scene, moment=True)
    n = np.asarray(shape.normal, float)
    u = np.asarray(shape.tangent, float)
    c = np.asarray(shape.centre, float)
    origin = c + 0.1 * n
    to_world = (mi.ScalarTransform4f().look_at(origin=[float(x) for x in origin], target=[float(x) for x in c],
                                               up=[float(x) for x in u])
                @ mi.ScalarTransform4f().scale([0.5 * float(shape.size[1]), 0.5 * float(shape.size[0]), 1.0]))
    d["sensor"] = {"type": "orthographic", "to_world": to_world, "near_clip": 1e-3, "far_clip": 1.0,
                   **_film_and_sampler(resolution, resolution, spp)}
    return d


def interreflection_scene(mi: Any, scene: Scene, reflectance: float, spp: int) -> tuple[Any, list[str]]:
    """The loaded scene measuring interreflected light in a closed room: every shape a diffuse
    surface of ``reflectance``, each rectangle carrying an ``irradiancemeter`` (the mean irradiance
    over it of the light arriving from other surfaces: sensor rays cannot hit a delta light, so a
    point light's direct light is not counted), with Mitsuba's ``path`` integrator to unbounded
    depth (Russian roulette from depth 5). Returns the scene and the rectangles' names in the
    order of the scene's sensors. The meters are loaded objects: Mitsuba's parser refuses
    identical sensor dictionaries on several shapes."""
    refl = {"type": "diffuse", "reflectance": {"type": "rgb", "value": float(reflectance)}}
    d = _base(mi, scene, {s.name: refl for s in scene.shapes})
    d["integrator"] = {"type": "path", "max_depth": -1}
    names = []
    for k, s in enumerate(scene.shapes):
        if isinstance(s, Rectangle) and isinstance(d[f"shape_{k}"], dict):
            d[f"shape_{k}"]["sensor"] = mi.load_dict({"type": "irradiancemeter", **_film_and_sampler(1, 1, spp)})
            names.append(s.name)
    return mi.load_dict(d), names


def translation_tolerance(scene: Scene) -> tuple[float, list[str]]:
    """Relative error the translation itself adds to deterministic quantities, and notes saying why
    (the baked cosine spot; 0 when the translation is exact up to float32)."""
    tol = 0.0
    notes = []
    for light in scene.lights:
        if isinstance(light, SpotLight) and isinstance(light.profile, CosineProfile):
            e = spot_texture_error(light.profile.exponent)
            tol = max(tol, e)
            notes.append(f"cosine spot (m = {light.profile.exponent:g}) baked into a {SPOT_TEXELS}^2 texture: "
                         f"bilinear lookup error up to {e:.1e} of the peak intensity")
    return tol, notes
