"""Tests of lightlab.checks.area_light: its truths against closed forms derived apart from it, the
check on the shipped scene, and planted faults that must flip its records."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from lightlab.checks.area_light import (
    LIGHTLAB_RTOL,
    QUADRATURE_ORDER,
    check_area_light,
    clip_polygon_to_horizon,
    emitter_truth,
    integrate_disk_segment,
    irradiance_disk_on_axis,
    irradiance_disk_quadrature,
    irradiance_polygon_lambert,
    irradiance_sphere_above_horizon,
    irradiance_sphere_quadrature,
)
from lightlab.checks.context import SceneRun
from lightlab.scene import load_scene
from lightlab.scene.schema import AreaLight

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "reference_scenes" / "area_light.toml"
PROBES_JSON = ROOT / "reference_scenes" / "refs" / "area_light" / "probes.json"

CLOSED_RTOL = 1e-13
"""Truths against closed forms: float64 rounding of two exact expressions (measured below 3e-15)."""
HORIZON_PROBES = ("by globe", "west wall", "east wall")
"""The shipped scene's probes whose horizon cuts their brightest emitter or a lamp (sphere, disk, panel)."""


def _scene():
    return load_scene(SCENE)


def _shipped_run(scene, **kw) -> SceneRun:
    """A run whose Mitsuba probes are the shipped reference (no Mitsuba needed to read it)."""
    doc = json.loads(PROBES_JSON.read_text())
    assert doc["provenance"]["scene_hash"] == scene.content_hash, "the shipped reference is stale"
    run = SceneRun(scene, **kw)
    run.__dict__["mitsuba_probes"] = (doc["probes"], doc["provenance"], "cached")
    return run


def _corner_rectangle(a: float, b: float, c: float) -> float:
    """E / Le under a corner of an a x b rectangle at height c, parallel and facing the receiver
    (Siegel & Howell, differential element to a parallel rectangle, normal through a corner):
    pi F, F = 1/(2 pi) [A/sqrt(1+A^2) atan(B/sqrt(1+A^2)) + B/sqrt(1+B^2) atan(A/sqrt(1+B^2))]."""
    A, B = a / c, b / c
    return 0.5 * (A / math.sqrt(1 + A * A) * math.atan(B / math.sqrt(1 + A * A))
                  + B / math.sqrt(1 + B * B) * math.atan(A / math.sqrt(1 + B * B)))


class TestClipPolygonToHorizon:
    SQUARE = np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], float)

    def test_wholly_in_front_is_unchanged(self):
        np.testing.assert_array_equal(clip_polygon_to_horizon(self.SQUARE, [0, 0, 0], [0, 0, 1]), self.SQUARE)

    def test_wholly_behind_is_empty(self):
        assert clip_polygon_to_horizon(self.SQUARE, [0, 0, 0], [0, 0, -1]).shape == (0, 3)

    def test_diagonal_cut_gives_a_triangle(self):
        tri = clip_polygon_to_horizon(self.SQUARE, [0, 0, 0], [1, 1, 0])
        assert len(tri) == 3
        assert np.all(tri @ np.array([1.0, 1.0, 0.0]) >= -1e-15)


class TestIrradiancePolygonLambert:
    @pytest.mark.parametrize("a, b, c", [(1.0, 1.0, 1.0), (2.0, 0.5, 1.5), (0.3, 4.0, 0.7)])
    def test_rectangle_overhead_against_siegel_howell(self, a, b, c):
        # the receiver under an interior point splits the rectangle into four corner rectangles
        x0, y0 = 0.3 * a, 0.6 * b
        rect = [[-x0, -y0, c], [a - x0, -y0, c], [a - x0, b - y0, c], [-x0, b - y0, c]]
        want = sum(_corner_rectangle(u, v, c) for u in (x0, a - x0) for v in (y0, b - y0))
        got = irradiance_polygon_lambert(1.0, [0, 0, 0], [0, 0, 1], rect, [0, 0, -1])
        assert got == pytest.approx(want, rel=CLOSED_RTOL)

    def test_square_overhead(self):
        sq = [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]
        got = irradiance_polygon_lambert(2.0, [0, 0, 0], [0, 0, 1], sq, [0, 0, -1])
        assert got == pytest.approx(2.0 * 4 * _corner_rectangle(1, 1, 1), rel=CLOSED_RTOL)

    def test_vertex_order_and_back_side(self):
        sq = [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]
        e = irradiance_polygon_lambert(1.0, [0, 0, 0], [0, 0, 1], sq, [0, 0, -1])
        reversed_order = irradiance_polygon_lambert(1.0, [0, 0, 0], [0, 0, 1], sq[::-1], [0, 0, -1])
        assert reversed_order == pytest.approx(e, rel=1e-15)
        assert irradiance_polygon_lambert(1.0, [0, 0, 0], [0, 0, 1], sq, [0, 0, 1]) == 0.0  # one-sided

    def test_horizon_cut_against_exact_quadrature_of_the_visible_part(self):
        # receiver normal +x at the origin; rectangle x in [-1, 1.5], y in [-0.4, 0.8] at z = 1 facing down:
        # the visible part is x in [0, 1.5], integrated by tensor Gauss-Legendre (a smooth integrand there)
        rect = [[-1, -0.4, 1], [1.5, -0.4, 1], [1.5, 0.8, 1], [-1, 0.8, 1]]
        x, w = np.polynomial.legendre.leggauss(64)
        X = 0.75 * (x + 1)
        Y = 0.2 + 0.6 * x
        XX, YY = np.meshgrid(X, Y, indexing="ij")
        d2 = XX ** 2 + YY ** 2 + 1.0
        want = float(np.sum(np.outer(0.75 * w, 0.6 * w) * XX * 1.0 / d2 ** 2))  # cos_e = 1/d, cos_r = x/d
        got = irradiance_polygon_lambert(1.0, [0, 0, 0], [1, 0, 0], rect, [0, 0, -1])
        assert got == pytest.approx(want, rel=CLOSED_RTOL)


