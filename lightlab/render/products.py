"""
Render products
===============

What ``lightlab render`` and ``lightlab probe`` hand to users: radiance images as EXR (float32,
linear RGB, with provenance metadata) plus an sRGB PNG preview, and probes as JSON-ready dicts.
The same shapes serve both renderers (``renderer = "lightlab"`` or ``"mitsuba"``).

- :func:`image_metadata`, :func:`write_image`, :func:`probes_document`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lightlab import __version__
from lightlab.io.exr import write_exr
from lightlab.io.png import auto_exposure, preview_png
from lightlab.scene.schema import Scene

__all__ = ["image_metadata", "write_image", "probes_document"]


def image_metadata(scene: Scene, camera: str, renderer: str, spp: int, seconds: float, **extra: Any) -> dict:
    """EXR header attributes recording where an image came from.

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> m = image_metadata(load_scene("lambert_sphere"), "camera", "lightlab", 16, 0.1)
    >>> m["lightlab_scene"], m["lightlab_renderer"], len(m["lightlab_scene_hash"])
    ('lambert_sphere', 'lightlab', 64)
    """
    meta = {
        "lightlab_scene": scene.name,
        "lightlab_scene_hash": scene.content_hash,
        "lightlab_camera": camera,
        "lightlab_renderer": renderer,
        "lightlab_version": __version__,
        "lightlab_spp": int(spp),
        "lightlab_render_seconds": float(seconds),
        "lightlab_units": "radiance W/(m^2 sr), linear RGB",
    }
    meta.update({f"lightlab_{k}": v for k, v in extra.items()})
    return meta


def write_image(path: str | Path, radiance: np.ndarray, metadata: dict,
                error: np.ndarray | None = None) -> tuple[Path, Path]:
    """Write ``path`` (.exr) and its preview beside it (.png); both atomically. ``error`` (a render
    to a tolerance's per-pixel estimate, W/(m^2 sr)) goes into the EXR as the layer ``error``.

    The preview's tone mapping: exposure chosen so the 99th luminance percentile maps to display
    white (:func:`lightlab.io.png.auto_exposure`), clip, sRGB transfer curve, 8 bit. The EXR holds
    the physical values.

    Returns
    -------
    (exr, png)
        The two paths written.
    """
    path = Path(path)
    exr = write_exr(path, radiance, metadata, layers=None if error is None else {"error": error})
    png = preview_png(path.with_suffix(".png"), radiance, auto_exposure(radiance))
    return exr, png


def probes_document(scene: Scene, renderer: str, probes: list[dict], **extra: Any) -> dict:
    """The JSON document of ``lightlab probe``: scene, renderer and every probe's E and L.

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> probes_document(load_scene("cosine_law"), "lightlab", [])["renderer"]
    'lightlab'
    """
    doc = {"scene": scene.name, "renderer": renderer, "scene_hash": scene.content_hash,
           "units": {"E": "W/m^2", "L": "W/(m^2 sr)"}, "probes": probes}
    doc.update(extra)
    return doc
