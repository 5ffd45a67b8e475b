"""
Image previews of the report
============================

The PNG previews the page shows for the EXR artefacts a results document references: tone-mapped
renders (lightlab and Mitsuba with the *same* exposure), and signed maps of the difference and of the
z-score on a diverging colour map with a symmetric, stated scale. Previews are for eyes only; every
figure on the page comes from the linear float images and the results document.

Tone mapping (renders): exposure ``2^s`` with ``s = log2(1 / Y_99)``, ``Y_99`` the 99th percentile of
*lightlab's* Rec. 709 luminance (:func:`lightlab.io.png.auto_exposure`), applied to both renderers;
then clipping to [0, 1] and the sRGB transfer curve (IEC 61966-2-1), 8 bits.

Maps: the signed luminance difference ``Y(lightlab) - Y(Mitsuba)`` on :data:`DIVERGING` with the
symmetric scale ``+-`` the :data:`DIFF_PERCENTILE` th percentile of ``|dY|`` (beyond it saturates);
the signed z-score of the channel (X, Y or Z) with the largest ``|z|`` per pixel, clipped at
``+-`` :data:`Z_CLIP`.

Nothing is written until every artefact has been read (:func:`plan_comparison` and
:func:`plan_render` return :class:`Preview` values, :func:`write_previews` writes them), so a missing
or corrupted artefact stops the build before any file changes.

- :func:`artefact_path`, :func:`read_artefact`, :func:`tone_map`, :func:`diverging`,
  :func:`signed_max_z`, :func:`z_threshold`, :func:`colour_stops`, :func:`plan_comparison`,
  :func:`plan_render`, :func:`write_previews`; :class:`Preview`; :data:`EXPOSURE_PERCENTILE`,
  :data:`DIFF_PERCENTILE`, :data:`Z_CLIP`, :data:`DIVERGING`.

References
----------
- IEC 61966-2-1:1999 (sRGB transfer curve); ITU-R BT.709-6 (luminance weights).
- Moreland, "Diverging Color Maps for Scientific Visualization", ISVC 2009 (why a diverging map
  for signed errors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import numpy as np

from lightlab.errors import LightlabError
from lightlab.io.exr import read_exr
from lightlab.io.png import LUMINANCE_WEIGHTS, auto_exposure, srgb_encode, write_png
from lightlab.report import plots

__all__ = ["artefact_path", "read_artefact", "tone_map", "diverging", "signed_max_z", "z_threshold",
           "colour_stops", "plan_comparison", "plan_render", "write_previews", "Preview",
           "EXPOSURE_PERCENTILE", "DIFF_PERCENTILE", "Z_CLIP", "DIVERGING"]

EXPOSURE_PERCENTILE = 99.0
"""Percentile of lightlab's luminance that the preview exposure maps to display white."""
DIFF_PERCENTILE = 99.5
"""Percentile of |dY| that sets the symmetric scale of the difference map."""
Z_CLIP = 5.0
"""The z-score map saturates at +-Z_CLIP."""
DIVERGING = "RdBu_r"
"""matplotlib's diverging colour map for signed maps (blue negative, white 0, red positive)."""


@dataclass(frozen=True)
class Preview:
    """One PNG to write: its path relative to the report folder (POSIX) and its sRGB pixels."""

    rel: str
    pixels: np.ndarray

    @property
    def width(self) -> int:
        """Width in pixels."""
        return int(self.pixels.shape[1])

    @property
    def height(self) -> int:
        """Height in pixels."""
        return int(self.pixels.shape[0])


def artefact_path(folder: Path, rel: str) -> Path:
    """The file an artefact path of results.json names, which must lie inside ``folder``.

    Raises
    ------
    LightlabError
        The path is absolute or leaves the report folder.

    Examples
    --------
    >>> artefact_path(Path("/r"), "artefacts/a/c.lightlab.exr").as_posix()
    '/r/artefacts/a/c.lightlab.exr'
    >>> artefact_path(Path("/r"), "../x.exr")
    Traceback (most recent call last):
    lightlab.errors.LightlabError: ../x.exr: artefact path must be relative to the report folder /r (results.json)
    """
    p = PurePosixPath(str(rel).replace("\\", "/"))
    if p.is_absolute() or ".." in p.parts or not p.parts:
        raise LightlabError(f"{rel}: artefact path must be relative to the report folder {folder} (results.json)")
    return Path(folder, *p.parts)


