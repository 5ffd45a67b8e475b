"""Tests of the highlights check (lightlab/checks/highlights.py): its mirror-point solvers and lobe
peaks against hand-derived values, its verdicts on the shipped scenes, and planted faults that must
flip each record."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest

from lightlab.physics.brdfs import make_brdf
from lightlab.checks.context import SceneRun
from lightlab.checks.highlights import (LOCATION_TOL_PX, RADIANCE_RTOL, check_highlights, film_directions,
                                        mirror_point_plane, mirror_point_sphere, peak_lobe, project)
from lightlab.physics.fog import LinearFog
from lightlab.physics.lights import DirectionalLight, PointLight
from lightlab.scene import load_scene
from lightlab.scene.schema import Camera, Rectangle, Scene, Sphere

SOLVER_TOL = 1e-12
"""Mirror points are bisected to 1e-13 rad on unit-size spheres: 1e-12 m leaves rounding room."""


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _records(recs, renderer):
    return [r for r in recs if r.renderer == renderer]


def _by_metric(recs, word, renderer="lightlab"):
    (r,) = [r for r in recs if r.renderer == renderer and word in r.metric]
    return r


# ---- solvers -------------------------------------------------------------------------------------
class TestMirrorPointPlane:
    def test_point_light_similar_triangles(self):
        # eye 1 m above z = 0 at x = 4, light 3 m above at x = 0: x / 3 = (4 - x) / 1 -> x = 3
        p = mirror_point_plane((0, 0, 0), (0, 0, 1), eye=(4.0, 0.0, 1.0), light=(0.0, 0.0, 3.0))
        assert np.allclose(p, [3.0, 0.0, 0.0], rtol=0, atol=SOLVER_TOL)

    def test_directional_light(self):
        # towards the light (-0.6, 0, 0.8); the eye at (2, 0, 2) sees the mirror ray (0.6, 0, 0.8):
        # 2 m up along it means 1.5 m across -> x = 0.5
        p = mirror_point_plane((0, 0, 0), (0, 0, 1), eye=(2.0, 0.0, 2.0), towards_light=(-0.6, 0.0, 0.8))
        assert np.allclose(p, [0.5, 0.0, 0.0], rtol=0, atol=SOLVER_TOL)

    def test_tilted_plane_obeys_the_law_of_reflection(self):
        c, n = np.array([0.3, -0.2, 0.1]), _unit([0.2, -0.3, 1.0])
        eye, light = np.array([1.0, 2.0, 3.0]), np.array([-2.0, 0.5, 4.0])
        p = mirror_point_plane(c, n, eye=eye, light=light)
        assert abs(float((p - c) @ n)) < SOLVER_TOL                     # on the plane
        wi, wo = _unit(light - p), _unit(eye - p)
        assert abs(float(_unit(wi + wo) @ n) - 1.0) < SOLVER_TOL          # n bisects them

    def test_eye_behind_the_plane_has_none(self):
        assert mirror_point_plane((0, 0, 0), (0, 0, 1), eye=(0.0, 0.0, -1.0), light=(0.0, 0.0, 1.0)) is None


class TestMirrorPointSphere:
    def test_light_and_eye_on_one_ray_from_the_centre(self):
        p, _ = mirror_point_sphere((1.0, 2.0, 3.0), 0.5, eye=(1.0, 2.0, 9.0), light=(1.0, 2.0, 5.0))
        assert np.allclose(p, [1.0, 2.0, 3.5], rtol=0, atol=SOLVER_TOL)

    def test_symmetric_light_and_eye(self):
        # mirror symmetry about the plane x = 0 puts the point at the top of the sphere
        p, steps = mirror_point_sphere((0, 0, 0), 1.0, eye=(3.0, 0.0, 3.0), light=(-3.0, 0.0, 3.0))
        assert np.allclose(p, [0.0, 0.0, 1.0], rtol=0, atol=SOLVER_TOL)
        assert steps > 30  # it was bisected, not special-cased

    @pytest.mark.parametrize("light", [(-2.0, 1.0, 4.0), None])
    def test_general_configuration_bisects(self, light):
        c, R = np.array([0.2, -0.1, 0.4]), 0.7
        eye = np.array([1.5, -3.0, 1.0])
        kw = {"light": light} if light else {"towards_light": _unit([-0.3, 1.0, 0.6])}
        p, _ = mirror_point_sphere(c, R, eye=eye, **kw)
        n = _unit(p - c)
        assert abs(float(np.linalg.norm(p - c)) - R) < SOLVER_TOL
        wi = _unit(np.asarray(light) - p) if light else kw["towards_light"]
        assert abs(float(_unit(wi + _unit(eye - p)) @ n) - 1.0) < SOLVER_TOL


class TestPeakLobe:
    def test_literature_values(self):
        # Giesen 2009 and RTR at m = 0 are Lambert's 1/pi; RTR at m = 8: 16 / (8 pi)
        assert peak_lobe(make_brdf("blinn-phong-exact", exponent=0.0), 1.0) == pytest.approx(1 / math.pi, rel=1e-15)
        assert peak_lobe(make_brdf("normalized-blinn-phong", exponent=8.0), 0.3) == pytest.approx(2 / math.pi, rel=1e-15)
        assert peak_lobe(make_brdf("modified-phong", exponent=0.0), 0.3) == pytest.approx(1 / math.pi, rel=1e-15)
        assert peak_lobe(make_brdf("phong", exponent=32.0), 0.3) == 1.0
        # Beckmann at normal incidence: D(0) / 4 = 1 / (4 pi alpha^2) (G1 = 1)
        assert peak_lobe(make_brdf("beckmann", alpha=0.3), 1.0) == pytest.approx(1 / (4 * math.pi * 0.09), rel=1e-15)


def test_projection_inverts_the_film_rays():
    cam = Camera(origin=(0.1, -4.0, 1.2), target=(0.0, 1.0, 0.2), fov=50.0, width=96, height=64)
    d, _ = film_directions(cam, np.array([17]), np.array([25]), 1)  # one node: the pixel centre
    col, row, depth = project(cam, np.asarray(cam.origin) + 3.0 * d[0, 0])
    assert (col, row) == pytest.approx((25.5, 17.5), abs=1e-12)
    assert depth > 0


# ---- the shipped scene and planted faults --------------------------------------------------------
@pytest.fixture(scope="module")
def phong_vs_blinn():
    return load_scene("reference_scenes/phong_vs_blinn.toml")


@pytest.fixture(scope="module")
def clean_records(phong_vs_blinn):
    return check_highlights(SceneRun(phong_vs_blinn))


def test_passes_on_phong_vs_blinn(clean_records):
    assert len(clean_records) == 5
    assert all(r.passed for r in clean_records), [(r.metric, r.value, r.tolerance, r.reason) for r in clean_records]
    peak = _by_metric(clean_records, "mirror points")
    assert peak.value < RADIANCE_RTOL
    assert {row["shape"] for row in peak.data["lobes"]} == {"phong_ball", "blinn_ball"}
    # the floors' mirror point lies in the gap between them: listed with the reason
    assert {row["shape"]: row["skipped"] for row in peak.data["skipped"]} == {
        "phong_floor": "the mirror point lies off the shape's extent",
        "blinn_floor": "the mirror point lies off the shape's extent"}
    assert _by_metric(clean_records, "highlight maximum").value < LOCATION_TOL_PX


def test_blinn_phong_exponent_33_fails_the_width(phong_vs_blinn):
    shapes = tuple(dataclasses.replace(s, bsdf=dataclasses.replace(s.bsdf, exponent=33.0)) if s.name == "blinn_ball"
                   else s for s in phong_vs_blinn.shapes)
    recs = check_highlights(SceneRun(phong_vs_blinn, with_mitsuba=False,
                                     lightlab_scene=dataclasses.replace(phong_vs_blinn, shapes=shapes)))
    assert _by_metric(recs, "mirror points").passed          # an unnormalised lobe peaks at 1 for any m
    flank = _by_metric(recs, "half its peak")
    assert not flank.passed and flank.value > 1e-2           # (1/2)^(33/32): 2 % less specular there
    assert not _by_metric(recs, "highlight maximum").passed  # its peak moves by 0.01 px


def test_light_one_percent_brighter_fails_the_peak(phong_vs_blinn):
    light = phong_vs_blinn.lights[0]
    brighter = dataclasses.replace(light, intensity=tuple(1.01 * c for c in light.intensity))
    recs = check_highlights(SceneRun(phong_vs_blinn, with_mitsuba=False,
                                     lightlab_scene=dataclasses.replace(phong_vs_blinn, lights=(brighter,))))
    peak = _by_metric(recs, "mirror points")
    assert not peak.passed and peak.value == pytest.approx(0.01, rel=1e-9)
    assert _by_metric(recs, "highlight maximum").passed      # brightness does not move the peak


def test_image_shifted_by_one_pixel_fails_the_location(phong_vs_blinn):
    recs = check_highlights(SceneRun(phong_vs_blinn, with_mitsuba=False,
                                     image_fault=lambda img: np.roll(img, 1, axis=1)))
    loc = _by_metric(recs, "highlight maximum")
    assert not loc.passed and loc.value == pytest.approx(1.0, abs=1e-3)
    assert _by_metric(recs, "mirror points").passed           # the radiance is read at the point itself
    assert all(r.status.value == "not_evaluated" for r in _records(recs, "mitsuba"))


def test_reference_faults_fail_the_mitsuba_records(phong_vs_blinn):
    def brighter(m):
        return dataclasses.replace(m, mean=1.01 * m.mean, mean_xyz=1.01 * m.mean_xyz)

    def shifted(m):
        return dataclasses.replace(m, **{k: np.roll(getattr(m, k), 1, axis=1) for k in ("mean", "mean_xyz", "var_xyz")})

    recs = check_highlights(SceneRun(phong_vs_blinn, reference_fault=brighter))
    assert not _by_metric(recs, "|z|", "mitsuba").passed
    assert _by_metric(recs, "reference's highlight", "mitsuba").passed
    recs = check_highlights(SceneRun(phong_vs_blinn, reference_fault=shifted))
    assert not _by_metric(recs, "reference's highlight", "mitsuba").passed


# ---- small scenes built here: the plane path and a swapped normalisation -------------------------
def _sphere_scene(bsdf_name: str, **params) -> Scene:
    """blinn_phong_exponents' m = 32 sphere of one row, alone, under its directional light."""
    params = params or {"ks": 1.0, "exponent": 32.0}
    return Scene(
        "one_sphere", checks=("highlights",),
        cameras=(Camera(origin=(0.0, -8.0, 0.0), target=(0.0, 0.0, 0.0), fov=30.0, width=40, height=32, spp=16),),
        lights=(DirectionalLight((-0.3, 1.0, -0.4), irradiance=3.0),),
        shapes=(Sphere("ball", make_brdf(bsdf_name, **params), centre=(0.0, 0.0, 0.0), radius=1.0),))


