"""
Sweep page
==========

The page of ``lightlab sweep BRDF --grid ...`` (``DIR/index.html`` beside ``DIR/sweep.json``): the
verdict over the whole grid in a sentence, the figures with labels and units, the heat map of the
largest directional albedo over the first two grid axes (max albedo − 1 on a diverging scale centred
on 1, the energy-conserving boundary as its zero contour; with one axis, max albedo − 1 against the
parameter), the incidence of each maximum (the worst direction), and a table of the points, those
that gain energy first. Self-contained and offline like the report, written with the report's
stylesheet and number format (:func:`lightlab.report.sections.fmt`).

Grid axes with a single value are drawn as fixed (they name the plot); with more than two axes
that vary, one heat map per combination of the others' values (at most
:data:`lightlab.report.plots.SWEEP_PANELS`, the page says when some are left out).

- :func:`render_sweep_page`, :func:`build_sweep_page`; :data:`SHOWN_ROWS`.
"""

from __future__ import annotations

import html
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.checks.energy.engine import ENERGY_TOLERANCE
from lightlab.report import plots
from lightlab.report.energy_page import STYLESHEET, write_page
from lightlab.report.sections import as_float, fmt, fmt_level, param_label

__all__ = ["render_sweep_page", "build_sweep_page", "SHOWN_ROWS"]

SHOWN_ROWS = 50
"""Rows of the points table shown unfolded (the points that gain energy or failed, largest excess
first); a sweep with more points has them all in a fold below."""

SWEEP_STYLE = """/* the sweep page's figures (after the report's stylesheet) */
figure.sweep { margin: 8px 0 14px; min-width: 0; }
figure.sweep.one { max-width: 560px; flex: 0 1 560px; }
figure.sweep .plot { max-width: 560px; flex: 1 1 440px; min-width: 0; }
figure.sweep .plot svg { width: 100%; height: auto; display: block; }
/* small multiples at their own size (side by side where two fit), never wider than the page */
figure.sweep .plot.wide-plot { max-width: 100%; flex: 0 1 auto; }
figure.sweep .plot.wide-plot svg { width: auto; max-width: 100%; }
figure.sweep figcaption { max-width: 1100px; }
#figures td:first-child { white-space: nowrap; }
"""
"""Rules of this page only, inlined after :data:`lightlab.report.energy_page.STYLESHEET`."""

_SCALE_WORDS = {"log": "evenly spaced in log", "linear": "evenly spaced", "list": "as listed"}


def _esc(x: Any) -> str:
    return html.escape(str(x))


def _value(v: Any, scale: str) -> str:
    """A grid value: a listed one as written (``0.2``, ``separable``), a spaced one by :func:`fmt`."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    return f"{v:g}" if scale == "list" else fmt(v)


def _where(params: dict, grid: list[dict]) -> str:
    """``exponent = 8.60, kd = 0.2``: a point's grid parameters (axes with one value left out)."""
    scales = {a["name"]: a.get("scale", "list") for a in grid}
    shown = [a["name"] for a in grid if len(a["values"]) > 1] or [a["name"] for a in grid]
    return ", ".join(f"{k} = {_value(params.get(k), scales[k])}" for k in shown)


def _number(x: Any) -> float:
    v = as_float(x)
    return math.nan if v is None else v


def _excess(p: dict) -> float:
    """A point's max albedo − 1 as a sort key (a missing or NaN figure last)."""
    e = _number(p["excess"])
    return -math.inf if math.isnan(e) else e


def _at(axis: dict, i: int) -> str:
    """``kd = 0.5``: an axis at its ``i``-th value."""
    return f"{axis['name']} = {_value(axis['values'][i], axis.get('scale', 'list'))}"


def _axis_text(a: dict) -> str:
    values = a["values"]
    scale = a.get("scale", "list")
    if scale == "list" or len(values) <= 3:
        return f"{a['name']}: " + ", ".join(_value(v, scale) for v in values)
    return (f"{a['name']}: {len(values)} values from {_value(values[0], scale)} to {_value(values[-1], scale)}, "
            f"{_SCALE_WORDS.get(scale, scale)}")


