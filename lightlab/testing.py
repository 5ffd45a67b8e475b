"""
Testing helpers
===============

Assertions for a user's own pytest suite, on a built-in BRDF, a user BRDF class instance (wrapped
and validated by :func:`lightlab.physics.brdfs.user.wrap_brdf`) or a spec string
(:func:`lightlab.physics.brdfs.user.load_brdf`)::

    from lightlab.testing import assert_energy_conserving, assert_positive, assert_reciprocal

    def test_my_brdf():
        brdf = MyBRDF(exponent=200.0)
        assert_energy_conserving(brdf)   # rho(theta_i) <= 1 + 1e-6 for every incidence
        assert_reciprocal(brdf)          # f(wi, wo) = f(wo, wi)
        assert_positive(brdf)            # f >= 0

A failure is an :class:`AssertionError` whose message names the BRDF, the worst direction (the
incidence angle, or the direction pair) and by how much it fails. The quadrature behind them is
:mod:`lightlab.checks.energy.engine`.

Public names: :func:`assert_energy_conserving`, :func:`assert_reciprocal`, :func:`assert_positive`,
:data:`RECIPROCITY_TOLERANCE`.

References: pbrt-v4's BSDF energy test (mean of f |cos| / pdf below 1.01) and Mitsuba 3's BSDF
tests (closed forms over a sweep of angles) do the same checks stochastically; here they are
deterministic quadratures.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lightlab.checks.energy import engine as energy

__all__ = ["assert_energy_conserving", "assert_reciprocal", "assert_positive", "RECIPROCITY_TOLERANCE"]

RECIPROCITY_TOLERANCE = 1e-9
"""Default relative tolerance of :func:`assert_reciprocal`: float64 formulas that are symmetric
in wi and wo agree to a few ulp (~1e-15); 1e-9 leaves room for formulas evaluated in a different
order (normalising wi + wo, say)."""

_CHANNELS = ("R", "G", "B")


def _name(brdf: Any) -> str:
    return str(getattr(brdf, "name", type(brdf).__name__))


def _where(at: dict[str, float]) -> str:
    return (f"wi = (theta {at['theta_i_deg']:.6g} deg, phi {at['phi_i_deg']:.6g} deg), "
            f"wo = (theta {at['theta_o_deg']:.6g} deg, phi {at['phi_o_deg']:.6g} deg)")


def assert_energy_conserving(brdf: Any, angles_deg: Any = None, tolerance: float = 1e-6) -> None:
    """Fail unless the directional albedo stays <= 1 + tolerance.

    Parameters
    ----------
    brdf
        A built-in BRDF, a user BRDF instance, a :class:`lightlab.physics.brdfs.user.UserBRDF` or a spec.
    angles_deg
        Incidences to check (degrees); default: the maximum over [0, 89.9] degrees (a dense sweep
        refined by Brent's method, :func:`lightlab.checks.energy.engine.albedo_maximum`).
    tolerance
        Allowed excess of the albedo over 1 (dimensionless), beyond the quadrature's own error
        estimate.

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
    AssertionError: normalized-blinn-phong gains energy: directional albedo 1.075 at theta_i = 0 deg exceeds 1 by 0.075 (...)
    """
    b = energy._as_analysable(brdf)
    if angles_deg is None:
        mx = energy.albedo_maximum(b)
        value, theta, channel, err = mx.value, mx.theta_deg, mx.channel, mx.error_estimate
    else:
        angles = np.asarray(angles_deg, dtype=float).ravel()
        energy._check_angles(angles, "deg")
        rho, errs = energy._rgb_albedo(b, np.radians(angles))
        k, channel = np.unravel_index(int(np.argmax(rho)), rho.shape)
        value, theta, err = float(rho[k, channel]), float(angles[k]), float(errs[k, channel])
    if value > 1.0 + tolerance + err:
        colour = "" if getattr(b, "is_achromatic", False) else f" ({_CHANNELS[int(channel)]} channel)"
        raise AssertionError(
            f"{_name(b)} gains energy: directional albedo {value:.10g} at theta_i = {theta:.6g} deg{colour} "
            f"exceeds 1 by {value - 1.0:.3g} (tolerance {tolerance:g}, quadrature error estimate {err:.2g})"
        )


def assert_reciprocal(brdf: Any, tolerance: float = RECIPROCITY_TOLERANCE) -> None:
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
    b = energy._as_analysable(brdf)
    rec = energy.reciprocity(b)
    if rec.relative > tolerance:
        raise AssertionError(
            f"{_name(b)} is not reciprocal: |f(wi, wo) - f(wo, wi)| / max(f) = {rec.relative:.3g} > tolerance "
            f"{tolerance:g} at {_where(rec.at)}; largest absolute difference {rec.absolute:.3g} 1/sr "
            f"over {rec.pairs} pairs"
        )


def assert_positive(brdf: Any) -> None:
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
    b = energy._as_analysable(brdf)
    pos = energy.positivity(b)
    if pos.min_value < 0:
        colour = "" if getattr(b, "is_achromatic", False) else f" ({_CHANNELS[pos.channel]} channel)"
        raise AssertionError(f"{_name(b)} is negative: f = {pos.min_value:.6g} 1/sr{colour} at {_where(pos.at)}")
