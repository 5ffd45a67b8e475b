"""
Scene loader
============

TOML scene file -> validated :class:`~lightlab.scene.schema.Scene`. Every problem is reported as
one line: ``FILE: key.path: what is wrong (what is allowed)``, raised as
:class:`~lightlab.errors.LightlabError`; nothing is rendered or written for an invalid scene.
The format is documented in ``reference_scenes/README.md``.

- :func:`load_scene`, :func:`reference_scene_paths`, :data:`REFERENCE_SCENES_DIR` (the shipped scenes,
  read as package data of :data:`SHIPPED_PACKAGE`).
"""

from __future__ import annotations

import contextvars
import difflib
import hashlib
import json
import math
import re
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.physics.brdfs import BRDFS, make_brdf, parameter_kind, parameter_names
from lightlab.physics.brdfs.user import UserBRDF, load_brdf
from lightlab.errors import LightlabError
from lightlab.physics.fog import ExponentialFog, LinearFog
from lightlab.physics.lights import (
    AmbientLight,
    Attenuation,
    CosineProfile,
    DirectionalLight,
    MitsubaProfile,
    PointLight,
    SpotLight,
)
from lightlab.scene import mesh as meshes
from lightlab.scene.checks import CHECKS, CIE171_CASES, mitsuba_counterpart_missing
from lightlab.scene.schema import (
    SPECTRAL_FIELDS,
    AreaLight,
    Camera,
    Disk,
    Mesh,
    Probe,
    Rectangle,
    Scene,
    SpectralColour,
    Sphere,
    orthonormal_basis,
)

__all__ = ["load_scene", "reference_scene_paths", "REFERENCE_SCENES_DIR", "SHIPPED_PACKAGE", "MAX_PIXELS", "MAX_SPP",
           "DERIVATION_VERSION", "content_hash"]

SHIPPED_PACKAGE = "lightlab.reference_scenes"
"""The package whose data are the shipped scenes and their committed references (pyproject.toml maps
it to ``reference_scenes/`` at the top of the repository)."""


def _shipped_scenes_dir() -> Path:
    """The folder of the shipped scenes, found through :mod:`importlib.resources`.

    An installed wheel holds them as real files in ``site-packages/lightlab/reference_scenes``; an
    editable install maps the package onto the checkout's ``reference_scenes/``. A checkout imported
    without being installed (``PYTHONPATH``, or an install made before the mapping) has no such
    package: its ``reference_scenes/`` beside ``lightlab/`` is used.
    """
    try:
        root = resources.files(SHIPPED_PACKAGE)
    except ModuleNotFoundError:
        root = None
    if root is not None:
        if isinstance(root, Path):  # a regular package
            return root
        readme = root.joinpath("README.md")  # a namespace package (no __init__.py): a MultiplexedPath
        if isinstance(readme, Path) and readme.is_file():
            return readme.parent
    return Path(__file__).resolve().parents[2] / "reference_scenes"


REFERENCE_SCENES_DIR = _shipped_scenes_dir()
"""The shipped scenes: ``reference_scenes/`` at the top of the repository, installed as the package
data of :data:`SHIPPED_PACKAGE` (a real folder in site-packages for a wheel, the checkout's folder
for an editable install)."""

MAX_PIXELS = 4096 * 4096
"""Largest image a scene may ask for (memory safety)."""
MAX_SPP = 1 << 16
"""Largest pixel-footprint sample count."""
MAX_LENGTH = 1e100
"""Largest coordinate or size (m) a scene may use: squares of lengths stay far from float64's range."""
MAX_FILE_BYTES = 4 << 20
"""Largest scene file (a scene states only what it needs; 4 MiB is far beyond any)."""
PROBE_TOLERANCE = 1e-9
"""How far (relative to 1 + |p|) a probe may lie from its surface."""
SPECTRUM_TYPES = ("samples", "illuminant", "blackbody", "constant")
"""The kinds of spectrum table a colour may be (see reference_scenes/README.md)."""
MAX_SPECTRUM_SAMPLES = 100_000
"""Most samples a sampled spectrum may have."""
SPECTRAL_CHECKS = ("images", "probes")
"""The checks a spectral scene may declare (the analytic checks are written for RGB values)."""
SPECTRAL_STEPS = (1.0, 2.0, 5.0, 10.0)
"""Allowed wavelength steps (nm) of lightlab's spectral rendering (they divide 360..830 nm)."""

DERIVATION_VERSION = 1
"""Version of how lightlab derives colours it does not read literally from a scene file: spectra
from ``type = "illuminant" | "blackbody" | "samples" | "constant"`` tables (lightlab.physics.colour and the
colour-science tables it uses), and radiometric values from photometric ones (lightlab.physics.photometry:
K_D65, the CMFs, the D65 assumption of photometric white lights).

It enters the content hash of every scene with a derived colour (see :func:`content_hash`), in place
of the derived floats themselves: those are computed at run time and their last bits depend on the
CPU (numpy's SIMD exp/log/pow paths differ between AVX2 and AVX-512), while a reference must be fresh
on every machine. RULE: bump this integer in the same change as any change to the colour or
photometry derivation code or tables that alters a derived value by more than rounding (a new
constant, another table, another interpolation), and re-render the references of the spectral and
photometric scenes (``lightlab reference <scene>``). Scenes whose colours are all literal RGB do not
depend on it, and their references stay fresh.

A tripwire test (tests/scene/test_content_hash.py) records the derived colours of the shipped scenes to 9
significant digits with this version, so a derivation change without a bump fails there.
"""

