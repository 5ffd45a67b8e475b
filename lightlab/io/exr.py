"""
OpenEXR images
==============

Linear RGB images as single-part scanline OpenEXR files with 32-bit float channels R, G, B (ZIP
compression, lossless), plus a flat dictionary of metadata stored as header attributes. This is the
only module that imports OpenEXR (lazily, on first use).

- :func:`write_exr` (optionally with layers beside the radiance: ``error.R``, ``error.G``,
  ``error.B`` for a render to a tolerance)
- :func:`read_exr`, :func:`read_exr_layer`

Metadata encoding: every metadata value is stored as a *string* attribute under its own key (so
any EXR viewer shows it), and one extra string attribute, :data:`METADATA_TYPES_KEY`, records a
JSON map from each key to ``"str"``, ``"int"`` or ``"float"``. Numbers are written with ``repr``
(the shortest string that round-trips), so floats come back bit-exact; EXR's own ``float``
attribute is only 32 bits and its ``int`` only 32 bits, which is why they are not used. Header
attributes of files written by other programs come back as :func:`read_exr` finds them when they
are strings or numbers; attributes of other types are left out.

References
----------
- Kainz, Bogart, Stanczyk, Hillman: "Technical Introduction to OpenEXR", Academy Software
  Foundation, https://openexr.com/en/latest/TechnicalIntroduction.html
- OpenEXR file layout (magic number 0x762f3101), https://openexr.com/en/latest/OpenEXRFileLayout.html
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import json
import numbers
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from lightlab.errors import LightlabError
from lightlab.io import replace_atomically

__all__ = ["write_exr", "read_exr", "beyond_float32", "METADATA_TYPES_KEY", "RESERVED_KEYS"]

METADATA_TYPES_KEY = "lightlab.metadataTypes"
"""Header attribute holding the JSON map key -> "str" | "int" | "float" of the metadata."""

RESERVED_KEYS = frozenset(
    {
        "channels", "compression", "dataWindow", "displayWindow", "lineOrder", "pixelAspectRatio",
        "screenWindowCenter", "screenWindowWidth", "type", "name", "tiles", "version", "chunkCount",
        "view", "multiView", METADATA_TYPES_KEY,
    }
)  # fmt: skip
"""Header attribute names that OpenEXR itself uses (and lightlab's type map): not metadata keys."""

_MAGIC = b"\x76\x2f\x31\x01"  # 20000630 as a little-endian int32
_TYPES = {"str": str, "int": int, "float": float}


def _encode_metadata(metadata: dict | None) -> dict[str, str]:
    """Header attributes (all strings) for ``metadata``, plus the type map."""
    header: dict[str, str] = {}
    types: dict[str, str] = {}
    for key, value in (metadata or {}).items():
        if not isinstance(key, str) or not key:
            raise ValueError(f"EXR metadata keys must be non-empty strings, got {key!r}")
        if key in RESERVED_KEYS:
            raise ValueError(f"EXR metadata key {key!r} is reserved by OpenEXR or lightlab")
        if isinstance(value, str):
            kind, text = "str", value
        elif isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, numbers.Real)):
            raise TypeError(f"EXR metadata {key!r}: value must be str, int or float, got {type(value).__name__}")
        elif isinstance(value, numbers.Integral):  # numpy integers too, stored as Python ints
            kind, text = "int", repr(int(value))
        else:  # numpy floats too; repr of a Python float is the shortest exact decimal
            kind, text = "float", repr(float(value))
        header[key] = text
        types[key] = kind
    if types:
        header[METADATA_TYPES_KEY] = json.dumps(types, sort_keys=True)
    return header


def beyond_float32(values: Any) -> int:
    """How many finite values lie beyond float32's range (they are stored as +-3.4e38 in an EXR).

    Examples
    --------
    >>> beyond_float32([1.0, 1e39, -1e300, float("inf")])
    2
    """
    x = np.asarray(values, dtype=np.float64)
    return int(np.count_nonzero(np.isfinite(x) & (np.abs(x) > float(np.finfo(np.float32).max))))


