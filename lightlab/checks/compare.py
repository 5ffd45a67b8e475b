"""
Comparison against a reference
==============================

Statistics that respect Monte Carlo noise, following Mitsuba 3's own render tests
(``src/render/tests/test_renders.py``): a per-pixel z-test of lightlab's image against the
reference's mean with the reference's per-sample variance, Sidak-corrected over the pixel-channel
count, passing when the fraction of rejected pixel-channels stays within what the test allows;
and, since that test has almost no power against a bias smaller than each pixel's noise, three
aggregate tests over the whole image.

For every pixel-channel i (in CIE XYZ: Mitsuba records second moments there), with x lightlab's
(deterministic) value and mu, var the reference's (noisy) mean and per-sample variance:

    z_i = (x_i - mu_i) / sd_i  (signed),   sd_i = sqrt(max(var_i, floor_i) / spp),

with the variance floor ``floor = (TAU |mu|)^2 + (ABS_FLOOR max|mu|)^2`` where the Monte Carlo
variance is ~0: TAU = 1e-3 per sample stands for Mitsuba's float32 arithmetic (with 32k samples a
systematic difference of 1e-3 relative gives z ~ 5.6); ABS_FLOOR = 1e-2 of the image's largest
value is Mitsuba's own absolute floor (its render tests floor the per-sample variance at 1e-4 for
images of order 1), so near-black pixels are judged on the image's scale. Only the reference is
noisy: under the null hypothesis (lightlab = the reference's expectation) z_i is N(0, 1) where the
reference's own variance is used, and narrower where the floor is (a conservative z), and the
pixels are independent (Mitsuba's box filter gives every sample to one pixel; the X, Y, Z of one
pixel come from the same paths and are nearly perfectly correlated, so the aggregate tests below
are run per channel and never pool X, Y and Z).

The tests (:data:`TESTS`; each at level ``a = sidak_alpha(SIGNIFICANCE, 4)``, so the family-wise
level is SIGNIFICANCE = 0.01; within an aggregate test the three channels are Sidak-corrected
again, ``a3 = sidak_alpha(a, 3)``; Sidak is exact for independent tests and conservative for the
positively dependent ones here). The image passes only when every test passes.

``per_pixel`` (Mitsuba's rule)
    A pixel-channel is rejected when ``|z| > z_critical(sidak_alpha(a, N))`` (N pixel-channels);
    the test passes when at most ``1 - MIN_PASS_FRACTION`` = 0.25 % of them are rejected.
    Power against a uniform relative bias b: channel i is rejected once b u_i > z_crit, with
    ``u_i = |mu_i| / sd_i`` its signal-to-noise ratio, so the test needs more than ``allowed``
    channels beyond it: ``b_min = z_crit / u_(allowed+1)`` (the (allowed+1)-th largest u).

``mean_bias`` (inverse-variance-weighted relative bias, per channel)
    With r_i = (x_i - mu_i) / x_i the relative difference (relative to lightlab's value, which is
    not noisy) and its standard error 1/u_i (u_i = |x_i| / sd_i), the weighted mean and its
    standard error are

        b = sum(u_i^2 r_i) / sum(u_i^2) = sum(u_i z_i) / sum(u_i^2),   se = 1 / sqrt(sum(u_i^2)),

    so ``b / se = sum(u_i z_i) / sqrt(sum(u_i^2))`` is N(0, 1) under the null (at most that wide
    where floors act). This is the most powerful test of a uniform relative bias (Neyman-Pearson
    for a shift with known variances); the unweighted ``sum(z_i) / sqrt(N)`` reaches only
    ``b sum(u_i) / sqrt(N) <= b sqrt(sum(u_i^2))`` (Cauchy-Schwarz). The weights come from
    lightlab's deterministic image, so they do not correlate with the reference's noise. The test
    rejects when ``(|b| - BIAS_MARGIN) / se > z_critical(a3)`` in any channel: BIAS_MARGIN = 1e-3
    is the systematic relative difference the comparison accepts (the order of TAU; measured on
    the shipped scenes: |b| <= 1.6e-4, or within 1 se, except spectral_blackbody's Y image-wide,
    -4.9e-4 +- 0.4e-4 (X: -0.7e-4 +- 0.7e-4), a real systematic difference of the spectral path, not
    noise and not the floor; and the floors make se as small as 6e-6 (lambert_sphere), where
    float32 effects of 1e-5 would otherwise be "significant"). Smallest detected uniform bias:
    ``b_min = BIAS_MARGIN + z_critical(a3) se`` (50 % power; + 1.64 se for 95 %).

``mean_bias_lit`` (the same over the lit part)
    The same statistic over the pixel-channels where lightlab's value exceeds ``LIT_FRACTION``
    (10 %) of that channel's peak (chosen on lightlab's image, which is independent of the
    reference's noise, so the null distribution is unchanged): a bias confined to the lit part
    is not diluted by the dark pixels' weights. ``b_min`` as above with that subset's se.

``dispersion`` (chi-square of the z's about a fitted uniform bias, per channel)
    Over the n pixel-channels where the reference's own variance exceeds the floor (there z is
    N(0, 1)), the residual sum of squares after fitting one uniform relative bias (the weighted
    least-squares fit of z_i = b u_i),

        Q = sum(z_i^2) - (sum(u_i z_i))^2 / sum(u_i^2),

    is chi-square with n - 1 degrees of freedom under the null. A uniform bias is fitted out (it is
    the mean-bias tests' business, with their margin), so this test sees what cancels in the mean
    or is not uniform: a reference variance that is too small (4x too small gives Q/(n-1) = 4), a
    structured error (a +-2 % checkerboard), a bias confined to part of the image. The statistic
    is the Wilson-Hilferty normal deviate of ``Q / (1 + DISPERSION_MARGIN)`` with m = n - 1,

        w = ((Q / (k m))^(1/3) - (1 - 2 / (9 m))) / sqrt(2 / (9 m)),   k = 1 + DISPERSION_MARGIN,

    one-sided (floors only make z narrower), rejecting when ``w > -NormalDist().inv_cdf(a3)``.
    DISPERSION_MARGIN = 0.5 tolerates lightlab's own deterministic error at silhouettes (there it
    integrates the pixel footprint on a midpoint grid whose error is up to ~1/(2n) of the jump):
    measured mean(z^2) = 1.18 .. 1.33 on edge pixel-channels of the shipped point-light scenes and
    0.98 .. 1.04 elsewhere. It is blind to a uniform bias by construction; its sensitivity is the
    smallest amplitude b of a zero-mean +-b relative pattern (a checkerboard) it detects:
    Q grows by about b^2 sum(u_i^2), so ``b_min = sqrt((Q_crit - m) / sum(u_i^2))`` with
    ``Q_crit = k m (1 - 2/(9m) + w_crit sqrt(2/(9m)))^3``.

The aggregate tests use only the pixel-channels the per-pixel test accepts (|z| <= its z_crit):
the few outliers that Mitsuba's allowance tolerates stay the per-pixel test's business, and the
aggregate tests look for what it cannot see, sub-threshold deviations that add up. Under the
null this drops a fraction ~1e-6 of the channels. :func:`detectable_bias` gives each test's
``b_min`` for a reference (the "sensitivity" of a comparison).

Descriptive figures: relative L2 ``||x - mu|| / ||mu||``, maximum relative error
``max |x - mu| / (|mu| + eps)``, relMSE ``mean((x - mu)^2 / (mu^2 + eps))`` with ``eps`` =
:data:`RELMSE_EPSILON` (1e-2, as tev and most papers use).

Deterministic quantities (probes under delta lights) compare with a relative tolerance
(:data:`DETERMINISTIC_RTOL`).

References: Mitsuba 3 render tests (per-pixel z-test, Sidak, 99.75 %); Z. Sidak, "Rectangular
confidence regions for the means of multivariate normal distributions", JASA 62 (1967);
E. B. Wilson and M. M. Hilferty, "The distribution of chi-square", PNAS 17 (1931).

- :class:`ImageComparison`, :class:`ImageTest`, :func:`compare_image`, :func:`detectable_bias`;
  :class:`ProbeComparison`, :func:`compare_probe` (colours go to CIE XYZ by
  :func:`lightlab.physics.colour.rgb_to_xyz`, Mitsuba's matrix).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from lightlab.physics.colour import rgb_to_xyz
from lightlab.physics.arrays import FLOAT64_MAX

__all__ = [
    "ImageComparison",
    "ImageTest",
    "compare_image",
    "detectable_bias",
    "ProbeComparison",
    "compare_probe",
    "rel_l2",
    "sidak_alpha",
    "z_critical",
    "relmse",
    "SIGNIFICANCE",
    "MIN_PASS_FRACTION",
    "TESTS",
    "BIAS_MARGIN",
    "LIT_FRACTION",
    "DISPERSION_MARGIN",
    "TAU",
    "RELMSE_EPSILON",
    "DETERMINISTIC_RTOL",
]

SIGNIFICANCE = 0.01
"""Family-wise significance level of an image comparison (all of :data:`TESTS` together)."""
TESTS = ("per_pixel", "mean_bias", "mean_bias_lit", "dispersion")
"""The tests of an image comparison, in the order of :attr:`ImageComparison.tests`; each runs at
``sidak_alpha(SIGNIFICANCE, len(TESTS))``."""
BIAS_MARGIN = 1e-3
"""Systematic relative bias the mean-bias tests accept (float32 and spectral-integration effects;
largest measured on the shipped scenes 4.9e-4, spectral_blackbody's Y)."""
LIT_FRACTION = 0.1
"""``mean_bias_lit`` uses the pixel-channels where lightlab's value exceeds this fraction of the
channel's peak."""
DISPERSION_MARGIN = 0.5
"""Excess of mean(z^2) over 1 the dispersion test accepts (lightlab's footprint quadrature at
silhouettes: measured mean(z^2) up to 1.33 on edge pixel-channels of the shipped scenes)."""
MIN_PASS_FRACTION = 0.9975
"""Fraction of pixel-channels that must pass (Mitsuba's render tests)."""
TAU = 1e-3
"""Relative per-sample standard-deviation floor (Mitsuba's float32 accumulation and geometry)."""
ABS_FLOOR = 1e-2
"""Per-sample standard-deviation floor relative to the image's largest value (Mitsuba's render
tests: variance floored at 1e-4 for images of order 1)."""
RELMSE_EPSILON = 1e-2
"""epsilon of relMSE."""
PROBE_FLOOR = 1e-12
"""Probe errors are relative to at least this fraction of the scene's largest probe value (only so
that a probe in the dark does not divide by zero)."""
DETERMINISTIC_RTOL = 1e-5
"""Relative tolerance for deterministic quantities (probes under delta lights): Mitsuba computes in
float32; measured agreement on the shipped scenes is below 3e-7."""


def _capped(v: float) -> float:
    """``v`` as a float, +-inf capped at +-:data:`FLOAT64_MAX` (NaN kept: a bug the results encoder refuses)."""
    f = float(v)
    return math.copysign(FLOAT64_MAX, f) if math.isinf(f) else f


def rel_l2(x: np.ndarray, ref: np.ndarray) -> float:
    """Relative L2 error ||x - ref|| / ||ref|| (0 when both are 0; against a zero reference, or
    beyond the float range, capped at the largest float 1.7976931348623157e308: lightlab writes no
    inf, :mod:`lightlab.results`).

    Examples
    --------
    >>> round(rel_l2(np.array([1.01, 2.02]), np.array([1.0, 2.0])), 12)
    0.01
    >>> rel_l2(np.array([1e-3]), np.array([0.0]))
    1.7976931348623157e+308
    """
    num = float(np.linalg.norm(np.asarray(x, float) - ref))
    den = float(np.linalg.norm(ref))
    return min(num / den, FLOAT64_MAX) if den > 0 else (0.0 if num == 0 else FLOAT64_MAX)


def relmse(x: np.ndarray, ref: np.ndarray, eps: float = RELMSE_EPSILON) -> float:
    """relMSE = mean((x - ref)^2 / (ref^2 + eps)).

    Examples
    --------
    >>> round(relmse(np.array([1.1]), np.array([1.0]), eps=0.0), 12)
    0.01
    """
    x = np.asarray(x, float)
    return float(np.mean((x - ref) ** 2 / (ref * ref + eps)))


@dataclass(frozen=True)
class ImageTest:
    """One test of an image comparison.

    Attributes
    ----------
    name
        One of :data:`TESTS`.
    statistic, threshold
        The test passes when ``statistic <= threshold`` (both finite; a test with no pixel-channel to
        use records 0 and passes) (per_pixel: rejected pixel-channels and the
        allowance; mean_bias*: the worst channel's ``(|b| - BIAS_MARGIN) / se`` and the two-sided
        critical z; dispersion: the worst channel's Wilson-Hilferty deviate and the one-sided one).
    passed
        The verdict.
    description
        One line for humans (the worst channel, its estimate and standard error).
    count
        Pixel-channels the test used.
    estimate
        per_pixel: largest |z|; mean_bias*: the worst channel's relative bias b (lightlab minus
        reference, relative to lightlab); dispersion: the worst channel's Q / (n - 1) (1 under the
        null).
    std_error
        mean_bias*: the standard error se of that b (0 for the other tests).
    """

    name: str
    statistic: float
    threshold: float
    passed: bool
    description: str
    count: int = 0
    estimate: float = 0.0
    std_error: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready fields (plain str, float, int, bool; +-inf capped at +-1.7976931348623157e308:
        the largest |z| of a zero-variance pixel-channel is unbounded)."""
        return {"name": self.name, "statistic": _capped(self.statistic), "threshold": _capped(self.threshold),
                "passed": bool(self.passed), "description": self.description, "count": int(self.count),
                "estimate": _capped(self.estimate), "std_error": _capped(self.std_error)}


@dataclass(frozen=True)
class ImageComparison:
    """Verdict and figures of an image comparison (all JSON-ready through :meth:`to_dict`).

    Attributes
    ----------
    passed
        Every test of :attr:`tests` passed.
    rejected, total, allowed
        Rejected pixel-channels, their count, and the most that may be rejected.
    alpha
        Per-pixel-channel significance after the Sidak correction (over the pixel-channels and
        the four tests).
    max_z
        Largest z.
    rel_l2, max_rel, relmse
        Descriptive figures (lightlab vs the reference mean, RGB).
    diff, z
        (H, W, 3) signed difference lightlab - reference (RGB) and signed z (XYZ).
    tests
        The :class:`ImageTest` of each of :data:`TESTS`, in that order.
    """

    passed: bool
    rejected: int
    total: int
    allowed: int
    alpha: float
    max_z: float
    rel_l2: float
    max_rel: float
    relmse: float
    spp: int
    diff: np.ndarray
    z: np.ndarray
    tests: tuple[ImageTest, ...] = ()

    def to_dict(self) -> dict:
        """JSON-ready fields without the images; ``tests`` as a list of :meth:`ImageTest.to_dict`.
        An infinite figure (``max_z`` of a zero-variance pixel-channel, ``rel_l2`` against a black
        reference) is capped at +-1.7976931348623157e308 (lightlab writes no inf,
        :mod:`lightlab.results`); the statistics themselves keep it."""
        d = {k: (_capped(v) if isinstance(v, (float, np.floating)) else v)
             for k, v in self.__dict__.items() if k not in ("diff", "z", "tests")}
        d["tests"] = [t.to_dict() for t in self.tests]
        return d

    @property
    def failed_tests(self) -> tuple[str, ...]:
        """Names of the tests that failed."""
        return tuple(t.name for t in self.tests if not t.passed)

    def summary(self) -> str:
        """One line for humans (names the failed tests)."""
        verdict = "PASS" if self.passed else "FAIL"
        failed = self.failed_tests
        why = f" [failed: {', '.join(failed)}]" if failed else ""
        return (f"{verdict}{why}: {self.rejected}/{self.total} pixel-channels rejected (allowed {self.allowed}, "
                f"alpha {self.alpha:.2e}, max z {self.max_z:.2f}); rel L2 {self.rel_l2:.2e}, "
                f"max rel {self.max_rel:.2e}, relMSE {self.relmse:.2e} ({self.spp} spp reference)")


_CHANNELS = "XYZ"


def _standard_errors(ref_xyz: np.ndarray, ref_var_xyz: np.ndarray, spp: int) -> tuple[np.ndarray, np.ndarray]:
    """Standard error of each reference pixel-channel's mean (floored) and where the reference's own
    variance is at least the floor (there z is N(0, 1) under the null)."""
    ref_xyz = np.asarray(ref_xyz, dtype=float)
    ref_var_xyz = np.asarray(ref_var_xyz, dtype=float)
    scale = float(np.max(np.abs(ref_xyz))) if ref_xyz.size else 0.0
    floor = (TAU * np.abs(ref_xyz)) ** 2 + (ABS_FLOOR * scale) ** 2
    return np.sqrt(np.maximum(ref_var_xyz, floor) / spp), (ref_var_xyz >= floor) & (ref_var_xyz > 0)


def _snr(value: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """u = |value| / sd (0 where sd is 0 or the value is 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sd > 0, np.abs(value) / np.where(sd > 0, sd, 1.0), 0.0)


def _lit(value: np.ndarray) -> np.ndarray:
    """Pixel-channels above LIT_FRACTION of their channel's peak."""
    peak = np.max(np.abs(value.reshape(-1, value.shape[-1])), axis=0) if value.size else np.zeros(value.shape[-1])
    return (np.abs(value) > LIT_FRACTION * peak) & (peak > 0)


def _bias_test(name: str, what: str, z: np.ndarray, u: np.ndarray, use: np.ndarray, a3: float) -> ImageTest:
    """Inverse-variance-weighted relative bias per channel (module docstring), the worst channel."""
    zc = z_critical(a3)
    worst = None
    count = 0
    for c in range(z.shape[-1]):
        m = use[..., c] & (u[..., c] > 0)
        uc, zz = u[..., c][m], z[..., c][m]
        count += int(uc.size)
        w2 = float(np.sum(uc * uc))
        if w2 == 0.0:
            continue
        se = 1.0 / math.sqrt(w2)
        b = float(np.sum(uc * zz)) * se * se
        t = (abs(b) - BIAS_MARGIN) / se
        if worst is None or t > worst[0]:
            worst = (t, b, se, c, int(uc.size))
    if worst is None:
        return ImageTest(name, 0.0, zc, True, f"{what}: no pixel-channel to test (passes vacuously)", 0, 0.0)
    t, b, se, c, n = worst
    passed = t <= zc
    return ImageTest(name, t, zc, passed,
                     f"{what}: relative bias {b:+.2e} +- {se:.1e} in {_CHANNELS[c]} over {n} pixel-channels "
                     f"({'within' if passed else 'beyond'} margin {BIAS_MARGIN:g} + {zc:.2f} se)", count, b, se)


def _wilson_hilferty(q: float, n: int) -> float:
    """Normal deviate of a chi-square value q with n degrees of freedom (Wilson & Hilferty 1931)."""
    v = 2.0 / (9.0 * n)
    return ((q / n) ** (1.0 / 3.0) - (1.0 - v)) / math.sqrt(v)


def _dispersion_test(z: np.ndarray, u: np.ndarray, use: np.ndarray, a3: float) -> ImageTest:
    """One-sided chi-square of the z's about a fitted uniform relative bias, per channel, with the
    DISPERSION_MARGIN; the worst channel (module docstring)."""
    wc = -NormalDist().inv_cdf(a3)
    k = 1.0 + DISPERSION_MARGIN
    worst = None
    count = 0
    for c in range(z.shape[-1]):
        m = use[..., c]
        zz, uu = z[..., c][m], u[..., c][m]
        n = int(zz.size)
        count += n
        if n < 2:
            continue
        w2 = float(np.sum(uu * uu))
        q = float(np.sum(zz * zz)) - (float(np.sum(uu * zz)) ** 2 / w2 if w2 > 0 else 0.0)
        dof = n - 1 if w2 > 0 else n
        w = _wilson_hilferty(max(q, 0.0) / k, dof)
        if worst is None or w > worst[0]:
            worst = (w, q / dof, c, n)
    what = "spread of z about a uniform bias (chi-square)"
    if worst is None:
        return ImageTest("dispersion", 0.0, wc, True,
                         f"{what}: no pixel-channel whose noise exceeds the floor (passes vacuously)", 0, 0.0)
    w, mean_sq, c, n = worst
    passed = w <= wc
    return ImageTest("dispersion", w, wc, passed,
                     f"{what}: Q/dof {mean_sq:.3f} in {_CHANNELS[c]} over {n} noise-dominated pixel-channels "
                     f"({'within' if passed else 'beyond'} {k:g} x chi-square, Wilson-Hilferty {w:.2f} vs {wc:.2f})",
                     count, mean_sq)


def compare_image(test_rgb: np.ndarray, ref_rgb: np.ndarray, ref_xyz: np.ndarray, ref_var_xyz: np.ndarray,
                  spp: int, significance: float = SIGNIFICANCE) -> ImageComparison:
    """Per-pixel z-test and aggregate tests (mean bias, lit mean bias, dispersion: see the module
    docstring) of a deterministic image against a Monte Carlo reference (mean and variance).

    Parameters
    ----------
    test_rgb
        (H, W, 3) lightlab's image, linear RGB.
    ref_rgb, ref_xyz, ref_var_xyz
        The reference's mean (RGB and XYZ) and per-sample variance (XYZ).
    spp
        Samples per pixel of the reference.
    significance
        Family-wise level of all the tests together.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> mu = np.full((16, 16, 3), 0.5); var = np.full((16, 16, 3), 0.01); n = 1024
    >>> noisy = mu + rng.normal(0.0, np.sqrt(0.01 / n), mu.shape)   # a reference drawn around mu
    >>> compare_image(mu, noisy, rgb_to_xyz(noisy), var, n).passed
    True
    >>> c = compare_image(mu * 1.01, noisy, rgb_to_xyz(noisy), var, n)  # 1 % brighter: 0.3 se per pixel
    >>> c.passed, c.rejected, c.failed_tests
    (False, 0, ('mean_bias', 'mean_bias_lit'))
    """
    test_rgb = np.asarray(test_rgb, dtype=float)
    ref_xyz = np.asarray(ref_xyz, dtype=float)
    test_xyz = rgb_to_xyz(test_rgb)
    sd, noisy = _standard_errors(ref_xyz, ref_var_xyz, spp)
    dz = test_xyz - ref_xyz
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, dz / np.where(sd > 0, sd, 1.0), np.where(dz == 0, 0.0, np.inf * np.sign(dz)))
    total = int(z.size)
    a = sidak_alpha(significance, len(TESTS))
    a3 = sidak_alpha(a, 3)
    alpha = sidak_alpha(a, total)
    z_crit = z_critical(alpha)
    accepted = np.abs(z) <= z_crit
    rejected = total - int(np.count_nonzero(accepted))
    allowed = int(math.floor((1.0 - MIN_PASS_FRACTION) * total))
    max_z = float(np.max(np.abs(z))) if z.size else 0.0
    per_pixel = ImageTest("per_pixel", float(rejected), float(allowed), rejected <= allowed,
                          f"per-pixel z-test: {rejected}/{total} pixel-channels beyond |z| {z_crit:.2f} "
                          f"(allowed {allowed}), max |z| {max_z:.2f}", total, max_z)
    u = _snr(test_xyz, sd)
    tests = (
        per_pixel,
        _bias_test("mean_bias", "mean bias", z, u, accepted, a3),
        _bias_test("mean_bias_lit", f"mean bias where lightlab > {LIT_FRACTION:g} of the peak", z, u,
                   accepted & _lit(test_xyz), a3),
        _dispersion_test(z, u, accepted & noisy, a3),
    )
    eps = 1e-2 * max(float(np.max(np.abs(ref_rgb))), 1e-300)
    diff = test_rgb - ref_rgb
    return ImageComparison(
        passed=all(t.passed for t in tests),
        rejected=rejected,
        total=total,
        allowed=allowed,
        alpha=float(alpha),
        max_z=max_z,
        rel_l2=rel_l2(test_rgb, ref_rgb),
        max_rel=float(np.max(np.abs(diff) / (np.abs(ref_rgb) + eps))),
        relmse=relmse(test_rgb, ref_rgb),
        spp=int(spp),
        diff=diff,
        z=z,
        tests=tests,
    )


