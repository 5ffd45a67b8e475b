"""Tests of :mod:`lightlab.checks.energy.engine`: directional albedo against independent references, the
maximum over incidence, hemispherical albedo, reciprocity, positivity, the report and the verdict.

The references are derived here, independently of the code under test (which integrates the
BRDF's lobe numerically in two dimensions, in polar coordinates around the lobe):

- closed forms (docstrings below give the derivations): modified Phong, Giesen's Blinn-Phong,
  Real-Time Rendering's (m+8)/(8 pi) at normal incidence, the oblique Blinn-Phong formula while
  the horizon does not cut the lobe, Beckmann's normalisation;
- one-dimensional semi-analytic integrals for the Phong and Blinn-Phong lobes at every incidence,
  grazing included (the azimuth integrated in closed form, :func:`ref_phong`, :func:`ref_blinn`),
  with the lobes written here from the literature;
- a brute-force product Gauss-Legendre rule in plain spherical coordinates of wo, (theta_o, phi_o),
  with panels around the lobe (:func:`ref_theta_phi`), for Beckmann (whose G1(wo) depends on the
  azimuth) and as a cross-check of the one-dimensional references.

References: Lafortune & Willems 1994; Giesen 2009; Akenine-Moller et al., Real-Time Rendering;
Walter et al. 2007; Giesen 2009; Lafortune & Willems 1994; Akenine-Moller et al., Real-Time Rendering.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from lightlab.physics.brdfs import make_brdf
from lightlab.physics.brdfs.user import load_brdf
from lightlab.checks.energy.engine import (
    DEFAULT_ANGLES_DEG,
    ENERGY_TOLERANCE,
    EnergyReport,
    albedo_maximum,
    analyse_brdf,
    closed_form_albedo,
    directional_albedo,
    hemispherical_albedo,
    positivity,
    reciprocity,
)
from lightlab.errors import LightlabError

FIXTURES = Path(__file__).resolve().parents[1] / "user_brdfs"

# ---------------------------------------------------------------------------------------------
# Tolerances
# ---------------------------------------------------------------------------------------------
ALBEDO_ATOL = 1e-7
"""The brief's accuracy: 1e-7 absolute for every built-in BRDF, exponent and angle."""

REF_ATOL = 1e-10
"""Accuracy of this file's references (each checked against a refinement of itself in
``TestReferences``); far below ALBEDO_ATOL, so a failure is the code's."""

ESTIMATE_SLACK = 1e-12
"""The code's error estimate must bound its actual error, up to rounding (sums of ~1e4 terms)."""

BRENT_DEG = 1e-3
"""Where a planted maximum must be found (degrees): Brent's method stops at a 1e-4 degree bracket."""

ANGLES = [0.0, 30.0, 60.0, 80.0, 89.0, 89.9]
EXPONENTS = [1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6]
ALPHAS = [1.0, 0.3, 0.1, 0.03, 0.01, 0.003, 0.001]


# ---------------------------------------------------------------------------------------------
# Quadrature helpers of this file
# ---------------------------------------------------------------------------------------------
def gauss(breaks, n):
    """Composite n-point Gauss-Legendre nodes and weights on sorted, distinct breaks."""
    x, w = leggauss(n)
    b = np.asarray(sorted(set(float(v) for v in breaks)))
    lo, hi = b[:-1, None], b[1:, None]
    return (lo + (hi - lo) * (x + 1) / 2).ravel(), ((hi - lo) * w / 2).ravel()


def graded(centre, lo, hi, ratio=1.5, smallest=1e-15):
    """Breaks graded geometrically towards ``centre`` from both sides, within [lo, hi]."""
    out = {lo, hi}
    if lo <= centre <= hi:
        out.add(centre)
        d = max(centre - lo, hi - centre)
        while d > smallest:
            out |= {c for c in (centre - d, centre + d) if lo < c < hi}
            d /= ratio
    return out


def azimuth_limit(a, theta_i):
    """phi0 with wo.z = cos a cos ti + sin a sin ti cos phi > 0 exactly for |phi| < phi0."""
    c, s = np.cos(a) * math.cos(theta_i), np.sin(a) * math.sin(theta_i)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s > 0, -c / np.where(s > 0, s, 1.0), np.where(c > 0, -np.inf, np.inf))
    return np.arccos(np.clip(ratio, -1.0, 1.0))


def lobe_breaks(sigma, lo, hi):
    return {sigma * 1.25**k for k in range(-40, 40) if lo < sigma * 1.25**k < hi}


