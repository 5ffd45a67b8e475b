"""
Energy page
===========

The small page of ``lightlab energy BRDF --html FILE``: one BRDF's albedo against incidence (inline
SVG, the line at 1), the verdict and the per-angle table. Self-contained and offline like the
report.

- :func:`build_energy_page`.
"""

from __future__ import annotations

import html
from pathlib import Path

from lightlab.errors import LightlabError
from lightlab.io import write_text_atomically
from lightlab.report import plots

__all__ = ["build_energy_page"]


def build_energy_page(doc: dict, path: Path) -> Path:
    """Write the page of one :meth:`lightlab.checks.energy.engine.EnergyReport.to_dict` document to ``path``."""
    path = Path(path)
    if not path.parent.is_dir():
        raise LightlabError(f"--html {path}: folder {path.parent} does not exist")
    albedo = doc["albedo"]
    channels = {"albedo": albedo} if not albedo or not isinstance(albedo[0], list) else {
        c: [a[i] for a in albedo] for i, c in enumerate("RGB")}
    lines = [(name, doc["angles_deg"], values) for name, values in channels.items()]
    label = f"{doc['brdf']} {doc['params']}"
    svg = plots.albedo_curves(lines, f"{label}: directional albedo")
    rows = "".join(
        f"<tr><td>{a:g}</td><td>{html.escape(str(v))}</td><td>{html.escape(str(e))}</td></tr>"
        for a, v, e in zip(doc["angles_deg"], albedo, doc["albedo_error_estimate"]))
    verdict = html.escape(doc["verdict"])
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>lightlab energy: {html.escape(label)}</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:60em}}td,th{{padding:0 1em;text-align:right}}
.bad{{color:#b00}}.good{{color:#070}}</style></head><body>
<h1>Energy conservation: {html.escape(label)}</h1>
<p class="{'good' if doc['verdict'] == 'conserving' else 'bad'}"><b>{verdict}</b>: max albedo
{html.escape(str(doc['max_albedo']))} at {doc['argmax_deg']:.2f} degrees (excess {html.escape(str(doc['excess']))});
hemispherical albedo {html.escape(str(doc['hemispherical_albedo']))}; reciprocity error
{doc['reciprocity_error']:.3g} 1/sr; min f {doc['min_value']:.3g} 1/sr.</p>
{svg}
<table><tr><th>theta_i (deg)</th><th>albedo</th><th>error estimate</th></tr>{rows}</table>
</body></html>
"""

    return write_text_atomically(path, page)