def write_exr(path: str | os.PathLike, rgb, metadata: dict[str, str | float | int] | None = None,
              layers: dict[str, Any] | None = None) -> Path:
    """Write a linear RGB image as a float32 OpenEXR file, atomically.

    Parameters
    ----------
    path
        Destination ``.exr`` file; its folder must exist. An existing file is replaced only once
        the new one is completely written.
    rgb
        (H, W, 3) array of linear RGB values (radiance in W/(m^2 sr), or whatever linear quantity
        the caller stores); float64 is cast to float32 (round to nearest). Row 0 is the top row.
        NaN and Inf are stored as they are (EXR allows them); finite values beyond float32's range
        are stored as +-3.4e38 (see :func:`beyond_float32`).
    metadata
        Flat mapping of header attributes: keys are non-empty strings not in :data:`RESERVED_KEYS`,
        values are ``str``, ``int`` or ``float`` (numpy integers and floats are converted to
        these; ``bool`` is refused as ambiguous); they are stored as strings (see the module
        docstring) and :func:`read_exr` gives back the same values and types.
    layers
        Further (H, W, 3) images stored beside the radiance as EXR layers: ``{"error": e}`` writes
        the channels ``error.R``, ``error.G``, ``error.B`` (float32, cast like ``rgb``), which
        :func:`read_exr_layer` reads back.

    Returns
    -------
    Path
        The destination path.

    Raises
    ------
    LightlabError
        The file cannot be written (missing folder, permissions, full disk).
    ValueError, TypeError
        ``rgb`` is not (H, W, 3) with H, W >= 1, or a metadata key/value is not allowed (bugs of
        the caller, not user input).

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> tmp = tempfile.TemporaryDirectory()
    >>> p = pathlib.Path(tmp.name) / "img.exr"
    >>> _ = write_exr(p, np.full((2, 3, 3), 0.1), {"spp": 64, "scene": "cornell"})
    >>> rgb, meta = read_exr(p)
    >>> rgb.shape, str(rgb.dtype), float(rgb[0, 0, 0]) == float(np.float32(0.1)), meta
    ((2, 3, 3), 'float32', True, {'scene': 'cornell', 'spp': 64})
    >>> tmp.cleanup()
    """
    import OpenEXR

    path = Path(path)
    pixels = _float32_image(rgb, "rgb")
    channels: dict[str, np.ndarray] = {"RGB": pixels}
    for name, image in (layers or {}).items():
        if not name or "." in name or name == "RGB":
            raise ValueError(f"write_exr: layer name {name!r}: expected a non-empty name without '.'")
        layer = _float32_image(image, f"layer {name!r}")
        if layer.shape != pixels.shape:
            raise ValueError(f"write_exr: layer {name!r} has shape {layer.shape}, the image {pixels.shape}")
        for i, c in enumerate("RGB"):
            channels[f"{name}.{c}"] = np.ascontiguousarray(layer[..., i])
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    header.update(_encode_metadata(metadata))

    def write(tmp: str) -> None:
        OpenEXR.File(header, channels).write(tmp)

    try:
        return replace_atomically(path, write)
    except (OSError, RuntimeError) as exc:
        raise LightlabError(f"{path}: cannot write the EXR file: {exc}") from exc


def _float32_image(values: Any, what: str) -> np.ndarray:
    """An (H, W, 3) real array as contiguous float32; finite values beyond float32's range are
    stored as +-3.4e38, not turned into inf by the cast."""
    pixels = np.asarray(values)
    if pixels.ndim != 3 or pixels.shape[2] != 3 or pixels.shape[0] < 1 or pixels.shape[1] < 1:
        raise ValueError(f"write_exr: {what} must have shape (H, W, 3) with H, W >= 1, got {pixels.shape}")
    if not np.issubdtype(pixels.dtype, np.number) or np.iscomplexobj(pixels):
        raise TypeError(f"write_exr: {what} must be a real numeric array, got dtype {pixels.dtype}")
    big = float(np.finfo(np.float32).max)
    if pixels.dtype != np.float32:
        with np.errstate(invalid="ignore"):
            pixels = np.where(np.isfinite(pixels), np.clip(pixels, -big, big), pixels)
    return np.ascontiguousarray(pixels, dtype=np.float32)


def read_exr_layer(path: str | os.PathLike, name: str) -> np.ndarray | None:
    """The (H, W, 3) float32 layer ``name`` (channels ``name.R``, ``name.G``, ``name.B``) of an
    OpenEXR file written by :func:`write_exr`, or None when the file has no such layer.

    Raises
    ------
    LightlabError
        The file cannot be read or is not an OpenEXR file (as :func:`read_exr`).

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> tmp = tempfile.TemporaryDirectory()
    >>> p = pathlib.Path(tmp.name) / "img.exr"
    >>> _ = write_exr(p, np.ones((2, 2, 3)), layers={"error": np.full((2, 2, 3), 1e-6)})
    >>> read_exr_layer(p, "error")[0, 0].tolist() == [float(np.float32(1e-6))] * 3, read_exr_layer(p, "other")
    (True, None)
    >>> tmp.cleanup()
    """
    read_exr(path)  # the same checks and messages for a missing or broken file
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as exr:
        channels = exr.channels()
        names = [f"{name}.{c}" for c in "RGB"]
        if not all(n in channels for n in names):
            return None
        return np.stack([np.asarray(channels[n].pixels, dtype=np.float32) for n in names], axis=-1)