def ref_phong(C, m, theta_i, n=30):
    """Albedo of C max(r.wo, 0)^m, with the azimuth around the mirror direction r in closed form.

    wo = cos a r + sin a (cos phi e1 + sin phi e2) with e1 in the plane of incidence, so that
    wo.z = cos a cos ti + sin a sin ti cos phi (> 0 for |phi| < phi0(a)) and d omega = sin a da dphi:
    rho = C int_0^{pi/2} cos^m a sin a 2 (phi0 cos a cos ti + sin a sin ti sin phi0) da.
    Without a horizon cut (phi0 = pi) the cos phi term vanishes and rho = 2 pi C cos ti / (m + 2).
    cos^m a = exp(m log1p(-2 sin^2(a/2))) keeps full precision for m = 1e6.
    """
    a0 = math.pi / 2 - theta_i
    br = graded(a0, 0.0, math.pi / 2) | lobe_breaks(1 / math.sqrt(m), 0.0, math.pi / 2)
    br |= graded(math.pi / 2, 0.0, math.pi / 2)  # (pi/2 - a)^m: singular for non-integer m
    a, w = gauss(br, n)
    phi0 = azimuth_limit(a, theta_i)
    lobe = np.exp(m * np.log1p(-2 * np.sin(a / 2) ** 2))
    inner = 2 * (phi0 * np.cos(a) * math.cos(theta_i) + np.sin(a) * math.sin(theta_i) * np.sin(phi0))
    return C * float(np.sum(w * lobe * np.sin(a) * inner))


def ref_blinn(C, m, theta_i, n=30):
    """Albedo of C (n.h)^m, with the azimuth of the half vector in closed form.

    h = (sin th cos phi, sin th sin phi, cos th), th = a/2, wo = 2 (wi.h) h - wi,
    d omega_o = 4 (wi.h) sin th dth dphi = 2 (wi.h) sin(a/2) da dphi, wo.z = cos a cos ti +
    sin a sin ti cos phi. With wi.h = A1 + B1 cos phi (A1 = cos ti cos th, B1 = sin ti sin th) and
    wo.z = A2 + B2 cos phi (A2 = cos a cos ti, B2 = sin a sin ti):
    int_{-phi0}^{phi0} (A1 + B1 c)(A2 + B2 c) dphi
        = 2 [A1 A2 phi0 + (A1 B2 + A2 B1) sin phi0 + B1 B2 (phi0 / 2 + sin(2 phi0) / 4)].
    """
    a0, a_max = math.pi / 2 - theta_i, math.pi / 2 + theta_i
    br = graded(a0, 0.0, a_max) | graded(a_max, 0.0, a_max) | lobe_breaks(2 / math.sqrt(m), 0.0, a_max)
    a, w = gauss(br, n)
    th = a / 2
    phi0 = azimuth_limit(a, theta_i)
    A1, B1 = math.cos(theta_i) * np.cos(th), math.sin(theta_i) * np.sin(th)
    A2, B2 = np.cos(a) * math.cos(theta_i), np.sin(a) * math.sin(theta_i)
    inner = 2 * (A1 * A2 * phi0 + (A1 * B2 + A2 * B1) * np.sin(phi0) + B1 * B2 * (phi0 / 2 + np.sin(2 * phi0) / 4))
    lobe = np.exp(m * np.log1p(-2 * np.sin(th / 2) ** 2))
    return C * float(np.sum(w * lobe * 2 * np.sin(th) * inner))


def ref_theta_phi(f, theta_i, width, theta_breaks=(), n=16):
    """Brute force rho = int f(wi, wo) cos(theta_o) sin(theta_o) dtheta_o dphi_o.

    Plain spherical coordinates of wo; wi = (sin ti, 0, cos ti). The BRDFs are isotropic, so the
    integrand is even in phi_o: phi_o runs over [0, pi] and counts twice. Panels: theta_o graded
    around ti by the lobe's angular width, phi_o graded towards pi (the plane of incidence) at the
    scales width / sin(theta_i) and width cos(theta_i) / sin(theta_i) (near grazing a half-vector
    lobe is compressed across the plane of incidence by cos theta_i).
    """
    K = (0.25, 0.5, 1, 1.5, 2, 3, 4, 6, 8, 12, 16, 24, 32, 64)
    tb = {0.0, math.pi / 2, *theta_breaks} | {theta_i + s * k * width for k in K for s in (-1, 1)}
    tb = {t for t in tb if 0.0 <= t <= math.pi / 2}
    sin_i = max(math.sin(theta_i), 1e-300)
    pb = {0.0, math.pi} | {math.pi - k * width * sc / sin_i for k in K for sc in (1.0, max(math.cos(theta_i), 1e-3))}
    pb = {p for p in pb if 0.0 <= p <= math.pi}
    th, wt = gauss(tb, n)
    ph, wp = gauss(pb, n)
    T, P = np.meshgrid(th, ph, indexing="ij")
    wo = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1).reshape(-1, 3)
    wi = np.broadcast_to([math.sin(theta_i), 0.0, math.cos(theta_i)], wo.shape)
    vals = f(wi, wo).reshape(T.shape)
    return 2 * float(np.einsum("i,j,ij->", wt, wp, np.cos(T) * np.sin(T) * vals))


