"""
Probe checks
============

The laws of delta lights at the scene's probes, and the probes against Mitsuba:

- ``inverse_square``, ``cosine_law``, ``attenuation``, ``falloff``: lightlab's and Mitsuba's
  irradiance E at each probe against the textbook formula written here (:func:`probe_closed_form`:
  I f(angle) cos(theta) / d^2, or / (kc + kl d + kq d^2) for the lecture's attenuation;
  E_perp cos(theta) for directional lights; E_amb for ambient), and for ``inverse_square`` the
  fitted slope of log E against log d along the probes facing a point light (-2).
- ``probes``: lightlab's E and L against Mitsuba's radiancemeters
  (:func:`lightlab.checks.validation.compare_probes`).

The spot profiles are those of :mod:`lightlab.physics.lights`' definitions, written again here from their
formulas (cos^m of the angle to the axis; Mitsuba's ramp: 1 up to beam_width, linear in angle to 0
at cutoff_angle), not called.

- :func:`probe_closed_form`, :func:`check_inverse_square`, :func:`check_cosine_law`,
  :func:`check_attenuation`, :func:`check_falloff`, :func:`check_probes_against_mitsuba`;
  :data:`PROBE_RTOL`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord
from lightlab.checks.statistics import fit_slope
from lightlab.checks.compare import DETERMINISTIC_RTOL
from lightlab.checks.validation import compare_probes
from lightlab.mitsuba_bridge.translate import translation_tolerance
from lightlab.physics.lights import AmbientLight, CosineProfile, DirectionalLight, MitsubaProfile, PointLight, SpotLight
from lightlab.scene.checks import mitsuba_counterpart_missing
from lightlab.scene.schema import Scene

__all__ = ["probe_closed_form", "check_inverse_square", "check_cosine_law", "check_attenuation", "check_falloff",
           "check_probes_against_mitsuba", "PROBE_RTOL"]

PROBE_RTOL = 1e-12
"""lightlab's probes against the closed forms: float64 evaluation of the same formula (rounding
only; measured below 3e-16 on the shipped scenes)."""
SLOPE_FLOOR = 1e-9
"""Smallest tolerance of lightlab's fitted slope (its probes are exact: the standard error is ~1e-15)."""
MITSUBA_SLOPE_FLOOR = 1e-5
"""Smallest tolerance of Mitsuba's fitted slope (float32 radiancemeters: ~3e-7 relative per probe)."""


def _spot_factor(light: SpotLight, to_point: np.ndarray) -> float:
    d = to_point / np.linalg.norm(to_point)
    axis = np.asarray(light.direction, float)
    theta = math.atan2(float(np.linalg.norm(np.cross(d, axis))), float(np.dot(d, axis)))
    prof = light.profile
    if isinstance(prof, CosineProfile):
        return math.cos(theta) ** prof.exponent if math.cos(theta) > 0 else 0.0
    assert isinstance(prof, MitsubaProfile)
    b, c = math.radians(prof.beam_width), math.radians(prof.cutoff_angle)
    if theta <= b:
        return 1.0
    if theta >= c:
        return 0.0
    return (c - theta) / (c - b)


def probe_closed_form(scene: Scene, position: Any, normal: Any) -> np.ndarray | None:
    """Irradiance (W/m^2, RGB) at a point from the scene's delta and ambient lights by the textbook
    formulas, assuming nothing occludes. None when the scene has area lights (see ``area_light``).

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> s = load_scene("inverse_square")
    >>> p = s.probes[0]
    >>> E = probe_closed_form(s, p.position, p.normal)
    >>> bool(E[1] > 0)
    True
    """
    if scene.area_lights:
        return None
    x = np.asarray(position, dtype=float)
    n = np.asarray(normal, dtype=float)
    E = np.zeros(3)
    for light in scene.lights:
        if isinstance(light, AmbientLight):
            E += np.asarray(light.irradiance)
        elif isinstance(light, DirectionalLight):
            E += np.asarray(light.irradiance) * max(-float(np.dot(light.direction, n)), 0.0)
        elif isinstance(light, (PointLight, SpotLight)):
            to = x - np.asarray(light.position)
            d = float(np.linalg.norm(to))
            cos = max(-float(np.dot(to, n)) / d, 0.0)
            a = light.attenuation
            denom = d * d if a is None else a.kc + a.kl * d + a.kq * d * d
            f = 1.0 if isinstance(light, PointLight) else _spot_factor(light, to)
            E += np.asarray(light.intensity) * f * cos / denom
    return E