_SPECTRA_OF: dict[int, dict[str, Any]] = {}
"""Spectral fields of the objects built while loading (id -> {attr: Spectrum}); cleared per file."""

_COLOURS: contextvars.ContextVar[list] = contextvars.ContextVar("lightlab_scene_colours")
"""Every colour read while loading one file: (key, RGB tuple or Spectrum, role, owner object)."""


class _Reader:
    """Reads one TOML table, tracking the key path for error messages and unknown keys."""

    def __init__(self, file: str, path: str, table: Any):
        self.file = file
        self.path = path
        if not isinstance(table, dict):
            self.fail(f"must be a table, got {_kind(table)}")
        self.table = table
        self.used: set[str] = set()
        self.known: set[str] = set()

    def where(self, key: str | None = None) -> str:
        if key is None:
            return self.path or "(top level)"
        return f"{self.path}.{key}" if self.path else key

    def fail(self, message: str, key: str | None = None) -> None:
        raise LightlabError(f"{self.file}: {self.where(key)}: {message}")

    def has(self, key: str) -> bool:
        self.known.add(key)
        return key in self.table

    def raw(self, key: str, default: Any = ..., required: bool = False) -> Any:
        self.used.add(key)
        if key not in self.table:
            if required or default is ...:
                self.fail("is required" + self.misspelt(key), key)
            return default
        return self.table[key]

    def misspelt(self, *keys: str) -> str:
        """A hint naming a key of the table that looks like a misspelling of one of ``keys``."""
        unread = [k for k in self.table if k not in self.used and k not in self.known]
        pairs = [(difflib.SequenceMatcher(None, key, k).ratio(), k, key) for key in keys for k in unread]
        best = max(pairs, default=None)
        if best is None or best[0] < 0.6:
            return ""
        return f" ('{best[1]}' is not a key here: a misspelling of '{best[2]}'?)"

    def number(self, key: str, default: Any = ..., *, lo: float = -math.inf, hi: float = math.inf,
               lo_open: bool = False, required: bool = False) -> float:
        value = self.raw(key, default, required)
        if value is None:
            return value
        return _number(self, key, value, lo, hi, lo_open)

    def integer(self, key: str, default: Any = ..., *, lo: int = 1, hi: int = 1 << 31) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"must be an integer, got {_kind(value)}", key)
        if not lo <= value <= hi:
            self.fail(f"must be between {lo} and {hi}, got {value}", key)
        return int(value)

    def string(self, key: str, default: Any = ..., *, allowed: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            self.fail(f"must be a string, got {_kind(value)}", key)
        if allowed is not None and value not in allowed:
            self.fail(f"unknown value {value!r} (allowed: {', '.join(allowed)})", key)
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            self.fail(f"must be true or false, got {_kind(value)}", key)
        return value

    def vector(self, key: str, default: Any = ..., *, unit: bool = False) -> tuple[float, float, float]:
        value = self.raw(key, default)
        if not isinstance(value, list) or len(value) != 3:
            got = f"{len(value)} values" if isinstance(value, list) else _kind(value)
            self.fail(f"must be a list of 3 numbers, got {got}", key)
        bound = math.inf if unit else MAX_LENGTH
        v = tuple(_number(self, f"{key}[{i}]", x, -bound, bound, False) for i, x in enumerate(value))
        if unit:
            big = max(abs(c) for c in v)
            if big == 0.0:
                self.fail(f"must be a non-zero direction, got {list(value)}", key)
            scaled = [c / big for c in v]  # no overflow or underflow of the squares
            norm = math.sqrt(sum(c * c for c in scaled))
            v = tuple(c / norm for c in scaled)
        return v  # type: ignore[return-value]

    def colour(self, key: str, default: Any = ...) -> tuple[float, float, float]:
        """An RGB colour: a number (grey) or a list of 3 numbers >= 0."""
        value = self.raw(key, default)
        if isinstance(value, dict):
            self.fail("must be a number or a list of 3 numbers (RGB); spectra are allowed only for the colours of "
                      "point, spot, directional and area lights and for BRDF kd / ks", key)
        rgb = self._rgb(key, value)
        _record(self.where(key), rgb)
        return rgb

    def colour_or_spectrum(self, key: str, role: str, default: Any = ...) -> Any:
        """An RGB colour, or a spectrum table (``{ type = "blackbody", ... }``) as a
        :class:`lightlab.physics.colour.Spectrum`; ``role`` is ``"emission"`` or ``"reflectance"``."""
        value = self.raw(key, default)
        if isinstance(value, dict):
            spectrum = _spectrum(_Reader(self.file, self.where(key), value), role)
            _record(self.where(key), spectrum)
            return spectrum
        rgb = self._rgb(key, value)
        _record(self.where(key), rgb)
        return rgb

    def _rgb(self, key: str, value: Any) -> tuple[float, float, float]:
        if isinstance(value, list):
            if len(value) != 3:
                self.fail(f"must be a number or a list of 3 numbers (RGB), got {len(value)} values", key)
            rgb = tuple(_number(self, f"{key}[{i}]", x, 0.0, math.inf, False) for i, x in enumerate(value))
        else:
            g = _number(self, key, value, 0.0, math.inf, False)
            rgb = (g, g, g)
        return rgb  # type: ignore[return-value]

    def numbers(self, key: str, lo: float, hi: float, lo_open: bool = False) -> list[float]:
        """A non-empty list of numbers (at most :data:`MAX_SPECTRUM_SAMPLES`)."""
        value = self.raw(key)
        if not isinstance(value, list) or not value:
            self.fail(f"must be a non-empty list of numbers, got {_kind(value) if not isinstance(value, list) else 'an empty list'}",
                      key)
        if len(value) > MAX_SPECTRUM_SAMPLES:
            self.fail(f"has {len(value)} values, more than the {MAX_SPECTRUM_SAMPLES} allowed", key)
        return [_number(self, f"{key}[{i}]", x, lo, hi, lo_open) for i, x in enumerate(value)]

    def table_list(self, key: str) -> list[Any]:
        value = self.raw(key, [])
        if isinstance(value, dict):
            value = [value]
        if not isinstance(value, list):
            self.fail(f"must be an array of tables ([[{key}]]), got {_kind(value)}", key)
        return value

    def finish(self, allowed_extra: tuple[str, ...] = ()) -> None:
        unknown = [k for k in self.table if k not in self.used and k not in allowed_extra]
        if unknown:
            known = sorted(self.used | self.known | set(allowed_extra))
            self.fail(f"unknown key (allowed here: {', '.join(known)})", unknown[0])


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"number {value!r}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


def _number(r: _Reader, key: str, value: Any, lo: float, hi: float, lo_open: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        r.fail(f"must be a number, got {_kind(value)}", key)
    value = float(value)
    if math.isnan(value):
        r.fail("must be a number, got nan", key)
    if math.isinf(value):
        r.fail(f"must be finite, got {value}", key)
    if (value <= lo if lo_open else value < lo) or value > hi:
        lo_txt = f"> {lo:g}" if lo_open else f">= {lo:g}"
        rng = lo_txt if hi == math.inf else f"in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
        r.fail(f"must be {rng}, got {value:g}", key)
    return value


def _record(key: str, value: Any) -> None:
    colours = _COLOURS.get(None)
    if colours is not None:
        colours.append((key, value))


def _spectrum(r: _Reader, role: str) -> Any:
    """A spectrum table -> :class:`lightlab.physics.colour.Spectrum` (imports colour-science: only spectral scenes pay)."""
    from lightlab.physics.colour import Spectrum

    kind = r.string("type", allowed=SPECTRUM_TYPES)
    try:
        if kind == "samples":
            wavelengths = r.numbers("wavelengths", 0.0, 1e5, lo_open=True)
            values = r.numbers("values", 0.0, math.inf)
            if len(values) != len(wavelengths):
                r.fail(f"must have as many values as wavelengths ({len(wavelengths)}), got {len(values)}", "values")
            scale = r.number("scale", 1.0, lo=0.0)
            spectrum = Spectrum.from_samples(wavelengths, values)
            if scale != 1.0:
                spectrum = spectrum.scaled(scale)
        elif kind == "illuminant":
            spectrum = Spectrum.illuminant(r.string("name"), r.number("scale", 1.0, lo=0.0))
        elif kind == "blackbody":
            spectrum = Spectrum.blackbody(r.number("temperature", lo=0.0, hi=1e6, lo_open=True),
                                          r.number("scale", 1.0, lo=0.0))
        else:
            spectrum = Spectrum.constant(r.number("value", lo=0.0))
    except ValueError as exc:
        r.fail(str(exc))
    r.finish()
    if role == "reflectance" and max(spectrum.values) > 1.0:
        r.fail(f"a reflectance spectrum must lie in [0, 1], its largest value is {max(spectrum.values):g}")
    if not math.isfinite(max(spectrum.values)):
        r.fail("the spectrum's values overflow (use a smaller scale)")
    return spectrum


def _emission(r: _Reader, radiometric: str, photometric: str) -> Any:
    """A light's colour: ``radiometric`` (RGB or spectrum) or ``photometric`` (cd, lx or cd/m^2), the
    latter shaped by an optional ``spectrum`` table (else RGB white under the D65 assumption of
    :func:`lightlab.physics.photometry.luminous_from_rgb`)."""
    if not r.has(photometric):
        if r.has("spectrum"):
            r.fail(f"'spectrum' gives the spectral shape of '{photometric}'; for a spectral {radiometric} write "
                   f"{radiometric} = {{ type = ... }}", "spectrum")
        if not r.has(radiometric):
            other = [k for k in ("luminous_intensity", "illuminance", "luminance") if k != photometric and k in r.table]
            if other:
                r.fail(f"'{other[0]}' is not for this light type: give '{radiometric}' or '{photometric}'", other[0])
            r.fail(f"is required (or '{photometric}', its photometric counterpart)" + r.misspelt(radiometric, photometric),
                   radiometric)
        return r.colour_or_spectrum(radiometric, "emission")
    if r.has(radiometric):
        r.fail(f"give one of '{radiometric}' (radiometric) and '{photometric}' (photometric), not both", photometric)
    from lightlab.physics import photometry

    value = r.number(photometric, lo=0.0)
    if r.has("spectrum"):
        shape = _spectrum(_Reader(r.file, r.where("spectrum"), r.raw("spectrum")), "emission")
        visible = photometry.luminous(shape)
        if not visible > 0.0:
            r.fail("the spectrum has no visible light (its luminous value is 0): it cannot carry a photometric value",
                   "spectrum")
        spectrum = shape.scaled(value / visible)
        _record(r.where(photometric), spectrum)
        return spectrum
    g = value / photometry.luminous_from_rgb((1.0, 1.0, 1.0))
    rgb = (g, g, g)
    _record(r.where(photometric), _PhotometricRGB(rgb))
    return rgb


class _PhotometricRGB(tuple):
    """An RGB white light converted from a photometric value (the D65 assumption): fine in an RGB scene,
    meaningless in a spectral one, where a grey light is a flat spectrum per nanometre."""


def _placeholder(value: Any) -> tuple[float, float, float]:
    """The RGB field of a spectral colour: its luminance Y (relative) as grey. Only spectral code reads
    spectral scenes, and it replaces the field per wavelength (:meth:`Scene.at_wavelengths`)."""
    if isinstance(value, tuple):
        return value
    from lightlab.physics.colour import spectrum_to_XYZ

    y = float(spectrum_to_XYZ(value)[1])
    return (y, y, y)


# -- sections --------------------------------------------------------------------------------

def _camera(r: _Reader, index: int | None) -> Camera:
    kind = r.string("type", "perspective", allowed=("perspective",))
    del kind
    origin = r.vector("origin")
    target = r.vector("target")
    up = r.vector("up", [0.0, 0.0, 1.0], unit=True)
    if np.linalg.norm(np.subtract(target, origin)) < 1e-300:
        r.fail("must differ from origin", "target")
    forward = np.subtract(target, origin)
    if np.linalg.norm(np.cross(forward / np.linalg.norm(forward), up)) < 1e-9:
        r.fail("must not be parallel to the viewing direction (target - origin)", "up")
    fov = r.number("fov", 40.0, lo=0.0, hi=179.0, lo_open=True)
    width = r.integer("width", 64, hi=4096)
    height = r.integer("height", 64, hi=4096)
    if width * height > MAX_PIXELS:
        r.fail(f"width x height must be at most {MAX_PIXELS} pixels")
    spp = r.integer("spp", 16, hi=MAX_SPP)
    name = r.string("name", "camera" if index is None else f"camera{index}")
    r.finish()
    return Camera(origin, target, up, fov, width, height, spp, name)


USER_BRDF = "user"
"""The ``bsdf`` type of a user BRDF: ``{ type = "user", spec = "brdfs/ggx.py:GGX", params = { alpha = 0.3 } }``
(:mod:`lightlab.physics.brdfs.user`; a file spec is relative to the scene file's folder)."""


def _user_bsdf(r: _Reader, base: Path, hashes: list[bytes]) -> Any:
    """A user BRDF, loaded and validated by :func:`lightlab.physics.brdfs.user.load_brdf` (the class,
    its parameters, ``eval`` on its validation probe); the bytes of its class's source file enter the
    content hash, so its references go stale when its code changes."""
    spec = r.string("spec")
    table = r.raw("params", {})
    if not isinstance(table, dict):
        r.fail(f"must be a table of the class's keyword parameters ({{ alpha = 0.3 }}), got {_kind(table)}", "params")
    params: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, list):
            value = tuple(_number(r, f"params.{key}[{i}]", v, -math.inf, math.inf, False) for i, v in enumerate(value))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            value = _number(r, f"params.{key}", value, -math.inf, math.inf, False)
        elif not isinstance(value, (str, bool)):
            r.fail(f"must be a number, a list of numbers, a string or true/false, got {_kind(value)}", f"params.{key}")
        params[key] = value
    r.finish()
    try:
        brdf = load_brdf(spec, params, base=base)
    except LightlabError as exc:
        r.fail(str(exc))
    if not isinstance(brdf, UserBRDF):
        r.fail(f"{spec!r} is a built-in BRDF: write bsdf = {{ type = \"{spec}\", ... }}", "spec")
    if not brdf.files or not Path(brdf.files[0]).is_file():
        r.fail(f"{spec}: the source file of its class cannot be found (it enters the scene's content hash)", "spec")
    hashes.append(Path(brdf.files[0]).read_bytes())
    return brdf


def _check_user_brdfs(top: _Reader, shapes: list, lights: list, spectral: bool) -> None:
    """What a user BRDF (no kd, no ks: its eval is the whole BRDF) cannot take part in: a spectral
    scene (its eval gives RGB values) and the seed's ambient term kd E_amb / pi (it needs a kd)."""
    for i, shape in enumerate(shapes):
        if not isinstance(shape.bsdf, UserBRDF):
            continue
        if spectral:
            top.fail(f"user BRDF {shape.bsdf.name} in a spectral scene: its eval gives RGB values, not a spectrum "
                     "(give the scene's colours as RGB)", f"shapes[{i}].bsdf")
        if any(isinstance(light, AmbientLight) for light in lights):
            top.fail(f"user BRDF {shape.bsdf.name} under ambient light: the seed's ambient term kd E_amb / pi needs a "
                     "kd, and a user BRDF has none (remove the ambient light, or use a built-in BRDF)",
                     f"shapes[{i}].bsdf")


def _bsdf(r: _Reader, base: Path | None = None, hashes: list[bytes] | None = None) -> Any:
    name = r.string("type", "lambert", allowed=tuple(BRDFS) + (USER_BRDF,))
    if name == USER_BRDF:
        return _user_bsdf(r, base if base is not None else Path.cwd(), hashes if hashes is not None else [])
    allowed = parameter_names(name)
    params: dict[str, Any] = {}
    for key in allowed:
        if not r.has(key):
            continue
        kind = parameter_kind(name, key)
        if key in ("kd", "ks"):
            params[key] = r.colour_or_spectrum(key, "reflectance" if key == "kd" else "scale")
        elif key == "alpha":
            params[key] = r.number(key, lo=0.0, lo_open=True)
        elif isinstance(kind, tuple):  # masking, fresnel
            params[key] = r.string(key, allowed=kind)
        elif kind == "rgb":  # f0, eta, k: recorded like colours (a spectral scene needs them grey)
            params[key] = r.colour(key)
        else:
            params[key] = r.number(key, lo=0.0)
    r.finish()
    spectra = {k: v for k, v in params.items() if k in ("kd", "ks") and not isinstance(v, tuple)}
    params.update({k: _placeholder(v) for k, v in spectra.items()})
    try:
        brdf = make_brdf(name, **params)
    except ValueError as exc:
        r.fail(str(exc))
    _SPECTRA_OF[id(brdf)] = spectra
    return brdf


def _shape(r: _Reader, index: int, base: Path, hashes: list[bytes]) -> Any:
    kind = r.string("type", allowed=("rectangle", "disk", "sphere", "mesh"))
    name = r.string("name", f"{kind}{index}")
    bsdf_table = r.raw("bsdf", {"type": "lambert", "kd": 0.5})
    bsdf = _bsdf(_Reader(r.file, r.where("bsdf"), bsdf_table), base, hashes)
    if kind == "rectangle":
        centre = r.vector("center", [0.0, 0.0, 0.0])
        normal = r.vector("normal", [0.0, 0.0, 1.0], unit=True)
        if r.has("tangent"):
            t = np.asarray(r.vector("tangent", unit=True))
            t = t - np.dot(t, normal) * np.asarray(normal)
            if np.linalg.norm(t) < 1e-9:
                r.fail("must not be parallel to normal", "tangent")
            tangent = tuple(float(c) for c in t / np.linalg.norm(t))
        else:
            tangent = orthonormal_basis(normal)[0]
        size = r.raw("size", [1.0, 1.0])
        if not isinstance(size, list) or len(size) != 2:
            r.fail("must be a list of 2 numbers [width, height]", "size")
        sx, sy = (_number(r, f"size[{i}]", v, 0.0, MAX_LENGTH, True) for i, v in enumerate(size))
        r.finish()
        return Rectangle(name, bsdf, centre, normal, tangent, (sx, sy))
    if kind == "disk":
        centre = r.vector("center", [0.0, 0.0, 0.0])
        normal = r.vector("normal", [0.0, 0.0, 1.0], unit=True)
        radius = r.number("radius", 1.0, lo=0.0, lo_open=True, hi=MAX_LENGTH)
        r.finish()
        return Disk(name, bsdf, centre, normal, radius)
    if kind == "sphere":
        centre = r.vector("center", [0.0, 0.0, 0.0])
        radius = r.number("radius", 1.0, lo=0.0, lo_open=True, hi=MAX_LENGTH)
        r.finish()
        return Sphere(name, bsdf, centre, radius)
    # mesh
    shading = r.string("shading", "phong", allowed=("flat", "gouraud", "phong"))
    if r.has("file") == r.has("generator"):
        r.fail("give exactly one of 'file' (an .obj or .ply path) and 'generator' (\"uv_sphere\")")
    if r.has("file"):
        rel = r.string("file")
        path = (base / rel).resolve()
        try:
            mesh = meshes.load_mesh(path)
        except LightlabError as exc:
            r.fail(str(exc), "file")
        hashes.append(path.read_bytes())
        source = rel
    else:
        gen = r.string("generator", allowed=("uv_sphere",))
        centre = r.vector("center", [0.0, 0.0, 0.0])
        radius = r.number("radius", 1.0, lo=0.0, lo_open=True, hi=MAX_LENGTH)
        rings = r.integer("rings", 16, lo=2, hi=4096)
        segments = r.integer("segments", 32, lo=3, hi=8192)
        if rings * segments > 4_000_000:
            r.fail("rings x segments must be at most 4e6 (memory safety)")
        try:
            mesh = meshes.uv_sphere(centre, radius, rings, segments)
        except (LightlabError, ValueError) as exc:
            r.fail(f"cannot build the uv_sphere: {exc}")
        source = f"{gen}(center={list(centre)}, radius={radius:g}, rings={rings}, segments={segments})"
    r.finish()
    if mesh.vertex_normals is None:
        mesh = mesh.with_vertex_normals()
    return Mesh(name, bsdf, mesh, shading, source)


def _attenuation(r: _Reader) -> Attenuation | None:
    if not r.has("attenuation"):
        return None
    value = r.raw("attenuation")
    if not isinstance(value, list) or len(value) != 3:
        r.fail("must be [kc, kl, kq]", "attenuation")
    k = [_number(r, f"attenuation[{i}]", v, 0.0, math.inf, False) for i, v in enumerate(value)]
    if not any(k):
        r.fail("kc, kl and kq must not all be 0", "attenuation")
    return Attenuation(*k)


def _light(r: _Reader, shapes: dict[str, Any]) -> Any:
    kind = r.string("type", allowed=("point", "directional", "spot", "area", "ambient"))
    try:
        if kind == "point":
            colour = _emission(r, "intensity", "luminous_intensity")
            light = PointLight(r.vector("position"), _placeholder(colour), _attenuation(r))
        elif kind == "directional":
            colour = _emission(r, "irradiance", "illuminance")
            light = DirectionalLight(r.vector("direction", unit=True), _placeholder(colour))
        elif kind == "spot":
            position = r.vector("position")
            target = r.vector("target")
            if np.linalg.norm(np.subtract(target, position)) < 1e-300:
                r.fail("must differ from position", "target")
            colour = _emission(r, "intensity", "luminous_intensity")
            profile_kind = r.string("profile", "mitsuba", allowed=("mitsuba", "cosine"))
            if profile_kind == "cosine":
                profile = CosineProfile(r.number("exponent", lo=0.0))
            else:
                cutoff = r.number("cutoff_angle", 20.0, lo=0.0, hi=90.0, lo_open=True)
                beam = r.number("beam_width", 0.75 * cutoff, lo=0.0, hi=cutoff)
                profile = MitsubaProfile(cutoff, beam)
            light = SpotLight(position, target, _placeholder(colour), profile, _attenuation(r))
        elif kind == "area":
            name = r.string("shape")
            if name not in shapes:
                r.fail(f"no shape named {name!r} (shapes: {', '.join(shapes) or 'none'})", "shape")
            if shapes[name].type not in ("rectangle", "disk", "sphere"):
                r.fail(f"area lights attach to a rectangle, disk or sphere, {name!r} is a {shapes[name].type}", "shape")
            colour = _emission(r, "radiance", "luminance")
            light = AreaLight(name, _placeholder(colour), r.integer("samples", 16, hi=1024))
        else:
            colour = r.colour("irradiance")
            light = AmbientLight(colour)
    except ValueError as exc:
        r.fail(str(exc))
    r.finish()
    if not isinstance(colour, tuple):
        _SPECTRA_OF[id(light)] = {SPECTRAL_FIELDS[type(light)]: colour}
    return light


def _fog(r: _Reader) -> Any:
    mode = r.string("mode", allowed=("linear", "exponential"))
    colour = r.colour("color", [0.0, 0.0, 0.0])
    try:
        if mode == "linear":
            start = r.number("start", lo=0.0)
            end = r.number("end", lo=0.0)
            if not end > start:
                r.fail(f"must be greater than start ({start:g}), got {end:g}", "end")
            fog = LinearFog(start, end, colour)
        else:
            fog = ExponentialFog(r.number("density", lo=0.0), colour)
    except ValueError as exc:
        r.fail(str(exc))
    r.finish()
    return fog


def _probe(r: _Reader, index: int, shapes: dict[str, Any], seen: set[str]) -> Probe:
    name = r.string("name", f"probe{index}")
    if name in seen:
        r.fail(f"duplicate probe name {name!r}", "name")
    seen.add(name)
    position = r.vector("position")
    view = r.vector("view", unit=True)
    p = np.asarray(position)
    if r.has("shape"):
        shape_name = r.string("shape")
        if shape_name not in shapes:
            r.fail(f"no shape named {shape_name!r} (shapes: {', '.join(shapes) or 'none'})", "shape")
        shape = shapes[shape_name]
        if shape.type == "mesh":
            r.fail("probes must lie on a rectangle, disk or sphere", "shape")
    else:
        candidates = [s for s in shapes.values() if s.distance_to_surface(p) <= PROBE_TOLERANCE * (1 + np.linalg.norm(p))]
        if not candidates:
            r.fail(f"{list(position)} lies on no rectangle, disk or sphere of the scene (within {PROBE_TOLERANCE:g} relative)",
                   "position")
        shape = candidates[0]
    if shape.distance_to_surface(p) > PROBE_TOLERANCE * (1 + np.linalg.norm(p)):
        r.fail(f"{list(position)} is not on shape {shape.name!r}", "position")
    normal = tuple(float(c) for c in shape.normal_at(p))
    if float(np.dot(normal, view)) <= 0:
        r.fail(f"must point to the lit (front) side of shape {shape.name!r} (normal {list(normal)})", "view")
    r.finish()
    return Probe(name, position, view, shape.name, normal)


def load_scene(path: str | Path) -> Scene:
    """Load and validate a scene file.

    Parameters
    ----------
    path
        A ``.toml`` scene file, or the name of a shipped reference scene (``"inverse_square"``).

    Returns
    -------
    Scene

    Raises
    ------
    LightlabError
        One line naming the file, the key and the problem.

    Examples
    --------
    >>> scene = load_scene("inverse_square")
    >>> scene.name, scene.checks[0]
    ('inverse_square', 'inverse_square')
    """
    path = Path(path)
    if not path.suffix and not path.exists():
        path = REFERENCE_SCENES_DIR / f"{path}.toml"
    file = str(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise LightlabError(f"{file}: scene file is {size} bytes, more than the {MAX_FILE_BYTES} allowed")
        data_bytes = path.read_bytes()
    except FileNotFoundError:
        known = ", ".join(p.stem for p in reference_scene_paths())
        raise LightlabError(f"{file}: no such scene file (reference scenes: {known})") from None
    except IsADirectoryError:
        raise LightlabError(f"{file}: is a folder, not a scene file") from None
    except OSError as exc:
        raise LightlabError(f"{file}: cannot read: {exc.strerror}") from None
    try:
        data = tomllib.loads(data_bytes.decode("utf-8"))
    except UnicodeDecodeError:
        raise LightlabError(f"{file}: not a text file (scene files are UTF-8 TOML)") from None
    except tomllib.TOMLDecodeError as exc:
        raise LightlabError(f"{file}: malformed TOML: {exc}") from None

    colours: list = []
    token = _COLOURS.set(colours)
    _SPECTRA_OF.clear()
    try:
        return _load(file, path, data, data_bytes, colours)
    finally:
        _COLOURS.reset(token)
        _SPECTRA_OF.clear()


def _load(file: str, path: Path, data: dict, data_bytes: bytes, colours: list) -> Scene:
    top = _Reader(file, "", data)
    name = top.string("name", path.stem)
    description = top.string("description", "")
    checks_raw = top.raw("checks", [])
    if not isinstance(checks_raw, list) or not all(isinstance(c, str) for c in checks_raw):
        top.fail("must be a list of check names", "checks")
    for c in checks_raw:
        if c not in CHECKS:
            top.fail(f"unknown check {c!r} (allowed: {', '.join(CHECKS)})", "checks")
    shadows = top.boolean("shadows", True)
    clamp = top.number("clamp", None, lo=0.0, lo_open=True)

    hashes = [canonical_render_text(data)]
    base = path.resolve().parent
    shapes: dict[str, Any] = {}
    for i, t in enumerate(top.table_list("shapes")):
        shape = _shape(_Reader(file, f"shapes[{i}]", t), i, base, hashes)
        if shape.name in shapes:
            raise LightlabError(f"{file}: shapes[{i}].name: duplicate shape name {shape.name!r}")
        shapes[shape.name] = shape

    cameras_raw = top.raw("camera", None)
    cameras: list[Camera] = []
    if isinstance(cameras_raw, dict):
        cameras.append(_camera(_Reader(file, "camera", cameras_raw), None))
    elif isinstance(cameras_raw, list):
        for i, t in enumerate(cameras_raw):
            cameras.append(_camera(_Reader(file, f"camera[{i}]", t), i))
    elif cameras_raw is not None:
        top.fail("must be a table [camera] or an array of tables [[camera]]", "camera")
    camera_names = [c.name for c in cameras]
    for i, camera_name in enumerate(camera_names):
        if camera_name in camera_names[:i]:
            top.fail(f"duplicate camera name {camera_name!r}", f"camera[{i}].name")

    lights = [_light(_Reader(file, f"lights[{i}]", t), shapes) for i, t in enumerate(top.table_list("lights"))]
    ambients = [light for light in lights if isinstance(light, AmbientLight)]
    if len(ambients) > 1:
        summed = AmbientLight(tuple(float(sum(a.irradiance[c] for a in ambients)) for c in range(3)))
        lights = [light for light in lights if not isinstance(light, AmbientLight)] + [summed]
    fog = _fog(_Reader(file, "fog", top.raw("fog"))) if top.has("fog") else None
    seen: set[str] = set()
    probes = [_probe(_Reader(file, f"probes[{i}]", t), i, shapes, seen) for i, t in enumerate(top.table_list("probes"))]
    step_given = top.number("spectral_step", None, lo=0.0, lo_open=True)
    cie171 = _cie171(_Reader(file, "cie171", top.raw("cie171"))) if top.has("cie171") else None
    top.finish()

    if ("cie171" in checks_raw) != (cie171 is not None):
        top.fail("the check 'cie171' and a [cie171] table (the case: case = \"5.3\") go together", "cie171"
                 if cie171 is not None else "checks")
    kinds = {getattr(light, "kind", "") for light in lights}
    for c in checks_raw:
        need = CHECKS[c]
        if need.needs_probes and not probes:
            top.fail(f"check {c!r} needs [[probes]]", "checks")
        if need.needs_camera and not cameras:
            top.fail(f"check {c!r} needs a [camera]", "checks")
        if need.needs_fog and fog is None:
            top.fail(f"check {c!r} needs a [fog] table", "checks")
        if need.needs_lights and not kinds & set(need.needs_lights):
            top.fail(f"check {c!r} needs a light of type {' or '.join(need.needs_lights)}", "checks")
    if not lights and (cameras or probes):
        top.fail("the scene has no lights: nothing would be lit", "lights")

    spectra = _spectral_colours(lights, list(shapes.values()))
    _check_user_brdfs(top, list(shapes.values()), lights, bool(spectra))
    step = 5.0 if step_given is None else step_given
    if spectra:
        _check_spectral(top, colours, checks_raw, clamp)
        if step not in SPECTRAL_STEPS:
            top.fail(f"must be one of {', '.join(f'{v:g}' for v in SPECTRAL_STEPS)} (nm), got {step:g}", "spectral_step")
    elif step_given is not None:
        top.fail("applies to spectral scenes only (no colour of this scene is a spectrum)", "spectral_step")

    digest = content_hash(hashes, _has_derived_colours(colours))
    scene = Scene(name, description, tuple(checks_raw), tuple(cameras), tuple(lights), tuple(shapes.values()),
                  tuple(probes), fog, shadows, clamp, path.resolve(), digest, data,
                  spectra=spectra, spectral_step=step, cie171=cie171)
    needing = [c for c in checks_raw if CHECKS[c].needs_mitsuba]
    if needing:
        missing = mitsuba_counterpart_missing(scene)
        if missing:
            top.fail(f"check {needing[0]!r} compares with Mitsuba, and this scene has no Mitsuba counterpart: "
                     f"{missing}", "checks")
    return scene


NOT_RENDERED_KEYS = ("checks", "description", "cie171")
"""Top-level scene keys that do not change what is rendered: left out of the content hash, so that
declaring another check or rewording the description keeps the references fresh."""


def canonical_render_text(data: dict) -> bytes:
    """The parsed scene file as canonical JSON (keys sorted, no whitespace), without
    :data:`NOT_RENDERED_KEYS`: comments, layout and key order do not enter the content hash. The
    numbers are those parsed from the file's decimal text (correctly rounded on every CPU), not
    computed.

    >>> canonical_render_text({"name": "a", "checks": ["images"], "shapes": [{"radius": 0.5}]})
    b'{"name":"a","shapes":[{"radius":0.5}]}'
    """
    kept = {k: v for k, v in data.items() if k not in NOT_RENDERED_KEYS}
    return json.dumps(kept, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str).encode("ascii")


def content_hash(files: list[bytes], derived: bool, derivation_version: int | None = None) -> str:
    """The content hash of a scene: what identifies the inputs its references were rendered from.

    Recipe (canonical inputs only, never floats computed at run time, so the same scene has the same
    hash on every CPU): SHA-256 over the SHA-256 digests of ``files`` in order (the scene file's
    :func:`canonical_render_text`, then the bytes of each user BRDF's source file and each mesh file it
    references, in the order of ``[[shapes]]``), followed,
    only when the scene has a ``derived`` colour (a spectrum table or a photometric value), by the
    ASCII bytes ``b"lightlab-derivation-version:<N>"`` with N = ``derivation_version`` (default
    :data:`DERIVATION_VERSION`). A scene of literal RGB colours without mesh files thus hashes to
    ``sha256(sha256(canonical text))``.

    >>> import hashlib
    >>> content_hash([b"x"], False) == hashlib.sha256(hashlib.sha256(b"x").digest()).hexdigest()
    True
    >>> content_hash([b"x"], True, 1) != content_hash([b"x"], True, 2) != content_hash([b"x"], False)
    True
    """
    digest = hashlib.sha256()
    for data in files:
        digest.update(hashlib.sha256(data).digest())
    if derived:
        version = DERIVATION_VERSION if derivation_version is None else derivation_version
        digest.update(f"lightlab-derivation-version:{int(version)}".encode("ascii"))
    return digest.hexdigest()


def _has_derived_colours(colours: list) -> bool:
    """Whether lightlab computed some colour rather than read it (a spectrum from a table, RGB from a
    photometric value): then the scene's references depend on :data:`DERIVATION_VERSION` too."""
    return any(isinstance(value, _PhotometricRGB) or not isinstance(value, tuple) for _, value in colours)


def _spectral_colours(lights: list, shapes: list) -> tuple[SpectralColour, ...]:
    out = []
    for owner, items in (("lights", lights), ("shapes", shapes)):
        for index, item in enumerate(items):
            target = item if owner == "lights" else item.bsdf
            for attr, spectrum in _SPECTRA_OF.get(id(target), {}).items():
                key = f"lights[{index}].{attr}" if owner == "lights" else f"shapes[{index}].bsdf.{attr}"
                out.append(SpectralColour(owner, index, attr, spectrum, key))
    return tuple(out)


def _is_ambient_key(top: _Reader, key: str) -> bool:
    """Whether ``lights[i].irradiance`` belongs to an ambient light of the file."""
    m = re.fullmatch(r"lights\[(\d+)\]\.irradiance", key)
    lights = top.table.get("lights")
    if not m or not isinstance(lights, list) or int(m.group(1)) >= len(lights):
        return False
    entry = lights[int(m.group(1))]
    return isinstance(entry, dict) and entry.get("type") == "ambient"


def _check_spectral(top: _Reader, colours: list, checks: list, clamp: float | None) -> None:
    """A spectral scene's other colours must be grey (flat spectra), and it has no analytic checks and
    no clamp."""
    if clamp is not None:
        top.fail("a spectral scene cannot be clamped: the seed's clamp acts per RGB channel", "clamp")
    for key, value in colours:
        if isinstance(value, _PhotometricRGB):
            raise LightlabError(f"{top.file}: {key}: in a spectral scene a photometric value needs its spectral shape: "
                                "add spectrum = { type = ... } to this light (without one it is RGB white under the "
                                "D65 assumption, which a spectral render cannot use)")
        if isinstance(value, tuple) and len(set(value)) != 1:
            if key.startswith("fog") or key.endswith(".irradiance") and "spectrum" not in key and _is_ambient_key(top, key):
                raise LightlabError(f"{top.file}: {key}: in a spectral scene (some colour is a spectrum) fog and ambient "
                                    f"colours must be grey (they cannot be spectra), got {list(value)}")
            raise LightlabError(f"{top.file}: {key}: in a spectral scene (some colour is a spectrum) every RGB colour "
                                f"must be grey, got {list(value)}: give it as a spectrum "
                                "({ type = \"samples\", wavelengths = [...], values = [...] })")
    analytic = [c for c in checks if c not in SPECTRAL_CHECKS]
    if analytic:
        top.fail(f"check {analytic[0]!r} applies to RGB scenes; a spectral scene is checked against Mitsuba's spectral "
                 f"variant (allowed: {', '.join(SPECTRAL_CHECKS)})", "checks")


def _cie171(r: _Reader) -> str:
    """The ``[cie171]`` table: the CIE 171:2006 case the scene reproduces."""
    case = r.string("case", allowed=CIE171_CASES)
    r.finish()
    return case


def reference_scene_paths() -> list[Path]:
    """The shipped reference scene files, sorted by name.

    Examples
    --------
    >>> any(p.stem == "inverse_square" for p in reference_scene_paths())
    True
    """
    return sorted(REFERENCE_SCENES_DIR.glob("*.toml"))
