"""
Scene colours and photometry
============================

What the report's colour section and ``lightlab units`` show about a scene: the chromaticity of every
light and surface colour (with the sRGB gamut check), the photometric values of every light, the
seed's table of radiometric and photometric quantities, and the published colorimetric values
lightlab reproduces.

- Light colours: a spectrum's tristimulus values (relative convention: a flat spectrum of 1 has
  Y = 1); an RGB colour's through the sRGB matrix (colour-science's, IEC 61966-2-1).
- Surface colours: a reflectance spectrum R under D65, ``XYZ = int R S x dl / int S y dl`` (S the D65
  SPD), so a perfect white is the D65 white point, like RGB (1, 1, 1).
- Out-of-gamut colours are reported with their distance to the sRGB triangle, never clipped.
- A surface with a user BRDF has no reflectance colour (no ``kd``: its ``eval`` is the whole BRDF);
  :func:`colourless_surfaces` says so, where the colour items cannot.

- :func:`colour_items`, :func:`colourless_surfaces`, :func:`photometry_rows`, :func:`published_checks`,
  :func:`colour_document`, :func:`shape_area`, :data:`PUBLISHED`.

References
----------
- CIE 015:2018, *Colorimetry*, 4th ed. (tristimulus values of object colours, table 1.3 white points).
- CIE S 017/E:2020, ILV: International Lighting Vocabulary (photometric quantities and units).
- IEC 61966-2-1:1999, sRGB (primaries and D65 white point (0.3127, 0.3290)).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lightlab.physics import photometry
from lightlab.physics.brdfs.user import UserBRDF
from lightlab.physics.colour import (
    Spectrum,
    XYZ_to_xy,
    gamut_check,
    linear_sRGB_to_XYZ,
    spectrum_to_XYZ,
)
from lightlab.physics.colour import D65_XY
from lightlab.scene.schema import LIGHT_COLOUR_FIELDS, AreaLight, Disk, Rectangle, Scene, Sphere

__all__ = ["colour_items", "colourless_surfaces", "photometry_rows", "published_checks", "colour_document", "shape_area",
           "PUBLISHED"]



def _lights(scene: Scene):
    """(index, light, colour field, its spectrum or None) for every light with a colour. In a spectral
    scene a grey light is the flat spectrum of its value per nanometre (as both renderers take it), not
    RGB white."""
    for k, light in enumerate(scene.lights):
        attr = LIGHT_COLOUR_FIELDS.get(type(light))
        if attr is None:
            continue
        spectrum = scene.spectrum_of("lights", k, attr)
        if spectrum is None and scene.is_spectral:
            spectrum = Spectrum.constant(float(getattr(light, attr)[0]))
        yield k, light, attr, spectrum


def shape_area(shape: Any) -> float | None:
    """Area (m^2) of an emitting shape: rectangle w h, disk pi r^2, sphere 4 pi r^2; None otherwise.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> shape_area(Disk("d", make_brdf("lambert"), radius=2.0)) == 4.0 * math.pi
    True
    """
    if isinstance(shape, Rectangle):
        return float(shape.size[0] * shape.size[1])
    if isinstance(shape, Disk):
        return math.pi * shape.radius**2
    if isinstance(shape, Sphere):
        return 4.0 * math.pi * shape.radius**2
    return None


def _surface_XYZ(reflectance: Spectrum) -> np.ndarray:
    """Tristimulus values of a reflectance under D65, normalised so a perfect white has Y = 1."""
    d65 = Spectrum.illuminant("D65")
    wl = np.arange(360.0, 831.0, 1.0)
    product = Spectrum.from_samples(wl, reflectance(wl) * d65(wl))
    return spectrum_to_XYZ(product, absolute=True) / spectrum_to_XYZ(d65, absolute=True)[1]


def _item(scene: Scene, element: str, kind: str, value: Any, spectrum: Spectrum | None) -> dict:
    if spectrum is not None:
        XYZ = spectrum_to_XYZ(spectrum) if kind == "light" else _surface_XYZ(spectrum)
        label, source = spectrum.label, "spectrum"
    else:
        XYZ = linear_sRGB_to_XYZ(np.asarray(value, dtype=float))
        label, source = "RGB [" + ", ".join(f"{float(v):.4g}" for v in value) + "]", "rgb"
    check = gamut_check(XYZ)
    black = not np.any(XYZ)
    return {"scene": scene.name, "element": element, "kind": kind, "label": label, "source": source,
            "XYZ": [float(v) for v in XYZ], "xy": None if black else [float(v) for v in XYZ_to_xy(XYZ)],
            "inside_srgb": bool(check.inside), "distance_xy": float(check.distance_xy),
            "min_rgb": float(check.min_rgb), "rgb": [float(v) for v in check.rgb]}


def colour_items(scene: Scene) -> list[dict]:
    """One item per light colour and per surface colour (BRDF ``kd``; ``ks`` too when it is a spectrum).

    Black colours (an emitter's ``kd = 0``) are left out: they have no chromaticity. So are surfaces
    with a user BRDF, which have no ``kd`` (:func:`colourless_surfaces` lists them with the reason).
    """
    out = []
    for k, light, attr, spectrum in _lights(scene):
        value = getattr(light, attr)
        if not any(value) and (spectrum is None or not any(spectrum.values)):
            continue
        out.append(_item(scene, f"lights[{k}].{attr} ({light.kind})", "light", value, spectrum))
    for k, shape in enumerate(scene.shapes):
        if isinstance(shape.bsdf, UserBRDF):
            continue
        for attr in ("kd", "ks"):
            spectrum = scene.spectrum_of("shapes", k, attr)
            value = getattr(shape.bsdf, attr)
            if spectrum is None and (attr == "ks" or not any(value)):
                continue
            out.append(_item(scene, f"{shape.name}.{attr}", "surface", value, spectrum))
    return out


def colourless_surfaces(scene: Scene) -> list[dict]:
    """``{"scene", "why"}`` for each surface whose colour the colour section cannot show: a user BRDF
    has no ``kd`` (the shape of ``options.left_out`` entries, so the report's page lists them).

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> colourless_surfaces(load_scene("lambert_sphere"))
    []
    """
    return [{"scene": f"the colour of {scene.name}/{shape.name}",
             "why": f"shapes[{k}].bsdf is user BRDF {shape.bsdf.name}, which has no kd colour (its eval is the "
                    "whole BRDF, so there is no reflectance to place on the xy diagram)"}
            for k, shape in enumerate(scene.shapes) if isinstance(shape.bsdf, UserBRDF)]


def photometry_rows(scene: Scene) -> list[dict]:
    """The photometric table of every light: ``[{"scene", "light", "rows": [LightRow dicts]}]``."""
    out = []
    for k, light, _attr, spectrum in _lights(scene):
        area = shape_area(scene.shape(light.shape)) if isinstance(light, AreaLight) else None
        rows = photometry.light_table(light, spectrum, area_m2=area)
        label = f"lights[{k}] {light.kind}" + (f" on {light.shape}" if isinstance(light, AreaLight) else "")
        out.append({"scene": scene.name, "light": label, "rows": [r.to_dict() for r in rows]})
    return out


PUBLISHED: dict[str, tuple[float, ...]] = {
    "D65 xy": (0.3127, 0.3290),
    "A xy": (0.44757, 0.40745),
    "E xy": (1.0 / 3.0, 1.0 / 3.0),
    "700 nm xy": (0.73469, 0.26531),
    "1 W at 555 nm (lm)": (683.0,),
}
"""Published values (CIE 015:2018 table 1.3 for the white points; the CIE 1931 table at 700 nm;
K_m V(555 nm) for the lumen)."""


def _check(name: str, quantity: str, value: float, expected: float, tolerance: float, source: str) -> dict:
    """A published value as a check record (:class:`lightlab.checks.record.CheckRecord`'s fields)."""
    err = abs(value - expected) / abs(expected)
    passed = bool(err <= tolerance)
    return {"name": "colour", "status": "pass" if passed else "fail", "passed": passed,
            "metric": f"{name}: relative error of the {quantity}", "value": float(err), "tolerance": float(tolerance),
            "unit": "1", "renderer": "lightlab", "detail": f"lightlab {value:.6g}, published {expected:.6g}",
            "truth": source, "reason": None,
            "data": {"label": name, "quantity": quantity, "value": float(value), "expected": float(expected)}}


def published_checks() -> list[dict]:
    """The published colorimetric and photometric values lightlab reproduces, each with its tolerance.

    Tolerances: half a unit of the 4th decimal for the white points (relative); half a unit of the
    5th for the 700 nm locus point (a table value); the lumen exactly (K_m V(555 nm), V(555) = 1).
    """
    out = []
    # A is published to 5 decimals from the 5 nm table over 380-780 nm; lightlab integrates the 1 nm
    # table over 360-830 nm, which moves its 5th decimal by 1-2 units: it is held to 4 decimals
    for name, spectrum, digits in (("D65", Spectrum.illuminant("D65"), 4), ("A", Spectrum.illuminant("A"), 4),
                                   ("E", Spectrum.constant(1.0), 4)):
        xy = XYZ_to_xy(spectrum_to_XYZ(spectrum))
        ref = PUBLISHED[f"{name} xy"]
        for i, c in enumerate("xy"):
            tol = 0.5 * 10.0**-digits / ref[i]
            out.append(_check(f"{name} white point {c}", "chromaticity", xy[i], ref[i], tol,
                              "CIE 015:2018 table 1.3" if name != "E" else "equal-energy: x = y = 1/3"))
    line = Spectrum.monochromatic(700.0)
    xy = XYZ_to_xy(spectrum_to_XYZ(line))
    for i, c in enumerate("xy"):
        out.append(_check(f"700 nm line {c}", "chromaticity", xy[i], PUBLISHED["700 nm xy"][i],
                          0.5e-5 / PUBLISHED["700 nm xy"][i], "CIE 1931 2 degree table at 700 nm"))
    out.append(_check("700 nm outside sRGB", "gamut (1 = outside)", 0.0 if gamut_check(spectrum_to_XYZ(line)).inside else 1.0,
                      1.0, 0.0, "sRGB primaries (IEC 61966-2-1): red at (0.64, 0.33)"))
    lm = photometry.luminous(Spectrum.monochromatic(555.0, 1.0))
    out.append(_check("1 W at 555 nm", "luminous flux (lm)", lm, 683.0, 1e-12, "CIE: K_m = 683 lm/W, V(555) = 1"))
    return out


def colour_document(scenes: list[Scene], published: bool = True) -> dict:
    """``results.json``'s ``"colour"`` part for the scenes of a run."""
    items: list[dict] = []
    rows: list[dict] = []
    for scene in scenes:
        items += colour_items(scene)
        rows += photometry_rows(scene)
    quantities = [{"radiometric": q.radiometric, "symbol": q.symbol, "unit": q.unit, "photometric": q.photometric,
                   "photometric_symbol": q.photometric_symbol, "photometric_unit": q.photometric_unit}
                  for q in photometry.QUANTITIES]
    return {"observer": "CIE 1931 2 degree", "white_point_xy": [float(v) for v in D65_XY], "items": items,
            "photometry": rows, "quantities": quantities, "checks": published_checks() if published else [],
            "K_m": photometry.K_m, "K_D65": photometry.K_D65}