def _sentence(doc: dict) -> tuple[str, str, str]:
    """(badge text, CSS class, the verdict sentence) of the whole sweep."""
    s = doc["summary"]
    points, errors = doc["points"], doc["errors"]
    total = s["points"]
    failed = f"; {len(errors)} of {total} points failed (listed below)" if errors else ""
    worst = max(points, key=_excess, default=None)
    if worst is None:
        return "NOT EVALUATED", "fail", f"No point was evaluated: all {total} failed"
    at = f"at {_where(worst['params'], doc['grid'])}, θi = {fmt(worst['argmax_deg'])}°"
    if s["gains"]:
        return ("GAINS", "finding",
                f"Gains energy at {s['gains']} of {total} points: the largest directional albedo is "
                f"{fmt(worst['max_albedo'])} (max albedo − 1 = {fmt(worst['excess'])}) {at}{failed}")
    within = (f"largest max albedo − 1: {fmt(worst['excess'])}, {at}"
              + (", within the quadrature's tolerance" if _number(worst["excess"]) > 0 else ""))
    if errors:
        return ("INCOMPLETE", "fail",
                f"Conserves energy at the {len(points)} points evaluated ({within}){failed}")
    return "CONSERVES", "pass", f"Conserves energy at all {total} points ({within})"


def _fields(points: list[dict], grid: list[dict]) -> dict[str, np.ndarray]:
    """Every point's figures on the grid, indexed by grid position (NaN where a point failed)."""
    shape = tuple(len(a["values"]) for a in grid)
    out = {k: np.full(shape, np.nan) for k in ("excess", "margin", "argmax")}
    for p in points:
        i = tuple(p["index"])
        e = _number(p["excess"])
        out["excess"][i] = e
        out["margin"][i] = e - _number(p.get("tolerance", ENERGY_TOLERANCE))
        out["argmax"][i] = _number(p["argmax_deg"])
    return out