def norm_of(name, m):
    """The factor in front of the unnormalised lobe, from the literature (Lafortune & Willems 1994; Giesen 2009; Real-Time Rendering)."""
    return {
        "phong": 1.0,
        "modified-phong": (m + 2) / (2 * math.pi),  # Lafortune & Willems 1994
        "blinn-phong": 1.0,
        "normalized-blinn-phong": (m + 8) / (8 * math.pi),  # Real-Time Rendering
        "blinn-phong-exact": (m + 2) * (m + 4) / (8 * math.pi * (2 ** (-m / 2) + m)),  # Giesen 2009
    }[name]


def lobe_albedo(name, m, theta_i):
    """This file's reference albedo of the lobe (ks = 1) of a Phong-family or Blinn-family BRDF."""
    C = norm_of(name, m)
    return ref_phong(C, m, theta_i) if name in ("phong", "modified-phong") else ref_blinn(C, m, theta_i)


def rtr_closed_form(m):
    """Normal incidence, (m+8)/(8 pi) (n.h)^m: theta_h = theta_o / 2, so with u = cos(theta_o/2)
    int (n.h)^m cos(theta_o) d omega_o = 8 pi int_{1/sqrt 2}^1 (2 u^(m+3) - u^(m+1)) du
    = 8 pi (2^(-m/2) + m) / ((m+2)(m+4)), and rho = (m+8)(2^(-m/2)+m) / ((m+2)(m+4))."""
    return (m + 8) * (2 ** (-m / 2) + m) / ((m + 2) * (m + 4))


def blinn_oblique_closed_form(m, theta_i):
    """Giesen's Blinn-Phong at oblique incidence, while the horizon does not cut the lobe.

    The azimuthal mean of (wi.h) wo.z at fixed theta_h (see :func:`ref_blinn`) is
    cos th [cos^2 ti + sin^2 th (sin^2 ti - 2 cos^2 ti)]; with int_0^{pi/2} cos^(m+1) sin = 1/(m+2)
    and int cos^(m+1) sin^3 = 2/((m+2)(m+4)):
    rho = 8 pi C (m cos^2 ti + 2 sin^2 ti) / ((m+2)(m+4)) = (m cos^2 ti + 2 sin^2 ti) / (m + 2^(-m/2)).
    Valid while the lobe beyond theta_h = (pi/2 - ti)/2 (where the horizon starts) is negligible.
    """
    return (m * math.cos(theta_i) ** 2 + 2 * math.sin(theta_i) ** 2) / (m + 2 ** (-m / 2))


def blinn_cut_negligible(m, theta_i):
    return (m + 8) * math.cos((math.pi / 2 - theta_i) / 2) ** m < 1e-16


def phong_cut_negligible(m, theta_i):
    return theta_i == 0 or (m + 2) * math.sin(theta_i) ** m < 1e-16


def golden_max(fun, lo, hi, iters=100):
    g = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    for _ in range(iters):
        c, d = b - g * (b - a), a + g * (b - a)
        if fun(c) > fun(d):
            b = d
        else:
            a = c
    return (a + b) / 2


def beckmann_width(alpha):
    return 2 * alpha  # the lobe in wo: 2 theta_h, theta_h ~ alpha


def beckmann_switch(alpha):
    return math.atan(1 / (1.6 * alpha))  # Walter's G1 is 1 for tan(theta_o) < 1 / (1.6 alpha)


