"""Tests of :mod:`lightlab.compare` on synthetic data (no Mitsuba).

Every expected value is computed here: the sRGB -> XYZ matrix from the primaries' chromaticities
and the D65 white, the z-scores and p-values from their definitions (``math.erfc``), the Sidak
level from its formula, relMSE / relative L2 from closed forms. Monte Carlo references are drawn
in this file from a known normal distribution (mean ``mu``, per-sample variance ``var``, ``spp``
samples: the mean of the reference is N(mu, var / spp)), so the test's null hypothesis is true by
construction and its false-failure rate can be counted over seeds.

References: Mitsuba 3's render tests (per-pixel z-test, Sidak correction, 99.75 % of the
pixel-channels must pass); IEC 61966-2-1 (sRGB primaries);
CIE 15:2004 (D65).
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pytest

from lightlab import compare
from lightlab.compare import (
    SRGB_TO_XYZ,
    compare_image,
    compare_probe,
    rel_l2,
    relmse,
    rgb_to_xyz,
)

# ---------------------------------------------------------------------------------------------
# Colorimetry, derived here
# ---------------------------------------------------------------------------------------------
SRGB_PRIMARIES = ((0.64, 0.33), (0.30, 0.60), (0.15, 0.06))
"""CIE 1931 chromaticities (x, y) of the sRGB / Rec. 709 red, green and blue (IEC 61966-2-1)."""

D65_XYZ = (0.95047, 1.0, 1.08883)
"""D65 tristimulus values, Y = 1 (CIE 15:2004, 2 degree observer)."""

D65_XY = (0.3127, 0.3290)
"""D65 chromaticity as the sRGB standard rounds it (4 decimals)."""

MATRIX_ATOL = 1e-4
"""The code carries Mitsuba's six-digit matrix (mi.srgb_to_xyz), whose white (its row sums,
0.950456 / 1 / 1.088754) differs from the CIE table's D65 in the fifth digit: the entries move by
up to ~8e-5. 1e-4 is the agreement asked for and covers it."""

CHROMATICITY_ATOL = 1e-5
"""The columns of a six-digit matrix reproduce the primaries' chromaticities to a few 1e-7; 1e-5
fails for any wrong primary (they differ by >= 0.04)."""


def matrix_from_chromaticities(primaries, white_xyz) -> np.ndarray:
    """RGB -> XYZ: columns are the primaries' XYZ (x/y, 1, z/y), scaled so that RGB = (1, 1, 1)
    maps to the white's XYZ (the standard derivation, e.g. SMPTE RP 177)."""
    P = np.array([[x / y, 1.0, (1.0 - x - y) / y] for x, y in primaries]).T
    scale = np.linalg.solve(P, np.asarray(white_xyz, float))
    return P * scale[None, :]


class TestRgbToXyz:
    def test_matrix_matches_the_derivation_from_primaries_and_d65(self):
        expected = matrix_from_chromaticities(SRGB_PRIMARIES, D65_XYZ)
        np.testing.assert_allclose(SRGB_TO_XYZ, expected, rtol=0, atol=MATRIX_ATOL)

    def test_columns_are_the_srgb_primaries(self):
        xyz_sum = SRGB_TO_XYZ.sum(axis=0)
        x = SRGB_TO_XYZ[0] / xyz_sum
        y = SRGB_TO_XYZ[1] / xyz_sum
        np.testing.assert_allclose(np.stack([x, y], axis=1), np.array(SRGB_PRIMARIES), atol=CHROMATICITY_ATOL)

    def test_white_is_d65_with_unit_luminance(self):
        white = rgb_to_xyz(np.ones(3))
        assert white[1] == pytest.approx(1.0, abs=1e-6)
        xy = white[:2] / white.sum()
        # within the rounding of the 4-decimal D65 chromaticity (+-5e-5)
        np.testing.assert_allclose(xy, D65_XY, atol=5e-5)

    def test_applies_the_matrix_to_the_last_axis(self):
        rng = np.random.default_rng(7)
        rgb = rng.random((4, 5, 3))
        expected = np.einsum("ij,hwj->hwi", matrix_from_chromaticities(SRGB_PRIMARIES, D65_XYZ), rgb)
        got = rgb_to_xyz(rgb)
        assert got.shape == (4, 5, 3)
        np.testing.assert_allclose(got, expected, atol=3 * MATRIX_ATOL)
        # each primary maps to its own column, exactly
        for k in range(3):
            np.testing.assert_array_equal(rgb_to_xyz(np.eye(3)[k]), SRGB_TO_XYZ[:, k])


