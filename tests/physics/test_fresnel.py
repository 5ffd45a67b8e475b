"""Tests of :mod:`lightlab.physics.brdfs.fresnel`: the Schlick and exact conductor Fresnel terms.

Expected values come from closed forms written here, not from the code under test:

- the conductor term against the complex-arithmetic form of pbrt-v4's ``FrComplex``
  (src/pbrt/util/scattering.h), computed here in mpmath's complex arithmetic at 40 digits (in
  float64 its 1 - sin^2 / n^2 cancels for |n| ~ 1): cos_t =
  sqrt(1 - sin^2 / n^2), r_par = (n c - cos_t) / (n c + cos_t), r_perp = (c - n cos_t) / (c + n cos_t),
  F = (|r_par|^2 + |r_perp|^2) / 2 for n = eta + i k;
- its limits: ((eta - 1)^2 + k^2) / ((eta + 1)^2 + k^2) at normal incidence (Born & Wolf), 1 at
  grazing incidence; for k = 0 the dielectric Fresnel equations, total internal reflection (F = 1)
  for eta < 1 beyond the critical angle;
- Schlick's approximation (Schlick 1994, eq. 24): f0 at cos = 1, 1 at cos = 0, f0 + (1 - f0) / 32 at
  cos = 1/2.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

from lightlab.physics.brdfs.fresnel import (FRESNEL_MODES, check_fresnel, fresnel_conductor, fresnel_reflectance,
                                            fresnel_schlick)

EPS = float(np.finfo(float).eps)
EPS32 = float(np.finfo(np.float32).eps)

RTOL = 1e-13
"""The code's real-arithmetic form against the complex one in mpmath: a few dozen float64 operations;
measured <= 6e-16 over the sweep below, except 9e-15 for the near-vacuum eta = 1, k = 1e-3 (there
a ~ cos and (a - c)^2 + b^2 cancels by ~c / (a - c)); 1e-13 leaves a margin of 10 over that."""

RTOL32 = 64 * EPS32
"""float32 against float64 of the same formula (two dozen roundings of quantities of order 1, a
square root): 64 float32 ulps (7.6e-6); measured <= 3 ulps (37 before t = eta^2 - k^2 - sin^2 was
formed as (eta^2 - k^2 - 1) + cos^2: near eta = 1 the subtraction of sin^2 cancelled)."""

CONDUCTORS = [(0.2, 3.0), (0.143, 3.983), (0.05, 4.0), (1.5, 0.0), (0.5, 0.0), (2.5, 0.3), (0.0, 1.0), (1.0, 1e-3)]
"""(eta, k): gold-like, silver-like, glass, eta < 1 (total internal reflection), a lossy dielectric,
Mitsuba's F = 1 default (eta 0, k 1), almost vacuum."""

COSINES = np.concatenate([[1.0, 0.999999, 0.9, 0.5, 0.2, 1e-2, 1e-4, 1e-8, 0.0], np.linspace(0.0, 1.0, 41)])


def fr_complex(c: float, eta: float, k: float) -> float:
    """pbrt-v4's FrComplex, in mpmath's complex arithmetic (40 digits) from the float inputs."""
    with mpmath.workdps(40):
        n = mpmath.mpc(eta, k)
        C = mpmath.mpf(c)
        cos_t = mpmath.sqrt(1 - (1 - C * C) / (n * n))
        r_par = (n * C - cos_t) / (n * C + cos_t)
        r_perp = (C - n * cos_t) / (C + n * cos_t)
        return float((abs(r_par) ** 2 + abs(r_perp) ** 2) / 2)


