"""
Tests of lightlab's ray caster (:mod:`lightlab.render.renderer`) against closed forms.

Every expected value is computed here, independently of the code under test: from the scene file
itself (read with :mod:`tomllib`, not through lightlab's loader), with this file's own camera
geometry, ray intersection, shading formulas and quadratures. The renderer is only ever the thing
measured. Tolerances are named constants, each with the reason for its size.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene

SCENES = Path(__file__).resolve().parents[2] / "reference_scenes"
AREA_TWO_LAMPS = Path(__file__).resolve().parents[1] / "scenes" / "area_light_two_lamps.toml"
"""The shipped area_light scene as it was before its sphere emitter and walls (two lamps, four probes)."""

# -- tolerances ------------------------------------------------------------------------------------
EXACT_RTOL = 1e-12
"""Closed forms evaluated in float64 on both sides (a few dozen roundings, condition ~1): the
differences are O(1e-15); 1e-12 leaves three orders of magnitude and still catches any wrong
factor, exponent or sign."""

QUAD_RTOL = 1e-12
"""This file's brute-force Gauss quadratures of area-light irradiance (emitters ~1 m across, 1 m
away: the integrand is analytic on the emitter) converge spectrally: orders 24, 48 and 96 agree
to 1e-15 and the test asserts < 1e-13 between 48 and 96, so 1e-12 bounds their error with margin
while being far below any modelling mistake (a missing cos, a wrong radius: > 1e-2). Measured
agreement with the renderer's closed forms: 1.4e-15."""

IMAGE_RTOL_SPP16 = 1e-9
"""Box-filter footprint average of a smooth irradiance by the renderer's 4 x 4 Gauss rule, vs the
exact solid-angle closed form: measured 7e-12 for the test's plane scene (the rule's error falls
like (pixel size / light height)^8); 1e-9 is a safe bound, still far below spp = 9's 7e-9."""

IMAGE_RTOL_SPP64 = 1e-13
"""Same with the 8 x 8 rule: measured 1e-14 (rounding level)."""

ROUNDING_FLOOR = 1e-13
"""Below this relative error two float64 image computations differ by rounding only (pixel values
are sums of up to 64 products; measured ~1e-14): no ordering between them is meaningful."""

INVARIANCE_RTOL = 1e-12
"""Cameras at 1, 10 and 100 m whose footprints coincide on the plane: the hit points differ only
by rounding of o + t d (|t| <= 100 -> ~1e-14 m), the radiance by the same relative amount."""

GEOMETRY_RTOL = 1e-10
"""Per-pixel ray-sphere / ray-plane hits computed here vs the renderer's: both solve the same
quadratic or linear equation in float64, but by different formulas; near the silhouette of a
sphere the root is ill-conditioned (~1/sqrt(discriminant)). Measured on lambert_sphere: 3e-14 of
the image maximum, 2.6e-12 relative where L > 1e-3 max (near the terminator, where L ~ cos -> 0)."""

VERTEX_RTOL = 1e-9
"""A ray aimed exactly at a mesh vertex hits within ~1e-16 m of it, so barycentrics are (1, 0, 0)
to ~1e-15; Blinn-Phong with m = 64 amplifies a normal error by ~m: < 1e-12 expected."""


def kd_of(bsdf: dict) -> np.ndarray:
    """RGB kd of a scene file's bsdf table (the loader's default is 0.5)."""
    return np.broadcast_to(np.asarray(bsdf.get("kd", 0.5), dtype=float), (3,))


