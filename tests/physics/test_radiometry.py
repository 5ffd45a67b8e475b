"""lightlab.physics.radiometry: solid angles, irradiance closed forms and flux.

Every expected value comes from an independent closed form or from a brute-force integration
written here (dense Gauss-Legendre quadrature over the emitter's area, over its solid angle, or
over the sphere of directions), never from the code under test. A few tests also check identities
between the module's own functions (stated as such); they are extra, not the only check.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from lightlab.physics.radiometry import (
    flux_point,
    flux_spot_cosine,
    flux_spot_mitsuba,
    intensity_lambertian,
    irradiance_directional,
    irradiance_disk,
    irradiance_point,
    irradiance_polygon,
    irradiance_rectangle,
    irradiance_sphere,
    radiance_lambertian,
    solid_angle_cap,
    solid_angle_disk,
    solid_angle_polygon,
)

# A degenerate input must give a documented finite value, never a NaN/Inf born of 0/0: any numpy
# RuntimeWarning (divide by zero, invalid value) fails the test that triggers it.
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

# --------------------------------------------------------------------------------------------------
# Tolerances
# --------------------------------------------------------------------------------------------------

ROUNDING = 1e-12
"""Closed form against an independent closed form: both are float64 evaluations of a few dozen
operations (rounding ~1e-15); the factor of 1000 covers the mild cancellation some forms have
(e.g. Lambert's edge sum, whose terms exceed the result by the emitter's distance / size)."""

QUADRATURE = 1e-11
"""Closed form against brute-force Gauss-Legendre quadrature of a smooth (analytic) integrand. The
orders below were chosen so that doubling them changes the brute force by less than 1e-14; what is
left is numpy's ``leggauss`` itself (its nodes and weights carry relative errors ~1e-14) and rounding
in sums of up to ~1e5 terms. Worst error seen while writing these tests: 6e-14. Used relative to the
value, with the same bound relative to the emitter's unclipped scale (pi Le) as an absolute floor
where horizon clipping can make the value arbitrarily small."""

NEAR_LIMIT = 1e-9
"""Value at a distance 1e-10 (relative) from a limit against that limit: the first-order term
(1e-10 times an O(1) coefficient) plus the amplified rounding of a nearly singular geometry."""

RNG_SEED = 20240601


# --------------------------------------------------------------------------------------------------
# Brute-force integrators (independent of lightlab.physics.radiometry)
# --------------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _legendre(order: int) -> tuple[np.ndarray, np.ndarray]:
    return leggauss(order)


def gauss(order: int, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    t, w = _legendre(order)
    return 0.5 * (b - a) * t + 0.5 * (b + a), 0.5 * (b - a) * w


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def plane_frame(N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane orthogonal to N, with (e1, e2, N) right-handed."""
    N = unit(N)
    helper = np.array([1.0, 0.0, 0.0]) if abs(N[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = unit(np.cross(N, helper))
    return e1, np.cross(N, e1)


def lambert_integrand(Le, x, n, N):
    """Le cos(theta_x)+ cos(theta_e)+ / r^2, per unit emitter area, for emitter normal N."""

    def f(y):
        d = y - x
        r2 = np.sum(d * d, axis=-1)
        r = np.sqrt(r2)
        return Le * np.maximum(d @ n / r, 0.0) * np.maximum(-(d @ N) / r, 0.0) / r2

    return f


def signed_lambert_integrand(Le, x, n, N):
    """As lambert_integrand, without clipping the receiver's cosine (a smooth integrand)."""

    def f(y):
        d = y - x
        r2 = np.sum(d * d, axis=-1)
        return Le * (d @ n) * (-(d @ N)) / r2**2

    return f


def solid_angle_integrand(p, N):
    """|cos| / r^2 per unit area: the solid angle density of a planar surface with normal N."""

    def f(y):
        d = y - p
        r2 = np.sum(d * d, axis=-1)
        return np.abs(d @ N) / r2**1.5

    return f


def integrate_disk(f, centre, N, R, x=None, n=None, order=200):
    """Integral of f over the disk, or over its part where n . (y - x) >= 0.

    The (circular-segment) region is {P >= p0} in coordinates (P, Q) along / across the horizon
    line; P = R cos(psi), Q = R sin(psi) eta maps [0, psi0] x [-1, 1] onto it smoothly, so tensor
    Gauss-Legendre converges exponentially for a smooth f.
    """
    centre = np.asarray(centre, float)
    N = unit(N)
    if n is None:
        e1, e2 = plane_frame(N)
        psi0 = np.pi
    else:
        n = unit(n)
        tangential = n - (n @ N) * N
        if np.linalg.norm(tangential) < 1e-14:
            e1, e2 = plane_frame(N)
            psi0 = np.pi if n @ (centre - x) > 0 else 0.0
        else:
            slope = np.linalg.norm(tangential)
            e1 = tangential / slope
            e2 = np.cross(N, e1)
            p0 = -(n @ (centre - x)) / slope
            psi0 = np.arccos(np.clip(p0 / R, -1.0, 1.0))
    if psi0 == 0.0:
        return 0.0
    psi, w_psi = gauss(order, 0.0, psi0)
    eta, w_eta = gauss(order, -1.0, 1.0)
    P = R * np.cos(psi)[:, None]
    Q = R * np.sin(psi)[:, None] * eta[None, :]
    y = centre + P[..., None] * e1 + Q[..., None] * e2
    jacobian = (R * np.sin(psi)) ** 2
    return float(np.sum(w_psi[:, None] * w_eta[None, :] * jacobian[:, None] * f(y)))


def integrate_convex_polygon(f, vertices, x=None, n=None, order=48):
    """Integral of f over a convex planar polygon, or over its part where n . (y - x) >= 0.

    Slices perpendicular to the horizon line: for each coordinate P the slice is one interval in Q;
    the P range is split at every vertex and at the horizon, so that on each piece the slice ends
    are linear in P and tensor Gauss-Legendre is exact up to the smoothness of f.
    """
    V = np.asarray(vertices, float)
    g = V.mean(axis=0)
    N = unit(0.5 * np.sum(np.cross(V - g, np.roll(V - g, -1, axis=0)), axis=0))
    p0 = -np.inf
    if n is not None:
        n = unit(n)
        tangential = n - (n @ N) * N
        if np.linalg.norm(tangential) < 1e-14:
            if n @ (g - x) < 0:
                return 0.0
            n = None
        else:
            slope = np.linalg.norm(tangential)
            e1 = tangential / slope
            p0 = -(n @ (g - x)) / slope
    if n is None:
        e1, _ = plane_frame(N)
    e2 = np.cross(N, e1)
    P = (V - g) @ e1
    Qv = (V - g) @ e2
    cuts = np.unique(np.concatenate([P, [p0]] if np.isfinite(p0) else [P]))
    cuts = cuts[(cuts >= max(p0, P.min())) & (cuts <= P.max())]
    Pj, Qj = np.roll(P, -1), np.roll(Qv, -1)
    sloped = Pj != P
    t_ref, w_ref = _legendre(order)
    total = 0.0
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        ps, w_ps = gauss(order, lo, hi)
        # where each slice P = p meets each (non-vertical) edge
        s = (ps[:, None] - P[sloped]) / (Pj[sloped] - P[sloped])
        q = Qv[sloped] + s * (Qj[sloped] - Qv[sloped])
        hit = (s >= 0.0) & (s <= 1.0)
        q_lo = np.min(np.where(hit, q, np.inf), axis=1)
        q_hi = np.max(np.where(hit, q, -np.inf), axis=1)
        qq = 0.5 * (q_hi - q_lo)[:, None] * t_ref + 0.5 * (q_hi + q_lo)[:, None]
        wq = 0.5 * (q_hi - q_lo)[:, None] * w_ref
        y = g + ps[:, None, None] * e1 + qq[..., None] * e2
        total += np.sum(w_ps[:, None] * wq * f(y))
    return float(total)


def sphere_by_rings(Le, d, r, theta, order=120):
    """Le * integral of max(cos, 0) over the cone of a sphere, in polar coordinates about n.

    At polar angle t from the normal, the cone's directions form an arc of half-width
    psi(t) = arccos((cos g - cos t cos theta) / (sin t sin theta)); the azimuthal integral is then
    exact and the t integral runs over [|theta - g|, min(theta + g, pi/2)] with the substitution
    t = t1 + (t2 - t1)(1 - cos u)/2, which smooths the square-root ends of psi.
    """
    g = np.arcsin(r / d)
    t1, t2 = abs(theta - g), theta + g
    total = np.pi * np.sin(min(t1, np.pi / 2)) ** 2 if theta < g else 0.0
    if t1 < np.pi / 2:
        upper = min(t2, np.pi / 2)
        u_max = np.arccos(1.0 - 2.0 * (upper - t1) / (t2 - t1))
        u, w_u = gauss(order, 0.0, u_max)
        t = t1 + (t2 - t1) * (1.0 - np.cos(u)) / 2.0
        dt = (t2 - t1) / 2.0 * np.sin(u)
        c = (np.cos(g) - np.cos(t) * np.cos(theta)) / (np.sin(t) * np.sin(theta))
        psi = np.arccos(np.clip(c, -1.0, 1.0))
        total += np.sum(w_u * dt * np.cos(t) * np.sin(t) * 2.0 * psi)
    return Le * total


def sphere_by_surface(Le, x, n, centre, r, order=150):
    """Le * integral of cos_x cos_s / rho^2 over the sphere's visible cap (fully visible case)."""
    q = x - centre
    d = np.linalg.norm(q)
    axis = q / d
    e1, e2 = plane_frame(axis)
    beta, w_beta = gauss(order, 0.0, np.arccos(r / d))
    phi = 2.0 * np.pi * np.arange(2 * order) / (2 * order)  # periodic: trapezoid rule
    b, p = beta[:, None], phi[None, :]
    normal = np.sin(b)[..., None] * (np.cos(p)[..., None] * e1 + np.sin(p)[..., None] * e2) + np.cos(b)[
        ..., None
    ] * axis
    y = centre + r * normal
    d_xy = y - x
    rho2 = np.sum(d_xy * d_xy, axis=-1)
    rho = np.sqrt(rho2)
    cos_x = d_xy @ n / rho
    cos_s = -np.sum(normal * d_xy, axis=-1) / rho
    area = r * r * np.sin(b) * w_beta[:, None] * (2.0 * np.pi / (2 * order))
    return float(Le * np.sum(area * cos_x * cos_s / rho2))


def regular_polygon(centre, N, R, k, phase=0.0):
    e1, e2 = plane_frame(N)
    a = phase + 2.0 * np.pi * np.arange(k) / k
    return np.asarray(centre, float) + R * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)


def random_unit(rng, size=None):
    v = rng.normal(size=(3,) if size is None else (size, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --------------------------------------------------------------------------------------------------
# Solid angles
# --------------------------------------------------------------------------------------------------


class TestSolidAngleCap:
    def test_known_values(self):
        assert float(solid_angle_cap(0.0)) == 0.0
        np.testing.assert_allclose(solid_angle_cap(np.pi / 2), 2 * np.pi, rtol=ROUNDING)
        np.testing.assert_allclose(solid_angle_cap(np.pi), 4 * np.pi, rtol=ROUNDING)
        np.testing.assert_allclose(solid_angle_cap(np.pi / 3), np.pi, rtol=ROUNDING)

    def test_tiny_caps_keep_full_precision(self):
        # 2 pi (1 - cos a) = pi a^2 (1 - a^2/12 + a^4/360 - ...): the series is exact here.
        a = np.array([1e-12, 1e-8, 1e-5, 1e-3])
        series = np.pi * a**2 * (1 - a**2 / 12 + a**4 / 360)
        np.testing.assert_allclose(solid_angle_cap(a), series, rtol=ROUNDING)

    def test_against_quadrature(self):
        for a in [0.01, 0.3, 1.0, 2.0, 3.0]:
            t, w = gauss(40, 0.0, a)
            np.testing.assert_allclose(solid_angle_cap(a), 2 * np.pi * np.sum(w * np.sin(t)), rtol=QUADRATURE)

    def test_vectorised_and_invalid(self):
        assert solid_angle_cap(np.linspace(0, np.pi, 5)).shape == (5,)
        for bad in (-0.1, np.pi + 0.1, np.nan):
            with pytest.raises(ValueError):
                solid_angle_cap(bad)


class TestSolidAngleDisk:
    N = np.array([0.0, 0.0, 1.0])

    def test_on_axis_closed_form(self):
        h = np.logspace(-3, 4, 29)
        R = 0.7
        p = np.stack([np.zeros_like(h), np.zeros_like(h), h], axis=-1)
        s = np.sqrt(h * h + R * R)
        expected = 2 * np.pi * R * R / (s * (s + h))  # = 2 pi (1 - h/s), without cancellation
        np.testing.assert_allclose(solid_angle_disk(p, [0, 0, 0], self.N, R), expected, rtol=ROUNDING)

    @pytest.mark.parametrize(
        "L, r0",
        [
            (1.0, 0.5), (0.3, 0.5), (0.25, 0.999), (1.0, 1.0), (0.5, 1.5), (0.3, 2.0), (0.05, 3.0),
            (2.0, 3.0), (10.0, 5.0), (100.0, 1.0), (1e3, 10.0), (1e4, 3.0),
            # on either side of the switch from Paxton's form to ring quadrature (rim distance R)
            (np.sqrt(0.75), 0.5 - 1e-9), (np.sqrt(0.75), 0.5 + 1e-9), (1.0, 1.0 - 1e-9),
        ],
    )  # fmt: skip
    def test_off_axis_against_quadrature(self, L, r0):
        centre = np.array([0.3, -0.2, 0.5])
        N = unit([0.2, -0.4, 1.0])
        e1, e2 = plane_frame(N)
        R = 1.3
        p = centre + R * (L * N + r0 * e1)
        expected = integrate_disk(solid_angle_integrand(p, N), centre, N, R, order=150)
        np.testing.assert_allclose(solid_angle_disk(p, centre, N, R), expected, rtol=QUADRATURE)
        # Unsigned: the same from the mirror point behind the disk, and for either normal.
        mirror = centre + R * (-L * N + r0 * e2)
        np.testing.assert_allclose(solid_angle_disk(mirror, centre, -N, R), expected, rtol=QUADRATURE)

    def test_continuous_across_the_branch_switch(self):
        # Rim distance exactly R on one side, R (1 - 1e-13) on the other.
        L = 0.6
        r0 = 1.0 - np.sqrt(1.0 - L * L)
        p = np.array([[r0, 0.0, L], [r0 + 1e-13, 0.0, L]])
        a, b = solid_angle_disk(p, [0, 0, 0], self.N, 1.0)
        assert abs(a - b) <= ROUNDING * a

    def test_limits_at_the_plane(self):
        # Just above the interior the disk fills a hemisphere; just beside it, almost nothing.
        p = np.array([[0.5, 0.0, 1e-10], [2.0, 0.0, 1e-10]])
        inside, outside = solid_angle_disk(p, [0, 0, 0], self.N, 1.0)
        assert abs(inside - 2 * np.pi) <= NEAR_LIMIT
        assert 0.0 < outside <= NEAR_LIMIT

    def test_degenerate_inputs_are_zero(self):
        p = np.array([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        np.testing.assert_array_equal(solid_angle_disk(p, [0, 0, 0], self.N, 1.0), 0.0)
        assert float(solid_angle_disk([0, 0, 1], [0, 0, 0], self.N, 0.0)) == 0.0
        with pytest.raises(ValueError):
            solid_angle_disk([0, 0, 1], [0, 0, 0], self.N, -1.0)
        with pytest.raises(ValueError):
            solid_angle_disk([0, 0, 1], [0, 0, 0], [0, 0, 0], 1.0)

    def test_vectorised(self):
        rng = np.random.default_rng(RNG_SEED)
        p = rng.normal(size=(5, 3))
        out = solid_angle_disk(p, [0, 0, 0], self.N, 1.0)
        assert out.shape == (5,)
        for i in range(5):
            assert out[i] == pytest.approx(float(solid_angle_disk(p[i], [0, 0, 0], self.N, 1.0)), rel=ROUNDING)
        assert solid_angle_disk([0, 0, 1], np.zeros((4, 1, 3)), self.N, np.ones(3)).shape == (4, 3)


class TestSolidAnglePolygon:
    def test_cube_faces_from_the_centre(self):
        # The six faces of a cube tile the sphere of directions seen from its centre.
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
        faces = []
        for axis in range(3):
            for sign in (-1.0, 1.0):
                face = np.insert(corners, axis, sign, axis=1)
                faces.append(face)
        omega = solid_angle_polygon([0, 0, 0], np.array(faces))
        np.testing.assert_allclose(omega, 4 * np.pi / 6, rtol=ROUNDING)
        np.testing.assert_allclose(np.sum(omega), 4 * np.pi, rtol=ROUNDING)

    def test_square_seen_from_a_corner_normal(self):
        # A unit square at height 1 over a corner is a quarter of a face of the cube of side 2
        # centred on the viewpoint: (4 pi / 6) / 4.
        square = [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]
        np.testing.assert_allclose(solid_angle_polygon([0, 0, 0], square), 4 * np.pi / 24, rtol=ROUNDING)

    def test_random_convex_polygons_against_quadrature(self):
        rng = np.random.default_rng(RNG_SEED)
        for _ in range(8):
            N = random_unit(rng)
            centre = rng.normal(size=3)
            V = regular_polygon(centre, N, rng.uniform(0.5, 1.5), int(rng.integers(3, 7)), rng.uniform(0, 6))
            p = centre + rng.uniform(0.3, 3.0) * rng.choice([-1, 1]) * N + 0.7 * rng.normal(size=3)
            Nv = unit(np.cross(V[1] - V[0], V[2] - V[0]))
            expected = integrate_convex_polygon(solid_angle_integrand(p, Nv), V, order=40)
            np.testing.assert_allclose(solid_angle_polygon(p, V), expected, rtol=QUADRATURE)
            np.testing.assert_allclose(solid_angle_polygon(p, V[::-1]), expected, rtol=QUADRATURE)

    def test_non_convex_l_shape(self):
        L_shape = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]], float)
        pieces = [
            np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], float),
            np.array([[0, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]], float),
        ]
        N = np.array([0.0, 0.0, 1.0])
        for p in ([1.7, 1.6, 0.5], [0.5, 0.5, -0.8], [-1.0, 3.0, 2.0]):
            p = np.array(p)
            expected = sum(integrate_convex_polygon(solid_angle_integrand(p, N), piece) for piece in pieces)
            np.testing.assert_allclose(solid_angle_polygon(p, L_shape), expected, rtol=QUADRATURE)

    def test_far_field_is_projected_area_over_d2(self):
        square = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * 0.5
        d = 1e4
        direction = unit([0.3, 0.1, 1.0])
        omega = float(solid_angle_polygon(d * direction, square))
        # Omega = A cos / d^2 (1 + O((size/d)^2)).
        assert omega == pytest.approx(1.0 * direction[2] / d**2, rel=1e-7)

    def test_degenerate_inputs_are_zero(self):
        square = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
        in_plane = np.array([[0, 0, 0], [0.5, 0.2, 0], [3, 0, 0], [1, 1, 0]], float)
        np.testing.assert_array_equal(solid_angle_polygon(in_plane, square), 0.0)
        flat = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
        assert float(solid_angle_polygon([0, 1, 1], flat)) == 0.0
        with pytest.raises(ValueError):
            solid_angle_polygon([0, 0, 1], square[:2])

    def test_vectorised(self):
        square = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
        p = np.random.default_rng(RNG_SEED).normal(size=(5, 3))
        assert solid_angle_polygon(p, square).shape == (5,)
        assert solid_angle_polygon([0, 0, 1], np.broadcast_to(square, (5, 4, 3))).shape == (5,)


