"""
Plots of the report
===================

Every plot of the page as an inline SVG string, drawn with matplotlib's object interface
(:class:`matplotlib.figure.Figure`, no pyplot state) on the non-interactive Agg/SVG backends.
Text stays text in the SVG (``svg.fonttype = "none"``: the browser's own sans-serif, no embedded or
downloaded fonts), the metadata block and date are left out, and element ids are salted so that
builds of the same document give the same page.

Colours are the Okabe-Ito palette (readable with the common colour-vision deficiencies): lightlab
blue circles, Mitsuba vermilion crosses, closed forms black lines.

- :func:`to_svg`, :func:`power_label`; :func:`falloff`, :func:`cosine_law`, :func:`residuals`, :func:`radiance_invariance`,
  :func:`albedo_curves`, :func:`normalisations`, :func:`max_albedo`, :func:`shading`,
  :func:`error_vs_time`, :func:`error_vs_time_panels` (small multiples), :func:`chromaticity` (the CIE 1931 xy diagram); :data:`ZERO_FLOOR`.
- Parameter sweeps (``lightlab sweep``): :func:`sweep_maps` (max albedo − 1 over two grid axes, the
  energy-conserving boundary as a contour; small multiples over the other axes), :func:`sweep_argmax_maps`
  (the incidence of the maximum), :func:`sweep_curve` (one axis: max albedo − 1 against the
  parameter on a symmetric-log axis, a verdict strip, the incidence of the maximum).

References
----------
- Okabe, Ito, "Color Universal Design", 2008, the eight-colour palette.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
from typing import Any, Iterator, Sequence

import contourpy
import matplotlib
import numpy as np

matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402  (after the backend is chosen)
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.colors import ListedColormap, Normalize, SymLogNorm  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
from matplotlib.ticker import FixedLocator, FuncFormatter  # noqa: E402

__all__ = ["to_svg", "power_label", "falloff", "cosine_law", "residuals", "radiance_invariance", "albedo_curves",
           "normalisations", "max_albedo", "shading", "error_vs_time", "chromaticity", "ZERO_FLOOR", "LOCUS_TICKS_NM",
           "LIGHTLAB", "MITSUBA", "colour_map", "sweep_maps", "sweep_argmax_maps", "sweep_curve", "signed_power_label",
           "SWEEP_PANELS"]

LIGHTLAB = "#0072B2"
MITSUBA = "#D55E00"
CLOSED = "#000000"
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000")
SHADING_COLOURS = {"flat": "#D55E00", "gouraud": "#009E73", "phong": "#0072B2"}

ZERO_FLOOR = 1e-17
"""Relative errors that are exactly 0 are drawn at this value on log axes (said in the captions)."""

_RC = {
    "svg.fonttype": "none",
    "svg.hashsalt": "lightlab-report",
    "font.family": "sans-serif",
    "font.size": 8.5,
    "axes.titlesize": 9,
    "axes.labelsize": 8.5,
    "legend.fontsize": 7.5,
    "legend.frameon": False,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.color": "#dddddd",
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.3,
    "lines.markersize": 5,
}


def colour_map(name: str, n: int = 255):
    """matplotlib's colour map ``name`` resampled to ``n`` entries (call it on values in [0, 1] for RGBA).

    Examples
    --------
    >>> [round(float(c), 3) for c in colour_map("RdBu_r")(0.5)[:3]]
    [0.969, 0.969, 0.969]
    """
    return matplotlib.colormaps[name].resampled(n)


@contextlib.contextmanager
def _figure(width: float = 5.0, height: float = 3.2) -> Iterator[Figure]:
    with matplotlib.rc_context(_RC):
        fig = Figure(figsize=(width, height), layout="constrained")
        yield fig


def to_svg(fig: Figure) -> str:
    """The ``<svg>`` element of a figure (no XML prolog, DOCTYPE or metadata block), for inlining.

    Examples
    --------
    >>> with _figure(1, 1) as fig:
    ...     _ = fig.add_subplot().plot([0, 1], [0, 1])
    ...     text = to_svg(fig)
    >>> text.startswith("<svg"), "<metadata" in text, "http://purl" in text
    (True, False, False)
    """
    buf = io.StringIO()
    # numpy's print options too: matplotlib names clip paths by a hash of their bounds' repr, and
    # colour-science (imported by lightlab.physics.colour) switches numpy to its 1.13 repr process-wide
    with matplotlib.rc_context(_RC), np.printoptions(legacy=False):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None, "Format": None, "Type": None})
    text = buf.getvalue()
    text = text[text.find("<svg"):]
    text = re.sub(r"<metadata>.*?</metadata>\s*", "", text, flags=re.S)
    return text.strip()


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def power_label(value: float, _pos: object = None) -> str:
    """A log-axis tick label as plain text, ``10⁻⁴`` (matplotlib's mathtext labels cost a
    parser run each); non-powers of ten as ``%g``.

    Examples
    --------
    >>> power_label(1e-4), power_label(1.0), power_label(100.0), power_label(3.0)
    ('10⁻⁴', '1', '100', '3')
    """
    if not value > 0 or not math.isfinite(value):
        return ""
    e = math.log10(value)
    if abs(e - round(e)) > 1e-9:
        return f"{value:g}"
    n = int(round(e))
    if 0 <= n <= 2:
        return f"{10 ** n:d}"
    return "10" + str(n).translate(_SUPERSCRIPT)


def _log(ax, axis: str) -> None:
    """Log scale on ``axis`` ("x" or "y") with plain-text power-of-ten labels."""
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_formatter(FuncFormatter(power_label))

    def minor(value: float, _pos: object = None) -> str:
        # label 2 and 5 times a power of ten when the axis spans two decades or less
        lo, hi = sorted(target.get_view_interval())
        if not (lo > 0 and hi / lo <= 100.0 and value > 0):
            return ""
        mantissa = value / 10 ** math.floor(math.log10(value) + 1e-12)
        return f"{value:g}" if abs(mantissa - round(mantissa)) < 1e-9 and round(mantissa) in (2, 5) else ""

    target.set_minor_formatter(FuncFormatter(minor))


def _floor(values: Sequence[float]) -> list[float]:
    return [v if v > 0 else ZERO_FLOOR for v in values]


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best")


def _finish(ax, xlabel: str, ylabel: str, title: str, xlim: tuple[float, float] | None = None) -> None:
    """Axis labels, the x range, the title and the legend (where something is labelled)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if xlim is not None:
        ax.set_xlim(*xlim)
    ax.set_title(title)
    _legend(ax)