# ---------------------------------------------------------------------------------------------
# The references themselves
# ---------------------------------------------------------------------------------------------
class TestReferences:
    """This file's references against closed forms, each other and their own refinements."""

    @pytest.mark.parametrize("m", EXPONENTS)
    def test_one_dimensional_references_at_normal_incidence(self, m):
        assert abs(ref_phong(norm_of("modified-phong", m), m, 0.0) - 1.0) < REF_ATOL
        assert abs(ref_blinn(norm_of("blinn-phong-exact", m), m, 0.0) - 1.0) < REF_ATOL
        assert abs(ref_blinn(norm_of("normalized-blinn-phong", m), m, 0.0) - rtr_closed_form(m)) < REF_ATOL

    @pytest.mark.parametrize("deg", [30.0, 80.0, 89.9])
    def test_one_dimensional_references_converge(self, deg):
        t = math.radians(deg)
        for m in (0.5, 1.0, 100.0, 1e6):
            assert abs(ref_phong(1.0, m, t, 30) - ref_phong(1.0, m, t, 45)) < REF_ATOL / 10
            assert abs(ref_blinn(1.0, m, t, 30) - ref_blinn(1.0, m, t, 45)) < REF_ATOL / 10

    @pytest.mark.parametrize("name,m,deg", [("modified-phong", 10.0, 30.0), ("modified-phong", 100.0, 80.0),
                                            ("blinn-phong-exact", 10.0, 60.0), ("blinn-phong-exact", 100.0, 89.0)])
    def test_brute_force_agrees_with_one_dimensional(self, name, m, deg):
        t = math.radians(deg)
        b = make_brdf(name, exponent=m)
        width = 1 / math.sqrt(m) if name == "modified-phong" else 2 / math.sqrt(m)
        assert abs(ref_theta_phi(b.eval_grey, t, width) - lobe_albedo(name, m, t)) < REF_ATOL

    @pytest.mark.parametrize("alpha", [1.0, 0.01, 0.001])
    def test_beckmann_brute_force_converges(self, alpha):
        b = make_brdf("beckmann", alpha=alpha)
        for deg in (30.0, 89.9):
            t = math.radians(deg)
            args = (b.eval_grey, t, beckmann_width(alpha), (beckmann_switch(alpha),))
            assert abs(ref_theta_phi(*args, n=16) - ref_theta_phi(*args, n=24)) < REF_ATOL