# --------------------------------------------------------------------------------------------------
# Point and directional sources, Lambertian surfaces
# --------------------------------------------------------------------------------------------------


class TestPointSource:
    def test_inverse_square_and_cosine_laws(self):
        d = np.logspace(-2, 2, 17)[:, None]
        theta = np.deg2rad(np.arange(0, 90))[None, :]
        I = 7.5
        n = unit([0.2, -0.5, 0.8])
        e1, e2 = plane_frame(n)
        azimuth = 0.37
        to_light = np.sin(theta)[..., None] * (np.cos(azimuth) * e1 + np.sin(azimuth) * e2) + np.cos(theta)[
            ..., None
        ] * n
        x = np.array([1.0, 2.0, -3.0])
        light = x + d[..., None] * to_light
        E = irradiance_point(I, light, x, n)
        assert E.shape == (17, 90)
        np.testing.assert_allclose(E, I * np.cos(theta) / d**2, rtol=ROUNDING)

    def test_back_facing_and_grazing(self):
        E = irradiance_point(1.0, [[0, 0, -1], [1, 0, -1e-3], [1, 0, 0]], [0, 0, 0], [0, 0, 1])
        np.testing.assert_array_equal(E, 0.0)

    def test_unnormalised_normal_and_singularity(self):
        assert float(irradiance_point(4.0, [0, 0, 2], [0, 0, 0], [0, 0, 5])) == pytest.approx(1.0, rel=ROUNDING)
        # documented singular limit: capped at the largest float, never inf (the "no Inf" rule)
        assert float(irradiance_point(4.0, [0, 0, 0], [0, 0, 0], [0, 0, 1])) == np.finfo(float).max
        # I / d^2 beyond the float range (d^2 underflows to 0 at d = 1e-200): capped, no inf, no overflow,
        # division or invalid warning (underflow of the squares is harmless: it is what is being capped)
        with np.errstate(over="raise", divide="raise", invalid="raise"):
            assert float(irradiance_point(4.0, [0, 0, 1e-200], [0, 0, 0], [0, 0, 1])) == np.finfo(float).max
        assert float(irradiance_point(0.0, [0, 0, 0], [0, 0, 0], [0, 0, 1])) == 0.0
        with pytest.raises(ValueError):
            irradiance_point(1.0, [0, 0, 1], [0, 0, 0], [0, 0, 0])

    def test_vectorised(self):
        x = np.random.default_rng(RNG_SEED).normal(size=(5, 3))
        assert irradiance_point(1.0, [0, 0, 10], x, [0, 0, 1]).shape == (5,)
        assert irradiance_point(np.ones(5), [0, 0, 10], [0, 0, 0], [0, 0, 1]).shape == (5,)