def falloff(ll: tuple[list, list], mi: tuple[list, list] | None, intensity: float | None, title: str) -> str:
    """E against d on log-log axes: lightlab and Mitsuba markers, the closed form ``I / d^2`` line."""
    with _figure(5.0, 3.3) as fig:
        ax = fig.add_subplot()
        ds = list(ll[0]) + (list(mi[0]) if mi else [])
        if intensity is not None and ds:
            lo, hi = min(ds), max(ds)
            xs = [lo * (hi / lo) ** (k / 64) for k in range(65)] if hi > lo else [lo]
            ax.plot(xs, [intensity / (x * x) for x in xs], "-", color=CLOSED, lw=1.0,
                    label=f"closed form E = I/d², I = {intensity:.6g} W/sr")
        ax.plot(ll[0], ll[1], "o", mfc="none", color=LIGHTLAB, label="lightlab")
        if mi:
            ax.plot(mi[0], mi[1], "x", color=MITSUBA, label="Mitsuba")
        _log(ax, "x")
        _log(ax, "y")
        _finish(ax, "distance d (m)", "irradiance E (W/m²)", title)
        return to_svg(fig)


def residuals(x: Sequence, series: dict[str, Sequence[float]], xlabel: str, title: str,
              logx: bool = False, categorical: bool = False) -> str:
    """Relative error per probe on a log y axis (exact zeros at :data:`ZERO_FLOOR`); one marker
    series per renderer (``lightlab``, ``Mitsuba``) or other label."""
    with _figure(5.0, 2.3 if not categorical else 2.9) as fig:
        ax = fig.add_subplot()
        pos = list(range(len(x))) if categorical else list(x)
        styles = {"lightlab": ("o", LIGHTLAB, "none"), "Mitsuba": ("x", MITSUBA, MITSUBA)}
        for k, (label, ys) in enumerate(series.items()):
            marker, colour, face = styles.get(label, ("s", PALETTE[(k + 2) % len(PALETTE)], "none"))
            pts = [(p, y) for p, y in zip(pos, ys) if y is not None and math.isfinite(y)]
            if pts:
                ax.plot([p for p, _ in pts], _floor([y for _, y in pts]), marker, mfc=face, color=colour, label=label,
                        ls="none")
        _log(ax, "y")
        if logx and not categorical:
            _log(ax, "x")
        if categorical:
            ax.set_xticks(pos)
            ax.set_xticklabels([str(v) for v in x], rotation=40, ha="right", fontsize=7)
        _finish(ax, xlabel, "relative error", title)
        return to_svg(fig)


def cosine_law(theta_deg: Sequence[float], ll: Sequence[float], mi: Sequence[float] | None, title: str) -> str:
    """E / E_perp against the incidence angle: markers for the renderers, cos(theta) as a line."""
    with _figure(5.0, 3.3) as fig:
        ax = fig.add_subplot()
        xs = [90.0 * k / 180 for k in range(181)]
        ax.plot(xs, [math.cos(math.radians(t)) for t in xs], "-", color=CLOSED, lw=1.0, label="closed form cos θ")
        ax.plot(theta_deg, ll, "o", mfc="none", color=LIGHTLAB, label="lightlab")
        if mi is not None:
            pts = [(t, v) for t, v in zip(theta_deg, mi) if v is not None]
            ax.plot([t for t, _ in pts], [v for _, v in pts], "x", color=MITSUBA, label="Mitsuba")
        _finish(ax, "incidence angle θ (degrees)", "E / E⊥", title, xlim=(0, 90))
        return to_svg(fig)


def radiance_invariance(x: Sequence, values: Sequence[float], logx: bool, xlabel: str, title: str) -> str:
    """Mean pixel radiance of each camera against its distance (or camera)."""
    with _figure(5.0, 2.6) as fig:
        ax = fig.add_subplot()
        pos = list(x) if logx else list(range(len(x)))
        ax.plot(pos, values, "o-", mfc="none", color=LIGHTLAB, label="lightlab, mean radiance")
        if values:
            ax.axhline(values[0], color=CLOSED, lw=0.8, ls="--", label="first camera")
        if logx:
            _log(ax, "x")
        else:
            ax.set_xticks(pos)
            ax.set_xticklabels([str(v) for v in x])
        lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
        pad = max(abs(hi) * 0.05, (hi - lo) * 0.5, 1e-300)
        ax.set_ylim(lo - pad, hi + pad)
        ax.ticklabel_format(axis="y", useOffset=False, style="plain")
        _finish(ax, xlabel, "mean radiance L (W/(m² sr))", title)
        return to_svg(fig)


def _colours(n: int) -> list:
    cmap = matplotlib.colormaps["viridis"]
    return [cmap(0.9 * k / max(n - 1, 1)) for k in range(n)]


def albedo_curves(lines: list[tuple[str, Sequence[float], Sequence[float]]], title: str) -> str:
    """Directional albedo against incidence angle, one line per parameter, the line at 1."""
    with _figure(5.0, 3.2) as fig:
        ax = fig.add_subplot()
        ax.axhline(1.0, color=CLOSED, lw=0.9, ls="--", label="albedo 1")
        for (label, angles, albedo), colour in zip(lines, _colours(len(lines))):
            ax.plot(angles, albedo, "-", color=colour, label=label, marker="." if len(angles) < 25 else None)
        _finish(ax, "incidence angle θi (degrees)", "directional albedo ρ(θi)", title, xlim=(0, 90))
        return to_svg(fig)