def test_swapped_normalisation_fails_the_peak():
    declared = _sphere_scene("blinn-phong-exact")
    assert all(r.passed for r in _records(check_highlights(SceneRun(declared, with_mitsuba=False)), "lightlab"))
    recs = check_highlights(SceneRun(declared, with_mitsuba=False,
                                     lightlab_scene=_sphere_scene("normalized-blinn-phong")))
    peak = _by_metric(recs, "mirror points")
    # (m + 8) / (8 pi) against (m + 2)(m + 4) / (8 pi (2^(-m/2) + m)) at m = 32: 4.58 % more
    giesen = 34 * 36 / (8 * math.pi * (2 ** -16 + 32))
    assert not peak.passed and peak.value == pytest.approx(40 / (8 * math.pi) / giesen - 1, rel=1e-9)


@pytest.mark.parametrize("name, params", [("beckmann", {"kd": 0.1, "ks": 0.9, "alpha": 0.2}),
                                          ("modified-phong", {"ks": 0.5, "exponent": 200.0}),
                                          ("phong", {"kd": (0.2, 0.1, 0.0), "ks": 0.5, "exponent": 10.0})])
def test_other_lobes_pass(name, params):
    recs = check_highlights(SceneRun(_sphere_scene(name, **params), with_mitsuba=False))
    assert all(r.passed for r in _records(recs, "lightlab")), [(r.metric, r.value, r.reason) for r in recs]


