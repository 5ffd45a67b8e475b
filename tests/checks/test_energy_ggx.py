"""The energy engine on the microfacet BRDFs with their new options: GGX (both maskings) and the
Fresnel terms (:mod:`lightlab.checks.energy.engine`, lobe layout ``ggx`` and ``ring_varies``).

The references are computed here, independently of the code under test (which integrates in
half-vector coordinates around the normal, with the rings split where GGX's G1(wo) turns on):

- a double-exponential (tanh-sinh, Takahasi & Mori 1974) product rule in plain spherical
  coordinates of wo, (theta_o, phi_o), on panels graded geometrically (ratio 2) away from the
  mirror direction (:func:`ref_albedo`), of the BRDF written here from the literature
  (:func:`ref_f`): GGX D (Walter et al. 2007, eq. 33) and Smith Lambda (Heitz 2014),
  separable G1 G1 or height-correlated 1 / (1 + Lambda_i + Lambda_o); Beckmann D with Walter's
  rational G1 (whose switch is a panel end in theta_o); Fresnel in complex arithmetic (pbrt-v4's
  FrComplex) or Schlick's (1 - cos)^5;
- the closed form at alpha = 1, normal incidence: D = 1 / pi and G1(theta_o) = 2 cos / (1 + cos),
  so rho = int_0^{pi/4} 2 (2 cos^2 - 1) tan dtheta = 1 - ln 2 = 0.30685281944... (the value the
  issue reports for isotropic GGX with separable Smith masking; derived here, and the quadrature
  agrees). At normal incidence Lambda(wi) = 0, so the height-correlated G2 is G1(wo) too.

References: Heitz 2014, "Understanding the Masking-Shadowing Function in Microfacet-Based BRDFs";
Walter et al. 2007; Schlick 1994; Takahasi & Mori 1974.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightlab.checks.energy.check import albedo_normal_incidence
from lightlab.checks.energy.engine import analyse_brdf, closed_form_albedo, directional_albedo
from lightlab.physics.brdfs import make_brdf

ALBEDO_ATOL = 1e-7
"""The brief's accuracy of the engine: 1e-7 absolute (measured: <= 4e-13 against the reference
below for alpha 0.01 .. 1 at 0 .. 89 degrees, both maskings)."""

REF_SELF = 1e-11
"""The reference against itself with half the tanh-sinh step (``TestReference``): measured <= 2e-13;
1e-11 keeps it four orders below ALBEDO_ATOL, so a failure is the engine's."""

ESTIMATE_SLACK = 1e-12
"""The engine's error estimate must bound its actual error, up to rounding."""

FLOAT32_ATOL = 64 * float(np.finfo(np.float32).eps)
"""float32 quadrature against float64: 64 float32 ulps of an albedo <= 1 (the engine's float32
rounding floor)."""


# ---------------------------------------------------------------------------------------------
# The BRDF from the literature, in spherical coordinates
# ---------------------------------------------------------------------------------------------
def lam(c, alpha):
    """GGX Smith Lambda (Heitz 2014) from cos theta."""
    t2 = (1 - c * c) / (c * c)
    return (-1 + np.sqrt(1 + alpha**2 * t2)) / 2


def g1_walter(c, alpha):
    """Walter 2007's rational Smith G1 of Beckmann, a = 1 / (alpha tan theta)."""
    a = c / (alpha * np.sqrt(1 - c * c))
    return np.where(a >= 1.6, 1.0, (3.535 * a + 2.181 * a * a) / (1 + 2.276 * a + 2.577 * a * a))


def fresnel(c, mode, f0=None, eta=None, k=None):
    if mode == "none":
        return 1.0
    if mode == "schlick":
        return f0 + (1 - f0) * (1 - c) ** 5
    n = complex(eta, k)
    cos_t = np.sqrt(1 - (1 - c * c) / (n * n) + 0j)  # pbrt-v4's FrComplex, numpy's complex arithmetic
    r_par, r_perp = (n * c - cos_t) / (n * c + cos_t), (c - n * cos_t) / (c + n * cos_t)
    return (np.abs(r_par) ** 2 + np.abs(r_perp) ** 2) / 2


def ref_f(wi, wo, family, alpha, masking="separable", **fr):
    """f (kd = 0, ks = 1) of GGX or Beckmann with a Fresnel mode (one channel)."""
    s = wi + wo
    h = s / np.linalg.norm(s, axis=-1, keepdims=True)
    ch = h[..., 2]
    tan2 = (1 - ch * ch) / (ch * ch)
    ci, co = wi[..., 2], wo[..., 2]
    if family == "ggx":
        D = alpha**2 / (math.pi * ch**4 * (alpha**2 + tan2) ** 2)
        li, lo = lam(ci, alpha), lam(co, alpha)
        G = 1 / ((1 + li) * (1 + lo)) if masking == "separable" else 1 / (1 + li + lo)
    else:
        D = np.exp(-tan2 / alpha**2) / (math.pi * alpha**2 * ch**4)
        G = g1_walter(ci, alpha) * g1_walter(co, alpha)
    F = fresnel(np.sum(wi * h, axis=-1), fr.get("fresnel", "none"), fr.get("f0"), fr.get("eta"), fr.get("k"))
    return F * D * G / (4 * ci * co)