class TestConductor:
    @pytest.mark.parametrize("eta,k", CONDUCTORS)
    def test_against_the_complex_form(self, eta, k):
        got = fresnel_conductor(COSINES, eta, k)
        want = np.array([fr_complex(float(c), eta, k) if c > 0 else 1.0 for c in COSINES])
        np.testing.assert_allclose(got, want, rtol=RTOL, atol=0)

    @pytest.mark.parametrize("eta,k", CONDUCTORS)
    def test_normal_and_grazing_incidence(self, eta, k):
        assert abs(float(fresnel_conductor(1.0, eta, k)) - ((eta - 1) ** 2 + k**2) / ((eta + 1) ** 2 + k**2)) <= 4 * EPS
        assert float(fresnel_conductor(0.0, eta, k)) == 1.0

    def test_dielectric_fresnel_equations(self):
        """k = 0: R_s = ((c - n ct) / (c + n ct))^2, R_p = ((n c - ct) / (n c + ct))^2 with Snell's ct."""
        n = 1.5
        for c in (1.0, 0.8, 0.3, 0.05):
            ct = math.sqrt(1 - (1 - c * c) / n**2)
            want = (((c - n * ct) / (c + n * ct)) ** 2 + ((n * c - ct) / (n * c + ct)) ** 2) / 2
            assert abs(float(fresnel_conductor(c, n, 0.0)) - want) <= 1e-15

    def test_total_internal_reflection(self):
        """eta = 1/1.5 (inside glass): F = 1 beyond the critical angle sin = eta."""
        eta = 1 / 1.5
        c = np.linspace(0.0, math.sqrt(1 - eta**2) * 0.999, 20)
        np.testing.assert_allclose(fresnel_conductor(c, eta, 0.0), 1.0, rtol=0, atol=4 * EPS)

    def test_mitsuba_default_is_one(self):
        """Mitsuba's roughconductor with material "none" has eta = 0, k = 1: F = 1 at every angle."""
        np.testing.assert_allclose(fresnel_conductor(COSINES, 0.0, 1.0), 1.0, rtol=0, atol=4 * EPS)

    @pytest.mark.parametrize("eta,k", CONDUCTORS)
    def test_float32_close_to_float64(self, eta, k):
        c32 = COSINES.astype(np.float32)
        with np.errstate(all="raise", under="ignore"):
            got = fresnel_conductor(c32, eta, k)
        assert got.dtype == np.float32
        np.testing.assert_allclose(got, fresnel_conductor(c32.astype(np.float64), eta, k), rtol=RTOL32)


class TestSchlick:
    @pytest.mark.parametrize("f0", [0.0, 0.04, 0.5, 0.95, 1.0])
    def test_ends_and_middle(self, f0):
        assert float(fresnel_schlick(1.0, f0)) == f0
        assert float(fresnel_schlick(0.0, f0)) == 1.0
        assert abs(float(fresnel_schlick(0.5, f0)) - (f0 + (1 - f0) / 32)) <= 4 * EPS

    def test_monotone_and_clamped(self):
        c = np.linspace(-0.5, 1.5, 201)
        F = fresnel_schlick(c, 0.04)
        assert np.all(np.diff(F) <= 0) and F.max() == 1.0 and F.min() == 0.04


class TestChannelsAndValidation:
    def test_grey_parameters_give_one_array_rgb_three(self):
        c = np.array([0.3, 0.7])
        assert fresnel_reflectance("none", None, None, None, c) is None
        grey = fresnel_reflectance("conductor", None, (0.2,) * 3, (3.0,) * 3, c)
        assert isinstance(grey, np.ndarray) and grey.shape == (2,)
        rgb = fresnel_reflectance("conductor", None, (0.2, 0.4, 1.5), (3.0, 2.5, 1.9), c)
        assert isinstance(rgb, tuple) and len(rgb) == 3
        for ch, (eta, k) in enumerate(((0.2, 3.0), (0.4, 2.5), (1.5, 1.9))):
            np.testing.assert_allclose(rgb[ch], [fr_complex(x, eta, k) for x in c], rtol=RTOL)

    def test_modes(self):
        assert FRESNEL_MODES == ("none", "schlick", "conductor")
        assert check_fresnel("conductor", None, [0.2, 0.4, 1.5], 3) == ("conductor", None, (0.2, 0.4, 1.5), (3.0,) * 3)

    @pytest.mark.parametrize("args,word", [
        (("Schlick", 0.04, None, None), "fresnel"), ((None, None, None, None), "fresnel"),
        (("schlick", None, None, None), "f0"), (("conductor", None, 0.2, None), "k"),
        (("none", None, 1.5, None), "eta"), (("schlick", 2.0, None, None), "f0"),
        (("conductor", None, [0.0, 1.0, 1.0], [0.0, 1.0, 1.0]), "eta"), (("schlick", "x", None, None), "f0"),
        (("conductor", None, float("nan"), 1.0), "eta"),
    ])
    def test_bad_values_name_the_parameter(self, args, word):
        with pytest.raises(ValueError, match=word):
            check_fresnel(*args)
