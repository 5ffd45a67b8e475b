"""Tests of :mod:`lightlab.physics.brdfs.ggx` (and the microfacet identities of Beckmann's D and G1).

Every expected value is derived here, independently of the code under test:

- the BRDF is re-implemented from the literature in spherical coordinates (:func:`ref_ggx`: tan of
  the polar angles, Lambda = (-1 + sqrt(1 + alpha^2 tan^2)) / 2, Heitz 2014; G2 separable
  or height-correlated; D = alpha^2 / (pi cos^4 (alpha^2 + tan^2)^2), Walter et
  al. 2007 eq. 33), not from the code's vector forms;
- Heitz 2014's identities of a microfacet distribution and its masking (the projected areas):
  the projected area of the microfacets is that of the surface, integral of D(m) (m.n) dm = 1, and
  the projected area seen from any direction o is that of the surface too,
  integral of G1(o, m) max(0, o.m) D(m) dm = o.n. They are integrated here by this file's own
  double-exponential (tanh-sinh) quadrature on panels graded to the lobe
  (:func:`de_panels`), with the azimuthal cut o.m = 0 in closed form.

References: E. Heitz, "Understanding the Masking-Shadowing Function in Microfacet-Based BRDFs",
JCGT 3(2), 2014; B. Walter et al., "Microfacet models for refraction through rough surfaces",
EGSR 2007; H. Takahasi & M. Mori, "Double exponential formulas for numerical integration", 1974.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightlab.physics.brdfs import make_brdf, parameter_kind, parameter_names
from lightlab.physics.brdfs.beckmann import beckmann_D, smith_g1_exact, smith_g1_walter
from lightlab.physics.brdfs.ggx import GGX, MASKINGS, ggx_D, smith_g1_ggx, smith_lambda_ggx

EPS = float(np.finfo(float).eps)
RNG_SEED = 20140616

RTOL_FORMULA = 1e-12
"""eval against the spherical-coordinate re-implementation: both sides are a few dozen float64
operations on the same angles (~1e-15 each); measured <= 1.8e-15 over the sweep below (alpha 1e-3 ..
3, both maskings, cosines down to 1e-6, near-mirror pairs); 1e-12 is the tolerance of the other
BRDF families' formula tests (tests/physics/test_brdfs.py)."""

IDENTITY_ATOL = 1e-10
"""The quadrature of Heitz's identities: tanh-sinh with step 1/16 on each panel (geometric panels of
the lobe width, the azimuthal cut and the horizon as panel ends) converges double-exponentially;
measured errors <= 7e-15 (alpha 1e-3 .. 1, every o); 1e-10 leaves four orders of margin and is
still far below what a wrong normalisation or masking would give (alpha-dependent, >= 1e-4 here)."""

WALTER_IDENTITY_RTOL = 4e-3
"""Walter's rational G1 is not the exact Smith masking of Beckmann (it differs by up to ~0.35 %,
Walter 2007; measured 0.30 % at its worst angle here): the projected-area identity holds to that."""


# ---------------------------------------------------------------------------------------------
# The reference formula, in spherical coordinates
# ---------------------------------------------------------------------------------------------
def sph(theta, phi):
    theta, phi = np.broadcast_arrays(np.asarray(theta, float), np.asarray(phi, float))
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


def lambda_ref(theta, alpha):
    """Heitz 2014: Lambda = (-1 + sqrt(1 + alpha^2 tan^2 theta)) / 2 (here with the
    cancellation-free rearrangement x / (2 (1 + sqrt(1 + x))) of the same number, x = alpha^2 tan^2)."""
    x = alpha**2 * np.tan(theta) ** 2
    return x / (2.0 * (1.0 + np.sqrt(1.0 + x)))


def ref_ggx(ti, pi_, to, po, alpha, masking="separable"):
    """f of GGX (F = 1, kd = 0, ks = 1) from the angles: theta_h of the half vector from its angles."""
    wi, wo = sph(ti, pi_), sph(to, po)
    h = wi + wo
    th = np.arctan2(np.hypot(h[..., 0], h[..., 1]), h[..., 2])
    D = alpha**2 / (math.pi * np.cos(th) ** 4 * (alpha**2 + np.tan(th) ** 2) ** 2)
    li, lo = lambda_ref(ti, alpha), lambda_ref(to, alpha)
    G = 1.0 / ((1.0 + li) * (1.0 + lo)) if masking == "separable" else 1.0 / (1.0 + li + lo)
    return D * G / (4.0 * np.cos(ti) * np.cos(to))


