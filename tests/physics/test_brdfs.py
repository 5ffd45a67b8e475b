"""Tests of :mod:`lightlab.physics.brdfs`: formulas, reciprocity, horizon, albedo, numerics, validation, shapes.

Every expected value is derived here, independently of the code under test:

- the lobes are re-implemented from the literature in spherical coordinates (cos, sin, arccos,
  tan of the polar and azimuthal angles; :func:`ref_lobe`), not from the code's vector forms;
- directional albedos come from this file's own Gauss-Legendre quadrature (:func:`albedo`) over
  the outgoing hemisphere in coordinates centred on the lobe, compared with closed forms derived
  in the docstrings below, or with semi-analytic one-dimensional integrals of the re-implemented
  formulas.

References: Lafortune & Willems 1994 (modified Phong); Giesen 2009 (Blinn-Phong normalisation);
Akenine-Moller et al., Real-Time Rendering ((m+8)/(8 pi)); Walter et al. 2007 (Beckmann D,
rational Smith G1); Heitz 2014 (energy loss of single-scattering Beckmann). See
Giesen 2009; Lafortune & Willems 1994; Akenine-Moller et al., Real-Time Rendering.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from lightlab.physics.brdfs import BRDFS, make_brdf, parameter_names
from lightlab.physics.brdfs.beckmann import Beckmann, beckmann_D, smith_g1_exact, smith_g1_walter
from lightlab.physics.brdfs.blinn_phong import BlinnPhong, BlinnPhongExact, NormalizedBlinnPhong
from lightlab.physics.brdfs.lambert import Lambert
from lightlab.physics.brdfs.phong import ModifiedPhong, Phong

# ---------------------------------------------------------------------------------------------
# Tolerances
# ---------------------------------------------------------------------------------------------
EPS = float(np.finfo(float).eps)

RTOL_FORMULA = 1e-12
"""Relative agreement of eval with the trigonometric re-implementation (the brief's 1e-12). Both
sides are a handful of float64 operations (a few ulp, ~1e-15); the 1e-12 leaves room for the
exp() argument of Beckmann (up to 700, error 700 ulp = 1.6e-13) and for the conditioning term
below."""

COS_ABS_ERR = 16 * EPS
"""Absolute rounding error of a cosine between two unit vectors built from angles by sin/cos:
each vector component carries <= 1 ulp, the code sums three squared differences, the reference
two trig products: a few ulp; 16 ulp leaves a margin of about 4. The lobe c^m is allowed to move
as far as it does between c - COS_ABS_ERR and c + COS_ABS_ERR (condition number m / c: this only
matters where c^m is already tiny, or where c itself is at the rounding level)."""

ANGLE_ABS_ERR = 16 * EPS
"""Absolute error of the float64 vectors against the angles they were built from (<= 1 ulp per
component), hence of the vertical / horizontal sums V, H of wi + wo that the code forms from them
(a few ulp of quantities of order 1); 16 ulp as above."""

ATOL_TINY = 1e-280
"""Absolute tolerance per unit ks for values that are physically zero: results below 2.2e-308 are
subnormal (no relative precision), and the code documents a cut of exp(-x) at x = 700 (Beckmann
D < exp(-700) / (pi alpha^2 cos^4) < 1e-290 for the alphas swept, times at most 1e8 from 1 /
(4 cos_i cos_o))."""

RECIPROCITY_RTOL = 4 * EPS
"""f(wi, wo) vs f(wo, wi): every formula is a symmetric expression (sums and products commute in
IEEE arithmetic), so any difference could only come from evaluation order: a few ulp at most
(measured: 0)."""

NORM_RTOL = 8 * EPS
"""Normalisation constants written here vs the code's (e.g. Giesen's factor rearranged against
overflow): a product or quotient of four rounded factors, <= 4 ulp; 8 for margin."""

ALBEDO_ATOL = 1e-12
"""Absolute accuracy of this file's albedo quadrature: Gauss-Legendre of 32 nodes on each of ~15
pieces adapted to the lobe width, the horizon cut handled exactly by the azimuth limits; measured
errors against closed forms are <= 2e-14 for every exponent 0..1e6 (the float64 sum of ~15,000
terms is good to ~1e-14). 1e-12 leaves a margin of ~50."""

PEAK_RTOL = 1e-9
"""Near the peak of huge exponents: (1 - cos) = 1e-12 is realised by unit vectors carrying 1 ulp
each, i.e. 1 - cos to ~1e-10 relative; with m (1 - cos) <= 1e-4 the lobe is exact to ~1e-14.
The brief asks for 1e-9."""

RNG_SEED = 20260509


# ---------------------------------------------------------------------------------------------
# Independent re-implementation of the formulas (spherical coordinates, trig)
# ---------------------------------------------------------------------------------------------
def sph(theta, phi):
    """Unit vector of polar angle theta and azimuth phi (z = normal), shape (..., 3)."""
    theta, phi = np.broadcast_arrays(np.asarray(theta, float), np.asarray(phi, float))
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


def angles(v):
    """(theta, phi) of unit vectors (..., 3): theta = atan2(|v_xy|, v_z), accurate at every angle."""
    v = np.asarray(v, float)
    return np.arctan2(np.hypot(v[..., 0], v[..., 1]), v[..., 2]), np.arctan2(v[..., 1], v[..., 0])


def cos_mirror_ref(ti, pi_, to, po):
    """cos of the angle between the mirror direction of wi and wo (spherical law of cosines):
    r = (theta_i, phi_i + pi) so cos = cos ti cos to - sin ti sin to cos(phi_i - phi_o)."""
    return np.cos(ti) * np.cos(to) - np.sin(ti) * np.sin(to) * np.cos(pi_ - po)


def half_vector_ref(ti, pi_, to, po):
    """Vertical and horizontal parts of wi + wo from the angles, free of cancellation:
    V = cos ti + cos to and, by the law of cosines on the horizontal projections,
    H^2 = sin^2 ti + sin^2 to + 2 sin ti sin to cos(dphi)
        = (2 cos((ti+to)/2) sin((ti-to)/2))^2 + 4 sin ti sin to cos^2(dphi/2)   (sums of squares).
    Then cos(theta_h) = V / sqrt(V^2 + H^2) and tan(theta_h) = H / V."""
    V = np.cos(ti) + np.cos(to)
    H = np.sqrt((2 * np.cos((ti + to) / 2) * np.sin((ti - to) / 2)) ** 2
                + 4 * np.sin(ti) * np.sin(to) * np.cos((pi_ - po) / 2) ** 2)
    return V, H


def cos_half_ref(ti, pi_, to, po):
    """n.h for the half vector h of wi and wo."""
    V, H = half_vector_ref(ti, pi_, to, po)
    return V / np.hypot(V, H)


def norm_ref(name, m):
    """Factor in front of the unnormalised lobe, from the literature (Lafortune & Willems 1994; Giesen 2009; Real-Time Rendering)."""
    if name in ("phong", "blinn-phong"):
        return 1.0
    if name == "modified-phong":  # Lafortune & Willems 1994
        return (m + 2.0) / (2.0 * math.pi)
    if name == "normalized-blinn-phong":  # Real-Time Rendering
        return (m + 8.0) / (8.0 * math.pi)
    if name == "blinn-phong-exact":  # Giesen 2009
        return (m + 2.0) * (m + 4.0) / (8.0 * math.pi * (2.0 ** (-m / 2.0) + m))
    raise KeyError(name)


def beckmann_D_ref(theta_h, alpha):
    """Beckmann NDF exp(-tan^2 / alpha^2) / (pi alpha^2 cos^4), trig form (Walter 2007, eq. 25)."""
    t = np.tan(theta_h)
    return np.exp(-(t * t) / (alpha * alpha)) / (math.pi * alpha * alpha * np.cos(theta_h) ** 4)


def g1_walter_ref(theta, alpha):
    """Walter's rational Smith G1: a = 1 / (alpha tan theta); (3.535a + 2.181a^2) / (1 + 2.276a +
    2.577a^2) for a < 1.6, else 1 (Walter 2007, eq. 27)."""
    theta = np.asarray(theta, float)
    with np.errstate(divide="ignore"):
        a = 1.0 / (alpha * np.tan(theta))
    g = (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a)
    return np.where(a < 1.6, g, 1.0)


def g1_exact_ref(theta, alpha):
    """Exact Smith masking for Beckmann, 1 / (1 + Lambda), Lambda = (erf(a) - 1)/2 + exp(-a^2)/(2 a sqrt(pi))."""
    a = 1.0 / (alpha * np.tan(np.asarray(theta, float)))
    erf = np.vectorize(math.erf, otypes=[float])(a)
    lam = (erf - 1.0) / 2.0 + np.exp(-a * a) / (2.0 * a * math.sqrt(math.pi))
    return 1.0 / (1.0 + lam)


def ref_lobe(name, params, ti, pi_, to, po):
    """Lobe (1/sr, ks = 1) and the bound on |eval - lobe| that float64 inputs allow, from the angles
    of wi and wo above the horizon."""
    if name in ("phong", "modified-phong", "blinn-phong", "normalized-blinn-phong", "blinn-phong-exact"):
        m = params["exponent"]
        c = cos_mirror_ref(ti, pi_, to, po) if "phong" in name and "blinn" not in name else cos_half_ref(ti, pi_, to, po)
        cp = np.maximum(c, 0.0)
        lobe = norm_ref(name, m) * np.power(cp, m) if m > 0 else np.full(cp.shape, norm_ref(name, m))
        # c carries COS_ABS_ERR: bound the lobe's move by its values at c -/+ that error
        hi, lo = np.minimum(cp + COS_ABS_ERR, 1.0), np.maximum(cp - COS_ABS_ERR, 0.0)
        spread = norm_ref(name, m) * (np.power(hi, m) - np.power(lo, m)) if m > 0 else 0.0 * cp
        return lobe, RTOL_FORMULA * lobe + spread
    if name == "beckmann":
        alpha = params["alpha"]
        V, H = half_vector_ref(ti, pi_, to, po)
        theta_h = np.arctan2(H, V)
        x = (H / V) ** 2 / alpha**2
        lobe = beckmann_D_ref(theta_h, alpha) * g1_walter_ref(ti, alpha) * g1_walter_ref(to, alpha) / (
            4.0 * np.cos(ti) * np.cos(to))
        # The float vectors differ from the angles by ~1 ulp: H and V move by ANGLE_ABS_ERR, so
        # x = (H/V)^2/alpha^2 moves by 2x (dH/H + dV/V) and ln D by that much (plus 4 dV/V from cos^4).
        with np.errstate(divide="ignore"):
            rtol = RTOL_FORMULA + (2 * x + 4) * ANGLE_ABS_ERR * (1 / H + 1 / V)
        return lobe, rtol * lobe
    if name == "lambert":
        return np.zeros(np.broadcast(ti, to).shape), np.zeros(np.broadcast(ti, to).shape)
    raise KeyError(name)


def ref_f(name, params, ti, pi_, to, po):
    """f = kd/pi + ks * lobe per channel (..., 3), and the per-entry absolute tolerance."""
    kd = np.broadcast_to(np.asarray(params.get("kd", 1.0 if name == "lambert" else 0.0), float), (3,))
    ks = np.broadcast_to(np.asarray(params.get("ks", 0.0 if name == "lambert" else 1.0), float), (3,))
    lobe, lobe_tol = ref_lobe(name, params, ti, pi_, to, po)
    if name == "lambert":
        ks = np.zeros(3)
    f = kd / math.pi + ks * lobe[..., None]
    tol = RTOL_FORMULA * f + ks * lobe_tol[..., None] + ks * ATOL_TINY
    return f, tol


def random_hemisphere(rng, n):
    """n angle pairs (theta, phi) uniform over the upper hemisphere (uniform in cos theta)."""
    return np.arccos(rng.uniform(0.0, 1.0, n)), rng.uniform(0.0, 2.0 * math.pi, n)


def random_sphere(rng, n):
    """n unit vectors uniform over the sphere, with about 5% forced exactly onto the horizon."""
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    on = rng.uniform(size=n) < 0.05
    v[on, 2] = 0.0
    v[on] /= np.linalg.norm(v[on], axis=-1, keepdims=True)
    return v


# ---------------------------------------------------------------------------------------------
# Albedo quadrature: Gauss-Legendre in coordinates centred on the lobe
# ---------------------------------------------------------------------------------------------
def gauss_pieces(breaks, n):
    """Nodes and weights on [breaks[0], breaks[-1]], n Gauss-Legendre nodes per piece, each piece
    mapped by a = lo + (hi - lo)(1 - cos(pi v))/2: the map's zero slope at both ends absorbs the
    (a - a0)^(3/2) behaviour of the azimuthal integral where the horizon starts or stops cutting."""
    x, w = leggauss(n)
    v, wv = (x + 1.0) / 2.0, w / 2.0
    nodes, weights = [], []
    for lo, hi in zip(breaks[:-1], breaks[1:]):
        nodes.append(lo + (hi - lo) * (1.0 - np.cos(math.pi * v)) / 2.0)
        weights.append(wv * (hi - lo) * (math.pi / 2.0) * np.sin(math.pi * v))
    return np.concatenate(nodes), np.concatenate(weights)


def azimuth_limit(a, theta_i):
    """phi0(a): wo.z = cos a cos ti + sin a sin ti cos phi > 0 exactly for |phi| < phi0."""
    c = np.cos(a) * math.cos(theta_i)
    s = np.sin(a) * math.sin(theta_i)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s > 0, -c / np.where(s > 0, s, 1.0), np.where(c > 0, -np.inf, np.inf))
    return np.arccos(np.clip(ratio, -1.0, 1.0))


def albedo(f, theta_i, space, width, extra_breaks=(), n=32, n_phi=32):
    """Directional albedo  rho(wi) = integral of f(wi, wo) cos(theta_o) d omega_o  over wo.z > 0.

    wi = (sin ti, 0, cos ti). The polar coordinate a is measured from the lobe's centre:

    - ``space="mirror"``: a is the angle of wo from the mirror direction r = (-sin ti, 0, cos ti),
      wo = cos a r + sin a (cos phi e1 + sin phi e2), e1 = (cos ti, 0, sin ti), d omega = sin a da dphi.
    - ``space="half"``: a = 2 theta_h for the half vector h = (theta_h, phi), wo = 2 (wi.h) h - wi,
      d omega_o = 4 (wi.h) d omega_h = 4 (wi.h) sin(theta_h) dtheta_h dphi.

    In both, wo.z = cos a cos ti + sin a sin ti cos phi, so the horizon is the exact azimuth limit
    |phi| < phi0(a) and the integrand is smooth on each piece. At normal incidence the mirror space
    is the plain (theta_o, phi_o) parametrisation. Pieces of a: multiples of the lobe width (in a),
    the start and end of the horizon cut (pi/2 -/+ ti), pi/2 and ``extra_breaks``. The integrand is
    even in phi (wi lies in the xz plane), so phi runs over [0, phi0] and counts twice.

    ``f(wi, wo)`` returns (..., 3); the result is (3,).
    """
    a_max = math.pi / 2.0 + theta_i
    breaks = {0.0, math.pi / 2.0 - theta_i, math.pi / 2.0, a_max, *extra_breaks}
    breaks |= {width * k for k in (0.25, 0.5, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 64)}
    breaks = np.array(sorted(b for b in breaks if 0.0 <= b <= a_max))
    breaks = breaks[np.concatenate([[True], np.diff(breaks) > 1e-12])]
    a, wa = gauss_pieces(breaks, n)
    phi0 = azimuth_limit(a, theta_i)
    xg, wg = leggauss(n_phi)
    phi = phi0[:, None] * (xg + 1.0) / 2.0
    w = 2.0 * wa[:, None] * phi0[:, None] * wg / 2.0
    wi = np.array([math.sin(theta_i), 0.0, math.cos(theta_i)])
    A, P = a[:, None, None], phi[..., None]
    if space == "mirror":
        r = np.array([-math.sin(theta_i), 0.0, math.cos(theta_i)])
        e1 = np.array([math.cos(theta_i), 0.0, math.sin(theta_i)])
        e2 = np.array([0.0, 1.0, 0.0])
        wo = np.cos(A) * r + np.sin(A) * (np.cos(P) * e1 + np.sin(P) * e2)
        jac = np.sin(a)[:, None]
    elif space == "half":
        th = A / 2.0
        h = np.concatenate([np.sin(th) * np.cos(P), np.sin(th) * np.sin(P), np.cos(th) * np.ones_like(P)], axis=-1)
        wih = h @ wi
        wo = 2.0 * wih[..., None] * h - wi
        jac = 4.0 * wih * np.sin(a / 2.0)[:, None] * 0.5  # d theta_h = da / 2
    else:
        raise ValueError(space)
    vals = f(wi, wo)
    return np.einsum("ij,ij...->...", w * jac * wo[..., 2], vals)


def lobe_width(name, m):
    """Angular width (in the quadrature's coordinate a) of the lobe: cos^m x ~ exp(-m x^2 / 2)."""
    return (1.0 if name in ("phong", "modified-phong") else 2.0) / math.sqrt(m + 1.0)


def space_of(name):
    return "mirror" if name in ("phong", "modified-phong", "lambert") else "half"


def rtr_albedo_closed_form(m):
    """Normal-incidence albedo of (m+8)/(8 pi) (n.h)^m: (m+8)(2^(-m/2)+m) / ((m+2)(m+4)).

    Derivation (Giesen 2009): at normal incidence theta_h = theta_o / 2; with u = cos(theta_o/2),
    integral (n.h)^m cos(theta_o) d omega_o = 8 pi integral_{1/sqrt2}^{1} (2u^(m+3) - u^(m+1)) du
    = 8 pi (2^(-m/2) + m) / ((m+2)(m+4)).
    """
    return (m + 8.0) * (2.0 ** (-m / 2.0) + m) / ((m + 2.0) * (m + 4.0))


def golden_max(fun, lo, hi, iters=200):
    """Maximiser of a unimodal function on [lo, hi] by golden-section search."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    for _ in range(iters):
        if fun(c) > fun(d):
            b, d = d, c
            c = b - g * (b - a)
        else:
            a, c = c, d
            d = a + g * (b - a)
    return (a + b) / 2.0


ALL_NAMES = ("lambert", "phong", "modified-phong", "blinn-phong", "normalized-blinn-phong",
             "blinn-phong-exact", "beckmann", "ggx")


def default_params(name):
    """A representative parameter set per BRDF (coloured, with a diffuse part)."""
    if name == "lambert":
        return {"kd": (0.2, 0.5, 0.8)}
    if name in ("beckmann", "ggx"):  # (ggx's own formula tests: tests/physics/test_ggx.py)
        return {"kd": (0.1, 0.2, 0.0), "ks": (0.7, 0.3, 0.9), "alpha": 0.3}
    return {"kd": (0.1, 0.2, 0.0), "ks": (0.7, 0.3, 0.9), "exponent": 20.0}


COLOURS = [
    pytest.param({"kd": 0.0, "ks": 1.0}, id="spec-only"),
    pytest.param({"kd": 0.25, "ks": 0.5}, id="grey"),
    pytest.param({"kd": (0.2, 0.5, 0.1), "ks": (0.7, 0.3, 0.05)}, id="rgb"),
    pytest.param({"kd": (0.0, 0.0, 0.0), "ks": (1.0, 0.0, 0.5)}, id="rgb-zero-channel"),
]


def assert_formula(name, params, n=2000, seed=RNG_SEED):
    """eval at n random hemisphere pairs against the trig re-implementation."""
    rng = np.random.default_rng(seed)
    ti, pi_ = random_hemisphere(rng, n)
    to, po = random_hemisphere(rng, n)
    got = make_brdf(name, **params).eval(sph(ti, pi_), sph(to, po))
    want, tol = ref_f(name, params, ti, pi_, to, po)
    err = np.abs(got - want)
    worst = np.unravel_index(np.argmax(err - tol), err.shape)
    assert np.all(err <= tol), (name, params, worst, got[worst], want[worst])


# ---------------------------------------------------------------------------------------------
# Families
# ---------------------------------------------------------------------------------------------
class TestLambert:
    @pytest.mark.parametrize("kd", [0.0, 0.5, 1.0, (0.2, 0.5, 0.8)])
    def test_value_is_kd_over_pi(self, kd):
        assert_formula("lambert", {"kd": kd})

    def test_default_is_white_furnace(self):
        f = Lambert().eval([0.0, 0.0, 1.0], [0.6, 0.0, 0.8])
        np.testing.assert_allclose(f, np.full(3, 1.0 / math.pi), rtol=NORM_RTOL)

    @pytest.mark.parametrize("theta_i_deg", [0.0, 45.0, 80.0])
    def test_albedo_is_kd(self, theta_i_deg):
        kd = np.array([0.2, 0.5, 0.8])
        rho = albedo(Lambert(kd=tuple(kd)).eval, math.radians(theta_i_deg), "mirror", 1.0)
        np.testing.assert_allclose(rho, kd, rtol=0, atol=ALBEDO_ATOL)


class TestPhongFamily:
    """phong (r.wo)^m and modified-phong (m+2)/(2 pi) (r.wo)^m."""

    @pytest.mark.parametrize("name", ["phong", "modified-phong"])
    @pytest.mark.parametrize("m", [0.5, 1.0, 3.7, 32.0, 100.0, 1000.0])
    @pytest.mark.parametrize("colours", COLOURS)
    def test_formula(self, name, m, colours):
        assert_formula(name, {**colours, "exponent": m})

    @pytest.mark.parametrize("m", [0.0, 1.0, 8.0, 32.0, 128.0, 1024.0, 1e4])
    def test_modified_phong_albedo_is_one_at_normal_incidence(self, m):
        """(m+2)/(2 pi) integral cos^m cos 2 pi sin dtheta = (m+2) / (m+2) = 1."""
        rho = albedo(ModifiedPhong(exponent=m).eval, 0.0, "mirror", lobe_width("modified-phong", m))
        np.testing.assert_allclose(rho, 1.0, rtol=0, atol=ALBEDO_ATOL)

    @staticmethod
    def oblique_albedo_ref(m, theta_i, n=64):
        """Modified-Phong albedo with the azimuth integrated analytically (this file's formula).

        With a the angle from the mirror direction and phi0(a) the horizon limit,
        rho = (m+2)/(2 pi) int_0^{pi/2} cos^m a sin a 2 (phi0 cos a cos ti + sin a sin ti sin phi0) da.
        Without the horizon (phi0 = pi) this is exactly cos(ti) (the cos(phi) term integrates to 0);
        the horizon removes only directions with cos(theta_o) < 0, so rho > cos(ti), tending to
        cos(ti) as the lobe pulls away from the horizon for large m.
        """
        breaks = {0.0, math.pi / 2 - theta_i, math.pi / 2}
        breaks |= {k / math.sqrt(m + 1) for k in (0.25, 0.5, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 64)}
        breaks = np.array(sorted(b for b in breaks if b <= math.pi / 2))
        a, w = gauss_pieces(breaks, n)
        phi0 = azimuth_limit(a, theta_i)
        inner = 2 * (phi0 * np.cos(a) * math.cos(theta_i) + np.sin(a) * math.sin(theta_i) * np.sin(phi0))
        return (m + 2) / (2 * math.pi) * np.sum(w * np.cos(a) ** m * np.sin(a) * inner)

    @pytest.mark.parametrize("theta_i_deg", [30.0, 60.0, 80.0])
    def test_modified_phong_oblique_albedo_below_one_decreasing_to_cos(self, theta_i_deg):
        ti = math.radians(theta_i_deg)
        ms = [1.0, 8.0, 32.0, 128.0, 1024.0, 1e4]
        rho = np.array([albedo(ModifiedPhong(exponent=m).eval, ti, "mirror", lobe_width("phong", m))[1] for m in ms])
        ref = np.array([self.oblique_albedo_ref(m, ti) for m in ms])
        np.testing.assert_allclose(rho, ref, rtol=0, atol=ALBEDO_ATOL)
        assert np.all(rho < 1.0)
        assert np.all(rho >= math.cos(ti) - ALBEDO_ATOL)
        assert np.all(np.diff(rho) <= ALBEDO_ATOL), rho  # non-increasing in m
        assert rho[0] - math.cos(ti) > 1e-3  # m = 1: the horizon visibly adds energy back
        # m = 1e4: the lobe beyond the horizon, cos^m(pi/2 - ti) <= cos^1e4(10 deg) ~ 1e-66, is nil
        assert abs(rho[-1] - math.cos(ti)) <= ALBEDO_ATOL

    @pytest.mark.parametrize("m", [1.0, 32.0, 1e6, 1e8])
    def test_peak_value(self, m):
        """At the mirror direction r.wo = 1: f = ks * normalisation exactly."""
        wi = sph(0.7, 0.3)
        wo = wi * np.array([-1.0, -1.0, 1.0])
        assert Phong(exponent=m).eval_grey(wi, wo) == 1.0
        np.testing.assert_allclose(ModifiedPhong(exponent=m).eval_grey(wi, wo), norm_ref("modified-phong", m),
                                   rtol=NORM_RTOL)


class TestBlinnPhongFamily:
    """blinn-phong (n.h)^m, normalized-blinn-phong (m+8)/(8 pi) (n.h)^m, blinn-phong-exact (Giesen)."""

    @pytest.mark.parametrize("name", ["blinn-phong", "normalized-blinn-phong", "blinn-phong-exact"])
    @pytest.mark.parametrize("m", [0.5, 1.0, 3.7, 32.0, 100.0, 1000.0])
    @pytest.mark.parametrize("colours", COLOURS)
    def test_formula(self, name, m, colours):
        assert_formula(name, {**colours, "exponent": m})

    @pytest.mark.parametrize("m", [0.0, 1.0, 8.0, 32.0, 128.0, 1024.0, 1e4])
    def test_exact_albedo_is_one_at_normal_incidence(self, m):
        rho = albedo(BlinnPhongExact(exponent=m).eval, 0.0, "half", lobe_width("blinn-phong", m))
        np.testing.assert_allclose(rho, 1.0, rtol=0, atol=ALBEDO_ATOL)

    @pytest.mark.parametrize("m", [0.0, 1.0, 8.0, 8.7637, 32.0, 128.0, 1024.0, 1e4])
    def test_rtr_albedo_matches_closed_form_and_exceeds_one(self, m):
        rho = albedo(NormalizedBlinnPhong(exponent=m).eval, 0.0, "half", lobe_width("blinn-phong", m))
        np.testing.assert_allclose(rho, rtr_albedo_closed_form(m), rtol=0, atol=ALBEDO_ATOL)
        if m > 0:
            assert np.all(rho > 1.0 + 1e-6)

    def test_rtr_albedo_maximum(self):
        """The closed form peaks at about 1.0752 near m = 8.76 (anchors: 'about 1.075 near m = 8')."""
        m_star = golden_max(rtr_albedo_closed_form, 1.0, 40.0)
        assert 8.7 < m_star < 8.83, m_star
        assert abs(rtr_albedo_closed_form(m_star) - 1.0752) < 1e-4
        # the code's lobe integrates to the same maximum there
        rho = albedo(NormalizedBlinnPhong(exponent=m_star).eval, 0.0, "half", lobe_width("blinn-phong", m_star))
        np.testing.assert_allclose(rho, rtr_albedo_closed_form(m_star), rtol=0, atol=ALBEDO_ATOL)
        # and 1 is approached from above for large m
        assert 1.0 < rtr_albedo_closed_form(1e8) < 1.0 + 1e-7

    @staticmethod
    def oblique_exact_closed_form(m, theta_i):
        """Blinn-Phong-exact albedo while the horizon does not cut the lobe.

        In half-vector space (d omega_o = 4 (wi.h) d omega_h, wo.z = 2 (wi.h) cos th - cos ti), the
        azimuthal mean of (wi.h) wo.z is cos th [cos^2 ti + sin^2 th (sin^2 ti - 2 cos^2 ti)]; with
        int_0^{pi/2} cos^(m+1) sin = 1/(m+2) and int cos^(m+1) sin^3 = 2/((m+2)(m+4)) and
        Giesen's factor: rho = (m cos^2 ti + 2 sin^2 ti) / (m + 2^(-m/2)) -> cos^2 ti + 2 sin^2 ti / m.
        The horizon enters only from theta_h = (pi/2 - ti)/2 on, where (n.h)^m <= cos^m of that.
        """
        return (m * math.cos(theta_i) ** 2 + 2 * math.sin(theta_i) ** 2) / (m + 2.0 ** (-m / 2.0))

    @pytest.mark.parametrize("theta_i_deg", [30.0, 60.0])
    def test_exact_oblique_albedo_tends_to_cos_squared(self, theta_i_deg):
        ti = math.radians(theta_i_deg)
        ms = [1024.0, 1e4, 1e5, 1e6]
        # the horizon cut is negligible: lobe at the first cut point below 1e-15
        assert math.cos((math.pi / 2 - ti) / 2) ** ms[0] < 1e-15
        rho = np.array([albedo(BlinnPhongExact(exponent=m).eval, ti, "half", lobe_width("blinn-phong", m))[0]
                        for m in ms])
        want = np.array([self.oblique_exact_closed_form(m, ti) for m in ms])
        np.testing.assert_allclose(rho, want, rtol=0, atol=ALBEDO_ATOL)
        excess = (rho - math.cos(ti) ** 2) * np.array(ms)
        np.testing.assert_allclose(excess, 2 * math.sin(ti) ** 2, rtol=1e-6)  # ~ 1/m approach
        assert np.all(rho < 1.0) and abs(rho[-1] - math.cos(ti) ** 2) < 1e-5

    @pytest.mark.parametrize("theta_i_deg", [30.0, 60.0, 80.0])
    @pytest.mark.parametrize("m", [1.0, 8.0, 64.0])
    def test_exact_oblique_albedo_below_one(self, theta_i_deg, m):
        """Energy at oblique incidence, low exponents (horizon cut included): the code's albedo
        equals the same quadrature of this file's formula, and stays below 1."""
        ti = math.radians(theta_i_deg)

        def f_ref(wi, wo):
            (a, b), (c, d) = angles(wi), angles(wo)
            return ref_f("blinn-phong-exact", {"exponent": m}, a, b, c, d)[0]

        rho = albedo(BlinnPhongExact(exponent=m).eval, ti, "half", lobe_width("blinn-phong", m))
        np.testing.assert_allclose(rho, albedo(f_ref, ti, "half", lobe_width("blinn-phong", m)),
                                   rtol=0, atol=ALBEDO_ATOL)
        assert np.all(rho < 1.0)

    @pytest.mark.parametrize("m", [1.0, 32.0, 1e6, 1e8])
    def test_peak_value(self, m):
        """wo = mirror of wi: h = n, n.h = 1, f = normalisation exactly."""
        wi = sph(1.1, -2.0)
        wo = wi * np.array([-1.0, -1.0, 1.0])
        assert BlinnPhong(exponent=m).eval_grey(wi, wo) == 1.0
        for cls, name in ((NormalizedBlinnPhong, "normalized-blinn-phong"), (BlinnPhongExact, "blinn-phong-exact")):
            np.testing.assert_allclose(cls(exponent=m).eval_grey(wi, wo), norm_ref(name, m), rtol=NORM_RTOL)


class TestBeckmann:
    @pytest.mark.parametrize("alpha", [0.05, 0.2, 0.5, 1.0, 2.0])
    @pytest.mark.parametrize("colours", COLOURS)
    def test_formula(self, alpha, colours):
        assert_formula("beckmann", {**colours, "alpha": alpha})

    @pytest.mark.parametrize("alpha", [1e-4, 1e-3, 1e-2, 0.1, 1.0])
    def test_formula_near_the_peak(self, alpha):
        """Pairs built around a chosen half vector theta_h = k alpha (k = 0 .. 4), where random pairs
        never land for small alpha; reference from the constructed angles."""
        rng = np.random.default_rng(RNG_SEED + 1)
        k = np.repeat([0.0, 0.1, 0.5, 1.0, 2.0, 4.0], 50)
        theta_h = k * alpha
        h = sph(theta_h, rng.uniform(0, 2 * math.pi, k.size))
        wi = sph(np.arccos(rng.uniform(0.05, 1.0, k.size)), rng.uniform(0, 2 * math.pi, k.size))
        wo = 2 * np.sum(wi * h, axis=-1, keepdims=True) * h - wi
        keep = wo[:, 2] > 0.05
        wi, wo, theta_h, k = wi[keep], wo[keep], theta_h[keep], k[keep]
        ti, to = angles(wi)[0], angles(wo)[0]
        want = beckmann_D_ref(theta_h, alpha) * g1_walter_ref(ti, alpha) * g1_walter_ref(to, alpha) / (
            4 * np.cos(ti) * np.cos(to))
        got = Beckmann(alpha=alpha).eval_grey(wi, wo)
        # x = tan^2/alpha^2 = k^2; the vectors carry ANGLE_ABS_ERR in theta_h, so d ln D = 2 k^2 dth / th
        rtol = RTOL_FORMULA + 2 * k**2 * ANGLE_ABS_ERR / np.maximum(theta_h, 1e-300) + 1e-12
        assert np.all(np.abs(got - want) <= rtol * want), np.max(np.abs(got / want - 1))

    @pytest.mark.parametrize("alpha", [1e-4, 1e-2, 0.1, 0.5, 1.0, 3.0])
    def test_D_is_normalised(self, alpha):
        """int D(h) cos(theta_h) d omega_h = 1 over the hemisphere, with this file's D (a check of
        the reference formula) and with the code's beckmann_D on the same nodes."""
        breaks = sorted({0.0, math.pi / 2, *(alpha * k for k in (0.25, 0.5, 1, 2, 4, 8, 16, 32) if alpha * k < math.pi / 2)})
        th, w = gauss_pieces(np.array(breaks), 48)
        weight = w * 2 * math.pi * np.cos(th) * np.sin(th)
        assert abs(np.sum(weight * beckmann_D_ref(th, alpha)) - 1.0) < ALBEDO_ATOL
        assert abs(np.sum(weight * beckmann_D(np.tan(th) ** 2, np.cos(th) ** 2, alpha)) - 1.0) < ALBEDO_ATOL

    def test_smith_g1_helpers(self):
        """Walter's rational G1 against this file's, the exact Smith form against this file's erf
        form, and the module's claim that they differ by at most about 0.4 %."""
        theta = np.linspace(1e-3, math.pi / 2 - 1e-6, 5001)
        for alpha in (0.01, 0.1, 0.5, 1.0, 2.0):
            c = np.cos(theta)
            np.testing.assert_allclose(smith_g1_walter(c, alpha), g1_walter_ref(theta, alpha), rtol=1e-12)
            np.testing.assert_allclose(smith_g1_exact(c, alpha), g1_exact_ref(theta, alpha), rtol=1e-12)
            assert np.max(np.abs(smith_g1_walter(c, alpha) / g1_exact_ref(theta, alpha) - 1)) < 4e-3

    @pytest.mark.parametrize("alpha", [1e-4, 1e-3, 1e-2, 0.1])
    def test_albedo_normal_incidence_small_alpha(self, alpha):
        """At normal incidence G1(wi) = 1 and d omega_o = 4 cos(theta_h) d omega_h, so
        rho = int D cos(theta_h) G1(wo) d omega_h over theta_h < pi/4. G1(wo) < 1 needs
        tan(theta_o) > 1/(1.6 alpha), where D <= exp(-73) for alpha <= 0.1; and
        int_0^{T} D cos d omega = 1 - exp(-tan^2 T / alpha^2): rho = 1 - exp(-1/alpha^2) = 1."""
        switch = math.atan(1 / (1.6 * alpha))  # theta_o of the G1 switch (= a at normal incidence)
        rho = albedo(Beckmann(alpha=alpha).eval, 0.0, "half", 2 * alpha, extra_breaks=(switch,))
        np.testing.assert_allclose(rho, 1.0 - math.exp(-1 / alpha**2), rtol=0, atol=ALBEDO_ATOL)

    def test_albedo_alpha_one_loses_energy(self):
        """alpha = 1, normal incidence: the code's albedo against this file's 1D integral
        rho = int_0^{pi/2} D(theta_o/2) G1(theta_o) / 4 * 2 pi sin(theta_o) dtheta_o (split at the G1
        switch); about 0.46 (Heitz 2014)."""
        alpha = 1.0
        switch = math.atan(1 / (1.6 * alpha))
        t, w = gauss_pieces(np.array([0.0, switch / 2, switch, 1.0, math.pi / 2]), 64)
        ref = np.sum(w * beckmann_D_ref(t / 2, alpha) * g1_walter_ref(t, alpha) / 4 * 2 * math.pi * np.sin(t))
        rho = albedo(Beckmann(alpha=alpha).eval, 0.0, "half", 2 * alpha, extra_breaks=(switch,))
        np.testing.assert_allclose(rho, ref, rtol=0, atol=ALBEDO_ATOL)
        assert abs(ref - 0.46) < 5e-3  # 0.46157 with Walter's G1 (0.46159 with the exact Smith G1)

    def test_peak_value(self):
        """wi = wo = n: D(0) / 4 = 1 / (4 pi alpha^2)."""
        for alpha in (1e-4, 0.3, 1.0):
            n = np.array([0.0, 0.0, 1.0])
            np.testing.assert_allclose(Beckmann(alpha=alpha).eval_grey(n, n), 1 / (4 * math.pi * alpha**2),
                                       rtol=NORM_RTOL)


# ---------------------------------------------------------------------------------------------
# Cross-cutting
# ---------------------------------------------------------------------------------------------
RECIPROCITY_CASES = [
    ("lambert", {"kd": (0.2, 0.5, 0.8)}),
    ("phong", {"exponent": 0.0}), ("phong", {"exponent": 7.5}), ("phong", {"exponent": 1e6}),
    ("modified-phong", {"exponent": 40.0, "kd": 0.3}),
    ("blinn-phong", {"exponent": 3.0}), ("blinn-phong", {"exponent": 1e8}),
    ("normalized-blinn-phong", {"exponent": 64.0}), ("blinn-phong-exact", {"exponent": 0.5}),
    ("beckmann", {"alpha": 1e-3}), ("beckmann", {"alpha": 0.3, "kd": (0.1, 0.0, 0.2)}),
    ("beckmann", {"alpha": 1.0}),
]


class TestReciprocity:
    @pytest.mark.parametrize("name,params", RECIPROCITY_CASES)
    def test_random_pairs(self, name, params):
        rng = np.random.default_rng(RNG_SEED + 2)
        wi, wo = random_sphere(rng, 4000), random_sphere(rng, 4000)
        # add near-mirror pairs so that narrow lobes are exercised away from 0
        ti, pi_ = random_hemisphere(rng, 1000)
        near = sph(ti, pi_)
        wi = np.concatenate([wi, near])
        wo = np.concatenate([wo, sph(ti + rng.normal(0, 1e-3, 1000), pi_ + math.pi + rng.normal(0, 1e-3, 1000))])
        b = make_brdf(name, **params)
        f_io, f_oi = b.eval(wi, wo), b.eval(wo, wi)
        assert np.all(np.abs(f_io - f_oi) <= RECIPROCITY_RTOL * np.abs(f_io))


class TestHorizonAndPositivity:
    @pytest.mark.parametrize("name", ALL_NAMES)
    def test_zero_below_horizon_positive_above(self, name):
        rng = np.random.default_rng(RNG_SEED + 3)
        wi, wo = random_sphere(rng, 5000), random_sphere(rng, 5000)
        wo[:100, 2] = 0.0  # exactly on the horizon (a few not unit: irrelevant, must still be 0)
        wi[100:200, 2] = -0.0
        f = make_brdf(name, **default_params(name)).eval(wi, wo)
        above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
        assert np.all(np.isfinite(f))
        assert np.all(f[~above] == 0.0)
        assert np.all(f >= 0.0)
        kd = np.asarray(default_params(name)["kd"])
        assert np.all(f[above] >= kd / math.pi)  # the lobe only adds
        assert np.all(f[above][:, kd > 0] > 0)

    @pytest.mark.parametrize("name", ALL_NAMES)
    def test_exactly_on_the_horizon(self, name):
        b = make_brdf(name, **default_params(name))
        up = [0.0, 0.0, 1.0]
        for wi, wo in [(up, [1.0, 0.0, 0.0]), ([1.0, 0.0, 0.0], up), ([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),
                       ([0.0, 1.0, 0.0], [0.0, 1.0, 0.0]), (up, [0.0, 0.0, -1.0]), ([0.6, 0.0, -0.8], [-0.6, 0.0, 0.8])]:
            np.testing.assert_array_equal(b.eval(wi, wo), np.zeros(3))


class TestNumericalRobustness:
    @pytest.mark.parametrize("name,params", [
        ("phong", {"exponent": 10.0}), ("modified-phong", {"exponent": 1e8}), ("blinn-phong", {"exponent": 1e6}),
        ("normalized-blinn-phong", {"exponent": 1.0}), ("blinn-phong-exact", {"exponent": 1e8}),
        ("beckmann", {"alpha": 1e-4}), ("beckmann", {"alpha": 1e-2}), ("beckmann", {"alpha": 1.0}),
        ("lambert", {}),
    ])
    def test_degenerate_directions_finite_no_fp_errors(self, name, params):
        """Grazing (z = 1e-8 and 0), wi = wo, wi = -wo (on the horizon), full-sphere randoms: finite,
        >= 0, and no division by zero / overflow / invalid operation raised."""
        g = math.sqrt(1 - 1e-16)
        cases = [
            ([g, 0, 1e-8], [-g, 0, 1e-8]), ([g, 0, 1e-8], [g, 0, 1e-8]), ([g, 0, 1e-8], [0, g, 1e-8]),
            ([g, 0, 1e-8], [0, 0, 1]), ([1, 0, 0], [-1, 0, 0]), ([1, 0, 0], [1, 0, 0]), ([0, 0, 1], [0, 0, 1]),
            ([0.6, 0, 0.8], [0.6, 0, 0.8]), ([0.6, 0, 0.8], [-0.6, 0, -0.8]), ([0, 0, 1], [0, 0, -1]),
        ]
        wi = np.array([c[0] for c in cases], float)
        wo = np.array([c[1] for c in cases], float)
        rng = np.random.default_rng(RNG_SEED + 4)
        wi = np.concatenate([wi, random_sphere(rng, 2000)])
        wo = np.concatenate([wo, random_sphere(rng, 2000)])
        with np.errstate(divide="raise", over="raise", invalid="raise"):
            f = make_brdf(name, **params).eval(wi, wo)
        assert np.all(np.isfinite(f)) and np.all(f >= 0)
        np.testing.assert_array_equal(f[4:6], 0.0)  # on the horizon

    @pytest.mark.parametrize("name", ["phong", "modified-phong", "blinn-phong", "normalized-blinn-phong",
                                      "blinn-phong-exact", "beckmann"])
    def test_grazing_values_match_reference(self, name):
        """z = 1e-8 pairs (mirror, same, perpendicular): equal to the trig formula from their angles."""
        params = {"alpha": 0.3} if name == "beckmann" else {"exponent": 10.0}
        g = math.sqrt(1 - 1e-16)
        wi = np.array([[g, 0, 1e-8], [g, 0, 1e-8], [g, 0, 1e-8], [g, 0, 1e-8]])
        wo = np.array([[-g, 0, 1e-8], [g, 0, 1e-8], [0, g, 1e-8], [0.6, 0, 0.8]])
        (ti, pi_), (to, po) = angles(wi), angles(wo)
        want, tol = ref_f(name, {"kd": 0.0, "ks": 1.0, **params}, ti, pi_, to, po)
        got = make_brdf(name, **params).eval(wi, wo)
        # cos(theta) = 1e-8 is known to ~1e-16 absolute, i.e. 1e-8 relative (r.wo = 1e-16 in the third
        # pair is at the rounding level); ref_f's error bound (c^m at c -/+ COS_ABS_ERR, ANGLE_ABS_ERR / V
        # for Beckmann) covers exactly that
        assert np.all(np.abs(got - want) <= tol), (got, want)

    @pytest.mark.parametrize("name", ["blinn-phong", "normalized-blinn-phong", "blinn-phong-exact"])
    def test_exponent_zero_is_the_limit(self, name):
        """m = 0: lobe = normalisation * 1 everywhere above the horizon, equal to m -> 0+ (m = 1e-300,
        where c^m = exp(m log c) rounds to 1 for every c in (0, 1]); n.h > 0 whenever both are up."""
        rng = np.random.default_rng(RNG_SEED + 5)
        wi, wo = sph(*random_hemisphere(rng, 1000)), sph(*random_hemisphere(rng, 1000))
        f0 = make_brdf(name, exponent=0.0).eval_grey(wi, wo)
        np.testing.assert_allclose(f0, norm_ref(name, 0.0), rtol=NORM_RTOL)
        np.testing.assert_allclose(f0, make_brdf(name, exponent=1e-300).eval_grey(wi, wo), rtol=NORM_RTOL)

    @pytest.mark.parametrize("name", ["phong", "modified-phong"])
    def test_phong_exponent_zero_inside_the_mirror_cone(self, name):
        """Where r.wo > 0 the m = 0 lobe is normalisation * 1 and equals m = 1e-300."""
        rng = np.random.default_rng(RNG_SEED + 6)
        ti, pi_ = random_hemisphere(rng, 2000)
        to, po = random_hemisphere(rng, 2000)
        inside = cos_mirror_ref(ti, pi_, to, po) > 1e-3
        wi, wo = sph(ti, pi_)[inside], sph(to, po)[inside]
        f0 = make_brdf(name, exponent=0.0).eval_grey(wi, wo)
        np.testing.assert_allclose(f0, norm_ref(name, 0.0), rtol=NORM_RTOL)
        np.testing.assert_allclose(f0, make_brdf(name, exponent=1e-300).eval_grey(wi, wo), rtol=NORM_RTOL)

    @pytest.mark.parametrize("name", ["phong", "modified-phong"])
    def test_phong_exponent_zero_behind_the_mirror_cone(self, name):
        wi = np.array([0.8, 0.0, 0.6])
        wo = np.array([0.8, 0.0, 0.6])  # r = (-0.8, 0, 0.6), r.wo = -0.28
        limit = make_brdf(name, exponent=1e-300).eval_grey(wi, wo)
        assert limit == 0.0  # max(r.wo, 0)^m -> 0 as m -> 0+
        assert make_brdf(name, exponent=0.0).eval_grey(wi, wo) == limit

    @pytest.mark.parametrize("m", [1e6, 1e8])
    @pytest.mark.parametrize("t", [0.0, 1e-12, 1e-9])
    def test_huge_exponent_near_the_peak_phong(self, m, t):
        """wo at angle d from the mirror direction with 1 - cos d = t: lobe = exp(m log1p(-t))."""
        d = 2 * math.asin(math.sqrt(t / 2))
        rng = np.random.default_rng(RNG_SEED + 7)
        for _ in range(20):
            ti, pi_ = math.acos(rng.uniform(0.2, 1.0)), rng.uniform(0, 2 * math.pi)
            wi = sph(ti, pi_)
            r = sph(ti, pi_ + math.pi)
            e = sph(ti + math.pi / 2, pi_ + math.pi)  # unit, orthogonal to r, in the plane of incidence
            psi = rng.uniform(0, 2 * math.pi)
            e = math.cos(psi) * e + math.sin(psi) * np.cross(r, e)
            wo = math.cos(d) * r + math.sin(d) * e
            want = math.exp(m * math.log1p(-t))
            assert abs(Phong(exponent=m).eval_grey(wi, wo) - want) <= PEAK_RTOL * want
            np.testing.assert_allclose(ModifiedPhong(exponent=m).eval_grey(wi, wo),
                                       norm_ref("modified-phong", m) * want, rtol=PEAK_RTOL)

    @pytest.mark.parametrize("m", [1e6, 1e8])
    @pytest.mark.parametrize("t", [0.0, 1e-12, 1e-9])
    def test_huge_exponent_near_the_peak_blinn(self, m, t):
        """h at angle d from the normal with 1 - cos d = t, wo = 2 (wi.h) h - wi."""
        d = 2 * math.asin(math.sqrt(t / 2))
        rng = np.random.default_rng(RNG_SEED + 8)
        for _ in range(20):
            h = sph(d, rng.uniform(0, 2 * math.pi))
            wi = sph(math.acos(rng.uniform(0.2, 1.0)), rng.uniform(0, 2 * math.pi))
            wo = 2 * np.dot(wi, h) * h - wi
            want = math.exp(m * math.log1p(-t))
            assert abs(BlinnPhong(exponent=m).eval_grey(wi, wo) - want) <= PEAK_RTOL * want
            for cls, name in ((NormalizedBlinnPhong, "normalized-blinn-phong"), (BlinnPhongExact, "blinn-phong-exact")):
                np.testing.assert_allclose(cls(exponent=m).eval_grey(wi, wo), norm_ref(name, m) * want, rtol=PEAK_RTOL)

    @pytest.mark.parametrize("alpha", [1e-4, 1e-3, 1e-2, 0.1, 1.0])
    def test_beckmann_alpha_range_random_pairs(self, alpha):
        rng = np.random.default_rng(RNG_SEED + 9)
        wi, wo = random_sphere(rng, 3000), random_sphere(rng, 3000)
        with np.errstate(divide="raise", over="raise", invalid="raise"):
            f = Beckmann(alpha=alpha).eval(wi, wo)
        assert np.all(np.isfinite(f)) and np.all(f >= 0)


class TestParameterValidation:
    @pytest.mark.parametrize("name,params,word", [
        ("phong", {"exponent": -1.0}, "exponent"),
        ("modified-phong", {"exponent": float("nan")}, "exponent"),
        ("blinn-phong", {"exponent": float("inf")}, "exponent"),
        ("blinn-phong-exact", {"exponent": -1e-300}, "exponent"),
        ("normalized-blinn-phong", {"exponent": float("-inf")}, "exponent"),
        ("beckmann", {"alpha": 0.0}, "alpha"),
        ("beckmann", {"alpha": -0.1}, "alpha"),
        ("beckmann", {"alpha": float("nan")}, "alpha"),
        ("beckmann", {"alpha": float("inf")}, "alpha"),
        ("lambert", {"kd": -0.1}, "kd"),
        ("phong", {"kd": (0.1, -0.2, 0.3)}, "kd"),
        ("phong", {"ks": float("nan")}, "ks"),
        ("beckmann", {"ks": (0.1, float("inf"), 0.3)}, "ks"),
        ("phong", {"kd": (0.1, 0.2)}, "kd"),
        ("blinn-phong", {"ks": [0.1, 0.2, 0.3, 0.4]}, "ks"),
        ("lambert", {"kd": "grey"}, "kd"),
        ("lambert", {"exponent": 3}, "exponent"),
        ("phong", {"alpha": 0.1}, "alpha"),
        ("beckmann", {"exponent": 10.0}, "exponent"),
        ("blinn-phong", {"roughness": 0.1}, "roughness"),
    ])
    def test_bad_parameter_names_it(self, name, params, word):
        with pytest.raises(ValueError) as exc:
            make_brdf(name, **params)
        msg = str(exc.value)
        assert word in msg and name in msg and "\n" not in msg, msg

    def test_unknown_brdf_name(self):
        with pytest.raises(ValueError, match="cook-torrance") as exc:
            make_brdf("cook-torrance", exponent=3)
        for name in ALL_NAMES:  # lists the allowed names
            assert name in str(exc.value)

    @pytest.mark.parametrize("cls,params,word", [
        (Phong, {"exponent": -2.0}, "exponent"), (BlinnPhongExact, {"exponent": float("nan")}, "exponent"),
        (Beckmann, {"alpha": 0.0}, "alpha"), (Lambert, {"kd": (1.0, 2.0)}, "kd"),
        (ModifiedPhong, {"ks": -1.0}, "ks"),
    ])
    def test_classes_validate_too(self, cls, params, word):
        with pytest.raises(ValueError, match=word):
            cls(**params)

    def test_valid_edge_values_accepted(self):
        assert make_brdf("phong", exponent=0).exponent == 0.0
        assert make_brdf("blinn-phong", exponent=1e300).exponent == 1e300
        assert make_brdf("beckmann", alpha=1e-300).alpha == 1e-300
        assert make_brdf("lambert", kd=0).kd == (0.0, 0.0, 0.0)
        assert make_brdf("phong", kd=[0, 0.5, 1], ks=np.float32(0.25)).ks == (0.25, 0.25, 0.25)

    def test_string_colour_rejected(self):
        with pytest.raises(ValueError, match="kd"):
            make_brdf("lambert", kd="123")

    @pytest.mark.parametrize("name,params,word", [
        ("phong", {"exponent": "abc"}, "exponent"), ("blinn-phong", {"exponent": None}, "exponent"),
        ("beckmann", {"alpha": "rough"}, "alpha"), ("beckmann", {"alpha": None}, "alpha"),
    ])
    def test_non_numeric_scalar_parameter_named(self, name, params, word):
        with pytest.raises(ValueError, match=word):
            make_brdf(name, **params)

    def test_registry(self):
        assert set(BRDFS) == set(ALL_NAMES)
        for name in ALL_NAMES:
            b = make_brdf(name)
            assert type(b) is BRDFS[name] and b.name == name
            assert set(parameter_names(name)) >= {"kd", "ks"}


class TestVectorisedShapes:
    @pytest.mark.parametrize("name", ALL_NAMES)
    @pytest.mark.parametrize("shape", [(7,), (2, 5)])
    def test_shapes_and_elementwise(self, name, shape):
        rng = np.random.default_rng(RNG_SEED + 10)
        n = int(np.prod(shape))
        wi = random_sphere(rng, n).reshape(*shape, 3)
        wo = random_sphere(rng, n).reshape(*shape, 3)
        wi.reshape(-1, 3)[0] = [0.0, 0.0, 1.0]
        wo.reshape(-1, 3)[0] = [0.6, 0.0, 0.8]
        b = make_brdf(name, **default_params(name))
        f = b.eval(wi, wo)
        assert f.shape == (*shape, 3) and f.dtype == np.float64
        single = np.array([b.eval(x, y) for x, y in zip(wi.reshape(-1, 3), wo.reshape(-1, 3))]).reshape(f.shape)
        np.testing.assert_allclose(f, single, rtol=RECIPROCITY_RTOL, atol=0)
        np.testing.assert_array_equal(b.eval_grey(wi, wo), f[..., 1])

    @pytest.mark.parametrize("name", ALL_NAMES)
    def test_broadcasting(self, name):
        rng = np.random.default_rng(RNG_SEED + 11)
        b = make_brdf(name, **default_params(name))
        wi = sph(0.4, 1.0)  # (3,)
        wo = sph(*random_hemisphere(rng, 7))  # (7, 3)
        f = b.eval(wi, wo)
        assert f.shape == (7, 3)
        np.testing.assert_allclose(f, b.eval(np.broadcast_to(wi, wo.shape), wo), rtol=RECIPROCITY_RTOL, atol=0)
        np.testing.assert_allclose(b.eval(wo, wi), f, rtol=RECIPROCITY_RTOL, atol=0)  # and reciprocal
        wi2 = sph(*random_hemisphere(rng, 2)).reshape(2, 1, 3)
        wo2 = sph(*random_hemisphere(rng, 5))  # (5, 3) -> (2, 5, 3)
        f2 = b.eval(wi2, wo2)
        assert f2.shape == (2, 5, 3)
        np.testing.assert_allclose(f2[1, 3], b.eval(wi2[1, 0], wo2[3]), rtol=RECIPROCITY_RTOL, atol=0)
        assert b.eval([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]).shape == (3,)
        assert b.eval_grey(wi, wo).shape == (7,)