class TestDirectionalSource:
    def test_direction_is_the_direction_of_travel(self):
        theta = np.deg2rad(np.arange(0, 90))
        travel = np.stack([np.sin(theta), np.zeros_like(theta), -np.cos(theta)], axis=-1)  # downwards
        np.testing.assert_allclose(irradiance_directional(2.0, travel, [0, 0, 1]), 2.0 * np.cos(theta), rtol=ROUNDING)
        # The same light seen by a ceiling (normal down) comes from behind it.
        np.testing.assert_array_equal(irradiance_directional(2.0, travel, [0, 0, -1]), 0.0)

    def test_unnormalised_and_invalid(self):
        assert float(irradiance_directional(1.0, [0, 0, -10], [0, 0, 3])) == pytest.approx(1.0, rel=ROUNDING)
        with pytest.raises(ValueError):
            irradiance_directional(1.0, [0, 0, 0], [0, 0, 1])


class TestLambertian:
    def test_reflected_radiance_conserves_energy(self):
        # The exitance pi L of a Lambertian reflector equals rho E: integrate L cos over the hemisphere.
        rho, E = 0.8, 3.0
        L = float(radiance_lambertian(rho, E))
        mu, w = gauss(20, 0.0, 1.0)  # mu = cos(theta), d omega = 2 pi d mu
        np.testing.assert_allclose(2 * np.pi * np.sum(w * L * mu), rho * E, rtol=QUADRATURE)

    def test_intensity_is_a_clipped_cosine(self):
        theta = np.linspace(0, np.pi, 181)
        I = intensity_lambertian(2.0, theta)
        np.testing.assert_allclose(I, 2.0 * np.maximum(np.cos(theta), 0.0), rtol=ROUNDING, atol=0)
        np.testing.assert_array_equal(I[theta > np.pi / 2], 0.0)

    def test_intensity_of_a_lambertian_disk(self):
        # A small uniform disk of radiance Le and area A has I(theta) = Le A cos(theta): compare the
        # far-field irradiance of irradiance_disk with the point source of that intensity.
        Le, R, d = 2.0, 0.01, 100.0
        A = np.pi * R * R
        for theta in np.deg2rad([0, 30, 60, 85]):
            x = d * np.array([np.sin(theta), 0.0, np.cos(theta)])
            n = -x / d
            I = float(intensity_lambertian(Le * A, theta))
            E_disk = float(irradiance_disk(Le, x, n, [0, 0, 0], [0, 0, 1], R))
            assert E_disk == pytest.approx(I / d**2, rel=(R / d) ** 2 * 10)


