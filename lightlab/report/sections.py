"""
Sections of the report
======================

What each section of the page shows, read from the results document alone (schema:
:mod:`lightlab.results`): plain dictionaries for the template, with the plots already drawn as SVG
(:mod:`lightlab.report.plots`). A section function returns None when no scene has its data, and
the page leaves that section out.

- :func:`summary` pass/fail per scene and check, failures first; counts; analytic-only scenes.
- :func:`laws` inverse-square falloff, cosine law, radiance invariance, other probe checks.
- :func:`energy` albedo curves, the seed's normalisation against the exact one, max albedo,
  verdicts, white furnace.
- :func:`shading_models` error against tessellation per shading model.
- :func:`error_vs_time` error against run time (present only when a scene has the data).
- :func:`stability` the extreme-case suite (present only when the document has it).
- :func:`colour` chromaticity diagram of the run's light and surface colours, sRGB gamut flags,
  photometry per light, the radiometric/photometric quantities, published-value checks (present
  only when the document has ``colour``); :func:`spectral_info` the badge text of spectral scenes.
- :func:`environment` versions, variant, LLVM, CPU, threads, phases, units of work, options.
- :func:`fmt` the page's number format; :func:`as_float`.

Image comparisons need the artefacts as well as the document: :mod:`lightlab.report.page`.
"""

from __future__ import annotations

import math
import re
from typing import Any

from lightlab.numbers import SIGNIFICANT, significant
from lightlab.report import plots

__all__ = ["sensitivity", "summary", "laws", "energy", "shading_models", "error_vs_time", "stability", "colour", "environment", "fmt",
           "as_float", "fmt_level", "largest", "param_label", "SIGNIFICANT", "scene_notes", "spectral_info", "THRESHOLDS"]

THRESHOLDS = (1e-2, 1e-3, 1e-4)
"""Error levels at which the error-against-time section compares the renderers."""

_NON_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan, "Infinity": math.inf, "-Infinity": -math.inf,
               "NaN": math.nan}


def as_float(x: Any) -> float | None:
    """A number of the document as a float (``"inf"`` strings of :func:`lightlab.results.jsonable`
    too); None for None, booleans and anything else.

    Examples
    --------
    >>> as_float(2), as_float("inf"), as_float(None), as_float("abc")
    (2.0, inf, None, None)
    """
    if isinstance(x, bool) or x is None:
        return None
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, str) and x in _NON_FINITE:
        return _NON_FINITE[x]
    return None


def fmt(x: Any, digits: int = SIGNIFICANT) -> str:
    """The page's one number format (:func:`lightlab.numbers.significant`): :data:`SIGNIFICANT` significant digits (trailing zeros kept,
    so that a column reads at one precision), scientific below 1e-3 and from 1e5 up (``1.23e-4``),
    integers and exactly whole floats below 1e5 as they are, None as a dash; a value capped at the largest float64 or float32 (within
    a relative 1e-7: lightlab writes no inf) as capped. A figure whose interest lies in its distance
    from a round value (a slope of -2, an albedo of 1) is shown by that distance, not by more digits.

    Examples
    --------
    >>> [fmt(v) for v in (None, 3, 0.0, 1.23456, 2.5e-12, -2.0, -2.0000000000000004, 1e308, "nan", True, [0.5, 1])]
    ['—', '3', '0', '1.23', '2.50e-12', '-2', '-2.00', '1.00e308', 'NaN', 'yes', '[0.500, 1]']
    >>> fmt(0.001), fmt(0.00099949), fmt(0.0009996), fmt(4938.05), fmt(99999.5), fmt(-1.99999999871)
    ('0.00100', '9.99e-4', '0.00100', '4940', '1.00e5', '-2.00')
    >>> fmt(1.7976931348623157e308), fmt(-3.4028234663852886e38)
    ('> 1.8e308 (capped)', '< −3.4e38 (capped at float32 max)')
    """
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(fmt(v, digits) for v in x) + "]"
    if isinstance(x, int):
        return str(x)
    v = as_float(x)
    if v is None:
        return str(x)
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    for cap, text in ((1.7976931348623157e308, "1.8e308 (capped)"), (3.4028234663852886e38, "3.4e38 (capped at float32 max)")):
        if abs(abs(v) - cap) <= 1e-7 * cap:
            return f"> {text}" if v > 0 else f"< −{text}"
    return significant(v, digits)


def fmt_level(x: Any) -> str:
    """An error level or threshold as it is named, not measured: ``1e-4``.

    >>> fmt_level(1e-4), fmt_level(0.01), fmt_level(2.5e-3), fmt_level(None)
    ('1e-4', '1e-2', '2.5e-3', '—')
    """
    v = as_float(x)
    if v is None or not math.isfinite(v) or v == 0:
        return fmt(x)
    mantissa, exponent = f"{v:e}".split("e")
    return f"{float(mantissa):g}e{int(exponent)}"


def _scalar(a: Any) -> float | None:
    """An albedo value (a number, or an RGB list: its largest channel)."""
    if isinstance(a, (list, tuple)):
        vals = [as_float(v) for v in a]
        vals = [v for v in vals if v is not None]
        return max(vals) if vals else None
    return as_float(a)


def largest(x: Any) -> float | None:
    """The largest number in a number or a (nested) list of numbers; None when there is none.

    Examples
    --------
    >>> largest([1e-9, [3e-9, 2e-9]]), largest(None)
    (3e-09, None)
    """
    if isinstance(x, (list, tuple)):
        vals = [v for v in (largest(y) for y in x) if v is not None]
        return max(vals) if vals else None
    return as_float(x)


def _checks(doc: dict, name: str) -> list[tuple[dict, dict]]:
    return [(s, c) for s in doc.get("scenes", []) for c in s.get("checks", []) if c.get("name") == name]


def spectral_info(scene: dict) -> dict | None:
    """What the badge of a spectral scene says (``scene["spectral"]`` true): its wavelength nodes,
    step, Mitsuba variant and note, and all of it as one line; None for an RGB scene.

    Examples
    --------
    >>> spectral_info({"spectral": True, "spectral_info": {"nodes": 95, "step_nm": 5.0,
    ...                "mitsuba_variant": "llvm_ad_spectral", "note": "no upsampling"}})["text"]
    '95 wavelength nodes, 5 nm step, Mitsuba llvm_ad_spectral; no upsampling'
    >>> spectral_info({"spectral": False}), spectral_info({})
    (None, None)
    """
    if scene.get("spectral") is not True:
        return None
    info = scene.get("spectral_info") if isinstance(scene.get("spectral_info"), dict) else {}
    parts = []
    if info.get("image_method"):
        parts.append(f"images by {info['image_method']}")
    if info.get("nodes") is not None:
        parts.append(f"{fmt(info['nodes'])} wavelength nodes" + (" for probes" if info.get("image_method") else ""))
    if as_float(info.get("step_nm")) is not None:
        parts.append(f"{as_float(info['step_nm']):g} nm step")
    if info.get("mitsuba_variant"):
        parts.append(f"Mitsuba {info['mitsuba_variant']}")
    text = ", ".join(parts) or "spectral rendering"
    if info.get("note"):
        text += f"; {info['note']}"
    return {"nodes": info.get("nodes"), "step_nm": info.get("step_nm"), "mitsuba_variant": info.get("mitsuba_variant"),
            "note": info.get("note"), "text": text}


