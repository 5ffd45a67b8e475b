"""Tests of :mod:`lightlab.checks.compare` on synthetic data (no Mitsuba).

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

from lightlab.checks import compare
from lightlab.checks.compare import compare_image, compare_probe, rel_l2, relmse
from lightlab.physics.colour import SRGB_TO_XYZ, rgb_to_xyz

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


def smooth_image_of(h: int, w: int, seed: int = 0) -> np.ndarray:
    """smooth_image at another size."""
    rng = np.random.default_rng(3000 + seed)
    return 0.1 + 0.9 * rng.random((h, w, 3))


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
# Aggregate tests: mean bias, lit mean bias, dispersion
# ---------------------------------------------------------------------------------------------
BIAS_MARGIN = 1e-3
"""The documented systematic relative bias the mean-bias tests accept."""

N_NULL_TRIALS = 200
MAX_NULL_FAILURES = 6
"""The family-wise level is 1 % per image (Sidak over the four tests; the margins and the per-pixel
allowance make it lower still): failures over 200 independent null trials are then at most
Binomial(200, 0.01), mean 2, and P(X >= 7) = 0.45 %; more than 6 rejects "false alarms <= 1 %"."""


def binomial_tail(k: int, n: int, p: float) -> float:
    """P(X >= k) for X ~ Binomial(n, p), summed from its definition."""
    return sum(math.comb(n, j) * p**j * (1.0 - p) ** (n - j) for j in range(k, n + 1))


def by_name(c) -> dict:
    return {t.name: t for t in c.tests}


def weighted_bias(test_rgb, ref_xyz, var_xyz, spp, channel, mask=None):
    """The inverse-variance-weighted relative bias of one channel and its standard error, from the
    definition: r_i = (x_i - mu_i) / x_i, se_i = sd_i / x_i (reference variances above the floors
    here), b = sum(r_i / se_i^2) / sum(1 / se_i^2), se = 1 / sqrt(sum(1 / se_i^2))."""
    x = rgb_to_xyz(test_rgb)[..., channel]
    mu = ref_xyz[..., channel]
    sd = np.sqrt(var_xyz[..., channel] / spp)
    m = np.ones(x.shape, bool) if mask is None else mask
    r = ((x - mu) / x)[m]
    w = (x / sd)[m] ** 2
    return float(np.sum(w * r) / np.sum(w)), float(1.0 / math.sqrt(np.sum(w)))


def split_image(seed: int = 0, h: int = 16, w: int = 16):
    """A lit region (top quarter, 0.5 .. 1, per-sample relative sd 0.3: direct light from an area
    source) over a dark, smooth background (0.04 .. 0.06, below 10 % of the peak, per-sample
    relative sd 0.05: much less noisy than the lit part, as ambient or indirect light often is).
    Returns the image and its per-pixel relative per-sample sd."""
    rng = np.random.default_rng(2000 + seed)
    mu = 0.04 + 0.02 * rng.random((h, w, 3))
    rel = np.full((h, w, 3), 0.05)
    mu[: h // 4] = 0.5 + 0.5 * rng.random((h // 4, w, 3))
    rel[: h // 4] = 0.3
    return mu, rel


def reference_with_rel_sd(seed: int, mu_rgb, rel_sd, spp: int):
    """synthetic_reference with a per-pixel relative sd array."""
    rng = np.random.default_rng(seed)
    mu_xyz = mu_rgb @ matrix_from_chromaticities(SRGB_PRIMARIES, D65_XYZ).T
    var_xyz = (rel_sd * mu_xyz) ** 2
    ref_xyz = mu_xyz + rng.normal(0.0, 1.0, mu_xyz.shape) * np.sqrt(var_xyz / spp)
    return ref_xyz @ np.linalg.inv(SRGB_TO_XYZ).T, ref_xyz, var_xyz


class TestAggregateTests:
    """The tests the per-pixel z-test cannot replace. Synthetic references as above (mean drawn as
    N(mu, var / spp) with a seeded RNG, lightlab's image = mu exactly); per-sample relative sd 0.3
    at 1024 spp is a relative standard error of 0.94 % per pixel-channel."""

    def test_records_every_test_with_its_verdict(self):
        mu = smooth_image()
        c = compare_image(mu, *synthetic_reference(0, mu, REL_SD, SPP_NULL), SPP_NULL)
        assert [t.name for t in c.tests] == list(compare.TESTS)
        assert c.passed == all(t.passed for t in c.tests)
        for t in c.tests:
            assert t.passed == (t.statistic <= t.threshold)
            d = t.to_dict()
            assert set(d) == {"name", "statistic", "threshold", "passed", "description", "count", "estimate",
                              "std_error"}
            assert type(d["passed"]) is bool and type(d["name"]) is str and type(d["count"]) is int
            assert all(type(d[k]) is float for k in ("statistic", "threshold", "estimate", "std_error"))
        assert by_name(c)["per_pixel"].statistic == c.rejected and by_name(c)["per_pixel"].threshold == c.allowed

    def test_thresholds_are_the_sidak_quantiles(self):
        """Each test at a = 1 - 0.99^(1/4); the mean-bias tests two-sided over 3 channels
        (z at a3 / 2 with a3 = 1 - (1 - a)^(1/3)), the dispersion test one-sided (z at a3)."""
        mu = smooth_image()
        t = by_name(compare_image(mu, *synthetic_reference(0, mu, REL_SD, SPP_NULL), SPP_NULL))
        a = sidak(FAMILY_SIGNIFICANCE, N_FAMILY)
        a3 = sidak(a, 3)
        assert t["mean_bias"].threshold == pytest.approx(NormalDist().inv_cdf(1.0 - a3 / 2.0), rel=1e-9)
        assert t["mean_bias_lit"].threshold == t["mean_bias"].threshold
        assert t["dispersion"].threshold == pytest.approx(NormalDist().inv_cdf(1.0 - a3), rel=1e-9)
        # the per-pixel threshold: the rejected count is the count of |z| beyond the two-sided quantile
        zc = NormalDist().inv_cdf(1.0 - per_pixel_alpha(FAMILY_SIGNIFICANCE, N_CHANNELS) / 2.0)
        c = compare_image(mu * 1.03, *synthetic_reference(0, mu, REL_SD, SPP_NULL), SPP_NULL)
        assert c.rejected == int(np.count_nonzero(np.abs(c.z) > zc)) > 0

    def test_mean_bias_statistic_follows_its_definition(self):
        mu = smooth_image()
        ref_rgb, ref_xyz, var_xyz = synthetic_reference(5, mu, REL_SD, SPP_NULL)
        test = mu * 1.004
        mb = by_name(compare_image(test, ref_rgb, ref_xyz, var_xyz, SPP_NULL))["mean_bias"]
        per_channel = [weighted_bias(test, ref_xyz, var_xyz, SPP_NULL, k) for k in range(3)]
        ts = [(abs(b) - BIAS_MARGIN) / se for b, se in per_channel]
        k = int(np.argmax(ts))
        assert mb.statistic == pytest.approx(ts[k], rel=1e-9)
        assert mb.estimate == pytest.approx(per_channel[k][0], rel=1e-9)
        assert mb.std_error == pytest.approx(per_channel[k][1], rel=1e-9)
        assert mb.count == N_CHANNELS
        # the estimate recovers the planted bias: r = 1 - mu_ref / (1.004 mu) ~ 0.004 / 1.004
        assert mb.estimate == pytest.approx(0.004 / 1.004, abs=4.0 * mb.std_error)

    def test_dispersion_statistic_follows_its_definition(self):
        """Wilson-Hilferty deviate of Q / 1.5 with n - 1 degrees of freedom, Q the residual sum of
        squares of z after the weighted fit of one uniform relative bias (z_i = b u_i, u_i = x_i /
        sd_i), worst channel; the transform itself checked against the exact chi-square tail for an
        even number of degrees of freedom (closed form)."""
        mu = smooth_image()
        ref_rgb, ref_xyz, var_xyz = synthetic_reference(6, mu, REL_SD, SPP_NULL)
        c = compare_image(mu, ref_rgb, ref_xyz, var_xyz, SPP_NULL)
        u = rgb_to_xyz(mu) / np.sqrt(var_xyz / SPP_NULL)
        dof = H * W - 1

        def wh(q, dof):
            v = 2.0 / (9.0 * dof)
            return ((q / dof) ** (1.0 / 3.0) - (1.0 - v)) / math.sqrt(v)

        qs = []
        for k in range(3):
            zk, uk = c.z[..., k].ravel(), u[..., k].ravel()
            b = np.sum(uk * zk) / np.sum(uk * uk)          # least squares
            qs.append(float(np.sum((zk - b * uk) ** 2)))   # residual sum of squares
        ws = [wh(q / 1.5, dof) for q in qs]
        d = by_name(c)["dispersion"]
        assert d.statistic == pytest.approx(max(ws), rel=1e-9)
        assert d.estimate == pytest.approx(qs[int(np.argmax(ws))] / dof, rel=1e-9)
        # a uniform bias is fitted out: 0.5 % (0.5 se per channel) leaves Q unchanged to first order
        shifted = by_name(compare_image(mu * 1.005, ref_rgb, ref_xyz, var_xyz, SPP_NULL))["dispersion"]
        assert shifted.estimate == pytest.approx(d.estimate, rel=0.02)
        # exact upper tail of chi-square with 2m dof: exp(-q/2) sum_{j<m} (q/2)^j / j!
        n = H * W
        m = n // 2
        q = 300.0

        def log_tail(q):
            return -q / 2.0 + math.log(sum(math.exp(j * math.log(q / 2.0) - math.lgamma(j + 1)) for j in range(m)))

        assert 1.0 - NormalDist().cdf(wh(q, n)) == pytest.approx(math.exp(log_tail(q)), rel=0.05)

    def test_one_percent_uniform_bias_below_the_pixel_noise(self):
        """1 % is 1.07 standard errors per pixel-channel: the per-pixel test alone passes it (the
        problem this suite had: on 64 x 64 x 3 channels it expects 0.2 rejections, 30 allowed), the
        mean-bias test does not (about 60 se beyond its margin)."""
        mu = smooth_image_of(64, 64)
        for seed in range(10):
            c = compare_image(mu * 1.01, *synthetic_reference(seed, mu, REL_SD, SPP_NULL), SPP_NULL)
            t = by_name(c)
            assert t["per_pixel"].passed and c.rejected <= c.allowed, c.summary()
            assert not t["mean_bias"].passed and not c.passed
            assert "mean_bias" in c.failed_tests and "mean_bias" in c.summary()
            assert t["mean_bias"].estimate == pytest.approx(0.01 / 1.01, abs=4.0 * t["mean_bias"].std_error)

    def test_bias_confined_to_the_lit_part(self):
        """1 % only in the lit quarter (0.94 % standard error per pixel there): the dark, much less
        noisy background dominates the image-wide weighted mean (the planted bias is diluted to
        ~1e-3, within the margin), so mean_bias passes; mean_bias_lit (lightlab > 10 % of the peak)
        fails, and the per-pixel test passes."""
        mu, rel = split_image()
        biased = mu.copy()
        biased[: H // 4] *= 1.01
        for seed in range(10):
            ref = reference_with_rel_sd(seed, mu, rel, SPP_NULL)
            t = by_name(compare_image(biased, *ref, SPP_NULL))
            assert t["per_pixel"].passed
            assert t["mean_bias"].passed, t["mean_bias"].description
            assert not t["mean_bias_lit"].passed, t["mean_bias_lit"].description
            assert t["mean_bias_lit"].count == 3 * (H // 4) * W
            assert compare_image(mu, *ref, SPP_NULL).passed

    def test_bias_confined_to_the_bright_half(self):
        """1 % on the brighter half of the pixels of an image that spans 0.1 .. 1 (most pixels are
        above 10 % of the peak): the image-wide and the lit tests both catch it."""
        mu = smooth_image()
        y = rgb_to_xyz(mu)[..., 1]
        bright = y > np.median(y)
        biased = np.where(bright[..., None], mu * 1.01, mu)
        for seed in range(10):
            c = compare_image(biased, *synthetic_reference(seed, mu, REL_SD, SPP_NULL), SPP_NULL)
            t = by_name(c)
            assert t["per_pixel"].passed
            assert not t["mean_bias_lit"].passed and not c.passed

    def test_reference_variance_too_small(self):
        """A reference whose recorded variance is too small (e.g. the variance of the mean stored
        where the per-sample variance belongs, or samples miscounted): the z's are too wide.
        2x too small (z 1.41x too wide, mean z^2 = 2): only the dispersion test sees it on a 64 x 64
        image; 4x too small: the dispersion test and the per-pixel test both fail."""
        mu = smooth_image_of(64, 64)
        for seed in range(5):
            ref_rgb, ref_xyz, var_xyz = synthetic_reference(seed, mu, REL_SD, SPP_NULL)
            ok = by_name(compare_image(mu, ref_rgb, ref_xyz, var_xyz, SPP_NULL))
            assert ok["dispersion"].passed and ok["dispersion"].estimate == pytest.approx(1.0, abs=0.1)
            half = by_name(compare_image(mu, ref_rgb, ref_xyz, var_xyz / 2.0, SPP_NULL))
            assert not half["dispersion"].passed and half["dispersion"].estimate == pytest.approx(2.0, abs=0.15)
            assert half["per_pixel"].passed and half["mean_bias"].passed and half["mean_bias_lit"].passed
            quarter = by_name(compare_image(mu, ref_rgb, ref_xyz, var_xyz / 4.0, SPP_NULL))
            assert not quarter["dispersion"].passed and not quarter["per_pixel"].passed

    def test_checkerboard_error_that_cancels_in_the_mean(self):
        """lightlab's image off by +-2 % on a pixel checkerboard (2.1 standard errors per channel):
        the mean cancels (mean_bias passes), few channels pass |z| > z_crit (per-pixel passes), the
        spread of z (Q / dof ~ 5.5) fails the dispersion test."""
        mu = smooth_image_of(64, 64)
        rows, cols = np.indices(mu.shape[:2])
        sign = np.where((rows + cols) % 2 == 0, 1.0, -1.0)[..., None]
        for seed in range(5):
            c = compare_image(mu * (1.0 + 0.02 * sign), *synthetic_reference(seed, mu, REL_SD, SPP_NULL), SPP_NULL)
            t = by_name(c)
            assert t["per_pixel"].passed and t["mean_bias"].passed and t["mean_bias_lit"].passed
            assert not t["dispersion"].passed and t["dispersion"].estimate > 4.0
            assert c.failed_tests == ("dispersion",)

    def test_false_alarm_rate_on_null_data(self):
        """200 independent references of the true image (16 x 16, and the split image): at most 6
        failures (see MAX_NULL_FAILURES); and the weighted bias b / se computed from the definition
        is N(0, 1) over the trials (mean within 5 / sqrt(600), sd within 5 / sqrt(1200) of 1),
        which is what the test's level rests on."""
        assert binomial_tail(MAX_NULL_FAILURES + 1, N_NULL_TRIALS, FAMILY_SIGNIFICANCE) < 0.005
        mu = smooth_image()
        split, rel = split_image()
        failures = 0
        ratios = []
        for seed in range(N_NULL_TRIALS):
            ref = synthetic_reference(10_000 + seed, mu, REL_SD, SPP_NULL)
            failures += not compare_image(mu, *ref, SPP_NULL).passed
            failures += not compare_image(split, *reference_with_rel_sd(20_000 + seed, split, rel, SPP_NULL),
                                          SPP_NULL).passed
            ratios += [b / se for b, se in (weighted_bias(mu, ref[1], ref[2], SPP_NULL, k) for k in range(3))]
        assert failures <= 2 * MAX_NULL_FAILURES, f"{failures}/{2 * N_NULL_TRIALS} null failures"
        r = np.array(ratios)
        assert abs(float(r.mean())) < 5.0 / math.sqrt(r.size)
        assert abs(float(r.std()) - 1.0) < 5.0 / math.sqrt(2.0 * r.size)

    def test_summary_names_the_failed_test(self):
        mu = smooth_image()
        ref = synthetic_reference(0, mu, REL_SD, SPP_NULL)
        bad = compare_image(mu * 1.01, *ref, SPP_NULL)
        assert bad.summary().startswith("FAIL [failed: ") and "mean_bias" in bad.failed_tests
        assert f"FAIL [failed: {', '.join(bad.failed_tests)}]" in bad.summary()
        good = compare_image(mu, *ref, SPP_NULL)
        assert good.summary().startswith("PASS:") and good.failed_tests == ()
        d = bad.to_dict()
        assert [t["passed"] for t in d["tests"]] == [t.passed for t in bad.tests]
        import json

        assert json.loads(json.dumps(d))["tests"][1]["name"] == "mean_bias"


class TestDetectableBias:
    def test_formulas_on_a_flat_reference(self):
        """Flat reference: u = mu / sd the same everywhere. mean_bias: margin + z(a3/2) / (u sqrt(P))
        with P pixels per channel; per_pixel: z_crit / u; dispersion: sqrt((Q_crit - n) / (n u^2))."""
        h, w, spp = 16, 16, 1024
        mu = np.full((h, w, 3), 0.5)
        var = np.full((h, w, 3), 0.01)
        d = compare.detectable_bias(mu, var, spp)
        u = 0.5 / math.sqrt(0.01 / spp)
        a = sidak(FAMILY_SIGNIFICANCE, N_FAMILY)
        a3 = sidak(a, 3)
        p = h * w
        assert d["mean_bias"] == pytest.approx(BIAS_MARGIN + NormalDist().inv_cdf(1 - a3 / 2) / (u * math.sqrt(p)),
                                               rel=1e-9)
        assert d["mean_bias_lit"] == pytest.approx(d["mean_bias"], rel=1e-12)  # every pixel is lit
        zpp = NormalDist().inv_cdf(1 - per_pixel_alpha(FAMILY_SIGNIFICANCE, 3 * p) / 2)
        assert d["per_pixel"] == pytest.approx(zpp / u, rel=1e-9)
        m = p - 1
        v = 2.0 / (9.0 * m)
        q_crit = 1.5 * m * (1 - v + NormalDist().inv_cdf(1 - a3) * math.sqrt(v)) ** 3
        assert d["dispersion"] == pytest.approx(math.sqrt((q_crit - m) / (p * u * u)), rel=1e-9)
        assert d["image"] == min(d["per_pixel"], d["mean_bias"], d["mean_bias_lit"])

    def test_dispersion_sensitivity_predicts_the_checkerboard_verdict(self):
        """A zero-mean +-b checkerboard with b 1.5x the predicted dispersion threshold fails; half of
        it passes (64 x 64: the threshold is ~1.5 % here)."""
        mu = smooth_image_of(64, 64)
        ref_xyz = rgb_to_xyz(mu)
        b = compare.detectable_bias(ref_xyz, (REL_SD * ref_xyz) ** 2, SPP_NULL)["dispersion"]
        assert 0.005 < b < 0.03
        rows, cols = np.indices(mu.shape[:2])
        sign = np.where((rows + cols) % 2 == 0, 1.0, -1.0)[..., None]
        for seed in range(5):
            ref = synthetic_reference(seed, mu, REL_SD, SPP_NULL)
            assert not by_name(compare_image(mu * (1 + 1.5 * b * sign), *ref, SPP_NULL))["dispersion"].passed
            assert by_name(compare_image(mu * (1 + 0.5 * b * sign), *ref, SPP_NULL))["dispersion"].passed

    def test_predicts_the_verdict(self):
        """A uniform bias 3 standard errors beyond the predicted mean-bias threshold (99.9 % power)
        fails every seed; a bias of half the margin passes."""
        mu = smooth_image()
        ref_xyz = rgb_to_xyz(mu)
        var = (REL_SD * ref_xyz) ** 2
        b = compare.detectable_bias(ref_xyz, var, SPP_NULL)["mean_bias"]
        assert 0.001 < b < 0.01  # a 1 % bias is detectable here
        for seed in range(10):
            ref = synthetic_reference(seed, mu, REL_SD, SPP_NULL)
            se = (b - BIAS_MARGIN) / NormalDist().inv_cdf(1 - sidak(sidak(FAMILY_SIGNIFICANCE, N_FAMILY), 3) / 2)
            assert not by_name(compare_image(mu * (1 + b + 3 * se), *ref, SPP_NULL))["mean_bias"].passed
            assert by_name(compare_image(mu * (1 + 0.5 * BIAS_MARGIN), *ref, SPP_NULL))["mean_bias"].passed

    def test_black_reference(self):
        d = compare.detectable_bias(np.zeros((4, 4, 3)), np.zeros((4, 4, 3)), 64)
        assert all(v == math.inf for v in d.values())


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
        assert rel_l2(z + 1e-3, z) == 1.7976931348623157e308  # capped at the largest float: no inf in results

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


class TestAggregateEdgeCases:
    def test_black_image_is_vacuous_and_json_finite(self):
        """No lit, no noisy pixel-channel: the aggregate tests pass vacuously with finite numbers
        (strict JSON has no Infinity)."""
        import json

        black = np.zeros((4, 4, 3))
        c = compare_image(black, black, black, black, 64)
        assert c.passed
        text = json.dumps(c.to_dict(), allow_nan=False)
        assert all(t["count"] == 0 for t in json.loads(text)["tests"][1:])