def normalisations(pairs: list[tuple[str, tuple | None, tuple | None, float | None]], title: str) -> str:
    """The seed's normalized Blinn-Phong (solid) against the exact normalisation (dashed), one
    colour per exponent; the seed's closed form at normal incidence as a diamond.

    ``pairs``: (label, (angles, albedo) of normalized-blinn-phong or None, same of
    blinn-phong-exact or None, closed-form albedo at 0 degrees or None).
    """
    with _figure(5.0, 3.4) as fig:
        ax = fig.add_subplot()
        ax.axhline(1.0, color=CLOSED, lw=0.9, ls=":", label="albedo 1")
        for (label, seed, exact, closed), colour in zip(pairs, _colours(len(pairs))):
            if seed:
                ax.plot(seed[0], seed[1], "-", color=colour, label=f"(m+8)/(8π), {label}")
            if exact:
                ax.plot(exact[0], exact[1], "--", color=colour, label=f"exact, {label}")
            if closed is not None:
                ax.plot([0.0], [closed], "D", color=colour, ms=4)
        ax.set_xlabel("incidence angle θi (degrees)")
        ax.set_ylabel("directional albedo ρ(θi)")
        ax.set_xlim(0, 90)
        ax.set_title(title)
        ax.legend(loc="lower left", ncol=2)
        return to_svg(fig)


def max_albedo(series: dict[str, tuple[Sequence[float], Sequence[float]]], title: str) -> str:
    """Max albedo over incidence against the exponent (log x), one line per BRDF family."""
    with _figure(5.0, 3.2) as fig:
        ax = fig.add_subplot()
        ax.axhline(1.0, color=CLOSED, lw=0.9, ls="--", label="albedo 1")
        for (label, (x, y)), colour in zip(series.items(), PALETTE):
            ax.plot(x, y, "o-", mfc="none", color=colour, label=label)
        _log(ax, "x")
        _finish(ax, "exponent m", "max over θi of ρ(θi)", title)
        return to_svg(fig)


def shading(series: dict[str, tuple[Sequence[int], Sequence[float]]], title: str) -> str:
    """Relative RMS error against the analytic sphere vs triangle count, per shading model."""
    with _figure(5.0, 3.2) as fig:
        ax = fig.add_subplot()
        for k, (mode, (tris, err)) in enumerate(series.items()):
            ax.plot(tris, _floor(err), "o-", mfc="none", color=SHADING_COLOURS.get(mode, PALETTE[k % 8]), label=mode)
        _log(ax, "x")
        _log(ax, "y")
        _finish(ax, "triangles", "relative RMS error vs analytic sphere", title)
        return to_svg(fig)


def error_vs_time(series: dict[str, tuple[Sequence[float], Sequence[float]]], thresholds: Sequence[float],
                  metric: str, title: str) -> str:
    """Error against run time on log-log axes for each renderer, thresholds as dotted lines."""
    with _figure(5.0, 3.3) as fig:
        ax = fig.add_subplot()
        colours = {"lightlab": LIGHTLAB, "mitsuba": MITSUBA, "Mitsuba": MITSUBA}
        for k, (label, (t, e)) in enumerate(series.items()):
            ax.plot(t, _floor(e), "o-", mfc="none", color=colours.get(label, PALETTE[(k + 2) % 8]), label=label)
        for thr in thresholds:
            ax.axhline(thr, color="#888888", lw=0.7, ls=":")
        _log(ax, "x")
        _log(ax, "y")
        _finish(ax, "run time (s)", metric, title)
        return to_svg(fig)