def scene_notes(scene: dict) -> dict:
    """The analytic-only reason, the notes and the spectral badge (:func:`spectral_info`) of a
    scene, for the notes shown beside its figures."""
    return {"name": scene.get("name", "?"), "analytic_only": scene.get("analytic_only"),
            "notes": list(scene.get("notes") or []), "spectral": spectral_info(scene)}


_STATUS_LABELS = {"pass": "pass", "fail": "fail", "not_evaluated": "n/e", "error": "error"}


def _status(c: dict) -> str:
    """The page's badge of a record's status (pass, fail, n/e: not evaluated, error)."""
    return _STATUS_LABELS.get(str(c.get("status")), "error")


def summary(doc: dict) -> dict:
    """Every check of every scene, failures first, with the headline numbers; the scenes, failing
    first; the counts (the document's one summary, :func:`lightlab.checks.summary.summarise`); the
    analytic-only scenes and their reasons."""
    rows = []
    scenes = []
    order = {"fail": 0, "error": 0, "n/e": 1, "pass": 2}
    for si, s in enumerate(doc.get("scenes", [])):
        checks = s.get("checks", [])
        n_bad = sum(1 for c in checks if _status(c) != "pass")
        for ci, c in enumerate(checks):
            st = _status(c)
            rows.append({"scene": s.get("name", "?"), "check": c.get("name", "?"), "status": st,
                         "metric": c.get("metric", ""), "value": c.get("value"), "tolerance": c.get("tolerance"),
                         "unit": c.get("unit", ""), "renderer": c.get("renderer", ""),
                         "detail": c.get("reason") or c.get("detail", "") if st in ("n/e", "error") else c.get("detail", ""),
                         "truth": c.get("truth", ""), "expected": None, "order": (order[st], si, ci)})
        scenes.append({"name": s.get("name", "?"), "description": s.get("description", ""),
                       "status": "fail" if n_bad else ("pass" if checks else "n/e"),
                       "passed": len(checks) - n_bad, "failed": n_bad, "checks": len(checks),
                       "analytic_only": s.get("analytic_only"), "notes": list(s.get("notes") or []),
                       "spectral": spectral_info(s), "images": len(s.get("images") or []),
                       "timings": s.get("timings") or {}, "order": (0 if n_bad else 1, si)})
    for ci, c in enumerate((doc.get("colour") or {}).get("checks") or []):
        # the published colour values count as checks too (failures first, like every other)
        st = _status(c)
        rows.append({"scene": "(colour)", "check": "published value", "status": st,
                     "metric": c.get("metric", ""), "value": c.get("value"), "tolerance": c.get("tolerance"),
                     "unit": "relative", "renderer": "lightlab", "detail": f"{c.get('detail', '')}; {c.get('truth', '')}",
                     "truth": c.get("truth", ""), "expected": None, "order": (order[st], 10**6, ci)})
    for ci, c in enumerate(doc.get("brdf_checks") or []):
        # the verdicts on the BRDFs named with --brdf count as checks too
        st = _status(c)
        rows.append({"scene": "(--brdf)", "check": c.get("name", "?"), "status": st,
                     "metric": c.get("metric", ""), "value": c.get("value"), "tolerance": c.get("tolerance"),
                     "unit": c.get("unit", ""), "renderer": c.get("renderer", "lightlab"), "detail": c.get("detail", ""),
                     "truth": c.get("truth", ""), "expected": None, "order": (order[st], 2 * 10**6, ci)})
    rows.sort(key=lambda r: r["order"])
    scenes.sort(key=lambda r: r["order"])
    one = doc.get("summary") or {}
    counted = {"passed": one.get("passed", 0), "failed": one.get("failed", 0) + one.get("error", 0),
               "not_evaluated": one.get("not_evaluated", 0), "error": one.get("error", 0),
               "checks": one.get("checks", len(rows)), "verdict": one.get("verdict", "fail"),
               "analytic_only": sum(1 for s in scenes if s["analytic_only"])}
    left_out = [r for r in (doc.get("options") or {}).get("left_out") or [] if isinstance(r, dict)]
    return {"checks": rows, "scenes": scenes, "counts": counted, "document_summary": one,
            "left_out": [{"scene": r.get("scene", "?"), "why": r.get("why", "")} for r in left_out],
            "analytic_only": [s for s in scenes if s["analytic_only"]],
            "failed_scenes": sum(1 for s in scenes if s["status"] == "fail"),
            "failed_colour": sum(1 for r in rows if r["scene"] == "(colour)" and r["status"] != "pass")}


def _match_probe(rows: list[dict], E: float) -> dict | None:
    """The probe row whose lightlab E is ``E`` (the slope fit's points are lightlab's probes)."""
    best, err = None, math.inf
    for r in rows:
        e = as_float(r.get("E_lightlab"))
        if e is None:
            continue
        rel = abs(e - E) / max(abs(E), 1e-300)
        if rel < err:
            best, err = r, rel
    return best if err <= 1e-9 else None


