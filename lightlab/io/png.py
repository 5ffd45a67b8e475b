"""
PNG previews
============

A PNG writer for 8-bit RGB images (Pillow's encoder, marked sRGB), the sRGB transfer curve,
and the one tone mapping lightlab uses for human previews of linear renders. Previews are for
eyes only: every comparison is done on the linear float images (:mod:`lightlab.io.exr`).

- :func:`write_png`
- :func:`srgb_encode`
- :func:`auto_exposure`
- :func:`preview_png`

References
----------
- IEC 61966-2-1:1999, "Multimedia systems and equipment - Colour measurement and management -
  Part 2-1: Default RGB colour space - sRGB" (the piecewise transfer function).
- W3C, "Portable Network Graphics (PNG) Specification (Third Edition)", 2025,
  https://www.w3.org/TR/png-3/ (signature, IHDR/IDAT/IEND chunks, CRC-32, filter type 0).
- ITU-R BT.709-6, relative luminance Y = 0.2126 R + 0.7152 G + 0.0722 B of linear sRGB primaries.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from lightlab.errors import LightlabError
from lightlab.io import replace_atomically

__all__ = ["write_png", "srgb_encode", "auto_exposure", "preview_png", "LUMINANCE_WEIGHTS"]

LUMINANCE_WEIGHTS = (0.2126, 0.7152, 0.0722)
"""Rec. 709 / sRGB relative-luminance weights of linear R, G, B."""

def _encode_png(rgb8: np.ndarray) -> bytes:
    """The bytes of an 8-bit truecolour PNG marked as sRGB (Pillow's encoder: the only importer of
    Pillow in lightlab)."""
    from PIL import Image  # Pillow comes with matplotlib; imported when a preview is written

    buffer = io.BytesIO()
    # the sRGB chunk's rendering intent 0 (perceptual): the values are sRGB-encoded (srgb_encode)
    Image.fromarray(rgb8, "RGB").save(buffer, format="PNG", compress_level=6, pnginfo=_srgb_info())
    return buffer.getvalue()


def _srgb_info():
    from PIL import PngImagePlugin

    info = PngImagePlugin.PngInfo()
    info.add(b"sRGB", b"\x00")
    return info


def write_png(path: str | os.PathLike, rgb8) -> Path:
    """Write an 8-bit RGB image as a PNG file, atomically.

    Parameters
    ----------
    path
        Destination ``.png`` file; its folder must exist. An existing file is replaced only once
        the new one is completely written.
    rgb8
        (H, W, 3) ``uint8`` array of sRGB-encoded values, row 0 at the top.

    Returns
    -------
    Path
        The destination path.

    Raises
    ------
    LightlabError
        The file cannot be written.
    ValueError
        ``rgb8`` is not a (H, W, 3) uint8 array with H, W >= 1.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> tmp = tempfile.TemporaryDirectory()
    >>> p = write_png(pathlib.Path(tmp.name) / "a.png", np.zeros((2, 4, 3), np.uint8))
    >>> data = p.read_bytes()
    >>> data[:8] == b"\\x89PNG\\r\\n\\x1a\\n", int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    (True, 4, 2)
    >>> tmp.cleanup()
    """
    path = Path(path)
    image = np.asarray(rgb8)
    if image.dtype != np.uint8:
        raise ValueError(f"write_png: rgb8 must be uint8, got dtype {image.dtype}")
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"write_png: rgb8 must have shape (H, W, 3) with H, W >= 1, got {image.shape}")
    if image.shape[0] >= 2**31 or image.shape[1] >= 2**31:
        raise ValueError(f"write_png: image too large for PNG, got {image.shape}")
    data = _encode_png(image)
    try:
        return replace_atomically(path, lambda tmp: Path(tmp).write_bytes(data))
    except OSError as exc:
        raise LightlabError(f"{path}: cannot write the PNG file: {exc.strerror or exc}") from exc


def srgb_encode(linear):
    """The sRGB transfer function (IEC 61966-2-1): linear values in [0, 1] to encoded values.

    ``V = 12.92 L`` for ``L <= 0.0031308``, else ``V = 1.055 L^(1/2.4) - 0.055``
    (:func:`lightlab.physics.colour.sRGB_encode`, colour-science's). Inputs are clipped to [0, 1] first (the
    standard's domain); NaN stays NaN.

    Parameters
    ----------
    linear
        Array-like of linear values (dimensionless, 1 = display white), any shape.

    Returns
    -------
    numpy.ndarray
        float64 array of the same shape, encoded values in [0, 1].

    Examples
    --------
    >>> [round(float(v), 6) for v in srgb_encode([0.0, 0.0031308, 0.18, 0.5, 1.0, 2.0])]
    [0.0, 0.04045, 0.461356, 0.735357, 1.0, 1.0]
    """
    from lightlab.physics.colour import sRGB_encode  # colour-science's curve (imported on first use)

    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    finite = np.isfinite(x)
    out = np.full(x.shape, np.nan)
    out[finite] = sRGB_encode(x[finite])
    return out


def auto_exposure(linear_rgb, percentile: float = 99.0) -> float:
    """The exposure (in stops) that maps a luminance percentile of an image to 1.

    Parameters
    ----------
    linear_rgb
        (..., 3) array of finite linear RGB values.
    percentile
        Percentile of the Rec. 709 luminance, in [0, 100], that should become display white.

    Returns
    -------
    float
        ``log2(1 / Y_p)``, or 0 when that luminance is not positive (a black image).

    Examples
    --------
    >>> import numpy as np
    >>> auto_exposure(np.full((4, 4, 3), 0.25))
    2.0
    """
    rgb = np.asarray(linear_rgb, dtype=np.float64)
    luminance = rgb @ np.asarray(LUMINANCE_WEIGHTS)
    y = float(np.percentile(luminance, percentile))
    return float(np.log2(1.0 / y)) if y > 0 and np.isfinite(y) else 0.0


def preview_png(path: str | os.PathLike, linear_rgb, exposure: float = 0.0) -> Path:
    """Write a tone-mapped 8-bit sRGB preview of a linear RGB image.

    Tone mapping (the only one lightlab uses): multiply by ``2**exposure``, clip to [0, 1],
    apply :func:`srgb_encode`, then round ``255 V`` to the nearest integer. With the default
    exposure 0 a linear value of 1 is display white, so previews of different renders of the same
    scene are directly comparable; pass ``exposure=auto_exposure(img)`` to fit a dim or bright
    image instead.

    Parameters
    ----------
    path
        Destination ``.png`` file (written atomically).
    linear_rgb
        (H, W, 3) array of linear RGB values; negative values show as black, +Inf as white.
    exposure
        Exposure in stops (a factor of ``2**exposure``), finite.

    Returns
    -------
    Path
        The destination path.

    Raises
    ------
    ValueError
        The image contains NaN (a bug upstream: NaN is never written), or has the wrong shape,
        or ``exposure`` is not finite.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> tmp = tempfile.TemporaryDirectory()
    >>> p = preview_png(pathlib.Path(tmp.name) / "a.png", np.full((1, 1, 3), 0.25), exposure=1)
    >>> p.suffix, round(float(srgb_encode(0.5)) * 255)
    ('.png', 188)
    >>> tmp.cleanup()
    """
    rgb = np.asarray(linear_rgb, dtype=np.float64)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"preview_png: linear_rgb must have shape (H, W, 3), got {rgb.shape}")
    nans = int(np.count_nonzero(np.isnan(rgb)))
    if nans:
        raise ValueError(f"preview_png: linear_rgb contains {nans} NaN values; refusing to write {path}")
    if not np.isfinite(exposure):
        raise ValueError(f"preview_png: exposure must be finite, got {exposure}")
    encoded = srgb_encode(rgb * 2.0 ** float(exposure))
    return write_png(path, np.rint(encoded * 255.0).astype(np.uint8))
