"""
The CIE 171 section
===================

One table per CIE 171:2006 case of the run (the scenes whose ``cie171`` check ran), read from the
results document alone: each of the standard's points with the exact value, the standard's printed
value, lightlab's and Mitsuba's, each one's deviation from the exact value, and a flag where the
printed value lies further from the exact one than its printed precision explains; the verdicts of
the case's records; case 5.4's flux table; the cases left out, and why.

- :func:`cie171`.
"""

from __future__ import annotations

from typing import Any

from lightlab.report.sections import as_float, fmt, scene_notes

__all__ = ["cie171"]

_UNIT = {"lx": "lx", "%": "% of ρE"}
_RENDERER = {"lightlab": "lightlab", "mitsuba": "Mitsuba"}
_KIND = {"exact": "against the exact values", "published": "against the standard's table",
         "flux": "received flux against the emitted", "sweep": "interreflected light against the exact values"}


def percent(x: Any) -> str:
    """A relative deviation in per cent, signed, for the page: ``+0.25 %``; a dash for None.

    >>> percent(0.0025), percent(-4.1e-16), percent(None), percent(0.0)
    ('+0.250 %', '−4.10e-14 %', '—', '0 %')
    """
    v = as_float(x)
    if v is None:
        return "—"
    if v == 0:
        return "0 %"
    text = fmt(abs(100.0 * v))
    return f"{'+' if v > 0 else '−'}{text} %"


def _printed(x: Any, decimals: Any) -> str:
    """A printed value as the standard prints it (its decimal places).

    >>> _printed(32.68, 2), _printed(35.901, 3), _printed(None, 2)
    ('32.68', '35.901', '—')
    """
    v = as_float(x)
    if v is None:
        return "—"
    return f"{v:.{int(decimals)}f}" if isinstance(decimals, int) else fmt(v, 6)


def deviation(d: Any, unit: str) -> str:
    """A row's deviation from the exact value: relative in per cent, or the difference in the case's unit
    where the exact value is 0.

    >>> deviation({"relative": 0.001}, "lx"), deviation({"difference": 0.0014}, "% of ρE"), deviation(None, "lx")
    ('+0.100 %', '+0.00140 (% of ρE)', '—')
    """
    if not isinstance(d, dict):
        return "—"
    if "relative" in d:
        return percent(d["relative"])
    v = as_float(d.get("difference"))
    if v is None:
        return "—"
    return "0" if v == 0 else f"{'+' if v > 0 else '−'}{fmt(abs(v))} ({unit})"


def label(case: str) -> str:
    """A case's name on the page: its clause, and its variant in words.

    >>> label("5.2-lambertian"), label("5.3")
    ('5.2 Lambertian', '5.3')
    """
    clause, _, variant = case.partition("-")
    return f"{clause} {'Lambertian' if variant == 'lambertian' else variant}".strip()


def _verdict_rows(checks: list[dict]) -> list[dict]:
    out = []
    for c in checks:
        kind = (c.get("data") or {}).get("kind", "exact")
        status = c.get("status")
        out.append({"who": _RENDERER.get(c.get("renderer"), c.get("renderer")), "what": _KIND.get(kind, kind),
                    "status": status, "metric": c.get("metric"), "value": c.get("value"),
                    "tolerance": c.get("tolerance"), "detail": c.get("detail") if status in ("pass", "fail")
                    else c.get("reason")})
    return out


def _face(f: dict) -> dict:
    exact = as_float(f.get("exact_lm"))

    def dev(key: str) -> str:
        v = as_float(f.get(key))
        return percent((v - exact) / exact) if v is not None and exact else "—"

    return {"face": str(f["face"]).replace("_", " "), "exact": fmt(f.get("exact_lm"), 7),
            "lightlab": fmt(f.get("lightlab_lm"), 7), "dev_lightlab": dev("lightlab_lm"),
            "mitsuba": fmt(f.get("mitsuba_lm"), 7), "dev_mitsuba": dev("mitsuba_lm"),
            "mitsuba_sd": fmt(f.get("mitsuba_sd_lm")) if f.get("mitsuba_sd_lm") is not None else None, "total": False}


def _headline(verdicts: list[dict], rows: list[dict], flagged: int, printed: int) -> str:
    """The case's folded line: lightlab's and Mitsuba's figure against the exact values, and the
    printed values beyond their precision."""
    bits = []
    for who in ("lightlab", "Mitsuba"):
        mine = [v for v in verdicts if v["who"] == who and v["what"] in (_KIND["exact"], _KIND["sweep"])]
        if not mine:
            continue
        v = max(mine, key=lambda v: (v["status"] != "pass", as_float(v["value"]) or 0.0))
        if v["status"] in ("pass", "fail"):
            what = "relative error" if who == "lightlab" and v["what"] == _KIND["exact"] else "of the allowed error"
            bits.append(f"{who} {fmt(v['value'])} {what}" if what.startswith("of") else f"{who} {what} {fmt(v['value'])}")
        else:
            bits.append(f"{who} not evaluated")
    if printed:
        bits.append(f"{flagged} of {printed} printed values beyond print")
    return "; ".join(bits)