def random_hemisphere(rng, n):
    """Polar angles uniform in cos on (0, 1) (strictly above the horizon), azimuths uniform."""
    return np.arccos(rng.uniform(1e-6, 1.0, n)), rng.uniform(0.0, 2.0 * math.pi, n)


# ---------------------------------------------------------------------------------------------
# This file's quadrature: tanh-sinh on panels
# ---------------------------------------------------------------------------------------------
def de_rule(a, b, h=1.0 / 16.0, tmax=3.5):
    """Tanh-sinh nodes and weights on [a, b] (Takahasi & Mori 1974): x = tanh(pi/2 sinh t)."""
    t = np.arange(-tmax, tmax + h / 2, h)
    u = 0.5 * math.pi * np.sinh(t)
    x = np.tanh(u)
    w = h * 0.5 * math.pi * np.cosh(t) / np.cosh(u) ** 2
    return a + (b - a) * (x + 1.0) / 2.0, (b - a) / 2.0 * w


def de_panels(breaks, h=1.0 / 16.0):
    """Nodes and weights of tanh-sinh on every panel between sorted, distinct ``breaks``."""
    b = sorted(set(float(x) for x in breaks))
    parts = [de_rule(lo, hi, h) for lo, hi in zip(b[:-1], b[1:]) if hi - lo > 1e-15]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def theta_breaks(alpha, extra=()):
    """Polar panels [0, pi/2] graded geometrically to the lobe width alpha."""
    steps = [alpha * 2.0**k for k in range(-3, 60) if alpha * 2.0**k < math.pi / 2]
    return [0.0, math.pi / 2] + steps + [e for e in extra if 0.0 < e < math.pi / 2]


def D_of(family, alpha, theta):
    """The code's D of the family at polar angle theta of the microfacet normal."""
    c, s = np.cos(theta), np.sin(theta)
    if family == "ggx":
        return ggx_D(c * c, s * s, alpha)
    return beckmann_D((s / c) ** 2, c * c, alpha)


def projected_area(family, alpha):
    """Integral of D(m) (m.n) over the hemisphere: 2 pi int D cos sin dtheta."""
    th, w = de_panels(theta_breaks(alpha))
    return 2.0 * math.pi * np.sum(w * D_of(family, alpha, th) * np.cos(th) * np.sin(th))


def projected_area_from(family, alpha, theta_o):
    """Integral of max(0, o.m) D(m) dm for o at polar angle theta_o (azimuth 0).

    On the ring of normals at polar angle t, o.m = sin t sin to cos phi + cos t cos to is positive
    for |phi| < phi_c(t) = arccos(-cot t cot to) (the whole ring while t < pi/2 - to)."""
    st_o, ct_o = math.sin(theta_o), math.cos(theta_o)
    t_cut = math.pi / 2 - theta_o  # where the rings start crossing o.m = 0
    th, wt = de_panels(theta_breaks(alpha, [t_cut]))
    total = 0.0
    for t, w in zip(th, wt):
        if st_o == 0.0 or t <= t_cut:
            phi_c = math.pi
        else:
            phi_c = math.acos(max(-1.0, min(1.0, -ct_o * math.cos(t) / (st_o * math.sin(t)))))
        ph, wp = de_rule(0.0, phi_c)
        om = math.sin(t) * st_o * np.cos(ph) + math.cos(t) * ct_o
        ring = 2.0 * np.sum(wp * np.maximum(om, 0.0))  # the ring is symmetric in phi
        total += w * ring * float(D_of(family, alpha, np.array(t))) * math.sin(t)
    return total


ALPHAS = (1e-3, 1e-2, 0.1, 0.5, 1.0)
THETA_O = (0.0, 0.3, 0.8, 1.2, 1.5, 1.56)


