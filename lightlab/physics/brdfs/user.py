"""
User BRDFs
==========

A user BRDF is a Python class, loaded by a spec ``path/to/file.py:ClassName`` or
``package.module:ClassName`` and constructed with keyword parameters, that lightlab's energy checks
(:mod:`lightlab.checks.energy.engine`), testing helpers (:mod:`lightlab.testing`), scene files
(``bsdf = { type = "user", spec = "...", params = { ... } }``), renderer and Mitsuba bridge treat
like a built-in BRDF.

The protocol comes in two forms; only ``eval`` is required. **Portable** (runs in lightlab and,
unchanged, inside Mitsuba): every method takes the array namespace ``xp`` and directions as
:class:`lightlab.physics.arrays.Vec3` (components ``.x, .y, .z``), the same mechanism as the
built-ins' ``lobe(wi, wo, xp)``::

    from lightlab.physics.arrays import NUMPY, Vec3

    class MyBRDF:
        def __init__(self, alpha=0.3): ...
        def eval(self, wi, wo, xp=NUMPY):       # Vec3, Vec3 -> f in 1/sr: one array (grey) or (R, G, B)
            ...
        def sample(self, u1, u2, wi, xp=NUMPY): # optional, with pdf: uniforms u1, u2 -> wo as a Vec3
            ...
        def pdf(self, wi, wo, xp=NUMPY):        # optional, with sample: solid-angle pdf of wo (1/sr)
            ...

lightlab calls these with ``xp`` = :data:`lightlab.physics.arrays.NUMPY` (components are (N,)
numpy arrays, float64 or float32); Mitsuba's plugin (:mod:`lightlab.mitsuba_bridge.plugin`) calls
them with its Dr.Jit namespace (components are ``mi.Float``, traced into Mitsuba's kernels in
float32). Write them with ``xp``'s functions only (``sqrt, exp, log1p, power, maximum, minimum,
where, abs, clip, erf, sin, cos, pi``; see :mod:`lightlab.physics.arrays`), arithmetic and Python
floats: no ``np.`` calls, no Python ``if`` on array values (use ``xp.where``), no indexing. Mitsuba
samples with the user's ``sample`` and ``pdf`` when both take ``xp`` (the weight is
f cos(theta_o) / pdf, the pdf also serves multiple importance sampling), else cosine-weighted.

**numpy-only** (analytic in lightlab only; Mitsuba cannot run it, and a scene using it cannot
declare the ``images`` or ``probes`` checks)::

    class MyBRDF:
        def __init__(self, exponent=10.0, kd=0.0): ...
        def eval(self, wi, wo):        # (N, 3) unit directions in, f in 1/sr out: (N,) or (N, 3)
            ...
        def sample(self, u1, u2, wi):  # optional: (N,) uniforms, (N, 3) -> wo (N, 3)
            ...
        def pdf(self, wi, wo):         # optional: solid-angle pdf (1/sr), (N,)
            ...

Both forms may add the energy check's hints::

        def lobe_axis(self, wi):       # optional hint: the lobe's peak direction for each wi, (N, 3)
            ...
        lobe_width = 1e-3              # optional hint: the lobe's angular half-width (rad)

- A method is portable when it has a parameter named ``xp`` (:attr:`UserBRDF.takes_xp`); the
  example ``tests/user_brdfs/ggx.py`` is a GGX written once against ``xp`` (D, separable Smith G1,
  F = 1, and exact sampling of D(h) cos(theta_h) with its pdf).
- Directions are in the local shading frame (z = the surface normal), both pointing away from the
  surface; lightlab only asks about pairs strictly above the horizon and calls ``eval`` with two
  arrays of one shape (N, 3) (numpy-only) or two Vec3 of (N,) components (portable). f must not
  contain a cosine. Return (N,) for a grey BRDF and (N, 3) (portable: a tuple of three arrays) for
  linear RGB; a portable eval may return a constant (a Python float) too.
- ``sample`` and ``lobe_axis`` help the energy check find a sharp lobe (their directions are
  candidate peaks); ``lobe_width`` sets the scale the quadrature starts from.
- A user BRDF has no ``kd`` or ``ks``: its ``eval`` is the whole BRDF. The seed's ambient term
  (kd E_amb / pi) and spectral scenes therefore do not take one, and the colour section of a report
  says that it has no reflectance colour to show.
- Every mistake is a :class:`lightlab.errors.LightlabError` of one line naming the spec and the
  problem: a missing file, an import error (a syntax error names file:line), a missing class, a
  constructor that rejects a parameter, ``eval`` raising (with its message and file:line),
  returning NaN or Inf (with the direction pair), returning the wrong shape, or being too slow for
  an analysis (a timing probe at load time, limit :data:`DEFAULT_TIME_LIMIT_S`, configurable).
  Negative values are not an error: the energy report lists the minimum as a finding.

Public names: :func:`load_brdf` (built-in names too), :func:`wrap_brdf`, :class:`UserBRDF`,
:func:`takes_xp`, :func:`parse_value`, :func:`parse_params`, :data:`DEFAULT_TIME_LIMIT_S`,
:data:`EXPECTED_ANALYSIS_PAIRS`, :data:`NAMESPACE_RTOL`.

References: the f / sample / pdf triad follows pbrt-v4's BxDF interface (Pharr, Jakob & Humphreys,
*Physically Based Rendering*, 4th ed.) and Mitsuba 3's BSDF plugins.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import math
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.physics.arrays import NUMPY, Vec3, as_float_array, float_dtype, vec3

from lightlab.errors import LightlabError
from lightlab.physics.brdfs import BRDFS, make_brdf

__all__ = [
    "DEFAULT_TIME_LIMIT_S",
    "EXPECTED_ANALYSIS_PAIRS",
    "UserBRDF",
    "load_brdf",
    "wrap_brdf",
    "parse_value",
    "parse_params",
    "format_direction",
    "takes_xp",
    "NAMESPACE_RTOL",
]

DEFAULT_TIME_LIMIT_S = 60.0
"""Longest an energy analysis of a user BRDF may be expected to take (s) before loading aborts."""

EXPECTED_ANALYSIS_PAIRS = 4_000_000
"""Direction pairs an energy analysis evaluates, for the timing probe's extrapolation (measured:
1.8 to 6 million for the fixtures in tests/user_brdfs, most of them 2 to 3 million)."""

TIMING_BATCH = 4096
"""Direction pairs in the timing probe (after a first call on :data:`PROBE_PAIRS` pairs)."""

TIMING_TRIES = 3
"""Tries of the timing batch; the fastest counts."""

PROBE_PAIRS = 256
"""Direction pairs of the validation probe that every user BRDF answers at load time."""

CALL_BATCH = 1 << 16
"""Largest batch lightlab passes to a user ``eval`` in one call."""

NAMESPACE_RTOL = 1e-2
"""How far a portable BRDF's value under another array namespace (Mitsuba's float32 Dr.Jit) may lie
from numpy's float64 value of the same formula on float32-rounded directions, relative to the larger
of the value and 1e-3 of the largest value on the probe, before :meth:`UserBRDF.check_namespace`
refuses it: float32 rounding inside a formula costs up to about 1e-3 at a GGX peak of alpha = 0.01;
a formula that is not the numpy one (numpy calls on Dr.Jit arrays, a branch on a value) errs by far more."""

_MAX_MESSAGE = 300


def _one_line(text: str) -> str:
    """Collapse whitespace (a one-line message) and cap the length."""
    line = " ".join(str(text).split())
    return line if len(line) <= _MAX_MESSAGE else line[: _MAX_MESSAGE - 3] + "..."


def format_direction(v: Any) -> str:
    """A unit direction as its polar and azimuthal angles in degrees.

    Examples
    --------
    >>> format_direction([0.5, 0.0, math.sqrt(3) / 2])
    '(theta 30 deg, phi 0 deg)'
    """
    x, y, z = (float(c) for c in np.asarray(v, dtype=float)[:3])
    theta = math.degrees(math.atan2(math.hypot(x, y), z))
    phi = math.degrees(math.atan2(y, x)) % 360.0
    return f"(theta {theta:.6g} deg, phi {round(phi, 6):.6g} deg)"


# ---------------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------------
def parse_value(text: Any) -> Any:
    """A ``--param`` value: a float (``1e6`` notation too), a list of floats (``0.1,0.2,0.3`` gives
    an RGB triple), or else the string itself (for a user class that takes text).

    Non-string values pass through unchanged.

    Examples
    --------
    >>> parse_value("1e6"), parse_value("0.1, 0.2,0.3"), parse_value("rough")
    (1000000.0, (0.1, 0.2, 0.3), 'rough')
    >>> parse_value("0.1,x")
    Traceback (most recent call last):
    ...
    lightlab.errors.LightlabError: parameter value '0.1,x': expected a number or comma-separated numbers
    """
    if not isinstance(text, str):
        return text
    t = text.strip()
    try:
        return float(t)
    except ValueError:
        pass
    if "," in t:
        try:
            return tuple(float(p) for p in t.split(","))
        except ValueError:
            raise LightlabError(f"parameter value {text!r}: expected a number or comma-separated numbers") from None
    return t


def parse_params(items: Iterable[str]) -> dict[str, str]:
    """``name=value`` strings (the CLI's repeated ``--param``) as a dict of strings.

    Examples
    --------
    >>> parse_params(["exponent=1e6", "kd=0.1,0.2,0.3"])
    {'exponent': '1e6', 'kd': '0.1,0.2,0.3'}
    >>> parse_params(["exponent"])
    Traceback (most recent call last):
    ...
    lightlab.errors.LightlabError: --param 'exponent': expected name=value
    """
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise LightlabError(f"--param {item!r}: expected name=value")
        if name in out:
            raise LightlabError(f"--param {name} given twice")
        out[name] = value.strip()
    return out


def _params_text(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in params.items())


# ---------------------------------------------------------------------------------------------
# The wrapper
# ---------------------------------------------------------------------------------------------
def _probe_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n deterministic direction pairs above the horizon: normal, grazing (89.9 deg), mirror pairs
    and a spherical Fibonacci spread."""
    k = np.arange(n) + 0.5
    z = 1.0 - k / n
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    s = np.sqrt(1.0 - z * z)
    d = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)
    wi = d
    wo = np.roll(d, n // 3, axis=0)
    wo[: n // 4] = wi[: n // 4] * np.array([-1.0, -1.0, 1.0])  # mirror pairs (specular peaks)
    g = math.radians(89.9)
    special_i = np.array([[0.0, 0.0, 1.0], [math.sin(g), 0.0, math.cos(g)], [0.0, 0.0, 1.0]])
    special_o = np.array([[0.0, 0.0, 1.0], [-math.sin(g), 0.0, math.cos(g)], [math.sin(g), 0.0, math.cos(g)]])
    wi[-3:], wo[-3:] = special_i, special_o
    return wi, wo


def takes_xp(fn: Any) -> bool:
    """Whether a user's method is written against the array namespace: it has a parameter ``xp``.

    Examples
    --------
    >>> takes_xp(lambda wi, wo, xp=None: 0.0), takes_xp(lambda wi, wo: 0.0), takes_xp(None)
    (True, False, False)
    """
    if not callable(fn):
        return False
    try:
        return "xp" in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def _stacked(out: Any, n: int) -> Any:
    """A portable method's result for n pairs as numpy: a sequence of three arrays (RGB, or a
    direction's components) stacked to (n, 3); one array or a constant broadcast to (n,)."""
    if isinstance(out, (tuple, list)) and len(out) == 3:
        try:
            return np.stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in out], axis=-1)
        except ValueError:
            return out  # the shape check names what came back
    try:
        arr = np.asarray(out, dtype=float)
    except (TypeError, ValueError):
        return out
    return np.broadcast_to(arr, (n,)) if arr.ndim == 0 else arr