def detectable_bias(ref_xyz: np.ndarray, ref_var_xyz: np.ndarray, spp: int,
                    significance: float = SIGNIFICANCE) -> dict[str, float]:
    """Sensitivity of :func:`compare_image` on this reference, at 50 % power (the analytic
    estimates of the module docstring, with the reference's mean standing for lightlab's image;
    the best channel of each test): the smallest uniform relative bias b (lightlab = (1 + b) x the
    expectation) that ``per_pixel``, ``mean_bias`` and ``mean_bias_lit`` detect, and ``image``, the
    smallest of those three; ``dispersion``: the smallest amplitude b of a zero-mean +-b relative
    pattern (a checkerboard, which cancels in the mean) the dispersion test detects (it is blind to
    a uniform bias, which it fits out). ``inf`` where a test has no pixel-channel to use.

    Examples
    --------
    >>> mu = np.full((16, 16, 3), 0.5); var = np.full((16, 16, 3), 0.01)
    >>> d = detectable_bias(mu, var, 1024)   # se 0.625 % per pixel-channel, 256 per channel
    >>> round(d["per_pixel"], 4), round(d["mean_bias"], 4), d["image"] == d["mean_bias"]
    (0.0291, 0.0023, True)
    """
    ref_xyz = np.asarray(ref_xyz, dtype=float)
    sd, noisy = _standard_errors(ref_xyz, ref_var_xyz, spp)
    u = _snr(ref_xyz, sd)
    total = int(u.size)
    a = sidak_alpha(significance, len(TESTS))
    a3 = sidak_alpha(a, 3)
    out: dict[str, float] = {}
    allowed = int(math.floor((1.0 - MIN_PASS_FRACTION) * total))
    top = np.sort(u.ravel())[::-1]
    k = top[allowed] if allowed < total else 0.0
    out["per_pixel"] = z_critical(sidak_alpha(a, total)) / float(k) if k > 0 else math.inf
    zc = z_critical(a3)
    for name, use in (("mean_bias", np.ones(u.shape, bool)), ("mean_bias_lit", _lit(ref_xyz))):
        w2 = [float(np.sum(u[..., c][use[..., c]] ** 2)) for c in range(u.shape[-1])]
        best = max(w2) if w2 else 0.0
        out[name] = BIAS_MARGIN + zc / math.sqrt(best) if best > 0 else math.inf
    wc = -NormalDist().inv_cdf(a3)
    best = math.inf
    for c in range(u.shape[-1]):
        uc = u[..., c][noisy[..., c]]
        m = int(uc.size) - 1
        w2 = float(np.sum(uc * uc))
        if m < 1 or w2 == 0.0:
            continue
        v = 2.0 / (9.0 * m)
        q_crit = (1.0 + DISPERSION_MARGIN) * m * (1.0 - v + wc * math.sqrt(v)) ** 3
        best = min(best, math.sqrt(max(q_crit - m, 0.0) / w2))
    out["image"] = min(out["per_pixel"], out["mean_bias"], out["mean_bias_lit"])
    out["dispersion"] = best
    return out