# --------------------------------------------------------------------------------------------------
# Area emitters
# --------------------------------------------------------------------------------------------------


def parallel_disk_closed_form(Le, a, h, R):
    """Howell's element-to-parallel-disk factor (times pi Le), in a cancellation-free form.

    E = (pi Le / 2) [1 - (h^2 + a^2 - R^2) / w], w = sqrt((h^2 + a^2 + R^2)^2 - 4 a^2 R^2)
      = (pi Le / 2) (w + X) / w with X = R^2 - a^2 - h^2 and w + X = 4 R^2 h^2 / (w - X).
    """
    w = np.sqrt((h * h + (a - R) ** 2) * (h * h + (a + R) ** 2))
    X = (R - a) * (R + a) - h * h
    w_plus_X = np.where(X >= 0, w + X, 4 * R * R * h * h / np.where(X >= 0, 1.0, w - X))
    return np.pi * Le / 2 * w_plus_X / w


class TestDiskIrradiance:
    N = np.array([0.0, 0.0, 1.0])

    def test_on_axis_closed_form(self):
        h = np.logspace(-3, 3, 25)
        R, Le = 0.8, 3.0
        x = np.stack([np.zeros_like(h), np.zeros_like(h), h], axis=-1)
        expected = np.pi * Le * R * R / (h * h + R * R)
        np.testing.assert_allclose(irradiance_disk(Le, x, -self.N, [0, 0, 0], self.N, R), expected, rtol=ROUNDING)

    def test_parallel_receiver_off_axis_closed_form(self):
        a = np.array([0.0, 0.3, 0.9, 1.0, 1.1, 2.0, 10.0])[:, None]
        h = np.array([1e-6, 1e-3, 0.1, 1.0, 10.0, 1e3])[None, :]
        x = np.stack(np.broadcast_arrays(a, 0.0 * a, h), axis=-1)
        E = irradiance_disk(1.0, x, -self.N, [0, 0, 0], self.N, 1.0)
        np.testing.assert_allclose(E, parallel_disk_closed_form(1.0, a, h, 1.0), rtol=ROUNDING)

    def test_tilted_receivers_against_quadrature(self):
        # Random disks, receivers and normals; the set covers the fully visible, horizon-cut and
        # hidden cases (checked below), each against brute-force integration over the disk.
        rng = np.random.default_rng(RNG_SEED)
        kinds = set()
        for _ in range(24):
            centre, N, R = rng.normal(size=3), random_unit(rng), rng.uniform(0.3, 2.0)
            e1, e2 = plane_frame(N)
            x = centre + rng.uniform(0.3, 3.0) * R * N + R * (rng.normal() * e1 + rng.normal() * e2)
            n = random_unit(rng)
            Le = rng.uniform(0.5, 5.0)
            expected = integrate_disk(lambert_integrand(Le, x, n, N), centre, N, R, x, n, order=120)
            scale = np.pi * Le
            got = float(irradiance_disk(Le, x, n, centre, N, R))
            assert abs(got - expected) <= QUADRATURE * max(expected, scale), (got, expected)
            d0, A = n @ (centre - x), R * np.linalg.norm(n - (n @ N) * N)
            kinds.add("full" if d0 >= A else "cut" if d0 > -A else "hidden")
        assert kinds == {"full", "cut", "hidden"}

    @pytest.mark.parametrize("tilt_deg", [0.0, 30.0, 89.0, 90.0, 100.0, 150.0])
    def test_on_axis_tilted_receiver(self, tilt_deg):
        t = np.deg2rad(tilt_deg)
        n = np.array([np.sin(t), 0.0, -np.cos(t)])
        x = np.array([0.0, 0.0, 0.7])
        expected = integrate_disk(lambert_integrand(1.0, x, n, self.N), [0, 0, 0], self.N, 1.0, x, n)
        got = float(irradiance_disk(1.0, x, n, [0, 0, 0], self.N, 1.0))
        assert abs(got - expected) <= QUADRATURE * max(expected, np.pi)

    def test_horizon_cut_near_the_rim(self):
        # Close to the rim area quadrature is impractical, but E(n) - E(-n) is the signed integral
        # of cos_x cos_e / r^2 over the whole disk, smooth in polar coordinates (rho, phi) about the
        # receiver's foot point F (inside the disk): there the rho integral is elementary,
        #   int_0^rho_o [rho (n.e) - h n_N] h rho / (rho^2 + h^2)^2 d rho
        #     = (n.e) [atan(rho_o/h) - h rho_o / (rho_o^2 + h^2)] / 2 - n_N rho_o^2 / (2 (rho_o^2 + h^2)),
        # and the phi integral of a smooth periodic function is done by the trapezoid rule. The two
        # horizon-cut evaluations use complementary arcs and chords.
        for x, n in [
            ([0.97, 0.1, 0.04], [0.0, 1.0, -0.2]),
            ([0.5, 0.0, 0.3], [1.0, 0.0, 0.0]),
            ([0.8, 0.2, 0.2], [-1.0, 0.0, 0.5]),
            ([0.999, 0.0, 1e-3], [1.0, 0.2, -0.3]),
            ([0.0, 0.9999, 1e-6], [0.1, 1.0, -0.1]),
        ]:
            x, n = np.array(x), unit(n)
            h, F = x[2], np.array([x[0], x[1], 0.0])
            phi = 2 * np.pi * np.arange(20000) / 20000
            e = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=-1)
            b = e @ F  # rho_o solves |F + rho e| = 1
            rho_o = -b + np.sqrt(b * b + 1.0 - F @ F)
            g = (e @ n) * (np.arctan(rho_o / h) - h * rho_o / (rho_o**2 + h * h)) / 2 - n[2] * rho_o**2 / (
                2 * (rho_o**2 + h * h)
            )
            signed = np.mean(g) * 2 * np.pi
            E_plus = float(irradiance_disk(1.0, x, n, [0, 0, 0], self.N, 1.0))
            E_minus = float(irradiance_disk(1.0, x, -n, [0, 0, 0], self.N, 1.0))
            assert E_plus > 0 and E_minus > 0
            assert abs((E_plus - E_minus) - signed) <= QUADRATURE * np.pi, (E_plus - E_minus, signed)

    def test_limit_at_the_rim(self):
        # At height h above the rim, a receiver facing the disk sees (pi/2)(1 - h/sqrt(h^2 + 4)).
        for h in [1e-4, 1e-7, 1e-10]:
            E = float(irradiance_disk(1.0, [1.0, 0.0, h], -self.N, [0, 0, 0], self.N, 1.0))
            assert E == pytest.approx(np.pi / 2 * (1 - h / np.sqrt(h * h + 4)), rel=ROUNDING)

    def test_inscribed_polygon_agrees(self):
        # Cross-check of the two emitters' conventions (both emit along their normal): a regular
        # k-gon inscribed in the disk misses a fraction ~ (2 pi / k)^2 / 6 of its area.
        k = 2048
        centre, N = np.array([0.2, 0.1, -0.3]), unit([0.3, -0.2, 1.0])
        V = regular_polygon(centre, N, 1.0, k)
        for x, n in [([0.5, 0.3, 1.0], [0.0, 0.0, -1.0]), ([1.5, -0.5, 0.2], [-1.0, 0.2, 0.1])]:
            disk = float(irradiance_disk(1.0, x, n, centre, N, 1.0))
            poly = float(irradiance_polygon(1.0, x, n, V))
            assert poly == pytest.approx(disk, rel=10 * (2 * np.pi / k) ** 2)

    def test_degenerate_inputs_are_zero(self):
        x = np.array(
            [
                [0.0, 0.0, -1.0],  # behind
                [0.5, 0.0, 0.0],  # in the disk's plane, inside
                [1.0, 0.0, 0.0],  # exactly on the rim
                [2.0, 0.0, 0.0],  # in the plane, outside
            ]
        )
        np.testing.assert_array_equal(irradiance_disk(1.0, x, [0, 0, -1], [0, 0, 0], self.N, 1.0), 0.0)
        # Entirely below the receiver's horizon; zero radius.
        assert float(irradiance_disk(1.0, [3, 0, 1], [1, 0, 0], [0, 0, 0], self.N, 1.0)) == 0.0
        assert float(irradiance_disk(1.0, [0, 0, 1], [0, 0, -1], [0, 0, 0], self.N, 0.0)) == 0.0
        with pytest.raises(ValueError):
            irradiance_disk(1.0, [0, 0, 1], [0, 0, -1], [0, 0, 0], self.N, -1.0)

    def test_vectorised(self):
        rng = np.random.default_rng(RNG_SEED)
        x = rng.normal(size=(5, 3)) + [0, 0, 2]
        n = random_unit(rng, 5)
        E = irradiance_disk(1.0, x, n, [0, 0, 0], self.N, 1.0)
        assert E.shape == (5,)
        for i in range(5):
            assert E[i] == pytest.approx(float(irradiance_disk(1.0, x[i], n[i], [0, 0, 0], self.N, 1.0)), rel=ROUNDING)
        assert irradiance_disk(np.ones(5), [0, 0, 1], [0, 0, -1], [0, 0, 0], self.N, 1.0).shape == (5,)


