"""
Tests of lightlab's float32 mode (``dtype=np.float32`` of the renderer, the physics core and the
energy engine; ``--dtype float32`` of ``lightlab render`` and ``lightlab energy``).

What is proved here:

1. The option: np.float64 (default) and np.float32 are accepted, anything else is a ValueError
   (one clear line on the command line, exit status 2); float64 by default is the same computation
   as ``dtype=np.float64``.
2. The computation really runs in float32, not cast at the end: the arrays are float32, their
   errors against closed forms written here exceed float64's rounding by orders of magnitude yet
   stay within a stated float32 bound, and values differ from a float32 rounding of the float64
   result by more than half a float32 ulp (what no cast can do).
3. Every entry point the renderer uses returns float32 and agrees with float64 to float32
   precision.
4. No NaN or Inf for valid input in float32: huge exponents, tiny roughness, grazing and mirror
   directions, intensities beyond float32's range (capped at its largest float, and the image says
   ``overflow``), intensities below its smallest subnormal (0, and ``overflow`` again).

Expected values are closed forms evaluated here in float64 or mpmath, never the code under test.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import mpmath
import numpy as np
import pytest

from lightlab.physics.brdfs import BRDFS, make_brdf
from lightlab.cli import main
from lightlab.checks.energy.engine import analyse_brdf, directional_albedo, hemispherical_albedo, reciprocity
from lightlab.physics.illumination import phong_illumination, shading_frame
from lightlab.io.exr import read_exr
from lightlab.physics.lights import AmbientLight, CosineProfile, DirectionalLight, MitsubaProfile, PointLight, SpotLight
from lightlab.physics.radiometry import (irradiance_disk, irradiance_point, irradiance_polygon, irradiance_rectangle,
                                 irradiance_sphere)
from lightlab.render import intersect as ix
from lightlab.render.camera import pixel_directions, primary_rays, subpixel_rays
from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene
from lightlab.scene.schema import Camera

EPS32 = 2.0**-23
"""float32's machine epsilon (IEEE 754 binary32: 24-bit significand), written out here."""

F32_MAX = (2.0 - 2.0**-23) * 2.0**127
"""float32's largest finite number, 3.4028234663852886e38 (IEEE 754 binary32)."""

F64_ROUNDING = 1e-12
"""Above float64's rounding of any quantity here (their float64 errors are < 1e-13): a float32
result must differ from the closed form by more than this, or it was not computed in float32."""

PIXEL_RTOL32 = 64 * EPS32
"""A pixel centre of a Lambert plane under a point light, in float32: the camera ray (a dozen
operations), the plane hit (a dozen), direction and distance to the light (a dozen), cosine, f and
products -- about 50 roundings of at most eps32 / 2 each, conditioning about 1 (Higham 2002, ch. 3):
64 ulps, 7.6e-6."""

ALBEDO_RTOL32 = 64 * EPS32
"""Directional albedo in float32: a sum of ~5e3 positive terms with a few ulps of error each
(their errors add like sqrt(N) ulps, ~70 ulps at worst), quadrature error 1e-14: 64 ulps (7.6e-6),
the engine's own float32 rounding floor."""

AGREE_RTOL32 = 1e-5
"""float32 against float64 for one entry point on ordinary inputs (a few dozen float32
operations, relative to the largest value of the output): 1e-5, about 84 ulps."""

IMAGE_RTOL32 = 1e-4
"""Whole reference images in float32 against float64, relative to the brightest pixel (a few
hundred operations per pixel, plus shadow and silhouette edges moved by float32's ray offset)."""

PLANE_SCENE = """
name = "float32_plane"
[[lights]]
type = "point"
position = [{lx}, {ly}, {lh}]
intensity = {I}
[[shapes]]
name = "floor"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [20.0, 20.0]
bsdf = {{ type = "lambert", kd = 0.5 }}
[camera]
origin = [0.0, 0.0, {D}]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = {fov}
width = {W}
height = {H}
spp = 1
"""

GEO = dict(lx=0.3, ly=-0.2, lh=1.5, I=2.0, D=2.0, fov=60.0, W=12, H=8)


def plane_scene(tmp_path: Path, **overrides) -> Path:
    path = tmp_path / "float32_plane.toml"
    path.write_text(PLANE_SCENE.format(**(GEO | overrides)))
    return path