@dataclass(frozen=True)
class ProbeComparison:
    """Comparison of one probe quantity (E or L) against the reference."""

    name: str
    quantity: str
    test: list[float]
    reference: list[float]
    rel_error: float
    z: float | None
    passed: bool
    method: str
    ratio: float = 0.0
    """Error over what the test allows (|test - ref| / bound, or |z| / z_critical): <= 1 passes."""

    def to_dict(self) -> dict:
        """JSON-ready fields; an infinite ``ratio``, ``z`` or ``rel_error`` (a zero bound or standard
        error with a non-zero difference) capped at +-1.7976931348623157e308 (lightlab writes no inf,
        :mod:`lightlab.results`)."""
        d = dict(self.__dict__)
        for k in ("ratio", "z", "rel_error"):
            if d[k] is not None:
                d[k] = _capped(d[k])
        return d


def compare_probe(name: str, quantity: str, test: np.ndarray, ref: np.ndarray, ref_var_xyz: np.ndarray,
                  spp: int, deterministic: bool, n_tests: int = 1,
                  significance: float = SIGNIFICANCE, extra_rtol: float = 0.0,
                  scene_scale: float = 0.0) -> ProbeComparison:
    """Compare one probe value: a relative tolerance when deterministic, else a z-test in XYZ
    (Sidak-corrected over ``n_tests`` values). ``extra_rtol``: error the reference's own set-up is
    known to carry (e.g. a baked spot profile), added to the deterministic tolerance.
    ``scene_scale``: the largest value of this quantity over the scene's probes. A deterministic
    probe passes when ``|test - ref| <= DETERMINISTIC_RTOL |ref| + extra_rtol scene_scale``: the
    reference's own set-up error (a baked spot profile, relative to its peak) is an absolute slack
    on the scene's light level, while every probe keeps its own relative tolerance (a probe at
    1e-4 of the brightest is still judged to 1e-5 of itself).

    Examples
    --------
    >>> compare_probe("p", "E", np.array([1.0] * 3), np.array([1.000001] * 3), np.zeros(3), 16, True).passed
    True
    """
    test = np.asarray(test, float)
    ref = np.asarray(ref, float)
    own = float(np.max(np.abs(ref)))
    scale = max(own, PROBE_FLOOR * scene_scale, 1e-300)
    err = float(np.max(np.abs(test - ref)))
    rel = err / scale
    if deterministic:
        bound = DETERMINISTIC_RTOL * scale + extra_rtol * scene_scale
        method = f"relative tolerance {DETERMINISTIC_RTOL:g}" + (
            f" + {extra_rtol:.2g} of the scene's brightest probe" if extra_rtol else "")
        return ProbeComparison(name, quantity, test.tolist(), ref.tolist(), rel, None, err <= bound, method,
                               err / bound if bound > 0 else (0.0 if err == 0 else math.inf))
    tx, rx = rgb_to_xyz(test), rgb_to_xyz(ref)
    floor = (TAU * np.abs(rx)) ** 2 + (ABS_FLOOR * scale) ** 2
    sd = np.sqrt(np.maximum(ref_var_xyz, floor) / spp)
    dz = np.abs(tx - rx)
    z = float(np.max(np.where(sd > 0, dz / np.where(sd > 0, sd, 1.0), np.where(dz > 0, np.inf, 0.0))))
    alpha = sidak_alpha(significance, 3 * n_tests)
    p = math.erfc(z / math.sqrt(2.0))
    z_crit = z_critical(alpha)
    return ProbeComparison(name, quantity, test.tolist(), ref.tolist(), rel, z, p >= alpha,
                           f"z-test, alpha {alpha:.2e} (Sidak over {3 * n_tests})", z / z_crit)


def sidak_alpha(significance: float, n_tests: int) -> float:
    """Per-test level of a family of ``n_tests`` at family-wise ``significance`` (Sidak):
    ``1 - (1 - significance)^(1/n) = -expm1(log1p(-significance) / n)`` (precise for large n).

    Examples
    --------
    >>> round(sidak_alpha(0.01, 1), 12), sidak_alpha(0.01, 100) < 0.01 / 99
    (0.01, True)
    """
    return -math.expm1(math.log1p(-significance) / max(n_tests, 1))


def z_critical(alpha: float) -> float:
    """|z| with erfc(|z| / sqrt 2) = alpha: the two-sided threshold at per-test level alpha
    (``-NormalDist().inv_cdf(alpha / 2)``, precise for small alpha; inf for alpha 0).

    Examples
    --------
    >>> round(z_critical(0.05), 3), round(math.erfc(z_critical(1e-9) / math.sqrt(2.0)) / 1e-9, 9)
    (1.96, 1.0)
    """
    if alpha <= 0.0:
        return math.inf
    if alpha >= 1.0:
        return 0.0
    return -NormalDist().inv_cdf(0.5 * alpha)