# ---------------------------------------------------------------------------------------------
# Directional albedo
# ---------------------------------------------------------------------------------------------
class TestDirectionalAlbedo:
    @pytest.mark.parametrize("name", ["phong", "modified-phong", "blinn-phong", "normalized-blinn-phong",
                                      "blinn-phong-exact"])
    @pytest.mark.parametrize("m", EXPONENTS)
    def test_phong_and_blinn_families_against_semi_analytic(self, name, m):
        """Every exponent 1 .. 1e6 at every angle up to 89.9 degrees (horizon cut included)."""
        t = np.radians(ANGLES)
        rho, err = directional_albedo(make_brdf(name, exponent=m, kd=0.0), t)
        ref = np.array([lobe_albedo(name, m, x) for x in t])
        np.testing.assert_allclose(rho, ref, rtol=0, atol=ALBEDO_ATOL)
        assert np.all(np.abs(rho - ref) <= err + REF_ATOL + ESTIMATE_SLACK)

    @pytest.mark.parametrize("alpha", ALPHAS)
    def test_beckmann_against_brute_force(self, alpha):
        """Beckmann alpha 1 .. 1e-3 at 30, 80, 89 and 89.9 degrees (G1 switch and horizon)."""
        b = make_brdf("beckmann", alpha=alpha, kd=0.0)
        degs = [30.0, 80.0, 89.0, 89.9]
        rho, err = directional_albedo(b, np.radians(degs))
        for r, e, deg in zip(rho, err, degs):
            ref = ref_theta_phi(b.eval_grey, math.radians(deg), beckmann_width(alpha), (beckmann_switch(alpha),))
            assert abs(r - ref) < ALBEDO_ATOL, (alpha, deg, r, ref)
            assert abs(r - ref) <= e + REF_ATOL + ESTIMATE_SLACK

    @pytest.mark.parametrize("alpha", [0.1, 0.03, 0.01, 0.003, 0.001])
    def test_beckmann_closed_forms(self, alpha):
        """Normal incidence: G1(wi) = 1 and d omega_o = 4 cos(theta_h) d omega_h, so
        rho = int D cos(theta_h) G1(wo) d omega_h over theta_h < pi/4; G1(wo) < 1 only where D is
        below exp(-tan^2(theta_s/2)/alpha^2) < 1e-30, and int_0^T D cos d omega = 1 - exp(-tan^2 T
        / alpha^2): rho = 1 - exp(-1/alpha^2). Oblique, while neither the horizon nor the switch
        reaches the lobe: rho = int D (wi.h) d omega_h / cos ti = 1 (the projected microfacet area
        is the projected macro-surface area)."""
        b = make_brdf("beckmann", alpha=alpha, kd=0.0)
        ts = beckmann_switch(alpha)
        degs = [d for d in (0.0, 20.0, 45.0, 60.0, 75.0) if d == 0 or
                math.exp(-math.tan(min(ts - math.radians(d), math.pi / 2 - math.radians(d)) / 2) ** 2 / alpha**2) < 1e-30]
        rho, _ = directional_albedo(b, np.radians(degs))
        want = [(-math.expm1(-1 / alpha**2) if d == 0 else 1.0) for d in degs]
        np.testing.assert_allclose(rho, want, rtol=0, atol=ALBEDO_ATOL)

    @pytest.mark.parametrize("m", [1e3, 1e4, 1e5, 1e6])
    def test_oblique_closed_forms(self, m):
        """modified-phong -> cos(theta_i) and Giesen's Blinn-Phong -> (m cos^2 + 2 sin^2)/(m + 2^(-m/2))
        wherever the horizon does not cut the lobe; the semi-analytic references agree there, which
        verifies the oblique Blinn-Phong formula independently of its derivation."""
        for deg in (10.0, 30.0, 45.0, 60.0, 75.0, 85.0):
            t = math.radians(deg)
            if phong_cut_negligible(m, t):
                rho, _ = directional_albedo(make_brdf("modified-phong", exponent=m), t)
                assert abs(rho - math.cos(t)) < ALBEDO_ATOL
                assert abs(lobe_albedo("modified-phong", m, t) - math.cos(t)) < REF_ATOL
            if blinn_cut_negligible(m, t):
                rho, _ = directional_albedo(make_brdf("blinn-phong-exact", exponent=m), t)
                assert abs(rho - blinn_oblique_closed_form(m, t)) < ALBEDO_ATOL
                assert abs(lobe_albedo("blinn-phong-exact", m, t) - blinn_oblique_closed_form(m, t)) < REF_ATOL

    def test_oblique_blinn_formula_fails_where_the_horizon_cuts(self):
        """The formula is not the albedo once the horizon reaches the lobe (m = 10 at 60 deg)."""
        t = math.radians(60.0)
        assert not blinn_cut_negligible(10.0, t)
        assert abs(lobe_albedo("blinn-phong-exact", 10.0, t) - blinn_oblique_closed_form(10.0, t)) > 1e-3

    def test_stiff_cases(self):
        """m = 1e6 at 89.9 deg (the horizon cuts the lobe), alpha = 1e-3 at 89.9 deg."""
        t = math.radians(89.9)
        for name in ("modified-phong", "blinn-phong-exact", "normalized-blinn-phong"):
            rho, err = directional_albedo(make_brdf(name, exponent=1e6), t)
            assert abs(rho - lobe_albedo(name, 1e6, t)) < ALBEDO_ATOL
            assert err < ALBEDO_ATOL
        b = make_brdf("beckmann", alpha=1e-3)
        rho, err = directional_albedo(b, t)
        ref = ref_theta_phi(b.eval_grey, t, beckmann_width(1e-3), (beckmann_switch(1e-3),), n=20)
        assert abs(rho - ref) < ALBEDO_ATOL and err < ALBEDO_ATOL
        # modified Phong at grazing keeps more than cos(theta_i): the horizon cuts what tilts down
        assert lobe_albedo("modified-phong", 1e6, t) > math.cos(t) + 1e-6

    def test_normal_incidence_closed_forms(self):
        for m in EXPONENTS + [0.5, 8.7637]:
            rho, _ = directional_albedo(make_brdf("modified-phong", exponent=m), 0.0)
            assert abs(rho - 1.0) < ALBEDO_ATOL
            rho, _ = directional_albedo(make_brdf("blinn-phong-exact", exponent=m), 0.0)
            assert abs(rho - 1.0) < ALBEDO_ATOL
            rho, _ = directional_albedo(make_brdf("normalized-blinn-phong", exponent=m), 0.0)
            assert abs(rho - rtr_closed_form(m)) < ALBEDO_ATOL and rho > 1.0
            rho, _ = directional_albedo(make_brdf("phong", exponent=m), 0.0)
            assert abs(rho - 2 * math.pi / (m + 2)) < ALBEDO_ATOL  # int cos^m cos d omega

    def test_lambert_and_linearity_in_kd_ks(self):
        """rho = kd + ks rho_lobe per channel; Lambert is kd at every incidence below 90 deg."""
        t = np.radians([0.0, 45.0, 89.9])
        rho, _ = directional_albedo(make_brdf("lambert", kd=(0.2, 0.5, 0.8)), t)
        np.testing.assert_allclose(rho, np.tile([0.2, 0.5, 0.8], (3, 1)), rtol=0, atol=1e-15)
        kd, ks = np.array([0.1, 0.2, 0.0]), np.array([0.7, 0.3, 0.9])
        rgb, _ = directional_albedo(make_brdf("beckmann", alpha=0.3, kd=tuple(kd), ks=tuple(ks)), t)
        grey, _ = directional_albedo(make_brdf("beckmann", alpha=0.3, kd=0.0), t)
        np.testing.assert_allclose(rgb, kd + ks * grey[:, None], rtol=0, atol=1e-15)
        assert rgb.shape == (3, 3) and grey.shape == (3,)

    def test_shapes_and_horizon(self):
        b = make_brdf("modified-phong", exponent=10)
        rho, err = directional_albedo(b, 0.3)
        assert isinstance(rho, float) and isinstance(err, float)
        rho, err = directional_albedo(b, np.zeros((2, 4)))
        assert rho.shape == err.shape == (2, 4)
        assert directional_albedo(b, math.pi / 2) == (0.0, 0.0)  # f = 0 on the horizon

    @pytest.mark.parametrize("bad", [-0.1, math.radians(95.0), float("nan")])
    def test_bad_angles(self, bad):
        with pytest.raises(LightlabError, match=r"incidence angles must lie in \[0, 90\] degrees"):
            directional_albedo(make_brdf("lambert"), bad)

    def test_closed_form_albedo_data(self):
        cf, formula = closed_form_albedo(make_brdf("normalized-blinn-phong", exponent=8.0, kd=0.1), 0.0)
        np.testing.assert_allclose(cf, 0.1 + rtr_closed_form(8.0), rtol=1e-14)
        assert formula == "(m+8)(2^(-m/2)+m)/((m+2)(m+4))"
        assert closed_form_albedo(make_brdf("modified-phong", exponent=10.0), math.radians(80)) is None
        cf, _ = closed_form_albedo(make_brdf("blinn-phong-exact", exponent=1e6), math.radians(60))
        assert abs(cf[0] - blinn_oblique_closed_form(1e6, math.radians(60))) < 1e-15