def corner_rectangle_closed_form(Le, a, b, c):
    """pi Le times Howell's factor from an element on a corner's normal to a parallel a x b
    rectangle at distance c: F = (1/2pi)[A/sqrt(1+A^2) atan(B/sqrt(1+A^2)) + (A <-> B)]."""
    A, B = a / c, b / c
    sA, sB = np.sqrt(1 + A * A), np.sqrt(1 + B * B)
    return Le / 2 * (A / sA * np.arctan(B / sA) + B / sB * np.arctan(A / sB))


class TestPolygonIrradiance:
    def test_parallel_rectangle_corner_closed_form(self):
        for a, b, c in [(1.0, 2.0, 1.0), (0.1, 0.1, 10.0), (5.0, 0.5, 0.2), (1.0, 1.0, 1e-3)]:
            # vertices counter-clockwise seen from below: the rectangle emits downwards (-z)
            V = np.array([[0, 0, c], [0, b, c], [a, b, c], [a, 0, c]], float)
            E = float(irradiance_polygon(2.0, [0, 0, 0], [0, 0, 1], V))
            assert E == pytest.approx(corner_rectangle_closed_form(2.0, a, b, c), rel=ROUNDING)

    def test_orientation_convention(self):
        # Emits along (v1 - v0) x (v2 - v0): the same square lights one side only.
        V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)  # normal +z
        above = float(irradiance_polygon(1.0, [0.5, 0.5, 1.0], [0, 0, -1], V))
        below = float(irradiance_polygon(1.0, [0.5, 0.5, -1.0], [0, 0, 1], V))
        assert above > 0 and below == 0.0
        reversed_below = float(irradiance_polygon(1.0, [0.5, 0.5, -1.0], [0, 0, 1], V[::-1]))
        assert reversed_below == pytest.approx(above, rel=ROUNDING)

    def test_random_convex_polygons_against_quadrature(self):
        rng = np.random.default_rng(RNG_SEED + 1)
        kinds = set()
        for _ in range(16):
            N = random_unit(rng)
            centre = rng.normal(size=3)
            V = regular_polygon(centre, N, rng.uniform(0.5, 1.5), int(rng.integers(3, 7)), rng.uniform(0, 6))
            e1, e2 = plane_frame(N)
            x = centre + rng.uniform(0.3, 2.0) * N + rng.normal() * e1 + rng.normal() * e2
            n = random_unit(rng)
            expected = integrate_convex_polygon(lambert_integrand(1.5, x, n, N), V, x, n, order=40)
            got = float(irradiance_polygon(1.5, x, n, V))
            assert abs(got - expected) <= QUADRATURE * max(expected, 1.5 * np.pi), (got, expected)
            d = (V - x) @ n
            kinds.add("full" if d.min() >= 0 else "hidden" if d.max() < 0 else "cut")
        assert kinds == {"full", "cut", "hidden"}

    def test_vertex_exactly_on_the_horizon(self):
        V = np.array([[0, 0, 1], [0, 1, 1], [1, 1, 1], [1, 0, 1]], float)  # emits downwards
        x = np.array([0.0, 0.0, 0.0])
        n = unit([1.0, -1.0, 0.0])  # the horizon plane contains the vertices (0,0,1) and (1,1,1)
        N = np.array([0.0, 0.0, -1.0])
        expected = integrate_convex_polygon(lambert_integrand(1.0, x, n, N), V, x, n)
        assert float(irradiance_polygon(1.0, x, n, V)) == pytest.approx(expected, rel=QUADRATURE)

    def test_non_convex_l_shape_with_horizon_cut(self):
        # Emits downwards; the last receiver's horizon cuts off the ends of both arms of the L
        # separately (four crossings).
        L_shape = np.array([[0, 0, 1], [0, 2, 1], [1, 2, 1], [1, 1, 1], [2, 1, 1], [2, 0, 1]], float)
        pieces = [
            np.array([[0, 0, 1], [0, 1, 1], [2, 1, 1], [2, 0, 1]], float),
            np.array([[0, 1, 1], [0, 2, 1], [1, 2, 1], [1, 1, 1]], float),
        ]
        N = np.array([0.0, 0.0, -1.0])
        receivers = [([0.5, 0.5, 0.0], [0, 0, 1]), ([1.6, 1.7, 0.3], [-1.0, -1.0, 0.4]), ([1.5, 1.5, 0.5], [1.0, 1.0, 0.3])]
        for x, n in receivers:
            x, n = np.array(x, float), unit(n)
            expected = sum(integrate_convex_polygon(lambert_integrand(1.0, x, n, N), piece, x, n) for piece in pieces)
            got = float(irradiance_polygon(1.0, x, n, L_shape))
            assert abs(got - expected) <= QUADRATURE * max(expected, np.pi)
        d = (L_shape - x) @ n
        assert np.sum((d >= 0) != (np.roll(d, -1) >= 0)) == 4

    def test_star_polygon_with_several_horizon_crossings(self):
        # A five-pointed star whose horizon line runs through two points but not the core: the
        # clipped region is two separate pieces (four crossings). Brute force over the fan of
        # (convex) triangles from the star's centre.
        k = 10
        N = unit([0.1, 0.2, 1.0])
        e1, e2 = plane_frame(N)
        angles = np.deg2rad(54.0 + 36.0 * np.arange(k))
        radii = np.where(np.arange(k) % 2 == 0, 1.5, 0.4)
        V = (radii * np.cos(angles))[:, None] * e1 + (radii * np.sin(angles))[:, None] * e2
        x = 0.5 * N + 0.8 * e2
        for n in [unit(e2 + 0.05 * N), unit(-e2 + 0.1 * N), unit(e2 + 0.2 * e1 + 0.1 * N)]:
            crossings = np.sum(((V - x) @ n >= 0) != (np.roll(V - x, -1, axis=0) @ n >= 0))
            assert crossings == 4
            fan = [np.array([np.zeros(3), V[i], V[(i + 1) % k]]) for i in range(k)]
            expected = sum(integrate_convex_polygon(lambert_integrand(1.0, x, n, N), t, x, n, order=32) for t in fan)
            got = float(irradiance_polygon(1.0, x, n, V))
            assert abs(got - expected) <= QUADRATURE * max(expected, np.pi)

    def test_rectangle_convenience(self):
        c, u, v = np.array([0.2, 0.3, 2.0]), np.array([0.5, 0.1, 0.0]), np.array([-0.1, 0.4, 0.2])
        V = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
        N = unit(np.cross(u, v))  # the documented emission side
        x_lit = c + 1.5 * N + [0.3, 0, 0]
        n_lit = unit(-N + [0.3, 0.2, 0.0])
        expected = integrate_convex_polygon(lambert_integrand(1.0, x_lit, n_lit, N), V, x_lit, n_lit)
        got = float(irradiance_rectangle(1.0, x_lit, n_lit, c, u, v))
        assert got == pytest.approx(expected, rel=QUADRATURE)
        assert float(irradiance_rectangle(1.0, c - 1.5 * N, N, c, u, v)) == 0.0  # behind

    def test_far_field_is_a_lambertian_point(self):
        # E d^2 -> Le A cos(theta_e) cos(theta_x) as d -> infinity, with relative error O((size/d)^2).
        V = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * 0.5  # area 1, normal +z
        d = 1e3
        omega = unit([0.3, -0.4, 1.0])
        n = unit(-omega + [0.2, 0.1, 0.0])
        E = float(irradiance_polygon(2.0, d * omega, n, V))
        assert E * d * d == pytest.approx(2.0 * omega[2] * (-omega @ n), rel=10 / d**2)

    def test_degenerate_inputs_are_zero(self):
        V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
        x = np.array([[0.5, 0.5, 0.0], [1.0, 0.5, 0.0], [0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.5, 0.5, -1.0]])
        np.testing.assert_array_equal(irradiance_polygon(1.0, x, [0, 0, -1], V), 0.0)
        np.testing.assert_array_equal(irradiance_polygon(1.0, x, [1, 0, 0], V), 0.0)
        flat = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
        assert float(irradiance_polygon(1.0, [0, 1, 1], [0, -1, -1], flat)) == 0.0
        below = float(irradiance_polygon(1.0, [0.5, 0.5, 1.0], [0, 0, 1], V))  # facing away from it
        assert below == 0.0
        with pytest.raises(ValueError):
            irradiance_polygon(1.0, [0, 0, 1], [0, 0, -1], V[:2])

    def test_vectorised(self):
        V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
        rng = np.random.default_rng(RNG_SEED)
        x = rng.normal(size=(5, 3)) + [0, 0, 2]
        n = random_unit(rng, 5)
        E = irradiance_polygon(1.0, x, n, V)
        assert E.shape == (5,)
        for i in range(5):
            assert E[i] == pytest.approx(float(irradiance_polygon(1.0, x[i], n[i], V)), rel=ROUNDING)
        assert irradiance_polygon(1.0, [0.5, 0.5, 1], [0, 0, -1], np.broadcast_to(V, (5, 4, 3))).shape == (5,)
        assert irradiance_rectangle(1.0, x, n, [0, 0, 0], [1, 0, 0], [0, 1, 0]).shape == (5,)