def error_vs_time_panels(panels: Sequence[dict], thresholds: Sequence[float], columns: int = 4) -> str:
    """Small multiples of error against run time: one log-log panel per measurement (``{"title",
    "metric", "series": {label: (seconds, errors)}, "marks": [(seconds, error, label)]}``), a shared
    legend, the thresholds as dotted lines, the times read off at the thresholds as markers."""
    n = len(panels)
    cols = max(1, min(columns, n))
    rows = math.ceil(n / cols)
    with _figure(3.1 * cols, 2.6 * rows + 0.35) as fig:
        axes = fig.subplots(rows, cols, squeeze=False)
        colours = {"lightlab": LIGHTLAB, "mitsuba": MITSUBA, "Mitsuba": MITSUBA}
        handles: dict[str, Any] = {}
        for k, panel in enumerate(panels):
            ax = axes[k // cols][k % cols]
            for j, (label, (t, e)) in enumerate(panel["series"].items()):
                (line,) = ax.plot(t, _floor(e), "o-", ms=3.5, mfc="none", color=colours.get(label, PALETTE[(j + 2) % 8]),
                                  label=label)
                handles.setdefault(label, line)
            for thr in thresholds:
                ax.axhline(thr, color="#888888", lw=0.7, ls=":")
            for t, e, how in panel.get("marks") or []:
                if how == "extrapolated":
                    (m,) = ax.plot([t], [e], marker="x", ls="none", color=MITSUBA, ms=6, label="Mitsuba, extrapolated")
                    handles.setdefault("Mitsuba, extrapolated", m)
            _log(ax, "x")
            _log(ax, "y")
            ax.set_title(panel["title"], fontsize=9)
            ax.set_xlabel("run time (s)", fontsize=8)
            ax.set_ylabel(panel["metric"], fontsize=8)
            ax.tick_params(labelsize=7)
        for k in range(n, rows * cols):
            axes[k // cols][k % cols].set_visible(False)
        if handles:
            fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncols=len(handles), fontsize=8)
        return to_svg(fig)


# --- chromaticity --------------------------------------------------------------------------------

LOCUS_TICKS_NM = (460, 480, 500, 520, 540, 560, 580, 600, 620, 700)
"""Wavelengths labelled along the spectral locus of the chromaticity diagram."""
FLAG = "#C00000"
"""Outline and label colour of the colours outside sRGB."""
LIGHT_MARKER, SURFACE_MARKER = "*", "o"


def _locus_point(locus_xy: Sequence, wavelengths: Sequence[float], nm: float) -> tuple[float, float] | None:
    """The locus chromaticity at ``nm``, linear between the two nearest tabulated wavelengths;
    None outside the table.

    Examples
    --------
    >>> _locus_point([(0.0, 0.0), (1.0, 2.0)], [500.0, 510.0], 505.0), _locus_point([(0, 0), (1, 1)], [1, 2], 3)
    ((0.5, 1.0), None)
    """
    for k in range(len(wavelengths) - 1):
        w0, w1 = float(wavelengths[k]), float(wavelengths[k + 1])
        if w0 <= nm <= w1 and w1 > w0:
            t = (nm - w0) / (w1 - w0)
            (x0, y0), (x1, y1) = locus_xy[k], locus_xy[k + 1]
            return float(x0) + t * (float(x1) - float(x0)), float(y0) + t * (float(y1) - float(y0))
    return None


_BOUNDS = (0.004, 0.796, 0.004, 0.896)
"""Where text may go in the diagram (data units; the axes are 0..0.8 by 0..0.9)."""
_CHAR_W, _TEXT_H = 0.0105, 0.026
"""Rough size of the diagram's 7-7.5 pt text in data units: width per character, line height."""

_Box = tuple[float, float, float, float]
"""(x0, x1, y0, y1) in data units."""


def _box(x: float, y: float, dx: float, dy: float, w: float, h: float) -> tuple[_Box, str, str]:
    """The box of a ``w`` x ``h`` text anchored at (x, y) that extends away from its point in the
    direction (dx, dy), with the matching horizontal and vertical alignment."""
    ha = "left" if dx > 0.35 else ("right" if dx < -0.35 else "center")
    va = "bottom" if dy > 0.35 else ("top" if dy < -0.35 else "center")
    x0 = x if ha == "left" else (x - w if ha == "right" else x - w / 2)
    y0 = y if va == "bottom" else (y - h if va == "top" else y - h / 2)
    return (x0, x0 + w, y0, y0 + h), ha, va


def _inside(b: _Box) -> bool:
    return b[0] >= _BOUNDS[0] and b[1] <= _BOUNDS[1] and b[2] >= _BOUNDS[2] and b[3] <= _BOUNDS[3]


def _overlaps(b: _Box, others: Sequence[_Box]) -> bool:
    return any(b[0] < o[1] and o[0] < b[1] and b[2] < o[3] and o[2] < b[3] for o in others)


def _outward_normal(locus: Sequence[tuple[float, float]], wavelengths: Sequence[float], nm: float,
                    white: tuple[float, float]) -> tuple[float, float] | None:
    """Unit normal of the locus at ``nm`` (from the points 4 nm either side), pointing away from
    the white point."""
    a = _locus_point(locus, wavelengths, max(nm - 4.0, float(wavelengths[0])))
    b = _locus_point(locus, wavelengths, min(nm + 4.0, float(wavelengths[-1])))
    p = _locus_point(locus, wavelengths, nm)
    if a is None or b is None or p is None:
        return None
    tx, ty = b[0] - a[0], b[1] - a[1]
    r = math.hypot(tx, ty)
    if r < 1e-6:  # a stationary stretch of the locus (beyond about 700 nm): away from the white point
        r = math.hypot(p[0] - white[0], p[1] - white[1])
        return ((p[0] - white[0]) / r, (p[1] - white[1]) / r) if r > 0 else None
    nx, ny = -ty / r, tx / r
    if nx * (p[0] - white[0]) + ny * (p[1] - white[1]) < 0:
        nx, ny = -nx, -ny
    return nx, ny


def chromaticity(items: Sequence[dict], locus_xy: Sequence, locus_wavelengths: Sequence[float], primaries_xy: Sequence,
                 white_xy: Sequence[float], title: str) -> str:
    """The CIE 1931 xy chromaticity diagram with the colours of a run.

    Parameters
    ----------
    items
        One dictionary per colour: ``xy`` (x, y) or None (black: not drawn), ``kind`` ("light" or
        "surface": a star or a circle), ``flagged`` (outside sRGB: a red outline, a red ring and a
        label ``#K label``, K = index + 1, the row of the page's table), ``label``, optional
        ``fill`` (a display colour ``#rrggbb``; light grey without).
    locus_xy, locus_wavelengths
        The spectral locus: (N, 2) chromaticities of monochromatic light and their wavelengths in
        nm, increasing; drawn as the horseshoe, closed by the line of purples (last to first point),
        with the wavelengths of :data:`LOCUS_TICKS_NM` marked on it (those inside the table).
    primaries_xy
        (3, 2) chromaticities of the sRGB primaries R, G, B: the gamut triangle.
    white_xy
        The white point (D65): a white cross.
    title
        The plot's title.

    Axes x 0..0.8, y 0..0.9 at equal aspect. Elements carry SVG ids (for the page's tests):
    ``chromaticity-axes`` (the axes' background), ``chromaticity-horseshoe``, ``chromaticity-locus``,
    ``chromaticity-purples``, ``chromaticity-srgb``, ``chromaticity-white``, ``chromaticity-point-K``
    (K: the item's index) and, for a flagged item, its ring ``chromaticity-flag-K``.
    """
    locus = [(float(x), float(y)) for x, y in locus_xy]
    waves = [float(w) for w in locus_wavelengths]
    prim = [(float(x), float(y)) for x, y in primaries_xy]
    white = (float(white_xy[0]), float(white_xy[1]))
    # where text already is: the legend (upper right) and, as they are placed, every label
    taken: list[_Box] = [(0.40, 0.80, 0.63, 0.90)]
    points: list[_Box] = []  # and the markers, which labels should rather not cover
    with _figure(5.2, 5.5) as fig:
        ax = fig.add_subplot()
        ax.set_xlim(0.0, 0.8)
        ax.set_ylim(0.0, 0.9)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([k / 10 for k in range(9)])
        ax.set_yticks([k / 10 for k in range(10)])
        ax.set_axisbelow(True)
        ax.patch.set_gid("chromaticity-axes")
        if len(locus) >= 2:
            horseshoe = Polygon(locus, closed=True, facecolor="#f0f2f5", edgecolor="none", zorder=0.5)
            horseshoe.set_gid("chromaticity-horseshoe")
            ax.add_patch(horseshoe)
            (curve,) = ax.plot([p[0] for p in locus], [p[1] for p in locus], "-", color=CLOSED, lw=1.1, zorder=2)
            curve.set_gid("chromaticity-locus")
            (purples,) = ax.plot([locus[-1][0], locus[0][0]], [locus[-1][1], locus[0][1]], "--", color="#7b3294",
                                 lw=1.0, zorder=2)
            purples.set_gid("chromaticity-purples")
            for nm in LOCUS_TICKS_NM:
                p = _locus_point(locus, waves, nm)
                n = _outward_normal(locus, waves, nm, white)
                if p is None or n is None:
                    continue
                text = f"{nm:g}"
                w, h = _CHAR_W * 0.93 * len(text), _TEXT_H * 0.9
                box, ha, va = _box(p[0] + 0.026 * n[0], p[1] + 0.026 * n[1], n[0], n[1], w, h)
                anchor = (p[0] + 0.026 * n[0], p[1] + 0.026 * n[1])
                if not _inside(box):
                    # shift a label that leaves the axes by a little back in; one that would need
                    # more goes inside the horseshoe
                    sx = max(_BOUNDS[0] - box[0], 0.0) - max(box[1] - _BOUNDS[1], 0.0)
                    sy = max(_BOUNDS[2] - box[2], 0.0) - max(box[3] - _BOUNDS[3], 0.0)
                    if math.hypot(sx, sy) <= 0.02:
                        anchor = (anchor[0] + sx, anchor[1] + sy)
                        box = (box[0] + sx, box[1] + sx, box[2] + sy, box[3] + sy)
                    else:
                        anchor = (p[0] - 0.022 * n[0], p[1] - 0.022 * n[1])
                        box, ha, va = _box(anchor[0], anchor[1], -n[0], -n[1], w, h)
                ax.plot([p[0], p[0] + 0.014 * n[0]], [p[1], p[1] + 0.014 * n[1]], "-", color=CLOSED, lw=0.8, zorder=2)
                ax.text(anchor[0], anchor[1], text, fontsize=7, color="#333333", ha=ha, va=va, zorder=3)
                taken.append(box)
        tri = Polygon(prim, closed=True, facecolor="none", edgecolor="#444444", lw=1.1, zorder=2.5)
        tri.set_gid("chromaticity-srgb")
        ax.add_patch(tri)
        for name, (x, y) in zip("RGB", prim):
            # the primary's letter just inside its corner, towards the white point
            dx, dy = white[0] - x, white[1] - y
            r = math.hypot(dx, dy) or 1.0
            lx, ly = x + 0.03 * dx / r, y + 0.03 * dy / r
            ax.text(lx, ly, name, fontsize=7.5, fontweight="bold", color="#444444", ha="center", va="center", zorder=3)
            taken.append((lx - 0.008, lx + 0.008, ly - 0.012, ly + 0.012))
        (wp,) = ax.plot([white[0]], [white[1]], "P", color=CLOSED, mfc="white", ms=7, mew=1.0, zorder=4)
        wp.set_gid("chromaticity-white")
        flagged: dict[tuple[float, float], list[int]] = {}
        for k, it in enumerate(items):
            xy = it.get("xy")
            if xy is None:
                continue
            x, y = float(xy[0]), float(xy[1])
            light = it.get("kind") == "light"
            edge, width = (FLAG, 1.6) if it.get("flagged") else ("#333333", 0.8)
            (pt,) = ax.plot([x], [y], LIGHT_MARKER if light else SURFACE_MARKER, ms=10 if light else 6.5,
                            mfc=it.get("fill") or "#cccccc", mec=edge, mew=width, ls="none", zorder=6 if light else 5)
            pt.set_gid(f"chromaticity-point-{k}")
            points.append((x - 0.008, x + 0.008, y - 0.008, y + 0.008))
            if it.get("flagged"):
                (ring,) = ax.plot([x], [y], "o", ms=15, mfc="none", mec=FLAG, mew=1.4, ls="none", zorder=7)
                ring.set_gid(f"chromaticity-flag-{k}")
                flagged.setdefault((round(x, 3), round(y, 3)), []).append(k)
                points.append((x - 0.012, x + 0.012, y - 0.012, y + 0.012))
        for (x, y), ks in sorted(flagged.items(), key=lambda kv: (-kv[0][1], kv[0][0])):
            names = sorted({str(items[k].get("label", "")) for k in ks})
            text = ", ".join(f"#{k + 1}" for k in ks) + " " + (names[0] if len(names) == 1 else "(several)")
            w, h = _CHAR_W * len(text), _TEXT_H
            ox, oy = x - white[0], y - white[1]
            base = math.atan2(oy, ox)
            # the first free place near the point, away from the white point first; else the
            # place covering the fewest other texts, then the fewest markers
            best, fewest = None, None
            for radius in (0.05, 0.08, 0.12, 0.16):
                for turn in (0, 35, -35, 70, -70, 110, -110, 145, -145, 180):
                    a = base + math.radians(turn)
                    dx, dy = math.cos(a), math.sin(a)
                    anchor = (x + radius * dx, y + radius * dy)
                    box, ha, va = _box(anchor[0], anchor[1], dx, dy, w, h)
                    if not _inside(box):
                        continue
                    cost = (sum(_overlaps(box, [o]) for o in taken), sum(_overlaps(box, [o]) for o in points))
                    if fewest is None or cost < fewest:
                        best, fewest = (anchor, box, ha, va), cost
                    if cost == (0, 0):
                        break
                else:
                    continue
                break
            if best is None:  # nowhere inside the axes: beside the point, clipped by the page
                best = ((x, y + 0.04), (x, x + w, y + 0.04, y + 0.04 + h), "center", "bottom")
            anchor, box, ha, va = best
            taken.append(box)
            ax.annotate(text, (x, y), xytext=anchor, fontsize=7.5, color=FLAG, fontweight="bold", ha=ha, va=va,
                        arrowprops={"arrowstyle": "-", "color": FLAG, "lw": 0.8, "shrinkA": 1, "shrinkB": 7}, zorder=8)
        handles = [
            Line2D([], [], color=CLOSED, lw=1.1, label="spectral locus (nm)"),
            Line2D([], [], color="#7b3294", lw=1.0, ls="--", label="line of purples"),
            Line2D([], [], color="#444444", lw=1.1, label="sRGB gamut"),
            Line2D([], [], marker="P", color=CLOSED, mfc="white", ls="none", ms=7, label="D65 white"),
            Line2D([], [], marker=LIGHT_MARKER, color="#333333", mfc="#cccccc", ls="none", ms=10, label="light"),
            Line2D([], [], marker=SURFACE_MARKER, color="#333333", mfc="#cccccc", ls="none", ms=6.5, label="surface"),
            Line2D([], [], marker="o", color=FLAG, mfc="none", ls="none", ms=12, mew=1.4,
                   label="outside sRGB (not clipped)"),
        ]
        legend = ax.legend(handles=handles, loc="upper right", fontsize=7.5)
        legend.set_zorder(10)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_title(title)
        return to_svg(fig)


# --- parameter sweeps ----------------------------------------------------------------------------

GAINS_COLOUR, CONSERVES_COLOUR, FAILED_COLOUR = "#B2182B", "#2166AC", "#8C8C8C"
"""A sweep's verdicts: the red and blue ends of the diverging map (RdBu_r), grey for failed points."""
SWEEP_PANELS = 12
"""Small multiples drawn at most (a grid of more than two axes: one panel per value of the others)."""
BOUNDARY_LABEL = "energy-conserving boundary (max albedo = 1)"
_HALO = [patheffects.withStroke(linewidth=3.8, foreground="white")]
"""The boundary's white edge: a black line readable on dark red, dark blue and dark purple cells."""
_RASTER_DPI = 216
"""Resolution of the heat maps' cells, drawn as an image inside the SVG (three times the SVG's 72
points per inch: crisp cell edges in the browser, no hairline seams between cells)."""


def signed_power_label(value: float, _pos: object = None) -> str:
    """A symmetric-log tick label: ``0``, ``10⁻⁴``, ``−10⁻²`` (a true minus sign).

    Examples
    --------
    >>> signed_power_label(0.0), signed_power_label(1e-4), signed_power_label(-0.01), signed_power_label(-1.0)
    ('0', '10⁻⁴', '−10⁻²', '−1')
    """
    if value == 0:
        return "0"
    text = power_label(abs(value))
    return ("−" + text) if value < 0 and text else text


def _grid_axis(axis: dict) -> tuple[np.ndarray, np.ndarray, list[str] | None]:
    """(cell centres, cell edges, tick labels or None) of a sweep's grid axis (``{"name", "values",
    "scale"}``): a log or linear axis at its values, the cells between the midpoints (geometric on a
    log axis); a list axis evenly (0, 1, 2, ...) and labelled with its values (numbers or words).

    Examples
    --------
    >>> c, e, t = _grid_axis({"name": "m", "values": [1.0, 100.0], "scale": "log"})
    >>> [round(float(v), 6) for v in e], t
    ([0.1, 10.0, 1000.0], None)
    >>> _grid_axis({"name": "kd", "values": [0.0, 0.2], "scale": "list"})[2]
    ['0', '0.2']
    """
    values = list(axis["values"])
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numeric and axis.get("scale") in ("log", "linear"):
        centres = np.asarray(values, dtype=float)
        if axis["scale"] == "log":
            return centres, 10.0 ** _cell_edges(np.log10(centres)), None
        return centres, _cell_edges(centres), None
    centres = np.arange(len(values), dtype=float)
    return centres, _cell_edges(centres), [v if isinstance(v, str) else f"{v:g}" for v in values]


def _cell_edges(c: np.ndarray) -> np.ndarray:
    if len(c) == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = (c[1:] + c[:-1]) / 2
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


def _grid_scale(ax, which: str, axis: dict, ticks: list[str] | None, centres: np.ndarray) -> None:
    """The plot axis of a grid axis: log (plain-text powers of ten), linear, or the list's values."""
    if ticks is not None:
        (ax.set_xticks if which == "x" else ax.set_yticks)(centres)
        (ax.set_xticklabels if which == "x" else ax.set_yticklabels)(ticks, fontsize=7.5)
        (ax.xaxis if which == "x" else ax.yaxis).set_minor_locator(FixedLocator([]))
    elif axis.get("scale") == "log":
        _log(ax, which)
    (ax.set_xlabel if which == "x" else ax.set_ylabel)(str(axis["name"]))


def _excess_norm(values: Sequence[np.ndarray], tolerance: float) -> tuple[SymLogNorm, list[float]]:
    """The diverging colour scale of max albedo − 1: symmetric-log, linear within ±``tolerance`` (the
    verdict's floor: a point inside it conserves energy), out to the power of ten above the largest
    magnitude; and its ticks (0 and at most four powers of ten each side).

    Examples
    --------
    >>> norm, ticks = _excess_norm([np.array([2e-6, -0.3])], 1e-7)
    >>> norm.vmax, signed_power_label(ticks[0]), len(ticks)
    (1.0, '−1', 9)
    >>> round(float(norm(2e-6)), 3) > 0.55, float(norm(0.0))  # a gain of 2e-6 is well off the centre
    (True, 0.5)
    """
    flat = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in values]) if values else np.zeros(0)
    flat = flat[np.isfinite(flat)]
    big = max(float(np.max(np.abs(flat))) if flat.size else 0.0, 10.0 * tolerance)
    top = 10.0 ** math.ceil(math.log10(big) - 1e-9)
    return SymLogNorm(linthresh=tolerance, linscale=1.0, vmin=-top, vmax=top, base=10), _symlog_ticks(-top, top, tolerance)