# ---------------------------------------------------------------------------------------------
# User BRDFs through the generic (adaptive) quadrature
# ---------------------------------------------------------------------------------------------
def user(cls, **params):
    return load_brdf(f"{FIXTURES / 'brdf_lobes.py'}:{cls}", {k: str(v) for k, v in params.items()})


class TestGenericQuadrature:
    @pytest.mark.parametrize("name,params", [
        ("modified-phong", {"exponent": 1.0}), ("modified-phong", {"exponent": 1e4}),
        ("blinn-phong-exact", {"exponent": 10.0}), ("blinn-phong-exact", {"exponent": 1e6}),
        ("beckmann", {"alpha": 1e-3}), ("phong", {"exponent": 0.5}),
    ])
    def test_delegated_builtins(self, name, params):
        """The same BRDF behind the user protocol (RGB output, no hints) against this file's
        references: within 1e-7 and within its own error estimate."""
        b = user("BuiltinDelegate", name=name, kd="0.1,0.2,0.0", ks="0.5,0.3,0.9", **params)
        t = np.radians(ANGLES)
        rho, err = directional_albedo(b, t)
        if name == "beckmann":
            lobe = np.array([ref_theta_phi(make_brdf("beckmann", **params).eval_grey, x, beckmann_width(params["alpha"]),
                                           (beckmann_switch(params["alpha"]),)) for x in t])
        else:
            lobe = np.array([lobe_albedo(name, params["exponent"], x) for x in t])
        ref = np.array([0.1, 0.2, 0.0]) + np.array([0.5, 0.3, 0.9]) * lobe[:, None]
        assert rho.shape == (len(t), 3)
        assert np.all(np.abs(rho - ref) < ALBEDO_ATOL), np.abs(rho - ref).max()
        assert np.all(np.abs(rho - ref) <= err + REF_ATOL)

    def test_grey_output_and_hints(self):
        b = user("GreyDelegate", name="blinn-phong-exact", exponent=1e5)
        rho, _ = directional_albedo(b, np.radians([0.0, 60.0]))
        assert rho.shape == (2,)
        np.testing.assert_allclose(rho, [1.0, blinn_oblique_closed_form(1e5, math.radians(60))], rtol=0, atol=ALBEDO_ATOL)
        h = user("HintedPhong", exponent=1e5)  # lobe_axis, lobe_width, sample, pdf
        rho, _ = directional_albedo(h, np.radians([0.0, 45.0, 89.9]))
        want = [1.0, math.cos(math.radians(45)), lobe_albedo("modified-phong", 1e5, math.radians(89.9))]
        np.testing.assert_allclose(rho, want, rtol=0, atol=ALBEDO_ATOL)

    def test_rgb_user_brdf(self):
        b = user("RGBPhong")
        rho, _ = directional_albedo(b, 0.0)
        np.testing.assert_allclose(rho, [0.6, 0.6, 0.6], rtol=0, atol=ALBEDO_ATOL)  # kd + ks x 1


