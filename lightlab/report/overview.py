"""
The first screen
================

What a reviewer reads before scrolling: what failed, what was not evaluated, where lightlab and
Mitsuba disagree, the headline figures (inverse-square slope, worst albedo excess, speed-up to
1e-4, stability cases within tolerance), and one verdict line per section. Each section of the page
opens with the same line (:func:`section_verdicts`).

Everything here is read from the section dictionaries of :mod:`lightlab.report.sections` (which read
the results document); nothing is measured again.

- :class:`Verdict`, :func:`section_verdicts`, :func:`attention`, :func:`headlines`, :func:`overview`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from lightlab.report.sections import as_float, fmt, fmt_level, largest

__all__ = ["Verdict", "section_verdicts", "attention", "headlines", "overview", "ATTENTION_ROWS", "SPEEDUP_LEVEL"]

ATTENTION_ROWS = 12
"""Rows of the "needs attention" list on the first screen; the rest are in the checks table."""
SPEEDUP_LEVEL = 1e-4
"""The error level of the headline speed-up (the bench's image target)."""


@dataclass(frozen=True)
class Verdict:
    """One section's verdict line.

    status
        ``pass``, ``fail``, ``n/e`` (not evaluated), ``finding`` (a measured property worth a look
        that is not a failed check, e.g. a BRDF that gains energy) or ``info`` (the section judges
        nothing).
    text
        One sentence, values with their units.
    """

    status: str
    text: str

    @property
    def label(self) -> str:
        """The badge's word.

        >>> Verdict("finding", "x").label, Verdict("n/e", "x").label
        ('NOTE', 'N/E')
        """
        return {"pass": "PASS", "fail": "FAIL", "n/e": "N/E", "finding": "NOTE", "info": "INFO"}[self.status]


def _plural(n: int, word: str, plural: str | None = None) -> str:
    """``1 scene``, ``2 scenes``.

    >>> _plural(1, "scene"), _plural(3, "scene"), _plural(2, "parameter set")
    ('1 scene', '3 scenes', '2 parameter sets')
    """
    return f"{n} {word if n == 1 else (plural or word + 's')}"


def _worst_of(checks: list[dict], names: tuple[str, ...]) -> tuple[int, int, int]:
    """(checks, failed, not evaluated) among the summary's check rows of the given check names."""
    rows = [c for c in checks if c["check"] in names]
    return len(rows), sum(1 for c in rows if c["status"] in ("fail", "error")), sum(1 for c in rows if c["status"] == "n/e")


def _checks_verdict(checks: list[dict], names: tuple[str, ...], what: str) -> Verdict | None:
    n, bad, ne = _worst_of(checks, names)
    if not n:
        return None
    if bad:
        return Verdict("fail", f"{bad} of {_plural(n, what)} fail" if n > 1 else f"the {what} fails")
    if ne:
        return Verdict("n/e", f"{ne} of {_plural(n, what)} not evaluated" if n > 1 else f"the {what} was not evaluated")
    return Verdict("pass", f"all {_plural(n, what)} pass" if n > 1 else f"the {what} passes")


def _slope_text(entry: dict | None) -> str | None:
    """``-2.00 (|slope + 2| = 1.3e-9)`` for a fitted inverse-square slope."""
    if not entry:
        return None
    s = as_float(entry.get("slope"))
    if s is None:
        return None
    return f"{fmt(s)} (|slope + 2| = {fmt(abs(s + 2.0))})"


def _worst_slope(laws: dict | None, renderer: str) -> dict | None:
    """The inverse-square entry of ``renderer`` farthest from -2 over the run's scenes."""
    best = None
    for r in (laws or {}).get("inverse_square") or []:
        e = r.get(renderer)
        s = as_float((e or {}).get("slope"))
        if s is None:
            continue
        if best is None or abs(s + 2) > abs(as_float(best["slope"]) + 2):
            best = dict(e, scene=r["scene"]["name"])
    return best


def _worst_excess(energy: dict | None) -> dict | None:
    """The energy row with the largest albedo excess (max albedo - 1)."""
    rows = [r for r in (energy or {}).get("table") or [] if as_float(largest(r.get("excess"))) is not None]
    if not rows:
        return None
    return max(rows, key=lambda r: largest(r.get("excess")))


def _speedup_rows(evt: dict | None, level: float = SPEEDUP_LEVEL) -> list[dict]:
    """The rows of the time-to-level table at ``level`` that have a speed-up, of the measurements
    whose error is relative (images; the energy table's absolute albedo error is another scale)."""
    out = []
    for e in (evt or {}).get("entries") or []:
        if "relative" not in str(e.get("metric")):
            continue
        # the image target's second model at this level (Mitsuba's time from its error-vs-spp law)
        second = next(((t.get("second"), t.get("second_model")) for t in e.get("targets") or []
                       if as_float(t.get("threshold")) is not None and math.isclose(as_float(t["threshold"]), level)
                       and t.get("second") is not None), (None, None))
        for row in e.get("rows") or []:
            if row.get("level") == level and as_float(row.get("speedup")) is not None:
                out.append(dict(row, name=e["name"], second=second[0], second_model=second[1]))
    return out


def headlines(parts: dict) -> list[dict]:
    """The headline figures of the first screen: each ``{"label", "value", "detail", "status", "href"}``
    (status as in :class:`Verdict`); figures the run did not measure are left out."""
    out = []
    summary = parts["summary"]
    counts = summary["counts"]
    out.append({"label": "checks", "value": f"{counts['passed']} of {counts['checks']} pass",
                "detail": (f"{counts['failed']} failed, {counts['not_evaluated']} not evaluated"
                           if counts["failed"] or counts["not_evaluated"] else "all evaluated"),
                "status": "pass" if counts["verdict"] == "pass" else "fail", "href": "#check-list"})
    cmp_rows = [c for c in summary["checks"] if c["renderer"] in ("mitsuba", "lightlab vs mitsuba")]
    if cmp_rows:
        bad = sum(1 for c in cmp_rows if c["status"] != "pass")
        out.append({"label": "lightlab and Mitsuba", "value": f"{bad} of {len(cmp_rows)} disagree" if bad
                    else f"agree in {len(cmp_rows)} of {len(cmp_rows)}",
                    "detail": "images, probes and Mitsuba against the closed forms",
                    "status": "fail" if bad else "pass", "href": "#check-list"})
    for renderer, label in (("lightlab", "inverse-square slope, lightlab"), ("mitsuba", "inverse-square slope, Mitsuba")):
        w = _worst_slope(parts.get("laws"), renderer)
        if w:
            out.append({"label": label, "value": fmt(as_float(w["slope"])),
                        "detail": f"|slope + 2| = {fmt(abs(as_float(w['slope']) + 2))} (expected −2; {w['scene']})",
                        "status": {True: "pass", False: "fail"}.get(w.get("passed"), "n/e"), "href": "#laws"})
    worst = _worst_excess(parts.get("energy"))
    if worst:
        x = largest(worst["excess"])
        out.append({"label": "worst albedo excess", "value": f"{'+' if x > 0 else ''}{fmt(x)}",
                    "detail": f"max albedo − 1: {worst['brdf']}, {worst['params']}",
                    "status": "finding" if x > 0 else "pass", "href": "#energy"})
    rows = _speedup_rows(parts.get("error_vs_time"))
    if rows:
        low = min(rows, key=lambda r: as_float(r["speedup"]))
        second = (f"; {fmt(as_float(low['second']))}× by the {low['second_model']}"
                  if as_float(low.get("second")) is not None else "")
        out.append({"label": f"speed-up to {fmt_level(SPEEDUP_LEVEL)}", "value": f"{fmt(as_float(low['speedup']))}×",
                    "detail": f"relative L2, lowest of {_plural(len(rows), 'image')} ({low['name']}; Mitsuba's time "
                              f"{low.get('mitsuba_how') or 'measured'}{second})", "status": "info",
                    "href": "#error-vs-time"})
    st = parts.get("stability")
    if st:
        c = st["counts"]
        n = c["ok"] + c["fail"]
        out.append({"label": "stability cases", "value": f"{c['ok']} of {n} within tolerance",
                    "detail": f"lightlab against 50-digit truths; {_plural(st['mitsuba_findings'], 'finding')} about "
                              "Mitsuba (data)", "status": "fail" if c["fail"] else "pass", "href": "#stability"})
    return out


def section_verdicts(parts: dict) -> dict[str, Verdict]:
    """The one-line verdict of each section present (keys: the sections' ids)."""
    checks = parts["summary"]["checks"]
    out: dict[str, Verdict] = {}
    laws = parts.get("laws")
    if laws:
        v = _checks_verdict(checks, ("inverse_square", "cosine_law", "radiance_invariance", "attenuation", "falloff"),
                            "probe-law check")
        slope = _slope_text(_worst_slope(laws, "lightlab"))
        text = (v.text if v else "no probe-law check declared") + (f"; lightlab's inverse-square slope {slope}" if slope else "")
        out["laws"] = Verdict(v.status if v else "info", text)
    cie = parts.get("cie171")
    if cie:
        n = len(cie["cases"])
        v = _checks_verdict(checks, ("cie171",), "CIE 171 record")
        text = (f"{_plural(n, 'case')}: " + (v.text if v else "no record"))
        if cie["flagged"]:
            text += (f"; {_plural(cie['flagged'], 'printed value')} of the standard lie further from the exact values "
                     "than their printed precision explains")
        out["cie171"] = Verdict(v.status if v else "info", text)
    energy = parts.get("energy")
    if energy:
        n = len(energy.get("table") or [])
        gaining = energy.get("gaining", 0)
        furnace = energy.get("furnace") or {}
        wf_bad = sum(1 for f in furnace.get("failed") or [] if f)
        bits = []
        if n:
            bits.append(f"{_plural(n, 'BRDF parameter set')} analysed: {n - gaining} "
                        f"{'conserves' if n - gaining == 1 else 'conserve'} energy, {gaining} {'gains' if gaining == 1 else 'gain'}")
            worst = _worst_excess(energy)
            if worst and largest(worst["excess"]) > 0:
                bits[-1] += f" (worst: {worst['brdf']}, {worst['params']}, albedo excess {fmt(largest(worst['excess']))})"
        if furnace.get("rows"):
            nf = len(furnace["rows"])
            bits.append(f"white furnace: {nf - wf_bad} of {_plural(nf, 'Mitsuba albedo')} agree with lightlab's")
        audit = energy.get("audit") or {}
        audit_bad = 0
        if audit:
            audit_bad = len({r["brdf"] + r["params"] for r in audit["rows"] if r["passed"] is False})
            bits.append(f"sampling audit: {audit['brdfs'] - audit_bad} of {_plural(audit['brdfs'], 'BRDF')} named with "
                        "--brdf consistent" + (f", {audit_bad} not" if audit_bad else ""))
        named_bad = [c for c in checks if c["scene"] == "(--brdf)" and c["status"] != "pass"]
        status = "fail" if wf_bad or audit_bad or named_bad else ("finding" if gaining else "pass")
        out["energy"] = Verdict(status, "; ".join(bits) or "no energy measured")
    images = parts.get("images")
    if images:
        n = len(images["comparisons"])
        bad = images["failed"]
        text = (f"{bad} of {_plural(n, 'image comparison')} fail" if bad else
                f"all {_plural(n, 'image comparison')} pass" if n > 1 else "the image comparison passes") \
            if n else "no image was compared with Mitsuba"
        if images["renders"]:
            text += f"; {_plural(len(images['renders']), 'lightlab render')} without a Mitsuba counterpart"
        out["images"] = Verdict("fail" if bad else ("pass" if n else "info"), text)
    colour = parts.get("colour")
    if colour:
        cc = colour["counts"]
        text = f"{_plural(cc['items'], 'colour')}, {cc['outside']} outside sRGB (flagged, not clipped)"
        if colour["checks"]:
            text += f"; {cc['checks_passed']} of {_plural(len(colour['checks']), 'published value')} reproduced"
        out["colour"] = Verdict("fail" if cc["checks_failed"] else ("pass" if colour["checks"] else "info"), text)
    shading = parts.get("shading")
    if shading:
        v = _checks_verdict(checks, ("shading",), "shading check")
        out["shading"] = v or Verdict("info", "no shading check declared")
    evt = parts.get("error_vs_time")
    if evt:
        targets = [t for e in evt["entries"] for t in e.get("targets") or []]
        missed = [t for t in targets if t.get("met") is False]
        unknown = [t for t in targets if t.get("met") is None]
        rows = _speedup_rows(evt)
        text = f"{_plural(len(evt['entries']), 'measurement')}"
        if rows:
            low = min(as_float(r["speedup"]) for r in rows)
            text += f"; lightlab reaches {fmt_level(SPEEDUP_LEVEL)} relative L2 at least {fmt(low)}× sooner than Mitsuba"
        if targets:
            text += f"; {len(targets) - len(missed) - len(unknown)} of {_plural(len(targets), 'speed target')} met"
        if missed:
            text += " (speed targets are goals for lightlab's renderer, reported beside the checks, not among them)"
        status = "finding" if missed else ("n/e" if unknown else ("pass" if targets else "info"))
        out["error-vs-time"] = Verdict(status, text)
    st = parts.get("stability")
    if st:
        c = st["counts"]
        n = c["ok"] + c["fail"]
        text = (f"lightlab: {c['ok']} of {_plural(n, 'case')} within tolerance; "
                f"{_plural(st['mitsuba_findings'], 'finding')} about Mitsuba and "
                f"{_plural(st['float32_findings'], 'finding')} about lightlab's float32 mode (data)")
        out["stability"] = Verdict("fail" if c["fail"] else "pass", text)
    sens = parts.get("sensitivity")
    if sens:
        planted = bool(sens.get("faults"))
        out["sensitivity"] = Verdict("fail" if sens["failed"] else ("pass" if planted else "info"), sens["verdict"])
    return out


def attention(summary: dict, limit: int = ATTENTION_ROWS) -> dict:
    """The checks that did not pass (failed, errors, not evaluated: in that order), at most
    ``limit`` of them, and how many more there are."""
    bad = [c for c in summary["checks"] if c["status"] != "pass"]
    return {"rows": bad[:limit], "more": max(len(bad) - limit, 0), "total": len(bad)}


def overview(parts: dict) -> dict:
    """The first screen: :func:`attention`, :func:`headlines` and :func:`section_verdicts`."""
    return {"attention": attention(parts["summary"]), "headlines": headlines(parts),
            "verdicts": section_verdicts(parts)}