# ---------------------------------------------------------------------------------------------
# Synthetic references
# ---------------------------------------------------------------------------------------------
H, W = 16, 16
N_CHANNELS = H * W * 3
FAMILY_SIGNIFICANCE = 0.01
"""compare_image's default family-wise level (Mitsuba's render tests)."""

N_SEEDS = 50

N_FAMILY = 4
"""compare_image's tests: per-pixel, mean bias, lit mean bias, dispersion; each at the Sidak level
of a family of 4 (the per-pixel test then Sidak-corrects its share over the pixel-channels)."""


def sidak(significance: float, n: int) -> float:
    """Per-test level keeping the family-wise level at ``significance`` over n independent tests."""
    return 1.0 - (1.0 - significance) ** (1.0 / n)


def per_pixel_alpha(significance: float, n: int) -> float:
    """The per-pixel-channel level: the per-pixel test's share of the family, over n channels."""
    return sidak(sidak(significance, N_FAMILY), n)


def synthetic_reference(seed: int, mu_rgb: np.ndarray, rel_sd: float, spp: int):
    """A Monte Carlo reference of the image mu_rgb: per-sample XYZ standard deviation ``rel_sd``
    times the XYZ value (far above compare's float32 floors), mean drawn as N(mu, var / spp)."""
    rng = np.random.default_rng(seed)
    mu_xyz = mu_rgb @ matrix_from_chromaticities(SRGB_PRIMARIES, D65_XYZ).T
    var_xyz = (rel_sd * mu_xyz) ** 2
    ref_xyz = mu_xyz + rng.normal(0.0, 1.0, mu_xyz.shape) * np.sqrt(var_xyz / spp)
    ref_rgb = ref_xyz @ np.linalg.inv(SRGB_TO_XYZ).T
    return ref_rgb, ref_xyz, var_xyz


def smooth_image(seed: int = 0) -> np.ndarray:
    """An (H, W, 3) linear-RGB image with values 0.1 .. 1 (no black pixels, no floor in play)."""
    rng = np.random.default_rng(1000 + seed)
    return 0.1 + 0.9 * rng.random((H, W, 3))


REL_SD = 0.3
"""Per-sample relative standard deviation of the synthetic references (Mitsuba's direct lighting
under area lights is of this order); far above the floors (TAU = 1e-3 relative, ABS_FLOOR of the
image's largest value: the smallest value here is 0.1 of the largest, 0.3 x 0.1 > 2 x 1e-2), so
z uses the reference's own variance."""

SPP_NULL = 1024
"""Samples of the references in the false-failure test."""

SPP_SHARP = 90_000
"""Samples of the references in the power test: relative standard error 0.3 / 300 = 1e-3 (the
committed references reach 0.5 % at their 95th percentile of pixels and ~1e-3 typically), so a 1 %
brighter image is 10 standard errors off in every channel."""