def _decode_metadata(header: dict) -> dict[str, str | float | int]:
    """The metadata in an EXR header: lightlab's typed keys, else other string/number attributes."""
    types: dict = {}
    if isinstance(header.get(METADATA_TYPES_KEY), str):
        try:
            loaded = json.loads(header[METADATA_TYPES_KEY])
            types = loaded if isinstance(loaded, dict) else {}
        except ValueError:
            types = {}
    metadata: dict[str, str | float | int] = {}
    for key in sorted(header):
        if key in RESERVED_KEYS:
            continue
        value = header[key]
        kind = types.get(key)
        if isinstance(value, str) and kind in _TYPES:
            try:
                metadata[key] = _TYPES[kind](value)
                continue
            except ValueError:
                pass  # edited by hand: keep the string
        if isinstance(value, (str, int, float)) and not isinstance(value, bool):
            metadata[key] = value
    return metadata


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: push out what C and C++ code left in the C library's stdio buffers."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _native_output_captured(lines: list[str]) -> Iterator[None]:
    """Capture what is printed during the block (file descriptors 1 and 2, sys.stdout/stderr).

    OpenEXR reports a corrupted file by printing (from C++ to the descriptors, and through
    ``sys.stdout``) as well as by raising. Capturing keeps a command's stdout (a JSON report, say)
    clean and lets the detail go into the error message. The non-blank lines are appended to
    ``lines`` when the block ends; if the descriptors cannot be duplicated, nothing is captured.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    _flush_c_stdio()
    saved: list[int] = []
    try:
        saved += [os.dup(1)]
        saved += [os.dup(2)]
        sink = tempfile.TemporaryFile()
    except OSError:
        for fd in saved:
            os.close(fd)
        yield
        return
    python_side = io.StringIO()  # the bindings print warnings through sys.stdout (pybind11 py::print)
    with sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(python_side), contextlib.redirect_stderr(python_side):
                yield
        finally:
            _flush_c_stdio()  # C++ std::cout writes through C's buffered stdout
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            text = sink.read().decode("utf-8", "replace") + python_side.getvalue()
            lines.extend(line.strip() for line in text.splitlines() if line.strip())


def read_exr(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, str | float | int]]:
    """Read the RGB channels and the metadata of an OpenEXR file.

    Parameters
    ----------
    path
        An OpenEXR file whose first part has R, G and B channels (an A channel is ignored). Half
        and float channels are returned as float32.

    Returns
    -------
    rgb : numpy.ndarray
        (H, W, 3) float32 array, row 0 at the top.
    metadata : dict
        The metadata given to :func:`write_exr` with their original types; for files written by
        other programs, their non-standard string and number header attributes.

    Raises
    ------
    LightlabError
        The file is missing, is not an OpenEXR file, is truncated or corrupted, or has no R, G, B
        channels; the message names the file.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> tmp = tempfile.TemporaryDirectory()
    >>> p = pathlib.Path(tmp.name) / "img.exr"
    >>> _ = write_exr(p, np.arange(6.0).reshape(1, 2, 3), {"exposure": 0.1})
    >>> rgb, meta = read_exr(p)
    >>> rgb.tolist(), meta
    ([[[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]], {'exposure': 0.1})
    >>> tmp.cleanup()
    """
    path = Path(path)
    if not path.exists():
        raise LightlabError(f"{path}: EXR file not found")
    if not path.is_file():
        raise LightlabError(f"{path}: is not a file")
    try:
        with open(path, "rb") as f:
            magic = f.read(4)
    except OSError as exc:
        raise LightlabError(f"{path}: cannot read the EXR file: {exc.strerror or exc}") from exc
    if magic != _MAGIC:
        raise LightlabError(f"{path}: not an OpenEXR file (wrong magic number)")

    import OpenEXR

    printed: list[str] = []
    try:
        with _native_output_captured(printed):
            with OpenEXR.File(str(path)) as exr:
                header = dict(exr.header())
                channels = exr.channels()
                names = sorted(channels)
                group = "RGB" if "RGB" in channels else "RGBA" if "RGBA" in channels else None
                if group is not None:
                    pixels = np.array(channels[group].pixels[..., :3], dtype=np.float32, copy=True)
    except Exception as exc:  # OpenEXR reports corruption as RuntimeError, ValueError, ...
        detail = [line.split(": ", 1)[-1] for line in printed if "Warning" not in line]
        reason = (detail or str(exc).splitlines() or [type(exc).__name__])[0]
        raise LightlabError(f"{path}: corrupted or truncated EXR file ({reason})") from exc
    if group is None:
        raise LightlabError(f"{path}: EXR file has no R, G, B channels (found: {', '.join(names) or 'none'})")
    if pixels.ndim != 3 or pixels.shape[2] != 3:
        raise LightlabError(f"{path}: EXR RGB channels have an unexpected shape {pixels.shape}")
    return pixels, _decode_metadata(header)