class TestHeitzIdentities:
    @pytest.mark.parametrize("family", ["ggx", "beckmann"])
    @pytest.mark.parametrize("alpha", ALPHAS)
    def test_projected_area_of_the_microfacets_is_one(self, family, alpha):
        assert abs(projected_area(family, alpha) - 1.0) <= IDENTITY_ATOL

    @pytest.mark.parametrize("alpha", ALPHAS)
    def test_ggx_masking_conserves_the_projected_area(self, alpha):
        """G1(o) int max(0, o.m) D(m) dm = o.n for Smith's G1 of GGX (Heitz 2014, with Smith's
        G1(o, m) = chi+(o.m) G1(o)): the code's G1 and D together."""
        for to in THETA_O:
            got = float(smith_g1_ggx(np.array(math.cos(to)), alpha)) * projected_area_from("ggx", alpha, to)
            assert abs(got - math.cos(to)) <= IDENTITY_ATOL, (alpha, to, got)

    @pytest.mark.parametrize("alpha", ALPHAS)
    def test_beckmann_masking_conserves_the_projected_area(self, alpha):
        """The exact Smith G1 of Beckmann satisfies the identity; Walter's rational form (the one the
        BRDF and Mitsuba use) to within its documented approximation error."""
        for to in THETA_O:
            area = projected_area_from("beckmann", alpha, to)
            exact = float(smith_g1_exact(np.array(math.cos(to)), alpha)) * area
            walter = float(smith_g1_walter(np.array(math.cos(to)), alpha)) * area
            assert abs(exact - math.cos(to)) <= IDENTITY_ATOL, (alpha, to, exact)
            assert abs(walter - math.cos(to)) <= WALTER_IDENTITY_RTOL * math.cos(to) + IDENTITY_ATOL, (alpha, to)