def read_artefact(folder: Path, rel: str) -> np.ndarray:
    """The (H, W, 3) float64 image of one EXR artefact.

    Raises
    ------
    LightlabError
        The file is missing (the message names it and says results.json references it), or
        unreadable or corrupted (:func:`lightlab.io.exr.read_exr`'s message).
    """
    path = artefact_path(folder, rel)
    if not path.is_file():
        raise LightlabError(f"{path}: artefact referenced by results.json is missing; rebuild the report "
                            "with 'lightlab report' or copy the artefacts/ folder next to results.json")
    rgb, _ = read_exr(path)
    return np.asarray(rgb, dtype=np.float64)


def _finite(rgb: np.ndarray) -> np.ndarray:
    return np.nan_to_num(np.asarray(rgb, dtype=np.float64), nan=0.0, posinf=np.finfo(np.float64).max, neginf=0.0)


def tone_map(rgb: np.ndarray, exposure: float) -> np.ndarray:
    """8-bit sRGB of a linear image: ``2^exposure`` times, clipped, sRGB curve, rounded.

    Examples
    --------
    >>> tone_map(np.array([[[0.25, 0.5, 2.0]]]), 1.0).tolist()
    [[[188, 255, 255]]]
    """
    scaled = _finite(rgb) * float(2.0 ** exposure)
    return np.round(srgb_encode(scaled) * 255.0).astype(np.uint8)


def diverging(values: np.ndarray, scale: float, cmap: str = DIVERGING) -> np.ndarray:
    """8-bit RGB of a signed (H, W) map on a diverging colour map over ``[-scale, scale]``.

    Examples
    --------
    >>> diverging(np.array([[-1.0, 0.0, 1.0]]), 1.0)[0, 1].tolist()  # 0 is the map's white centre
    [247, 247, 247]
    """
    v = np.asarray(values, dtype=np.float64)
    v = np.where(np.isnan(v), 0.0, v)
    s = float(scale) if scale > 0 and math.isfinite(scale) else 1.0
    t = np.clip(0.5 + 0.5 * v / s, 0.0, 1.0)
    rgba = plots.colour_map(cmap)(t)  # an odd table: 0 falls on the centre entry
    return np.round(rgba[..., :3] * 255.0).astype(np.uint8)


def colour_stops(n: int = 9, cmap: str = DIVERGING) -> list[str]:
    """CSS colours of ``n`` evenly spaced stops of a colour map (the legend's gradient).

    Examples
    --------
    >>> colour_stops(3)
    ['#053061', '#f7f7f7', '#67001f']
    """
    m = plots.colour_map(cmap)
    out = []
    for k in range(n):
        r, g, b, _ = m(k / (n - 1))
        out.append("#%02x%02x%02x" % (round(r * 255), round(g * 255), round(b * 255)))
    return out


def signed_max_z(z: np.ndarray) -> np.ndarray:
    """Per pixel, the z of the channel with the largest ``|z|``, with its sign; NaN counts as 0.

    Examples
    --------
    >>> signed_max_z(np.array([[[1.0, -3.0, 2.0]]])).tolist()
    [[-3.0]]
    """
    z = np.asarray(z, dtype=np.float64)
    z = np.where(np.isnan(z), 0.0, z)
    k = np.argmax(np.abs(z), axis=-1)[..., None]
    return np.take_along_axis(z, k, axis=-1)[..., 0]


def z_threshold(alpha: float) -> float | None:
    """``|z|`` above which a pixel-channel is rejected at per-test significance ``alpha``
    (two-sided: ``erfc(z / sqrt 2) = alpha``), by bisection; None when alpha is not in (0, 1).

    Examples
    --------
    >>> round(z_threshold(0.05), 3)
    1.96
    """
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        return None
    if not 0.0 < a < 1.0:
        return None
    from lightlab.checks.compare import z_critical  # local: defers colour-science (checks.compare imports lightlab.physics.colour)

    return z_critical(a)


