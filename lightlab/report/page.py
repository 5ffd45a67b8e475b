"""
The report page
===============

:func:`build_page` turns a results document (and the EXR artefacts it references) into one
self-contained, offline ``index.html``: inline CSS, a few lines of inline JavaScript, plots as inline
SVG, images as relative PNG links written next to their EXR files. Nothing on the page asks the
network for anything.

Order of work: every section is computed and every artefact read and tone-mapped first; only then
are the PNG previews written and the page written to a temporary file that replaces ``index.html``
in one rename. A missing or corrupted artefact therefore raises :class:`LightlabError` naming the
file before anything in the folder changes.

- :func:`build_page`, :func:`render_html`, :func:`image_section`, :func:`default_zoom`.
"""

from __future__ import annotations

import datetime as _dt
import math
from pathlib import Path
from urllib.parse import quote

from lightlab.errors import LightlabError
from lightlab.io import replace_atomically
from lightlab.report import images as previews
from lightlab.report import sections
from lightlab.report.cie171 import cie171 as cie171_section
from lightlab.report.overview import overview

__all__ = ["build_page", "render_html", "image_section", "default_zoom", "ZOOMS"]

TEMPLATES = Path(__file__).with_name("templates")
ZOOMS = (1, 2, 4, 8, 16)
"""Integer zoom factors of the pixelated image previews."""
ZOOM_TARGET_PX = 256
"""The default zoom is the largest that keeps the widest preview within this many CSS pixels."""


def _url(rel: str) -> str:
    """A relative URL for a POSIX path (each segment percent-encoded)."""
    return "/".join(quote(part) for part in rel.split("/"))


def _seconds(x) -> str:
    """Wall time for people: µs, ms, s, or min and s.

    Examples
    --------
    >>> [_seconds(v) for v in (None, 2e-5, 0.0123, 4.5, 125.0)]
    ['—', '20 µs', '12.3 ms', '4.50 s', '2 min 5 s']
    >>> _seconds(28.2861), _seconds(13356.3)
    ('28.3 s', '222 min 36 s')
    """
    v = sections.as_float(x)
    if v is None or not math.isfinite(v):
        return "—"
    if v < 1e-3:
        return f"{sections.fmt(v * 1e6)} µs"
    if v < 1:
        return f"{sections.fmt(v * 1e3)} ms"
    if v < 60:
        return f"{sections.fmt(v)} s"
    return f"{int(v // 60)} min {v - 60 * (v // 60):.0f} s"


def _created(stamp) -> str:
    """The run's time for people: ``2026-12-18 17:06 UTC`` from an ISO 8601 stamp (as it is when
    it does not parse).

    >>> _created("2026-12-18T17:06:57+00:00"), _created(None)
    ('2026-12-18 17:06 UTC', '')
    """
    if not stamp:
        return ""
    try:
        t = _dt.datetime.fromisoformat(str(stamp))
    except ValueError:
        return str(stamp)
    if t.utcoffset() is not None:
        t = t.astimezone(_dt.timezone.utc)
        return t.strftime("%Y-%m-%d %H:%M UTC")
    return t.strftime("%Y-%m-%d %H:%M")


def default_zoom(width: int) -> int:
    """The largest of :data:`ZOOMS` that keeps an image of ``width`` pixels within
    :data:`ZOOM_TARGET_PX` CSS pixels (1 for wider images).

    Examples
    --------
    >>> default_zoom(8), default_zoom(32), default_zoom(96), default_zoom(1024)
    (16, 8, 2, 1)
    """
    return max([z for z in ZOOMS if width * z <= ZOOM_TARGET_PX] or [1])