class TestImageZTest:
    def test_z_scores_and_rejections_follow_their_definitions(self):
        mu = smooth_image()
        ref_rgb, ref_xyz, var_xyz = synthetic_reference(1, mu, REL_SD, SPP_NULL)
        # premise: the documented floors are inactive, z uses the reference's own variance
        floor = (compare.TAU * ref_xyz) ** 2 + (compare.ABS_FLOOR * float(ref_xyz.max())) ** 2
        assert np.all(var_xyz > 4.0 * floor)
        test_rgb = mu * 1.002
        c = compare_image(test_rgb, ref_rgb, ref_xyz, var_xyz, SPP_NULL)
        z = (rgb_to_xyz(test_rgb) - ref_xyz) / np.sqrt(var_xyz / SPP_NULL)
        np.testing.assert_allclose(c.z, z, rtol=1e-12)
        alpha = per_pixel_alpha(FAMILY_SIGNIFICANCE, N_CHANNELS)
        assert c.alpha == pytest.approx(alpha, rel=1e-12)
        p = np.vectorize(lambda v: math.erfc(abs(v) / math.sqrt(2.0)))(z)
        assert c.rejected == int(np.count_nonzero(p < alpha))
        assert c.total == N_CHANNELS
        assert c.allowed == math.floor(0.0025 * N_CHANNELS)  # Mitsuba: 99.75 % must pass
        assert c.max_z == pytest.approx(float(np.max(np.abs(z))), rel=1e-12)
        assert c.spp == SPP_NULL
        np.testing.assert_allclose(c.diff, test_rgb - ref_rgb, rtol=0, atol=1e-15)

    @pytest.mark.parametrize("significance, n", [(0.01, 768), (0.05, 12288), (0.5, 3)])
    def test_sidak_level(self, significance, n):
        h = n // 3
        mu = np.full((h, 1, 3), 0.5)
        c = compare_image(mu, mu, rgb_to_xyz(mu), np.full((h, 1, 3), 0.01), 64, significance=significance)
        assert c.alpha == pytest.approx(1.0 - (1.0 - significance) ** (1.0 / (N_FAMILY * n)), rel=1e-12)
        # the family-wise level of the 4 tests, n independent per-pixel tests in the first, at the
        # Sidak level is exactly `significance`
        assert 1.0 - (1.0 - c.alpha) ** (N_FAMILY * n) == pytest.approx(significance, rel=1e-9)

    def test_correct_image_passes_at_the_nominal_rate(self):
        """Over 50 independent references of the true image, the verdict fails about as often as
        the test's level allows. compare_image's family-wise level is 1 % per image before the
        0.25 % allowance (which lowers it further): P(>= 3 failures in 50 | p = 0.01) = 1.4 %,
        so more than 2 failures would reject "false failures are at most 1 %"."""
        mu = smooth_image()
        failures = 0
        for seed in range(N_SEEDS):
            ref_rgb, ref_xyz, var_xyz = synthetic_reference(seed, mu, REL_SD, SPP_NULL)
            failures += not compare_image(mu, ref_rgb, ref_xyz, var_xyz, SPP_NULL).passed
        assert failures <= 2, f"{failures}/{N_SEEDS} false failures"

    def test_z_is_standard_normal_under_the_null(self):
        """The z-scores of the true image against references drawn from the stated distribution
        are N(0, 1): mean and standard deviation over 50 x 768 channels within 5 standard
        errors (1/sqrt(n) and 1/sqrt(2n)), and the per-channel rejection count at a loose level
        (significance 0.99: alpha ~ 6e-3 per channel) within 5 binomial standard deviations of
        n alpha. A wrong variance scaling (var instead of var/spp, sqrt missing) fails all three."""
        mu = smooth_image()
        zs = []
        rejected = 0
        for seed in range(N_SEEDS):
            ref_rgb, ref_xyz, var_xyz = synthetic_reference(seed, mu, REL_SD, SPP_NULL)
            c = compare_image(mu, ref_rgb, ref_xyz, var_xyz, SPP_NULL, significance=0.99)
            zs.append(c.z.ravel())
            rejected += c.rejected
        z = np.concatenate(zs)
        n = z.size
        assert abs(float(z.mean())) < 5.0 / math.sqrt(n)
        assert abs(float(z.std()) - 1.0) < 5.0 / math.sqrt(2.0 * n)
        alpha = per_pixel_alpha(0.99, N_CHANNELS)
        expected = n * alpha
        assert abs(rejected - expected) < 5.0 * math.sqrt(expected * (1.0 - alpha)), (rejected, expected)

    def test_one_percent_brighter_fails_every_time(self):
        mu = smooth_image()
        for seed in range(N_SEEDS):
            ref_rgb, ref_xyz, var_xyz = synthetic_reference(seed, mu, REL_SD, SPP_SHARP)
            c = compare_image(mu * 1.01, ref_rgb, ref_xyz, var_xyz, SPP_SHARP)
            assert not c.passed, f"seed {seed}: {c.summary()}"
            assert c.rejected > 0.9 * N_CHANNELS  # 10 standard errors: every channel is rejected

    def test_a_tenth_of_a_standard_error_is_not_detected(self):
        """The power test above is not trivially strict: 0.01 % (0.1 standard errors at
        SPP_SHARP) passes like the true image does (at most the nominal 2 in 50 fail)."""
        mu = smooth_image()
        failures = sum(not compare_image(mu * 1.0001, *synthetic_reference(seed, mu, REL_SD, SPP_SHARP),
                                         SPP_SHARP).passed for seed in range(N_SEEDS))
        assert failures <= 2

    def test_allowance_of_a_quarter_percent(self):
        """Mitsuba's rule: at most floor(0.25 % of N) rejected channels still pass. With N = 768
        that is 1: one wildly wrong channel passes, one wrong pixel (3 channels) fails."""
        mu = smooth_image()
        ref_rgb, ref_xyz, var_xyz = synthetic_reference(3, mu, REL_SD, SPP_NULL)
        base = compare_image(mu, ref_rgb, ref_xyz, var_xyz, SPP_NULL)
        assert base.passed and base.rejected == 0
        # one XYZ channel wrong: move the RGB pixel along the inverse matrix's column for X
        one = mu.copy()
        one[5, 7] += np.linalg.inv(SRGB_TO_XYZ)[:, 0] * 0.5 * mu[5, 7].mean()
        c1 = compare_image(one, ref_rgb, ref_xyz, var_xyz, SPP_NULL)
        assert c1.rejected == 1 and c1.allowed == 1 and c1.passed
        pixel = mu.copy()
        pixel[5, 7] *= 1.5
        c3 = compare_image(pixel, ref_rgb, ref_xyz, var_xyz, SPP_NULL)
        assert c3.rejected == 3 and not c3.passed

    def test_black_pixels_with_zero_variance(self):
        """Black, noise-free reference pixels (missed rays) neither divide by zero nor reject a
        black test pixel; a lit one there is judged against the documented floor
        sqrt(((TAU |mu|)^2 + (ABS_FLOOR max|mu|)^2) / spp)."""
        mu = smooth_image()
        mu[:4] = 0.0
        ref_rgb, ref_xyz, var_xyz = synthetic_reference(4, mu, REL_SD, SPP_NULL)
        assert np.all(var_xyz[:4] == 0) and np.all(ref_xyz[:4] == 0)
        c = compare_image(mu, ref_rgb, ref_xyz, var_xyz, SPP_NULL)
        assert np.all(np.isfinite(c.z)) and np.all(c.z[:4] == 0.0)
        assert c.passed
        scale = float(np.max(np.abs(ref_xyz)))
        sd_floor = math.sqrt((compare.ABS_FLOOR * scale) ** 2 / SPP_NULL)
        lit = mu.copy()
        lit[0, 0] = np.linalg.inv(SRGB_TO_XYZ)[:, 1] * 10.0 * sd_floor  # Y = 10 floor sd, X = Z = 0
        c = compare_image(lit, ref_rgb, ref_xyz, var_xyz, SPP_NULL)
        assert c.z[0, 0, 1] == pytest.approx(10.0, rel=1e-9)
        assert abs(c.z[0, 0, 0]) < 1e-6 and abs(c.z[0, 0, 2]) < 1e-6

    def test_float32_floor_on_noise_free_pixels(self):
        """Where the Monte Carlo variance is 0 (a Lambertian surface under a point light) the
        per-sample standard deviation is floored at TAU |mu| (Mitsuba's float32 arithmetic)."""
        mu = smooth_image()
        ref_xyz = rgb_to_xyz(mu)
        var0 = np.zeros_like(ref_xyz)
        spp = 4096
        scale = float(ref_xyz.max())
        x = ref_xyz[2, 3, 1]
        sd = math.sqrt(((compare.TAU * x) ** 2 + (compare.ABS_FLOOR * scale) ** 2) / spp)
        test = mu.copy()
        test[2, 3] += np.linalg.inv(SRGB_TO_XYZ)[:, 1] * 3.0 * sd
        c = compare_image(test, mu, ref_xyz, var0, spp)
        assert c.z[2, 3, 1] == pytest.approx(3.0, rel=1e-9)