class TestSphereIrradiance:
    def test_fully_visible_is_a_point_source(self):
        # E = pi Le (r/d)^2 cos(theta): the point source of intensity pi r^2 Le, at every distance.
        rng = np.random.default_rng(RNG_SEED)
        Le, r = 1.7, 0.4
        for d in [0.41, 0.5, 1.0, 10.0, 1e3, 1e6]:
            gamma = np.arcsin(r / d)
            theta = rng.uniform(0, np.pi / 2 - gamma)
            n = np.array([np.sin(theta), 0.0, np.cos(theta)])
            centre = np.array([0.0, 0.0, d])
            E = float(irradiance_sphere(Le, [0, 0, 0], n, centre, r))
            point = float(irradiance_point(np.pi * r * r * Le, centre, [0, 0, 0], n))
            assert E == pytest.approx(point, rel=ROUNDING)
            assert E == pytest.approx(np.pi * Le * (r / d) ** 2 * np.cos(theta), rel=ROUNDING)

    def test_fully_visible_against_surface_quadrature(self):
        for d, theta in [(1.5, 0.2), (3.0, 1.0), (1.1, 0.1)]:
            n = np.array([np.sin(theta), 0.0, np.cos(theta)])
            x, centre = np.zeros(3), np.array([0.0, 0.0, d])
            expected = sphere_by_surface(2.0, x, n, centre, 1.0)
            assert float(irradiance_sphere(2.0, x, n, centre, 1.0)) == pytest.approx(expected, rel=QUADRATURE)

    @pytest.mark.parametrize("d", [1.0001, 1.1, 2.0, 5.0])
    def test_horizon_cut_against_quadrature(self, d):
        gamma = np.arcsin(1.0 / d)
        thetas = np.linspace(np.pi / 2 - gamma, np.pi / 2 + gamma, 13)[1:-1]
        n = np.stack([np.sin(thetas), np.zeros_like(thetas), np.cos(thetas)], axis=-1)
        E = irradiance_sphere(1.0, [0, 0, 0], n, [0, 0, d], 1.0)
        expected = np.array([sphere_by_rings(1.0, d, 1.0, t) for t in thetas])
        np.testing.assert_allclose(E, expected, rtol=QUADRATURE, atol=QUADRATURE * np.pi)

    def test_continuous_at_the_horizon_boundaries(self):
        d = 2.0
        gamma = np.arcsin(1.0 / d)
        for boundary in (np.pi / 2 - gamma, np.pi / 2 + gamma):
            t = boundary + np.array([-1e-12, 1e-12])
            n = np.stack([np.sin(t), np.zeros(2), np.cos(t)], axis=-1)
            a, b = irradiance_sphere(1.0, [0, 0, 0], n, [0, 0, d], 1.0)
            assert abs(a - b) <= 1e-11

    def test_far_horizon_cut_tends_to_the_point_source(self):
        # Far away the cut band (|cos theta| < r/d) is narrow and E -> pi r^2 Le max(cos, 0) / d^2.
        d, r = 1e4, 1.0
        theta = np.pi / 2 - 0.5 * r / d
        n = np.array([np.sin(theta), 0.0, np.cos(theta)])
        E = float(irradiance_sphere(1.0, [0, 0, 0], n, [0, 0, d], r))
        point = np.pi * r * r * np.cos(theta) / d**2
        assert abs(E - point) <= (r / d) * np.pi * r * r / d**2  # the band's width times its scale

    def test_receiver_on_the_surface_and_inside(self):
        theta = np.deg2rad([0, 45, 90, 135, 180])
        n = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], axis=-1)
        E = irradiance_sphere(1.0, [0, 0, 0], n, [0, 0, 1], 1.0)
        np.testing.assert_allclose(E, np.pi / 2 * (1 + np.cos(theta)), rtol=ROUNDING, atol=ROUNDING)
        assert float(irradiance_sphere(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 0.5], 1.0)) == 0.0  # inside
        assert float(irradiance_sphere(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 0], 1.0)) == 0.0  # centre
        assert float(irradiance_sphere(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 1], 0.0)) == 0.0  # no radius
        assert float(irradiance_sphere(1.0, [0, 0, 0], [0, 0, -1], [0, 0, 3], 1.0)) == 0.0  # below
        with pytest.raises(ValueError):
            irradiance_sphere(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 3], -1.0)

    def test_equals_the_disk_spanning_its_cone(self):
        # Identity between two code paths: a Lambertian sphere and the disk through its circle of
        # tangency (facing the receiver) fill the same cone, so they give the same irradiance for
        # every receiver orientation, horizon-cut included.
        rng = np.random.default_rng(RNG_SEED)
        for _ in range(10):
            centre, r = rng.normal(size=3) * 2, rng.uniform(0.2, 1.0)
            x = centre + random_unit(rng) * r * rng.uniform(1.05, 5.0)
            n = random_unit(rng)
            q = centre - x
            d = np.linalg.norm(q)
            cos2 = 1 - (r / d) ** 2
            disk = irradiance_disk(1.3, x, n, x + q * cos2, -q, r * np.sqrt(cos2))
            sphere = irradiance_sphere(1.3, x, n, centre, r)
            assert abs(float(sphere) - float(disk)) <= ROUNDING * np.pi * 1.3

    def test_vectorised(self):
        rng = np.random.default_rng(RNG_SEED)
        x = rng.normal(size=(5, 3)) * 0.3
        n = random_unit(rng, 5)
        assert irradiance_sphere(1.0, x, n, [0, 0, 3], 1.0).shape == (5,)
        assert irradiance_sphere(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 3], np.ones((2, 5))).shape == (2, 5)