# ---------------------------------------------------------------------------------------------
# The reference quadrature: tanh-sinh on panels in (theta_o, phi_o)
# ---------------------------------------------------------------------------------------------
def de_rule(a, b, h):
    t = np.arange(-3.2, 3.2 + h / 2, h)
    u = 0.5 * math.pi * np.sinh(t)
    w = h * 0.5 * math.pi * np.cosh(t) / np.cosh(u) ** 2
    return a + (b - a) * (np.tanh(u) + 1) / 2, (b - a) / 2 * w


def de_panels(breaks, h):
    b = sorted(set(breaks))
    parts = [de_rule(lo, hi, h) for lo, hi in zip(b[:-1], b[1:]) if hi - lo > 1e-15]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def ref_albedo(theta_i, family, alpha, masking="separable", h=0.1, **fr):
    """rho(theta_i) = 2 int_0^pi int_0^{pi/2} f cos(theta_o) sin(theta_o) dtheta_o dphi_o (even in phi_o),
    the mirror direction at (theta_i, pi); panels at theta_i +- alpha 2^k and pi - alpha 2^k / sin(theta_i);
    Beckmann's G1 switch, tan theta_o = 1 / (1.6 alpha), is a theta panel end."""
    wi = np.array([math.sin(theta_i), 0.0, math.cos(theta_i)])
    steps = [alpha * 2.0**k for k in range(-2, 12)]
    tb = [0.0, math.pi / 2] + [theta_i + d for d in steps] + [theta_i - d for d in steps] + [theta_i]
    if family == "beckmann":
        tb.append(math.atan(1 / (1.6 * alpha)))
    th, wt = de_panels([t for t in tb if 0.0 <= t <= math.pi / 2], h)
    s = max(math.sin(theta_i), 1e-300)
    ph, wp = de_panels([0.0, math.pi] + [math.pi - d / s for d in steps if d / s < math.pi], h)
    T, P = np.meshgrid(th, ph, indexing="ij")
    wo = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1)
    with np.errstate(all="ignore"):
        f = ref_f(wi, wo, family, alpha, masking, **fr)
    g = np.where(np.isfinite(f) & (wo[..., 2] > 0), f * wo[..., 2] * np.sin(T), 0.0)
    return 2.0 * float(np.einsum("ij,i,j->", g, wt, wp))


ANGLES = (0.0, 30.0, 60.0, 80.0, 89.0)
GGX_ALPHAS = (1.0, 0.3, 0.1, 0.03, 0.01)


class TestReference:
    def test_converged(self):
        for alpha, deg in ((1.0, 0.0), (1.0, 89.0), (0.1, 60.0), (0.01, 0.0), (0.01, 89.0)):
            t = math.radians(deg)
            a, b = ref_albedo(t, "ggx", alpha, h=0.1), ref_albedo(t, "ggx", alpha, h=0.05)
            assert abs(a - b) <= REF_SELF, (alpha, deg, a - b)

    def test_one_minus_ln2(self):
        """alpha = 1, normal incidence: 1 - ln 2 (module docstring), for both maskings."""
        for masking in ("separable", "height-correlated"):
            assert abs(ref_albedo(0.0, "ggx", 1.0, masking) - (1 - math.log(2))) <= REF_SELF