def _png_rel(rel: str) -> str:
    """artefacts/s/c.lightlab.exr -> artefacts/s/c.lightlab.png"""
    p = PurePosixPath(str(rel).replace("\\", "/"))
    return str(p.with_suffix(".png") if p.suffix.lower() == ".exr" else p.with_name(p.name + ".png"))


def _luminance(rgb: np.ndarray) -> np.ndarray:
    return _finite(rgb) @ np.asarray(LUMINANCE_WEIGHTS)


def plan_render(folder: Path, entry: dict) -> dict:
    """The preview of a lightlab-only image (an analytic-only scene) and its exposure."""
    ll = read_artefact(folder, entry["lightlab"])
    exposure = auto_exposure(_finite(ll), EXPOSURE_PERCENTILE)
    return {"lightlab": Preview(_png_rel(entry["lightlab"]), tone_map(ll, exposure)), "exposure": exposure,
            "width": ll.shape[1], "height": ll.shape[0]}


def plan_comparison(folder: Path, entry: dict) -> dict:
    """Previews and scales of one lightlab-against-Mitsuba image entry (``lightlab``, ``mitsuba``,
    ``diff``, ``z`` artefacts; the difference is recomputed from the two renders when ``diff`` is
    absent, and the z map is left out when ``z`` is).

    Returns
    -------
    dict
        ``lightlab``, ``mitsuba``, ``diff``, ``z``: :class:`Preview` (``z`` may be None);
        ``exposure`` (stops), ``white`` (the linear value shown as white), ``diff_scale``,
        ``diff_max`` (W/(m^2 sr), luminance), ``z_clip``, ``z_threshold``, ``width``, ``height``.
    """
    ll = read_artefact(folder, entry["lightlab"])
    mi = read_artefact(folder, entry["mitsuba"])
    if mi.shape != ll.shape:
        raise LightlabError(f"{artefact_path(folder, entry['mitsuba'])}: {mi.shape[1]}x{mi.shape[0]} pixels, but "
                            f"lightlab's image {entry['lightlab']} has {ll.shape[1]}x{ll.shape[0]}")
    diff = read_artefact(folder, entry["diff"]) if entry.get("diff") else ll - mi
    z = read_artefact(folder, entry["z"]) if entry.get("z") else None
    exposure = auto_exposure(_finite(ll), EXPOSURE_PERCENTILE)
    dY = _luminance(diff)
    a = np.abs(dY)
    dmax = float(a.max()) if a.size else 0.0
    scale = float(np.percentile(a, DIFF_PERCENTILE)) if a.size else 0.0
    if not scale > 0.0:
        scale = dmax
    diff_rel = _png_rel(entry["diff"]) if entry.get("diff") else _png_rel(entry["lightlab"]).replace(".png", ".diff.png")
    out = {
        "lightlab": Preview(_png_rel(entry["lightlab"]), tone_map(ll, exposure)),
        "mitsuba": Preview(_png_rel(entry["mitsuba"]), tone_map(mi, exposure)),
        "diff": Preview(diff_rel, diverging(dY, scale if scale > 0 else 1.0)),
        "z": None,
        "exposure": exposure,
        "white": float(2.0 ** -exposure),
        "diff_scale": scale,
        "diff_max": dmax,
        "z_clip": Z_CLIP,
        "z_threshold": z_threshold(entry.get("alpha")),
        "z_max": None,
        "width": ll.shape[1],
        "height": ll.shape[0],
    }
    if z is not None:
        zs = signed_max_z(z)
        out["z"] = Preview(_png_rel(entry["z"]), diverging(zs, Z_CLIP))
        out["z_max"] = float(np.max(np.abs(zs))) if zs.size else 0.0
    return out


def write_previews(folder: Path, previews: list[Preview]) -> None:
    """Write the PNGs (each atomically) under ``folder``."""
    for p in previews:
        path = artefact_path(folder, p.rel)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_png(path, p.pixels)