def image_section(doc: dict, folder: Path) -> tuple[dict | None, list[previews.Preview]]:
    """The image comparisons (lightlab | Mitsuba | difference | z, failing images first) and the
    lightlab-only renders of analytic-only scenes, with the previews to write."""
    comparisons, renders, pending = [], [], []
    for si, s in enumerate(doc.get("scenes", [])):
        for ii, entry in enumerate(s.get("images") or []):
            if not isinstance(entry, dict) or not entry.get("lightlab"):
                continue
            note = sections.scene_notes(s)
            if entry.get("mitsuba"):
                plan = previews.plan_comparison(folder, entry)
                pending += [plan[k] for k in ("lightlab", "mitsuba", "diff", "z") if plan[k] is not None]
                comparisons.append({
                    "scene": note, "camera": entry.get("camera", f"camera {ii}"), "entry": entry,
                    "passed": entry.get("passed"),
                    "src": {k: _url(plan[k].rel) for k in ("lightlab", "mitsuba", "diff", "z") if plan[k] is not None},
                    **{k: plan[k] for k in ("exposure", "white", "diff_scale", "diff_max", "z_clip", "z_threshold",
                                            "z_max", "width", "height")},
                    "order": (0 if entry.get("passed") is False else 1, si, ii)})
            else:
                plan = previews.plan_render(folder, entry)
                pending.append(plan["lightlab"])
                renders.append({"scene": note, "camera": entry.get("camera", f"camera {ii}"), "entry": entry,
                                "src": _url(plan["lightlab"].rel), "exposure": plan["exposure"],
                                "white": 2.0 ** -plan["exposure"], "width": plan["width"], "height": plan["height"]})
    if not comparisons and not renders:
        return None, []
    comparisons.sort(key=lambda c: c["order"])
    for c in comparisons + renders:
        c["zoom"] = default_zoom(c["width"])
    return {"comparisons": comparisons, "renders": renders, "zooms": ZOOMS,
            "stops": previews.colour_stops(), "cmap": previews.DIVERGING,
            "exposure_percentile": previews.EXPOSURE_PERCENTILE, "diff_percentile": previews.DIFF_PERCENTILE,
            "failed": sum(1 for c in comparisons if c["passed"] is False)}, pending


def _environment():
    from jinja2 import Environment, FileSystemLoader, StrictUndefined

    env = Environment(loader=FileSystemLoader(str(TEMPLATES)), autoescape=True, undefined=StrictUndefined,
                      trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    env.filters["num"] = sections.fmt
    env.filters["level"] = sections.fmt_level
    env.filters["secs"] = _seconds
    return env


def render_html(context: dict) -> str:
    """The page's HTML for a context of :func:`build_page` (autoescaped Jinja2)."""
    from markupsafe import Markup

    env = _environment()
    context = dict(context)
    context["css"] = Markup((TEMPLATES / "report.css").read_text())
    context["js"] = Markup((TEMPLATES / "report.js").read_text())
    return env.get_template("report.html.j2").render(**context)


def build_page(doc: dict, folder: Path) -> Path:
    """Build ``folder/index.html`` from a results document and the artefacts it references.

    Parameters
    ----------
    doc
        A results document (:mod:`lightlab.results`, schema version 1).
    folder
        The report folder: holds the artefacts the document's ``images`` name (paths relative to
        it); receives the PNG previews beside them and ``index.html``.

    Returns
    -------
    Path
        ``folder/index.html``.

    Raises
    ------
    LightlabError
        The folder does not exist, an artefact is missing or unreadable (the message names the
        file), or a file cannot be written. ``index.html`` is then left as it was.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise LightlabError(f"{folder}: report folder does not exist")
    if not isinstance(doc, dict) or not isinstance(doc.get("scenes"), list):
        raise LightlabError("build_page: not a lightlab results document (no 'scenes' list)")
    images, pending = image_section(doc, folder)
    summary = sections.summary(doc)
    context = {
        "doc": doc,
        "summary": summary,
        "laws": sections.laws(doc),
        "cie171": cie171_section(doc),
        "energy": sections.energy(doc),
        "images": images,
        "colour": sections.colour(doc),
        "shading": sections.shading_models(doc),
        "error_vs_time": sections.error_vs_time(doc),
        "stability": sections.stability(doc),
        "sensitivity": sections.sensitivity(doc),
        "environment": sections.environment(doc),
    }
    context["toc"] = [(sid, title) for sid, title, key in (
        ("summary", "Overview", "summary"), ("laws", "Inverse square and cosine law", "laws"),
        ("cie171", "CIE 171 test cases", "cie171"),
        ("energy", "Energy conservation", "energy"), ("images", "Image comparisons", "images"),
        ("colour", "Colour & photometry", "colour"), ("shading", "Shading models", "shading"),
        ("error-vs-time", "Error against run time", "error_vs_time"), ("stability", "Numerical stability", "stability"),
        ("sensitivity", "Sensitivity", "sensitivity"),
        ("environment", "Environment", "environment")) if context[key]]
    context["overview"] = overview(context)
    context["created"] = _created(doc.get("created"))
    html = render_html(context)
    previews.write_previews(folder, pending)
    out = folder / "index.html"
    try:
        return replace_atomically(out, lambda tmp: Path(tmp).write_text(html, encoding="utf-8"))
    except OSError as exc:
        raise LightlabError(f"{out}: cannot write the report page: {exc.strerror or exc}") from exc
