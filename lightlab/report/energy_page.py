"""
Energy page
===========

The page of ``lightlab energy BRDF --html FILE``: one BRDF's verdict in a sentence, its albedo
against incidence (inline SVG, the line at 1), the figures with labels and units, the per-angle
table and, with ``--furnace``, Mitsuba's white furnace beside lightlab's albedo. Self-contained and
offline like the report, and written with the report's stylesheet and number format
(:func:`lightlab.report.sections.fmt`).

- :func:`build_energy_page`, :func:`render_energy_page`.
"""

from __future__ import annotations

import html
from pathlib import Path

from lightlab.errors import LightlabError
from lightlab.io import write_text_atomically
from lightlab.report import plots
from lightlab.report.sections import fmt, largest, param_label

__all__ = ["build_energy_page", "render_energy_page", "write_page", "STYLESHEET"]

STYLESHEET = Path(__file__).with_name("templates") / "report.css"
"""The report's stylesheet, inlined into the energy pages (and the pytest plugin's index of them)."""


def _esc(x) -> str:
    return html.escape(str(x))


def render_energy_page(doc: dict) -> str:
    """The page's HTML for one :meth:`lightlab.checks.energy.engine.EnergyReport.to_dict` document
    (with ``white_furnace`` rows when the furnace ran).

    Examples
    --------
    >>> page = render_energy_page({"brdf": "lambert", "params": {"kd": 0.5}, "angles_deg": [0.0, 60.0],
    ...     "albedo": [0.5, 0.5], "albedo_error_estimate": [1e-16, 1e-16], "verdict": "conserving",
    ...     "max_albedo": 0.5, "argmax_deg": 0.0, "excess": -0.5, "hemispherical_albedo": 0.5,
    ...     "reciprocity_error": 0.0, "min_value": 0.159})
    >>> "lambert, kd = 0.5" in page, "{'kd'" in page, "max albedo − 1" in page, "-0.500" in page
    (True, False, True, True)
    """
    albedo = doc["albedo"]
    rgb = bool(albedo) and isinstance(albedo[0], list)
    channels = {c: [a[i] for a in albedo] for i, c in enumerate("RGB")} if rgb else {"albedo": albedo}
    label = f"{doc['brdf']}, {param_label(doc.get('params') or {})}"
    svg = plots.albedo_curves([(name, doc["angles_deg"], values) for name, values in channels.items()],
                              f"{label}: directional albedo")
    conserving = doc["verdict"] == "conserving"
    excess = largest(doc["excess"])
    sentence = (f"{'Conserves energy' if conserving else 'Gains energy' if doc['verdict'] == 'gains energy' else doc['verdict'].capitalize()}: "
                f"the largest directional albedo is {fmt(largest(doc['max_albedo']))} at θi = {fmt(doc['argmax_deg'])}°, "
                f"{'below' if excess <= 0 else 'above'} 1 by {fmt(abs(excess))}")
    figures = [("max albedo − 1", fmt(doc["excess"]), "positive: the BRDF reflects more than it receives"),
               ("at incidence θi", f"{fmt(doc['argmax_deg'])}°", ""),
               ("hemispherical albedo", fmt(doc["hemispherical_albedo"]), "cosine-weighted mean over incidence")
               if doc.get("hemispherical_albedo") is not None else
               ("hemispherical albedo", "not computed", "lightlab energy --hemispherical computes it"),
               ("reciprocity error", f"{fmt(doc['reciprocity_error'])} 1/sr", "largest |f(ωi, ωo) − f(ωo, ωi)|"),
               ("smallest f", f"{fmt(doc['min_value'])} 1/sr", "negative: not a BRDF"),
               ("quadrature error", fmt(max(largest(e) for e in doc["albedo_error_estimate"])),
                "largest error estimate of the albedo over the angles")]
    fig_rows = "".join(f"<tr><td>{_esc(k)}</td><td class='n'>{_esc(v)}</td><td class='detail'>{_esc(d)}</td></tr>"
                       for k, v, d in figures)
    head = "".join(f"<th class='n'>{_esc(c)}</th>" for c in (["θi (°)"] + [f"albedo {c}" for c in "RGB"] if rgb else
                                                              ["θi (°)", "albedo"]) + ["error estimate"])
    rows = "".join(
        "<tr class='{}'><td class='n'>{}</td>{}<td class='n'>{}</td></tr>".format(
            "gain" if largest(a) > 1 else "", fmt(t),
            "".join(f"<td class='n'>{fmt(v)}</td>" for v in (a if rgb else [a])), fmt(largest(e)))
        for t, a, e in zip(doc["angles_deg"], albedo, doc["albedo_error_estimate"]))
    furnace = ""
    if doc.get("white_furnace"):
        frows = "".join(
            f"<tr class='{'' if r['passed'] else 'fail'}'><td><span class='badge {'pass' if r['passed'] else 'fail'}'>"
            f"{'PASS' if r['passed'] else 'FAIL'}</span></td><td class='n'>{fmt(r['theta_deg'])}</td>"
            f"<td class='n'>{fmt(r['mitsuba'])}</td><td class='n'>{fmt(r['standard_error'])}</td>"
            f"<td class='n'>{fmt(r['lightlab'])}</td><td class='n'>{fmt(r['z'])}</td><td class='n'>{r['spp']}</td></tr>"
            for r in doc["white_furnace"])
        furnace = ("<h2>White furnace: Mitsuba's albedo against lightlab's</h2><table class='fit'><thead><tr><th>verdict</th>"
                   "<th class='n'>θi (°)</th><th class='n'>Mitsuba albedo</th><th class='n'>standard error</th>"
                   "<th class='n'>lightlab albedo</th><th class='n'>z</th><th class='n'>samples</th></tr></thead>"
                   f"<tbody>{frows}</tbody></table><p class='caption'>A row passes when |z| ≤ 4.</p>")
    badge = "pass" if conserving else "gain"  # the badge's colour (CSS class): green conserving, amber gaining
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<title>lightlab energy: {_esc(label)}: {_esc(doc['verdict'])}</title><link rel="icon" href="data:,">
<style>
{STYLESHEET.read_text()}
</style></head><body><main>
<h1>Energy conservation: {_esc(label)}</h1>
<p class="verdict-line {'pass' if conserving else 'finding'}"><span class="badge {badge}">{'CONSERVES' if conserving else 'GAINS'}</span>
{_esc(sentence)}.</p>
<p class="lead">Directional albedo ρ(θi) = ∫ f cos θo dωo by deterministic quadrature{' (RGB: one curve per channel)' if rgb else ''}.
A BRDF conserves energy when ρ ≤ 1 at every incidence.</p>
<div class="plots"><figure class="plot">{svg}</figure>
<table class="fit" style="max-width: 620px"><thead><tr><th>figure</th><th class="n">value</th><th>meaning</th></tr></thead><tbody>{fig_rows}</tbody></table></div>
{furnace}
<details class="long-table"><summary>Albedo at each of {len(doc['angles_deg'])} incidence angles</summary>
<table class="fit"><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table></details>
</main></body></html>
"""


def build_energy_page(doc: dict, path: Path) -> Path:
    """Write the page of one :meth:`lightlab.checks.energy.engine.EnergyReport.to_dict` document to ``path``.

    Raises
    ------
    LightlabError
        The folder of ``path`` does not exist.
    """
    return write_page(path, render_energy_page(doc), f"--html {path}")


def write_page(path: Path, page: str, named: str) -> Path:
    """Write a standalone page (this one, or the sweep's) atomically into an existing folder.

    Raises
    ------
    LightlabError
        The folder of ``path`` does not exist (``named``: how the message names the page).
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise LightlabError(f"{named}: folder {path.parent} does not exist")
    return write_text_atomically(path, page)