# -- independent helpers ---------------------------------------------------------------------------
def read_toml(path: str | Path) -> dict:
    path = Path(path)
    if not path.suffix:
        path = SCENES / f"{path}.toml"
    with open(path, "rb") as f:
        return tomllib.load(f)


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def write_scene(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def camera_rays(cam: dict, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole rays through film points (u right, v down, both in [0, 1]) of a camera table.

    The documented conventions: horizontal fov, image right = forward x up, row 0 at the top.
    """
    o = np.asarray(cam["origin"], dtype=float)
    forward = unit(np.subtract(cam["target"], o))
    right = unit(np.cross(forward, cam.get("up", [0.0, 0.0, 1.0])))
    up = np.cross(right, forward)
    tan_half = math.tan(math.radians(cam.get("fov", 40.0)) / 2)
    aspect = cam.get("height", 64) / cam.get("width", 64)
    x = (2 * u - 1) * tan_half
    y = (1 - 2 * v) * tan_half * aspect
    d = unit(x[..., None] * right + y[..., None] * up + forward)
    return np.broadcast_to(o, d.shape), d


def pixel_centre_rays(cam: dict) -> tuple[np.ndarray, np.ndarray]:
    """Rays through every pixel centre, shape (H, W, 3) (a 1-node footprint rule is the centre)."""
    w, h = cam.get("width", 64), cam.get("height", 64)
    u = (np.arange(w)[None, :] + 0.5) / w
    v = (np.arange(h)[:, None] + 0.5) / h
    u, v = np.broadcast_arrays(u, v)
    return camera_rays(cam, u, v)


def hit_sphere(o, d, centre, radius):
    """Nearest t > 0 of rays with a sphere (inf on a miss); textbook quadratic, unit d."""
    oc = o - np.asarray(centre, dtype=float)
    b = np.sum(oc * d, axis=-1)
    c = np.sum(oc * oc, axis=-1) - radius * radius
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        s = np.sqrt(disc)
    t = np.where(disc >= 0, -b - s, np.inf)
    return np.where(t > 0, t, np.inf)


def hit_plane(o, d, point, normal):
    """t of rays with an infinite plane (inf when parallel or behind)."""
    n = np.asarray(normal, dtype=float)
    den = np.sum(d * n, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.sum((np.asarray(point, dtype=float) - o) * n, axis=-1) / den
    return np.where((den != 0) & (t > 0), t, np.inf)


def hit_triangles(o, d, v0, v1, v2):
    """Nearest triangle index (-1 for none) and t for rays (N, 3) against triangles (T, 3)."""
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(d[:, None, :], e2[None])
    det = np.sum(e1[None] * p, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o[:, None, :] - v0[None]
        a = np.sum(s * p, axis=-1) * inv
        q = np.cross(s, e1[None])
        b = np.sum(d[:, None, :] * q, axis=-1) * inv
        t = np.sum(e2[None] * q, axis=-1) * inv
    ok = (np.abs(det) > 1e-300) & (a >= 0) & (b >= 0) & (a + b <= 1) & (t > 0)
    t = np.where(ok, t, np.inf)
    idx = np.argmin(t, axis=1)
    tmin = t[np.arange(len(t)), idx]
    return np.where(np.isfinite(tmin), idx, -1), tmin


def blinn_phong(n, wi, wo, kd, ks, m):
    """Unnormalised Blinn-Phong f = kd / pi + ks (n.h)^m (lightlab's "blinn-phong"), (..., 3)."""
    h = unit(wi + wo)
    nh = np.maximum(np.sum(n * h, axis=-1), 0.0)
    return np.asarray(kd) / math.pi + (ks * nh ** m)[..., None] * np.ones(3)


def point_lit_radiance(p, n, wo, light_pos, intensity, kd, ks=0.0, m=1.0):
    """Radiance of a point-lit (unshadowed) Blinn-Phong surface: f E_perp cos, 0 when back-facing."""
    dv = np.asarray(light_pos, dtype=float) - p
    d2 = np.sum(dv * dv, axis=-1)
    wi = dv / np.sqrt(d2)[..., None]
    cos_i = np.sum(n * wi, axis=-1)
    cos_o = np.sum(n * wo, axis=-1)
    f = blinn_phong(n, wi, wo, kd, ks, m)
    L = f * (intensity * np.maximum(cos_i, 0.0) / d2)[..., None]
    return np.where(((cos_i > 0) & (cos_o > 0))[..., None], L, 0.0)


def analytic_sphere_image(cam: dict, centre, radius, light_pos, intensity, kd, ks=0.0, m=1.0):
    """Pixel-centre radiance of an analytic sphere under a point light, computed here."""
    o, d = pixel_centre_rays(cam)
    t = hit_sphere(o, d, centre, radius)
    hit = np.isfinite(t)
    p = o + np.where(hit, t, 0.0)[..., None] * d
    n = unit(p - np.asarray(centre, dtype=float))
    L = point_lit_radiance(p, n, -d, light_pos, intensity, kd, ks, m)
    return np.where(hit[..., None], L, 0.0), hit


def probes_by_name(scene_name_or_path) -> dict:
    return {p.name: p for p in Renderer(load_scene(scene_name_or_path)).probes()}


def assert_rel(actual, expected, rtol, what=""):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = np.maximum(np.abs(expected), 1e-300)
    err = np.max(np.abs(actual - expected) / scale)
    assert err <= rtol, f"{what}: relative error {err:.3g} > {rtol:g} (got {actual}, expected {expected})"


# =================================================================================================
# 1. Probes
# =================================================================================================
def _shape_table(data: dict, name: str) -> dict:
    return next(s for s in data["shapes"] if s["name"] == name)


def test_inverse_square_probes():
    data = read_toml("inverse_square")
    (light,) = data["lights"]
    lp, intensity = np.asarray(light["position"], dtype=float), float(light["intensity"])
    got = probes_by_name("inverse_square")
    assert len(got) == len(data["probes"]) == 18
    for pr in data["probes"]:
        shape = _shape_table(data, pr["shape"])
        p = np.asarray(pr["position"], dtype=float)
        n = unit(shape["normal"])
        dv = lp - p
        d2 = float(dv @ dv)
        cos = max(float(n @ dv) / math.sqrt(d2), 0.0)
        E = intensity * cos / d2
        assert_rel(got[pr["name"]].E, [E] * 3, EXACT_RTOL, pr["name"] + " E")
        assert_rel(got[pr["name"]].L, kd_of(shape["bsdf"]) / math.pi * E, EXACT_RTOL, pr["name"] + " L")
        # the label's promise: on-axis cos = 1, tilted cos = cos 60 deg (file digits: 1e-11)
        assert cos == pytest.approx(1.0 if pr["name"].startswith("on-axis") else 0.5, rel=1e-10)


def test_cosine_law_probes():
    data = read_toml("cosine_law")
    (light,) = data["lights"]
    wi = -unit(light["direction"])
    E_perp = float(light["irradiance"])
    got = probes_by_name("cosine_law")
    assert len(got) == 10
    for pr in data["probes"]:
        shape = _shape_table(data, pr["shape"])
        n = unit(shape["normal"])
        E = E_perp * max(float(n @ wi), 0.0)
        # and the angle the probe's name states (the file's normals have 15 digits)
        theta = float(re.search(r"theta=(\d+)", pr["name"]).group(1))
        assert E == pytest.approx(2.0 * math.cos(math.radians(theta)), rel=1e-12)
        assert_rel(got[pr["name"]].E, [E] * 3, EXACT_RTOL, pr["name"] + " E")
        assert_rel(got[pr["name"]].L, kd_of(shape["bsdf"]) / math.pi * E, EXACT_RTOL, pr["name"] + " L")


def test_attenuation_probes():
    """E = sum over the lights of I cos / (kc + kl d + kq d^2) (physical light: [0, 0, 1]).

    Both lights light both floors (shadows = false, nothing between them): the far light adds
    ~2e-4 relative at the probes, so it is summed, not neglected.
    """
    data = read_toml("attenuation")
    got = probes_by_name("attenuation")
    assert len(got) == 6
    for pr in data["probes"]:
        shape = _shape_table(data, pr["shape"])
        p = np.asarray(pr["position"], dtype=float)
        n = unit(shape["normal"])
        E = 0.0
        for light in data["lights"]:
            kc, kl, kq = light.get("attenuation", [0.0, 0.0, 1.0])
            dv = np.asarray(light["position"], dtype=float) - p
            d = math.sqrt(float(dv @ dv))
            E += light["intensity"] * max(float(n @ dv) / d, 0.0) / (kc + kl * d + kq * d * d)
        assert_rel(got[pr["name"]].E, [E] * 3, EXACT_RTOL, pr["name"] + " E")
        assert_rel(got[pr["name"]].L, kd_of(shape["bsdf"]) / math.pi * E, EXACT_RTOL, pr["name"] + " L")
    # the seed's attenuation directly under the light: d = 1 -> 1 / (1 + 0.5 + 0.25) (+ far light)
    assert got["attenuated x=0"].E[0] == pytest.approx(1 / 1.75, rel=3e-4)


def _spot_profile(light: dict, angle: float) -> float:
    """The two documented spot profiles, written from their definitions."""
    if light.get("profile", "mitsuba") == "cosine":
        return max(math.cos(angle), 0.0) ** light["exponent"]
    cutoff = math.radians(light.get("cutoff_angle", 20.0))
    beam = math.radians(light.get("beam_width", 0.75 * math.degrees(cutoff)))
    if angle <= beam:
        return 1.0
    if angle >= cutoff:
        return 0.0
    return (cutoff - angle) / (cutoff - beam)  # linear in the angle


def test_spotlight_probes():
    data = read_toml("spotlight")
    floor = _shape_table(data, "floor")
    n = unit(floor["normal"])
    got = probes_by_name("spotlight")
    assert len(got) == 9
    expected_profile = {"mitsuba 0deg": 1.0, "mitsuba 10deg": 1.0, "mitsuba 20deg": 0.5,
                        "mitsuba 24deg": 0.1, "mitsuba 30deg": 0.0}
    for pr in data["probes"]:
        p = np.asarray(pr["position"], dtype=float)
        E = 0.0
        for light in data["lights"]:
            lp = np.asarray(light["position"], dtype=float)
            axis = unit(np.subtract(light["target"], lp))
            dv = lp - p
            d = math.sqrt(float(dv @ dv))
            emit = -dv / d
            angle = math.acos(min(1.0, float(emit @ axis)))
            E += light["intensity"] * _spot_profile(light, angle) * max(float(n @ dv) / d, 0.0) / d**2
        assert_rel(got[pr["name"]].E, [E] * 3, EXACT_RTOL, pr["name"] + " E")
        assert_rel(got[pr["name"]].L, kd_of(floor["bsdf"]) / math.pi * E, EXACT_RTOL, pr["name"] + " L")
        if pr["name"] in expected_profile:
            # the label's angle alone: d = 2 / cos(a), cos(theta) = cos(a) -> E = I f cos^3 / 4; the
            # cosine spot, 4 m away (>= 61 deg off its axis, cos^20 < 1e-6, times its cos / d^2),
            # adds < 1e-7 relative even where the Mitsuba profile is down to 0.1 (5e-9 W/m^2 at 30 deg)
            a = math.radians(float(re.search(r"(\d+)deg", pr["name"]).group(1)))
            own = 5.0 * expected_profile[pr["name"]] * math.cos(a) ** 3 / 4.0
            assert got[pr["name"]].E[0] == pytest.approx(own, rel=2e-7, abs=1e-8)
    assert got["mitsuba 30deg"].E[0] < 1e-8  # beyond the cutoff: only the far cosine spot's 5e-9
    assert got["cosine 20deg"].E[0] == pytest.approx(5.0 * math.cos(math.radians(20)) ** 23 / 4.0, rel=1e-9)


# -- area lights ---------------------------------------------------------------------------------
def _gauss(n: int, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return a + (b - a) * (x + 1) / 2, w * (b - a) / 2


def _irradiance_quadrature(p, n_r, nodes, normals, weights, Le) -> float:
    """E = integral Le cos_r cos_e / r^2 dA over an emitter given as quadrature nodes."""
    dv = nodes - p
    r2 = np.sum(dv * dv, axis=-1)
    r = np.sqrt(r2)
    cos_r = np.sum(dv * n_r, axis=-1) / r
    cos_e = -np.sum(dv * normals, axis=-1) / r
    g = np.where((cos_r > 0) & (cos_e > 0), cos_r * cos_e / r2, 0.0)
    return float(Le * np.sum(g * weights))


def _disk_nodes(centre, normal, radius, order):
    """Polar tensor rule over a disk: Gauss-Legendre in r (with the r dr Jacobian), the periodic
    trapezoid rule (spectrally accurate) in phi; an in-plane basis built here."""
    nrm = unit(normal)
    a = unit(np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0]))
    b = np.cross(nrm, a)
    r, wr = _gauss(order, 0.0, radius)
    phi = 2 * math.pi * np.arange(2 * order) / (2 * order)
    pts = (np.asarray(centre, dtype=float)
           + r[:, None, None] * (np.cos(phi)[None, :, None] * a + np.sin(phi)[None, :, None] * b))
    w = np.outer(wr * r, np.full(phi.size, 2 * math.pi / phi.size))
    return pts.reshape(-1, 3), np.broadcast_to(nrm, (pts.size // 3, 3)), w.ravel()


def _rectangle_nodes(centre, normal, tangent, size, order):
    """Tensor Gauss-Legendre rule over a rectangle (u along tangent, v = normal x u)."""
    nrm = unit(normal)
    u = unit(tangent)
    v = np.cross(nrm, u)
    x, wx = _gauss(order, -size[0] / 2, size[0] / 2)
    y, wy = _gauss(order, -size[1] / 2, size[1] / 2)
    pts = np.asarray(centre, dtype=float) + x[:, None, None] * u + y[None, :, None] * v
    return pts.reshape(-1, 3), np.broadcast_to(nrm, (x.size * y.size, 3)), np.outer(wx, wy).ravel()


def _polygon_irradiance(p, n, corners, Le) -> float:
    """Lambert's closed form for a uniform polygon: E = Le/2 |sum_i angle_i (n . unit(r_i x r_i+1))|."""
    r = unit(np.asarray(corners, dtype=float) - p)
    total = 0.0
    for i in range(len(r)):
        a, b = r[i], r[(i + 1) % len(r)]
        c = np.cross(a, b)
        angle = math.atan2(float(np.linalg.norm(c)), float(a @ b))
        total += angle * float(n @ unit(c))
    return Le * abs(total) / 2


def _area_scene_emitters(data: dict, order: int):
    out = []
    for light in data["lights"]:
        s = _shape_table(data, light["shape"])
        Le = float(light["radiance"])
        if s["type"] == "disk":
            out.append((Le, _disk_nodes(s["center"], s["normal"], s["radius"], order)))
        else:
            out.append((Le, _rectangle_nodes(s["center"], s["normal"], s["tangent"], s["size"], order)))
    return out


def test_area_light_probes_against_brute_force_quadrature():
    data = read_toml(AREA_TWO_LAMPS)
    floor = _shape_table(data, "floor")
    n_r = unit(floor["normal"])
    got = probes_by_name(AREA_TWO_LAMPS)
    assert len(got) == 4
    coarse, fine = _area_scene_emitters(data, 48), _area_scene_emitters(data, 96)
    for pr in data["probes"]:
        p = np.asarray(pr["position"], dtype=float)
        E = sum(_irradiance_quadrature(p, n_r, *nodes, Le) for Le, nodes in fine)
        E_coarse = sum(_irradiance_quadrature(p, n_r, *nodes, Le) for Le, nodes in coarse)
        assert abs(E - E_coarse) <= 1e-13 * E  # the quadrature itself has converged
        assert_rel(got[pr["name"]].E, [E] * 3, QUAD_RTOL, pr["name"] + " E")
        assert_rel(got[pr["name"]].L, kd_of(floor["bsdf"]) / math.pi * E, QUAD_RTOL, pr["name"] + " L")


def test_area_light_under_disk_closed_form():
    """On the disk's axis E_disk = pi Le R^2 / (h^2 + R^2); the panel adds Lambert's polygon formula."""
    data = read_toml(AREA_TWO_LAMPS)
    disk = _shape_table(data, "disk_lamp")
    panel = _shape_table(data, "panel_lamp")
    Le = {light["shape"]: float(light["radiance"]) for light in data["lights"]}
    p = np.array([-1.5, 0.0, 0.0])
    assert np.allclose(p, disk["center"][:2] + [0.0])  # the probe is on the disk's axis
    h, R = disk["center"][2] - p[2], disk["radius"]
    E_disk = math.pi * Le["disk_lamp"] * R * R / (h * h + R * R)
    c, u = np.asarray(panel["center"], dtype=float), unit(panel["tangent"])
    v = np.cross(unit(panel["normal"]), u)
    hu, hv = panel["size"][0] / 2, panel["size"][1] / 2
    corners = [c - hu * u - hv * v, c + hu * u - hv * v, c + hu * u + hv * v, c - hu * u + hv * v]
    E_panel = _polygon_irradiance(p, np.array([0.0, 0.0, 1.0]), corners, Le["panel_lamp"])
    got = probes_by_name(AREA_TWO_LAMPS)["under disk"]
    assert_rel(got.E, [E_disk + E_panel] * 3, EXACT_RTOL, "under disk")


def test_area_light_disk_alone_on_axis(tmp_path):
    """The disk's on-axis closed form alone (the panel's light removed from the file)."""
    text = AREA_TWO_LAMPS.read_text()
    text = text.replace('[[lights]]\ntype = "area"\nshape = "panel_lamp"\nradiance = 2.0\n', "")
    assert "panel_lamp\"\nradiance" not in text
    got = probes_by_name(write_scene(tmp_path, "disk_only", text))["under disk"]
    assert_rel(got.E, [math.pi * 2.0 * 0.25 / (1.0 + 0.25)] * 3, EXACT_RTOL, "disk alone")


def test_area_light_quadrature_path_converges_spectrally(tmp_path):
    """With shadows on and a shape that may shadow every probe (a speck just above each lamp: inside
    the conservative cone around the lamp's bounding sphere, so the renderer must trace shadow rays,
    yet beyond the lamp's emitting side, so none meets it) the renderer integrates the emitters with
    its samples x samples Gauss rule instead of the closed forms. Against this file's converged
    quadrature: measured 3e-3, 7e-5, 1e-9, 3e-15 for samples = 2, 4, 8, 16 (smooth integrand)."""
    data = read_toml(AREA_TWO_LAMPS)
    n_r = unit(_shape_table(data, "floor")["normal"])
    own = {pr["name"]: sum(_irradiance_quadrature(np.asarray(pr["position"], dtype=float), n_r, *nodes, Le)
                           for Le, nodes in _area_scene_emitters(data, 64)) for pr in data["probes"]}
    specks = "".join(f'\n[[shapes]]\nname = "speck_{k}"\ntype = "sphere"\ncenter = [{x}, 0.0, 1.25]\nradius = 0.01\n'
                     for k, x in enumerate((-1.5, 1.5)))
    text = AREA_TWO_LAMPS.read_text().replace("shadows = false", "shadows = true") + specks
    errors = []
    for samples in (2, 4, 8, 16):
        scene_text = text.replace("radiance = 2.0\n", f"radiance = 2.0\nsamples = {samples}\n")
        assert scene_text.count(f"samples = {samples}") == 2
        renderer = Renderer(load_scene(write_scene(tmp_path, f"occluded_{samples}", scene_text)))
        got = {p.name: p for p in renderer.probes()}
        assert renderer.emitter_points["fixed"] > 0 and renderer.emitter_points["exact"] == 0  # the rule, every probe
        errors.append(max(abs(got[name].E[0] / E - 1) for name, E in own.items()))
    assert errors[0] > errors[1] > errors[2] > errors[3], errors
    assert errors[2] <= 1e-7 and errors[3] <= QUAD_RTOL, errors


def test_area_light_image_pixel_centres():
    """Pixel centres of area_light.toml: floor points show kd/pi E with E from this file's quadrature,
    the lamps are seen from above, their back (one-sided emitters and BRDFs): black; the sky black."""
    data = read_toml(AREA_TWO_LAMPS)
    cam = data["camera"]
    o, d = pixel_centre_rays(cam)
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    floor, disk, panel = (_shape_table(data, n) for n in ("floor", "disk_lamp", "panel_lamp"))

    def planar_t(shape, inside):
        t = hit_plane(o, d, shape["center"], shape["normal"])
        p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d - np.asarray(shape["center"], dtype=float)
        return np.where(np.isfinite(t) & inside(p), t, np.inf)

    def in_rect(shape):  # both rectangles are axis-aligned in x, y (asserted)
        assert abs(unit(shape["normal"])[2]) == 1.0 and shape.get("tangent", [1.0, 0.0, 0.0]) == [1.0, 0.0, 0.0]
        return lambda q: (np.abs(q[:, 0]) <= shape["size"][0] / 2) & (np.abs(q[:, 1]) <= shape["size"][1] / 2)

    t_floor = planar_t(floor, in_rect(floor))
    t_disk = planar_t(disk, lambda q: np.hypot(q[:, 0], q[:, 1]) <= disk["radius"])
    t_panel = planar_t(panel, in_rect(panel))
    lamp = np.minimum(t_disk, t_panel) < t_floor
    on_floor = np.isfinite(t_floor) & ~lamp
    assert lamp.sum() > 20 and on_floor.sum() > 3000 and (~np.isfinite(t_floor) & ~lamp).any()

    p = o[on_floor] + t_floor[on_floor, None] * d[on_floor]
    n_r = np.array([0.0, 0.0, 1.0])
    E = np.zeros(len(p))
    # order 16 per axis (as the probe test shows, the rule is spectral here; measured 2e-14 against
    # the renderer's closed forms over all ~5000 floor pixels)
    for Le, (nodes, normals, weights) in _area_scene_emitters(data, 16):
        dv = nodes[None, :, :] - p[:, None, :]
        r2 = np.sum(dv * dv, axis=-1)
        cos_r = (dv @ n_r) / np.sqrt(r2)
        cos_e = -np.sum(dv * normals[None], axis=-1) / np.sqrt(r2)
        E += Le * np.sum(np.where((cos_r > 0) & (cos_e > 0), cos_r * cos_e / r2, 0.0) * weights, axis=-1)
    img = Renderer(load_scene(AREA_TWO_LAMPS)).render(spp=1).radiance.reshape(-1, 3)
    expected = kd_of(floor["bsdf"])[0] / math.pi * E
    assert np.max(np.abs(img[on_floor] / expected[:, None] - 1)) <= QUAD_RTOL
    assert (img[~on_floor] == 0.0).all()


BULB_SCENE = """
name = "bulb"
shadows = {shadows}
[[shapes]]
name = "floor"
type = "rectangle"
size = [10.0, 10.0]
bsdf = {{ type = "lambert", kd = 0.6 }}
[[shapes]]
name = "bulb"
type = "sphere"
center = [0.0, 0.0, 1.5]
radius = 0.3
[[lights]]
type = "area"
shape = "bulb"
radiance = 3.0
samples = {samples}
""" + "".join(f"""
[[probes]]
name = "{name}"
shape = "floor"
position = {list(map(float, pos))}
view = [0.0, 0.0, 1.0]
""" for name, pos in {"below": (0, 0, 0), "near": (0.8, 0.3, 0), "far": (2, -1, 0)}.items())

SPHERE_QUADRATURE_RTOL = 5e-3
"""The renderer's rule for sphere emitters spans the whole sphere (Gauss in cos(theta), midpoint in
phi) while only the cap facing the receiver contributes: the integrand has a kink on the cap's
rim, so convergence is algebraic, not spectral. Measured 1.7e-2 (samples 8), 2.9e-3 (16),
7.1e-4 (32), 1.5e-4 (64); 5e-3 bounds the default 16."""


def _sphere_emitter_E(p) -> float:
    """A uniform sphere (radius R, radiance Le) wholly above a receiver's horizon:
    E = pi Le (R / d)^2 cos(theta), theta between the normal and the direction to the centre."""
    dv = np.array([0.0, 0.0, 1.5]) - np.asarray(p, dtype=float)
    d = float(np.linalg.norm(dv))
    assert math.acos(dv[2] / d) + math.asin(0.3 / d) < math.pi / 2  # wholly above the horizon
    return math.pi * 3.0 * (0.3 / d) ** 2 * dv[2] / d


def test_sphere_emitter_closed_form_and_quadrature(tmp_path):
    data = read_toml_text(BULB_SCENE.format(shadows="false", samples=16))
    expected = {pr["name"]: _sphere_emitter_E(pr["position"]) for pr in data["probes"]}
    # no occluder possible (shadows off): the renderer's closed form, exact
    got = probes_by_name(write_scene(tmp_path, "bulb_cf", BULB_SCENE.format(shadows="false", samples=16)))
    for name, E in expected.items():
        assert_rel(got[name].E, [E] * 3, EXACT_RTOL, name)
        assert_rel(got[name].L, [0.6 / math.pi * E] * 3, EXACT_RTOL, name)
    # shadows on, nothing that may shadow (the floor is the receiver): the closed form still
    got = probes_by_name(write_scene(tmp_path, "bulb_on", BULB_SCENE.format(shadows="true", samples=16)))
    for name, E in expected.items():
        assert_rel(got[name].E, [E] * 3, EXACT_RTOL, name)
    # shadows on and a speck inside the bulb (within the cone around it, nearer than its far side, so it may
    # shadow every probe; no ray from the floor to the bulb's lit cap meets it): the quadrature path, a measured,
    # slowly converging accuracy
    speck = '\n[[shapes]]\nname = "speck"\ntype = "sphere"\ncenter = [0.0, 0.0, 1.5]\nradius = 0.01\n'
    errors = []
    for samples in (8, 16):
        renderer = Renderer(load_scene(write_scene(tmp_path, f"bulb_q{samples}",
                                                   BULB_SCENE.format(shadows="true", samples=samples) + speck)))
        got = {p.name: p for p in renderer.probes()}
        assert renderer.emitter_points["fixed"] > 0
        errors.append(max(abs(got[name].E[0] / E - 1) for name, E in expected.items()))
    assert errors[1] <= SPHERE_QUADRATURE_RTOL and errors[1] < errors[0], errors


# =================================================================================================
# 2. Image-level closed forms
# =================================================================================================
PLANE_SCENE = """
name = "plane_point"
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
bsdf = {{ type = "lambert", kd = [0.5, 0.25, 0.125] }}
[camera]
origin = [0.0, 0.0, {D}]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = {fov}
width = {W}
height = {H}
spp = 16
"""


def _solid_angle_pixels(lx, ly, h, xe, ye) -> np.ndarray:
    """Solid angle of each axis-aligned rectangle [xe_j, xe_j+1] x [ye_i, ye_i+1] of the plane z = 0
    seen from a point at height h above (lx, ly):  integral h / d^3 dA, by the corner formula
    F(a, b) = atan(a b / (h sqrt(a^2 + b^2 + h^2))) (odd in a and b, so corners add with signs)."""
    def F(a, b):
        return np.arctan(a * b / (h * np.sqrt(a * a + b * b + h * h)))
    X, Y = xe[None, :] - lx, ye[:, None] - ly
    return np.abs(F(X[:, 1:], Y[:-1]) - F(X[:, :-1], Y[:-1]) - F(X[:, 1:], Y[1:]) + F(X[:, :-1], Y[1:]))


def _plane_pixel_averages(lx, ly, lh, I, kd, D, fov, W, H) -> np.ndarray:
    """Exact box-filtered pixels of the plane: a camera looking straight down maps the film linearly
    onto the plane (u -> x = D tan(fov/2) (2u - 1) along right = forward x up = +x, v -> y down the
    rows), so the footprint average of kd/pi I cos / d^2 = kd/pi I h / d^3 is kd/pi I Omega / A."""
    t = math.tan(math.radians(fov) / 2)
    xe = D * t * (2 * np.arange(W + 1) / W - 1)
    ye = D * t * (H / W) * (1 - 2 * np.arange(H + 1) / H)
    omega = _solid_angle_pixels(lx, ly, lh, xe, ye)
    area = np.abs(np.diff(xe))[None, :] * np.abs(np.diff(ye))[:, None]
    return (I * omega / area)[..., None] * np.asarray(kd) / math.pi


@pytest.mark.parametrize("geo", [
    # a light 1.5 m up: the radiance varies by up to ~20 % across a pixel, yet smoothly, so the
    # Gauss rule must be used (an intermediate renderer refined such pixels with a 32 x 32 midpoint
    # grid: 3.3e-6 at spp 16 and 64 alike, no longer falling with spp)
    pytest.param(dict(lx=0.3, ly=-0.2, lh=1.5, I=2.0, D=2.0, fov=60.0, W=12, H=8), id="steep"),
    # a light 6 m up: the radiance varies < 3 % across any pixel (no pixel is "rough")
    pytest.param(dict(lx=0.3, ly=-0.2, lh=6.0, I=20.0, D=2.0, fov=60.0, W=12, H=8), id="gentle"),
])
def test_lambert_plane_image_box_filter_closed_form(tmp_path, geo):
    path = write_scene(tmp_path, "plane", PLANE_SCENE.format(**geo))
    scene = load_scene(path)
    expected = _plane_pixel_averages(kd=[0.5, 0.25, 0.125], **geo)
    r = Renderer(scene)
    errors = {}
    for spp in (1, 4, 16, 64):
        img = r.render(spp=spp)
        assert img.radiance.shape == (8, 12, 3)
        assert img.spp == math.ceil(math.sqrt(spp)) ** 2
        errors[spp] = float(np.max(np.abs(img.radiance / expected - 1)))
    assert errors[16] <= IMAGE_RTOL_SPP16, errors
    assert errors[64] <= IMAGE_RTOL_SPP64, errors
    # the rule converges: each error below the previous one, until both reach rounding (1e-13)
    for lo, hi in ((1, 4), (4, 16), (16, 64)):
        assert errors[hi] < errors[lo] or max(errors[lo], errors[hi]) <= ROUNDING_FLOOR, errors
    # orientation: the brightest pixel is the one under the light (x = +0.3 right, y = -0.2 down)
    i, j = np.unravel_index(np.argmax(expected[..., 0]), expected.shape[:2])
    assert (i, j) == np.unravel_index(np.argmax(r.render(spp=16).radiance[..., 0]), (8, 12))
    assert j >= 6 and i >= 4


def test_lambert_sphere_pixel_centres():
    data = read_toml("lambert_sphere")
    cam, (light,), (ball,) = data["camera"], data["lights"], data["shapes"]
    expected, hit = analytic_sphere_image(cam, ball["center"], ball["radius"], light["position"],
                                          light["intensity"], kd_of(ball["bsdf"]))
    img = Renderer(load_scene("lambert_sphere")).render(spp=1)
    assert img.spp == 1
    got = img.radiance
    assert ((got.max(axis=-1) > 0) == (hit & (expected.max(axis=-1) > 0))).all()
    assert np.max(np.abs(got - expected)) <= GEOMETRY_RTOL * expected.max()
    inside = expected > 1e-3 * expected.max()
    assert np.max(np.abs(got[inside] / expected[inside] - 1)) <= GEOMETRY_RTOL
    assert (got[~hit] == 0).all()  # missed rays see black
    assert hit.sum() > 300  # the sphere fills a good part of the 64 x 64 frame


# =================================================================================================
# 3. Radiance invariance
# =================================================================================================
def test_radiance_invariance_three_cameras_agree():
    """D tan(fov/2) = 1 m for each camera and the view is perpendicular to the plane, so every
    footprint node of every camera lands on the same plane point: the images must be identical to
    rounding (radiance does not fall off with distance)."""
    data = read_toml("radiance_invariance")
    scene = load_scene("radiance_invariance")
    r = Renderer(scene)
    imgs = [r.render(c).radiance for c in scene.cameras]
    assert [c["name"] for c in data["camera"]] == ["d=1", "d=10", "d=100"]
    for c in data["camera"]:
        assert c["origin"][2] * math.tan(math.radians(c["fov"]) / 2) == pytest.approx(1.0, rel=1e-15)
    for other in imgs[1:]:
        assert np.max(np.abs(other / imgs[0] - 1)) <= INVARIANCE_RTOL
    # and each is the exact box-filtered plane (solid-angle closed form; measured 3.2e-13 with
    # the camera's 4 x 4 rule on 1/16 m pixels under a light 1 m up)
    expected = _invariance_expected(data)
    for img in imgs:
        assert np.max(np.abs(img / expected - 1)) <= IMAGE_RTOL_SPP16


def _invariance_expected(data: dict) -> np.ndarray:
    (light,) = data["lights"]
    lx, ly, lh = light["position"]
    cam = data["camera"][0]
    return _plane_pixel_averages(lx, ly, lh, light["intensity"], kd_of(data["shapes"][0]["bsdf"]),
                                 cam["origin"][2], cam["fov"], cam["width"], cam["height"])


# =================================================================================================
# 4. Shading models of meshes
# =================================================================================================
MESH_SCENE = """
name = "mesh_{tag}"
shadows = {shadows}
[[lights]]
{light}
[[shapes]]
name = "ball"
type = "mesh"
generator = "uv_sphere"
center = [0.0, 0.0, 0.0]
radius = 1.0
rings = {rings}
segments = {segments}
shading = "{shading}"
bsdf = {bsdf}
[camera]
origin = {origin}
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
fov = {fov}
width = {W}
height = {H}
spp = {spp}
"""

SPEC_BSDF = '{ type = "blinn-phong", kd = 0.3, ks = 0.6, exponent = 64 }'
SPEC = dict(kd=[0.3] * 3, ks=0.6, m=64.0)


def _mesh_scene(tmp_path, **kw):
    args = dict(tag="m", shadows="true", rings=6, segments=12, shading="phong", bsdf=SPEC_BSDF,
                origin="[0.0, -6.0, 1.0]", fov=30.0, W=40, H=40, spp=1,
                light='type = "point"\nposition = [3.0, -6.0, 4.0]\nintensity = 40.0')
    args.update(kw)
    text = MESH_SCENE.format(**args)
    return write_scene(tmp_path, f"mesh_{args['shading']}_{args['rings']}_{args['tag']}", text), read_toml_text(text)


def read_toml_text(text: str) -> dict:
    return tomllib.loads(text)


def test_flat_shading_constant_per_face(tmp_path):
    """Directional light + Lambert: flat shading gives kd/pi E max(n_face . l, 0), the same value for
    every footprint node on a face, so a pixel whose whole footprint lies in one face has that value."""
    light = 'type = "directional"\ndirection = [-0.3, 0.5, -0.8]\nirradiance = 2.0'
    # shadows off: a face lit on a convex mesh cannot be shadowed by the mesh (and it saves time)
    path, data = _mesh_scene(tmp_path, shading="flat", bsdf='{ type = "lambert", kd = 0.7 }', light=light,
                             W=32, H=32, spp=4, fov=26.0, shadows="false")
    scene = load_scene(path)
    m = scene.shapes[0].mesh
    v0, v1, v2 = (m.vertices[m.faces[:, k]] for k in range(3))
    n_face = unit(np.cross(v1 - v0, v2 - v0))
    assert (np.sum(n_face * (v0 + v1 + v2), axis=-1) > 0).all()  # outward
    wi = -unit(data["lights"][0]["direction"])
    face_value = 0.7 / math.pi * 2.0 * np.maximum(n_face @ wi, 0.0)

    cam = data["camera"]
    W, H = cam["width"], cam["height"]
    # the four corners of every pixel's footprint: the pinhole maps the film square onto a convex
    # quad of a face's plane, inside the (convex) face iff its corners are
    cu = np.arange(W + 1) / W
    cv = np.arange(H + 1) / H
    U, V = np.meshgrid(cu, cv, indexing="xy")
    o, d = camera_rays(cam, U.ravel(), V.ravel())
    face, _ = hit_triangles(o, d, v0, v1, v2)
    face = face.reshape(H + 1, W + 1)
    corners = np.stack([face[:-1, :-1], face[:-1, 1:], face[1:, :-1], face[1:, 1:]])
    one_face = (corners == corners[0]).all(axis=0) & (corners[0] >= 0)
    assert one_face.sum() > 100  # enough pixels to make the check meaningful

    img = Renderer(scene).render(spp=4).radiance
    expected = face_value[corners[0][one_face]]
    got = img[one_face]
    assert np.max(np.abs(got - expected[:, None])) <= EXACT_RTOL * face_value.max()
    # several lit faces, and pixels of one face agree with each other exactly
    lit_faces = np.unique(corners[0][one_face][expected > 0])
    assert lit_faces.size >= 6
    for f in lit_faces:
        vals = img[one_face & (corners[0] == f)]
        # pixels next to an edge are integrated by the edge refinement (a mean over its cells): the
        # same value up to the rounding of a pairwise sum of 256 equal numbers, <= log2(256) = 8 ulp
        assert np.ptp(vals, axis=0).max() <= 8 * np.finfo(float).eps * face_value.max()


def _vertex_rays(scene, cam: dict, min_cos=0.2):
    """Rays from the camera aimed exactly at the mesh vertices it sees well (vn . wo > min_cos);
    a vertex on a convex inscribed mesh with vn . wo > 0 is not hidden by the mesh."""
    m = scene.shapes[0].mesh
    o = np.asarray(cam["origin"], dtype=float)
    wo = unit(o - m.vertices)
    vis = np.sum(m.vertex_normals * wo, axis=-1) > min_cos
    v = m.vertices[vis]
    d = unit(v - o)
    return np.broadcast_to(o, d.shape).copy(), d, v, m.vertex_normals[vis]


def test_gouraud_equals_phong_at_vertices(tmp_path):
    """At a vertex Gouraud's interpolated colour is the vertex's own lighting, which is what Phong
    shading computes there (the interpolated normal is the vertex normal); both equal the analytic
    sphere's Blinn-Phong at that point (uv_sphere vertices lie on the sphere, normals radial).

    Shadows are off (as in shading_models.toml): with them on, a vertex near the terminator whose
    adjacent face turns its geometric normal away from the light is self-shadowed for Phong
    shading (shadow ray offset along the face normal) but not for Gouraud (offset along the
    vertex normal) -- a visibility difference, not a shading one."""
    results = {}
    for shading in ("gouraud", "phong"):
        path, data = _mesh_scene(tmp_path, shading=shading, rings=12, segments=24, shadows="false")
        scene = load_scene(path)
        r = Renderer(scene)
        o, d, v, vn = _vertex_rays(scene, data["camera"])
        hits = r.intersect(o, d)
        assert (hits.shape == 0).all()
        assert np.allclose(hits.t, np.linalg.norm(v - o, axis=-1), rtol=1e-12)
        results[shading] = r.shade(hits, d, scene.cameras[0])
    light = data["lights"][0]
    own = point_lit_radiance(v, unit(v), -d, light["position"], light["intensity"], **SPEC)
    # enough vertices, some in the highlight (the diffuse term alone stays below kd/pi E ~ 0.09)
    assert v.shape[0] >= 50 and own.max() > 0.2
    scale = own.max()
    assert np.max(np.abs(results["gouraud"] - results["phong"])) <= VERTEX_RTOL * scale
    assert np.max(np.abs(results["phong"] - own)) <= VERTEX_RTOL * scale
    assert np.max(np.abs(results["gouraud"] - own)) <= VERTEX_RTOL * scale


def test_phong_shading_converges_to_analytic_sphere(tmp_path):
    """Phong-shaded UV spheres of 6 x 12, 12 x 24, 24 x 48 against the analytic sphere (computed here,
    same Blinn-Phong and light): the image error falls monotonically with tessellation."""
    errors = []
    for rings in (6, 12, 24):
        path, data = _mesh_scene(tmp_path, rings=rings, segments=2 * rings, shadows="false")
        img = Renderer(load_scene(path)).render(spp=1).radiance
        light = data["lights"][0]
        expected, _ = analytic_sphere_image(data["camera"], [0, 0, 0], 1.0, light["position"],
                                            light["intensity"], **SPEC)
        errors.append(float(np.mean(np.abs(img - expected))))
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 0.25 * errors[0], errors  # and substantially (~O(h) silhouette, O(h^2) shading)


def _highlight_between_vertices(tmp_path, shading):
    """Camera and light along the direction of a face centroid of the 6 x 12 UV sphere: the Blinn-
    Phong highlight (n = h = view direction) is centred far from every vertex."""
    th = np.radians([60.0, 90.0, 90.0])
    ph = np.radians([0.0, 0.0, 30.0])
    verts = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)
    c = unit(verts.mean(axis=0))
    origin = [float(x) for x in 8.0 * c]
    light = f'type = "point"\nposition = {origin}\nintensity = 64.0'
    path, data = _mesh_scene(tmp_path, shading=shading, origin=str(origin), light=light,
                             fov=14.0, W=48, H=48, tag="hl")
    return Renderer(load_scene(path)).render(spp=1).radiance, data, c


def test_gouraud_misses_highlight_between_vertices(tmp_path):
    phong, data, c = _highlight_between_vertices(tmp_path, "phong")
    gouraud, _, _ = _highlight_between_vertices(tmp_path, "gouraud")
    (light,) = data["lights"]
    # the analytic peak, at the sphere's point c: n = wi = wo, f = kd/pi + ks, E = I / (8 - 1)^2
    peak = (0.3 / math.pi + 0.6) * light["intensity"] / 7.0**2
    # Phong shading keeps the highlight (measured 0.871 vs 0.908: the inscribed facet is 3 % nearer
    # the centre, so its points are a bit farther from the light and interpolated normals differ)
    assert phong.max() == pytest.approx(peak, rel=0.06)
    # Gouraud interpolates vertex colours; the nearest vertices are ~20 degrees off the highlight
    # centre, where (n.h)^64 ~ 0.05: the highlight is lost (measured peak 0.165)
    assert gouraud.max() < 0.3 * phong.max()


# =================================================================================================
# 5. Fog
# =================================================================================================
def _floor_hits(data: dict):
    """Pixel-centre ray distances t to the floor rectangle (inf for sky), computed here."""
    floor = _shape_table(data, "floor")
    o, d = pixel_centre_rays(data["camera"])
    t = hit_plane(o, d, floor["center"], floor["normal"])
    p = o + np.where(np.isfinite(t), t, 0.0)[..., None] * d
    c = np.asarray(floor["center"], dtype=float)
    inside = (np.abs(p[..., 0] - c[0]) <= floor["size"][0] / 2) & (np.abs(p[..., 1] - c[1]) <= floor["size"][1] / 2)
    return np.where(inside, t, np.inf)


def _floor_radiance(data: dict) -> float:
    (light,) = data["lights"]  # a directional light straight down on a floor facing up: cos = 1
    assert unit(light["direction"]) @ np.array([0.0, 0.0, -1.0]) == pytest.approx(1.0)
    return kd_of(_shape_table(data, "floor")["bsdf"])[0] / math.pi * light["irradiance"]


def test_fog_linear_full_formula_and_sky():
    data = read_toml("fog_linear")
    fog = data["fog"]
    colour = np.asarray(fog["color"], dtype=float)
    t = _floor_hits(data)
    sky = ~np.isfinite(t)
    assert sky.sum() > 100 and (~sky).sum() > 100
    img = Renderer(load_scene("fog_linear")).render(spp=1).radiance
    assert (img[sky] == colour).all()  # missed rays: f(inf) = 0, exactly c_fog
    f = np.clip((fog["end"] - t) / (fog["end"] - fog["start"]), 0.0, 1.0)
    expected = f[..., None] * _floor_radiance(data) + (1 - f[..., None]) * colour
    edge = np.isfinite(t) & (np.abs(t - fog["end"]) < 1e-9)  # no pixel centre is that close
    assert not edge.any()
    assert np.max(np.abs(img - expected)) <= EXACT_RTOL
    assert ((t >= fog["end"]) & np.isfinite(t)).any()  # some floor pixels are fully fogged
    assert (img[(t >= fog["end"])] == colour).all()
    # with the camera's own 3 x 3 rule, an all-sky pixel is c_fog times weights summing to 1
    img9 = Renderer(load_scene("fog_linear")).render().radiance
    assert np.max(np.abs(img9[0] - colour)) <= 4 * np.finfo(float).eps


def test_fog_exponential_ratio_is_transmittance(tmp_path):
    text = (SCENES / "fog_exponential.toml").read_text()
    no_fog = re.sub(r"\[fog\]\n(?:[^\[\n][^\n]*\n)*", "", text).replace('"fog", ', "")
    assert "[fog]" not in no_fog and "density =" not in no_fog and "[[lights]]" in no_fog
    data = read_toml("fog_exponential")
    foggy = Renderer(load_scene("fog_exponential")).render(spp=1).radiance
    clear = Renderer(load_scene(write_scene(tmp_path, "clear", no_fog))).render(spp=1).radiance
    t = _floor_hits(data)
    floor = np.isfinite(t)
    assert floor.sum() > 1000
    np.testing.assert_allclose(clear[floor], _floor_radiance(data), rtol=EXACT_RTOL)
    ratio = foggy[floor] / clear[floor]
    expected = np.exp(-data["fog"]["density"] * t[floor])
    assert np.max(np.abs(ratio / expected[:, None] - 1)) <= EXACT_RTOL
    assert (foggy[~floor] == 0.0).all() and (clear[~floor] == 0.0).all()  # black fog colour, black sky


def test_fog_exponential_sky_is_fog_colour(tmp_path):
    text = (SCENES / "fog_exponential.toml").read_text().replace("color = [0.0, 0.0, 0.0]", "color = [0.2, 0.3, 0.4]")
    # a fog colour has no Mitsuba counterpart: the scene may not declare the images check
    text = text.replace('checks = ["fog", "images"]', 'checks = ["fog"]')
    assert "0.2, 0.3, 0.4" in text and 'checks = ["fog"]' in text
    data = read_toml_text(text)
    img = Renderer(load_scene(write_scene(tmp_path, "coloured", text))).render(spp=1).radiance
    t = _floor_hits(data)
    sky = ~np.isfinite(t)
    assert sky.sum() > 100
    assert (img[sky] == np.array([0.2, 0.3, 0.4])).all()
    f = np.exp(-0.15 * t[~sky])[:, None]
    expected = f * _floor_radiance(data) + (1 - f) * np.array([0.2, 0.3, 0.4])
    assert np.max(np.abs(img[~sky] - expected)) <= EXACT_RTOL


# =================================================================================================
# 6. Shadows
# =================================================================================================
SHADOW_SCENE = """
name = "umbra"
shadows = {shadows}
[[lights]]
type = "point"
position = [0.0, 0.0, 4.0]
intensity = 3.0
[[shapes]]
name = "floor"
type = "rectangle"
size = [10.0, 10.0]
bsdf = {{ type = "lambert", kd = 0.5 }}
[[shapes]]
name = "blocker"
type = "sphere"
center = [0.0, 0.0, 2.0]
radius = 0.5
[[probes]]
name = "centre"
shape = "floor"
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
[[probes]]
name = "inside"
shape = "floor"
position = [0.7, 0.4, 0.0]
view = [0.0, 0.0, 1.0]
[[probes]]
name = "outside"
shape = "floor"
position = [1.2, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
"""


def _umbra_radius() -> float:
    """Shadow of a sphere (centre height 2, r = 0.5) from a point at height 4 on the plane z = 0:
    the tangent cone's half-angle is asin(0.5 / 2), its radius at the floor 4 tan(that)."""
    return 4.0 * math.tan(math.asin(0.25))


def _unoccluded_E(x, y) -> float:
    d2 = x * x + y * y + 16.0
    return 3.0 * (4.0 / math.sqrt(d2)) / d2


@pytest.mark.parametrize("shadows", [True, False])
def test_shadow_umbra(tmp_path, shadows):
    R = _umbra_radius()  # 1.033 m
    assert math.hypot(0.7, 0.4) < R - 0.1 and 1.2 > R + 0.1  # probes well inside / outside
    path = write_scene(tmp_path, "umbra", SHADOW_SCENE.format(shadows=str(shadows).lower()))
    got = probes_by_name(path)
    for name, (x, y) in {"centre": (0.0, 0.0), "inside": (0.7, 0.4), "outside": (1.2, 0.0)}.items():
        E = _unoccluded_E(x, y)
        if shadows and name != "outside":
            E = 0.0
        np.testing.assert_allclose(got[name].E, E, rtol=EXACT_RTOL, atol=0.0, err_msg=name)
        np.testing.assert_allclose(got[name].L, 0.5 / math.pi * E, rtol=EXACT_RTOL, atol=0.0, err_msg=name)


SHADOW_CAMERA = """
[camera]
origin = [1.0, 0.0, 1.0]
target = [1.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = 90.0
width = 16
height = 16
spp = 16
"""

EDGE_PIXEL_ATOL = 0.02
"""Pixels cut by the shadow's edge: the renderer's documented midpoint grid of 32 x 32 sub-pixels
errs by at most ~1/(2 * 32) = 1.6 % of the jump (the unoccluded value); this file's own 256 x 256
midpoint estimate adds 0.2 %."""


def test_shadow_umbra_in_the_image(tmp_path):
    """A camera 1 m over the floor (under the blocker; cameras block nothing), looking straight down
    at x in [0, 2], y in [-1, 1]: pixels inside the umbra's disk are black, pixels clear of it are
    the exact box-filtered unoccluded plane (the solid-angle closed form), and pixels the edge cuts
    lie between, as their lit fraction says."""
    text = SHADOW_SCENE.format(shadows="true") + SHADOW_CAMERA
    img = Renderer(load_scene(write_scene(tmp_path, "umbra_image", text))).render().radiance[..., 0]
    R = _umbra_radius()
    W = H = 16
    xe = 1.0 + (2 * np.arange(W + 1) / W - 1)  # right = forward x up = (0,0,-1) x (0,1,0) = +x
    ye = 1 - 2 * np.arange(H + 1) / H          # rows go down in y
    lit = 0.5 / math.pi * 3.0 * _solid_angle_pixels(0.0, 0.0, 4.0, xe, ye) / (2 / W) ** 2
    X0, X1 = xe[None, :-1], xe[None, 1:]
    Y0, Y1 = ye[1:, None], ye[:-1, None]
    far = np.hypot(np.maximum(np.abs(X0), np.abs(X1)), np.maximum(np.abs(Y0), np.abs(Y1)))
    near_x = np.where((X0 <= 0) & (X1 >= 0), 0.0, np.minimum(np.abs(X0), np.abs(X1)))
    near_y = np.where((Y0 <= 0) & (Y1 >= 0), 0.0, np.minimum(np.abs(Y0), np.abs(Y1)))
    near = np.hypot(near_x, near_y)
    inside, outside = far < R, near > R
    edge = ~inside & ~outside
    assert inside.sum() >= 20 and outside.sum() >= 60 and edge.sum() >= 10
    assert (img[inside] == 0.0).all()
    assert np.max(np.abs(img[outside] / lit[outside] - 1)) <= IMAGE_RTOL_SPP16
    # edge pixels: this file's own midpoint estimate of the footprint average
    g = (np.arange(256) + 0.5) / 256
    for i, j in zip(*np.nonzero(edge)):
        x = xe[j] + (xe[j + 1] - xe[j]) * g[None, :]
        y = ye[i] + (ye[i + 1] - ye[i]) * g[:, None]
        d2 = x * x + y * y + 16.0
        own = np.mean(np.where(x * x + y * y > R * R, 0.5 / math.pi * 3.0 * 4.0 / d2**1.5, 0.0))
        assert -1e-15 <= img[i, j] <= lit[i, j] * (1 + 1e-12)
        assert abs(img[i, j] - own) <= EDGE_PIXEL_ATOL * lit[i, j], (i, j)


# =================================================================================================
# 7. Ambient
# =================================================================================================
AMBIENT_SCENE = """
name = "ambient_only"
[[lights]]
type = "ambient"
irradiance = [0.1, 0.2, 0.3]
[[lights]]
type = "ambient"
irradiance = [0.2, 0.4, 0.6]
[[shapes]]
name = "floor"
type = "rectangle"
size = [50.0, 50.0]
bsdf = { type = "lambert", kd = [0.5, 0.4, 0.2] }
[camera]
origin = [0.3, -2.0, 1.5]
target = [0.0, 0.0, 0.0]
fov = 40.0
width = 16
height = 12
spp = 4
[[probes]]
name = "p"
shape = "floor"
position = [0.5, 0.5, 0.0]
view = [0.0, 0.6, 0.8]
"""


def test_clamp_caps_each_channel(tmp_path):
    """The seed's clamping: L = min(kd E_amb / pi, clamp) per channel."""
    text = AMBIENT_SCENE.replace('name = "ambient_only"', 'name = "clamped"\nclamp = 0.06')
    scene = load_scene(write_scene(tmp_path, "clamped", text))
    L = np.minimum(np.array([0.5, 0.4, 0.2]) * np.array([0.3, 0.6, 0.9]) / math.pi, 0.06)
    assert (L == 0.06).sum() == 1  # one channel clamped (G: 0.076), two not (0.048, 0.057)
    img = Renderer(scene).render(spp=1).radiance
    assert np.max(np.abs(img - L)) <= EXACT_RTOL * L.max()


def test_surfaces_are_one_sided(tmp_path):
    """A camera under the floor sees its back: black, ambient included (Mitsuba's one-sided BSDFs)."""
    text = AMBIENT_SCENE.replace("origin = [0.3, -2.0, 1.5]", "origin = [0.3, -2.0, -1.5]")
    img = Renderer(load_scene(write_scene(tmp_path, "below", text))).render(spp=1).radiance
    assert (img == 0.0).all()


def test_probes_measure_the_surface_without_fog(tmp_path):
    """Fog acts along camera rays; a probe's L is the surface's own (kd/pi E)."""
    text = (SCENES / "fog_linear.toml").read_text() + (
        '\n[[probes]]\nname = "far"\nshape = "floor"\nposition = [0.0, 20.0, 0.0]\nview = [0.0, -0.6, 0.8]\n')
    (p,) = Renderer(load_scene(write_scene(tmp_path, "fog_probe", text))).probes()
    np.testing.assert_allclose(p.E, 3.0, rtol=EXACT_RTOL)
    np.testing.assert_allclose(p.L, 0.5 / math.pi * 3.0, rtol=EXACT_RTOL)


def test_ambient_only_lambert_plane(tmp_path):
    """Two ambient lights (summed) on a Lambertian plane: L = kd E_amb / pi at every pixel."""
    scene = load_scene(write_scene(tmp_path, "ambient", AMBIENT_SCENE))
    E_amb = np.array([0.3, 0.6, 0.9])
    L = np.array([0.5, 0.4, 0.2]) * E_amb / math.pi
    img = Renderer(scene).render().radiance
    assert img.shape == (12, 16, 3)
    assert np.max(np.abs(img - L)) <= EXACT_RTOL * L.max()  # the plane fills the frame
    (p,) = Renderer(scene).probes()
    np.testing.assert_allclose(p.E, E_amb, rtol=EXACT_RTOL)
    np.testing.assert_allclose(p.L, L, rtol=EXACT_RTOL)