class TestScaleInvariance:
    @pytest.mark.parametrize("scale", [1e-150, 1e-3, 1e3, 1e150])
    def test_only_ratios_of_lengths_matter(self, scale):
        # Solid angles and area-emitter irradiance are invariant under a uniform scaling of the
        # scene (and E d^2 for a point source): no overflow or underflow of squared lengths.
        V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
        x, n, N = np.array([0.3, 0.2, 1.0]), np.array([0.1, 0.2, -1.0]), np.array([0.0, 0.0, 1.0])
        pairs = [
            (lambda k: solid_angle_disk(k * x, [0, 0, 0], N, k * 0.8)),
            (lambda k: solid_angle_polygon(k * x, k * V)),
            (lambda k: irradiance_disk(1.0, k * x, n, [0, 0, 0], N, k * 0.8)),
            (lambda k: irradiance_polygon(1.0, k * x, n, k * V)),
            (lambda k: irradiance_sphere(1.0, k * x, n, [0, 0, 0], k * 0.8)),
            (lambda k: irradiance_point(1.0, [0, 0, 0], k * x, n) * k * k),
        ]
        for f in pairs:
            assert float(f(scale)) == pytest.approx(float(f(1.0)), rel=ROUNDING)


# --------------------------------------------------------------------------------------------------
# Flux
# --------------------------------------------------------------------------------------------------