def _plots(doc: dict) -> tuple[str, str, int]:
    """The figures' SVG in their HTML (heat map or curve, the worst direction), their caption, and
    how many grid axes they span (1: a curve, 2: heat maps)."""
    grid = doc["grid"]
    if not grid:
        return "", "", 0
    fields = _fields(doc["points"], grid)
    varying = [k for k, a in enumerate(grid) if len(a["values"]) > 1] or [0]
    fixed = [k for k in range(len(grid)) if k not in varying]
    # drop the axes of a single value: the fields over the varying axes only
    take = tuple(slice(None) if k in varying else 0 for k in range(len(grid)))
    f = {k: v[take] for k, v in fields.items()}
    fixed_text = ", ".join(_at(grid[k], 0) for k in fixed)
    tol = ENERGY_TOLERANCE
    boundary = ("The black line is the energy-conserving boundary, max albedo = 1: a point gains energy where "
                f"max albedo − 1 exceeds max(its quadrature error estimate, {fmt_level(tol)}).")
    gainers = int(np.sum(f["margin"] > 0))
    if len(varying) == 1:
        x = grid[varying[0]]
        title = f"{doc['brdf']}: max albedo − 1 against {x['name']}" + (f" ({fixed_text})" if fixed_text else "")
        svg = plots.sweep_curve(x, f["excess"], f["margin"], f["argmax"], tol, title)
        scale = {"log": "log", "linear": "linear"}.get(x.get("scale"), "listed")
        caption = (f"<b>Max albedo − 1 against {_esc(x['name'])}</b> ({scale} axis; "
                   f"the y axis is logarithmic beyond ±{_esc(fmt_level(tol))}, linear inside, so that gains from "
                   f"{_esc(fmt_level(tol))} to 0.1 read alike). {_esc(boundary)} The shaded band is the gain region; "
                   "the strip colours each point by its verdict (red gains, blue conserves, grey failed). "
                   "Below: the incidence θi at which each point's albedo is largest (its worst direction).")
        return f'<div class="plot" id="heat-map">{svg}</div>', caption + _constant_argmax(f["argmax"]), 1
    xk, yk = varying[0], varying[1]
    others = varying[2:]
    combos = list(itertools.product(*(range(len(grid[k]["values"])) for k in others)))
    note = None
    if len(combos) > plots.SWEEP_PANELS:
        names = ", ".join(str(grid[k]["name"]) for k in others)
        note = f"the first {plots.SWEEP_PANELS} of {len(combos)} combinations of {names}"
        combos = combos[:plots.SWEEP_PANELS]
    panels, arg_panels = [], []
    for combo in combos:
        # the field over (y, x) at these values of the other axes
        sel = [slice(None)] * len(varying)
        for k, i in zip(others, combo):
            sel[varying.index(k)] = i
        sub = {k: v[tuple(sel)].T for k, v in f.items()}  # (x, y) -> rows y, columns x
        label = ", ".join(_at(grid[k], i) for k, i in zip(others, combo))
        suffix = f" ({fixed_text})" if fixed_text else ""
        panels.append({"title": label or f"{doc['brdf']}: max albedo − 1{suffix}", "excess": sub["excess"],
                       "margin": sub["margin"]})
        arg_panels.append({"title": label or f"{doc['brdf']}: θi of the maximum", "argmax": sub["argmax"],
                           "margin": sub["margin"]})
    x, y = grid[xk], grid[yk]
    heat = plots.sweep_maps(x, y, panels, tol, note=note)
    worst = plots.sweep_argmax_maps(x, y, arg_panels, note=note)
    wide = " wide-plot" if len(panels) > 1 else ""
    where = ("one heat map per value of " + ", ".join(_esc(grid[k]["name"]) for k in others) + " (small multiples"
             + (f"; {_esc(note)} drawn" if note else "") + "); ") if others else ""
    evaluated = int(np.isfinite(f["margin"]).sum())
    none = ("" if 0 < gainers < evaluated else
            f" No boundary is drawn: {'every' if gainers else 'no'} point gains energy.")
    caption = (f"<b>Left: max albedo − 1 over {_esc(x['name'])} and {_esc(y['name'])}</b> ({where}red gains energy, "
               f"blue conserves; the colour scale is logarithmic beyond ±{_esc(fmt_level(tol))} and linear inside, "
               f"so that a gain of 1e-6 is coloured and distinct from conservation). {_esc(boundary)}{_esc(none)} "
               + ("Grey cells with a cross: failed points. " if doc["errors"] else "")
               + "<b>Right: the incidence θi of each point's maximum</b> (its worst direction).")
    figures = (f'<div class="plots"><div class="plot{wide}" id="heat-map">{heat}</div>'
               f'<div class="plot{wide}" id="argmax-map">{worst}</div></div>')
    return figures, caption + _constant_argmax(f["argmax"]), 2


def _constant_argmax(argmax: np.ndarray) -> str:
    """`` Every maximum is at θi = 0°.`` where all the evaluated points agree."""
    a = argmax[np.isfinite(argmax)]
    return f" Every maximum is at θi = {_esc(fmt(float(a[0])))}°." if a.size > 1 and np.all(a == a[0]) else ""


def _row(p: dict, grid: list[dict]) -> str:
    """One point's row: its verdict badge, its grid values, its figures (a failed one: its error)."""
    cells = "".join(f"<td class='n'>{_esc(_value(p['params'].get(a['name']), a.get('scale', 'list')))}</td>"
                    for a in grid)
    if "error" in p:
        return (f"<tr class='fail'><td><span class='badge fail'>FAILED</span></td>{cells}"
                f"<td class='detail' colspan='5'>{_esc(p['error'])}</td></tr>")
    gains = p["verdict"] != "conserving"
    badge = "<span class='badge gain'>GAINS</span>" if gains else "<span class='badge pass'>OK</span>"
    figures = "".join(f"<td class='n'>{_esc(fmt(v))}</td>" for v in
                      (p["max_albedo"], p["excess"], p["argmax_deg"], p["error_estimate"], p["hemispherical_albedo"]))
    return f"<tr class='{'gain' if gains else ''}'><td>{badge}</td>{cells}{figures}</tr>"