class TestGGXAlbedo:
    @pytest.mark.parametrize("masking", ["separable", "height-correlated"])
    @pytest.mark.parametrize("alpha", GGX_ALPHAS)
    def test_against_the_reference(self, alpha, masking):
        theta = np.radians(ANGLES)
        rho, err = directional_albedo(make_brdf("ggx", alpha=alpha, masking=masking), theta)
        for t, r, e in zip(theta, rho, err):
            want = ref_albedo(float(t), "ggx", alpha, masking)
            assert abs(r - want) <= ALBEDO_ATOL, (alpha, masking, math.degrees(t), r - want)
            assert abs(r - want) <= e + ESTIMATE_SLACK, (alpha, masking, math.degrees(t), r - want, e)

    @pytest.mark.parametrize("masking", ["separable", "height-correlated"])
    def test_one_minus_ln2_at_alpha_one(self, masking):
        brdf = make_brdf("ggx", alpha=1.0, masking=masking)
        rho, _ = directional_albedo(brdf, 0.0)
        assert abs(rho - (1 - math.log(2))) <= 1e-14
        cf = closed_form_albedo(brdf, 0.0)
        assert cf is not None and abs(cf[0][1] - 0.30685281944005469) <= 1e-16 and "ln 2" in cf[1]
        assert closed_form_albedo(make_brdf("ggx", alpha=1.0, fresnel="schlick", f0=0.04), 0.0) is None

    def test_small_alpha_keeps_its_accuracy(self):
        """alpha = 1e-3 (a lobe 1.4e-3 rad wide and a tail to the horizon): every incidence within
        1e-7 of the reference, with the peak near 1 - its horizon loss."""
        theta = np.radians([0.0, 45.0, 85.0])
        rho, err = directional_albedo(make_brdf("ggx", alpha=1e-3), theta)
        for t, r in zip(theta, rho):
            assert abs(r - ref_albedo(float(t), "ggx", 1e-3, h=0.1)) <= ALBEDO_ATOL
        assert np.all(err < 1e-9)

    def test_energy_report_conserves_and_is_reciprocal(self):
        for masking in ("separable", "height-correlated"):
            r = analyse_brdf(make_brdf("ggx", alpha=0.3, masking=masking), [0, 30, 60, 89])
            assert r.verdict == "conserving" and r.reciprocity_relative <= 1e-14 and r.min_value >= 0

    def test_float32(self):
        b = make_brdf("ggx", alpha=0.1, masking="height-correlated")
        theta = np.radians([0.0, 60.0, 85.0])
        r32, _ = directional_albedo(b, theta, dtype=np.float32)
        r64, _ = directional_albedo(b, theta)
        assert r32.dtype == np.float32 and np.all(np.isfinite(r32))
        assert np.max(np.abs(r32 - r64)) <= FLOAT32_ATOL


class TestEnergyCheckTruth:
    """The scene energy check's own normal-incidence truth (a 1-D integral in check.py) against this
    file's 2-D reference; with a Fresnel term it claims none."""

    @pytest.mark.parametrize("alpha", [1.0, 0.3, 0.1, 0.01])
    def test_ggx_normal_incidence(self, alpha):
        for masking in ("separable", "height-correlated"):
            truth = albedo_normal_incidence(make_brdf("ggx", kd=0.1, ks=0.5, alpha=alpha, masking=masking))
            want = 0.1 + 0.5 * ref_albedo(0.0, "ggx", alpha)
            assert abs(float(truth[1]) - want) <= 1e-12

    def test_no_truth_with_a_fresnel_term(self):
        assert albedo_normal_incidence(make_brdf("beckmann", alpha=0.3, fresnel="schlick", f0=0.04)) is None
        assert albedo_normal_incidence(make_brdf("ggx", alpha=0.3, fresnel="conductor", eta=0.2, k=3.0)) is None
        assert albedo_normal_incidence(make_brdf("beckmann", alpha=0.3)) is not None


class TestFresnelAlbedo:
    def test_rgb_conductor_per_channel(self):
        eta, k = (0.143, 0.374, 1.442), (3.983, 2.385, 1.603)
        b = make_brdf("ggx", alpha=0.2, fresnel="conductor", eta=eta, k=k)
        theta = np.radians([0.0, 50.0, 85.0])
        rho, err = directional_albedo(b, theta)
        assert rho.shape == (3, 3)
        for i, t in enumerate(theta):
            for c in range(3):
                want = ref_albedo(float(t), "ggx", 0.2, fresnel="conductor", eta=eta[c], k=k[c])
                assert abs(rho[i, c] - want) <= ALBEDO_ATOL and abs(rho[i, c] - want) <= err[i, c] + ESTIMATE_SLACK

    @pytest.mark.parametrize("alpha", [0.3, 0.05])
    def test_beckmann_with_schlick(self, alpha):
        b = make_brdf("beckmann", alpha=alpha, fresnel="schlick", f0=0.04)
        theta = np.radians([0.0, 40.0, 80.0])
        rho, err = directional_albedo(b, theta)
        for t, r, e in zip(theta, rho, err):
            want = ref_albedo(float(t), "beckmann", alpha, fresnel="schlick", f0=0.04)
            assert abs(r - want) <= ALBEDO_ATOL and abs(r - want) <= e + ESTIMATE_SLACK, (alpha, t, r - want, e)
        # Beckmann's closed forms assume F = 1: none is claimed with a Fresnel term
        assert closed_form_albedo(b, 0.0) is None

    def test_fresnel_one_is_todays_beckmann(self):
        theta = np.radians([0.0, 30.0, 70.0])
        a, _ = directional_albedo(make_brdf("beckmann", alpha=0.2), theta)
        b, _ = directional_albedo(make_brdf("beckmann", alpha=0.2, fresnel="conductor", eta=0.0, k=1.0), theta)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)