# ---------------------------------------------------------------------------------------------
# Descriptive figures
# ---------------------------------------------------------------------------------------------
RELMSE_EPS = 1e-2
"""The relMSE epsilon of tev and most papers, which compare documents as its default."""


class TestFigures:
    @pytest.mark.parametrize("delta", [1e-3, -0.02, 0.5])
    def test_rel_l2_of_a_uniform_scaling_is_the_scale_error(self, delta):
        ref = smooth_image()
        assert rel_l2(ref * (1.0 + delta), ref) == pytest.approx(abs(delta), rel=1e-12)

    def test_rel_l2_closed_form(self):
        ref = np.array([3.0, 4.0])           # |ref| = 5
        x = np.array([3.0 + 0.3, 4.0 - 0.4])  # |x - ref| = 0.5
        assert rel_l2(x, ref) == pytest.approx(0.1, rel=1e-14)

    def test_rel_l2_of_a_black_reference(self):
        z = np.zeros(4)
        assert rel_l2(z, z) == 0.0
        assert rel_l2(z + 1e-3, z) == math.inf

    def test_relmse_closed_form(self):
        ref = np.array([0.0, 0.1, 1.0, 10.0])
        d = np.array([0.01, -0.02, 0.05, 1.0])
        expected = float(np.mean(d**2 / (ref**2 + RELMSE_EPS)))
        assert relmse(ref + d, ref) == pytest.approx(expected, rel=1e-14)
        # a constant reference c off by d: d^2 / (c^2 + eps)
        assert relmse(np.full(5, 2.1), np.full(5, 2.0)) == pytest.approx(0.01 / (4.0 + RELMSE_EPS), rel=1e-13)
        assert relmse(np.array([1.1]), np.array([1.0]), eps=0.0) == pytest.approx(0.01, rel=1e-13)

    def test_image_comparison_figures(self):
        ref = smooth_image()
        x = ref * 1.01
        x[0, 0, 0] = ref[0, 0, 0] + 0.2
        c = compare_image(x, ref, rgb_to_xyz(ref), np.full(ref.shape, 1.0), 16)
        assert c.rel_l2 == pytest.approx(np.linalg.norm(x - ref) / np.linalg.norm(ref), rel=1e-12)
        assert c.relmse == pytest.approx(float(np.mean((x - ref) ** 2 / (ref**2 + RELMSE_EPS))), rel=1e-12)
        eps = 1e-2 * ref.max()  # documented: max relative error with eps = 1 % of the largest value
        assert c.max_rel == pytest.approx(float(np.max(np.abs(x - ref) / (ref + eps))), rel=1e-12)
        d = c.to_dict()
        assert "diff" not in d and "z" not in d
        assert set(d) == {"passed", "rejected", "total", "allowed", "alpha", "max_z", "rel_l2", "max_rel",
                          "relmse", "spp", "tests"}
        assert [t["name"] for t in d["tests"]] == ["per_pixel", "mean_bias", "mean_bias_lit", "dispersion"]
        assert c.summary().startswith("PASS" if c.passed else "FAIL")