# ---------------------------------------------------------------------------------------------
# Maximum, hemispherical albedo
# ---------------------------------------------------------------------------------------------
class TestMaximumAndHemispherical:
    def test_rtr_maximum(self):
        """(m+8)(2^(-m/2)+m)/((m+2)(m+4)) peaks at about 1.0752 near m = 8.76 (this file's golden
        search of the closed form); the code's albedo there, and its maximum over incidence, agree."""
        m_star = golden_max(rtr_closed_form, 1.0, 40.0)
        assert 8.7 < m_star < 8.83 and abs(rtr_closed_form(m_star) - 1.0752) < 1e-4
        mx = albedo_maximum(make_brdf("normalized-blinn-phong", exponent=m_star))
        assert mx.theta_deg == 0.0
        assert abs(mx.value - rtr_closed_form(m_star)) < ALBEDO_ATOL

    def test_planted_grazing_gain_found_at_its_angle(self):
        b = user("GrazingGain")  # rho = 0.8 + 0.4 exp(-((theta - 85)/3)^2): 1.2 at 85 deg
        mx = albedo_maximum(b)
        assert abs(mx.theta_deg - 85.0) < BRENT_DEG
        assert abs(mx.value - 1.2) < ALBEDO_ATOL

    def test_maximum_between_sweep_angles(self):
        b = user("GrazingGain", peak_deg=37.3, gain=0.1)
        mx = albedo_maximum(b)
        assert abs(mx.theta_deg - 37.3) < BRENT_DEG and abs(mx.value - 0.9) < ALBEDO_ATOL

    def test_hemispherical_albedo(self):
        """Lambert: kd. GrazingGain: 2 int rho cos sin dtheta of its closed-form rho (this file's
        quadrature in theta). modified-phong m = 1: 2 int rho cos sin of the semi-analytic rho."""
        h, err = hemispherical_albedo(make_brdf("lambert", kd=(0.2, 0.5, 0.8)))
        np.testing.assert_allclose(h, [0.2, 0.5, 0.8], rtol=0, atol=1e-14)
        th, w = gauss(graded(math.radians(85.0), 0.0, math.pi / 2, ratio=2.0, smallest=1e-3), 20)
        g = user("GrazingGain")
        want = float(np.sum(w * 2 * np.cos(th) * np.sin(th) * g.impl.albedo(th)))
        h, err = hemispherical_albedo(g)
        assert abs(h[1] - want) < ALBEDO_ATOL and abs(h[1] - want) <= err[1] < 1e-5
        th, w = gauss(np.linspace(0.0, math.pi / 2, 9).tolist() + [math.pi / 2 - 1e-3, math.pi / 2 - 1e-5], 16)
        rho = np.array([lobe_albedo("modified-phong", 1.0, x) for x in th])
        h, err = hemispherical_albedo(make_brdf("modified-phong", exponent=1.0))
        assert abs(h[0] - float(np.sum(w * 2 * np.cos(th) * np.sin(th) * rho))) < 1e-8


# ---------------------------------------------------------------------------------------------
# Reciprocity and positivity
# ---------------------------------------------------------------------------------------------
class TestReciprocityPositivity:
    @pytest.mark.parametrize("name,params", [("phong", {"exponent": 1e6}), ("blinn-phong", {"exponent": 3.0}),
                                             ("beckmann", {"alpha": 1e-3}), ("lambert", {"kd": 0.3})])
    def test_builtins_reciprocal_and_positive(self, name, params):
        rec = reciprocity(make_brdf(name, **params))
        assert rec.relative <= 4 * np.finfo(float).eps
        assert rec.pairs > 65536
        assert positivity(make_brdf(name, **params)).min_value >= 0.0

    def test_non_reciprocal_caught(self):
        """kd/pi (1 + s (z_i - z_o)): |f_io - f_oi| = 2 s kd/pi d and the relative error
        2 s d / (1 + s d) for d = |z_i - z_o|, largest for the pair of largest d = 1 - 1/256 in
        the Fibonacci set (z = 1 - (k + 1/2)/256): theta 3.58 and 89.89 degrees."""
        rec = reciprocity(user("NonReciprocal", kd=0.5, skew=0.5))
        d = 1 - 1 / 256
        assert abs(rec.absolute - 2 * 0.5 * 0.5 / math.pi * d) < 1e-12
        assert abs(rec.relative - 2 * 0.5 * d / (1 + 0.5 * d)) < 1e-12
        ends = {math.degrees(math.acos(1 - 1 / 512)), math.degrees(math.acos(1 / 512))}
        assert {rec.at["theta_i_deg"], rec.at["theta_o_deg"]} == {round(x, 6) for x in ends}

    def test_negative_values_are_a_finding(self):
        """kd/pi (4 z_o - 1) is smallest at the lowest direction of the set, z = 1/512."""
        pos = positivity(user("NegativeDip", kd=0.5))
        assert abs(pos.min_value - 0.5 / math.pi * (4 / 512 - 1)) < 1e-12
        assert abs(pos.at["theta_o_deg"] - math.degrees(math.acos(1 / 512))) < 1e-6
        report = analyse_brdf(user("NegativeDip", kd=0.5), [0.0])
        assert report.min_value < 0 and report.verdict == "conserving"  # albedo 5 kd / 3 = 0.83