class TestGGXFormula:
    @pytest.mark.parametrize("alpha", [1e-3, 0.05, 0.3, 1.0, 3.0])
    @pytest.mark.parametrize("masking", MASKINGS)
    def test_eval_against_the_spherical_reference(self, alpha, masking):
        rng = np.random.default_rng(RNG_SEED)
        ti, pi_ = random_hemisphere(rng, 4000)
        to, po = random_hemisphere(rng, 4000)
        # near-mirror pairs, where D is large and fast-varying for small alpha
        n = 1000
        tm, pm = random_hemisphere(rng, n)
        ti, pi_ = np.concatenate([ti, tm]), np.concatenate([pi_, pm])
        to = np.concatenate([to, np.clip(tm + rng.normal(0, alpha, n), 1e-6, math.pi / 2 - 1e-6)])
        po = np.concatenate([po, pm + math.pi + rng.normal(0, alpha, n)])
        got = make_brdf("ggx", alpha=alpha, masking=masking).eval(sph(ti, pi_), sph(to, po))
        want = ref_ggx(ti, pi_, to, po, alpha, masking)
        np.testing.assert_allclose(got, np.repeat(want[:, None], 3, axis=1), rtol=RTOL_FORMULA, atol=0)

    def test_kd_ks_and_peak(self):
        """f = kd / pi + ks lobe; at wi = wo = n the lobe is D(0) / 4 = 1 / (4 pi alpha^2) (G1 = 1)."""
        kd, ks, alpha = (0.1, 0.2, 0.3), (0.5, 0.25, 1.0), 0.2
        f = make_brdf("ggx", kd=kd, ks=ks, alpha=alpha).eval([0, 0, 1.0], [0, 0, 1.0])
        np.testing.assert_allclose(f, np.array(kd) / math.pi + np.array(ks) / (4 * math.pi * alpha**2), rtol=4 * EPS)

    def test_alpha_one_makes_D_uniform(self):
        """alpha = 1: D = 1 / pi for every half vector (cos^4 (1 + tan^2)^2 = 1)."""
        th = np.linspace(0.0, math.pi / 2, 101)
        np.testing.assert_allclose(ggx_D(np.cos(th) ** 2, np.sin(th) ** 2, 1.0), 1.0 / math.pi, rtol=4 * EPS)

    @pytest.mark.parametrize("alpha", [1e-4, 0.3, 1.0])
    def test_lambda_and_g1_against_heitz(self, alpha):
        th = np.concatenate([np.linspace(0.0, 1.5, 50), [1.57, 1.5707963]])
        lam = smith_lambda_ggx(np.cos(th), alpha)
        np.testing.assert_allclose(lam, lambda_ref(th, alpha), rtol=1e-12, atol=0)
        np.testing.assert_allclose(smith_g1_ggx(np.cos(th), alpha), 1.0 / (1.0 + lambda_ref(th, alpha)), rtol=1e-12)
        assert float(smith_lambda_ggx(np.array(0.0), alpha)) == math.inf
        assert float(smith_g1_ggx(np.array(0.0), alpha)) == 0.0

    def test_height_correlated_is_at_least_separable(self):
        """1 / (1 + Li + Lo) >= 1 / ((1 + Li)(1 + Lo)) (the product has the extra Li Lo), equal when
        either direction is the normal (Lambda = 0)."""
        rng = np.random.default_rng(RNG_SEED + 1)
        wi, wo = sph(*random_hemisphere(rng, 2000)), sph(*random_hemisphere(rng, 2000))
        sep = make_brdf("ggx", alpha=0.4).eval_grey(wi, wo)
        hc = make_brdf("ggx", alpha=0.4, masking="height-correlated").eval_grey(wi, wo)
        assert np.all(hc >= sep * (1 - 4 * EPS))
        n = np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(make_brdf("ggx", alpha=0.4, masking="height-correlated").eval_grey(n, wo),
                                   make_brdf("ggx", alpha=0.4).eval_grey(n, wo), rtol=4 * EPS)

    def test_reciprocal(self):
        rng = np.random.default_rng(RNG_SEED + 2)
        wi, wo = sph(*random_hemisphere(rng, 3000)), sph(*random_hemisphere(rng, 3000))
        for masking in MASKINGS:
            for fresnel in ({}, {"fresnel": "schlick", "f0": (0.9, 0.5, 0.1)},
                            {"fresnel": "conductor", "eta": (0.2, 0.4, 1.5), "k": (3.0, 2.5, 1.9)}):
                b = make_brdf("ggx", alpha=0.2, masking=masking, **fresnel)
                f_io, f_oi = b.eval(wi, wo), b.eval(wo, wi)
                assert np.all(np.abs(f_io - f_oi) <= 4 * EPS * np.abs(f_io))

    def test_grazing_is_finite_and_matches_the_reference(self):
        """cos = 1e-8 and 1e-12 (tan^2 up to 1e24, Lambda up to 5e11): finite, no floating-point warning,
        equal to the reference (whose Lambda is exact there too)."""
        c = np.array([1e-12, 1e-8, 1e-4])
        ti = np.arccos(c)
        for masking in MASKINGS:
            for to, po in ((ti, np.full(3, math.pi)), (ti, np.zeros(3)), (np.zeros(3), np.zeros(3))):
                with np.errstate(all="raise", under="ignore"):
                    got = make_brdf("ggx", alpha=0.3, masking=masking).eval_grey(sph(ti, np.zeros(3)), sph(to, po))
                want = ref_ggx(ti, np.zeros(3), to, po, 0.3, masking)
                np.testing.assert_allclose(got, want, rtol=1e-10)

    def test_beyond_the_range_capped_never_inf(self):
        """A peak 1 / (4 pi alpha^2) beyond the largest float is capped there (float64: alpha = 1e-300;
        float32: alpha = 1e-25); where only D = 1 / (pi alpha^2) overflows and f = D / 4 fits
        (alpha = 3e-155) f is formed in logarithms: exact to the ~700 ulp of log/exp near 1e308."""
        n = [0.0, 0.0, 1.0]
        for masking in MASKINGS:
            assert make_brdf("ggx", alpha=1e-300, masking=masking).eval_grey(n, n) == np.finfo(float).max
            assert make_brdf("ggx", alpha=1e-25, masking=masking).eval_grey(n, n, dtype=np.float32) == \
                np.finfo(np.float32).max
            with np.errstate(all="raise", under="ignore"):
                f = float(make_brdf("ggx", alpha=3e-155, masking=masking).eval_grey(n, n))
            want = 1.0 / (4.0 * math.pi * 3e-155) / 3e-155
            assert math.isfinite(f) and abs(f / want - 1.0) <= 1e-12, (f, want)

    def test_fresnel_multiplies_the_lobe_at_wi_h(self):
        """F at cos = wi.h (= |wi + wo| / 2): the conductor lobe over the F = 1 lobe is F of that cosine,
        computed here with complex arithmetic (pbrt-v4's FrComplex)."""
        rng = np.random.default_rng(RNG_SEED + 3)
        wi, wo = sph(*random_hemisphere(rng, 500)), sph(*random_hemisphere(rng, 500))
        eta, k = (0.2, 0.4, 1.5), (3.0, 2.5, 1.9)
        ratio = make_brdf("ggx", alpha=0.3, fresnel="conductor", eta=eta, k=k).eval(wi, wo) / \
            make_brdf("ggx", alpha=0.3).eval(wi, wo)
        h = wi + wo
        c = np.sum(wi * h, axis=-1) / np.linalg.norm(h, axis=-1)
        for ch in range(3):
            n = complex(eta[ch], k[ch])
            want = []
            for ci in c:
                cos_t = np.sqrt(1 - (1 - ci * ci) / n**2 + 0j)
                r_par = (n * ci - cos_t) / (n * ci + cos_t)
                r_perp = (ci - n * cos_t) / (ci + n * cos_t)
                want.append((abs(r_par) ** 2 + abs(r_perp) ** 2) / 2)
            np.testing.assert_allclose(ratio[:, ch], want, rtol=1e-12)


