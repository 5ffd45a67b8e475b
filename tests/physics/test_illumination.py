"""Tests of lightlab.physics.illumination against closed forms written here (world-frame formulas)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from lightlab.physics.brdfs.blinn_phong import BlinnPhong
from lightlab.physics.brdfs.lambert import Lambert
from lightlab.physics.brdfs.phong import Phong
from lightlab.physics.illumination import (
    lecture_light_value,
    phong_illumination,
    physical_irradiance,
    shading_frame,
    to_local,
)
from lightlab.physics.lights import AmbientLight, Attenuation, CosineProfile, DirectionalLight, PointLight, SpotLight

RTOL_CLOSED_FORM = 1e-12
"""A few float64 products, sums and one frame change per term: a few ulp, far below 1e-12."""

ATOL_FRAME = 1e-14
"""Duff et al.'s basis is orthonormal to a few ulp (~1e-16 each); 1e-14 leaves slack for (..., 3) dots."""

ATOL_ROUND_TRIP = 1e-13
"""Gaussian vectors (components up to ~5) through a frame and back: a few ulp of their size."""

RTOL_SPECULAR = 1e-10
"""(r.v)^m with m = 20 magnifies a ~1e-16 error of the cosine by m (and by 1/(1 - cos) near the peak)."""


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _random_normals(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = _unit(rng.normal(size=(n, 3)))
    special = _unit(
        np.array(
            [
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1e-10, 0.0, -1.0],
                [0.0, -1e-10, -1.0],
                [1e-10, 1e-10, 1.0],
                [1e-300, 0.0, -1.0],
                [0.3, 0.4, -1e-12],
                [0.3, 0.4, 1e-12],
            ]
        )
    )
    signed_zeros = np.array([[-0.0, -0.0, -1.0], [-0.0, 0.0, 1.0], [0.6, -0.0, -0.8]])
    return np.concatenate([v, special, signed_zeros])


class TestShadingFrame:
    def test_orthonormal_right_handed(self):
        n = _random_normals(2000, 1)
        f = shading_frame(n)
        dot = lambda a, b: np.sum(a * b, axis=-1)  # noqa: E731
        for a in (f.s, f.t, f.n):
            np.testing.assert_allclose(dot(a, a), 1.0, atol=ATOL_FRAME)
        for a, b in ((f.s, f.t), (f.s, f.n), (f.t, f.n)):
            np.testing.assert_allclose(dot(a, b), 0.0, atol=ATOL_FRAME)
        np.testing.assert_allclose(np.cross(f.s, f.t), f.n, atol=ATOL_FRAME)
        np.testing.assert_allclose(f.n, n, atol=ATOL_FRAME)
        assert np.all(np.isfinite(f.s)) and np.all(np.isfinite(f.t))

    def test_maps_normal_to_z(self):
        n = _random_normals(500, 2)
        local = to_local(n, n)
        np.testing.assert_allclose(local, np.broadcast_to([0.0, 0.0, 1.0], local.shape), atol=ATOL_FRAME)

    def test_negative_zero_z(self):
        f = shading_frame([0.0, 0.0, -0.0])  # a zero normal: replaced by (0, 0, 1)
        assert np.all(np.isfinite(f.s))
        f = shading_frame([1.0, 0.0, -0.0])
        np.testing.assert_allclose(to_local([1.0, 0.0, -0.0], [1.0, 0.0, 0.0]), [0.0, 0.0, 1.0], atol=ATOL_FRAME)
        np.testing.assert_allclose(np.cross(f.s, f.t), f.n, atol=ATOL_FRAME)

    def test_preserves_dot_products_and_round_trips(self):
        rng = np.random.default_rng(3)
        n = _random_normals(300, 4)
        a = rng.normal(size=n.shape)
        b = rng.normal(size=n.shape)
        f = shading_frame(n)
        np.testing.assert_allclose(
            np.sum(f.to_local(a) * f.to_local(b), axis=-1), np.sum(a * b, axis=-1), atol=ATOL_ROUND_TRIP
        )
        np.testing.assert_allclose(f.to_world(f.to_local(a)), a, atol=ATOL_ROUND_TRIP)

    def test_normalises_and_zero_normal(self):
        np.testing.assert_allclose(shading_frame([0.0, 0.0, 5.0]).n, [0.0, 0.0, 1.0])
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            f = shading_frame([[0.0, 0.0, 0.0], [1e-310, 0.0, 0.0], [1e300, 1e300, 0.0]])
        np.testing.assert_array_equal(f.n[:2], [[0.0, 0.0, 1.0]] * 2)
        np.testing.assert_allclose(f.n[2], _unit([1.0, 1.0, 0.0]), atol=ATOL_FRAME)

    def test_shapes(self):
        f = shading_frame(np.ones((2, 3, 4, 3)))
        assert f.s.shape == f.t.shape == f.n.shape == (2, 3, 4, 3)