# ---------------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------------
KEYS = ["brdf", "params", "angles_deg", "albedo", "albedo_error_estimate", "max_albedo", "argmax_deg",
        "reciprocity_error", "min_value", "min_at", "verdict", "excess", "seconds", "hemispherical_albedo"]


class TestReport:
    def test_keys_values_and_json(self):
        r = analyse_brdf(make_brdf("blinn-phong-exact", exponent=1e6), [0, 30, 60, 89, 89.9])
        assert isinstance(r, EnergyReport)
        d = r.to_dict()
        assert list(d) == KEYS
        json.dumps(d)
        assert d["brdf"] == "blinn-phong-exact" and d["params"] == {"kd": 0.0, "ks": 1.0, "exponent": 1e6}
        assert d["angles_deg"] == [0.0, 30.0, 60.0, 89.0, 89.9]
        assert all(isinstance(x, float) for x in d["albedo"])  # achromatic: numbers
        assert abs(d["albedo"][0] - 1.0) < ALBEDO_ATOL
        assert d["verdict"] == "conserving" and d["argmax_deg"] == 0.0
        assert abs(d["excess"]) < ALBEDO_ATOL and r.tolerance == ENERGY_TOLERANCE
        assert set(d["min_at"]) == {"theta_i_deg", "phi_i_deg", "theta_o_deg", "phi_o_deg"}
        assert d["seconds"] > 0
        assert [c["angle_deg"] for c in r.checks] == [0.0, 30.0, 60.0]  # where closed forms apply
        assert max(c["difference"] for c in r.checks) < ALBEDO_ATOL
        assert "conserving" in r.to_text()

    def test_rgb_report(self):
        r = analyse_brdf(make_brdf("modified-phong", exponent=100, kd=(0.1, 0.2, 0.3), ks=(0.9, 0.5, 0.2)), [0.0])
        d = r.to_dict()
        assert len(d["albedo"][0]) == 3 and len(d["hemispherical_albedo"]) == 3
        np.testing.assert_allclose(d["albedo"][0], [1.0, 0.7, 0.5], rtol=0, atol=ALBEDO_ATOL)
        assert d["params"]["kd"] == [0.1, 0.2, 0.3]
        assert d["verdict"] == "conserving"

    def test_default_angles(self):
        assert len(DEFAULT_ANGLES_DEG) == 91 and DEFAULT_ANGLES_DEG[-1] == 89.9 and DEFAULT_ANGLES_DEG[:2] == (0.0, 1.0)

    @pytest.mark.parametrize("m,excess", [(8.0, 0.075), (1e6, 1.999996e-6)])
    def test_rtr_gains_energy(self, m, excess):
        """Even m = 1e6 gains energy, by (m+8)(2^(-m/2)+m)/((m+2)(m+4)) - 1 ~ 2/m, above 1e-7."""
        r = analyse_brdf(make_brdf("normalized-blinn-phong", exponent=m), [0.0, 45.0])
        assert r.verdict == "gains energy" and r.argmax_deg == 0.0
        assert abs(r.excess - (rtr_closed_form(m) - 1)) < ALBEDO_ATOL
        assert abs(r.excess - excess) < 1e-9
        assert "GAINS ENERGY" in r.to_text()

    def test_planted_gain_verdict(self):
        r = analyse_brdf(user("ScaledModifiedPhong", exponent=20, scale=1.05))
        assert r.verdict == "gains energy"
        assert r.argmax_deg == 0.0 and abs(r.excess - 0.05) < ALBEDO_ATOL
        assert r.brdf.endswith("brdf_lobes.py:ScaledModifiedPhong") and r.params == {"exponent": 20.0, "scale": 1.05}
        r = analyse_brdf(user("GrazingGain"), [0.0, 85.0])
        assert r.verdict == "gains energy" and abs(r.argmax_deg - 85.0) < BRENT_DEG
        assert abs(r.to_dict()["albedo"][1] - 1.2) < ALBEDO_ATOL

    def test_late_nan_reported_with_its_direction(self):
        b = load_brdf(f"{FIXTURES / 'brdf_broken.py'}:LateNaN", {})  # passes the load-time probe
        with pytest.raises(LightlabError) as exc:
            analyse_brdf(b, [0.0, 45.0])
        msg = str(exc.value)
        assert "\n" not in msg and "LateNaN: eval returned nan at wi = (theta 45 deg" in msg