def plane_pixel_centres(lx, ly, lh, I, D, fov, W, H, kd=0.5) -> np.ndarray:
    """Closed form at pixel centres of the plane seen straight down (right = +x, rows down -y):
    L = kd / pi I h / d^3 at x = D tan(fov/2) (2u - 1), y = D tan(fov/2) (H/W) (1 - 2v)."""
    t = math.tan(math.radians(fov) / 2)
    u = (np.arange(W) + 0.5) / W
    v = (np.arange(H) + 0.5) / H
    x = D * t * (2 * u[None, :] - 1)
    y = D * t * (H / W) * (1 - 2 * v[:, None])
    d2 = (x - lx) ** 2 + (y - ly) ** 2 + lh**2
    return kd / math.pi * I * lh / d2**1.5


def beyond_cast(v32: np.ndarray, v64: np.ndarray) -> np.ndarray:
    """Where a float32 value differs from the float64 one by more than half a float32 ulp: no
    float32 rounding of a float64 result can do that."""
    v32 = np.asarray(v32)
    return np.abs(v32.astype(np.float64) - np.asarray(v64, dtype=np.float64)) > 0.5 * np.spacing(np.abs(v32)).astype(np.float64)


# -- 1. the option ---------------------------------------------------------------------------------
BAD_DTYPES = [np.float16, np.int32, np.complex64, "float128", "double precision", None, True]


def _entry_points():
    brdf = make_brdf("blinn-phong", exponent=10.0)
    scene = load_scene("lambert_sphere")
    cam = Camera(origin=(0.0, 0.0, 2.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), width=2, height=2)
    z = [0.0, 0.0, 1.0]
    return {
        "Renderer": lambda dt: Renderer(scene, dtype=dt),
        "BRDF.eval": lambda dt: brdf.eval(z, z, dtype=dt),
        "PointLight.illuminate": lambda dt: PointLight((0, 0, 1)).illuminate([0.0, 0.0, 0.0], dtype=dt),
        "phong_illumination": lambda dt: phong_illumination([0, 0, 0.0], z, z, brdf, [PointLight((0, 0, 1))], dtype=dt),
        "shading_frame": lambda dt: shading_frame(z, dt),
        "intersect_sphere": lambda dt: ix.intersect_sphere([0, 0, -5.0], z, [0, 0, 0], 1.0, dtype=dt),
        "pixel_directions": lambda dt: pixel_directions(cam, np.array([0.5]), np.array([0.5]), dt),
        "irradiance_disk": lambda dt: irradiance_disk(1.0, [0, 0, 0], z, [0, 0, 1], [0, 0, -1], 1.0, dtype=dt),
        "directional_albedo": lambda dt: directional_albedo(brdf, 0.0, dtype=dt),
        "analyse_brdf": lambda dt: analyse_brdf(make_brdf("lambert"), [0.0], dtype=dt),
    }


@pytest.mark.parametrize("entry", list(_entry_points()))
@pytest.mark.parametrize("bad", BAD_DTYPES, ids=repr)
def test_bad_dtype_is_a_clear_value_error(entry, bad):
    with pytest.raises(ValueError, match="dtype must be numpy.float64 or numpy.float32"):
        _entry_points()[entry](bad)


@pytest.mark.parametrize("entry", list(_entry_points()))
def test_both_precisions_accepted(entry):
    for dt in (np.float64, np.float32, "float32", np.dtype("float64")):
        _entry_points()[entry](dt)


def test_float64_is_the_default_computation(tmp_path):
    scene = load_scene(plane_scene(tmp_path))
    a = Renderer(scene).render(spp=4)
    b = Renderer(scene, dtype=np.float64).render(spp=4)
    assert a.radiance.dtype == np.float64 and a.dtype == "float64" and not a.overflow
    assert np.array_equal(a.radiance, b.radiance)
    brdf = make_brdf("modified-phong", exponent=100.0)
    r1, e1 = directional_albedo(brdf, np.radians([0.0, 40.0]))
    r2, e2 = directional_albedo(brdf, np.radians([0.0, 40.0]), dtype=np.float64)
    assert r1.dtype == np.float64 and np.array_equal(r1, r2) and np.array_equal(e1, e2)


