"""Tests of lightlab.physics.lights against closed forms and quadrature written here."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from lightlab.physics.lights import (
    AmbientLight,
    Attenuation,
    CosineProfile,
    DirectionalLight,
    Illumination,
    MitsubaProfile,
    PointLight,
    SpotLight,
    light_from_homogeneous,
)

RTOL_CLOSED_FORM = 1e-12
"""A handful of float64 operations (a difference, a length, a division): a few ulp, far below 1e-12."""

RTOL_QUADRATURE = 1e-10
"""Gauss-Legendre on each smooth piece of I(theta) sin(theta) converges to ~1e-15; 1e-10 leaves slack."""

RTOL_NAIVE_FORM = 1e-9
"""The unrearranged Mitsuba flux form loses ~eps/(c-b)^2 of its transition term; at c-b = 0.01 deg, ~1e-11."""

ATOL_ANGLE = 1e-12
"""Profile factors from directions built with sin/cos of an angle: rounding of a few ulp of 1."""

ATOL_ARCCOS = 1e-7
"""The cosine form goes through arccos, which keeps only ~1e-8 rad near cos = 1 (and 1/(c - b) scales it)."""

ATOL_NEAR_AXIS = 1e-15
"""atan2(|d x s|, d.s) keeps a 1e-9 rad angle to ~1 ulp; arccos of the rounded cosine would be ~1e-8 rad off."""

RTOL_HUGE_EXPONENT = 1e-9
"""cos^m for m = 1e8: the exponent m log(cos) amplifies a ~1e-17 error of 1 - cos by 1e8."""

DISTANCES = np.logspace(-2, 2, 9)
ANGLES_DEG = np.linspace(0.0, 89.0, 90)


def _rotation(seed: int) -> np.ndarray:
    """A random proper rotation (QR of a Gaussian matrix, determinant fixed to +1)."""
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _gauss_legendre(fn, a: float, b: float, n: int = 64) -> float:
    """integral of fn over [a, b] by n-point Gauss-Legendre (fn vectorised)."""
    if b <= a:
        return 0.0
    x, w = np.polynomial.legendre.leggauss(n)
    t = 0.5 * (b - a) * x + 0.5 * (a + b)
    return float(0.5 * (b - a) * np.sum(w * fn(t)))


class TestPointLight:
    def test_inverse_square_and_cosine_law(self):
        # surface at the origin with normal +z; light at distance d, angle theta off the normal
        I = 3.7
        light_dirs = np.stack(
            [np.sin(np.radians(ANGLES_DEG)), np.zeros_like(ANGLES_DEG), np.cos(np.radians(ANGLES_DEG))], axis=-1
        )
        for d in DISTANCES:
            for k, theta in enumerate(ANGLES_DEG):
                light = PointLight(position=d * light_dirs[k], intensity=I)
                E = light.irradiance_at([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
                expected = I * math.cos(math.radians(theta)) / d**2
                np.testing.assert_allclose(E, expected, rtol=RTOL_CLOSED_FORM)

    def test_inverse_square_rotated_and_offset(self):
        # arbitrary position and orientation: E = I (n . delta) / |delta|^3
        rng = np.random.default_rng(1)
        R = _rotation(2)
        x = rng.uniform(-1.0, 1.0, size=(200, 3))
        n = np.array([0.0, 0.0, 1.0]) @ R.T
        light = PointLight(position=(0.3, -0.7, 2.5), intensity=(1.0, 2.0, 3.0))
        E = light.irradiance_at(x, n)
        delta = np.array(light.position) - x
        r = np.sqrt(np.sum(delta**2, axis=-1))
        cos = np.maximum(delta @ n / r, 0.0)
        expected = np.array([1.0, 2.0, 3.0]) * (cos / r**2)[:, None]
        np.testing.assert_allclose(E, expected, rtol=RTOL_CLOSED_FORM)

    def test_illuminate_fields(self):
        ill = PointLight((1.0, 2.0, 2.0), intensity=9.0).illuminate([0.0, 0.0, 0.0])
        assert isinstance(ill, Illumination)
        np.testing.assert_allclose(ill.wi, [1 / 3, 2 / 3, 2 / 3], rtol=RTOL_CLOSED_FORM)
        assert float(ill.distance) == pytest.approx(3.0, rel=RTOL_CLOSED_FORM)
        np.testing.assert_allclose(ill.E_perp, [1.0, 1.0, 1.0], rtol=RTOL_CLOSED_FORM)

    def test_below_horizon_is_zero(self):
        light = PointLight((0.0, 0.0, -1.0), intensity=1.0)
        assert np.all(light.irradiance_at([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]) == 0.0)

    def test_flux(self):
        I = np.array([1.0, 0.5, 2.0])
        np.testing.assert_allclose(PointLight(intensity=I).flux(), 4 * math.pi * I, rtol=RTOL_CLOSED_FORM)

    def test_flux_independent_of_attenuation(self):
        a = PointLight(intensity=2.0, attenuation=Attenuation(1.0, 1.0, 1.0)).flux()
        np.testing.assert_array_equal(a, PointLight(intensity=2.0).flux())

    def test_homogeneous(self):
        np.testing.assert_array_equal(PointLight((1.0, -2.0, 3.0)).homogeneous, [1.0, -2.0, 3.0, 1.0])

    def test_shapes(self):
        light = PointLight((0.0, 0.0, 5.0))
        x = np.zeros((4, 5, 3))
        ill = light.illuminate(x)
        assert ill.wi.shape == (4, 5, 3) and ill.distance.shape == (4, 5) and ill.E_perp.shape == (4, 5, 3)
        assert light.irradiance_at(x, np.array([0.0, 0.0, 1.0])).shape == (4, 5, 3)
        assert light.illuminate([0.0, 0.0, 0.0]).distance.shape == ()

    def test_at_the_light_is_finite(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            for light in (
                PointLight((1.0, 2.0, 3.0), intensity=1e10),
                PointLight((1.0, 2.0, 3.0), attenuation=Attenuation(0.0, 1.0, 0.0)),
                SpotLight((1.0, 2.0, 3.0), direction=(0, 0, 1), profile=CosineProfile(2.0)),
            ):
                ill = light.illuminate([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0 + 1e-200]])
                assert np.all(np.isfinite(ill.E_perp)) and np.all(np.isfinite(ill.wi))
                np.testing.assert_array_equal(ill.wi[0], [0.0, 0.0, 1.0])
                assert ill.distance[0] == 0.0
                assert np.all(ill.E_perp[0] >= 0.0)

    def test_far_and_huge_coordinates_are_finite(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            ill = PointLight((0.0, 0.0, 0.0)).illuminate([[1e300, 1e300, 0.0], [1e-320, 0.0, 0.0]])
        assert np.all(np.isfinite(ill.wi)) and not np.any(np.isnan(ill.E_perp))
        np.testing.assert_allclose(np.sum(ill.wi**2, axis=-1), 1.0, rtol=RTOL_CLOSED_FORM)
        assert np.all(ill.E_perp[0] == 0.0)

    @pytest.mark.parametrize(
        "kwargs, word",
        [
            ({"intensity": -1.0}, "intensity"),
            ({"intensity": float("nan")}, "intensity"),
            ({"intensity": (1.0, 2.0)}, "intensity"),
            ({"position": (0.0, float("inf"), 0.0)}, "position"),
            ({"attenuation": 2.0}, "attenuation"),
        ],
    )
    def test_validation(self, kwargs, word):
        with pytest.raises(ValueError, match=word):
            PointLight(**kwargs)


class TestAttenuation:
    def test_formula(self):
        kc, kl, kq, I = 0.5, 0.25, 2.0, 3.0
        light = PointLight((0.0, 0.0, 0.0), intensity=I, attenuation=Attenuation(kc, kl, kq))
        for d in DISTANCES:
            E = light.illuminate([0.0, d, 0.0]).E_perp
            np.testing.assert_allclose(E, I / (kc + kl * d + kq * d * d), rtol=RTOL_CLOSED_FORM)

    def test_quadratic_is_physical(self):
        x = np.random.default_rng(3).uniform(-5, 5, size=(50, 3))
        a = PointLight((0.1, 0.2, 0.3), 2.0, Attenuation(0.0, 0.0, 1.0)).illuminate(x).E_perp
        b = PointLight((0.1, 0.2, 0.3), 2.0).illuminate(x).E_perp
        np.testing.assert_allclose(a, b, rtol=RTOL_CLOSED_FORM)

    def test_infinite_distance(self):
        a = Attenuation(1.0, 0.0, 0.0)
        assert float(a.denominator(np.inf)) == 1.0
        assert float(Attenuation(0.0, 1.0, 0.0).factor(np.inf)) == 0.0

    @pytest.mark.parametrize(
        "args", [(0.0, 0.0, 0.0), (-1.0, 0.0, 1.0), (0.0, float("nan"), 1.0), (0.0, 0.0, float("inf"))]
    )
    def test_validation(self, args):
        with pytest.raises(ValueError):
            Attenuation(*args)


class TestDirectionalLight:
    def test_cosine_law(self):
        R = _rotation(4)
        direction = np.array([0.0, 0.0, -1.0]) @ R.T
        light = DirectionalLight(direction * 7.0, irradiance=(2.0, 1.0, 0.5))
        thetas = np.radians(ANGLES_DEG)
        # normals at angle theta from -direction, rotated into the random frame
        n_local = np.stack([np.sin(thetas), np.zeros_like(thetas), np.cos(thetas)], axis=-1)
        n = n_local @ R.T
        E = light.irradiance_at(np.zeros_like(n), n)
        expected = np.array([2.0, 1.0, 0.5]) * np.cos(thetas)[:, None]
        np.testing.assert_allclose(E, expected, rtol=RTOL_CLOSED_FORM)

    def test_fields(self):
        light = DirectionalLight((0.0, 3.0, -4.0), irradiance=1.5)
        np.testing.assert_allclose(light.direction, (0.0, 0.6, -0.8), rtol=RTOL_CLOSED_FORM)
        ill = light.illuminate(np.ones((2, 3, 3)))
        np.testing.assert_allclose(ill.wi, np.broadcast_to([0.0, -0.6, 0.8], (2, 3, 3)), rtol=RTOL_CLOSED_FORM)
        assert np.all(np.isinf(ill.distance)) and ill.distance.shape == (2, 3)
        assert np.all(ill.E_perp == 1.5)

    def test_back_facing_is_zero(self):
        light = DirectionalLight((0.0, 0.0, 1.0))
        assert np.all(light.irradiance_at([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]) == 0.0)

    def test_homogeneous_points_towards_light(self):
        np.testing.assert_array_equal(DirectionalLight((1.0, 0.0, 0.0)).homogeneous, [-1.0, 0.0, 0.0, 0.0])

    def test_validation(self):
        with pytest.raises(ValueError, match="direction"):
            DirectionalLight((0.0, 0.0, 0.0))
        with pytest.raises(ValueError, match="irradiance"):
            DirectionalLight((0.0, 0.0, 1.0), irradiance=-2.0)

    def test_tiny_direction_normalised(self):
        np.testing.assert_allclose(DirectionalLight((1e-320, 0.0, 0.0)).direction, (1.0, 0.0, 0.0))


class TestLightFromHomogeneous:
    def test_point(self):
        light = light_from_homogeneous([2.0, 4.0, 6.0, 2.0], 3.0)
        assert isinstance(light, PointLight) and light.position == (1.0, 2.0, 3.0)
        np.testing.assert_array_equal(light.homogeneous, [1.0, 2.0, 3.0, 1.0])

    def test_directional_round_trip(self):
        light = light_from_homogeneous([0.0, 0.6, 0.8, 0.0], 1.0)
        assert isinstance(light, DirectionalLight)
        np.testing.assert_allclose(light.homogeneous, [0.0, 0.6, 0.8, 0.0], rtol=RTOL_CLOSED_FORM)

    def test_validation(self):
        with pytest.raises(ValueError):
            light_from_homogeneous([0.0, 0.0, 1.0], 1.0)
        with pytest.raises(ValueError, match="attenuation"):
            light_from_homogeneous([0.0, 0.0, 1.0, 0.0], 1.0, Attenuation())


class TestCosineProfile:
    @pytest.mark.parametrize("m", [0.0, 0.5, 1.0, 7.0, 100.0])
    def test_values(self, m):
        p = CosineProfile(m)
        for theta in np.radians(np.linspace(0.0, 89.5, 50)):
            expected = math.cos(theta) ** m
            assert float(p.factor_at_angle(theta)) == pytest.approx(expected, rel=RTOL_CLOSED_FORM)
            assert float(p.factor(math.cos(theta))) == pytest.approx(expected, rel=RTOL_CLOSED_FORM)
        assert float(p.factor(-0.3)) == 0.0 and float(p.factor_at_angle(2.0)) == 0.0
        assert float(p.factor(0.0)) == 0.0  # on the rim, also for m = 0

    def test_spot_light_seed_formula(self):
        # the seed's I max(-l.s, 0)^m / d^2, l from the lit point to the light
        m, I = 5.0, 2.0
        pos = np.array([0.5, 0.5, 3.0])
        s = np.array([0.2, -0.1, -1.0]) / np.linalg.norm([0.2, -0.1, -1.0])
        light = SpotLight(pos, direction=s, intensity=I, profile=CosineProfile(m))
        x = np.random.default_rng(5).uniform(-3, 3, size=(300, 3)) * [1, 1, 0]
        delta = pos - x
        d = np.sqrt(np.sum(delta**2, axis=-1))
        l = delta / d[:, None]
        expected = I * np.maximum(-(l @ s), 0.0) ** m / d**2
        np.testing.assert_allclose(light.illuminate(x).E_perp[:, 0], expected, rtol=RTOL_CLOSED_FORM)

    def test_huge_exponent_near_axis(self):
        # 1 - cos(theta) ~ theta^2 / 2: cos^m = exp(m log(1 - theta^2/2 + ...)) ~ exp(-m theta^2 / 2)
        m, theta = 1e8, 1e-5
        d = [math.sin(theta), 0.0, math.cos(theta)]
        got = float(CosineProfile(m).factor_from_directions(d, [0.0, 0.0, 1.0]))
        expected = math.exp(m * math.log1p(-2.0 * math.sin(theta / 2) ** 2))
        assert got == pytest.approx(expected, rel=RTOL_HUGE_EXPONENT)

    def test_validation(self):
        for m in (-1.0, float("inf"), float("nan")):
            with pytest.raises(ValueError, match="exponent"):
                CosineProfile(m)


class TestMitsubaProfile:
    def test_defaults(self):
        p = MitsubaProfile()
        assert p.cutoff_angle == 20.0 and p.beam_width == 15.0

    @pytest.mark.parametrize("b, c", [(15.0, 20.0), (0.0, 30.0), (5.0, 89.0), (44.0, 45.0)])
    def test_shape(self, b, c):
        p = MitsubaProfile(c, b)
        br, cr = math.radians(b), math.radians(c)
        inside = np.linspace(0.0, br, 7)
        np.testing.assert_array_equal(p.factor_at_angle(inside), 1.0)
        assert float(p.factor_at_angle(0.5 * (br + cr))) == pytest.approx(0.5, abs=ATOL_ANGLE)
        # linear in angle across the transition
        u = np.linspace(0.01, 0.99, 21)
        np.testing.assert_allclose(p.factor_at_angle(br + u * (cr - br)), 1.0 - u, atol=ATOL_ANGLE)
        assert float(p.factor_at_angle(cr)) == 0.0
        assert float(p.factor(math.cos(cr))) == 0.0
        np.testing.assert_array_equal(p.factor_at_angle(np.linspace(cr, math.pi, 9)), 0.0)
        # the cosine and direction forms agree with the angle form
        thetas = np.linspace(0.0, math.pi, 181)
        np.testing.assert_allclose(p.factor(np.cos(thetas)), p.factor_at_angle(thetas), atol=ATOL_ARCCOS)
        dirs = np.stack([np.sin(thetas), np.zeros_like(thetas), np.cos(thetas)], axis=-1)
        from_dirs = p.factor_from_directions(dirs, [0.0, 0.0, 1.0])
        np.testing.assert_allclose(from_dirs, p.factor_at_angle(thetas), atol=ATOL_ANGLE)

    def test_hard_edge(self):
        p = MitsubaProfile(10.0, 10.0)
        c = math.radians(10.0)
        assert float(p.factor_at_angle(c * (1 - 1e-12))) == 1.0
        assert float(p.factor_at_angle(c)) == 0.0

    def test_direction_form_accurate_near_axis(self):
        # with beam_width 0 the factor is 1 - theta / c right from the axis; arccos would lose ~1e-8
        p = MitsubaProfile(1.0, 0.0)
        theta = 1e-9
        d = [math.sin(theta), 0.0, math.cos(theta)]
        got = float(p.factor_from_directions(d, [0.0, 0.0, 1.0]))
        assert got == pytest.approx(1.0 - theta / math.radians(1.0), abs=ATOL_NEAR_AXIS)

    def test_through_spot_light(self):
        # a spot aimed along a random axis; points on a unit sphere at angle theta off the axis
        R = _rotation(6)
        axis = np.array([0.0, 0.0, 1.0]) @ R.T
        light = SpotLight((0.0, 0.0, 0.0), direction=axis, intensity=2.0, profile=MitsubaProfile(30.0, 10.0))
        theta = np.radians(np.array([0.0, 5.0, 10.0, 20.0, 30.0, 45.0]))
        pts = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], axis=-1) @ R.T
        E = light.illuminate(pts).E_perp[:, 0]
        np.testing.assert_allclose(E, 2.0 * np.array([1.0, 1.0, 1.0, 0.5, 0.0, 0.0]), atol=ATOL_ANGLE)

    @pytest.mark.parametrize(
        "kwargs",
        [
            {"cutoff_angle": 91.0},
            {"cutoff_angle": -1.0},
            {"cutoff_angle": 20.0, "beam_width": 21.0},
            {"cutoff_angle": 20.0, "beam_width": -1.0},
        ],
    )
    def test_validation(self, kwargs):
        with pytest.raises(ValueError):
            MitsubaProfile(**kwargs)


class TestSpotFlux:
    @staticmethod
    def _quadrature_flux(light: SpotLight, kinks_rad: list[float]) -> float:
        """Phi = 2 pi integral_0^pi I(theta) sin(theta) d theta, I(theta) = E_perp d^2 at d = 1,
        read from the light itself at points on the unit sphere; Gauss-Legendre per smooth piece."""
        s = np.asarray(light.direction)
        helper = np.array([1.0, 0.0, 0.0]) if abs(s[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(s, helper)
        u /= np.linalg.norm(u)
        pos = np.asarray(light.position)

        def integrand(theta):
            pts = pos + np.cos(theta)[:, None] * s + np.sin(theta)[:, None] * u
            ill = light.illuminate(pts)
            return ill.E_perp[:, 0] * ill.distance**2 * np.sin(theta)

        edges = sorted({0.0, math.pi, *kinks_rad})
        return 2.0 * math.pi * sum(_gauss_legendre(integrand, a, b) for a, b in zip(edges[:-1], edges[1:]))

    @pytest.mark.parametrize(
        "b, c", [(15.0, 20.0), (0.0, 45.0), (30.0, 30.0), (60.0, 90.0), (19.99, 20.0), (0.0, 0.5)]
    )
    def test_mitsuba(self, b, c):
        light = SpotLight((0.1, 0.2, 0.3), direction=(0.3, -0.4, 0.5), intensity=1.7, profile=MitsubaProfile(c, b))
        expected = self._quadrature_flux(light, [math.radians(b), math.radians(c)])
        assert float(light.flux()[0]) == pytest.approx(expected, rel=RTOL_QUADRATURE)
        # and the closed form as written in the textbook way (cancels for c - b -> 0: looser there)
        br, cr = math.radians(b), math.radians(c)
        if cr > br:
            ramp = ((cr - br) * math.cos(br) + math.sin(br) - math.sin(cr)) / (cr - br)
            written = 2 * math.pi * 1.7 * ((1 - math.cos(br)) + ramp)
        else:
            written = 2 * math.pi * 1.7 * (1 - math.cos(cr))
        assert float(light.flux()[0]) == pytest.approx(written, rel=RTOL_NAIVE_FORM)

    @pytest.mark.parametrize("m", [0.0, 1.0, 2.5, 40.0])
    def test_cosine(self, m):
        light = SpotLight((0.0, 0.0, 1.0), target=(1.0, 2.0, -3.0), intensity=0.8, profile=CosineProfile(m))
        expected = self._quadrature_flux(light, [math.pi / 2])
        assert float(light.flux()[0]) == pytest.approx(expected, rel=RTOL_QUADRATURE)
        assert float(light.flux()[0]) == pytest.approx(2 * math.pi * 0.8 / (m + 1), rel=RTOL_CLOSED_FORM)


class TestSpotLight:
    def test_target_and_direction_agree(self):
        a = SpotLight((1.0, 1.0, 1.0), target=(1.0, 1.0, -4.0))
        b = SpotLight((1.0, 1.0, 1.0), direction=(0.0, 0.0, -2.0))
        assert a.direction == b.direction == (0.0, 0.0, -1.0)

    def test_validation(self):
        with pytest.raises(ValueError):
            SpotLight((0.0, 0.0, 0.0))
        with pytest.raises(ValueError):  # target and direction that disagree
            SpotLight((0.0, 0.0, 0.0), target=(0.0, 0.0, 1.0), direction=(0.0, 1.0, 0.0))
        # both given and consistent (what dataclasses.replace passes on) is the same light
        both = SpotLight((0.0, 0.0, 0.0), target=(0.0, 0.0, 2.0), direction=(0.0, 0.0, 1.0))
        assert both.direction == (0.0, 0.0, 1.0) and both.target == (0.0, 0.0, 2.0)
        with pytest.raises(ValueError, match="target"):
            SpotLight((0.0, 0.0, 1.0), target=(0.0, 0.0, 1.0))
        with pytest.raises(ValueError, match="profile"):
            SpotLight((0.0, 0.0, 1.0), direction=(0.0, 0.0, 1.0), profile=20.0)
        with pytest.raises(ValueError, match="intensity"):
            SpotLight((0.0, 0.0, 1.0), direction=(0.0, 0.0, 1.0), intensity=-1.0)

    def test_attenuation(self):
        light = SpotLight((0.0, 0.0, 0.0), direction=(0, 0, 1), intensity=2.0, profile=CosineProfile(1.0),
                          attenuation=Attenuation(1.0, 2.0, 0.0))
        E = light.illuminate([0.0, 3.0, 4.0]).E_perp
        np.testing.assert_allclose(E, 2.0 * 0.8 / (1.0 + 2.0 * 5.0), rtol=RTOL_CLOSED_FORM)


class TestAmbientLight:
    def test_radiance(self):
        amb = AmbientLight((1.0, 2.0, 3.0))
        np.testing.assert_allclose(amb.radiance, np.array([1.0, 2.0, 3.0]) / math.pi, rtol=RTOL_CLOSED_FORM)
        expected = 0.5 * np.array([1.0, 2.0, 3.0]) / math.pi
        np.testing.assert_allclose(amb.reflected_radiance(0.5), expected, rtol=RTOL_CLOSED_FORM)

    def test_constant_environment_equivalence(self):
        # irradiance of a constant environment of radiance L_env on a plane: integral of L cos over
        # the hemisphere = 2 pi L integral_0^{pi/2} cos sin = pi L; quadrature here
        L_env = AmbientLight(2.5).radiance[0]
        E = 2 * math.pi * _gauss_legendre(lambda t: L_env * np.cos(t) * np.sin(t), 0.0, math.pi / 2)
        assert E == pytest.approx(2.5, rel=RTOL_QUADRATURE)

    def test_validation(self):
        with pytest.raises(ValueError, match="irradiance"):
            AmbientLight(-1.0)