def flux_of_profile(profile, breaks, order=60):
    """2 pi * integral of I(theta) sin(theta) over [0, pi], split at the profile's kinks."""
    edges = np.unique(np.clip(np.concatenate([[0.0], breaks, [np.pi]]), 0.0, np.pi))
    total = 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        t, w = gauss(order, lo, hi)
        total += np.sum(w * profile(t) * np.sin(t))
    return 2 * np.pi * total


class TestFlux:
    def test_point(self):
        assert float(flux_point(2.0)) == pytest.approx(flux_of_profile(lambda t: 2.0 + 0 * t, []), rel=QUADRATURE)

    @pytest.mark.parametrize("m", [0.0, 0.5, 1.0, 1.5, 2.0, 10.0, 100.0])
    def test_cosine_spot(self, m):
        # With mu = cos(theta) = tau^2, the integrand 2 tau^(2m + 1) is a polynomial for these m, so
        # Gauss-Legendre with enough nodes integrates it exactly.
        tau, w = gauss(int(m) + 2, 0.0, 1.0)
        expected = 2 * np.pi * 3.0 * np.sum(w * tau ** (2 * m) * 2 * tau)
        assert float(flux_spot_cosine(3.0, m)) == pytest.approx(expected, rel=QUADRATURE)
        def profile(t):
            return np.where(t < np.pi / 2, 3.0 * np.abs(np.cos(t)) ** m, 0.0)

        kinked = flux_of_profile(profile, [np.pi / 2], order=80)
        if m == int(m):
            assert float(flux_spot_cosine(3.0, m)) == pytest.approx(kinked, rel=QUADRATURE)

    @pytest.mark.parametrize(
        "cutoff, beam",
        [(20.0, 15.0), (45.0, 0.0), (90.0, 30.0), (180.0, 90.0), (180.0, 0.0), (30.0, 30.0), (1.0, 0.5)],
    )
    def test_mitsuba_spot_against_quadrature(self, cutoff, beam):
        c, b = np.deg2rad(cutoff), np.deg2rad(beam)

        def profile(t):
            ramp = (c - t) / (c - b) if c > b else np.zeros_like(t)
            return 2.5 * np.where(t <= b, 1.0, np.where(t < c, ramp, 0.0))

        expected = flux_of_profile(profile, [b, c])
        assert float(flux_spot_mitsuba(2.5, cutoff, beam)) == pytest.approx(expected, rel=QUADRATURE)

    def test_mitsuba_spot_hard_edge_limit(self):
        c = 25.0
        hard = float(flux_spot_mitsuba(1.0, c, c))
        assert hard == pytest.approx(2 * np.pi * (1 - np.cos(np.deg2rad(c))), rel=ROUNDING)
        # A transition 1e-7 degrees wide adds ~ pi I sin(c) delta to the hard-edged flux.
        delta = np.deg2rad(1e-7)
        soft = float(flux_spot_mitsuba(1.0, c, c - 1e-7))
        expected = 2 * np.pi * (1 - np.cos(np.deg2rad(c) - delta)) + np.pi * np.sin(np.deg2rad(c)) * delta
        assert soft == pytest.approx(expected, rel=ROUNDING)

    def test_mitsuba_spot_vectorised_and_invalid(self):
        assert flux_spot_mitsuba(1.0, [20.0, 30.0, 40.0], 10.0).shape == (3,)
        for cutoff, beam in [(10.0, 20.0), (190.0, 10.0), (20.0, -1.0)]:
            with pytest.raises(ValueError):
                flux_spot_mitsuba(1.0, cutoff, beam)
        with pytest.raises(ValueError):
            flux_spot_cosine(1.0, -1.0)