# -- 2. the computation runs in float32 ---------------------------------------------------------------
def test_render_runs_in_float32_against_the_closed_form(tmp_path):
    scene = load_scene(plane_scene(tmp_path))
    want = plane_pixel_centres(**GEO)
    im32 = Renderer(scene, np.float32).render(spp=1)
    im64 = Renderer(scene).render(spp=1)
    L32, L64 = im32.radiance[..., 0], im64.radiance[..., 0]
    assert im32.radiance.dtype == np.float32 and im32.dtype == "float32" and not im32.overflow
    err64 = np.max(np.abs(L64 / want - 1))
    err32 = np.max(np.abs(L32.astype(np.float64) / want - 1))
    assert err64 < 1e-13, err64  # the float64 renderer at pixel centres (spp = 1) is exact
    assert F64_ROUNDING < err32 <= PIXEL_RTOL32, err32
    assert beyond_cast(L32, L64).any(), "every pixel is a float32 rounding of float64's: not computed in float32"


def test_probes_run_in_float32(tmp_path):
    # the inverse-square scene's probes: E = I cos / d^2 (written in the scene file as I = 1 W/sr)
    scene = load_scene("inverse_square")
    p64 = Renderer(scene).probes()
    p32 = Renderer(scene, np.float32).probes()
    for a, b in zip(p64, p32):
        assert b.E.dtype == np.float32 and b.L.dtype == np.float32
        to = np.asarray(scene.delta_lights[0].position) - np.asarray(a.position)
        d = float(np.linalg.norm(to))
        want = 1.0 * max(float(np.dot(to / d, a.normal)), 0.0) / d**2
        assert abs(float(b.E[0]) / want - 1) <= 8 * EPS32, (a.name, b.E, want)
        assert abs(float(a.E[0]) / want - 1) <= 1e-13


def test_albedo_runs_in_float32_against_closed_forms():
    # modified Phong, m = 1e4: rho = cos(theta_i) while sin^m(theta_i) is negligible (< 1e-60 to 80 deg)
    brdf = make_brdf("modified-phong", kd=0.0, ks=1.0, exponent=1e4)
    deg = np.arange(0.0, 81.0, 10.0)
    want = np.cos(np.radians(deg))
    r32, e32 = directional_albedo(brdf, np.radians(deg), dtype=np.float32)
    r64, _ = directional_albedo(brdf, np.radians(deg))
    assert r32.dtype == np.float32 and e32.dtype == np.float32
    err32 = np.abs(r32.astype(np.float64) / want - 1)
    assert np.max(np.abs(r64 / want - 1)) < 1e-13
    assert F64_ROUNDING < np.max(err32) <= ALBEDO_RTOL32, err32
    assert beyond_cast(r32, r64).any()
    # Giesen's Blinn-Phong at 60 deg, m = 1e4: (m cos^2 + 2 sin^2) / (m + 2^(-m/2))
    m = 1e4
    with mpmath.workdps(30):
        t = mpmath.radians(60)
        exact = float((m * mpmath.cos(t) ** 2 + 2 * mpmath.sin(t) ** 2) / (m + mpmath.power(2, -m / 2)))
    r, _ = directional_albedo(make_brdf("blinn-phong-exact", kd=0.0, exponent=m), np.radians([60.0]), dtype=np.float32)
    assert F64_ROUNDING < abs(float(r[0]) / exact - 1) <= ALBEDO_RTOL32


def test_analyse_brdf_float32_report():
    # the seed's (m+8)/(8 pi) at m = 8 gains energy: (m+8)(2^(-m/2)+m)/((m+2)(m+4)) = 1.075 at 0 deg
    r = analyse_brdf(make_brdf("normalized-blinn-phong", kd=0.0, exponent=8.0), [0.0, 30.0], dtype=np.float32)
    assert r.dtype == "float32" and r.to_dict()["dtype"] == "float32"
    assert abs(r.albedo[0] / (16 * (2**-4 + 8) / 120) - 1) <= ALBEDO_RTOL32
    assert r.verdict == "gains energy" and r.tolerance >= 64 * EPS32 * 0.9  # the float32 rounding floor
    assert "[float32]" in r.summary().splitlines()[0]
    assert "dtype" not in analyse_brdf(make_brdf("lambert"), [0.0]).to_dict()  # float64 JSON unchanged
    h, _ = hemispherical_albedo(make_brdf("lambert", kd=0.5), dtype=np.float32)
    assert h.dtype == np.float32 and np.allclose(h, 0.5, rtol=ALBEDO_RTOL32, atol=0)
    assert reciprocity(make_brdf("blinn-phong", exponent=50.0), dtype=np.float32).relative < 1e-5