def _mitsuba_unavailable(run: SceneRun, name: str) -> CheckRecord | None:
    """The Mitsuba record when Mitsuba cannot be used here; None when it can."""
    if not run.with_mitsuba:
        return CheckRecord.not_evaluated(name, run.mitsuba_reason, renderer="mitsuba")
    return None


def _probe_law(run: SceneRun, name: str) -> list[CheckRecord]:
    scene = run.scene
    if scene.area_lights:
        return [CheckRecord.not_evaluated(name, "the scene has area lights: their probes are judged by the "
                                          "area_light check")]
    ours = run.probes
    missing = mitsuba_counterpart_missing(scene)
    mitsuba = None
    out: list[CheckRecord] = []
    if missing is None:
        unavailable = _mitsuba_unavailable(run, name)
        if unavailable is None:
            by_name = {m["name"]: m for m in run.mitsuba_probes[0]}
            mitsuba = [by_name[p.name] for p in ours]
            extra, why = translation_tolerance(scene)
            scene_scale = max((float(np.max(np.abs(m["E"]))) for m in mitsuba), default=0.0)
    rows = []
    worst = worst_mi = worst_ratio = 0.0
    for k, p in enumerate(ours):
        expected = probe_closed_form(scene, p.position, p.normal)
        scale = max(float(np.max(np.abs(expected))), 1e-300)
        err = float(np.max(np.abs(p.E - expected)) / scale)
        worst = max(worst, err)
        row = {"name": p.name, "position": list(p.position), "E_closed_form": float(expected[1]),
               "E_lightlab": float(p.E[1]), "rel_error_lightlab": err}
        if mitsuba is not None:
            mE = np.asarray(mitsuba[k]["E"])
            e_mi = float(np.max(np.abs(mE - expected)) / scale)
            worst_mi = max(worst_mi, e_mi)
            # each probe to its own relative tolerance, plus the translation's own error (a baked spot
            # profile) as slack on the scene's light level (as lightlab.checks.compare.compare_probe)
            bound = DETERMINISTIC_RTOL * scale + 2 * extra * scene_scale
            worst_ratio = max(worst_ratio, float(np.max(np.abs(mE - expected))) / bound)
            row |= {"E_mitsuba": float(mE[1]), "rel_error_mitsuba": e_mi}
        rows.append(row)
    if not rows:
        return [CheckRecord.not_evaluated(name, "the scene has no probes")]
    note = f"; no Mitsuba counterpart: {missing}" if missing else ""
    out.append(CheckRecord.judge(name, worst, PROBE_RTOL, metric="max relative error of E vs closed form", unit="1",
                                 detail=f"{len(rows)} probes{note}", data={"probes": rows}))
    if missing is None:
        if mitsuba is None:
            out.append(_mitsuba_unavailable(run, name))
        else:
            detail = "; ".join(why + ([f"tolerance {DETERMINISTIC_RTOL:g} of each probe + {2 * extra:.1e} of the "
                                       "brightest"] if extra else [])) or "float32 radiancemeters"
            out.append(CheckRecord.judge(name, worst_ratio, 1.0, metric="worst error of E vs closed form / allowed error",
                                         unit="ratio", renderer="mitsuba",
                                         detail=f"max relative error {worst_mi:.2e}; " + detail))
    if name == "inverse_square":
        slopes = _slopes(run, mitsuba)
        if not slopes:
            out[0] = dataclasses.replace(out[0], detail=out[0].detail + "; no slope fit (fewer than three probes "
                                         "face an unattenuated point light)")
        out += slopes
    return out