class TestParameters:
    def test_names_and_kinds(self):
        assert parameter_names("ggx") == ("kd", "ks", "alpha", "fresnel", "f0", "eta", "k", "masking")
        assert parameter_kind("ggx", "masking") == MASKINGS and parameter_kind("beckmann", "f0") == "rgb"
        assert parameter_kind("ggx", "alpha") == "positive" and parameter_kind("ggx", "kd") == "colour"

    def test_params_leave_out_what_is_unused(self):
        assert make_brdf("ggx", alpha=0.3).params == {"kd": 0.0, "ks": 1.0, "alpha": 0.3, "masking": "separable"}
        assert make_brdf("beckmann", alpha=0.3).params == {"kd": 0.0, "ks": 1.0, "alpha": 0.3}
        p = make_brdf("ggx", alpha=0.3, fresnel="conductor", eta=[0.2, 0.4, 1.5], k=3.0).params
        assert p["fresnel"] == "conductor" and p["eta"] == [0.2, 0.4, 1.5] and p["k"] == 3.0 and "f0" not in p
        b = make_brdf("ggx", **make_brdf("ggx", alpha=0.2, masking="height-correlated", fresnel="schlick", f0=0.04).params)
        assert b == GGX(alpha=0.2, masking="height-correlated", fresnel="schlick", f0=0.04)

    def test_chromatic_fresnel_is_not_achromatic(self):
        assert make_brdf("ggx", fresnel="conductor", eta=0.2, k=3.0).is_achromatic
        assert not make_brdf("ggx", fresnel="conductor", eta=[0.2, 0.4, 1.5], k=3.0).is_achromatic
        assert not make_brdf("beckmann", fresnel="schlick", f0=[0.9, 0.5, 0.1]).is_achromatic

    @pytest.mark.parametrize("params,word", [
        ({"masking": "smith"}, "masking"), ({"masking": 1}, "masking"),
        ({"fresnel": "dielectric"}, "fresnel"), ({"fresnel": "schlick"}, "f0"),
        ({"fresnel": "conductor", "eta": 0.2}, "k"), ({"f0": 0.04}, "f0"),
        ({"fresnel": "schlick", "f0": 1.5}, "f0"), ({"fresnel": "schlick", "f0": -0.1}, "f0"),
        ({"fresnel": "conductor", "eta": 0.0, "k": 0.0}, "eta"), ({"fresnel": "conductor", "eta": -1.0, "k": 1.0}, "eta"),
        ({"fresnel": "schlick", "f0": 0.04, "eta": 1.5}, "eta"), ({"alpha": 0.0}, "alpha"),
        ({"fresnel": "conductor", "eta": (0.2, 0.3), "k": 1.0}, "eta"),
    ])
    def test_bad_parameters_name_it(self, params, word):
        with pytest.raises(ValueError) as exc:
            make_brdf("ggx", **params)
        assert word in str(exc.value) and "ggx" in str(exc.value) and "\n" not in str(exc.value)