def _inverse_square(scene: dict) -> dict | None:
    checks = [c for c in scene.get("checks", []) if c.get("name") == "inverse_square"]
    slopes = [c for c in checks if isinstance(c.get("data"), dict) and "d" in c["data"] and "E" in c["data"]]
    if not slopes:
        return None
    ll = next((c for c in slopes if c.get("renderer") == "lightlab"), slopes[0])
    mi = next((c for c in slopes if c.get("renderer") == "mitsuba"), None)
    rows = next((c["data"]["probes"] for c in checks if isinstance(c.get("data"), dict) and c["data"].get("probes")), [])
    d = [float(v) for v in ll["data"]["d"]]
    E = [float(v) for v in ll["data"]["E"]]
    matched = [(di, _match_probe(rows, Ei)) for di, Ei in zip(d, E)]
    matched = [(di, r) for di, r in matched if r is not None]
    intensity = None
    if matched:
        products = sorted(float(r["E_closed_form"]) * di * di for di, r in matched if r.get("E_closed_form") is not None)
        intensity = products[len(products) // 2] if products else None
    mi_pts = None
    if mi is not None:
        mi_pts = ([float(v) for v in mi["data"]["d"]], [float(v) for v in mi["data"]["E"]])
    elif matched and all(r.get("E_mitsuba") is not None for _, r in matched):
        mi_pts = ([di for di, _ in matched], [float(r["E_mitsuba"]) for _, r in matched])
    name = scene.get("name", "?")
    out = {
        "scene": scene_notes(scene),
        "plot": plots.falloff((d, E), mi_pts, intensity, f"{name}: E against d"),
        "residual_plot": None,
        "lightlab": {"slope": ll["data"].get("slope", ll.get("value")), "se": ll["data"].get("slope_se"),
                     "tolerance": ll.get("tolerance"), "passed": ll.get("passed"), "n": len(d)},
        "mitsuba": None if mi is None else {"slope": mi["data"].get("slope", mi.get("value")), "se": mi["data"].get("slope_se"),
                                            "tolerance": mi.get("tolerance"), "passed": mi.get("passed"),
                                            "n": len(mi["data"]["d"])},
        "intensity": intensity,
        "probes": [{"d": di, "name": r.get("name"), "E_closed_form": r.get("E_closed_form"), "E_lightlab": r.get("E_lightlab"),
                    "E_mitsuba": r.get("E_mitsuba"), "rel_error_lightlab": r.get("rel_error_lightlab"),
                    "rel_error_mitsuba": r.get("rel_error_mitsuba")} for di, r in sorted(matched, key=lambda t: t[0])],
    }
    if matched:
        series = {"lightlab": [as_float(r.get("rel_error_lightlab")) for _, r in matched]}
        if any(r.get("rel_error_mitsuba") is not None for _, r in matched):
            series["Mitsuba"] = [as_float(r.get("rel_error_mitsuba")) for _, r in matched]
        out["residual_plot"] = plots.residuals([di for di, _ in matched], series, "distance d (m)",
                                               f"{name}: |E − E_closed| / E_closed", logx=True)
    return out


_THETA = re.compile(r"(?:theta|θ|tilt|angle)[_ =:]*(-?\d+(?:\.\d+)?)", re.I)


def _probe_check_pairs(scene: dict, name: str) -> list[tuple[dict, dict | None]]:
    """(lightlab check with data.probes, the Mitsuba check of the same name or None)."""
    checks = [c for c in scene.get("checks", []) if c.get("name") == name]
    mis = [c for c in checks if c.get("renderer") == "mitsuba"]
    out = []
    for c in checks:
        data = c.get("data")
        if isinstance(data, dict) and data.get("probes"):
            out.append((c, mis[0] if mis else None))
    return out


def _headline(c: dict | None) -> dict | None:
    if c is None:
        return None
    return {"renderer": c.get("renderer"), "metric": c.get("metric"), "value": c.get("value"),
            "tolerance": c.get("tolerance"), "passed": c.get("passed"), "detail": c.get("detail", "")}


def _generic_probes(scene: dict, check: dict, mi_check: dict | None, title: str) -> dict:
    rows = check["data"]["probes"]
    series = {"lightlab": [as_float(r.get("rel_error_lightlab")) for r in rows]}
    if any(r.get("rel_error_mitsuba") is not None for r in rows):
        series["Mitsuba"] = [as_float(r.get("rel_error_mitsuba")) for r in rows]
    return {"scene": scene_notes(scene), "check": check.get("name"), "theta": None,
            "plot": None,
            "residual_plot": plots.residuals([r.get("name", str(k)) for k, r in enumerate(rows)], series, "probe",
                                             f"{scene.get('name', '?')}: {check.get('name')}, relative error per probe",
                                             categorical=True),
            "lightlab": _headline(check), "mitsuba": _headline(mi_check), "probes": rows}


def _cosine(scene: dict, check: dict, mi_check: dict | None) -> dict:
    rows = check["data"]["probes"]
    pts = []
    for r in rows:
        m = _THETA.search(str(r.get("name", "")))
        cf = as_float(r.get("E_closed_form"))
        if m is None or cf is None:
            continue
        theta = float(m.group(1))
        c = math.cos(math.radians(theta))
        if not 0 <= theta < 90 or c <= 0 or cf <= 0:
            continue
        perp = cf / c  # E_perp of this probe: the closed form over cos(theta)
        pts.append((theta, r, perp))
    if len(pts) < 2:
        return _generic_probes(scene, check, mi_check, "cosine law")
    pts.sort(key=lambda t: t[0])
    theta = [t for t, _, _ in pts]
    ll = [float(r["E_lightlab"]) / p for _, r, p in pts]
    has_mi = all(r.get("E_mitsuba") is not None for _, r, _ in pts)
    mi = [float(r["E_mitsuba"]) / p for _, r, p in pts] if has_mi else None
    name = scene.get("name", "?")
    series = {"lightlab": [as_float(r.get("rel_error_lightlab")) for _, r, _ in pts]}
    if has_mi:
        series["Mitsuba"] = [as_float(r.get("rel_error_mitsuba")) for _, r, _ in pts]
    return {"scene": scene_notes(scene), "check": check.get("name"), "theta": theta,
            "plot": plots.cosine_law(theta, ll, mi, f"{name}: E / E⊥ against θ"),
            "residual_plot": plots.residuals(theta, series, "incidence angle θ (degrees)",
                                             f"{name}: |E − E_closed| / E_closed"),
            "lightlab": _headline(check), "mitsuba": _headline(mi_check),
            "probes": [dict(r, theta=t, E_perp=p) for t, r, p in pts]}


_DIST = re.compile(r"(?:^|[^a-z])d\s*=\s*([0-9]*\.?[0-9]+(?:[eE][+-]?\d+)?)")


def _radiance(scene: dict, check: dict) -> dict:
    means = check["data"]["mean_radiance"]
    cams = list(means)
    vals = [float(as_float(means[k]) or 0.0) for k in cams]
    dists = []
    for k in cams:
        m = _DIST.search(str(k))
        dists.append(float(m.group(1)) if m else None)
    logx = all(d is not None and d > 0 for d in dists) and len(set(dists)) == len(dists)
    name = scene.get("name", "?")
    ref = vals[0] if vals else 0.0
    rows = [{"camera": k, "distance": d, "mean": v, "rel": (v - ref) / ref if ref else None}
            for k, d, v in zip(cams, dists, vals)]
    return {"scene": scene_notes(scene), "plot": plots.radiance_invariance(dists if logx else cams, vals, logx,
                                                                            "camera distance (m)" if logx else "camera",
                                                                            f"{name}: radiance against viewing distance"),
            "headline": _headline(check), "rows": rows}


def laws(doc: dict) -> dict | None:
    """Inverse-square falloff (E against d, slope, residuals), the cosine law (E / E_perp against
    theta), radiance invariance with distance, and the other probe checks (attenuation, falloff)."""
    inverse, cosine, radiance, other = [], [], [], []
    for s in doc.get("scenes", []):
        inv = _inverse_square(s)
        if inv:
            inverse.append(inv)
        for c, mi in _probe_check_pairs(s, "cosine_law"):
            cosine.append(_cosine(s, c, mi))
        for c in s.get("checks", []):
            if c.get("name") == "radiance_invariance" and isinstance(c.get("data"), dict) and c["data"].get("mean_radiance"):
                radiance.append(_radiance(s, c))
        for name in ("attenuation", "falloff"):
            for c, mi in _probe_check_pairs(s, name):
                other.append(_generic_probes(s, c, mi, name))
    if not (inverse or cosine or radiance or other):
        return None
    return {"inverse_square": inverse, "cosine_law": cosine, "radiance_invariance": radiance, "other": other,
            "zero_floor": plots.ZERO_FLOOR}


# --- energy --------------------------------------------------------------------------------------

_PARAM_SYMBOL = {"exponent": "m", "alpha": "α"}
_SPECULAR_DEFAULTS = {"kd": 0.0, "ks": 1.0}
"""Defaults of the specular BRDFs (left out of the labels; the section says so)."""


def param_label(params: dict) -> str:
    """m = 8 / α = 0.1 / kd = 1 ... (the parameters that set the lobe, first).

    Examples
    --------
    >>> param_label({"exponent": 1e4, "kd": 0, "ks": 1}), param_label({"alpha": 0.1, "ks": 0.5})
    ('m = 1e4', 'α = 0.1, ks = 0.5')
    >>> param_label({"kd": 1.0, "ks": 0.0})
    'kd = 1, ks = 0'
    """
    if not params:
        return "default parameters"
    lobe = any(k in params for k in _PARAM_SYMBOL)
    keys = sorted((k for k in params if not (lobe and _SPECULAR_DEFAULTS.get(k, object()) == params[k])),
                  key=lambda k: (k not in _PARAM_SYMBOL, k))
    return ", ".join(f"{_PARAM_SYMBOL.get(k, k)} = {_short(params[k])}" for k in keys)


def _short(v: Any) -> str:
    """A parameter value: ``%g``, large powers of ten as ``1e4``.

    Examples
    --------
    >>> _short(8.0), _short(1e6), _short(0.001), _short("x")
    ('8', '1e6', '0.001', 'x')
    """
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    if v >= 1e4 and math.isfinite(v):
        e = math.log10(v)
        if abs(e - round(e)) < 1e-12:
            return f"1e{round(e)}"
    return f"{v:g}"


def _param_value(params: dict) -> float:
    for k in ("exponent", "alpha"):
        v = as_float(params.get(k))
        if v is not None:
            return v
    return 0.0


def _gains(entry: dict) -> bool:
    verdict = str(entry.get("verdict", "")).lower()
    if "gain" in verdict:
        return True
    if "conserv" in verdict and "not" not in verdict:
        return False
    excess = _scalar(entry.get("excess"))
    return excess is not None and excess > 0


def _used_by(users: Any) -> str:
    """Which scenes' surfaces use an energy row's BRDF (a report of given scenes analyses their own):
    ``floor (my_lamp), sphere (my_lamp)``; empty for the built-in table.

    >>> _used_by([{"scene": "lamp", "surface": "floor"}, "other"]), _used_by(None)
    ('floor (lamp), other', '')
    """
    out = []
    for u in users or []:
        if isinstance(u, dict):
            out.append(f"{u.get('surface', '?')} ({u.get('scene', '?')})" if u.get("surface") else str(u.get("scene", "?")))
        else:
            out.append(str(u))
    return ", ".join(out)


def _seed_closed_form(m: float) -> float:
    """Normal-incidence albedo of the seed's (m+8)/(8 pi) Blinn-Phong, ks = 1 (see
    :mod:`lightlab.physics.brdfs.blinn_phong`)."""
    return (m + 8) * (2 ** (-m / 2) + m) / ((m + 2) * (m + 4))


def energy(doc: dict) -> dict | None:
    """Albedo against incidence per BRDF family, the seed's normalisation against the exact one,
    max albedo against exponent, the verdict table (gaining rows flagged), white-furnace results."""
    entries = [e for e in doc.get("energy") or [] if isinstance(e, dict)]
    furnace = _white_furnace(doc, entries)
    if not entries and not furnace:
        return None
    families: dict[str, list[dict]] = {}
    for e in entries:
        families.setdefault(str(e.get("brdf", "?")), []).append(e)
    family_plots = []
    for name, es in families.items():
        lines = []
        for e in sorted(es, key=lambda e: _param_value(e.get("params") or {})):
            angles = [float(a) for a in e.get("angles_deg") or []]
            alb = [_scalar(a) for a in e.get("albedo") or []]
            if angles and len(angles) == len(alb):
                lines.append((param_label(e.get("params") or {}), angles, alb))
        if lines:
            n_gain = sum(1 for e in es if _gains(e))
            family_plots.append({"brdf": name, "plot": plots.albedo_curves(lines, f"{name}: albedo against incidence"),
                                 "n": len(es), "gaining": n_gain})
    seed = {(_param_value(e.get("params") or {})): e for e in families.get("normalized-blinn-phong", [])}
    exact = {(_param_value(e.get("params") or {})): e for e in families.get("blinn-phong-exact", [])}
    norm_plot = None
    norm_rows = []
    if seed and exact:
        pairs = []
        for m in sorted(set(seed) | set(exact)):
            s, x = seed.get(m), exact.get(m)

            def curve(e):
                return ([float(a) for a in e.get("angles_deg") or []], [_scalar(a) for a in e.get("albedo") or []]) if e else None

            p = (s or {}).get("params") or {}
            simple = s is not None and set(p) <= {"exponent", "kd", "ks"} and \
                all(p.get(k, v) == v for k, v in _SPECULAR_DEFAULTS.items())
            closed = _seed_closed_form(m) if simple else None
            pairs.append((f"m = {_short(m)}", curve(s), curve(x), closed))
            norm_rows.append({"m": m, "m_label": _short(m), "seed_max": _scalar(s.get("max_albedo")) if s else None,
                              "seed_argmax": s.get("argmax_deg") if s else None,
                              "seed_closed": closed, "exact_max": _scalar(x.get("max_albedo")) if x else None,
                              "exact_at_0": _scalar((x.get("albedo") or [None])[0]) if x else None,
                              "exact_last": _scalar((x.get("albedo") or [None])[-1]) if x else None,
                              "exact_last_deg": (x.get("angles_deg") or [None])[-1] if x else None})
        norm_plot = plots.normalisations(pairs, "(m+8)/(8π) (solid) against the exact normalisation (dashed)")
    max_series = {}
    for name, es in families.items():
        pts = sorted((as_float((e.get("params") or {}).get("exponent")), _scalar(e.get("max_albedo"))) for e in es
                     if as_float((e.get("params") or {}).get("exponent")) and _scalar(e.get("max_albedo")) is not None)
        pts = [(x, y) for x, y in pts if x and x > 0]
        if len(pts) >= 2:
            max_series[name] = ([x for x, _ in pts], [y for _, y in pts])
    max_plot = plots.max_albedo(max_series, "max albedo against exponent") if max_series else None
    table = []
    for e in entries:
        err_max = largest(e.get("albedo_error_estimate"))
        table.append({"brdf": e.get("brdf", "?"), "params": param_label(e.get("params") or {}),
                      "verdict": e.get("verdict", "—"), "gains": _gains(e), "max_albedo": e.get("max_albedo"),
                      "argmax_deg": e.get("argmax_deg"), "excess": e.get("excess"),
                      "hemispherical_albedo": e.get("hemispherical_albedo"), "reciprocity_error": e.get("reciprocity_error"),
                      "min_value": e.get("min_value"), "error_estimate": err_max, "seconds": e.get("seconds"),
                      "n_angles": len(e.get("angles_deg") or []), "used_by": _used_by(e.get("used_by")),
                      "note": e.get("note") or ""})
    return {"families": family_plots, "normalisation_plot": norm_plot, "normalisation_rows": norm_rows,
            "max_plot": max_plot, "table": table, "gaining": sum(1 for r in table if r["gains"]),
            "furnace": furnace, "audit": _audit(doc)}


_AUDIT_STATISTIC = {"chi2": "p", "pdf_integral": "p", "mean_weight": "|z|", "pdf_support": "violations",
                    "sample_weight": "max rel. diff."}
"""What each audit test's ``statistic`` is (:class:`lightlab.checks.audit.TestResult`)."""


def _audit(doc: dict) -> dict | None:
    """The sampling audits of BRDFs named with ``--brdf`` (``doc["audit"]``): one row per BRDF and
    incidence, failures first, each test's verdict and statistic in its own column.

    >>> r = _audit({"audit": [{"brdf": "b.py:X", "params": {"alpha": 0.3}, "samples": 10, "seed": 0, "passed": False,
    ...     "incidences": [{"theta_deg": 60.0, "passed": False, "failed_fraction": 0.0, "tests": [
    ...         {"test": "chi2", "label": "chi-square", "passed": False, "statistic": 0.0, "detail": "chi2/dof 9"}]}]}]})
    >>> r["labels"], r["rows"][0]["cells"][0]["text"], r["failed"]
    (['chi-square'], 'p = 0', 1)
    """
    audits = [a for a in doc.get("audit") or [] if isinstance(a, dict)]
    if not audits:
        return None
    labels: dict[str, str] = {}
    for a in audits:
        for inc in a.get("incidences") or []:
            for t in inc.get("tests") or []:
                labels.setdefault(t.get("test", "?"), t.get("label", t.get("test", "?")))
    rows = []
    for k, a in enumerate(audits):
        params = a.get("params") if isinstance(a.get("params"), dict) else {}
        for j, inc in enumerate(a.get("incidences") or []):
            tests = {t.get("test"): t for t in inc.get("tests") or []}
            cells = []
            for key in labels:
                t = tests.get(key)
                cells.append(None if t is None else {
                    "passed": t.get("passed"),
                    "text": f"{_AUDIT_STATISTIC.get(key, 'statistic')} = {fmt(t.get('statistic'))}"})
            rows.append({"brdf": a.get("brdf", "?"), "params": param_label(params), "theta_deg": inc.get("theta_deg"),
                         "failed_fraction": inc.get("failed_fraction"), "passed": inc.get("passed"), "cells": cells,
                         "details": [t.get("detail", "") for t in inc.get("tests") or [] if t.get("passed") is False],
                         "samples": a.get("samples"), "order": (0 if inc.get("passed") is False else 1, k, j)})
    rows.sort(key=lambda r: r["order"])
    return {"labels": list(labels.values()), "rows": rows, "failed": sum(1 for r in rows if r["passed"] is False),
            "brdfs": len(audits)}


def _white_furnace(doc: dict, entries: list[dict]) -> dict | None:
    """White-furnace results, where the document has them (a top-level ``white_furnace`` list of
    :meth:`lightlab.mitsuba_bridge.furnace.FurnaceRow.to_dict` rows with ``brdf`` and ``params``):
    one row per BRDF and incidence, failures first, with labelled values."""
    top = doc.get("white_furnace")
    raw = [r for r in (top if isinstance(top, list) else [top] if isinstance(top, dict) else []) if isinstance(r, dict)]
    for e in entries:
        if isinstance(e.get("white_furnace"), dict):
            raw.append({"brdf": e.get("brdf"), "params": e.get("params")} | e["white_furnace"])
    if not raw:
        return None
    rows = []
    for k, r in enumerate(raw):
        params = r.get("params")
        rows.append({"brdf": r.get("brdf", "?"), "params": param_label(params) if isinstance(params, dict) else str(params or ""),
                     "theta_deg": r.get("theta_deg"), "mitsuba": r.get("mitsuba"), "standard_error": r.get("standard_error"),
                     "lightlab": r.get("lightlab"), "z": r.get("z"), "spp": r.get("spp"),
                     "passed": r.get("passed"), "order": (0 if r.get("passed") is False else 1, k)})
    rows.sort(key=lambda r: r["order"])
    return {"rows": rows, "failed": [r["passed"] is False for r in rows]}


# --- shading -------------------------------------------------------------------------------------

def shading_models(doc: dict) -> dict | None:
    """Per shading check: relative RMS error against the analytic sphere vs triangle count, per
    shading model (flat, Gouraud, Phong), plot and table."""
    out = []
    for s, c in _checks(doc, "shading"):
        meshes = (c.get("data") or {}).get("meshes") if isinstance(c.get("data"), dict) else None
        if not meshes:
            continue
        modes: dict[str, list[dict]] = {}
        for r in meshes:
            modes.setdefault(str(r.get("shading", "?")), []).append(r)
        ordered = {m: modes[m] for m in ("flat", "gouraud", "phong") if m in modes} | \
            {m: v for m, v in modes.items() if m not in ("flat", "gouraud", "phong")}
        series = {}
        rows = []
        for mode, rs in ordered.items():
            rs = sorted(rs, key=lambda r: r.get("triangles", 0))
            series[mode] = ([r.get("triangles", 0) for r in rs], [as_float(r.get("rel_rms_error")) or 0.0 for r in rs])
            errs = [as_float(r.get("rel_rms_error")) for r in rs]
            falls = all(b < a for a, b in zip(errs, errs[1:])) if len(errs) >= 2 and None not in errs else None
            for r in rs:
                rows.append(dict(r, falls=falls))
        out.append({"scene": scene_notes(s), "headline": _headline(c), "rows": rows,
                    "plot": plots.shading(series, f"{s.get('name', '?')}: error against tessellation")})
    return {"checks": out, "zero_floor": plots.ZERO_FLOOR} if out else None


# --- error against run time ----------------------------------------------------------------------

def _curve(points: Any, x_key: str = "seconds", y_key: str = "error") -> tuple[list[float], list[float]] | None:
    if not isinstance(points, list):
        return None
    pts = sorted((as_float(p.get(x_key)), as_float(p.get(y_key))) for p in points if isinstance(p, dict)
                 and as_float(p.get(x_key)) is not None and as_float(p.get(y_key)) is not None)
    pts = [(t, e) for t, e in pts if t > 0 and math.isfinite(e)]
    return ([t for t, _ in pts], [e for _, e in pts]) if pts else None


def time_to_reach(curve: tuple[list[float], list[float]] | None, level: float) -> float | None:
    """First run time at which the error is at or below ``level``, log-log interpolated between the
    measured points; None when never reached.

    Examples
    --------
    >>> round(time_to_reach(([1.0, 100.0], [1e-1, 1e-2]), 10 ** -1.5), 6)
    10.0
    >>> time_to_reach(([1.0, 2.0], [1.0, 0.5]), 1e-3) is None
    True
    """
    if not curve:
        return None
    t, e = curve
    for k, (tk, ek) in enumerate(zip(t, e)):
        if ek <= level:
            if k == 0 or e[k - 1] <= 0 or ek <= 0 or e[k - 1] == ek:
                return tk
            f = (math.log(level) - math.log(e[k - 1])) / (math.log(ek) - math.log(e[k - 1]))
            return math.exp(math.log(t[k - 1]) + f * (math.log(tk) - math.log(t[k - 1])))
    return None


def _slope(curve) -> float | None:
    if not curve or len(curve[0]) < 2:
        return None
    pts = [(math.log(t), math.log(e)) for t, e in zip(*curve) if t > 0 and e > 0]
    if len(pts) < 2:
        return None
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sxx if sxx > 0 else None


def _time_to(derived: dict | None, renderer: str, level: float, curve) -> tuple[float | None, str | None]:
    """(seconds, how) to reach ``level``: the bench's own figure where the document has it
    (``derived[renderer]["time_to"]``, the one its target verdicts use: interpolated, first point or
    extrapolated), else read off the curve by :func:`time_to_reach` (interpolated)."""
    entry = (((derived or {}).get(renderer) or {}).get("time_to") or {}).get(f"{level:g}")
    if isinstance(entry, dict):
        return as_float(entry.get("seconds")), entry.get("how")
    t = time_to_reach(curve, level)
    return t, ("interpolated" if t is not None else None)


def _target(t: Any) -> dict | None:
    """A speed target of the bench (``{"name", "threshold", "factor", "met", "speedup", ...}``) for
    the page: its name, the speed-up against the factor, how Mitsuba's time was obtained, the
    second model's speed-up where there is one."""
    if not isinstance(t, dict) or not t.get("name"):
        return None
    how = t.get("mitsuba_how") or ("extrapolated" if t.get("mitsuba_extrapolated") else "measured")
    second = as_float(t.get("speedup_spp_model", t.get("speedup_variance_model")))
    model = "spp model" if "speedup_spp_model" in t else "variance model"
    return {"name": t["name"], "met": t.get("met"), "speedup": as_float(t.get("speedup")),
            "factor": as_float(t.get("factor")), "threshold": as_float(t.get("threshold")), "how": how,
            "second": second, "second_model": model if second is not None else None,
            "second_met": t.get("met_spp_model", t.get("met_variance_model")),
            "reason": None if t.get("met") is not None else t.get("verdict")}


def error_vs_time(doc: dict) -> dict | None:
    """Error against run time, per scene that has ``error_vs_time`` (``{"mitsuba": [{"spp",
    "seconds", "error", "seeds"}], "lightlab": [{"samples", "seconds", "error"}], "metric",
    "derived", "target"}``, :mod:`lightlab.results.bench`), and at the top level for the energy
    table: one small-multiples plot of every curve, one table of the time to each of
    :data:`THRESHOLDS` with the speed-up and how each time was obtained (the bench's figures, so the
    table and the target verdicts agree), and the speed targets."""
    sources = [(s.get("name", "?"), s, s.get("error_vs_time")) for s in doc.get("scenes", [])]
    if isinstance(doc.get("error_vs_time"), dict):
        sources.append(("energy table", None, doc["error_vs_time"]))
    out, panels, targets = [], [], []
    for name, s, evt in sources:
        if not isinstance(evt, dict):
            continue
        curves = {}
        for key, label in (("lightlab", "lightlab"), ("mitsuba", "Mitsuba")):
            c = _curve(evt.get(key))
            if c:
                curves[label] = c
        if not curves:
            continue
        metric = {"rel_l2": "relative L2 error"}.get(str(evt.get("metric")), str(evt.get("metric", "error")))
        derived = evt.get("derived") if isinstance(evt.get("derived"), dict) else None
        target = _target(evt.get("target"))
        levels = list(THRESHOLDS)
        if target and target["threshold"] is not None and target["threshold"] not in levels:
            levels.append(target["threshold"])
        rows, marks = [], []
        for level in levels:
            tl, hl = _time_to(derived, "lightlab", level, curves.get("lightlab"))
            tm, hm = _time_to(derived, "mitsuba", level, curves.get("Mitsuba"))
            if level == (target or {}).get("threshold") and tm is None:
                tm, hm = as_float((evt.get("target") or {}).get("mitsuba_seconds")), target["how"]
            if level == (target or {}).get("threshold") and tl is None:
                tl = as_float((evt.get("target") or {}).get("lightlab_seconds"))
                hl = "measured" if tl is not None else None
            speedup = (tm / tl) if tl and tm else None
            rows.append({"level": level, "lightlab": tl, "lightlab_how": hl, "mitsuba": tm, "mitsuba_how": hm,
                         "speedup": speedup})
            if tm is not None and hm == "extrapolated":
                marks.append((tm, level, hm))
        title = name + (f" · {evt['camera']}" if evt.get("camera") else "")
        basis = ((derived or {}).get("lightlab") or {}).get("basis")
        truth = (evt.get("truth") or {}).get("kind") if isinstance(evt.get("truth"), dict) else None
        if target:
            target["scene"] = title
            targets.append(target)
        panels.append({"title": title, "metric": metric, "series": curves, "marks": marks})
        out.append({"name": title, "scene": scene_notes(s) if s else None, "metric": metric, "rows": rows,
                    "slopes": {label: _slope(c) for label, c in curves.items()}, "target": target,
                    "targets": [target] if target else [], "basis": basis, "truth": truth,
                    "case": evt.get("case"), "notes": [n for n in evt.get("notes") or [] if isinstance(n, str)]})
    if not out:
        return None
    return {"entries": out, "thresholds": THRESHOLDS, "targets": targets,
            "plot": plots.error_vs_time_panels(panels, THRESHOLDS)}


# --- environment ---------------------------------------------------------------------------------

def _option_text(v: Any) -> str:
    """An option's value for the page: lists joined, dictionaries as ``key: value``.

    Examples
    --------
    >>> _option_text(["a", "b"]), _option_text([{"scene": "s", "why": "slow"}]), _option_text(None), _option_text(True)
    ('a, b', 's: slow', '—', 'yes')
    """
    if isinstance(v, dict):
        rest = ", ".join(_option_text(x) if k == "why" else f"{k} = {_option_text(x)}"
                         for k, x in v.items() if k != "scene")
        return f"{v['scene']}: {rest}" if "scene" in v else rest
    if isinstance(v, (list, tuple)):
        sep = "; " if any(isinstance(x, dict) for x in v) else ", "
        return sep.join(_option_text(x) for x in v)
    return v if isinstance(v, str) else fmt(v)


def environment(doc: dict) -> dict:
    """Versions, variant, LLVM, CPU, thread count, wall time of each phase, options."""
    env = doc.get("environment") or {}
    opts = doc.get("options") or {}
    rows: list[tuple[str, Any]] = []

    def add(label: str, value: Any) -> None:
        if value not in (None, "", [], {}):
            rows.append((label, value))

    add("lightlab", env.get("lightlab"))
    add("Python", env.get("python"))
    add("platform", env.get("platform"))
    cpu = env.get("cpu")
    if cpu or env.get("cpu_count"):
        add("CPU", f"{cpu or '?'} × {env.get('cpu_count', '?')} logical CPUs")
    for name, version in (env.get("packages") or {}).items():
        add(name, version or "not installed")
    mi = env.get("mitsuba") or {}
    if mi:
        add("Mitsuba variants compiled", ", ".join(mi.get("variants") or []) or None)
        add("Mitsuba probe", mi.get("message"))
    add("usable variants", ", ".join(env.get("usable_variants") or []) or None)
    add("preferred variant", env.get("preferred_variant"))
    add("variant of this run", opts.get("variant") or env.get("preferred_variant") and
        f"{env.get('preferred_variant')} (default)")
    llvm = env.get("llvm") or {}
    if llvm:
        add("libLLVM", f"{llvm.get('version') or '?'} ({llvm.get('library') or 'none loaded'})")
        add("LLVM backend", (llvm.get("message") or llvm.get("status", "?")) + (" (cached probe)" if llvm.get("cached") else ""))
        add("DRJIT_LIBLLVM_PATH", llvm.get("DRJIT_LIBLLVM_PATH"))
    threads = opts.get("threads") or env.get("threads")
    add("threads", threads if threads else (f"Dr.Jit default (one per CPU: {env['cpu_count']})"
                                           if env.get("cpu_count") else None))
    for w in env.get("warnings") or []:
        add("warning", w)
    if env.get("ok") is False:
        add("problem", env.get("fix"))
    phases = [(_PHASES.get(k, k.removesuffix("_s").replace("_", " ")), v) for k, v in (doc.get("phases") or {}).items()]
    timings = []
    for sc in doc.get("scenes", []):
        t = sc.get("timings") or {}
        if not t:
            continue
        compared = any(isinstance(e, dict) and e.get("mitsuba") for e in sc.get("images") or []) or bool(sc.get("probes"))
        mitsuba = as_float(t.get("mitsuba_s"))
        timings.append({"scene": sc.get("name", "?"), "lightlab": t.get("lightlab_s"), "wall": t.get("wall_s"),
                        "mitsuba": mitsuba if not sc.get("analytic_only") else None,
                        "mitsuba_note": "analytic only" if sc.get("analytic_only") else
                        ("cached reference" if compared and not mitsuba else None)})
    execution = doc.get("execution") or {}
    add("where the work ran", execution.get("where"))
    units = [{"phase": p.get("phase", "?"), "units": p.get("units"), "workers": p.get("worker_processes"),
              "failed": p.get("failed"), "resumed": p.get("resumed"), "wall": p.get("seconds"), "work": p.get("work_s"),
              "slowest": ((p.get("slowest") or {}).get("unit") or "").partition(" ")[2] or (p.get("slowest") or {}).get("unit"), "slowest_s": (p.get("slowest") or {}).get("seconds")}
             for p in execution.get("phases") or []]
    return {"rows": rows, "phases": phases, "units": units,
            "options": [(_OPTIONS.get(k, k.replace("_", " ")), _option_text(v)) for k, v in opts.items()
                        if k != "left_out"],
            "created": doc.get("created"), "version": doc.get("version"), "timings": timings}


_PHASES = {"scenes_s": "scenes (checks, renders, references)", "energy_s": "energy and white furnace",
           "stability_s": "numerical stability", "colour_s": "colour and photometry",
           "error_vs_time_s": "error against run time", "selftest_s": "self-test (planted faults)", "total_s": "total"}
"""Labels of the document's phases (``phases``)."""
_OPTIONS = {"quick": "quick run", "refresh": "references re-rendered", "variant": "Mitsuba variant asked for",
            "variant_used": "Mitsuba variant used", "scenes": "scenes", "sections": "sections run",
            "threads": "Dr.Jit threads asked for"}
"""Labels of the document's options (``options``)."""


# --- numerical stability ---------------------------------------------------------------------------

FLOAT32_GROUP = "float32"
"""The stability group of lightlab's own float32 mode: its findings are about lightlab, not Mitsuba."""


def stability(doc: dict) -> dict | None:
    """The extreme-case suite (``doc["stability"]``, :func:`lightlab.checks.stability.run_stability`):
    a summary per group, the findings reported as data (about Mitsuba, and about lightlab's float32
    mode, apart), and every case, failures first, then the findings, then the passing cases.

    Examples
    --------
    >>> stability({}) is None
    True
    >>> r = stability({"stability": {"cases": [{"group": "g", "name": "n", "verdict": "ok"},
    ...     {"group": "float32", "name": "m", "verdict": "data", "finding": "rounds"}], "summary": {}}})
    >>> r["counts"], r["mitsuba_findings"], r["float32_findings"], r["groups"][0]["cases"]
    ({'ok': 1, 'fail': 0, 'data': 1}, 0, 1, 1)
    """
    st = doc.get("stability")
    if not isinstance(st, dict) or not isinstance(st.get("cases"), list):
        return None
    order = {"fail": 0, "data": 1, "ok": 2}
    cases = sorted((c for c in st["cases"] if isinstance(c, dict)), key=lambda c: (order.get(c.get("verdict"), 0),
                                                                                     str(c.get("group")), str(c.get("name"))))
    counts = {k: sum(1 for c in cases if c.get("verdict") == k) for k in ("ok", "fail", "data")}
    rows = [{"group": c.get("group"), "name": c.get("name"), "quantity": c.get("quantity"),
             "lightlab": c.get("lightlab"), "truth": c.get("truth"), "mitsuba": c.get("mitsuba"),
             "lightlab_rel_error": c.get("lightlab_rel_error"), "mitsuba_rel_error": c.get("mitsuba_rel_error"),
             "tolerance": c.get("tolerance"), "verdict": c.get("verdict"), "overflow": c.get("overflow"),
             "finding": c.get("finding")} for c in cases]
    groups: dict[str, dict] = {}
    for r in rows:
        g = groups.setdefault(str(r["group"]), {"group": str(r["group"]), "cases": 0, "ok": 0, "fail": 0, "data": 0,
                                                 "worst": None, "worst_case": None, "mitsuba": 0})
        g["cases"] += 1
        g[r["verdict"] if r["verdict"] in ("ok", "fail", "data") else "fail"] += 1
        g["mitsuba"] += r["mitsuba"] is not None
        e, tol = as_float(r["lightlab_rel_error"]), as_float(r["tolerance"])
        if e is not None and tol and math.isfinite(e):
            ratio = e / tol
            if g["worst"] is None or ratio > g["worst"]:
                g["worst"], g["worst_case"] = ratio, r["name"]
    findings = [r for r in rows if r["verdict"] == "data" and r["finding"]]
    about_float32 = [f"{r['name']}: {r['finding']}" for r in findings if r["group"] == FLOAT32_GROUP]
    about_mitsuba = [f"{r['name']}: {r['finding']}" for r in findings if r["group"] != FLOAT32_GROUP]
    return {"rows": rows, "counts": counts, "groups": list(groups.values()), "findings_mitsuba": about_mitsuba,
            "findings_float32": about_float32, "mitsuba_findings": len(about_mitsuba),
            "float32_findings": len(about_float32), "mitsuba": (st.get("summary") or {}).get("mitsuba"),
            "selection": _selection(st.get("selection"))}


def _selection(sel: Any) -> list[dict] | None:
    """The features of the run's scenes that chose the stability cases (a report of given scenes;
    ``stability.selection`` of :func:`lightlab.checks.stability.run_stability`), None for the full suite.

    >>> _selection({"features": [{"feature": "point light", "scenes": ["a"], "case_sets": ["inverse square"]},
    ...                          {"feature": "fog", "scenes": ["a"], "case_sets": []}]})[1]["sets"]
    'no stability cases of its own'
    """
    if not isinstance(sel, dict):
        return None
    return [{"feature": f.get("feature", "?"), "scenes": ", ".join(f.get("scenes") or []),
             "sets": ", ".join(str(c).replace("_", " ") for c in f.get("case_sets") or []) or "no stability cases of its own"}
            for f in sel.get("features") or [] if isinstance(f, dict)]


# --- colour and photometry -------------------------------------------------------------------------

def _numbers(v: Any, n: int) -> list[float] | None:
    """``v`` as a list of ``n`` finite floats, else None.

    Examples
    --------
    >>> _numbers([0.3, 1], 2), _numbers(None, 2), _numbers([1, "x"], 2), _numbers([1, 2, 3], 2)
    ([0.3, 1.0], None, None, None)
    """
    if not isinstance(v, (list, tuple)) or len(v) != n:
        return None
    out = [as_float(x) for x in v]
    return out if all(x is not None and math.isfinite(x) for x in out) else None


def _display_colour(rgb: list[float] | None, encode) -> str | None:
    """A swatch for the diagram: the linear sRGB value with its negative components set to 0,
    scaled so that its largest component is 1, through the sRGB transfer curve (display only: the
    document's values are never clipped)."""
    if rgb is None:
        return None
    pos = [max(c, 0.0) for c in rgb]
    top = max(pos)
    if not top > 0:
        return "#000000"
    enc = [min(max(float(c), 0.0), 1.0) for c in encode([c / top for c in pos])]
    return "#" + "".join(f"{round(255 * c):02x}" for c in enc)


def colour(doc: dict) -> dict | None:
    """The colour and photometry of a run (``doc["colour"]``, written by :mod:`lightlab.results.measure`):
    every light and surface colour of the run's scenes with its CIE XYZ, xy and sRGB gamut check
    (colours outside sRGB flagged, their linear sRGB shown unclipped), the chromaticity diagram
    (spectral locus, sRGB triangle and D65 from :mod:`lightlab.physics.colour`), the photometric table of
    each light (an RGB light's basis is the stated assumption), the seed's table of radiometric and
    photometric quantities, the published values lightlab reproduces, and the run's spectral scenes.
    None when the document has no ``colour`` (older files).

    Examples
    --------
    >>> colour({"scenes": []}) is None
    True
    """
    part = doc.get("colour")
    if not isinstance(part, dict):
        return None
    from lightlab.physics import colour as cie  # the CIE tables; only lightlab.physics.colour imports colour-science

    items, drawn = [], []
    for k, it in enumerate(i for i in part.get("items") or [] if isinstance(i, dict)):
        xy = _numbers(it.get("xy"), 2)
        rgb = _numbers(it.get("rgb"), 3)
        inside = it.get("inside_srgb")
        kind = it.get("kind") if it.get("kind") in ("light", "surface") else str(it.get("kind", "?"))
        row = {"n": k + 1, "scene": it.get("scene", "?"), "element": it.get("element", ""), "kind": kind,
               "label": it.get("label", ""), "source": it.get("source", ""), "XYZ": it.get("XYZ"), "xy": xy,
               "inside": inside, "flagged": inside is False, "distance_xy": it.get("distance_xy"),
               "min_rgb": it.get("min_rgb"), "rgb": it.get("rgb"), "fill": _display_colour(rgb, cie.sRGB_encode)}
        items.append(row)
        drawn.append({"xy": xy, "kind": kind, "flagged": row["flagged"], "label": row["label"], "fill": row["fill"]})
    plot = plots.chromaticity(drawn, cie.spectral_locus_xy(1.0), cie.spectral_locus_wavelengths(1.0),
                              cie.SRGB_PRIMARIES_XY, cie.D65_XY, "CIE 1931 xy: the run's light and surface colours")
    lights = []
    for entry in part.get("photometry") or []:
        if not isinstance(entry, dict):
            continue
        rows = [{"quantity": r.get("quantity", ""), "radiometric": r.get("radiometric"),
                 "radiometric_unit": r.get("radiometric_unit", ""), "photometric": r.get("photometric"),
                 "photometric_unit": r.get("photometric_unit", ""), "basis": str(r.get("basis", "")),
                 "assumed": "assumed" in str(r.get("basis", "")).lower()}
                for r in entry.get("rows") or [] if isinstance(r, dict)]
        lights.append({"scene": entry.get("scene", "?"), "light": entry.get("light", "?"), "rows": rows,
                       "assumed": any(r["assumed"] for r in rows)})
    keys = ("radiometric", "symbol", "unit", "photometric", "photometric_symbol", "photometric_unit")
    quantities = [{k: q.get(k, "") for k in keys} for q in part.get("quantities") or [] if isinstance(q, dict)]
    checks = [{"name": (c.get("data") or {}).get("label", "?"), "quantity": (c.get("data") or {}).get("quantity", ""),
               "value": (c.get("data") or {}).get("value"), "expected": (c.get("data") or {}).get("expected"),
               "rel_error": c.get("value"), "tolerance": c.get("tolerance"), "passed": c.get("status") == "pass",
               "source": c.get("truth", "")}
              for c in part.get("checks") or [] if isinstance(c, dict)]
    spectral = [{"name": s.get("name", "?"), "info": spectral_info(s),
                 "images": sum(1 for e in s.get("images") or [] if isinstance(e, dict) and e.get("mitsuba")),
                 "checks": len(s.get("checks") or []),
                 "failed": sum(1 for c in s.get("checks") or [] if c.get("status") != "pass")}
                for s in doc.get("scenes", []) if spectral_info(s)]
    white = _numbers(part.get("white_point_xy"), 2)
    counts = {"items": len(items), "lights": sum(1 for r in items if r["kind"] == "light"),
              "surfaces": sum(1 for r in items if r["kind"] == "surface"),
              "outside": sum(1 for r in items if r["flagged"]), "black": sum(1 for r in items if r["xy"] is None),
              "checks_failed": sum(1 for c in checks if c["passed"] is False),
              "checks_passed": sum(1 for c in checks if c["passed"] is True),
              "assumed": sum(1 for light in lights if light["assumed"])}
    return {"observer": part.get("observer", ""), "white_point_xy": white, "items": items, "plot": plot,
            "outside": [r for r in items if r["flagged"]], "photometry": lights, "quantities": quantities,
            "checks": checks, "spectral": spectral, "counts": counts, "ticks_nm": plots.LOCUS_TICKS_NM}


_RENDERER_LABELS = {"lightlab": "lightlab vs truth", "mitsuba": "Mitsuba vs truth", "lightlab vs mitsuba": "lightlab vs Mitsuba"}


def _relative(e: float | None) -> str:
    """A relative error as a percentage (or a plain number below 1e-4 %), '–' when none."""
    if e is None:
        return "–"
    return f"{100 * e:.3g} %" if e >= 1e-6 else f"{e:.2g}"


def sensitivity(doc: dict) -> dict | None:
    """The self-test: each check's smallest detected brightness error (with the image tests'
    analytic power) and the planted-fault matrix, undetected faults first.

    >>> r = sensitivity({"selftest": {"faults": [{"fault": "f", "scene": "s", "check": "c", "renderer": "lightlab",
    ...     "clean": "pass", "planted": "fail", "detected": True}], "sensitivity": [{"scene": "s", "check": "c",
    ...     "renderer": "lightlab", "smallest_error": 1e-12}], "summary": {"faults": 1, "detected": 1,
    ...     "checks_without": []}, "seconds": 1.0}})
    >>> r["rows"][0]["smallest"], r["verdict"]
    ('1e-12', 'all 1 planted faults detected')
    """
    st = doc.get("selftest")
    if not isinstance(st, dict):
        return None
    rows = []
    for r in st.get("sensitivity") or []:
        analytic = r.get("analytic") or {}
        power = [v.get("image") for v in analytic.values() if isinstance(v, dict) and v.get("image") is not None]
        rows.append({"scene": r.get("scene", "?"), "check": r.get("check", "?"),
                     "judged": _RENDERER_LABELS.get(r.get("renderer"), r.get("renderer", "")),
                     "smallest": _relative(r.get("smallest_error")), "analytic": _relative(max(power)) if power else "–",
                     "note": r.get("reason") or ""})
    faults = sorted((dict(r, judged=_RENDERER_LABELS.get(r.get("renderer"), r.get("renderer", ""))) for r in
                     st.get("faults") or []), key=lambda r: bool(r.get("detected")))
    summ = st.get("summary") or {}
    n, k = summ.get("faults", len(faults)), summ.get("detected", 0)
    if n:
        verdict = f"all {n} planted faults detected" if k == n else f"{n - k} of {n} planted faults NOT detected"
        if summ.get("checks_without"):
            verdict += f"; checks without a detected fault: {', '.join(summ['checks_without'])}"
    else:
        verdict = "no fault planted in this run (the full report and 'lightlab selftest' plant the matrix)"
    return {"rows": rows, "faults": faults, "verdict": verdict, "failed": k < n or bool(summ.get("checks_without")),
            "seconds": st.get("seconds")}