# ---------------------------------------------------------------------------------------------
# Probes
# ---------------------------------------------------------------------------------------------
DETERMINISTIC_RTOL = 1e-5
"""The documented tolerance of deterministic probes (Mitsuba's float32 radiancemeter under delta
lights; measured 1e-7 .. 3e-7 on the shipped scenes)."""


class TestProbeDeterministic:
    ref = np.array([2.0, 1.0, 0.5])

    def test_just_inside_and_outside_the_tolerance(self):
        # errors are relative to the largest component (2.0)
        inside = self.ref + np.array([0.99e-5 * 2.0, 0.0, 0.0])
        outside = self.ref + np.array([0.0, 1.01e-5 * 2.0, 0.0])
        ok = compare_probe("p", "E", inside, self.ref, np.zeros(3), 16, True)
        bad = compare_probe("p", "E", outside, self.ref, np.zeros(3), 16, True)
        assert ok.passed and ok.z is None and ok.rel_error == pytest.approx(0.99e-5, rel=1e-6)
        assert not bad.passed and bad.rel_error == pytest.approx(1.01e-5, rel=1e-6)
        assert "relative tolerance" in ok.method

    def test_planted_one_percent_fails(self):
        c = compare_probe("p", "L", self.ref * 1.01, self.ref, np.zeros(3), 16, True)
        assert not c.passed and c.rel_error == pytest.approx(0.01 * 2.0 / 2.0, rel=1e-9)

    def test_extra_tolerance_is_slack_on_the_scene_scale(self):
        """extra_rtol (a reference's own set-up error, relative to the scene's brightest probe) is an
        absolute slack extra_rtol * scene_scale on top of each probe's own relative tolerance."""
        x = self.ref * (1.0 + 3e-5)
        scale = float(np.max(np.abs(self.ref)))
        assert not compare_probe("p", "E", x, self.ref, np.zeros(3), 16, True).passed
        assert not compare_probe("p", "E", x, self.ref, np.zeros(3), 16, True, extra_rtol=2.5e-5).passed  # no scale
        assert compare_probe("p", "E", x, self.ref, np.zeros(3), 16, True, extra_rtol=2.5e-5,
                             scene_scale=scale).passed

    def test_dark_probe_keeps_its_own_relative_tolerance(self):
        """A probe at 1e-9 of the scene's light level is judged to 1e-5 of itself (the scene scale
        does not loosen it); only an explicit extra_rtol (e.g. a spot's cut tail) adds slack."""
        ref = np.full(3, 1e-9)
        x = ref * 1.01
        assert not compare_probe("tail", "E", x, ref, np.zeros(3), 16, True, scene_scale=1.0).passed
        assert compare_probe("tail", "E", x, ref, np.zeros(3), 16, True, scene_scale=1.0, extra_rtol=1e-7).passed
        dark = compare_probe("tail", "E", np.zeros(3), ref, np.zeros(3), 16, True, scene_scale=1.0)
        assert dark.rel_error == pytest.approx(1.0) and not dark.passed
        # a bright probe: 1 % still fails whatever the slack that is smaller than it
        assert not compare_probe("p", "E", self.ref * 1.01, self.ref, np.zeros(3), 16, True,
                                 scene_scale=2.0, extra_rtol=1e-5).passed

    def test_to_dict(self):
        d = compare_probe("p", "E", self.ref, self.ref, np.zeros(3), 16, True).to_dict()
        assert d["name"] == "p" and d["quantity"] == "E" and d["passed"] is True
        assert d["test"] == self.ref.tolist() and d["reference"] == self.ref.tolist()


