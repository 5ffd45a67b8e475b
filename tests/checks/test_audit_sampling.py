"""The statistics of the sampling audit (lightlab.checks.sampling): the chi-square survival function
and binomial tails against mpmath, Mitsuba's pooling rule, the equal-area grid's binning and its
cell cubature against closed forms written here."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

from lightlab.checks.sampling import (
    POOL_THRESHOLD,
    HemisphereGrid,
    binomial_p_value,
    binomial_tails,
    chi2_sf,
    chi_square,
)

SF_RTOL = 1e-10
"""chi2_sf against mpmath: measured worst 1.7e-12 relative (5000 dof; math.lgamma's precision)."""

BETA_RTOL = 1e-10
"""binomial_tails against mpmath (50-digit incomplete beta): measured worst about 1e-13."""


class TestChi2Sf:
    @pytest.mark.parametrize("x,dof", [(0.5, 1), (3.0, 2), (33.06, 5), (200.0, 3), (1e-3, 1), (4949.0, 4949),
                                       (5300.0, 4999), (6000.0, 5000), (4000.0, 5000), (90.0, 100), (150.0, 100)])
    def test_against_mpmath(self, x, dof):
        ref = float(mpmath.gammainc(dof / 2, x / 2, mpmath.inf, regularized=True))
        assert chi2_sf(x, dof) == pytest.approx(ref, rel=SF_RTOL, abs=1e-300)

    def test_closed_form_two_dof(self):
        for x in (0.1, 1.0, 10.0, 100.0, 1000.0):
            assert chi2_sf(x, 2) == pytest.approx(math.exp(-x / 2), rel=1e-13)

    def test_degenerate(self):
        assert chi2_sf(0.0, 3) == 1.0 and chi2_sf(-1.0, 3) == 1.0 and chi2_sf(math.inf, 3) == 0.0
        assert chi2_sf(1e6, 10) == 0.0  # underflow is 0, not NaN
        with pytest.raises(ValueError):
            chi2_sf(1.0, 0)


class TestBinomialTails:
    @pytest.mark.parametrize("k,n,p", [(1, 10, 0.5), (3, 50, 0.2), (40, 50, 0.7), (0, 100, 0.01), (7, 1000, 1e-3),
                                       (1, 1_000_000, 1e-7), (120, 1000, 0.1)])
    def test_against_mpmath(self, k, n, p):
        mpmath.mp.dps = 50
        try:
            at_least = 1 if k == 0 else mpmath.betainc(k, n - k + 1, 0, p, regularized=True)
            at_most = 1 if k == n else mpmath.betainc(n - k, k + 1, 0, 1 - p, regularized=True)
        finally:
            mpmath.mp.dps = 15
        lo, hi = binomial_tails(k, n, p)
        assert lo == pytest.approx(float(at_most), rel=BETA_RTOL)
        assert hi == pytest.approx(float(at_least), rel=BETA_RTOL)

    def test_against_a_direct_sum(self):
        n, p = 40, 0.3
        pmf = [math.comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(n + 1)]
        for k in range(n + 1):
            lo, hi = binomial_tails(k, n, p)
            assert lo == pytest.approx(sum(pmf[: k + 1]), rel=1e-12)
            assert hi == pytest.approx(sum(pmf[k:]), rel=1e-12, abs=1e-300)

    def test_p_value_uses_the_least_favourable_probability(self):
        # 100 failures in 1e6 where 1e-4 is expected: consistent; 200 is not, unless the
        # probability may be as large as 2e-4
        assert binomial_p_value(100, 1_000_000, 1e-4, 1e-4) > 0.5
        assert binomial_p_value(200, 1_000_000, 1e-4, 1e-4) < 1e-15
        assert binomial_p_value(200, 1_000_000, 1e-4, 2e-4) == 1.0

    def test_bad_counts(self):
        with pytest.raises(ValueError):
            binomial_tails(5, 4, 0.5)


class TestChiSquare:
    def test_statistic_and_dof_without_pooling(self):
        o = np.array([10.0, 20.0, 30.0, 40.0])
        e = np.array([12.0, 18.0, 33.0, 37.0])
        r = chi_square(o, e)
        assert r.statistic == pytest.approx(sum((a - b) ** 2 / b for a, b in zip(o, e)), rel=1e-14)
        assert r.dof == 3 and r.pooled_in == 0
        assert r.p_value == pytest.approx(float(mpmath.gammainc(1.5, r.statistic / 2, mpmath.inf, regularized=True)))

    def test_pooling_follows_mitsubas_rule(self):
        """mitsuba::math::chi2 (and its port mitsuba/python/math_py.py): a last, unclosed pool is dropped."""
        # expected counts below 5, in increasing order (0.5, 1, 2, 3 | 4, 4.5), pooled until the
        # pool exceeds 5: 0.5 + 1 + 2 = 3.5, + 3 = 6.5 closes a group; 4 + 4.5 = 8.5 another
        e = np.array([100.0, 3.0, 1.0, 4.5, 2.0, 4.0, 50.0, 0.5])
        o = np.array([90.0, 5.0, 0.0, 6.0, 3.0, 1.0, 55.0, 2.0])
        r = chi_square(o, e)
        groups = [(2.0 + 0.0 + 3.0 + 5.0, 0.5 + 1.0 + 2.0 + 3.0), (1.0 + 6.0, 4.0 + 4.5)]
        stat = (90 - 100) ** 2 / 100 + (55 - 50) ** 2 / 50 + sum((a - b) ** 2 / b for a, b in groups)
        assert r.statistic == pytest.approx(stat, rel=1e-14)
        assert (r.dof, r.pooled_in, r.pooled_out) == (3, 6, 2)

    def test_samples_where_nothing_is_expected_reject(self):
        r = chi_square(np.array([50.0, 50.0, 1.0]), np.array([51.0, 50.0, 0.0]))
        assert r.zero_support == 1 and r.p_value == 0.0 and r.worst_cell == 2

    def test_too_few_cells_cannot_pass(self):
        r = chi_square(np.array([100.0, 0.0]), np.array([100.0, 0.0]))
        assert r.dof == 0 and r.p_value == 0.0

    def test_threshold_is_five(self):
        assert POOL_THRESHOLD == 5.0


class TestHemisphereGrid:
    def test_binning_against_an_independent_histogram(self):
        g = HemisphereGrid(rows=7, columns=12)
        rng = np.random.default_rng(3)
        v = rng.normal(size=(20000, 3))
        cells = g.cell_of(v)
        u = v / np.linalg.norm(v, axis=1, keepdims=True)
        up = u[:, 2] > 0
        h, _, _ = np.histogram2d(u[up, 2], np.arctan2(u[up, 1], u[up, 0]), bins=[7, 12],
                                 range=[[0.0, 1.0], [-math.pi, math.pi]])
        assert np.array_equal(g.histogram(cells), h.ravel())
        assert np.array_equal(cells < 0, ~up)

    def test_invalid_directions_have_no_cell(self):
        g = HemisphereGrid(rows=4, columns=8)
        bad = np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [np.inf, 0, 1]])
        assert (g.cell_of(bad) == -1).all()

    def test_equal_areas(self):
        g = HemisphereGrid(rows=50, columns=100)
        assert g.cell_solid_angle == pytest.approx(2 * math.pi / 5000, rel=1e-15)

    def test_uniform_density_gives_n_over_cells(self):
        """The closed form of the uniform hemisphere: every equal-area cell holds 1 / cells of it,
        so N samples expect N / cells each."""
        g = HemisphereGrid()
        cells = g.integrate(lambda w: np.full(len(w), 1.0 / (2.0 * math.pi)))
        n = 1_000_000
        assert np.allclose(cells.values * n, n / g.cells, rtol=1e-12, atol=0)
        assert cells.total == pytest.approx(1.0, rel=1e-12)

    def test_cosine_density_per_band(self):
        """cos / pi over the band [z0, z1] x [phi0, phi1]: (z1^2 - z0^2) (phi1 - phi0) / (2 pi)."""
        g = HemisphereGrid(rows=20, columns=8)
        cells = g.integrate(lambda w: w[:, 2] / math.pi)
        z = np.arange(21) / 20
        band = (z[1:] ** 2 - z[:-1] ** 2) / 8
        assert np.allclose(cells.values, np.repeat(band, 8), rtol=1e-12, atol=0)

    def test_a_lobe_off_the_pole_integrates_to_one(self):
        """A normalised Phong lobe around a direction 30 degrees from the normal (its mass below the
        horizon is 0.5^21 at most), and the error estimate bounds the error."""
        g = HemisphereGrid()
        r = np.array([math.sin(math.radians(30)), 0.0, math.cos(math.radians(30))])
        n = 20.0
        cells = g.integrate(lambda w: (n + 1) / (2 * math.pi) * np.maximum(w @ r, 0.0) ** n)
        assert abs(cells.total - 1.0) < 0.5**21 + 1e-9
        assert cells.total_error < 1e-6

    def test_minimum_is_reported(self):
        g = HemisphereGrid(rows=4, columns=8)
        cells = g.integrate(lambda w: w[:, 0])  # negative where x < 0
        assert cells.min_value < -0.9 and cells.min_direction[0] < -0.9

    def test_bad_grid(self):
        with pytest.raises(ValueError):
            HemisphereGrid(rows=0)