def _table(rows: list[dict], grid: list[dict], tid: str) -> str:
    head = ("<th>verdict</th>" + "".join(f"<th class='n'>{_esc(a['name'])}</th>" for a in grid)
            + "".join(f"<th class='n'>{h}</th>" for h in ("max albedo", "max albedo − 1", "θi of max (°)",
                                                          "error estimate", "hemispherical albedo")))
    body = "".join(_row(p, grid) for p in rows)
    return f"<table class='fit' id='{tid}'><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _points(doc: dict) -> str:
    """The points: those that gain energy (largest excess first), the failed ones, the conserving
    ones (nearest to gaining first); more than :data:`SHOWN_ROWS` folded."""
    grid = doc["grid"]
    gains = sorted((p for p in doc["points"] if p["verdict"] != "conserving"), key=_excess, reverse=True)
    keeps = sorted((p for p in doc["points"] if p["verdict"] == "conserving"), key=_excess, reverse=True)
    failed = list(doc["errors"])
    ordered = gains + failed + keeps
    n = len(ordered)
    groups = [(len(gains), "gain energy", "largest max albedo − 1 first"), (len(failed), "failed", "in grid order"),
              (len(keeps), "conserve energy", "nearest to gaining first")]
    groups = [g for g in groups if g[0]]
    if len(groups) == 1:
        order = f"all {groups[0][0]} {groups[0][1]} ({groups[0][2]})"
    else:
        order = "the " + ", then the ".join(f"{k} that {verb} ({how})" for k, verb, how in groups)
    if n <= SHOWN_ROWS:
        return (f"<h2>The {n} points</h2><p class='lead'>{_esc(order[0].upper() + order[1:])}.</p>"
                f"{_table(ordered, grid, 'points-table')}")
    top = (gains + failed)[:SHOWN_ROWS]
    shown = ""
    if top:
        what = "gain energy" + (" or failed" if failed else "") if gains else "failed"
        more = f" (the first {len(top)} of {len(gains) + len(failed)})" if len(gains) + len(failed) > len(top) else ""
        shown = (f"<h2>Points that {what}{more}</h2>{_table(top, grid, 'points-table')}")
    else:
        shown = "<h2>Points</h2><p class='lead'>No point gains energy or failed.</p>"
    return (f"{shown}<details class='long-table' id='all-points'><summary>All {n} points: {_esc(order)}</summary>"
            f"{_table(ordered, grid, 'all-points-table')}</details>")