def _case(scene: dict, checks: list[dict]) -> dict | None:
    first = next((c for c in checks if isinstance(c.get("data"), dict) and c["data"].get("case")), None)
    if first is None:
        return None
    d = first["data"]
    unit = _UNIT.get(d.get("unit"), d.get("unit"))
    pub = d.get("published")
    rows = []
    for r in d.get("rows", []):
        rows.append({
            "point": r["point"], "position": "(" + ", ".join(fmt(v) for v in r.get("position", [])) + ")",
            "exact": fmt(r.get("exact"), 6), "published": _printed(r.get("published"), r.get("decimals")) if pub else "—",
            "dev_published": deviation(r.get("dev_published"), unit) if pub else "—", "flagged": bool(r.get("flagged")),
            "lightlab": fmt(r.get("lightlab"), 6), "dev_lightlab": deviation(r.get("dev_lightlab"), unit),
            "mitsuba": fmt(r.get("mitsuba"), 6) if "mitsuba" in r else "—",
            "mitsuba_sd": fmt(r.get("mitsuba_sd")) if as_float(r.get("mitsuba_sd")) else None,
            "dev_mitsuba": deviation(r.get("dev_mitsuba"), unit) if "mitsuba" in r else "—",
            "z": fmt(r.get("z_mitsuba")) if r.get("z_mitsuba") is not None else "—",
            "lifted": fmt(r.get("exact_lifted"), 6) if r.get("exact_lifted") is not None else None,
        })
    lifted = [r for r in rows if r["lifted"] is not None]
    sweep = None
    if isinstance(d.get("sweep"), dict):
        sw = d["sweep"]
        su = _UNIT.get(sw.get("unit"), sw.get("unit"))
        sweep = {"parameter": sw.get("parameter"), "unit": su, "table": sw.get("table"), "source": sw.get("source"),
                 "rows": [{"value": f"{as_float(r.get('reflectance')):g}", "exact": fmt(r.get("exact"), 6), "printed": r.get("printed"),
                           "dev_published": deviation(r.get("dev_published"), su), "flagged": bool(r.get("flagged")),
                           "mitsuba": fmt(r.get("mitsuba"), 6) if "mitsuba" in r else "—",
                           "mitsuba_sd": fmt(r.get("mitsuba_sd")) if as_float(r.get("mitsuba_sd")) else None,
                           "dev_mitsuba": deviation(r.get("dev_mitsuba"), su) if "mitsuba" in r else "—",
                           "z": fmt(abs(as_float(r["z_mitsuba"]))) if as_float(r.get("z_mitsuba")) is not None else "—"}
                          for r in sw.get("rows", [])]}
    faces = [_face(f) for f in d.get("faces") or []]
    if faces:
        total = {k: sum(as_float(f.get(k)) or 0.0 for f in d["faces"]) for k in ("exact_lm", "lightlab_lm", "mitsuba_lm")}
        sd = [as_float(f.get("mitsuba_sd_lm")) for f in d["faces"]]
        total["face"] = "all six faces"
        total["mitsuba_sd_lm"] = sum(v * v for v in sd) ** 0.5 if all(v is not None for v in sd) else None
        if not any("mitsuba_lm" in f for f in d["faces"]):
            total.pop("mitsuba_lm")
        faces.append(_face(total) | {"total": True})
    statuses = [c.get("status") for c in checks]
    verdicts = _verdict_rows(checks)
    printed = (sum(1 for r in rows if r["published"] != "—") + (len(sweep["rows"]) if sweep else 0))
    n_flagged = sum(1 for r in rows if r["flagged"]) + (sum(1 for r in sweep["rows"] if r["flagged"]) if sweep else 0)
    status = ("fail" if any(s in ("fail", "error") for s in statuses) else
              "n/e" if any(s == "not_evaluated" for s in statuses) else "pass")
    return {"scene": scene_notes(scene), "case": d["case"], "label": label(d["case"]), "order": d.get("order", 99), "clause": d.get("clause"), "title": d.get("title"),
            "unit": unit, "configuration": d.get("configuration"), "interreflection": d.get("interreflection"),
            "published": pub, "published_missing": d.get("published_missing"), "rows": rows, "faces": faces,
            "flagged": n_flagged, "lifted": bool(lifted), "sweep": sweep,
            "headline": _headline(verdicts, rows, n_flagged, printed), "verdicts": verdicts, "status": status,
            "tolerance": d.get("tolerance_standard"), "left_out": d.get("left_out") or []}


def cie171(doc: dict) -> dict | None:
    """The CIE 171 section: the run's cases, in the standard's order, and the cases left out; None
    when no scene of the run checked a CIE 171 case."""
    cases = []
    for s in doc.get("scenes", []):
        mine = [c for c in s.get("checks", []) if c.get("name") == "cie171"]
        if mine:
            case = _case(s, mine)
            if case is None:  # an error record (the scene does not state its case, or the check raised)
                c = mine[0]
                case = {"scene": scene_notes(s), "case": s.get("name"), "label": "error", "order": 99,
                        "title": "the check could not judge this scene", "configuration": "", "interreflection": "",
                        "unit": "", "tolerance": None, "rows": [], "faces": [], "lifted": False, "sweep": None,
                        "headline": "", "verdicts": _verdict_rows(mine), "status": "fail", "left_out": [],
                        "flagged": 0, "published": None, "published_missing": c.get("reason") or ""}
            cases.append(case)
    if not cases:
        return None
    cases.sort(key=lambda c: (c["order"], str(c["case"])))
    left_out = next((c["left_out"] for c in cases if c["left_out"]), [])
    run = {c["case"] for c in cases}
    return {"cases": cases, "left_out": [x for x in left_out if x["case"] not in run],
            "failed": sum(1 for c in cases if c["status"] == "fail"),
            "flagged": sum(c["flagged"] for c in cases)}
