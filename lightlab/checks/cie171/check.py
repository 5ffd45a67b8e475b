"""
The cie171 check
================

A scene that names a CIE 171:2006 case (``[cie171] case = "5.3"``) and declares ``checks =
["cie171"]`` is judged point by point against three values: the exact value (the case's closed
form, :mod:`lightlab.checks.cie171.exact`), the standard's printed value (its table, typed in with
the table number: :mod:`lightlab.checks.cie171.cases`) and the standard's tolerance (5 % per point,
:data:`~lightlab.checks.cie171.cases.STANDARD_TOLERANCE`).

First the scene must state the case's configuration: its light (type, position, photometric value,
the emitter's corners) and a probe at each of the standard's points, by letter, on the right
surface; a scene that does not is an ``error`` record naming the difference (its comparison with
the standard's tables would mean nothing).

Records (renderer "lightlab", then "mitsuba"):

- lightlab against the exact values: max relative error, :data:`LIGHTLAB_RTOL` (float64 evaluations
  of closed forms on both sides); not evaluated where lightlab's renderer integrates the case by a
  fixed rule with no error bound (an area lamp shadowed by a shape other than a rectangle, with
  the reason: the case is then judged through Mitsuba alone, lightlab's values shown);
- lightlab against the published table: max relative deviation, the standard's 5 %;
- Mitsuba against the exact values: delta lights are deterministic (relative tolerance
  :data:`~lightlab.checks.compare.DETERMINISTIC_RTOL`, plus the baked cosine spot's own error), area
  lights are z-tested with the cached reference's per-sample variance, Sidak-corrected over the
  points (:func:`lightlab.checks.compare.compare_probe`);
- Mitsuba against the published table: the standard's 5 %;
- case 5.4 adds the flux balance: lightlab's received flux (Gauss-Legendre, :data:`FLUX_ORDER`
  nodes per axis on each face, over lightlab's probe irradiance there) against the emitted flux to
  :data:`FLUX_RTOL`, and Mitsuba's (each face's mean irradiance through an orthographic sensor
  covering it) by z-test.

A case without a printed table (5.2 isotropic, 5.4) has no published records: the page says why.
``data["rows"]`` is the per-point table (exact, published, lightlab, Mitsuba and its standard
error, the deviations, and the flag where a printed value lies further from the exact one than its
printed precision explains).

- :func:`check_cie171`, :func:`configuration_mismatch`; :data:`LIGHTLAB_RTOL`, :data:`FLUX_RTOL`,
  :data:`FLUX_ORDER`, :data:`TRUTH`.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import numpy as np

from lightlab.checks.cie171.cases import (CASES, LEFT_OUT, STANDARD_TOLERANCE, Case, face_flux_fraction,
                                          printed_precision)
from lightlab.checks.compare import SIGNIFICANCE, compare_probe, sidak_alpha, z_critical
from lightlab.checks.statistics import t_critical
from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord
from lightlab.mitsuba_bridge.render import render_face_flux, render_interreflection
from lightlab.mitsuba_bridge.translate import translation_tolerance
from lightlab.physics.colour import rgb_to_xyz
from lightlab.physics.lights import CosineProfile, PointLight, SpotLight
from lightlab.physics.photometry import luminous_from_rgb
from lightlab.render.renderer import Renderer
from lightlab.scene.checks import CIE171_CASES, mitsuba_counterpart_missing
from lightlab.scene.schema import AreaLight, Probe, Rectangle, Scene

if set(CASES) != set(CIE171_CASES):  # the loader's list and the cases defined here must be the same
    raise ImportError(f"CIE 171 cases the loader accepts but nothing defines, or the reverse: "
                      f"{sorted(set(CASES) ^ set(CIE171_CASES))}")

__all__ = ["check_cie171", "configuration_mismatch", "LIGHTLAB_RTOL", "FLUX_RTOL", "FLUX_ORDER", "TRUTH"]

TRUTH = ("the case's closed form, written in lightlab.checks.cie171.exact (the inverse-square and cosine laws; Siegel & "
         "Howell's corner-rectangle configuration factors; the solid angle of a rectangle), and the standard's printed "
         "table (lightlab.checks.cie171.cases)")

LIGHTLAB_RTOL = 1e-12
"""lightlab's values against the exact ones: both sides are float64 evaluations of closed forms
(lightlab's point laws and Lambert's polygon formula; the check's corner factors), so only rounding
separates them (measured at most 2e-15 on the shipped cases)."""

FLUX_ORDER = 24
"""Gauss-Legendre nodes per axis of lightlab's flux integral over each face of case 5.4. The
illuminance of a point source 1.5 m or more from a face of half-width at most 2 m is analytic in a Bernstein
ellipse of parameter at least 2 around each axis, so the rule's error is below 2^(-2 x 24) = 4e-15
relative (the check states the change from half the order as well)."""

FLUX_RTOL = 1e-9
"""lightlab's received flux against the emitted flux (the issue's bound; the quadrature and
rounding leave about 1e-15)."""

_SAME = 1e-9
"""Relative tolerance of the configuration comparison (positions, normals, photometric values)."""

MITSUBA_RAY_EPSILON = 1500.0 * 2.0 ** -24
"""Mitsuba's ``math::RayEpsilon<float>``: a shadow ray leaves a surface point p from
p + (1 + max|p|) RayEpsilon n (``Interaction::offset_p``), so its shadows are those of a point that
far off the surface (the geometric factor is still p's). For a case with shadows
(``Case.exact_seen_from``) the check judges Mitsuba against the exact value with the shadows seen from
there (:func:`_offset_point`): at 5.7's J, on the box's shadow line, 0.00198 % of rho E instead of 0.
A float32 variant's epsilon (the llvm and scalar RGB variants lightlab uses)."""

FACE_RESOLUTION, FACE_SPP = 64, 16
"""Mitsuba's orthographic measurement of a face (cases 5.4 and 5.8): pixels per side and samples per pixel."""

SWEEP_BATCHES, SWEEP_SPP = 16, 8192
"""Mitsuba's measurement of case 5.8's interreflected light: independent batches per face and
samples per batch (about 4e-4 relative standard error at rho = 0.5, 1.2e-3 at 0.95; about 10 s for
the 12 reflectances on 2 cores)."""

_WHITE = luminous_from_rgb((1.0, 1.0, 1.0))
"""The photometric value of RGB white (1, 1, 1): lm, cd, lx or cd/m^2 per W, W/sr, W/m^2 or W/(m^2 sr)."""
_LUMINOUS_PER_Y = _WHITE / float(rgb_to_xyz(np.ones(3))[1])
"""The photometric value per unit of CIE Y (Mitsuba's variances are in XYZ)."""


# ---- the scene states the case ------------------------------------------------------------------
def _near(a: Any, b: Any, scale: float = 1.0) -> bool:
    return float(np.max(np.abs(np.subtract(a, b)))) <= _SAME * max(scale, 1.0)


def _light_mismatch(scene: Scene, case: Case) -> str | None:
    want = case.light
    if len(scene.lights) != 1:
        return f"the case has one light, the scene has {len(scene.lights)}"
    light = scene.lights[0]
    kind = want["type"]
    colour = np.asarray(getattr(light, "intensity", getattr(light, "radiance", (1.0, 1.0, 1.0))), float)
    if not np.all(colour == colour[0]):
        return f"the case's source is white (grey RGB), not {colour.tolist()}"
    if kind in ("point", "spot-cosine-1"):
        if kind == "point" and not (isinstance(light, PointLight) and light.attenuation is None):
            return "the light must be an unattenuated point light"
        if kind == "spot-cosine-1":
            if not (isinstance(light, SpotLight) and isinstance(light.profile, CosineProfile)
                    and light.profile.exponent == 1.0 and light.attenuation is None):
                return "the light must be a cosine spot with exponent 1 (the Lambertian point source)"
            if not _near(light.direction, want["direction"]):
                return f"the spot must point along {list(want['direction'])}, not {list(light.direction)}"
        if not _near(light.position, want["position"]):
            return f"the source must be at {list(want['position'])} m, not {list(light.position)}"
        cd = luminous_from_rgb(light.intensity)
        if abs(cd - want["cd"]) > _SAME * want["cd"]:
            return f"the source's luminous intensity must be {want['cd']:.10g} cd, not {cd:.10g}"
        return None
    if not isinstance(light, AreaLight):
        return "the light must be an area light"
    shape = scene.shape(light.shape)
    if not isinstance(shape, Rectangle):
        return "the emitter must be a rectangle"
    corners = shape.corners()
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    if kind == "area":
        x1, x2, y1, y2 = want["corners"]
        expect_lo, expect_hi = (x1, y1, want["z"]), (x2, y2, want["z"])
    else:  # a wall y = const: x and z
        x1, x2, z1, z2 = want["corners"]
        expect_lo, expect_hi = (x1, want["y"], z1), (x2, want["y"], z2)
    if not (_near(lo, expect_lo) and _near(hi, expect_hi)):
        return (f"the emitter must span {list(expect_lo)} to {list(expect_hi)} m, not {lo.tolist()} to "
                f"{hi.tolist()}")
    if not _near(shape.normal, want["normal"]):
        return f"the emitter must face {list(want['normal'])}, not {list(shape.normal)}"
    L = luminous_from_rgb(light.radiance)
    if not L > 0:
        return "the emitter's luminance must be positive"
    if "cd_m2" in want:
        if abs(L - want["cd_m2"]) > _SAME * want["cd_m2"]:
            return f"the emitter's luminance must be {want['cd_m2']:g} cd/m^2, not {L:.10g}"
    return None


def configuration_mismatch(scene: Scene, case: Case) -> str | None:
    """How ``scene`` differs from ``case``'s configuration (light, points, 5.4's faces), or None.

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> configuration_mismatch(load_scene("cie171_5_3_area"), CASES["5.3"]) is None
    True
    """
    why = _light_mismatch(scene, case)
    if why:
        return why
    probes = {p.name: p for p in scene.probes}
    names = [p.name for p in case.points]
    if set(probes) != set(names):
        return f"the probes must be the standard's points {', '.join(names)} (the scene has {', '.join(probes)})"
    for pt in case.points:
        pr = probes[pt.name]
        if not _near(pr.position, pt.position):
            return f"point {pt.name} lies at {list(pt.position)} m, the scene's probe at {list(pr.position)}"
        if not _near(pr.normal, pt.normal):
            return f"point {pt.name}'s receiver faces {list(pt.normal)}, the scene's probe {list(pr.normal)}"
    if case.sweep is not None:  # the interreflection's room: nothing but its faces reflects light
        extra = sorted({s.name for s in scene.shapes} - {f["name"] for f in case.faces})
        if extra:
            return f"the closed room holds nothing but its faces ({', '.join(f['name'] for f in case.faces)}); " \
                   f"the scene adds {', '.join(extra)}"
    for face in case.faces:
        try:
            s = scene.shape(face["name"])
        except KeyError:
            return f"the room needs a face named {face['name']!r}"
        if not (isinstance(s, Rectangle) and _near(s.centre, face["centre"]) and _near(s.normal, face["normal"])
                and _near(s.size, face["size"])):
            return f"face {face['name']!r} must be the {face['size'][0]:g} m x {face['size'][1]:g} m rectangle at " \
                   f"{list(face['centre'])} facing {list(face['normal'])}"
    return None


# ---- values in the case's unit ------------------------------------------------------------------
def _unit_factor(scene: Scene, case: Case) -> float:
    """lx per unit of the case: 1 for lx; for "%" the reflector's exitance rho E = pi L over 100."""
    if case.unit == "lx":
        return 1.0
    (light,) = scene.lights
    return math.pi * luminous_from_rgb(light.radiance) / 100.0


ZERO = 1e-12
"""An exact value within this fraction of the case's largest is a zero (5.7's J and K: the box hides
the whole wall; a rounding error may land one a few 1e-17 above 0): deviations from it are
differences, not ratios."""


def _deviation(value: float, exact: float, scale: float = 1.0) -> dict:
    """A value's deviation from the exact one: relative, or (the exact value a zero of the case whose
    largest value is ``scale``, :data:`ZERO`) the difference in the case's unit.

    >>> _deviation(101.0, 100.0), _deviation(0.5, 0.0), _deviation(0.5, 1e-17, 10.0)
    ({'relative': 0.01}, {'difference': 0.5}, {'difference': 0.5})
    """
    if abs(exact) <= ZERO * abs(scale):
        return {"difference": value - exact}
    return {"relative": (value - exact) / exact}


def _capped(x: float | None) -> float | None:
    """A figure for the results document: infinities capped at the largest float (a z over a zero
    standard error), None for None (results.json holds no inf or NaN).

    >>> _capped(float("inf")), _capped(-1.5), _capped(None)
    (1.7976931348623157e+308, -1.5, None)
    """
    if x is None:
        return None
    return max(-sys.float_info.max, min(sys.float_info.max, float(x)))


def _rel(value: float, reference: float, scale: float) -> float:
    """|value - reference| relative to the reference (to the case's largest value where it is a zero, :data:`ZERO`)."""
    return abs(value - reference) / (abs(reference) if abs(reference) > ZERO * scale else scale)


def _fixed_rule(run: SceneRun) -> str | None:
    """Why lightlab's probes of this scene carry no error bound, or None: some point's area lamp
    was integrated by the renderer's fixed rule (a shadowing shape it has no exact integral for;
    the renderer counts how it integrated the probes, :attr:`Renderer.probe_emitter_points`)."""
    if not run.subject.area_lights:
        return None
    _ = run.probes  # the run's probes (rendered once) leave the renderer's counts
    fixed = (run.renderer.probe_emitter_points or {}).get("fixed", 0)
    if not fixed:
        return None
    return (f"lightlab integrated {fixed} of the points' lamp integrals by its fixed Gauss rule with shadow rays (a "
            "shape shadows the lamp that lightlab has no exact integral for), which carries no error bound: the case "
            "is judged through Mitsuba alone, lightlab's values shown")


# ---- case 5.4: the flux balance ---------------------------------------------------------------------
def _gauss_probes(face: dict, order: int) -> tuple[list[Probe], np.ndarray]:
    """Probes at the Gauss-Legendre nodes of a face, and their weights times the face's area (m^2)."""
    x, w = np.polynomial.legendre.leggauss(order)
    n = np.asarray(face["normal"], float)
    axes = [i for i in range(3) if n[i] == 0.0]
    a, b = face["size"]
    c = np.asarray(face["centre"], float)
    probes, weights = [], []
    for i in range(order):
        for j in range(order):
            p = c.copy()
            p[axes[0]] += 0.5 * a * x[i]
            p[axes[1]] += 0.5 * b * x[j]
            probes.append(Probe(f"{face['name']}#{i}.{j}", tuple(float(v) for v in p), tuple(n), face["name"], tuple(n)))
            weights.append(0.25 * a * b * w[i] * w[j])
    return probes, np.asarray(weights)


def _lightlab_flux(run: SceneRun, case: Case, order: int) -> dict[str, float]:
    """lightlab's received flux (lm) on each face: its probe illuminance integrated by Gauss-Legendre."""
    out = {}
    for face in case.faces:
        probes, weights = _gauss_probes(face, order)
        measured = Renderer(dataclasses.replace(run.subject, probes=tuple(probes))).probes()
        if run.probe_fault is not None:  # a planted fault of lightlab's probes reaches its flux too
            measured = run.probe_fault(measured)
        out[face["name"]] = float(np.dot(weights, [luminous_from_rgb(p.E) for p in measured]))
    return out


def _flux_records(run: SceneRun, case: Case, emitted: float) -> tuple[list[CheckRecord], list[dict]]:
    hi = _lightlab_flux(run, case, FLUX_ORDER)
    lo = _lightlab_flux(run, case, FLUX_ORDER // 2)
    total = sum(hi.values())
    change = abs(total - sum(lo.values())) / emitted
    source = case.light["position"]
    rows = [{"face": f["name"], "exact_lm": face_flux_fraction(f, source) * emitted, "lightlab_lm": hi[f["name"]]}
            for f in case.faces]
    err = abs(total / emitted - 1.0)
    face_err, face_at = max((abs(r["lightlab_lm"] / r["exact_lm"] - 1.0), r["face"]) for r in rows)
    records = [CheckRecord.judge(
        "cie171", max(err, face_err), FLUX_RTOL,
        metric="|received flux / emitted flux - 1|, and each face's against its share (lightlab)", unit="1",
        detail=(f"received {total:.10g} lm of {emitted:.10g} lm over {len(rows)} faces (relative {err:.1e}); worst face "
                f"{face_at.replace('_', ' ')}, {face_err:.1e} from its solid angle's share; Gauss-Legendre "
                f"{FLUX_ORDER}^2 nodes per face (change from {FLUX_ORDER // 2}^2: {change:.1e})"),
        data={"kind": "flux", "received_lm": total, "emitted_lm": emitted, "quadrature_change": change,
              "worst_face_error": face_err})]
    if not run.with_mitsuba:
        records.append(CheckRecord.not_evaluated("cie171", run.mitsuba_reason, renderer="mitsuba"))
        return records, rows
    total_mi = var_mi = 0.0
    zs = []
    for seed, (row, face) in enumerate(zip(rows, case.faces)):
        flux, var = render_face_flux(run.comparable[0], face["name"], FACE_RESOLUTION, FACE_SPP, seed=seed,
                                     variant=run.variant)
        row["mitsuba_lm"] = luminous_from_rgb(flux)
        row["mitsuba_sd_lm"] = _LUMINOUS_PER_Y * math.sqrt(var)
        total_mi += row["mitsuba_lm"]
        var_mi += row["mitsuba_sd_lm"] ** 2
        diff = row["mitsuba_lm"] - row["exact_lm"]
        zf = diff / row["mitsuba_sd_lm"] if row["mitsuba_sd_lm"] > 0 else (0.0 if diff == 0 else math.inf)
        zs.append((zf, row["face"].replace("_", " ")))
    sd = math.sqrt(var_mi)
    z = (total_mi - emitted) / sd if sd > 0 else (0.0 if total_mi == emitted else math.inf)
    n_tests = len(rows) + 1  # each face against its share, and the total against the emitted flux
    z_crit = z_critical(sidak_alpha(SIGNIFICANCE, n_tests))
    worst_z, worst_at = max([(abs(zf), at) for zf, at in zs] + [(abs(z), "the total")])
    records.append(CheckRecord.judge(
        "cie171", worst_z / z_crit, 1.0,
        metric="worst |z| of Mitsuba's received flux (the total and each face) vs the exact / z critical",
        unit="ratio", renderer="mitsuba",
        detail=(f"received {total_mi:.8g} lm of {emitted:.8g} lm (relative {total_mi / emitted - 1:+.1e}, standard "
                f"error {sd / emitted:.1e}, z {z:+.2f}); worst |z| {worst_z:.2f} at {worst_at} (z critical {z_crit:.2f}: "
                f"Sidak over {n_tests} at {SIGNIFICANCE:g}); each face by an orthographic sensor covering it, "
                f"{FACE_RESOLUTION}^2 pixels x {FACE_SPP} spp"),
        data={"kind": "flux", "received_lm": total_mi, "emitted_lm": emitted, "sd_lm": sd, "z": _capped(z)}))
    return records, rows


# ---- the check ------------------------------------------------------------------------------------------
def check_cie171(run: SceneRun) -> list[CheckRecord]:
    """The scene's CIE 171 case: lightlab and Mitsuba against the exact values and the published table."""
    scene = run.scene
    case = CASES[scene.cie171]
    why = configuration_mismatch(scene, case)
    if why:
        return [CheckRecord.error("cie171", f"the scene does not state CIE 171 case {case.id}: {why}")]
    factor = _unit_factor(scene, case)
    ours = {p.name: p for p in run.probes}
    pub = case.published
    rows = []
    exacts = {pt.name: case.exact(pt) for pt in case.points}
    scale = max(abs(v) for v in exacts.values())
    for pt in case.points:
        exact = exacts[pt.name]
        ll = luminous_from_rgb(ours[pt.name].E) / factor
        row = {"point": pt.name, "position": list(pt.position), "exact": exact, "lightlab": ll,
               "dev_lightlab": _deviation(ll, exact, scale)}
        if pub is not None:
            p = pub.values[pt.name]
            row |= {"published": p, "dev_published": _deviation(p, exact, scale),
                    "decimals": pub.places(pt.name),
                    "flagged": abs(p - exact) > printed_precision(pub.places(pt.name)) * (1 + 1e-9)}
        rows.append(row)
    out: list[CheckRecord] = []
    meta = {"case": case.id, "order": list(CASES).index(case.id), "clause": case.clause, "title": case.title, "unit": case.unit,
            "configuration": case.configuration, "interreflection": case.interreflection,
            "tolerance_standard": STANDARD_TOLERANCE,
            "published": None if pub is None else {"table": pub.table, "source": pub.source, "note": pub.note,
                                                    "decimals": sorted({pub.places(p.name) for p in case.points})},
            "published_missing": case.published_missing,
            "left_out": [{"case": k, "reason": v} for k, v in LEFT_OUT.items()]}
    err = max(_rel(r["lightlab"], r["exact"], scale) for r in rows)
    worst = max(rows, key=lambda r: _rel(r["lightlab"], r["exact"], scale))["point"]
    fixed = _fixed_rule(run)
    if fixed:
        out.append(CheckRecord.not_evaluated("cie171", fixed, metric="lightlab vs the exact values and the table",
                                             data={"kind": "exact", "max_rel_error": err}))
    else:
        out.append(CheckRecord.judge("cie171", err, LIGHTLAB_RTOL, metric="max relative error vs the exact values",
                                     unit="1", detail=f"{len(rows)} points of case {case.id}, worst at {worst}",
                                     data={"kind": "exact"}))
        if pub is not None:
            out.append(_published_record(rows, "lightlab", scale, pub.table))
    mitsuba = _mitsuba_records(run, case, rows, factor, scale)
    out += mitsuba
    if case.faces:
        emitted = 4.0 * math.pi * luminous_from_rgb(scene.lights[0].intensity)
        flux, faces = _flux_records(run, case, emitted)
        out += flux
        meta["faces"] = faces
    if case.sweep is not None:
        records, sweep_rows = _sweep_records(run, case)
        out += records
        meta["sweep"] = {"parameter": case.sweep.parameter, "unit": case.sweep.unit, "table": case.sweep.table,
                         "source": case.sweep.source, "rows": sweep_rows}
    meta["rows"] = rows
    first = out[0]
    out[0] = dataclasses.replace(first, data={**first.data, **meta})
    return out


def _sweep_records(run: SceneRun, case: Case) -> tuple[list[CheckRecord], list[dict]]:
    """Case 5.8: Mitsuba's average interreflected illuminance at each of the table's reflectances
    against the exact value (z-test, Sidak over the reflectances) and against the printed one."""
    sw = case.sweep
    rows = []
    top = max(sw.exact(v) for v in sw.values)
    for k, (rho, printed) in enumerate(zip(sw.values, sw.printed)):
        exact = sw.exact(rho)
        p = float(printed)
        rows.append({"reflectance": rho, "exact": exact, "published": p, "printed": printed,
                     "dev_published": _deviation(p, exact, top),
                     "flagged": abs(p - exact) > sw.precision(k) * (1 + 1e-9)})
    if not run.with_mitsuba:
        return [CheckRecord.not_evaluated("cie171", run.mitsuba_reason, renderer="mitsuba",
                                          metric="Mitsuba's interreflected illuminance vs the exact values")], rows
    area = sum(f["size"][0] * f["size"][1] for f in case.faces)
    weights = {f["name"]: f["size"][0] * f["size"][1] / area for f in case.faces}
    tested = [r for r in rows if r["exact"] > 0]  # rho = 0: no interreflection, judged exactly (Mitsuba's must be 0)
    alpha = sidak_alpha(SIGNIFICANCE, len(tested))
    worst = (-1.0, None, 0.0, 1.0)  # (|z| / critical, reflectance, |z|, critical)
    worst_pub = (0.0, None)
    for k, r in enumerate(rows):
        faces = render_interreflection(run.comparable[0], r["reflectance"], SWEEP_BATCHES, SWEEP_SPP, seed=100000 * k,
                                       variant=run.variant)
        mean = _WHITE * sum(weights[n] * m for n, (m, _) in faces.items())
        parts = [(_WHITE * weights[n] * e) ** 2 for n, (_, e) in faces.items()]
        sd = math.sqrt(sum(parts))
        # Welch-Satterthwaite: the degrees of freedom of the weighted sum of the faces' batch-mean variances
        dof = (sum(parts) ** 2 / sum(v * v / (SWEEP_BATCHES - 1) for v in parts)) if sd > 0 else math.inf
        if sd > 0:
            z = (mean - r["exact"]) / sd
            crit = t_critical(alpha, dof)
        else:
            z, crit = (0.0 if mean == r["exact"] else math.inf), 1.0
        r |= {"mitsuba": mean, "mitsuba_sd": sd, "z_mitsuba": _capped(z), "dof": None if math.isinf(dof) else dof,
              "t_critical": crit if sd > 0 else None, "dev_mitsuba": _deviation(mean, r["exact"], top)}
        if abs(z) / crit > worst[0]:
            worst = (abs(z) / crit, r["reflectance"], abs(z), crit)
        if r["exact"] > 0:
            worst_pub = max(worst_pub, (abs(mean - r["published"]) / r["published"], r["reflectance"]),
                            key=lambda t: t[0])
    records = [
        CheckRecord.judge(
            "cie171", worst[0], 1.0, metric="worst |z| of Mitsuba's interreflected illuminance vs the exact "
            "/ t critical", unit="ratio", renderer="mitsuba",
            detail=(f"worst at reflectance {worst[1]:g}: |z| {worst[2]:.2f}, Student's t critical {worst[3]:.2f} (Sidak "
                    f"over {len(tested)} reflectances at {SIGNIFICANCE:g}, the degrees of freedom of the faces' batch "
                    f"means by Welch-Satterthwaite; reflectance 0 exactly); path tracing to unbounded depth, "
                    f"{SWEEP_BATCHES} batches of {SWEEP_SPP} samples per face, the error from the batches' spread"),
            data={"kind": "sweep", "t_critical": worst[3]}),
        CheckRecord.judge(
            "cie171", worst_pub[0], STANDARD_TOLERANCE, metric=f"max relative deviation from {sw.table}", unit="1",
            renderer="mitsuba", detail=(f"worst at reflectance {worst_pub[1]:g}; the standard accepts "
                                        f"{STANDARD_TOLERANCE:.0%} per value"),
            data={"kind": "published"})]
    return records, rows


def _published_record(rows: list[dict], renderer: str, scale: float, table: str) -> CheckRecord:
    devs = [(_rel(r[renderer], r["published"], scale), r["point"]) for r in rows if r.get(renderer) is not None]
    worst, at = max(devs)
    return CheckRecord.judge("cie171", worst, STANDARD_TOLERANCE, metric=f"max relative deviation from {table}",
                             unit="1", renderer=renderer,
                             detail=f"worst at {at}; the standard accepts {STANDARD_TOLERANCE:.0%} per point",
                             data={"kind": "published"})


def _offset_point(pt: Any) -> Any:
    """The standard's point as Mitsuba's shadow rays see it: lifted off its surface along the normal
    by (1 + max|p|) :data:`MITSUBA_RAY_EPSILON`."""
    lift = (1.0 + max(abs(c) for c in pt.position)) * MITSUBA_RAY_EPSILON
    return dataclasses.replace(pt, position=tuple(c + lift * n for c, n in zip(pt.position, pt.normal)))


def _mitsuba_records(run: SceneRun, case: Case, rows: list[dict], factor: float, scale: float) -> list[CheckRecord]:
    if not run.with_mitsuba:
        return [CheckRecord.not_evaluated("cie171", run.mitsuba_reason, renderer="mitsuba")]
    missing = mitsuba_counterpart_missing(run.scene)
    if missing is not None:
        return [CheckRecord.not_evaluated("cie171", f"no Mitsuba counterpart: {missing}", renderer="mitsuba")]
    probes, meta, status = run.mitsuba_probes
    by_name = {m["name"]: m for m in probes}
    extra, why = translation_tolerance(run.comparable[0])
    scene_scale = max(float(np.max(np.abs(by_name[r["point"]]["E"]))) for r in rows)
    comparisons = []
    points = {pt.name: pt for pt in case.points}
    for r in rows:
        m = by_name[r["point"]]
        deterministic = bool(m.get("deterministic", not run.scene.area_lights))
        pt = points[r["point"]]
        lifted = case.exact_seen_from(pt, _offset_point(pt)) if case.exact_seen_from else r["exact"]
        if lifted != r["exact"]:
            r["exact_lifted"] = lifted
        truth = lifted  # what Mitsuba computes: p's geometric factor, the shadows seen from its ray origin
        exact_rgb = np.full(3, truth * factor / _WHITE)
        c = compare_probe(r["point"], "E", exact_rgb, np.asarray(m["E"], float), np.asarray(m["E_var_xyz"], float),
                          int(m["spp"]), deterministic, n_tests=len(rows), extra_rtol=2 * extra,
                          scene_scale=scene_scale)
        comparisons.append(c)
        r["mitsuba"] = luminous_from_rgb(m["E"]) / factor
        r["mitsuba_sd"] = (0.0 if deterministic else
                           _LUMINOUS_PER_Y * math.sqrt(float(m["E_var_xyz"][1]) / int(m["spp"])) / factor)
        r["dev_mitsuba"] = _deviation(r["mitsuba"], r["exact"], scale)
        r["z_mitsuba"] = _capped(c.z)
    worst = max(comparisons, key=lambda c: c.ratio)
    method = worst.method + ("; " + "; ".join(why) if why else "")
    out = [CheckRecord.judge("cie171", worst.ratio, 1.0, passed=all(c.passed for c in comparisons),
                             metric="worst error of Mitsuba vs the exact values / allowed error", unit="ratio",
                             renderer="mitsuba",
                             detail=(f"worst at {worst.name}: relative error {worst.rel_error:.1e}; {method}; "
                                     f"{int(meta.get('spp', 0))} spp, reference {status}"),
                             data={"kind": "exact", "reference": status})]
    if case.published is not None:
        out.append(_published_record(rows, "mitsuba", scale, case.published.table))
    return out