class TestIntegrateDiskSegment:
    @pytest.mark.parametrize("offset", [-0.9, -0.3, 0.0, 0.5, 0.99])
    def test_segment_area(self, offset):
        # the area of {x >= offset} in the unit disk: acos(o) - o sqrt(1 - o^2)
        got = integrate_disk_segment(lambda x, y: np.ones_like(x), 1.0, -offset, 1.0, 0.0, 32)
        assert got == pytest.approx(math.acos(offset) - offset * math.sqrt(1 - offset ** 2), rel=CLOSED_RTOL)

    def test_empty_and_whole(self):
        one = lambda x, y: np.ones_like(x)  # noqa: E731
        assert integrate_disk_segment(one, 1.0, -2.0, 1.0, 0.0, 8) == 0.0
        assert integrate_disk_segment(one, 1.0, 2.0, 1.0, 0.0, 32) == pytest.approx(math.pi, rel=CLOSED_RTOL)


class TestDisk:
    @pytest.mark.parametrize("h, R", [(1.0, 0.5), (0.5, 1.0), (3.0, 0.1)])
    def test_quadrature_on_axis_against_closed_form(self, h, R):
        got = irradiance_disk_quadrature(2.0, [0, 0, 0], [0, 0, 1], [0, 0, h], [0, 0, -1], R)
        assert got == pytest.approx(irradiance_disk_on_axis(2.0, h, R), rel=CLOSED_RTOL)
        assert irradiance_disk_on_axis(1.0, h, R) == pytest.approx(math.pi * R * R / (h * h + R * R), rel=1e-15)

    def test_stated_accuracy_bounds_the_error_close_to_the_disk(self):
        # 0.2 m under a 1 m disk the integrand's poles come close and order 96 reaches only ~3e-10: the
        # change from half the order (what the check states as the truth's accuracy) bounds the error
        exact = irradiance_disk_on_axis(1.0, 0.2, 1.0)
        hi = irradiance_disk_quadrature(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 0.2], [0, 0, -1], 1.0, QUADRATURE_ORDER)
        lo = irradiance_disk_quadrature(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 0.2], [0, 0, -1], 1.0, QUADRATURE_ORDER // 2)
        assert abs(hi - exact) / exact < abs(hi - lo) / hi < 1e-3  # a conservative bound (4.5e-5 here)

    @pytest.mark.parametrize("h, r, a", [(1.0, 0.5, 1.0), (1.0, 0.5, 0.3), (0.5, 1.0, 2.5)])
    def test_quadrature_parallel_offset_against_siegel_howell(self, h, r, a):
        # differential element parallel to a disk, offset a from its axis: H = h/a, R = r/a,
        # Z = 1 + H^2 + R^2, F = (1 - (Z - 2 R^2) / sqrt(Z^2 - 4 R^2)) / 2; E = pi Le F
        H, R = h / a, r / a
        Z = 1 + H * H + R * R
        want = math.pi * 0.5 * (1 - (Z - 2 * R * R) / math.sqrt(Z * Z - 4 * R * R))
        got = irradiance_disk_quadrature(1.0, [a, 0, 0], [0, 0, 1], [0, 0, h], [0, 0, -1], r)
        assert got == pytest.approx(want, rel=CLOSED_RTOL)

    @pytest.mark.parametrize("h, R", [(1.0, 1.0), (1.0, 0.5), (0.3, 2.0)])
    def test_quadrature_horizon_through_the_centre(self, h, R):
        # receiver normal in the disk's plane direction, horizon through the axis: half the disk,
        # E / Le = integral of h x / d^4 over it = atan(R/h) - h R / (h^2 + R^2) (polar coordinates)
        got = irradiance_disk_quadrature(1.0, [0, 0, 0], [1, 0, 0], [0, 0, h], [0, 0, -1], R)
        assert got == pytest.approx(math.atan(R / h) - h * R / (h * h + R * R), rel=CLOSED_RTOL)

    def test_back_side_is_dark(self):
        assert irradiance_disk_quadrature(1.0, [0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1], 1.0) == 0.0


