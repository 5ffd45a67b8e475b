"""Tests of lightlab.physics.fog against the closed forms written here."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from lightlab.physics.fog import ExponentialFog, LinearFog, apply_fog, exponential_fog_factor, linear_fog_factor

RTOL_CLOSED_FORM = 1e-14
"""One subtraction and one division (linear) or one exp (exponential): an ulp or two."""


class TestLinearFogFactor:
    def test_reference_values(self):
        start, end = 2.0, 10.0
        d = np.linspace(start, end, 33)
        expected = (end - d) / (end - start)
        np.testing.assert_allclose(linear_fog_factor(d, start, end), expected, rtol=RTOL_CLOSED_FORM)

    def test_limits(self):
        start, end = 2.0, 10.0
        assert float(linear_fog_factor(start, start, end)) == 1.0
        assert float(linear_fog_factor(end, start, end)) == 0.0
        assert float(linear_fog_factor(6.0, start, end)) == 0.5
        np.testing.assert_array_equal(linear_fog_factor([0.0, 1.0, 1.999, -5.0], start, end), 1.0)
        np.testing.assert_array_equal(linear_fog_factor([10.0, 11.0, 1e300, np.inf], start, end), 0.0)

    def test_start_zero(self):
        assert float(linear_fog_factor(0.0, 0.0, 4.0)) == 1.0
        assert float(linear_fog_factor(1.0, 0.0, 4.0)) == 0.75

    def test_shapes(self):
        assert linear_fog_factor(np.ones((3, 4)), 0.0, 2.0).shape == (3, 4)
        assert linear_fog_factor(1.0, 0.0, 2.0).shape == ()

    @pytest.mark.parametrize(
        "start, end", [(-1.0, 2.0), (2.0, 2.0), (3.0, 2.0), (0.0, np.inf), (np.nan, 1.0), ("a", 1.0)]
    )
    def test_validation(self, start, end):
        with pytest.raises(ValueError):
            linear_fog_factor(1.0, start, end)


class TestExponentialFogFactor:
    def test_reference_values(self):
        d = np.logspace(-3, 3, 25)
        for density in (1e-3, 0.1, 1.0, 7.5):
            expected = [math.exp(-density * di) for di in d]
            np.testing.assert_allclose(exponential_fog_factor(d, density), expected, rtol=RTOL_CLOSED_FORM)

    def test_limits(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert float(exponential_fog_factor(np.inf, 0.5)) == 0.0
            assert float(exponential_fog_factor(0.0, 0.5)) == 1.0
            np.testing.assert_array_equal(exponential_fog_factor([0.0, 1e300, np.inf], 0.0), 1.0)
            assert float(exponential_fog_factor(-1.0, 0.5)) == 1.0  # negative distances count as 0

    def test_shapes(self):
        assert exponential_fog_factor(np.ones((2, 5)), 1.0).shape == (2, 5)
        assert exponential_fog_factor(np.ones((2, 5)), 0.0).shape == (2, 5)

    @pytest.mark.parametrize("density", [-0.1, np.inf, np.nan])
    def test_validation(self, density):
        with pytest.raises(ValueError, match="density"):
            exponential_fog_factor(1.0, density)


class TestApplyFog:
    def test_blend(self):
        rng = np.random.default_rng(1)
        L = rng.uniform(0, 5, size=(10, 3))
        f = rng.uniform(0, 1, size=10)
        c = np.array([0.2, 0.4, 0.6])
        np.testing.assert_allclose(apply_fog(L, f, c), f[:, None] * L + (1 - f[:, None]) * c, rtol=RTOL_CLOSED_FORM)

    def test_ends_exact(self):
        L = np.array([[1.0, 2.0, 3.0], [np.inf, 1e308, 0.0]])
        c = (0.1, 0.2, 0.3)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            np.testing.assert_array_equal(apply_fog(L, [0.0, 0.0], c), [c, c])
        np.testing.assert_array_equal(apply_fog(L[:1], 1.0, c), L[:1])

    def test_broadcast(self):
        out = apply_fog(np.ones((4, 5, 3)), np.full((4, 5), 0.5), 0.0)
        assert out.shape == (4, 5, 3) and np.all(out == 0.5)
        assert apply_fog(np.ones(3), 0.25, 1.0).shape == (3,)

    def test_validation(self):
        with pytest.raises(ValueError, match="colour"):
            apply_fog(np.ones(3), 0.5, -1.0)
        with pytest.raises(ValueError, match="L"):
            apply_fog(np.ones(2), 0.5, 0.0)


class TestFogTypes:
    def test_linear(self):
        fog = LinearFog(1.0, 3.0, colour=(1.0, 0.5, 0.0))
        L = np.array([[2.0, 2.0, 2.0]] * 4)
        d = np.array([0.5, 2.0, 3.0, np.inf])
        f = np.array([1.0, 0.5, 0.0, 0.0])
        np.testing.assert_array_equal(fog.factor(d), f)
        expected = f[:, None] * L + (1 - f[:, None]) * np.array([1.0, 0.5, 0.0])
        np.testing.assert_allclose(fog.apply(L, d), expected, rtol=RTOL_CLOSED_FORM)

    def test_exponential(self):
        fog = ExponentialFog(0.2, colour=0.5)
        d = np.array([0.0, 1.0, 10.0, np.inf])
        f = np.exp(-0.2 * d)
        np.testing.assert_allclose(fog.factor(d), f, rtol=RTOL_CLOSED_FORM)
        assert float(fog.factor(np.inf)) == 0.0
        expected = np.broadcast_to(f[:, None] + (1 - f[:, None]) * 0.5, (4, 3))
        np.testing.assert_allclose(fog.apply(np.ones((4, 3)), d), expected, rtol=RTOL_CLOSED_FORM)

    def test_frozen_and_validated(self):
        fog = LinearFog(0.0, 1.0)
        with pytest.raises(AttributeError):
            fog.start = 2.0  # type: ignore[misc]
        with pytest.raises(ValueError, match="end"):
            LinearFog(2.0, 1.0)
        with pytest.raises(ValueError, match="density"):
            ExponentialFog(-1.0)
        with pytest.raises(ValueError, match="colour"):
            ExponentialFog(1.0, colour=(1.0, 2.0))