def _excess_cmap():
    cmap = colour_map("RdBu_r")
    return cmap.with_extremes(bad="#d0d0d0", over=cmap(1.0), under=cmap(0.0))


def _panel_grid(fig: Figure, n: int, columns: int):
    cols = max(1, min(columns, n))
    rows = math.ceil(n / cols)
    axes = fig.subplots(rows, cols, squeeze=False)
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    return [axes[k // cols][k % cols] for k in range(n)]


def _zero_contour(xc: np.ndarray, yc: np.ndarray, z: np.ndarray, xlog: bool, ylog: bool) -> tuple[np.ndarray, np.ndarray]:
    """The contour z = 0 of a grid (rows: ``yc``, columns: ``xc``; NaN: no value), interpolated
    between the points in the plot's own coordinates (in log10 on a log axis, so that the line
    crosses between two points where a straight line on the page would), as one polyline with NaN
    between its pieces.

    Examples
    --------
    >>> x, y = _zero_contour(np.array([1.0, 100.0]), np.array([0.0, 1.0]), np.array([[1.0, -1.0], [1.0, -1.0]]),
    ...                      True, False)
    >>> [round(float(v), 9) for v in x], [float(v) for v in y]
    ([10.0, 10.0], [0.0, 1.0])
    """
    px = np.log10(xc) if xlog else xc
    py = np.log10(yc) if ylog else yc
    lines = contourpy.contour_generator(x=px, y=py, z=np.ma.masked_invalid(z), line_type="Separate").lines(0.0)
    xs, ys = [], []
    for piece in lines:
        if xs:
            xs.append([np.nan])
            ys.append([np.nan])
        xs.append(10.0 ** piece[:, 0] if xlog else piece[:, 0])
        ys.append(10.0 ** piece[:, 1] if ylog else piece[:, 1])
    return (np.concatenate(xs), np.concatenate(ys)) if xs else (np.zeros(0), np.zeros(0))


def _mark_failed(ax, xc: np.ndarray, yc: np.ndarray, failed: np.ndarray) -> bool:
    """Grey crosses on the cells of failed points (``failed``: (ny, nx) booleans); True if any."""
    iy, ix = np.nonzero(failed)
    if len(ix):
        ax.plot(xc[ix], yc[iy], "x", color="#444444", ms=4.5, mew=1.0, ls="none", zorder=4)
    return bool(len(ix))


def _map_figure(x: dict, y: dict, panels: Sequence[dict], key: str, cmap, norm, colourbar: dict,
                contour_key: str | None, columns: int, note: str | None, gid: str, boundary_gid: str) -> str:
    """The heat maps of :func:`sweep_maps` and :func:`sweep_argmax_maps`: one panel per entry, a
    shared colour bar, the failed points crossed, the zero contour of ``contour_key`` where it has
    both signs."""
    xc, xe, xt = _grid_axis(x)
    yc, ye, yt = _grid_axis(y)
    n = len(panels)
    single = n == 1
    cols = max(1, min(columns, n))
    rows = math.ceil(n / cols)
    width, height = (5.6, 4.0) if single else (2.55 * cols + 1.1, 2.25 * rows + 0.8)
    with _figure(width, height) as fig:
        fig.set_dpi(_RASTER_DPI)
        axes = _panel_grid(fig, n, columns)
        mesh = None
        contoured = failed_any = False
        for k, (ax, panel) in enumerate(zip(axes, panels)):
            z = np.ma.masked_invalid(np.asarray(panel[key], dtype=float))
            mesh = ax.pcolormesh(xe, ye, z, cmap=cmap, norm=norm, shading="flat", zorder=1)
            ax.set_gid(f"{gid}-{k}" if not single else gid)  # the axes: a rasterized mesh drops its own id
            mesh.set_rasterized(True)  # an image inside the SVG: no hairline seams between cells, one element
            ax.set_facecolor("#d0d0d0")  # what shows through a failed point's (masked) cell
            if contour_key is not None:
                m = np.asarray(panel[contour_key], dtype=float)
                finite = m[np.isfinite(m)]
                if len(xc) > 1 and len(yc) > 1 and finite.size and finite.min() <= 0 < finite.max():
                    bx, by = _zero_contour(xc, yc, m, x.get("scale") == "log" and xt is None,
                                           y.get("scale") == "log" and yt is None)
                    (line,) = ax.plot(bx, by, "-", color=CLOSED, lw=1.9, zorder=3, path_effects=_HALO)
                    line.set_gid(f"{boundary_gid}-{k}" if not single else boundary_gid)
                    contoured = True
            failed_any |= _mark_failed(ax, xc, yc, ~np.isfinite(np.asarray(panel[key], dtype=float)))
            _grid_scale(ax, "x", x, xt, xc)
            _grid_scale(ax, "y", y, yt, yc)
            ax.grid(False)
            ax.set_xlim(xe[0], xe[-1])
            ax.set_ylim(ye[0], ye[-1])
            ax.set_title(panel.get("title", ""), fontsize=9 if single else 8)
            if not single:
                ax.tick_params(labelsize=7)
                if k % cols:
                    ax.set_ylabel("")
                if k < n - cols:
                    ax.set_xlabel("")
        bar = fig.colorbar(mesh, ax=axes, **colourbar, shrink=0.95 if single else 0.8, pad=0.02)
        bar.ax.tick_params(labelsize=7.5)
        handles = []
        if contoured:
            handles.append(Line2D([], [], color=CLOSED, lw=1.9, label=BOUNDARY_LABEL, path_effects=_HALO))
        if failed_any:
            handles.append(Line2D([], [], marker="x", color="#444444", mfc="#d0d0d0", ls="none", ms=5,
                                  label="failed point (grey: see the table)"))
        if handles:
            fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=7.5)
        if note:
            fig.suptitle(note, fontsize=8, color="#5b6670")
        return to_svg(fig)


def sweep_maps(x: dict, y: dict, panels: Sequence[dict], tolerance: float, columns: int = 3,
               note: str | None = None) -> str:
    """The heat map of a sweep: max albedo − 1 over the plane of two grid axes.

    Parameters
    ----------
    x, y
        The grid axes, ``{"name", "values", "scale"}`` (a ``"log"`` axis on a log scale, a
        ``"list"`` axis evenly, labelled with its values).
    panels
        One heat map each (small multiples: one per value of the other axes), ``{"title",
        "excess": (len(y), len(x)) max albedo − 1 (NaN: the point failed), "margin": the same less
        each point's tolerance (positive: the point gains energy)}``.
    tolerance
        The verdict's floor (1e-7): the colour scale is linear within it and logarithmic beyond, so
        that a gain of 2e-6 is coloured and a conserving point near 1 is not.
    note
        A line above the panels (e.g. that panels were left out).

    A diverging scale centred on max albedo = 1 (red gains, blue conserves), the contour margin = 0
    (the energy-conserving boundary, where the panel has points on both sides), failed points as
    grey cells with a cross. SVG ids: ``sweep-heat-map`` and ``sweep-boundary`` (one panel), else
    ``sweep-heat-map-K`` and ``sweep-boundary-K``.
    """
    norm, ticks = _excess_norm([p["excess"] for p in panels], tolerance)
    return _map_figure(x, y, panels, "excess", _excess_cmap(), norm,
                       {"label": "max albedo − 1", "ticks": ticks, "format": FuncFormatter(signed_power_label),
                        "extend": "neither"}, "margin", columns, note, "sweep-heat-map", "sweep-boundary")


def sweep_argmax_maps(x: dict, y: dict, panels: Sequence[dict], columns: int = 3, note: str | None = None) -> str:
    """The worst direction of a sweep: the incidence θi of the maximum albedo over two grid axes,
    ``panels`` as :func:`sweep_maps` with ``"argmax"`` (degrees, NaN: failed) and ``"margin"`` (the
    boundary drawn again, where the panel has it); 0 to 90°, sequential. SVG ids ``sweep-argmax-map``,
    ``sweep-argmax-boundary`` (``-K`` per panel)."""
    return _map_figure(x, y, panels, "argmax", colour_map("viridis").with_extremes(bad="#d0d0d0"),
                       Normalize(0.0, 90.0), {"label": "θi of the maximum (°)", "ticks": [0, 15, 30, 45, 60, 75, 90]},
                       "margin", columns, note, "sweep-argmax-map", "sweep-argmax-boundary")


def sweep_curve(x: dict, excess: Sequence[float], margin: Sequence[float], argmax: Sequence[float], tolerance: float,
                title: str) -> str:
    """A sweep over one axis: max albedo − 1 against the parameter on a symmetric-log y axis (linear
    within ±``tolerance``), the energy-conserving boundary at 0, the gain region (above the
    tolerance) shaded; below it a strip of the points coloured by verdict and the incidence θi of
    each maximum. ``excess``/``argmax`` NaN: the point failed (a grey cross); ``margin``: excess
    less the point's tolerance (positive: gains). SVG ids ``sweep-curve``, ``sweep-boundary``,
    ``sweep-strip``, ``sweep-argmax``."""
    xc, xe, xt = _grid_axis(x)
    e = np.asarray(excess, dtype=float)
    m = np.asarray(margin, dtype=float)
    t = np.asarray(argmax, dtype=float)
    ok = np.isfinite(e)
    gains = ok & (m > 0)
    keeps = ok & ~gains
    norm, _ = _excess_norm([e], tolerance)
    lo = -norm.vmax if np.any(e[ok] < -tolerance) else -10.0 * tolerance
    ms = 4.0 if len(e) <= 60 else 2.6
    with _figure(5.6, 4.7) as fig:
        fig.set_dpi(_RASTER_DPI)
        top, strip, low = fig.subplots(3, 1, sharex=True, height_ratios=[3.0, 0.3, 1.5])
        top.set_yscale("symlog", linthresh=tolerance, linscale=1.0, base=10)
        top.axhspan(tolerance, norm.vmax, color=GAINS_COLOUR, alpha=0.07, lw=0, zorder=0,
                    label="gain region (max albedo − 1 above the tolerance)")
        boundary = top.axhline(0.0, color=CLOSED, lw=1.1, label=BOUNDARY_LABEL, zorder=2)
        boundary.set_gid("sweep-boundary")
        (line,) = top.plot(xc[ok], e[ok], "-", color="#777777", lw=0.8, zorder=2)
        line.set_gid("sweep-curve")
        if gains.any():
            top.plot(xc[gains], e[gains], "o", color=GAINS_COLOUR, ms=ms, ls="none", zorder=3, label="gains energy")
        if keeps.any():
            top.plot(xc[keeps], e[keeps], "o", color=CONSERVES_COLOUR, mfc="white", ms=ms, ls="none", zorder=3,
                     label="conserves energy")
        if (~ok).any():
            top.plot(xc[~ok], np.zeros(int((~ok).sum())), "x", color=FAILED_COLOUR, ms=5, mew=1.2, ls="none", zorder=4,
                     label="failed (see the table)")
        top.set_ylim(lo, norm.vmax)
        top.yaxis.set_major_locator(FixedLocator(_symlog_ticks(lo, norm.vmax, tolerance)))
        top.yaxis.set_major_formatter(FuncFormatter(signed_power_label))
        top.yaxis.set_minor_locator(FixedLocator([]))
        top.set_ylabel("max albedo − 1")
        top.set_title(title)
        codes = np.where(~ok, 2, np.where(gains, 1, 0)).astype(float)[None, :]
        cells = strip.pcolormesh(xe, [0.0, 1.0], codes, cmap=ListedColormap([CONSERVES_COLOUR, GAINS_COLOUR, FAILED_COLOUR]),
                                 vmin=-0.5, vmax=2.5, shading="flat")
        strip.set_gid("sweep-strip")
        cells.set_rasterized(True)  # one row: an image, free of seams between the cells
        strip.set_yticks([])
        strip.set_ylabel("verdict", rotation=0, ha="right", va="center", fontsize=7.5)
        strip.grid(False)
        for side in ("left", "bottom"):
            strip.spines[side].set_visible(False)
        strip.tick_params(axis="x", which="both", length=0)
        (pts,) = low.plot(xc[ok], t[ok], "o", color=LIGHTLAB, mfc="none", ms=ms, ls="none")
        pts.set_gid("sweep-argmax")
        low.set_ylim(-5, 95)
        low.set_yticks([0, 30, 60, 90])
        low.set_ylabel("θi of the max (°)")
        _grid_scale(low, "x", x, xt, xc)
        low.set_xlim(xe[0], xe[-1])
        handles, labels = top.get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=7)
        return to_svg(fig)


def _symlog_ticks(lo: float, hi: float, tolerance: float) -> list[float]:
    """Ticks of a symmetric-log axis from ``lo`` to ``hi`` (linear within ±``tolerance``): 0 and at
    most four powers of ten each side.

    Examples
    --------
    >>> _symlog_ticks(-1e-6, 0.1, 1e-7)
    [-1e-06, -1e-07, 0.0, 1e-07, 1e-05, 0.001, 0.1]
    """
    out = [0.0]
    low_exp = math.floor(math.log10(tolerance) + 1e-9)
    for sign, end in ((1.0, hi), (-1.0, -lo)):
        if end <= 0:
            continue
        top_exp = math.floor(math.log10(end) + 1e-9)
        if top_exp < low_exp:
            continue
        step = max(1, math.ceil((top_exp - low_exp) / 4))
        out += [sign * 10.0 ** k for k in range(top_exp, low_exp - 1, -step)]
    return sorted(out)
