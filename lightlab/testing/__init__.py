"""
Testing helpers
===============

Assertions for a user's own pytest suite, on a built-in BRDF, a user BRDF class instance (wrapped
and validated by :func:`lightlab.physics.brdfs.user.wrap_brdf`) or a spec string
(:func:`lightlab.physics.brdfs.user.load_brdf`; a relative ``file.py:Class`` is found beside the
calling test file, not in the current folder)::

    from lightlab.testing import assert_energy_conserving, assert_positive, assert_reciprocal

    def test_my_brdf():
        brdf = MyBRDF(exponent=200.0)
        assert_energy_conserving(brdf)   # rho(theta_i) <= 1 + max(quadrature error, 1e-7)
        assert_reciprocal(brdf)          # f(wi, wo) = f(wo, wi)
        assert_positive(brdf)            # f >= 0
        assert_energy_conserving("my_brdfs.py:GGX", params={"alpha": 0.3})

A failure is an :class:`AssertionError` of one short message: the BRDF's class and parameters, the
worst direction (the incidence angle, or the direction pair) and by how much it fails. The helpers
hide their own frames from pytest's traceback (``__tracebackhide__``), so a failure shows the
user's test line, not lightlab's source.

The energy verdict is the one ``lightlab energy`` gives: a BRDF conserves energy when its largest
directional albedo is at most 1 + max(quadrature error estimate, :data:`ENERGY_TOLERANCE`), the
same constant (:data:`lightlab.checks.energy.engine.ENERGY_TOLERANCE`, 1e-7): the helper and the CLI
never disagree.

Installed with lightlab, the pytest plugin :mod:`lightlab.testing.plugin` (entry point ``pytest11``)
adds ``pytest --lightlab-report DIR``: the HTML energy pages of every BRDF the session's tests checked.

Public names: :func:`assert_energy_conserving`, :func:`assert_reciprocal`, :func:`assert_positive`,
:func:`assert_sampling_consistent`, :func:`assert_matches_mitsuba`, :func:`describe`, :data:`ENERGY_TOLERANCE`, :data:`RECIPROCITY_TOLERANCE`,
:data:`CHECKED`.

References: pbrt-v4's BSDF energy test (mean of f |cos| / pdf below 1.01) and Mitsuba 3's BSDF
tests (closed forms over a sweep of angles) do the same checks stochastically; here they are
deterministic quadratures.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.checks.energy import engine as energy
from lightlab.physics.brdfs.base import BRDF
from lightlab.physics.brdfs.user import UserBRDF, load_brdf
from lightlab.scene.loader import load_scene

__all__ = ["assert_energy_conserving", "assert_reciprocal", "assert_positive", "assert_sampling_consistent",
           "assert_matches_mitsuba", "describe",
           "ENERGY_TOLERANCE", "RECIPROCITY_TOLERANCE", "CHECKED"]

ENERGY_TOLERANCE = energy.ENERGY_TOLERANCE
"""Allowed albedo excess over 1 beyond the quadrature's error (dimensionless): the CLI's constant."""

CHECKED: list[Any] = []
"""The BRDFs :func:`assert_energy_conserving` checked in this process (the plugin's report reads it)."""

RECIPROCITY_TOLERANCE = 1e-9
"""Default relative tolerance of :func:`assert_reciprocal`: float64 formulas that are symmetric
in wi and wo agree to a few ulp (~1e-15); 1e-9 leaves room for formulas evaluated in a different
order (normalising wi + wo, say)."""

_CHANNELS = ("R", "G", "B")


def describe(brdf: Any) -> str:
    """A BRDF as a failure message names it: its class (or built-in name) and parameters.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> describe(make_brdf("modified-phong", exponent=20, kd=0.25))
    'modified-phong(kd=0.25, ks=1, exponent=20)'
    """
    if isinstance(brdf, UserBRDF):
        cls = type(brdf.impl).__name__
        where = f" from {brdf.name}" if brdf.name != cls else ""
        params = ", ".join(f"{k}={_short(v)}" for k, v in brdf.params.items())
        return f"{cls}({params}){where}"
    if isinstance(brdf, BRDF):
        values = {f.name: getattr(brdf, f.name) for f in dataclasses.fields(brdf)}
        params = ", ".join(f"{k}={_short(v)}" for k, v in values.items() if v is not None)
        return f"{brdf.name}({params})"
    return str(getattr(brdf, "name", type(brdf).__name__))


def _short(v: Any) -> str:
    """A parameter value for a message: numbers to 10 significant digits (two BRDFs that differ in
    a parameter are told apart), grey triples as one number.

    >>> _short(0.3), _short(1 + 5e-7), _short((0.5, 0.5, 0.5)), _short("schlick")
    ('0.3', '1.0000005', '0.5', 'schlick')
    """
    if isinstance(v, (tuple, list)) and len(v) == 3 and len(set(v)) == 1:
        v = v[0]
    if isinstance(v, (tuple, list)):
        return "(" + ", ".join(_short(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def _caller_folder() -> Path | None:
    """The folder of the first calling frame outside lightlab.testing (the user's test file)."""
    frame = sys._getframe(1)
    while frame is not None and frame.f_globals.get("__name__", "").startswith("lightlab.testing"):
        frame = frame.f_back
    if frame is None:
        return None
    path = Path(frame.f_code.co_filename)
    return path.parent if path.is_file() else None


def _brdf(brdf: Any, params: dict | None) -> Any:
    """The BRDF to check: a spec string loaded relative to the calling test file's folder."""
    if isinstance(brdf, str):
        return load_brdf(brdf, params or {}, base=_caller_folder())
    if params:
        raise TypeError("params= goes with a spec string; pass an instance already built otherwise")
    return energy._as_analysable(brdf)


def _where(at: dict[str, float]) -> str:
    return (f"wi = (theta {at['theta_i_deg']:.6g} deg, phi {at['phi_i_deg']:.6g} deg), "
            f"wo = (theta {at['theta_o_deg']:.6g} deg, phi {at['phi_o_deg']:.6g} deg)")


def assert_energy_conserving(brdf: Any, angles_deg: Any = None, tolerance: float = ENERGY_TOLERANCE,
                             params: dict | None = None) -> None:
    """Fail unless the directional albedo stays <= 1 + max(quadrature error, tolerance), the rule of
    ``lightlab energy``.

    Parameters
    ----------
    brdf
        A built-in BRDF, a user BRDF instance, a :class:`lightlab.physics.brdfs.user.UserBRDF` or a spec.
    angles_deg
        Incidences to check (degrees); default: the maximum over [0, 89.9] degrees (a dense sweep
        refined by Brent's method, :func:`lightlab.checks.energy.engine.albedo_maximum`).
    tolerance
        Allowed excess of the albedo over 1 (dimensionless) where the quadrature's own error
        estimate is smaller; default :data:`ENERGY_TOLERANCE`, the CLI's.
    params
        The parameters of a spec string's BRDF.

    Raises
    ------
    AssertionError
        Naming the worst incidence angle (and channel for RGB BRDFs) and the excess.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> assert_energy_conserving(make_brdf("modified-phong", exponent=100))
    >>> assert_energy_conserving(make_brdf("normalized-blinn-phong", exponent=8))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    AssertionError: normalized-blinn-phong(kd=0, ks=1, exponent=8) gains energy: directional albedo 1.075 at theta_i = 0 deg exceeds 1 by 0.075 (...)
    """
    __tracebackhide__ = True
    b = _brdf(brdf, params)
    CHECKED.append(b)
    if angles_deg is None:
        mx = energy.albedo_maximum(b)
        value, theta, channel, err = mx.value, mx.theta_deg, mx.channel, mx.error_estimate
    else:
        angles = np.asarray(angles_deg, dtype=float).ravel()
        energy._check_angles(angles, "deg")
        rho, errs = energy._rgb_albedo(b, np.radians(angles))
        k, channel = np.unravel_index(int(np.argmax(rho)), rho.shape)
        value, theta, err = float(rho[k, channel]), float(angles[k]), float(errs[k, channel])
    if value > 1.0 + max(tolerance, err):
        colour = "" if getattr(b, "is_achromatic", False) else f" ({_CHANNELS[int(channel)]} channel)"
        raise AssertionError(
            f"{describe(b)} gains energy: directional albedo {value:.10g} at theta_i = {theta:.6g} deg{colour} "
            f"exceeds 1 by {value - 1.0:.3g} (allowed: max(tolerance {tolerance:g}, quadrature error estimate "
            f"{err:.2g}))"
        )


def assert_reciprocal(brdf: Any, tolerance: float = RECIPROCITY_TOLERANCE, params: dict | None = None) -> None:
    """Fail unless f(wi, wo) = f(wo, wi) to ``tolerance`` (relative) over a dense pair set.

    The pairs: every ordered pair of 256 spherical-Fibonacci directions and pairs near the mirror
    direction (:func:`lightlab.checks.energy.engine.reciprocity`).

    Raises
    ------
    AssertionError
        Naming the worst direction pair, both values and the relative difference.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> assert_reciprocal(make_brdf("beckmann", alpha=0.2))
    """
    __tracebackhide__ = True
    b = _brdf(brdf, params)
    rec = energy.reciprocity(b)
    if rec.relative > tolerance:
        raise AssertionError(
            f"{describe(b)} is not reciprocal: |f(wi, wo) - f(wo, wi)| / max(f) = {rec.relative:.3g} > tolerance "
            f"{tolerance:g} at {_where(rec.at)}; largest absolute difference {rec.absolute:.3g} 1/sr "
            f"over {rec.pairs} pairs"
        )


def assert_positive(brdf: Any, params: dict | None = None) -> None:
    """Fail if f < 0 anywhere on the dense pair set of :func:`assert_reciprocal`.

    Raises
    ------
    AssertionError
        Naming the direction pair of the minimum and its value.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> assert_positive(make_brdf("blinn-phong", exponent=1e6))
    """
    __tracebackhide__ = True
    b = _brdf(brdf, params)
    pos = energy.positivity(b)
    if pos.min_value < 0:
        colour = "" if getattr(b, "is_achromatic", False) else f" ({_CHANNELS[pos.channel]} channel)"
        raise AssertionError(f"{describe(b)} is negative: f = {pos.min_value:.6g} 1/sr{colour} at {_where(pos.at)}")


def assert_sampling_consistent(brdf: Any, params: dict | None = None, angles_deg: Any = None, samples: int | None = None,
                               seed: int = 0) -> None:
    """Fail unless the BRDF's ``sample``, ``pdf`` and ``eval`` tell one story: ``lightlab audit``
    (:func:`lightlab.checks.audit.audit_brdf`: chi-square of sample against pdf on an equal-area grid,
    the pdf's integral against the valid fraction, pdf support, the mean weight against the albedo
    quadrature; Sidak family-wise 0.01, so a correct sampler fails about 1 run in 100 at a fresh
    seed and never at a fixed one that passed).

    Parameters
    ----------
    brdf
        A user BRDF with ``sample`` and ``pdf`` (an instance, or a spec string resolved beside the
        calling test file).
    angles_deg, samples, seed
        As ``lightlab audit`` (default 0, 30, 60, 80 degrees; 1e6 samples; seed 0).

    Raises
    ------
    AssertionError
        The audit's verdict line: each failing test, its worst incidence and direction.
    """
    __tracebackhide__ = True
    from lightlab.checks import audit  # defers colour-science (through checks.compare), as above

    b = _brdf(brdf, params)
    kwargs = {"seed": seed}
    if angles_deg is not None:
        kwargs["angles_deg"] = tuple(float(a) for a in np.asarray(angles_deg, dtype=float).ravel())
    if samples is not None:
        kwargs["samples"] = int(samples)
    result = audit.audit_brdf(b, **kwargs)
    if not result.passed:
        raise AssertionError(f"{describe(b)}: " + audit.verdict_line([result], "sampling audit"))


def assert_matches_mitsuba(scene: Any, refs: str | Path | None = None, variant: str | None = None) -> None:
    """Fail unless lightlab's renders and probes of ``scene`` agree with Mitsuba's (``lightlab
    compare``: :func:`lightlab.checks.validation.validate_scene`, z-tests against a cached or new
    reference).

    Parameters
    ----------
    scene
        A scene file (a relative path is found beside the calling test file) or a loaded scene.
    refs
        Where references are kept (default: the scene's own folder in the user cache,
        :func:`lightlab.mitsuba_bridge.references.refs_dir`).

    Raises
    ------
    AssertionError
        Naming each failing camera or probe with its figures; or that the scene has no Mitsuba
        counterpart (with the reason).
    """
    __tracebackhide__ = True
    from lightlab.checks.validation import validate_scene  # defers colour-science and the bridge

    if isinstance(scene, (str, Path)):
        path = Path(scene)
        if not path.is_absolute() and _caller_folder() is not None and (_caller_folder() / path).exists():
            path = _caller_folder() / path
        scene = load_scene(str(path))
    result = validate_scene(scene, refs=Path(refs) if refs else None, variant=variant)
    if result.analytic_only:
        raise AssertionError(f"{scene.name}: no Mitsuba counterpart: {result.analytic_only}")
    bad = [f"camera {r.camera}: {r.comparison.summary()}" for r in result.images if not r.comparison.passed]
    bad += [f"probe {p.name}: {p.quantity} relative error {p.rel_error:.3g}" + (f", z {p.z:.3g}" if p.z is not None else "")
            for p in result.probes if not p.passed]
    if bad:
        raise AssertionError(f"{scene.name}: lightlab and Mitsuba disagree: " + "; ".join(bad))