class TestProbeZTest:
    ref = np.array([1.0, 0.8, 0.6])
    var_xyz = np.full(3, 0.04)
    """Per-sample XYZ variance, >> the floors (TAU |mu|)^2 ~ 1e-6 and (ABS_FLOOR scale)^2."""
    spp = 65536

    def z_crit(self, n_tests: int) -> float:
        alpha = sidak(FAMILY_SIGNIFICANCE, 3 * n_tests)  # 3 channels per probe value
        return NormalDist().inv_cdf(1.0 - alpha / 2.0)

    def shifted(self, z: float) -> np.ndarray:
        """The reference moved by z standard errors in Y only (X and Z unchanged)."""
        se = math.sqrt(self.var_xyz[1] / self.spp)
        return self.ref + np.linalg.inv(SRGB_TO_XYZ)[:, 1] * z * se

    @pytest.mark.parametrize("n_tests", [1, 36])
    def test_threshold_is_the_sidak_critical_z(self, n_tests):
        zc = self.z_crit(n_tests)
        below = compare_probe("p", "E", self.shifted(0.99 * zc), self.ref, self.var_xyz, self.spp, False,
                              n_tests=n_tests)
        above = compare_probe("p", "E", self.shifted(1.01 * zc), self.ref, self.var_xyz, self.spp, False,
                              n_tests=n_tests)
        assert below.z == pytest.approx(0.99 * zc, rel=1e-6)
        assert below.passed and not above.passed
        assert f"Sidak over {3 * n_tests}" in below.method

    def test_more_tests_raise_the_threshold(self):
        z = 0.5 * (self.z_crit(1) + self.z_crit(36))
        x = self.shifted(z)
        assert not compare_probe("p", "E", x, self.ref, self.var_xyz, self.spp, False, n_tests=1).passed
        assert compare_probe("p", "E", x, self.ref, self.var_xyz, self.spp, False, n_tests=36).passed

    def test_planted_one_percent_fails(self):
        # 1 % of Y = 0.0083 is 52 standard errors (sqrt(0.04 / 65536) = 7.8e-4)
        assert not compare_probe("p", "E", self.ref * 1.01, self.ref, self.var_xyz, self.spp, False).passed
        assert compare_probe("p", "E", self.ref, self.ref, self.var_xyz, self.spp, False).passed