def test_a_fresnel_term_is_skipped_not_failed():
    """The closed forms here have F = 1: a Beckmann sphere with Schlick's term is listed as skipped
    (with the reason), not judged against the wrong truth."""
    recs = check_highlights(SceneRun(_sphere_scene("beckmann", ks=0.9, alpha=0.2, fresnel="schlick", f0=0.04),
                                     with_mitsuba=False))
    assert all(r.status.value == "not_evaluated" for r in recs), [(r.metric, r.status) for r in recs]
    assert "Fresnel" in recs[0].reason and "F = 1" in str(recs[0].data["skipped"])


def test_plane_highlight_and_mitsuba_not_evaluated():
    scene = Scene(
        "plane", checks=("highlights",),
        cameras=(Camera(origin=(0.0, -3.0, 1.0), target=(0.1, -1.2, 0.0), fov=40.0, width=48, height=32, spp=16),),
        lights=(PointLight((0.0, 1.5, 2.0), intensity=5.0),),
        shapes=(Rectangle("floor", make_brdf("modified-phong", kd=0.3, ks=0.4, exponent=60.0), centre=(0.0, 0.0, 0.0),
                          size=(6.0, 6.0)),))
    recs = check_highlights(SceneRun(scene, with_mitsuba=False, mitsuba_reason="no Mitsuba in this test"))
    assert all(r.passed for r in _records(recs, "lightlab")), [(r.metric, r.value, r.reason) for r in recs]
    row = _by_metric(recs, "mirror points").data["lobes"][0]
    # reflected eye (0, -3, -1); the line from the light (0, 1.5, 2) crosses z = 0 at y = 1.5 - 4.5 * 2/3
    assert row["mirror_point"] == pytest.approx([0.0, -1.5, 0.0], abs=SOLVER_TOL)
    assert [r.reason for r in _records(recs, "mitsuba")] == ["no Mitsuba in this test"] * 2


def test_fog_is_not_evaluated_with_its_reason(phong_vs_blinn):
    recs = check_highlights(SceneRun(dataclasses.replace(phong_vs_blinn, fog=LinearFog(1.0, 10.0, (0.5, 0.5, 0.5)))))
    assert len(recs) == 2 and all(r.status.value == "not_evaluated" and "fog" in r.reason for r in recs)


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("LIGHTLAB_SLOW_TESTS"),
                    reason="a ~25 s lightlab render of 15 spheres; set LIGHTLAB_SLOW_TESTS=1 "
                           "(test_swapped_normalisation_fails_the_peak covers the normalised lobes)")
def test_passes_on_blinn_phong_exponents():
    recs = check_highlights(SceneRun(load_scene("reference_scenes/blinn_phong_exponents.toml")))
    assert all(r.passed for r in recs), [(r.metric, r.value, r.tolerance, r.reason) for r in recs]
    assert len(_by_metric(recs, "mirror points").data["lobes"]) == 15