def _user_location(exc: BaseException, files: tuple[str, ...]) -> str:
    """' (file:line)' of the innermost traceback frame in the user's files (else the innermost)."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    mine = [f for f in frames if f.filename in files]
    f = (mine or frames)[-1]
    return f" ({Path(f.filename).name}:{f.lineno})"


@dataclass(frozen=True)
class UserBRDF:
    """A user's BRDF object behind lightlab's BRDF interface: ``eval(wi, wo) -> (..., 3)``.

    Build it with :func:`wrap_brdf` or :func:`load_brdf` (they validate it and time it).

    Parameters
    ----------
    name
        How lightlab names it in messages and reports (the spec, or the class name).
    params
        The keyword parameters it was constructed with (plain Python values).
    impl
        The user's object.
    channels
        1 when ``eval`` returns (N,) (grey), 3 when it returns (N, 3) (RGB).
    files
        Source files of the user's class (for file:line in error messages).

    Examples
    --------
    >>> class Grey:
    ...     def eval(self, wi, wo):
    ...         return np.full(len(wi), 0.5 / np.pi)
    >>> b = wrap_brdf(Grey())
    >>> b.eval([0, 0, 1.0], [0.6, 0, 0.8]).round(6).tolist(), b.is_achromatic
    ([0.159155, 0.159155, 0.159155], True)
    """

    name: str
    params: dict[str, Any]
    impl: Any
    channels: int
    files: tuple[str, ...] = field(default=())

    @property
    def is_achromatic(self) -> bool:
        """True when the user's ``eval`` returns one value per pair (grey)."""
        return self.channels == 1

    @cached_property  # asked on every eval: the signature is read once
    def takes_xp(self) -> bool:
        """True when ``eval`` is portable (written against the array namespace ``xp``): then it runs
        inside Mitsuba too (:meth:`formula`)."""
        return takes_xp(getattr(self.impl, "eval", None))

    @property
    def samples_with_xp(self) -> bool:
        """True when ``sample`` and ``pdf`` both take ``xp``: Mitsuba then samples with them."""
        return takes_xp(getattr(self.impl, "sample", None)) and takes_xp(getattr(self.impl, "pdf", None))

    @property
    def numpy_only(self) -> str | None:
        """Why Mitsuba cannot run this BRDF (its ``eval`` does not take ``xp``), or None when it can.

        Examples
        --------
        >>> class Grey:
        ...     def eval(self, wi, wo):
        ...         return np.full(len(wi), 0.1)
        >>> wrap_brdf(Grey(), name="grey.py:Grey").numpy_only
        'user BRDF grey.py:Grey is numpy-only (its eval does not take the array namespace xp), so Mitsuba cannot run it'
        """
        if self.takes_xp:
            return None
        return (f"user BRDF {self.name} is numpy-only (its eval does not take the array namespace xp), "
                "so Mitsuba cannot run it")

    # -- the portable formula (any array namespace: Mitsuba's plugin calls these) -------------
    def formula(self, wi: Vec3, wo: Vec3, xp: Any) -> Any:
        """f(wi, wo) from the user's portable ``eval``: one array (grey) or a tuple (R, G, B), in
        ``xp``'s arrays; directions as :class:`~lightlab.physics.arrays.Vec3`. Unchecked (the hot
        path); the checked numpy form is :meth:`eval`."""
        return self.impl.eval(wi, wo, xp=xp)

    def sample_formula(self, u1: Any, u2: Any, wi: Vec3, xp: Any) -> Vec3:
        """wo from the user's portable ``sample`` (for two uniforms), as a Vec3."""
        return Vec3(*self.impl.sample(u1, u2, wi, xp=xp))

    def pdf_formula(self, wi: Vec3, wo: Vec3, xp: Any) -> Any:
        """The solid-angle pdf (1/sr) of wo from the user's portable ``pdf``."""
        return self.impl.pdf(wi, wo, xp=xp)

    def check_namespace(self, xp: Any, array: Callable[[np.ndarray], Any], to_numpy: Callable[[Any], Any],
                        where: str) -> None:
        """Run the portable methods once under the array namespace ``xp`` on the validation probe
        and compare them with numpy's: the one-line error a render inside Mitsuba could not give.

        Parameters
        ----------
        xp
            The namespace (Mitsuba's: :class:`lightlab.mitsuba_bridge.plugin.DrJitNamespace`).
        array, to_numpy
            Turn a float32 numpy (N,) array into ``xp``'s array type, and one of those (or a Python
            float) back into numpy.
        where
            Named in messages (``"in Mitsuba (the Dr.Jit namespace)"``).

        Raises
        ------
        LightlabError
            ``eval``, ``sample`` or ``pdf`` raising under ``xp``; returning numpy arrays (it calls
            numpy directly); returning NaN/Inf where numpy's is finite; ``eval`` or ``pdf``
            differing from numpy's by more than :data:`NAMESPACE_RTOL`.

        Examples
        --------
        >>> class Odd:
        ...     def eval(self, wi, wo, xp=NUMPY):
        ...         return 0.1 + 0.0 * wo.z if xp is NUMPY else 0.2 + 0.0 * wo.z
        >>> class Other(type(NUMPY)):  # numpy under another name, as a second namespace
        ...     name = "other"
        >>> wrap_brdf(Odd()).check_namespace(Other(), np.asarray, np.asarray, "under 'other'")
        Traceback (most recent call last):
        ...
        lightlab.errors.LightlabError: Odd: eval under 'other' gives 0.2 where numpy gives 0.1 at wi = (theta 3.58157 deg, phi 68.7539 deg), wo = (theta 3.58157 deg, phi 248.754 deg) (write it with xp's functions only: no numpy calls, no Python if on array values)
        """
        wi, wo = (np.asarray(a, dtype=np.float32).astype(float) for a in _probe_pairs(PROBE_PAIRS))
        n = wi.shape[0]
        native = not isinstance(array(np.zeros(1, dtype=np.float32)), np.ndarray)  # xp's arrays are not numpy's

        def vec(a: np.ndarray) -> Vec3:
            return Vec3(*(array(np.ascontiguousarray(a[:, c], dtype=np.float32)) for c in range(3)))

        def run(what: str, fn: Callable[..., Any], *args: Any) -> np.ndarray:
            try:
                out = fn(*args, xp)
            except Exception as exc:  # noqa: BLE001 - a user's code: any failure is their error
                raise LightlabError(f"{self.name}: {what} failed {where}: {type(exc).__name__}: {_one_line(exc)}"
                                    f"{_user_location(exc, self.files)}") from None
            parts = list(out) if isinstance(out, (tuple, list)) else [out]
            if native and any(isinstance(p, np.ndarray) for p in parts):
                raise LightlabError(f"{self.name}: {what} {where} returned numpy arrays: it calls numpy directly "
                                    "(use only xp's functions)")
            try:
                return _stacked(tuple(to_numpy(p) for p in parts) if len(parts) == 3 else to_numpy(parts[0]), n)
            except (TypeError, ValueError) as exc:
                raise LightlabError(f"{self.name}: {what} {where} returned {type(out).__name__}, not arrays of "
                                    f"numbers: {_one_line(exc)}") from None

        def compare(what: str, got: np.ndarray, want: np.ndarray) -> None:
            got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
            if got.shape != want.shape:
                raise LightlabError(f"{self.name}: {what} {where} returned shape {got.shape}, numpy's {want.shape}")
            floor = 1e-3 * float(np.max(np.abs(want))) if want.size else 0.0
            bad = ~np.isfinite(got) | (np.abs(got - want) > NAMESPACE_RTOL * np.maximum(np.abs(want), floor))
            if np.any(bad):
                k = int(np.argmax(bad.reshape(n, -1).any(axis=-1)))
                def text(v: np.ndarray) -> str:
                    return ", ".join(f"{x:.6g}" for x in np.ravel(v))

                raise LightlabError(
                    f"{self.name}: {what} {where} gives {text(got[k])} where numpy gives {text(want[k])} at wi = {format_direction(wi[k])}, wo = {format_direction(wo[k])} "
                    "(write it with xp's functions only: no numpy calls, no Python if on array values)")

        f = run("eval", lambda a, b, x: self.impl.eval(a, b, xp=x), vec(wi), vec(wo))
        compare("eval", f.reshape(n, -1), self.eval_channels(wi, wo))
        if not self.samples_with_xp:
            return
        u = (np.arange(n, dtype=float) + 0.5) / n
        u1, u2 = u.astype(np.float32), np.roll(u, n // 3).astype(np.float32)
        d = run("sample", lambda a, b, c, x: self.impl.sample(a, b, c, xp=x), array(u1), array(u2), vec(wi))
        want = _stacked(self._call("sample", self.impl.sample, u1.astype(float), u2.astype(float), vec3(wi), xp=NUMPY), n)
        compare("sample", d, np.asarray(want, dtype=float))
        p = run("pdf", lambda a, b, x: self.impl.pdf(a, b, xp=x), vec(wi), vec(wo))
        want = _stacked(self._call("pdf", self.impl.pdf, vec3(wi), vec3(wo), xp=NUMPY), n)
        compare("pdf", p, np.asarray(want, dtype=float))

    @property
    def lobe_width(self) -> float | None:
        """The user's ``lobe_width`` hint (rad), or None."""
        w = getattr(self.impl, "lobe_width", None)
        if w is None or callable(w):
            return None
        try:
            w = float(w)
        except (TypeError, ValueError):
            raise LightlabError(f"{self.name}: lobe_width must be a number of radians, got {w!r}") from None
        if not (math.isfinite(w) and w > 0):
            raise LightlabError(f"{self.name}: lobe_width must be finite and > 0, got {w!r}")
        return w

    @property
    def has_lobe_axis(self) -> bool:
        """True when the user's class offers the ``lobe_axis(wi)`` hint."""
        return callable(getattr(self.impl, "lobe_axis", None))

    @property
    def has_sample(self) -> bool:
        """True when the user's class offers ``sample(u1, u2, wi)``."""
        return callable(getattr(self.impl, "sample", None))

    # -- calls into user code ------------------------------------------------------------------
    def _call(self, what: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - a user's code: any failure is their error
            raise LightlabError(
                f"{self.name}: {what} raised {type(exc).__name__}: {_one_line(exc)}{_user_location(exc, self.files)}"
            ) from None

    def _directions(self, what: str, out: Any, n: int, wi: np.ndarray) -> np.ndarray:
        """Validate (n, 3) direction output of a hint (lobe_axis, sample) and normalise it."""
        try:
            arr = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise LightlabError(f"{self.name}: {what} returned {type(out).__name__}, not an array of directions") from None
        if arr.shape != (n, 3):
            raise LightlabError(f"{self.name}: {what} returned shape {arr.shape} for {n} directions; expected ({n}, 3)")
        if not np.all(np.isfinite(arr)):
            k = int(np.argmax(~np.all(np.isfinite(arr), axis=-1)))
            raise LightlabError(f"{self.name}: {what} returned a non-finite direction for wi = {format_direction(wi[k])}")
        norm = np.linalg.norm(arr, axis=-1, keepdims=True)
        return np.where(norm > 0, arr / np.where(norm > 0, norm, 1.0), np.array([0.0, 0.0, 1.0]))

    def eval_channels(self, wi: np.ndarray, wo: np.ndarray, dtype: Any = np.float64) -> np.ndarray:
        """f for (N, 3) pairs as (N, channels), checked: finite, right shape; 0 unless both
        directions are strictly above the horizon (those pairs are not passed to the user).

        ``dtype=np.float32`` (the energy engine's float32 mode) hands the user float32 directions
        and returns f as float32 (values beyond its range at its largest float)."""
        dt = float_dtype(dtype)
        wi = np.asarray(wi, dtype=dt)
        wo = np.asarray(wo, dtype=dt)
        n = wi.shape[0]
        out = np.zeros((n, self.channels), dtype=dt)
        above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        idx = np.flatnonzero(above)
        for start in range(0, idx.size, CALL_BATCH):
            sel = idx[start:start + CALL_BATCH]
            a, b = wi[sel], wo[sel]
            f = self._checked(self._eval_numpy(a, b), a, b).reshape(sel.size, self.channels)
            out[sel] = f if dt == np.float64 else as_float_array(f, dt)
        return out

    def _eval_numpy(self, wi: np.ndarray, wo: np.ndarray) -> Any:
        """The user's ``eval`` on (N, 3) pairs, unchecked: a portable one with Vec3 and ``xp`` =
        numpy, its result stacked like a numpy-only one's ((N,) or (N, 3))."""
        if self.takes_xp:
            return _stacked(self._call("eval", self.impl.eval, vec3(wi), vec3(wo), xp=NUMPY), wi.shape[0])
        return self._call("eval", self.impl.eval, wi, wo)

    def _checked(self, out: Any, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        n = wi.shape[0]
        try:
            arr = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise LightlabError(f"{self.name}: eval returned {type(out).__name__}, not an array of numbers") from None
        want = (n,) if self.channels == 1 else (n, 3)
        if arr.shape != want:
            raise LightlabError(
                f"{self.name}: eval returned shape {arr.shape} for {n} direction pairs; expected {want}"
                + ("" if self.channels == 1 else " (it returned RGB before)")
            )
        finite = np.isfinite(arr) if arr.ndim == 1 else np.all(np.isfinite(arr), axis=-1)
        if not np.all(finite):
            k = int(np.argmax(~finite))
            v = arr[k] if arr.ndim == 1 else arr[k][~np.isfinite(arr[k])][0]
            raise LightlabError(
                f"{self.name}: eval returned {v} at wi = {format_direction(wi[k])}, wo = {format_direction(wo[k])}"
            )
        return arr

    def eval(self, wi: Any, wo: Any, dtype: Any = np.float64) -> np.ndarray:
        """f(wi, wo) in 1/sr as (..., 3) (grey values repeated), 0 on or below the horizon.

        Parameters
        ----------
        wi, wo
            Unit directions (..., 3) in the local frame, broadcast against each other.
        dtype
            ``np.float64`` (default) or ``np.float32`` (the renderer's float32 mode): the precision
            the user's code is handed and f is returned in.
        """
        dt = float_dtype(dtype)
        wi, wo = np.broadcast_arrays(np.asarray(wi, dtype=dt), np.asarray(wo, dtype=dt))
        shape = wi.shape[:-1]
        f = self.eval_channels(wi.reshape(-1, 3), wo.reshape(-1, 3), dtype=dt)
        return np.broadcast_to(f, (f.shape[0], 3)).reshape(shape + (3,)).copy()

    def eval_grey(self, wi: Any, wo: Any) -> np.ndarray:
        """f as (...,) (the G channel)."""
        return self.eval(wi, wo)[..., 1]

    def lobe_axis(self, wi: np.ndarray) -> np.ndarray | None:
        """The user's ``lobe_axis`` hint for (N, 3) incidences, normalised, or None without one."""
        if not self.has_lobe_axis:
            return None
        wi = np.asarray(wi, dtype=float)
        return self._directions("lobe_axis", self._call("lobe_axis", self.impl.lobe_axis, wi), wi.shape[0], wi)

    def sample(self, u1: np.ndarray, u2: np.ndarray, wi: np.ndarray) -> np.ndarray | None:
        """The user's ``sample(u1, u2, wi)`` as (N, 3) unit directions, or None without one."""
        if not self.has_sample:
            return None
        wi = np.asarray(wi, dtype=float)
        u1, u2 = np.asarray(u1, float), np.asarray(u2, float)
        if takes_xp(self.impl.sample):  # portable: Vec3 in, a Vec3 (or three components) out
            out = _stacked(self._call("sample", self.impl.sample, u1, u2, vec3(wi), xp=NUMPY), wi.shape[0])
            return self._directions("sample", out, wi.shape[0], wi)
        out = self._call("sample", self.impl.sample, u1, u2, wi)
        if isinstance(out, tuple):  # (wo, pdf) or (wo, weight, ...): the direction comes first
            out = out[0]
        return self._directions("sample", out, wi.shape[0], wi)


def _measure_channels(name: str, obj: Any, files: tuple[str, ...]) -> int:
    """Call the validation probe once and learn the number of channels (1 or 3)."""
    wi, wo = _probe_pairs(PROBE_PAIRS)
    probe = UserBRDF(name=name, params={}, impl=obj, channels=3, files=files)
    out = probe._eval_numpy(wi.copy(), wo.copy())
    try:
        arr = np.asarray(out, dtype=float)
    except (TypeError, ValueError):
        raise LightlabError(f"{name}: eval returned {type(out).__name__}, not an array of numbers") from None
    n = PROBE_PAIRS
    if arr.shape == (n,):
        channels = 1
    elif arr.shape == (n, 3):
        channels = 3
    else:
        raise LightlabError(f"{name}: eval returned shape {arr.shape} for {n} direction pairs; expected ({n},) or ({n}, 3)")
    UserBRDF(name=name, params={}, impl=obj, channels=channels, files=files)._checked(arr, wi, wo)
    return channels


def _timing_probe(b: UserBRDF, time_limit_s: float) -> None:
    """Abort when an analysis would take longer than ``time_limit_s`` (extrapolated)."""
    wi, wo = _probe_pairs(PROBE_PAIRS)
    t0 = time.perf_counter()
    b.eval_channels(wi, wo)
    t_small = time.perf_counter() - t0

    def check(seconds: float, pairs: int) -> None:
        expected = seconds * EXPECTED_ANALYSIS_PAIRS / pairs
        if expected > time_limit_s:
            raise LightlabError(
                f"{b.name}: eval is too slow: {pairs} direction pairs took {seconds:.3g} s, so an energy analysis "
                f"(about {EXPECTED_ANALYSIS_PAIRS:,} pairs) would take about {expected:.3g} s, over the limit of "
                f"{time_limit_s:g} s (vectorise eval over the (N, 3) arrays, or raise time_limit_s)"
            )

    if t_small * EXPECTED_ANALYSIS_PAIRS / PROBE_PAIRS > 10.0 * time_limit_s:
        check(t_small, PROBE_PAIRS)  # hopeless: do not wait for the larger batch
    reps = TIMING_BATCH // PROBE_PAIRS
    wi_big, wo_big = np.tile(wi, (reps, 1)), np.tile(wo, (reps, 1))
    best = math.inf
    for _ in range(TIMING_TRIES):  # the fastest of a few tries: a busy machine only slows some
        t0 = time.perf_counter()
        b.eval_channels(wi_big, wo_big)
        best = min(best, time.perf_counter() - t0)
        if best * EXPECTED_ANALYSIS_PAIRS / TIMING_BATCH <= time_limit_s:
            return
    check(best, TIMING_BATCH)


def wrap_brdf(
    obj: Any,
    *,
    name: str | None = None,
    params: Mapping[str, Any] | None = None,
    time_limit_s: float | None = DEFAULT_TIME_LIMIT_S,
    files: tuple[str, ...] = (),
) -> UserBRDF:
    """Wrap a user's BRDF object (anything with ``eval(wi, wo)``) after validating it.

    Parameters
    ----------
    obj
        The user's instance.
    name
        Name in messages and reports (default: the class name).
    params
        Its constructor parameters, for the report.
    time_limit_s
        Abort (:class:`LightlabError`) when the timing probe extrapolates an energy analysis to
        more than this many seconds; None skips the probe.
    files
        Source files of the class, for file:line in messages (found from the class when empty).

    Raises
    ------
    LightlabError
        No ``eval``; ``eval`` raising, returning NaN/Inf or the wrong shape on the validation
        probe; too slow.

    Examples
    --------
    >>> class Broken:
    ...     def eval(self, wi, wo):
    ...         return np.zeros((len(wi), 2))
    >>> wrap_brdf(Broken())
    Traceback (most recent call last):
    ...
    lightlab.errors.LightlabError: Broken: eval returned shape (256, 2) for 256 direction pairs; expected (256,) or (256, 3)
    """
    if isinstance(obj, UserBRDF):
        return obj
    name = name or type(obj).__name__
    if not callable(getattr(obj, "eval", None)):
        raise LightlabError(f"{name}: {type(obj).__name__} has no eval(wi, wo) method")
    if not files:
        mod = sys.modules.get(type(obj).__module__)
        f = getattr(mod, "__file__", None)
        files = (str(f),) if f else ()
    channels = _measure_channels(name, obj, files)
    plain = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dict(params or {}).items()}
    b = UserBRDF(name=name, params=plain, impl=obj, channels=channels, files=files)
    if time_limit_s is not None:
        _timing_probe(b, float(time_limit_s))
    return b


# ---------------------------------------------------------------------------------------------
# Loading by spec
# ---------------------------------------------------------------------------------------------
def _import_file(spec: str, target: str) -> Any:
    path = Path(target)
    if not path.is_file():
        raise LightlabError(f"{spec}: no such file {target}")
    resolved = str(path.resolve())
    modname = "lightlab_user_brdf_" + hashlib.sha1(resolved.encode()).hexdigest()[:12]
    mspec = importlib.util.spec_from_file_location(modname, resolved)
    if mspec is None or mspec.loader is None:
        raise LightlabError(f"{spec}: cannot import {target} as Python")
    module = importlib.util.module_from_spec(mspec)
    sys.modules[modname] = module  # dataclasses and pickling look the module up by name
    try:
        mspec.loader.exec_module(module)
    except SyntaxError as exc:
        sys.modules.pop(modname, None)
        where = f"{Path(exc.filename or target).name}:{exc.lineno}"
        raise LightlabError(f"{spec}: syntax error at {where}: {exc.msg}") from None
    except Exception as exc:  # noqa: BLE001 - the user's module: any failure is their error
        sys.modules.pop(modname, None)
        raise LightlabError(
            f"{spec}: importing {target} failed: {type(exc).__name__}: {_one_line(exc)}{_user_location(exc, (resolved,))}"
        ) from None
    return module


def _import_module(spec: str, target: str) -> Any:
    try:
        return importlib.import_module(target)
    except SyntaxError as exc:
        where = f"{Path(exc.filename or target).name}:{exc.lineno}"
        raise LightlabError(f"{spec}: syntax error at {where}: {exc.msg}") from None
    except ModuleNotFoundError as exc:
        if exc.name and (target == exc.name or target.startswith(exc.name + ".")):
            raise LightlabError(f"{spec}: no module named {exc.name!r}") from None
        raise LightlabError(f"{spec}: importing {target} failed: ModuleNotFoundError: {_one_line(exc)}") from None
    except Exception as exc:  # noqa: BLE001
        raise LightlabError(f"{spec}: importing {target} failed: {type(exc).__name__}: {_one_line(exc)}") from None


def load_brdf(spec: str, params: Mapping[str, Any] | None = None, *, time_limit_s: float | None = DEFAULT_TIME_LIMIT_S,
              base: str | Path | None = None) -> Any:
    """A BRDF by name: a built-in (:data:`lightlab.physics.brdfs.BRDFS`) or a user class.

    Parameters
    ----------
    spec
        A built-in name (``modified-phong``), ``path/to/file.py:ClassName`` or
        ``package.module:ClassName``.
    params
        Keyword parameters, as the CLI's ``--param name=value`` strings (parsed by
        :func:`parse_value`: floats, ``r,g,b`` triples, else text) or as Python values.
    time_limit_s
        For user classes: the timing probe's limit (s) for an energy analysis; None skips it.
    base
        The folder a relative ``path/to/file.py`` is found in (a scene file's folder); default the
        current folder. The BRDF keeps ``spec`` as written for its name.

    Returns
    -------
    BRDF or UserBRDF
        The built-in value type, or the user's instance wrapped (``eval`` returning (..., 3)).

    Raises
    ------
    LightlabError
        One line naming the spec and the problem.

    Examples
    --------
    >>> load_brdf("blinn-phong", {"exponent": "1e6", "kd": "0.1,0.2,0.3"}).kd
    (0.1, 0.2, 0.3)
    >>> load_brdf("lambert", {"exponent": "3"})
    Traceback (most recent call last):
    ...
    lightlab.errors.LightlabError: lambert: unknown parameter 'exponent' (allowed: kd, ks)
    >>> load_brdf("no/such/file.py:Foo")
    Traceback (most recent call last):
    ...
    lightlab.errors.LightlabError: no/such/file.py:Foo: no such file no/such/file.py
    """
    parsed = {str(k): parse_value(v) for k, v in dict(params or {}).items()}
    if spec in BRDFS:
        try:
            return make_brdf(spec, **parsed)
        except ValueError as exc:
            raise LightlabError(_one_line(exc)) from None
    target, sep, clsname = spec.rpartition(":")
    if not sep or not target or not clsname:
        raise LightlabError(
            f"unknown BRDF {spec!r} (built-in: {', '.join(BRDFS)}; a user BRDF is path/to/file.py:ClassName "
            "or package.module:ClassName)"
        )
    is_file = target.endswith(".py") or "/" in target or "\\" in target
    if is_file and base is not None and not Path(target).is_absolute():
        target = str(Path(base) / target)
    module = _import_file(spec, target) if is_file else _import_module(spec, target)
    cls = getattr(module, clsname, None)
    if cls is None:
        defined = sorted(
            n for n, v in vars(module).items() if isinstance(v, type) and getattr(v, "__module__", None) == module.__name__
        )
        raise LightlabError(f"{spec}: no class {clsname!r} in {target} (defined: {', '.join(defined) or 'none'})")
    if not isinstance(cls, type):
        raise LightlabError(f"{spec}: {clsname!r} is a {type(cls).__name__}, not a class")
    files = tuple(str(Path(f).resolve()) for f in (getattr(module, "__file__", None),) if f)
    try:
        inst = cls(**parsed)
    except TypeError as exc:
        raise LightlabError(f"{spec}: {clsname}({_params_text(parsed)}) rejected its parameters: {_one_line(exc)}") from None
    except Exception as exc:  # noqa: BLE001
        raise LightlabError(
            f"{spec}: {clsname}({_params_text(parsed)}) raised {type(exc).__name__}: {_one_line(exc)}{_user_location(exc, files)}"
        ) from None
    return wrap_brdf(inst, name=spec, params=parsed, time_limit_s=time_limit_s, files=files)