def _facing(scene: Scene, probes: list, values: list[np.ndarray]) -> tuple[list[float], list[float]]:
    """Distances and E (green) of the probes facing the scene's first unattenuated point light."""
    points = [lt for lt in scene.lights if isinstance(lt, PointLight) and lt.attenuation is None]
    if not points:
        return [], []
    src = np.asarray(points[0].position)
    d, E = [], []
    for p, value in zip(probes, values):
        to = np.asarray(p.position) - src
        dist = float(np.linalg.norm(to))
        if abs(-float(np.dot(to, p.normal)) / dist - 1.0) < 1e-9 and value[1] > 0:
            d.append(dist)
            E.append(float(value[1]))
    return d, E


def _slopes(run: SceneRun, mitsuba: list[dict] | None) -> list[CheckRecord]:
    """The fitted slope of log E against log d: -2 within three standard errors (or the floor)."""
    out = []
    d, E = _facing(run.scene, run.probes, [p.E for p in run.probes])
    if len(d) < 3:  # the per-probe record judges the law at every probe; the fit needs a row of them
        return []
    slope, se = fit_slope(np.asarray(d), np.asarray(E))
    tol = max(3 * se, SLOPE_FLOOR)
    out.append(CheckRecord.judge("inverse_square", abs(slope + 2.0), tol, metric="|fitted slope of log E vs log d + 2|",
                                 unit="1", detail=f"slope {slope:.12f}; {len(d)} probes facing the light; standard "
                                 f"error {se:.1e}", data={"d": d, "E": E, "slope": slope, "slope_se": se}))
    if mitsuba is not None:
        dm, Em = _facing(run.scene, run.probes, [np.asarray(m["E"]) for m in mitsuba])
        if len(dm) >= 3:
            slope_m, se_m = fit_slope(np.asarray(dm), np.asarray(Em))
            tol = max(3 * se_m, MITSUBA_SLOPE_FLOOR)
            out.append(CheckRecord.judge("inverse_square", abs(slope_m + 2.0), tol,
                                         metric="|fitted slope of log E vs log d + 2|", unit="1", renderer="mitsuba",
                                         detail=f"slope {slope_m:.7f}; standard error {se_m:.1e}",
                                         data={"d": dm, "E": Em, "slope": slope_m, "slope_se": se_m}))
    return out


def check_inverse_square(run: SceneRun) -> list[CheckRecord]:
    """E = I cos(theta) / d^2 at every probe, and the slope of log E against log d."""
    return _probe_law(run, "inverse_square")


def check_cosine_law(run: SceneRun) -> list[CheckRecord]:
    """E = E_perp cos(theta) at every probe (directional and point lights)."""
    return _probe_law(run, "cosine_law")


def check_attenuation(run: SceneRun) -> list[CheckRecord]:
    """The lecture's attenuation I cos(theta) / (kc + kl d + kq d^2) at every probe."""
    return _probe_law(run, "attenuation")


def check_falloff(run: SceneRun) -> list[CheckRecord]:
    """The spot's profile at every probe."""
    return _probe_law(run, "falloff")


def check_probes_against_mitsuba(run: SceneRun) -> list[CheckRecord]:
    """lightlab's E and L at every probe against Mitsuba's radiancemeters: the worst error over what
    the comparison allows (<= 1 passes)."""
    unavailable = _mitsuba_unavailable(run, "probes")
    if unavailable is not None:
        return [unavailable]

    mitsuba, meta, status = run.mitsuba_probes
    comparable = run.comparable[0]
    comparisons, why = compare_probes(comparable, run.probes, mitsuba)
    worst = max(comparisons, key=lambda p: p.ratio)
    return [CheckRecord.judge("probes", worst.ratio, 1.0, passed=all(p.passed for p in comparisons),
                              metric="worst probe error / allowed error (E and L vs Mitsuba)", unit="ratio",
                              renderer="lightlab vs mitsuba",
                              detail=f"{worst.name} {worst.quantity}: relative error {worst.rel_error:.2e}; "
                                     f"{worst.method}; reference {status}" + ("; " + "; ".join(why) if why else ""),
                              data={"comparisons": [c.to_dict() for c in comparisons], "reference": status,
                                    "reference_spp": int(meta.get("spp", 0))})]
