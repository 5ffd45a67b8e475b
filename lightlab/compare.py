"""
Comparison against a reference
==============================

Statistics that respect Monte Carlo noise, following Mitsuba 3's own render tests
(``src/render/tests/test_renders.py``): a per-pixel z-test of lightlab's image against the
reference's mean with the reference's per-sample variance, Sidak-corrected over the pixel-channel
count, passing when the fraction of rejected pixel-channels stays within what the test allows.

For every pixel-channel c (in CIE XYZ: Mitsuba records second moments there):

    z = (x - mu) / sqrt(max(var, floor) / spp)  (signed),   p = 2 (1 - Phi(|z|)),

with the variance floor ``floor = (TAU |mu|)^2 + (ABS_FLOOR max|mu|)^2`` where the Monte Carlo
variance is ~0: TAU = 1e-3 per sample stands for Mitsuba's float32 arithmetic (with 32k samples a
systematic difference of 1e-3 relative gives z ~ 5.6); ABS_FLOOR = 1e-2 of the image's largest
value is Mitsuba's own absolute floor (its render tests floor the per-sample variance at 1e-4 for
images of order 1), so near-black pixels are judged on the image's scale. A pixel-channel is rejected when
``p < alpha = 1 - (1 - significance)^(1/N)``; the image passes when at most
``1 - MIN_PASS_FRACTION`` = 0.25 % of them are rejected (Mitsuba's rule).

Descriptive figures: relative L2 ``||x - mu|| / ||mu||``, maximum relative error
``max |x - mu| / (|mu| + eps)``, relMSE ``mean((x - mu)^2 / (mu^2 + eps))`` with ``eps`` =
:data:`RELMSE_EPSILON` (1e-2, as tev and most papers use).

Deterministic quantities (probes under delta lights) compare with a relative tolerance
(:data:`DETERMINISTIC_RTOL`).

- :class:`ImageComparison`, :func:`compare_image`; :class:`ProbeComparison`, :func:`compare_probe`;
  :data:`SRGB_TO_XYZ`, :func:`rgb_to_xyz`, :func:`xyz_to_rgb`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SRGB_TO_XYZ",
    "rgb_to_xyz",
    "xyz_to_rgb",
    "ImageComparison",
    "compare_image",
    "ProbeComparison",
    "compare_probe",
    "rel_l2",
    "sidak_alpha",
    "z_critical",
    "relmse",
    "SIGNIFICANCE",
    "MIN_PASS_FRACTION",
    "TAU",
    "RELMSE_EPSILON",
    "DETERMINISTIC_RTOL",
]

SRGB_TO_XYZ = np.array([
    [0.412453, 0.357580, 0.180423],
    [0.212671, 0.715160, 0.072169],
    [0.019334, 0.119193, 0.950227],
])
"""Linear sRGB (Rec. 709 primaries, D65) to CIE XYZ, the matrix Mitsuba 3 uses (``mi.srgb_to_xyz``)."""

SIGNIFICANCE = 0.01
"""Family-wise significance level of the per-pixel z-test."""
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


def rgb_to_xyz(rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB (..., 3) to CIE XYZ (..., 3).

    Examples
    --------
    >>> rgb_to_xyz(np.array([1.0, 1.0, 1.0])).round(4).tolist()
    [0.9505, 1.0, 1.0888]
    """
    return np.asarray(rgb, dtype=float) @ SRGB_TO_XYZ.T


def xyz_to_rgb(xyz: np.ndarray) -> np.ndarray:
    """CIE XYZ (..., 3) to linear sRGB (..., 3): the inverse of :data:`SRGB_TO_XYZ` (Mitsuba's
    ``xyz_to_srgb`` to its 7 printed digits), so ``rgb_to_xyz(xyz_to_rgb(x))`` returns x.

    Examples
    --------
    >>> x = np.array([0.3, 0.2, 0.7])
    >>> bool(np.allclose(rgb_to_xyz(xyz_to_rgb(x)), x, rtol=1e-14, atol=0.0))
    True
    """
    return np.asarray(xyz, dtype=float) @ np.linalg.inv(SRGB_TO_XYZ).T


def _phi_upper(z: np.ndarray) -> np.ndarray:
    """2 (1 - Phi(z)) = erfc(z / sqrt 2), elementwise."""
    return np.vectorize(lambda v: math.erfc(v / math.sqrt(2.0)), otypes=[float])(z)