class TestSphere:
    @pytest.mark.parametrize("tilt_deg", [0.0, 20.0, 55.0])
    def test_quadrature_above_horizon_against_closed_form(self, tilt_deg):
        t = math.radians(tilt_deg)
        n = [math.sin(t), 0, math.cos(t)]  # sphere of radius 1 at distance 3: horizon from 70.5 degrees
        got = irradiance_sphere_quadrature(1.5, [0, 0, 0], n, [0, 0, 3], 1.0)
        want = irradiance_sphere_above_horizon(1.5, [0, 0, 0], n, [0, 0, 3], 1.0)
        assert got == pytest.approx(want, rel=CLOSED_RTOL)
        assert want == pytest.approx(1.5 * math.pi / 9 * math.cos(t), rel=1e-15)

    @pytest.mark.parametrize("d, R", [(2.0, 1.0), (1.1, 1.0), (5.0, 0.3)])
    def test_quadrature_horizon_through_the_centre(self, d, R):
        # horizon plane through the centre: half the cone; E / Le = gamma - sin(gamma) cos(gamma),
        # sin(gamma) = R / d (integral of cos over half a cone about an axis in the horizon)
        g = math.asin(R / d)
        got = irradiance_sphere_quadrature(1.0, [0, 0, 0], [1, 0, 0], [0, 0, d], R)
        assert got == pytest.approx(g - math.sin(g) * math.cos(g), rel=CLOSED_RTOL)

    def test_closed_form_refuses_a_cut_sphere(self):
        with pytest.raises(ValueError):
            irradiance_sphere_above_horizon(1.0, [0, 0, 0], [1, 0, 0], [0, 0, 2], 1.0)

    def test_wholly_below_the_horizon_is_dark(self):
        assert irradiance_sphere_quadrature(1.0, [0, 0, 0], [0, 0, 1], [0, 0, -3], 1.0) == 0.0