def render_sweep_page(doc: dict) -> str:
    """The page's HTML for one :func:`lightlab.checks.energy.sweep.sweep_document` document.

    Examples
    --------
    >>> p = {"max_albedo": 1.075, "excess": 0.075, "argmax_deg": 0.0, "error_estimate": 1e-12, "tolerance": 1e-7,
    ...      "verdict": "gains energy", "hemispherical_albedo": 0.7}
    >>> doc = {"brdf": "normalized-blinn-phong", "fixed": {}, "angles_deg": None,
    ...     "grid": [{"name": "exponent", "values": [8.0, 1e6], "scale": "log"}],
    ...     "points": [{"id": "sweep/0", "index": [0], "params": {"exponent": 8.0}, **p},
    ...                {"id": "sweep/1", "index": [1], "params": {"exponent": 1e6}, **p, "excess": 1e-6,
    ...                 "max_albedo": 1.000001}], "errors": [],
    ...     "summary": {"points": 2, "evaluated": 2, "gains": 2, "conserving": 0, "errors": 0,
    ...                 "max_excess": 0.075, "worst": "sweep/0", "verdict": "gains energy"},
    ...     "execution": {"where": "this process (serial)", "worker_processes": 1, "resumed": 0, "seconds": 0.5}}
    >>> page = render_sweep_page(doc)
    >>> "Gains energy at 2 of 2 points" in page, "exponent = 8, θi = 0°" in page, "max_albedo" in page, "None" in page
    (True, True, False, False)
    """
    s = doc["summary"]
    grid = doc["grid"]
    badge, tone, sentence = _sentence(doc)
    badge_class = {"finding": "gain", "pass": "pass", "fail": "fail"}[tone]
    figures_html, caption, spans = _plots(doc)
    worst = max(doc["points"], key=_excess, default=None)
    ex = doc.get("execution") or {}
    fixed = doc.get("fixed") or {}
    angles = doc.get("angles_deg")
    figures = [
        ("points", str(s["points"]), "; ".join(_axis_text(a) for a in grid)),
        ("gaining energy", str(s["gains"]), f"max albedo − 1 above max(error estimate, {fmt_level(ENERGY_TOLERANCE)})"),
        ("conserving", str(s["conserving"]), "max albedo ≤ 1 within that tolerance"),
        ("failed", str(s["errors"]), "the analysis raised at these points (their messages are in the table)"),
        ("largest max albedo − 1", fmt(worst["excess"]) if worst else "—",
         f"at {_where(worst['params'], grid)}, θi = {fmt(worst['argmax_deg'])}°" if worst else "no point was evaluated"),
        ("fixed parameters (--param)", param_label(fixed) if fixed else "none", "shared by every point" if fixed
         else "the BRDF's defaults, except the grid's"),
        ("incidence angles", ", ".join(f"{fmt(a)}°" for a in angles) if angles else "the engine's own sweep",
         "where each point's albedo is evaluated" if angles else "dense in θi; the maximum is refined"),
        ("where it ran", str(ex.get("where", "—")), "how the points were run (not a result)"),
        ("worker processes", fmt(ex.get("worker_processes")), ""),
        ("run time (s)", fmt(ex.get("seconds")), "changes from one run to the next"),
    ]
    if ex.get("resumed"):
        figures.append(("points from --resume", fmt(ex["resumed"]), "read back from an earlier, interrupted run"))
    fig_rows = "".join(f"<tr><td>{_esc(k)}</td><td class='n'>{_esc(v)}</td><td class='detail'>{_esc(d)}</td></tr>"
                       for k, v, d in figures)
    table = ("<table class='fit' id='figures' style='max-width: {}'><thead><tr><th>figure</th><th class='n'>value</th>"
             "<th>meaning</th></tr></thead><tbody>{}</tbody></table>")
    plot = (f"<figure class='sweep{' one' if spans == 1 else ''}' id='sweep-plots'>{figures_html}"
            f"<figcaption>{caption}</figcaption></figure>")
    if spans == 1:  # the curve and the figures side by side
        body = f"<div class='plots'>{plot}<div><h2>Figures</h2>{table.format('640px', fig_rows)}</div></div>"
    else:
        body = f"{plot}<h2>Figures</h2>{table.format('980px', fig_rows)}"
    brdf = doc["brdf"]
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<title>lightlab sweep: {_esc(brdf)}: {_esc(s['verdict'])}</title><link rel="icon" href="data:,">
<style>
{STYLESHEET.read_text()}
{SWEEP_STYLE}
</style></head><body><main>
<h1>lightlab sweep: {_esc(brdf)}</h1>
<p class="verdict-line {tone}" id="verdict"><span class="badge {badge_class}">{badge}</span>
{_esc(sentence)}.</p>
<p class="lead">At every point of the grid, the directional albedo ρ(θi) = ∫ f cos θo dωo by deterministic quadrature
over the incidence θi, and its maximum: a BRDF conserves energy when ρ ≤ 1 at every incidence.</p>
{body}
{_points(doc)}
<p class="muted">Every figure at full precision: <code>sweep.json</code> beside this page.</p>
</main></body></html>
"""


def build_sweep_page(doc: dict, path: Path) -> Path:
    """Write the page of one sweep document to ``path``.

    Raises
    ------
    LightlabError
        The folder of ``path`` does not exist.
    """
    return write_page(path, render_sweep_page(doc), str(path))