def rel_l2(x: np.ndarray, ref: np.ndarray) -> float:
    """Relative L2 error ||x - ref|| / ||ref|| (0 when both are 0).

    Examples
    --------
    >>> round(rel_l2(np.array([1.01, 2.02]), np.array([1.0, 2.0])), 12)
    0.01
    """
    num = float(np.linalg.norm(np.asarray(x, float) - ref))
    den = float(np.linalg.norm(ref))
    return num / den if den > 0 else (0.0 if num == 0 else math.inf)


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
class ImageComparison:
    """Verdict and figures of an image comparison (all JSON-ready through :meth:`to_dict`).

    Attributes
    ----------
    passed
        The z-test verdict.
    rejected, total, allowed
        Rejected pixel-channels, their count, and the most that may be rejected.
    alpha
        Per-pixel-channel significance after the Sidak correction.
    max_z
        Largest z.
    rel_l2, max_rel, relmse
        Descriptive figures (lightlab vs the reference mean, RGB).
    diff, z
        (H, W, 3) signed difference lightlab - reference (RGB) and signed z (XYZ).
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

    def to_dict(self) -> dict:
        """JSON-ready fields without the images."""
        return {k: v for k, v in self.__dict__.items() if k not in ("diff", "z")}

    def summary(self) -> str:
        """One line for humans."""
        verdict = "PASS" if self.passed else "FAIL"
        return (f"{verdict}: {self.rejected}/{self.total} pixel-channels rejected (allowed {self.allowed}, "
                f"alpha {self.alpha:.2e}, max z {self.max_z:.2f}); rel L2 {self.rel_l2:.2e}, "
                f"max rel {self.max_rel:.2e}, relMSE {self.relmse:.2e} ({self.spp} spp reference)")


def compare_image(test_rgb: np.ndarray, ref_rgb: np.ndarray, ref_xyz: np.ndarray, ref_var_xyz: np.ndarray,
                  spp: int, significance: float = SIGNIFICANCE) -> ImageComparison:
    """z-test of a deterministic image against a Monte Carlo reference (mean and variance).

    Parameters
    ----------
    test_rgb
        (H, W, 3) lightlab's image, linear RGB.
    ref_rgb, ref_xyz, ref_var_xyz
        The reference's mean (RGB and XYZ) and per-sample variance (XYZ).
    spp
        Samples per pixel of the reference.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> mu = np.full((16, 16, 3), 0.5); var = np.full((16, 16, 3), 0.01); n = 1024
    >>> noisy = mu + rng.normal(0.0, np.sqrt(0.01 / n), mu.shape)   # a reference drawn around mu
    >>> compare_image(mu, noisy, rgb_to_xyz(noisy), var, n).passed
    True
    >>> compare_image(mu * 1.01, noisy, rgb_to_xyz(noisy), var, n).passed  # 1 % brighter
    False
    """
    test_rgb = np.asarray(test_rgb, dtype=float)
    test_xyz = rgb_to_xyz(test_rgb)
    scale = float(np.max(np.abs(ref_xyz))) if ref_xyz.size else 0.0
    floor = (TAU * np.abs(ref_xyz)) ** 2 + (ABS_FLOOR * scale) ** 2
    var = np.maximum(ref_var_xyz, floor)
    sd = np.sqrt(var / spp)
    dz = test_xyz - ref_xyz
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, dz / np.where(sd > 0, sd, 1.0), np.where(dz == 0, 0.0, np.inf * np.sign(dz)))
    p = _phi_upper(np.abs(z))
    total = int(z.size)
    alpha = sidak_alpha(significance, total)
    rejected = int(np.count_nonzero(p < alpha))
    allowed = int(math.floor((1.0 - MIN_PASS_FRACTION) * total))
    eps = 1e-2 * max(float(np.max(np.abs(ref_rgb))), 1e-300)
    diff = test_rgb - ref_rgb
    return ImageComparison(
        passed=rejected <= allowed,
        rejected=rejected,
        total=total,
        allowed=allowed,
        alpha=float(alpha),
        max_z=float(np.max(np.abs(z))) if z.size else 0.0,
        rel_l2=rel_l2(test_rgb, ref_rgb),
        max_rel=float(np.max(np.abs(diff) / (np.abs(ref_rgb) + eps))),
        relmse=relmse(test_rgb, ref_rgb),
        spp=int(spp),
        diff=diff,
        z=z,
    )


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
        """JSON-ready fields."""
        return dict(self.__dict__)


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
    """Per-test level of a family of ``n_tests`` at family-wise ``significance`` (Sidak).

    Examples
    --------
    >>> round(sidak_alpha(0.01, 1), 12), sidak_alpha(0.01, 100) < 0.01 / 99
    (0.01, True)
    """
    return 1.0 - (1.0 - significance) ** (1.0 / max(n_tests, 1))


def z_critical(alpha: float) -> float:
    """|z| with erfc(|z| / sqrt 2) = alpha: the two-sided threshold at per-test level alpha (bisection).

    Examples
    --------
    >>> round(z_critical(0.05), 3)
    1.96
    """
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if math.erfc(mid / math.sqrt(2.0)) > alpha else (lo, mid)
    return 0.5 * (lo + hi)