def test_user_brdf_float32():
    from lightlab.physics.brdfs.user import load_brdf

    path = Path(__file__).parent / "user_brdfs" / "brdf_lobes.py"
    b = load_brdf(f"{path}:ScaledModifiedPhong", {"exponent": 20.0, "scale": 1.05})
    r32, _ = directional_albedo(b, np.radians([0.0]), dtype=np.float32)
    r64, _ = directional_albedo(b, np.radians([0.0]))
    assert r32.dtype == np.float32
    # the same lobe as modified Phong scaled by 1.05: albedo 1.05 at normal incidence
    assert abs(float(r32[0]) / 1.05 - 1) <= 1e-5 and abs(float(r64[0]) / 1.05 - 1) <= 1e-8


# -- 3. every entry point returns float32 and agrees with float64 -----------------------------------
def _pairs_of_calls():
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(64, 3))
    dirs = rng.normal(size=(64, 3))
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    up = np.abs(dirs) * np.array([1.0, 1.0, 1.0])  # upper hemisphere for BRDFs
    up[:, 2] = np.abs(up[:, 2]) + 0.05
    up /= np.linalg.norm(up, axis=-1, keepdims=True)
    o = np.array([0.0, 0.0, -4.0]) + 0.1 * pts
    d = np.array([0.0, 0.0, 1.0]) + 0.2 * dirs
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    cam = Camera(origin=(0.1, -3.0, 1.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0), width=5, height=4, spp=4)
    tri = (np.array([[-1.0, -1.0, 0.0]]), np.array([[1.0, -1.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    n = np.broadcast_to([0.0, 0.0, 1.0], pts.shape)
    calls = {
        "intersect_sphere": lambda dt: ix.intersect_sphere(o, d, [0.0, 0.0, 0.0], 1.0, dtype=dt),
        "intersect_plane": lambda dt: ix.intersect_plane(o, d, [0.0, 0.0, 0.5], [0.1, 0.0, 1.0], dtype=dt),
        "intersect_rectangle": lambda dt: ix.intersect_rectangle(o, d, [0, 0, 0], [0, 0, 1], [1, 0, 0], [2.0, 1.0], dtype=dt).t,
        "intersect_disk": lambda dt: ix.intersect_disk(o, d, [0, 0, 0], [0, 0, 1], 2.0, dtype=dt),
        "intersect_triangles": lambda dt: ix.intersect_triangles(o, d, *tri, dtype=dt).t,
        "intersect_triangles_culled": lambda dt: ix.intersect_triangles_culled(
            o, d, *tri, np.array([[0.0, -1.0 / 3, 0.0]]), np.array([1.6]), dtype=dt).t,
        "pixel_directions": lambda dt: pixel_directions(cam, np.linspace(0, 1, 7), np.linspace(1, 0, 7), dt),
        "primary_rays": lambda dt: primary_rays(cam, 4, dtype=dt)[1],
        "subpixel_rays": lambda dt: subpixel_rays(cam, np.array([0, 3]), np.array([1, 4]), 3, dtype=dt)[1],
        "point light": lambda dt: PointLight((0.2, 0.1, 3.0), intensity=[1.0, 2.0, 3.0]).illuminate(pts, dtype=dt).E_perp,
        "directional light": lambda dt: DirectionalLight((0.3, 0.1, -1.0), 2.0).irradiance_at(pts, n, dtype=dt),
        "spot, cosine profile": lambda dt: SpotLight((0, 0, 3.0), (0, 0, 0), intensity=5.0,
                                                     profile=CosineProfile(20.0)).illuminate(pts, dtype=dt).E_perp,
        "spot, Mitsuba profile": lambda dt: SpotLight((0, 0, 3.0), (0, 0, 0), intensity=5.0,
                                                      profile=MitsubaProfile(40.0)).illuminate(pts, dtype=dt).E_perp,
        "shading_frame": lambda dt: shading_frame(dirs, dt).to_local(pts),
        "phong_illumination + ambient": lambda dt: phong_illumination(
            pts, dirs, up, make_brdf("beckmann", kd=0.3, ks=0.5, alpha=0.2),
            [PointLight((0.2, 0.1, 3.0), intensity=4.0), AmbientLight(0.5)], dtype=dt),
        "irradiance_point": lambda dt: irradiance_point(3.0, [0.0, 0.0, 4.0], pts, n, dtype=dt),
        "irradiance_polygon": lambda dt: irradiance_polygon(
            2.0, pts, dirs, [[-1, -1, 4.0], [-1, 1, 4.0], [1, 1, 4.0], [1, -1, 4.0]], dtype=dt),
        "irradiance_rectangle": lambda dt: irradiance_rectangle(2.0, pts, dirs, [0, 0, 4.0], [1, 0, 0], [0, -1, 0], dtype=dt),
        "irradiance_disk": lambda dt: irradiance_disk(2.0, pts, dirs, [0, 0, 4.0], [0, 0, -1], 1.0, dtype=dt),
        "irradiance_sphere": lambda dt: irradiance_sphere(2.0, pts, dirs, [0, 0, 4.0], 1.0, dtype=dt),
        "fog": lambda dt: __import__("lightlab.physics.fog", fromlist=["ExponentialFog"]).ExponentialFog(0.3, colour=0.2).apply(
            np.ones((64, 3), dtype=dt), np.linspace(0.0, 5.0, 64).astype(dt)),
    }
    for name in BRDFS:
        params = {"alpha": 0.2} if name in ("beckmann", "ggx") else {} if name == "lambert" else {"exponent": 30.0}
        brdf = make_brdf(name, kd=0.2, **({"ks": 0.5} if name != "lambert" else {}), **params)
        calls[f"BRDF {name}"] = lambda dt, b=brdf: b.eval(up, up[::-1], dtype=dt)
    return calls


@pytest.mark.parametrize("name", list(_pairs_of_calls()))
def test_entry_point_returns_float32_close_to_float64(name):
    call = _pairs_of_calls()[name]
    a, b = np.asarray(call(np.float64)), np.asarray(call(np.float32))
    assert a.dtype == np.float64 and b.dtype == np.float32, (a.dtype, b.dtype)
    finite = np.isfinite(a)
    assert np.array_equal(finite, np.isfinite(b))  # the same misses (inf) and hits
    scale = np.max(np.abs(a[finite])) if finite.any() else 1.0
    assert np.max(np.abs(b[finite] - a[finite]), initial=0.0) <= AGREE_RTOL32 * scale, name


def test_reference_images_in_float32():
    # small renders of scenes with edges, shadows, highlights, fog, area lights and a spot
    import dataclasses

    for name in ("spotlight", "area_light", "fog_exponential", "ambient_phong"):
        scene = load_scene(name)
        cam = scene.cameras[0]
        cam = dataclasses.replace(cam, width=16, height=max(1, cam.height * 16 // cam.width))
        a = Renderer(scene).render(cam, 4).radiance
        im = Renderer(scene, np.float32).render(cam, 4)
        assert im.radiance.dtype == np.float32 and np.isfinite(im.radiance).all() and not im.overflow
        assert np.max(np.abs(im.radiance - a)) <= IMAGE_RTOL32 * a.max(), name


# -- 4. no NaN or Inf in float32; out of range says so --------------------------------------------------
EXTREME_BRDFS = [
    ("phong", {"exponent": 1e300}), ("modified-phong", {"exponent": 1e300}), ("blinn-phong", {"exponent": 1e39}),
    ("normalized-blinn-phong", {"exponent": 1e300}), ("blinn-phong-exact", {"exponent": 1e300}),
    ("blinn-phong-exact", {"exponent": 0.0}), ("beckmann", {"alpha": 1e-25}), ("beckmann", {"alpha": 1e-3}),
    ("beckmann", {"alpha": 1e30}), ("lambert", {}),
    ("ggx", {"alpha": 1e-25}), ("ggx", {"alpha": 1e-3}), ("ggx", {"alpha": 1e30}),
    ("ggx", {"alpha": 1e-25, "masking": "height-correlated"}), ("ggx", {"alpha": 1e-3, "masking": "height-correlated"}),
    ("ggx", {"alpha": 1e30, "masking": "height-correlated"}),
    ("ggx", {"alpha": 1e-3, "fresnel": "schlick", "f0": 0.0}),
    ("ggx", {"alpha": 0.3, "fresnel": "conductor", "eta": (0.2, 0.4, 1.5), "k": (3.0, 2.5, 1.9)}),
    ("beckmann", {"alpha": 1e-3, "fresnel": "conductor", "eta": 0.05, "k": 4.0}),
]


@pytest.mark.parametrize("name,params", EXTREME_BRDFS, ids=[f"{n}-{p}" for n, p in EXTREME_BRDFS])
def test_brdfs_finite_in_float32_at_extremes(name, params):
    c = [1e-30, 1e-8, 0.0, 1e-3, 1.0]
    dirs = [(math.sqrt(1 - x * x), 0.0, x) for x in c] + [(-math.sqrt(1 - x * x), 0.0, x) for x in c] + [(0.0, 0.0, 1.0)]
    wi, wo = np.array([a for a in dirs for _ in dirs]), np.array([b for _ in dirs for b in dirs])
    with np.errstate(all="raise", under="ignore"):  # no floating-point warning escapes either
        f = make_brdf(name, kd=0.2, **({"ks": 0.7} if name != "lambert" else {}), **params).eval(wi, wo, dtype=np.float32)
    assert f.dtype == np.float32 and np.all(np.isfinite(f)) and np.all(f >= 0)
    if name == "normalized-blinn-phong":
        # at the peak (wi = wo = n) f = kd/pi + ks (m+8)/(8 pi): beyond float32, capped at its largest float
        assert f[-1, 1] == np.float32(F32_MAX)


def test_point_light_out_of_range_in_float32():
    x = [[0.0, 0.0, 0.0]]
    # E = I / d^2 = 1e46 > 3.4e38: capped at the largest float32 (never Inf)
    assert PointLight((0, 0, 1e-8), intensity=1e30).illuminate(x, dtype=np.float32).E_perp[0, 0] == np.float32(F32_MAX)
    # an intensity beyond float32 enters as its largest float: E capped again
    assert PointLight((0, 0, 1.0), intensity=1e300).illuminate(x, dtype=np.float32).E_perp[0, 0] == np.float32(F32_MAX)
    # at the light (d = 0): I / D2_MIN with float32's D2_MIN = its smallest normal 2^-126, no NaN
    ill = PointLight((0, 0, 0.0), intensity=1.0).illuminate(x, dtype=np.float32)
    assert ill.E_perp[0, 0] == np.float32(2.0**126) and ill.wi.tolist() == [[0.0, 0.0, 1.0]]
    assert PointLight((0, 0, 0.0), intensity=1e30).illuminate(x, dtype=np.float32).E_perp[0, 0] == np.float32(F32_MAX)
    # E = 1e-46 < 1.4e-45: 0
    assert PointLight((0, 0, 1e8), intensity=1e-30).illuminate(x, dtype=np.float32).E_perp[0, 0] == 0.0


@pytest.mark.parametrize("intensity,lh,overflow", [
    (2.0, 1.5, False),   # in range
    (3e38, 1e-3, True),  # an in-range intensity 1 mm above the plane: L ~ 5e43 under the light, capped
    (1e300, 1.5, True),  # an intensity beyond float32: it enters as 3.4e38, the image says so
    (1e-60, 1.5, True),  # one below float32's subnormals: 0, the image says so
], ids=["in-range", "result-beyond", "input-beyond", "input-below"])
def test_render_says_overflow(tmp_path, intensity, lh, overflow):
    scene = load_scene(plane_scene(tmp_path, I=intensity, lh=lh, lx=0.0, ly=0.0, W=5, H=5))
    im = Renderer(scene, np.float32).render(spp=1)
    assert np.isfinite(im.radiance).all() and im.overflow is overflow
    if lh < 1e-2:
        assert im.radiance[2, 2, 0] == np.float32(F32_MAX)  # the centre pixel looks at the point under the light
    if intensity < 1e-50:
        assert np.all(im.radiance == 0.0)  # the true L ~ 1e-61 is below float32's subnormals
    assert Renderer(scene).render(spp=1).overflow is False  # float64 holds them all


# -- the command line ----------------------------------------------------------------------------------
def run_cli(argv, capsys, cwd):
    old = os.getcwd()
    os.chdir(cwd)
    try:
        status = main(argv)
    finally:
        os.chdir(old)
    out, err = capsys.readouterr()
    return status, out, err


def test_cli_render_float32(tmp_path, capsys):
    status, out, err = run_cli(["render", str(plane_scene(tmp_path)), "--out", "p.exr", "--dtype", "float32"],
                               capsys, tmp_path)
    assert status == 0, err
    rgb, meta = read_exr(tmp_path / "p.exr")
    assert meta["lightlab_dtype"] == "float32" and "float32" in out
    want = Renderer(load_scene(plane_scene(tmp_path)), np.float32).render(spp=1).radiance
    assert np.array_equal(rgb, want)  # the EXR holds float32: bit-exact
    status, out, err = run_cli(["render", str(plane_scene(tmp_path)), "--out", "q.exr"], capsys, tmp_path)
    assert status == 0 and read_exr(tmp_path / "q.exr")[1]["lightlab_dtype"] == "float64"


@pytest.mark.parametrize("argv", [
    ["render", "lambert_sphere", "--out", "x.exr", "--dtype", "float16"],
    ["render", "lambert_sphere", "--out", "x.exr", "--dtype", "double"],
    ["energy", "lambert", "--dtype", "int"],
    ["render", "lambert_sphere", "--out", "x.exr", "--renderer", "mitsuba", "--dtype", "float32"],
], ids=["render-float16", "render-double", "energy-int", "mitsuba"])
def test_cli_bad_dtype_one_line_exit_2(argv, tmp_path, capsys):
    status, out, err = run_cli(argv, capsys, tmp_path)
    assert status == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--dtype" in lines[0] and "Traceback" not in err, err
    assert not list(tmp_path.iterdir())  # nothing written


def test_cli_energy_float32(tmp_path, capsys):
    status, out, err = run_cli(["energy", "modified-phong", "--param", "exponent=100", "--angles", "0,30",
                                "--json", "--dtype", "float32"], capsys, tmp_path)
    assert status == 0, err
    doc = json.loads(out)
    assert doc["dtype"] == "float32" and abs(doc["albedo"][0] - 1.0) <= ALBEDO_RTOL32
    status, out, _ = run_cli(["energy", "modified-phong", "--param", "exponent=100", "--angles", "0", "--json"],
                             capsys, tmp_path)
    assert status == 0 and "dtype" not in json.loads(out)


def test_probe_overflow_is_flagged_in_float32(tmp_path):
    """A probe whose true irradiance lies beyond float32's largest value (3.4e38) is capped there and says
    so (``overflow``), never a silent inf; the same probe in float64 fits and is not flagged."""
    import math

    from lightlab.render.renderer import Renderer
    from lightlab.scene import load_scene

    path = tmp_path / "bright.toml"
    path.write_text("""\
name = "bright"
[[lights]]
type = "point"
position = [0.0, 0.0, 1e-10]
intensity = 1e20
[[shapes]]
name = "floor"
type = "rectangle"
size = [1.0, 1.0]
bsdf = { type = "lambert", kd = 0.5 }
[[probes]]
name = "under"
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
""")
    scene = load_scene(path)
    (p32,) = Renderer(scene, dtype=np.float32).probes()
    assert p32.overflow and p32.to_dict()["overflow"] is True
    assert np.all(p32.E == np.finfo(np.float32).max) and np.all(np.isfinite(p32.L))
    (p64,) = Renderer(scene).probes()
    # E = I / d^2 = 1e20 / 1e-20 = 1e40: beyond float32, within float64 (1e-12: a few roundings)
    assert not p64.overflow and "overflow" not in p64.to_dict()
    np.testing.assert_allclose(p64.E, 1e40, rtol=1e-12)
    np.testing.assert_allclose(p64.L, 0.5 / math.pi * 1e40, rtol=1e-12)