class TestPhongIllumination:
    def test_lambertian_plane_under_point_light(self):
        kd, I = np.array([0.2, 0.5, 0.8]), 3.0
        pos = np.array([0.4, -0.3, 2.0])
        rng = np.random.default_rng(5)
        x = np.concatenate([rng.uniform(-4, 4, size=(400, 2)), np.zeros((400, 1))], axis=-1)
        n = np.array([0.0, 0.0, 1.0])
        view = _unit(rng.normal(size=(400, 3)) * [1, 1, 0] + [0, 0, 2.0])
        L = phong_illumination(x, n, view, Lambert(kd=kd), [PointLight(pos, intensity=I)])
        delta = pos - x
        d = np.sqrt(np.sum(delta**2, axis=-1))
        cos = delta[:, 2] / d
        expected = kd / math.pi * (I * cos / d**2)[:, None]
        np.testing.assert_allclose(L, expected, rtol=RTOL_CLOSED_FORM)

    def test_tilted_plane_rotation_invariant(self):
        # the same configuration rotated as a whole gives the same radiance
        R = np.linalg.qr(np.random.default_rng(6).normal(size=(3, 3)))[0]
        x = np.array([[0.1, 0.2, 0.0], [1.0, -1.0, 0.0]])
        n = np.array([0.0, 0.0, 1.0])
        view = _unit([0.2, 0.1, 1.0])
        brdf = Phong(kd=0.3, ks=0.5, exponent=20.0)
        pos = np.array([0.5, 0.5, 1.5])
        L0 = phong_illumination(x, n, view, brdf, [PointLight(pos, 2.0)])
        L1 = phong_illumination(x @ R.T, n @ R.T, view @ R.T, brdf, [PointLight(pos @ R.T, 2.0)])
        np.testing.assert_allclose(L1, L0, rtol=RTOL_SPECULAR)

    def test_phong_specular_world_frame(self):
        # the seed's specular term in the world frame: ks (r.v)^m E_perp (n.l), r = 2 (n.l) n - l
        rng = np.random.default_rng(7)
        n = _unit(rng.normal(size=(300, 3)))
        x = rng.uniform(-1, 1, size=(300, 3))
        pos = np.array([0.0, 0.0, 4.0])
        view = _unit(rng.normal(size=(300, 3)))
        kd, ks, m, I = 0.25, 0.6, 20.0, 5.0
        L = phong_illumination(x, n, view, Phong(kd=kd, ks=ks, exponent=m), [PointLight(pos, I)])
        delta = pos - x
        d = np.sqrt(np.sum(delta**2, axis=-1))
        l = delta / d[:, None]
        nl = np.sum(n * l, axis=-1)
        nv = np.sum(n * view, axis=-1)
        r = 2 * nl[:, None] * n - l
        rv = np.maximum(np.sum(r * view, axis=-1), 0.0)
        f = kd / math.pi + ks * rv**m
        expected = np.where((nl > 0) & (nv > 0), f * I * nl / d**2, 0.0)
        np.testing.assert_allclose(L[:, 0], expected, rtol=RTOL_SPECULAR)
        assert np.any(expected > 0) and np.any(expected == 0)

    def test_blinn_phong_world_frame(self):
        rng = np.random.default_rng(8)
        n = _unit(rng.normal(size=(200, 3)) * [0.3, 0.3, 1] + [0, 0, 1.5])
        view = _unit(rng.normal(size=(200, 3)) * [0.5, 0.5, 1] + [0, 0, 1.5])
        sun = DirectionalLight(_unit([0.3, -0.2, -1.0]), irradiance=2.0)
        L = phong_illumination(np.zeros((200, 3)), n, view, BlinnPhong(kd=0.0, ks=1.0, exponent=10.0), [sun])
        l = -np.array(sun.direction)
        h = _unit(l + view)
        nl = n @ l
        above = (nl > 0) & (np.sum(n * view, -1) > 0)
        expected = np.where(above, np.maximum(np.sum(n * h, -1), 0) ** 10 * 2.0 * nl, 0)
        np.testing.assert_allclose(L[:, 2], expected, rtol=RTOL_SPECULAR)

    def test_ambient_only_lambertian(self):
        E_amb = np.array([1.0, 2.0, 4.0])
        n = _random_normals(50, 9)
        L = phong_illumination(np.zeros_like(n), n, n, Lambert(kd=0.5), [], ambient=AmbientLight(E_amb))
        np.testing.assert_allclose(L, np.broadcast_to(0.5 * E_amb / math.pi, L.shape), rtol=RTOL_CLOSED_FORM)

    def test_c_amb_overrides_kd(self):
        z = [0.0, 0.0, 1.0]
        L = phong_illumination(z, z, z, Lambert(kd=0.5), [], ambient=AmbientLight(math.pi), c_amb=(1.0, 0.0, 0.25))
        np.testing.assert_allclose(L, [1.0, 0.0, 0.25], rtol=RTOL_CLOSED_FORM)

    def test_ambient_in_light_list(self):
        a = phong_illumination([0, 0, 0.0], [0, 0, 1.0], [0, 0, 1.0], Lambert(kd=0.5), [AmbientLight(2.0)])
        b = phong_illumination([0, 0, 0.0], [0, 0, 1.0], [0, 0, 1.0], Lambert(kd=0.5), [], ambient=AmbientLight(2.0))
        np.testing.assert_array_equal(a, b)

    def test_lights_add_linearly(self):
        rng = np.random.default_rng(10)
        x = rng.uniform(-1, 1, size=(100, 3)) * [1, 1, 0]
        n, view = np.array([0.0, 0.0, 1.0]), _unit([0.1, 0.2, 1.0])
        brdf = Phong(kd=0.4, ks=0.3, exponent=8.0)
        lights = [
            PointLight((0.0, 0.0, 2.0), 1.0),
            DirectionalLight(_unit([1.0, 0.0, -1.0]), (0.5, 1.0, 2.0)),
            SpotLight((0.0, 1.0, 3.0), target=(0.0, 0.0, 0.0), intensity=4.0, profile=CosineProfile(3.0)),
            PointLight((1.0, 1.0, 1.0), 2.0, attenuation=Attenuation(1.0, 0.5, 0.1)),
        ]
        amb = AmbientLight(0.3)
        total = phong_illumination(x, n, view, brdf, lights, ambient=amb)
        parts = sum(phong_illumination(x, n, view, brdf, [light]) for light in lights)
        parts = parts + phong_illumination(x, n, view, brdf, [], ambient=amb)
        np.testing.assert_allclose(total, parts, rtol=RTOL_CLOSED_FORM)

    def test_visibility_scales(self):
        x = np.zeros((5, 3))
        n, view = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0])
        lights = [PointLight((0.0, 0.0, 1.0), 1.0), PointLight((1.0, 0.0, 1.0), 2.0)]
        v0 = np.linspace(0.0, 1.0, 5)
        L = phong_illumination(x, n, view, Lambert(kd=0.5), lights, visibility=[v0, 1.0])
        L0 = phong_illumination(x, n, view, Lambert(kd=0.5), lights[:1])
        L1 = phong_illumination(x, n, view, Lambert(kd=0.5), lights[1:])
        np.testing.assert_allclose(L, v0[:, None] * L0 + L1, rtol=RTOL_CLOSED_FORM)
        with pytest.raises(ValueError, match="visibility"):
            phong_illumination(x, n, view, Lambert(), lights, visibility=[1.0])

    def test_clamp(self):
        light = PointLight((0.0, 0.0, 0.1), intensity=100.0)
        o, z = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
        L = phong_illumination(o, z, z, Lambert(kd=(0.5, 0.5, 1e-6)), [light], clamp=1.0)
        unclamped = 0.5 / math.pi * 100.0 / 0.01
        assert unclamped > 1.0
        np.testing.assert_allclose(L, [1.0, 1.0, 1e-6 / math.pi * 1e4], rtol=RTOL_CLOSED_FORM)
        L_free = phong_illumination([0, 0, 0.0], [0, 0, 1.0], [0, 0, 1.0], Lambert(kd=0.5), [light])
        np.testing.assert_allclose(L_free, unclamped, rtol=RTOL_CLOSED_FORM)
        for bad in (-1.0, float("nan")):
            with pytest.raises(ValueError, match="clamp"):
                phong_illumination([0, 0, 0.0], [0, 0, 1.0], [0, 0, 1.0], Lambert(), [light], clamp=bad)

    def test_back_facing_and_below_horizon(self):
        light = PointLight((0.0, 0.0, 1.0), 1.0)
        # viewer behind the surface: no direct light
        L = phong_illumination([0, 0, 0.0], [0, 0, 1.0], [0, 0, -1.0], Lambert(kd=0.5), [light])
        assert np.all(L == 0.0)
        # light behind the surface
        L = phong_illumination([0, 0, 0.0], [0, 0, -1.0], [0, 0, -1.0], Lambert(kd=0.5), [light])
        assert np.all(L == 0.0)

    def test_zero_normal_ambient_only(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            L = phong_illumination(
                [0, 0, 0.0], [0.0, 0.0, 0.0], [0, 0, 1.0], Lambert(kd=0.5), [PointLight((0, 0, 1.0), 1.0)],
                ambient=AmbientLight(math.pi),
            )
        np.testing.assert_allclose(L, 0.5, rtol=RTOL_CLOSED_FORM)

    def test_point_at_light_is_finite(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            L = phong_illumination(
                [[0, 0, 1.0], [0, 0, 1.0 - 1e-160]], [0, 0, 1.0], [0, 0, 1.0], Phong(kd=1.0, ks=1.0, exponent=1.0),
                [PointLight((0, 0, 1.0), 1e30), PointLight((0, 0, 1.0), 1e30)],
            )
        assert np.all(np.isfinite(L)) and np.all(L >= 0.0)

    def test_shapes_broadcast(self):
        x = np.zeros((4, 1, 3))
        n = np.broadcast_to([0.0, 0.0, 1.0], (1, 5, 3))
        L = phong_illumination(x, n, [0.0, 0.0, 1.0], Lambert(), [PointLight((0, 0, 1.0))])
        assert L.shape == (4, 5, 3)
        L = phong_illumination([0, 0, 0.0], [0, 0, 1.0], [0, 0, 1.0], Lambert(), [])
        assert L.shape == (3,) and np.all(L == 0.0)


class TestLectureUnits:
    def test_lecture_diffuse_equals_physical(self):
        # lecture: L = kd (n.l) E_L; physical: L = kd / pi E_perp (n.l)
        kd, E_perp, cos = 0.7, 2.5, 0.6
        E_L = float(lecture_light_value(E_perp))
        assert kd * cos * E_L == pytest.approx(kd / math.pi * E_perp * cos, rel=RTOL_CLOSED_FORM)
        assert float(physical_irradiance(E_L)) == pytest.approx(E_perp, rel=RTOL_CLOSED_FORM)