class TestEmitterTruth:
    def test_cases_of_the_shipped_scene(self):
        scene = _scene()
        kinds = set()
        for probe in scene.probes:
            for light in scene.area_lights:
                t = emitter_truth(scene.shape(light.shape), probe.position, probe.normal)
                kinds.add((scene.shape(light.shape).type, t.kind))
                assert t.accuracy < 1e-13
        for shape in ("disk", "rectangle", "sphere"):
            for kind in ("on axis", "off axis", "horizon"):
                assert (shape, kind) in kinds, (shape, kind)

    def test_quadrature_order_is_converged(self):
        scene = _scene()
        globe = scene.shape("globe_lamp")
        probe = next(p for p in scene.probes if p.name == "by globe")
        hi = emitter_truth(globe, probe.position, probe.normal, QUADRATURE_ORDER)
        lo = emitter_truth(globe, probe.position, probe.normal, QUADRATURE_ORDER // 3)
        assert hi.kind == "horizon" and hi.E == pytest.approx(lo.E, rel=1e-14)


class TestCheckAreaLight:
    def test_passes_on_the_shipped_scene(self):
        scene = _scene()
        ll, mi = check_area_light(_shipped_run(scene))
        assert ll.passed and ll.renderer == "lightlab" and ll.tolerance == LIGHTLAB_RTOL
        assert ll.value < 1e-13
        assert mi.passed and mi.renderer == "mitsuba" and mi.unit == "ratio" and mi.value < 1.0
        rows = ll.data["probes"]
        assert [r["name"] for r in rows] == [p.name for p in scene.probes]
        columns = {"name", "emitters", "kind", "E_truth", "E_lightlab", "rel_error_lightlab", "E_mitsuba", "z"}
        assert columns <= set(rows[0])

    def test_without_mitsuba(self):
        ll, mi = check_area_light(SceneRun(_scene(), with_mitsuba=False, mitsuba_reason="no Mitsuba here"))
        assert ll.passed
        assert mi.status.value == "not_evaluated" and mi.renderer == "mitsuba" and mi.reason == "no Mitsuba here"

    @pytest.mark.parametrize("lamp", ["disk_lamp", "panel_lamp", "globe_lamp"])
    def test_lightlab_record_fails_on_a_one_percent_brighter_light(self, lamp):
        scene = _scene()
        lights = tuple(dataclasses.replace(lt, radiance=tuple(1.01 * c for c in lt.radiance))
                       if isinstance(lt, AreaLight) and lt.shape == lamp else lt for lt in scene.lights)
        ll, mi = check_area_light(_shipped_run(scene, lightlab_scene=dataclasses.replace(scene, lights=lights)))
        assert not ll.passed and ll.value > 1e-3
        assert mi.passed  # Mitsuba's record judges the declared scene's reference, not lightlab

    def test_horizon_probes_distinguish_the_wrong_horizon(self):
        # the truths a check would compute ignoring the horizon (cos theta_r allowed below 0 over the whole
        # emitter, or the above-horizon sphere formula used past its validity) differ from lightlab's E at
        # the horizon probes by far more than the tolerance: those probes test the horizon
        scene = _scene()
        ours = {p.name: p.E[1] for p in SceneRun(scene).probes}
        for name in HORIZON_PROBES:
            probe = next(p for p in scene.probes if p.name == name)
            p, n = np.asarray(probe.position), np.asarray(probe.normal)
            wrong = 0.0
            for light in scene.area_lights:
                s = scene.shape(light.shape)
                Le = light.radiance[1]
                if s.type == "rectangle":
                    wrong += Le * _lambert_unclipped(p, n, s.corners())
                elif s.type == "disk":
                    wrong += Le * _disk_unclipped(p, n, s)
                else:
                    q = np.asarray(s.centre) - p
                    d = float(np.linalg.norm(q))
                    wrong += Le * math.pi * (s.radius / d) ** 2 * float(n @ q) / d
            assert abs(wrong - ours[name]) / ours[name] > 1e3 * LIGHTLAB_RTOL, name

    def test_mitsuba_record_power(self):
        scene = _scene()
        _, mi = check_area_light(_shipped_run(scene))
        detectable = mi.data["detectable_bias"]
        # the reference's noise (65536 spp, ~0.36 % standard error at its best probe) with z critical 3.56
        # allows no reliable verdict at 1 %: the record detects biases from ~1.3 %
        assert 0.01 < detectable < 0.02

    @pytest.mark.parametrize("sign", [1.0, -1.0])
    def test_mitsuba_record_fails_on_a_biased_reference(self, sign):
        scene = _scene()
        _, mi = check_area_light(_shipped_run(scene))
        bias = sign * 1.5 * mi.data["detectable_bias"]
        run = _shipped_run(scene)
        probes, meta, status = run.mitsuba_probes
        biased = copy.deepcopy(probes)
        for m in biased:
            m["E"] = [(1.0 + bias) * v for v in m["E"]]
        run.__dict__["mitsuba_probes"] = (biased, meta, status)
        ll, mi_biased = check_area_light(run)
        assert ll.passed and not mi_biased.passed and mi_biased.value > 1.0


def _lambert_unclipped(p: np.ndarray, n: np.ndarray, v: np.ndarray) -> float:
    """Lambert's formula over the whole polygon (the horizon ignored), vertices ordered to face p."""
    if np.cross(v[1] - v[0], v[2] - v[0]) @ (p - v[0]) < 0:
        v = v[::-1]
    r = v - p
    r = r / np.linalg.norm(r, axis=1)[:, None]
    total = 0.0
    for i in range(len(r)):
        a, b = r[i], r[(i + 1) % len(r)]
        c = np.cross(b, a)
        total += math.atan2(np.linalg.norm(c), a @ b) * (n @ c) / np.linalg.norm(c)
    return 0.5 * total


def _disk_unclipped(p: np.ndarray, n: np.ndarray, disk) -> float:
    """The disk's integral of cos_e cos_r / d^2 with cos_r allowed below 0 (the horizon ignored)."""
    c, ne = np.asarray(disk.centre), np.asarray(disk.normal)
    h = float(ne @ (p - c))
    helper = np.array([1.0, 0.0, 0.0]) if abs(ne[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(ne, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(ne, e1)
    q = c - p
    qx, qy, A, B, C = q @ e1, q @ e2, n @ q, n @ e1, n @ e2

    def f(x, y):
        d2 = (qx + x) ** 2 + (qy + y) ** 2 + h * h
        return h * (A + B * x + C * y) / d2 ** 2

    return integrate_disk_segment(f, disk.radius, 1e300, 0.0, 0.0, 96)  # the whole disk, no cut
