"""Tests of the Mitsuba bridge against a live Mitsuba 3 (small scenes, committed references).

What is checked, and where the expected values come from:

- Every shipped scene with a Mitsuba counterpart passes :func:`lightlab.checks.validation.validate_scene`
  against the committed references in ``reference_scenes/refs`` (copied to a temporary folder, so
  a stale one is never re-rendered into the repository: staleness fails with the command to run);
  scenes without a counterpart report "analytic only" with the reason.
- Deterministic probes: Mitsuba's E and L against I cos(theta) / d^2 and E_perp cos(theta),
  computed here from the TOML files (read with :mod:`tomllib`).
- Planted errors must fail: a light 1 % brighter than the scene the reference was made from, a
  wrong Blinn-Phong normalisation, a kd off by 1 % in one channel, a mirrored image, 1 % on probes.
- The Python BSDF plugin: Mitsuba's ``bsdf.eval`` against lightlab's ``f cos(theta_o)`` (same
  float32 directions) to float32 precision; the mean of ``bsdf.sample`` weights over 1e6 samples
  against the directional albedo computed here by quadrature (itself checked against the
  closed-form normal-incidence albedos of Lafortune & Willems 1994 and Giesen 2009).
- lightlab's Beckmann against Mitsuba's own ``roughconductor`` (an independent implementation).
- The reference cache (make, load back, fresh, stale after editing the scene file, corrupted file)
  and :func:`~lightlab.mitsuba_bridge.render.spp_for_standard_error` against the empirical standard
  error of independent renders.

References: Mitsuba 3 render and BSDF tests (src/render/tests, src/bsdfs/tests).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import shutil
import tomllib
from importlib import metadata
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pytest

from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

# ---------------------------------------------------------------------------------------------
# Is Mitsuba usable here? (subprocess probes: a bad libLLVM cannot abort this process)
# ---------------------------------------------------------------------------------------------
_MITSUBA = probe_mitsuba()
_LLVM = probe_llvm() if _MITSUBA.version else None
USABLE = usable_variants(_MITSUBA, _LLVM) if _LLVM is not None else []
if not USABLE:
    pytest.skip(f"no usable Mitsuba variant: {_MITSUBA.message}"
                + (f"; {_LLVM.message}" if _LLVM is not None else ""), allow_module_level=True)
JIT_VARIANT = next((v for v in USABLE if v.startswith("llvm_") and v.endswith("_rgb")), None)
needs_jit = pytest.mark.skipif(
    JIT_VARIANT is None,
    reason=f"vectorised BSDF queries (1e6 directions) need an llvm_*_rgb variant; usable here: {USABLE} "
           f"({_LLVM.message if _LLVM else ''})")

pytestmark = pytest.mark.mitsuba

from lightlab.physics.brdfs import make_brdf  # noqa: E402
from lightlab.checks.compare import compare_image, compare_probe  # noqa: E402
from lightlab.physics.colour import SRGB_TO_XYZ  # noqa: E402
from lightlab.errors import LightlabError  # noqa: E402
from lightlab.physics.lights import SpotLight  # noqa: E402
from lightlab.mitsuba_bridge import translate  # noqa: E402
from lightlab.mitsuba_bridge.references import ensure_reference, load_probe_reference, load_reference  # noqa: E402
from lightlab.mitsuba_bridge.render import render_image, spp_for_standard_error  # noqa: E402
from lightlab.mitsuba_bridge.runtime import mitsuba  # noqa: E402
from lightlab.render.renderer import Renderer  # noqa: E402
from lightlab.scene import load_scene, reference_scene_paths  # noqa: E402
from lightlab.checks.validation import comparable_scene, validate_scene  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "reference_scenes"
COMMITTED_REFS = SCENES / "refs"

SHIPPED = [p.stem for p in reference_scene_paths()]

ANALYTIC_ONLY = {
    "fog_linear": "linear fog",
    "attenuation": "attenuation",
    "ambient_phong": "ambient",
}
"""Shipped scenes without a Mitsuba counterpart, and a word the reason must contain."""

EXPENSIVE = {"blinn_phong_exponents": 0.4, "shading_models": 0.3}
"""Scenes whose full lightlab image costs tens of seconds (many edge pixels): by default a centred
window of this fraction of the width and height is validated (pixel grid identical to the full
camera's; blinn_phong_exponents: the m = 8, 32, 128 spheres of the three rows; shading_models: the
middle sphere); the full image runs with LIGHTLAB_SLOW_TESTS=1."""


def crop_margins(camera, fraction: float) -> tuple[int, int]:
    """Columns and rows cut on each side to keep a centred window of ``fraction`` of the image."""
    return int(camera.width * (1.0 - fraction) / 2.0), int(camera.height * (1.0 - fraction) / 2.0)

slow_opt_in = pytest.mark.skipif(not os.environ.get("LIGHTLAB_SLOW_TESTS"),
                                 reason="full-image lightlab render of a many-edge scene (~30-100 s); "
                                        "set LIGHTLAB_SLOW_TESTS=1 (a centred-crop test covers the same promise)")

DETERMINISTIC_RTOL = 1e-5
"""Mitsuba's radiancemeter under delta lights is deterministic, computed in float32: 1e-5 leaves
a margin of ~40 over the measured 2.5e-7 (measured: a radiancemeter on a Lambertian plane
reads rho/pi I cos/d^2 to ~1e-7)."""

F32 = 2.0 ** -24
"""Unit roundoff of float32 (half an ulp of 1)."""


def read_toml(name: str) -> dict:
    with open(SCENES / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="module")
def mi():
    return mitsuba()


@pytest.fixture(scope="module")
def refs(tmp_path_factory) -> Path:
    """A copy of the committed references (validate_scene may write into its refs folder)."""
    dst = tmp_path_factory.mktemp("refs")
    shutil.copytree(COMMITTED_REFS, dst, dirs_exist_ok=True)
    return dst


def assert_fresh(scene, refs: Path) -> None:
    """The committed references of ``scene`` exist and match its file, the bridge and Mitsuba."""
    want = {"scene_hash": scene.content_hash, "bridge_version": translate.BRIDGE_VERSION,
            "mitsuba": metadata.version("mitsuba"), "drjit": metadata.version("drjit")}
    fix = f"regenerate with 'lightlab reference {scene.name}'"
    metas = []
    for camera in scene.cameras:
        loaded = load_reference(scene, camera, refs)
        assert loaded is not None, f"{scene.name} [{camera.name}]: no committed reference; {fix}"
        metas.append(loaded[1])
    if scene.probes:
        loaded = load_probe_reference(scene, refs)
        assert loaded is not None, f"{scene.name}: no committed probe reference; {fix}"
        metas.append(loaded[1])
    for meta in metas:
        for key, value in want.items():
            assert str(meta.get(key)) == str(value), f"{scene.name}: reference {key} {meta.get(key)} != {value}; {fix}"


@functools.lru_cache(maxsize=None)
def validation(name: str, refs: Path):
    scene = load_scene(name)
    comparable, _ = comparable_scene(scene)
    assert_fresh(comparable, refs)
    return validate_scene(scene, refs=refs)


def crop_camera(camera, cols: int, rows: int):
    """The camera cut by ``cols`` columns and ``rows`` rows on each side: same origin, target and
    pixel pitch (tan(fov'/2) = tan(fov/2) w'/w), so its pixels are exactly the full image's
    [rows:-rows, cols:-cols]."""
    w, h = camera.width - 2 * cols, camera.height - 2 * rows
    fov = math.degrees(2.0 * math.atan(math.tan(math.radians(camera.fov) / 2.0) * w / camera.width))
    return dataclasses.replace(camera, width=w, height=h, fov=fov)


def assert_image_passes(r) -> None:
    c = r.comparison
    assert r.reference_status == "cached"
    assert c.passed, f"[{r.camera}] {c.summary()}"


# ---------------------------------------------------------------------------------------------
# Shipped scenes against the committed references
# ---------------------------------------------------------------------------------------------
def test_every_scene_is_classified():
    assert set(ANALYTIC_ONLY) <= set(SHIPPED)
    assert set(EXPENSIVE) <= set(SHIPPED)


@pytest.mark.parametrize("name", [n for n in SHIPPED if n not in ANALYTIC_ONLY and n not in EXPENSIVE])
def test_shipped_scene_passes_against_committed_reference(name, refs):
    v = validation(name, refs)
    assert v.analytic_only is None
    scene = load_scene(name)
    assert len(v.images) == len(scene.cameras)
    for r in v.images:
        assert_image_passes(r)
    for r, camera in zip(v.images, scene.cameras, strict=True):
        assert r.camera == camera.name
        assert r.lightlab.shape == r.mitsuba.shape == (camera.height, camera.width, 3)
    assert len(v.probes) == 2 * len(scene.probes)
    failed = [(p.name, p.quantity, p.rel_error, p.method) for p in v.probes if not p.passed]
    assert not failed, failed
    if scene.probes:
        assert v.probe_reference_status == "cached"
    assert v.passed


@pytest.mark.parametrize("name", sorted(EXPENSIVE))
def test_expensive_scene_centre_crop_passes(name, refs):
    scene, _ = comparable_scene(load_scene(name))
    assert_fresh(scene, refs)
    camera = scene.cameras[0]
    cols, rows = crop_margins(camera, EXPENSIVE[name])
    ref, _ = load_reference(scene, camera, refs)
    image = Renderer(scene).render(crop_camera(camera, cols, rows)).radiance
    window = (slice(rows, camera.height - rows), slice(cols, camera.width - cols))
    c = compare_image(image, ref.mean[window], ref.mean_xyz[window], ref.var_xyz[window], ref.spp)
    assert c.passed, c.summary()
    assert float(np.max(ref.mean[window])) > 0.0  # the crop is not a black patch


def test_crop_camera_reproduces_the_full_pixel_grid(refs):
    """The crop's pixels are the full image's (otherwise the crop tests compare wrong pixels)."""
    v = validation("lambert_sphere", refs)
    scene = load_scene("lambert_sphere")
    full = v.images[0].lightlab
    crop = Renderer(scene).render(crop_camera(scene.cameras[0], 16, 8)).radiance
    assert crop.shape == (full.shape[0] - 16, full.shape[1] - 32, 3)
    # inside a one-pixel ring (where the edge detection may see other neighbours) the same rays
    # give the same pixels, to float64 rounding of the field of view
    np.testing.assert_allclose(crop[1:-1, 1:-1], full[9:-9, 17:-17], rtol=1e-9, atol=1e-12 * float(full.max()))


@slow_opt_in
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXPENSIVE))
def test_expensive_scene_passes_full_image(name, refs):
    v = validation(name, refs)
    assert v.analytic_only is None
    for r in v.images:
        assert_image_passes(r)
    assert v.passed


@pytest.mark.parametrize("name", sorted(ANALYTIC_ONLY))
def test_scene_without_counterpart_is_analytic_only(name, refs):
    v = validate_scene(load_scene(name), refs=refs)
    assert v.analytic_only is not None and ANALYTIC_ONLY[name] in v.analytic_only
    assert v.images == [] and v.probes == []
    assert v.to_dict()["analytic_only"] == v.analytic_only
    assert not (refs / name).exists()  # nothing was rendered or written for it


def test_gouraud_is_compared_as_phong_and_said_so():
    scene = load_scene("shading_models")
    comparable, notes = comparable_scene(scene)
    gouraud = [s.name for s in scene.shapes if getattr(s, "shading", None) == "gouraud"]
    assert gouraud and len(notes) == len(gouraud)
    assert all(getattr(s, "shading", None) != "gouraud" for s in comparable.shapes)
    assert all(any(g in n and "Phong" in n for n in notes) for g in gouraud)


# ---------------------------------------------------------------------------------------------
# Deterministic probes against closed forms
# ---------------------------------------------------------------------------------------------
def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def expected_inverse_square() -> dict[str, tuple[float, float]]:
    """{probe: (E, L)} from inverse_square.toml: E = I max(n.l, 0) / d^2, L = kd E / pi."""
    doc = read_toml("inverse_square")
    (light,) = doc["lights"]
    assert light["type"] == "point" and "attenuation" not in light
    shapes = {s["name"]: s for s in doc["shapes"]}
    out = {}
    for p in doc["probes"]:
        s = shapes[p["shape"]]
        to_light = np.asarray(light["position"], float) - np.asarray(p["position"], float)
        d = float(np.linalg.norm(to_light))
        E = float(light["intensity"]) * max(float(np.dot(_unit(s["normal"]), to_light / d)), 0.0) / d**2
        out[p["name"]] = (E, float(s["bsdf"]["kd"]) * E / math.pi)
    return out


def expected_cosine_law() -> dict[str, tuple[float, float]]:
    """{probe: (E, L)} from cosine_law.toml: E = E_perp max(n.(-direction), 0), L = kd E / pi."""
    doc = read_toml("cosine_law")
    (light,) = doc["lights"]
    assert light["type"] == "directional"
    towards = -_unit(light["direction"])
    shapes = {s["name"]: s for s in doc["shapes"]}
    out = {}
    for p in doc["probes"]:
        s = shapes[p["shape"]]
        E = float(light["irradiance"]) * max(float(np.dot(_unit(s["normal"]), towards)), 0.0)
        out[p["name"]] = (E, float(s["bsdf"]["kd"]) * E / math.pi)
    return out


@pytest.mark.parametrize("name, expected", [("inverse_square", expected_inverse_square),
                                            ("cosine_law", expected_cosine_law)])
def test_mitsuba_probes_match_closed_form(name, expected, refs):
    scene = load_scene(name)
    assert_fresh(scene, refs)
    probes, meta = load_probe_reference(scene, refs)
    want = expected()
    assert [p["name"] for p in probes] == list(want)
    worst = 0.0
    for p in probes:
        E, L = want[p["name"]]
        for q, value in (("E", E), ("L", L)):
            got = np.asarray(p[q])
            rel = float(np.max(np.abs(got - value))) / abs(value)
            worst = max(worst, rel)
            assert rel <= DETERMINISTIC_RTOL, f"{p['name']} {q}: Mitsuba {got.tolist()} vs {value} ({rel:.2e})"
            assert p[f"{q}_var_xyz"] == [0.0, 0.0, 0.0]  # delta light: deterministic
    assert worst > 0.0  # float32: not bit-identical to the float64 closed form


def test_fresh_mitsuba_probes_match_closed_form(mi):
    """The same closed forms on probes measured now (not only the committed file)."""
    from lightlab.mitsuba_bridge.render import render_probes

    want = expected_cosine_law()
    for p in render_probes(load_scene("cosine_law")):
        E, L = want[p.name]
        assert float(np.max(np.abs(p.E - E))) <= DETERMINISTIC_RTOL * E
        assert float(np.max(np.abs(p.L - L))) <= DETERMINISTIC_RTOL * L
        assert p.extra["deterministic"]


# ---------------------------------------------------------------------------------------------
# Planted errors must fail
# ---------------------------------------------------------------------------------------------
def brighter(scene, factor: float):
    """The scene with every light's intensity / irradiance / radiance times ``factor`` (same name
    and content hash: validate_scene then uses the original scene's cached reference)."""
    lights = []
    for light in scene.lights:
        for field in ("intensity", "irradiance", "radiance"):
            if hasattr(light, field):
                change = {field: tuple(factor * np.asarray(getattr(light, field)))}
                if isinstance(light, SpotLight) and light.target is not None:
                    change["direction"] = None  # see test_spot_light_survives_dataclasses_replace
                light = dataclasses.replace(light, **change)
                break
        else:
            raise AssertionError(f"no intensity on {light!r}")
        lights.append(light)
    return dataclasses.replace(scene, lights=tuple(lights))


def test_spot_light_survives_dataclasses_replace():
    """Planted-error tests (and comparable_scene-style rewrites) change a light with
    dataclasses.replace; a spot loaded from a scene file (position + target) must allow it."""
    (spot, _) = load_scene("spotlight").lights
    assert spot.target is not None
    brighter_spot = dataclasses.replace(spot, intensity=tuple(1.01 * np.asarray(spot.intensity)))
    assert brighter_spot.direction == spot.direction


PLANTED_IMAGE_FACTOR = {"lambert_sphere": 1.01, "area_light": 1.01, "spotlight": 1.02}
"""How much brighter the light is made per scene. The per-pixel z-test detects a global bias only
where it is several reference standard errors: lambert_sphere's median relative SE is 2.5e-4,
area_light's 3.9e-3 (its directly seen emitters are noise-free); spotlight's is 4e-3 in every lit
pixel (Mitsuba picks one of its two spots per sample) at the 65536-spp cap, so 1 % is 2.4 standard
errors and passes the Sidak-corrected test (measured: 12/18432 rejected, 46 allowed) while 2 %
fails (997 rejected). The 1 % error in spotlight is caught by its deterministic probes instead
(test_planted_one_percent_brighter_light_fails_the_spotlight_scene)."""


@pytest.mark.parametrize("name", sorted(PLANTED_IMAGE_FACTOR))
def test_planted_brighter_light_fails_images(name, refs):
    assert validation(name, refs).passed  # the unmodified scene passes (same references)
    v = validate_scene(brighter(load_scene(name), PLANTED_IMAGE_FACTOR[name]), refs=refs)
    (r,) = v.images
    assert r.reference_status == "cached"  # compared with the original scene's reference
    assert not r.comparison.passed, r.comparison.summary()
    # the per-pixel test rejects it (lambert_sphere ~2460/12288, area_light 99/18432 against 46 allowed:
    # its sphere, walls and screen are lit dimly, where 1 % is within each pixel's noise), and the
    # image-wide mean-bias test rejects it on its own
    assert r.comparison.rejected > r.comparison.allowed
    assert "mean_bias" in r.comparison.failed_tests
    # the signed z points the right way: lightlab is brighter than the reference
    assert float(np.median(r.comparison.z[r.comparison.z != 0])) > 0


def test_planted_one_percent_brighter_light_fails_the_spotlight_scene(refs):
    v = validate_scene(brighter(load_scene("spotlight"), 1.01), refs=refs)
    assert not v.passed
    assert sum(not p.passed for p in v.probes) >= len(v.probes) // 2


@pytest.mark.parametrize("name", ["cosine_law", "spotlight"])
def test_planted_one_percent_brighter_light_fails_probes(name, refs):
    assert all(p.passed for p in validation(name, refs).probes)
    v = validate_scene(brighter(load_scene(name), 1.01), refs=refs, cameras=())
    assert v.probe_reference_status == "cached"
    # probes that are lit at all: a spot's probe beyond its cutoff reads 0, and 1.01 x 0 = 0
    scale = {q: max(max(abs(x) for x in p.reference) for p in v.probes if p.quantity == q) for q in ("E", "L")}
    lit = [p for p in v.probes if max(abs(x) for x in p.reference) >= 1e-3 * scale[p.quantity]]
    assert len(lit) == len(v.probes) if name == "cosine_law" else len(lit) >= len(v.probes) - 2
    assert all(not p.passed for p in lit), [(p.name, p.quantity, p.rel_error) for p in lit if p.passed]
    # relative to its own value: 1 %, up to the translation's own error (baked spot: 2.7e-5)
    assert all(p.rel_error == pytest.approx(0.01, abs=1e-4) for p in lit), [(p.name, p.rel_error) for p in lit]


def test_planted_one_percent_brighter_light_fails_every_inverse_square_probe(refs):
    v = validate_scene(brighter(load_scene("inverse_square"), 1.01), refs=refs, cameras=())
    assert v.probe_reference_status == "cached"
    passed = [(p.name, p.quantity, p.rel_error) for p in v.probes if p.passed]
    assert not passed, passed


def test_planted_one_percent_on_probe_values_fails(refs):
    """1 % on lightlab's probe values fails the deterministic tolerance, probe by probe."""
    scene = load_scene("inverse_square")
    probes, _ = load_probe_reference(scene, refs)
    ours = Renderer(scene).probes()
    for mine, theirs in zip(ours, probes, strict=True):
        for q in ("E", "L"):
            ref = np.asarray(theirs[q])
            ok = compare_probe(mine.name, q, getattr(mine, q), ref, np.zeros(3), 16, True)
            bad = compare_probe(mine.name, q, getattr(mine, q) * 1.01, ref, np.zeros(3), 16, True)
            assert ok.passed and not bad.passed, (mine.name, q, ok.rel_error, bad.rel_error)


def test_planted_wrong_blinn_phong_normalisation_fails(refs):
    """The seed's (m+8)/(8 pi) row rendered with the exact (Giesen) normalisation instead: the
    centre crop holds the m = 8, 32, 128 spheres of that row (albedo ratios 1.075, 1.046, 1.014 at
    normal incidence). Rejections must fall on that row only (a localised failure, not noise)."""
    scene, _ = comparable_scene(load_scene("blinn_phong_exponents"))
    wrong = tuple(dataclasses.replace(s, bsdf=make_brdf("blinn-phong-exact", kd=s.bsdf.kd, ks=s.bsdf.ks,
                                                        exponent=s.bsdf.exponent))
                  if s.bsdf.name == "normalized-blinn-phong" else s for s in scene.shapes)
    assert sum(a is not b for a, b in zip(wrong, scene.shapes)) == 5
    camera = scene.cameras[0]
    cols, rows = crop_margins(camera, EXPENSIVE["blinn_phong_exponents"])
    ref, _ = load_reference(scene, camera, refs)
    window = (slice(rows, camera.height - rows), slice(cols, camera.width - cols))
    image = Renderer(dataclasses.replace(scene, shapes=wrong)).render(crop_camera(camera, cols, rows)).radiance
    c = compare_image(image, ref.mean[window], ref.mean_xyz[window], ref.var_xyz[window], ref.spp)
    assert not c.passed, c.summary()
    z_crit = NormalDist().inv_cdf(1.0 - c.alpha / 2.0)
    bad_rows = np.nonzero(np.any(np.abs(c.z) > z_crit, axis=(1, 2)))[0] + rows
    # the middle row of spheres (centres at z = 0, on the camera's horizon) covers the image rows
    # within the spheres' apparent radius of the middle: tan(asin(R / D)) in film units, plus the
    # perspective growth of the off-axis spheres and a pixel
    doc = read_toml("blinn_phong_exponents")
    D = abs(doc["camera"]["origin"][1])
    px_per_tan = camera.width / (2.0 * math.tan(math.radians(camera.fov) / 2.0))
    middle = [sh for sh in doc["shapes"] if sh["bsdf"]["type"] == "normalized-blinn-phong"]
    R = max(sh["radius"] for sh in middle)
    reach = px_per_tan * math.tan(math.asin(R / D)) * math.hypot(D, max(abs(sh["center"][0]) for sh in middle)) / D + 1.0
    assert bad_rows.size and np.all(np.abs(bad_rows + 0.5 - camera.height / 2.0) <= reach), (bad_rows, reach)


def test_planted_kd_off_by_one_percent_in_one_channel_fails(refs):
    scene = load_scene("lambert_sphere")
    (ball,) = scene.shapes
    kd = np.asarray(ball.bsdf.kd) * np.array([1.0, 1.0, 1.01])
    wrong = dataclasses.replace(scene, shapes=(dataclasses.replace(ball, bsdf=make_brdf("lambert", kd=kd)),))
    (r,) = validate_scene(wrong, refs=refs).images
    assert r.reference_status == "cached"
    assert not r.comparison.passed, r.comparison.summary()
    # blue -> mostly Z: the Z channel carries most rejections
    z_crit = NormalDist().inv_cdf(1.0 - r.comparison.alpha / 2.0)
    per_channel = np.count_nonzero(np.abs(r.comparison.z) > z_crit, axis=(0, 1))
    assert int(np.argmax(per_channel)) == 2, per_channel


@pytest.mark.parametrize("name", ["spotlight", "lambert_sphere"])
def test_planted_mirrored_camera_fails(name, refs):
    (r,) = validation(name, refs).images
    assert r.comparison.passed
    ref, _ = load_reference(load_scene(name), load_scene(name).cameras[0], refs)
    flipped = np.flip(r.lightlab, axis=1)
    assert not np.allclose(flipped, r.lightlab, rtol=1e-2)  # the scene is asymmetric left-right
    c = compare_image(flipped, ref.mean, ref.mean_xyz, ref.var_xyz, ref.spp)
    assert not c.passed, c.summary()


# ---------------------------------------------------------------------------------------------
# The Python BSDF plugin
# ---------------------------------------------------------------------------------------------
PHONG_FAMILY = ["phong", "modified-phong", "blinn-phong", "normalized-blinn-phong", "blinn-phong-exact"]


def lobe_normalisation(name: str, m: float) -> float:
    """C in front of cos^m (Lafortune & Willems 1994; Giesen 2009; Real-Time Rendering)."""
    return {"phong": 1.0, "blinn-phong": 1.0,
            "modified-phong": (m + 2.0) / (2.0 * math.pi),
            "normalized-blinn-phong": (m + 8.0) / (8.0 * math.pi),
            "blinn-phong-exact": (m + 2.0) * (m + 4.0) / (8.0 * math.pi * (2.0 ** (-m / 2.0) + m))}[name]


def lobe_one_minus_cos(name: str, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """1 - cos of the lobe's angle: mirror direction r = (-x, -y, z) for Phong, half vector for Blinn."""
    if "blinn" in name:
        h = (wi + wo) / np.linalg.norm(wi + wo, axis=-1, keepdims=True)
        return 1.0 - h[..., 2]
    r = wi * np.array([-1.0, -1.0, 1.0])
    return 1.0 - np.sum(r * wo, axis=-1)


def hemisphere(rng, n: int) -> np.ndarray:
    """n directions uniform on the upper hemisphere, rounded to float32 (both renderers get the
    same bits)."""
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2])
    return v.astype(np.float32).astype(np.float64)


def mi_vectors(mi, v: np.ndarray):
    return mi.Vector3f(*[v[:, k].astype(np.float32) for k in range(3)])


def interaction(mi, n: int, wi):
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, n)
    normal = mi.Normal3f(0.0, 0.0, 1.0)
    si.n = normal
    si.sh_frame = mi.Frame3f(normal)
    si.wi = mi_vectors(mi, wi) if isinstance(wi, np.ndarray) and wi.ndim == 2 else mi.Vector3f(*[float(c) for c in wi])
    return si


def plugin_bsdf(mi, brdf):
    from lightlab.mitsuba_bridge.plugin import bsdf_object

    return bsdf_object(mi, brdf)


EVAL_K = 16
"""Tolerance of the plugin's eval, in units of F32 x ((1 + m t) |f cos| + f_peak), t = 1 - cos of
the lobe angle: a float32 evaluation of exp(m log(1 - t)) carries a relative error ~F32 in the
exponent, i.e. m t F32 in the lobe; the other ~20 float32 operations a few F32 of their results,
bounded by the BRDF's peak f_peak = kd/pi + ks C (this also covers the cancellation of 1 - t near
t = 1, where the lobe is negligible). An implementation with an accurate log1p measures <= 2.2
units for m up to 1e5 (checked while writing this test); 16 leaves a margin of ~7."""

N_PAIRS = 20_000


def eval_error_units(mi, name: str, m: float, kd: float, seed: int) -> float:
    rng = np.random.default_rng(seed)
    ks = np.array([0.5, 0.6, 0.7])
    brdf = make_brdf(name, kd=kd, ks=ks, exponent=m)
    wi, wo = hemisphere(rng, N_PAIRS), hemisphere(rng, N_PAIRS)
    got = np.array(plugin_bsdf(mi, brdf).eval(mi.BSDFContext(), interaction(mi, N_PAIRS, wi), mi_vectors(mi, wo))).T
    want = brdf.eval(wi, wo) * wo[:, 2:3]
    t = lobe_one_minus_cos(name, wi, wo)[:, None]
    peak = kd / math.pi + ks * lobe_normalisation(name, m)
    bound = F32 * ((1.0 + m * t) * np.abs(want) + peak)
    return float(np.max(np.abs(got - want) / bound))


@needs_jit
@pytest.mark.parametrize("name", PHONG_FAMILY)
def test_plugin_eval_is_f_cos_to_float32(mi, name):
    for k, (m, kd) in enumerate([(1.0, 0.0), (1.0, 0.3), (8.0, 0.0), (8.0, 0.3), (32.0, 0.0), (32.0, 0.3)]):
        units = eval_error_units(mi, name, m, kd, seed=10 * k + PHONG_FAMILY.index(name))
        assert units <= EVAL_K, f"{name} m={m:g} kd={kd}: {units:.1f} units of F32"


@needs_jit
@pytest.mark.parametrize("name", PHONG_FAMILY)
def test_plugin_eval_is_f_cos_to_float32_for_sharp_lobes(mi, name):
    worst = max(eval_error_units(mi, name, m, 0.3, seed=7 + k) for k, m in enumerate([1024.0, 1e5]))
    assert worst <= EVAL_K, f"{name}: {worst:.0f} units of F32"


@needs_jit
def test_plugin_eval_is_zero_below_the_horizon_and_symmetric(mi):
    rng = np.random.default_rng(3)
    brdf = make_brdf("modified-phong", kd=0.2, ks=0.5, exponent=16)
    wi, wo = hemisphere(rng, 1000), hemisphere(rng, 1000)
    below = wo * np.array([1.0, 1.0, -1.0])
    bsdf = plugin_bsdf(mi, brdf)
    ctx = mi.BSDFContext()
    assert np.all(np.array(bsdf.eval(ctx, interaction(mi, 1000, wi), mi_vectors(mi, below))) == 0.0)
    assert np.all(np.array(bsdf.eval(ctx, interaction(mi, 1000, wi * np.array([1.0, 1.0, -1.0])),
                                     mi_vectors(mi, wo))) == 0.0)
    # reciprocity: f(wi, wo) cos_o / cos_o == f(wo, wi) cos_i / cos_i
    a = np.array(bsdf.eval(ctx, interaction(mi, 1000, wi), mi_vectors(mi, wo))).T / wo[:, 2:3]
    b = np.array(bsdf.eval(ctx, interaction(mi, 1000, wo), mi_vectors(mi, wi))).T / wi[:, 2:3]
    np.testing.assert_allclose(a, b, rtol=1e-5)


def albedo_quadrature(brdf, wi: np.ndarray, n_mu: int = 128, n_phi: int = 256) -> np.ndarray:
    """Directional albedo integral over the hemisphere of f(wi, wo) cos(theta_o) (RGB):
    Gauss-Legendre in mu = cos(theta_o) on [0, 1], the periodic trapezoid rule in phi."""
    x, w = np.polynomial.legendre.leggauss(n_mu)
    mu, w_mu = 0.5 * (x + 1.0), 0.5 * w
    phi = np.arange(n_phi) * (2.0 * math.pi / n_phi)
    M, P = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1.0 - M * M)
    wo = np.stack([s * np.cos(P), s * np.sin(P), M], axis=-1)
    f = brdf.eval(np.broadcast_to(wi, wo.shape), wo)
    return np.einsum("ijc,ij,i->c", f, M, w_mu) * (2.0 * math.pi / n_phi)


QUADRATURE_RTOL = 1e-9
"""The quadrature against closed forms (m <= 32: lobes >= 0.25 rad wide, resolved by 128 x 256
nodes; measured < 1e-13, and 64 x 128 nodes agree to 1e-14)."""


@pytest.mark.parametrize("m", [8.0, 32.0])
def test_albedo_quadrature_against_closed_forms(m):
    """Normal incidence (Lafortune & Willems 1994; Giesen 2009): modified Phong and exact Blinn-Phong reflect exactly ks,
    the seed's (m+8)/(8 pi) Blinn-Phong ks (m+8)(2^(-m/2)+m)/((m+2)(m+4)); Lambert kd."""
    n = np.array([0.0, 0.0, 1.0])
    kd, ks = 0.2, 0.5
    rtr = (m + 8.0) * (2.0 ** (-m / 2.0) + m) / ((m + 2.0) * (m + 4.0))
    cases = {"modified-phong": kd + ks, "blinn-phong-exact": kd + ks, "normalized-blinn-phong": kd + ks * rtr}
    for name, want in cases.items():
        got = albedo_quadrature(make_brdf(name, kd=kd, ks=ks, exponent=m), n)
        np.testing.assert_allclose(got, want, rtol=QUADRATURE_RTOL)
    np.testing.assert_allclose(albedo_quadrature(make_brdf("lambert", kd=0.7), n), 0.7, rtol=QUADRATURE_RTOL)


SAMPLE_COUNT = 1_000_000
SAMPLE_EXPONENTS = (8.0, 32.0)
SAMPLE_ANGLES = (0.0, 40.0, 70.0)
N_SAMPLE_TESTS = len(PHONG_FAMILY) * len(SAMPLE_EXPONENTS) * len(SAMPLE_ANGLES)
SAMPLE_Z_CRIT = NormalDist().inv_cdf(1.0 - (1.0 - 0.99 ** (1.0 / N_SAMPLE_TESTS)) / 2.0)
"""Two-sided critical z of the mean-weight tests, Sidak-corrected so that all 30 of them together
fail with probability 1 % when the sampler is unbiased (the weights' sample variance over 1e6
samples is accurate to 0.1 %, so the z is normal to that precision)."""


@needs_jit
@pytest.mark.parametrize("name", PHONG_FAMILY)
def test_plugin_sample_weights_are_unbiased(mi, name):
    rng = np.random.default_rng(100 + PHONG_FAMILY.index(name))
    for m in SAMPLE_EXPONENTS:
        brdf = make_brdf(name, kd=0.2, ks=0.5, exponent=m)
        bsdf = plugin_bsdf(mi, brdf)
        for deg in SAMPLE_ANGLES:
            wi = np.array([math.sin(math.radians(deg)), 0.0, math.cos(math.radians(deg))])
            albedo = float(albedo_quadrature(brdf, wi)[1])
            u = rng.random((3, SAMPLE_COUNT)).astype(np.float32)
            bs, weight = bsdf.sample(mi.BSDFContext(), interaction(mi, SAMPLE_COUNT, wi), mi.Float(u[0]),
                                     mi.Point2f(mi.Float(u[1]), mi.Float(u[2])))
            wt = np.array(weight)[1].astype(np.float64)
            z = (wt.mean() - albedo) / (wt.std(ddof=1) / math.sqrt(SAMPLE_COUNT))
            assert abs(z) < SAMPLE_Z_CRIT, f"{name} m={m:g} theta_i={deg}: mean {wt.mean():.6f} vs {albedo:.6f} (z {z:.2f})"
            # the sampled directions are on the hemisphere and their pdf is cos/pi
            wo = np.array(bs.wo).T
            pdf = np.array(bs.pdf)
            ok = pdf > 0
            assert ok.mean() > 0.999
            np.testing.assert_allclose(pdf[ok], wo[ok, 2] / math.pi, rtol=1e-5)


# ---------------------------------------------------------------------------------------------
# Beckmann against Mitsuba's roughconductor
# ---------------------------------------------------------------------------------------------
BECKMANN_K = 32
"""Tolerance in units of F32 (1 + x), x = tan^2(theta_h) / alpha^2 (the exponent of D: float32
evaluation of exp(-x) errs by ~x F32): two independent float32 implementations of D G1 G1 /
(4 cos cos) with Walter's rational G1; measured <= 12 units (<= 1.8e-5 relative)."""

BECKMANN_X_MAX = 40.0
"""Pairs with x < 40 only: Mitsuba zeroes D where D cos(theta_h) < 1e-20 (x ~ 45 and beyond),
a documented cut, not an error."""


@needs_jit
@pytest.mark.parametrize("alpha", [0.05, 0.1, 0.3, 0.7, 1.0])
def test_beckmann_matches_mitsuba_roughconductor(mi, alpha):
    rng = np.random.default_rng(int(alpha * 1000))
    n = 100_000
    wi, wo = hemisphere(rng, n), hemisphere(rng, n)
    s = wi + wo
    x = (s[:, 0] ** 2 + s[:, 1] ** 2) / s[:, 2] ** 2 / alpha**2
    keep = x < BECKMANN_X_MAX
    wi, wo, x = wi[keep], wo[keep], x[keep]
    assert wi.shape[0] > 5000
    ours = make_brdf("beckmann", kd=0.0, ks=1.0, alpha=alpha).eval(wi, wo)[:, 1] * wo[:, 2]
    theirs_bsdf = mi.load_dict({"type": "roughconductor", "material": "none", "distribution": "beckmann",
                                "alpha": alpha, "sample_visible": False})
    theirs = np.array(theirs_bsdf.eval(mi.BSDFContext(), interaction(mi, wi.shape[0], wi), mi_vectors(mi, wo)))[1]
    units = np.abs(theirs - ours) / (F32 * (1.0 + x) * ours)
    assert float(units.max()) <= BECKMANN_K, f"alpha {alpha}: {units.max():.1f} units"


def test_bridge_picks_roughconductor_for_beckmann_and_the_plugin_for_phong(mi):
    """kd = 0 Beckmann goes to Mitsuba's own roughconductor (so the cross-check above is what the
    renders use); the Phong family, and Beckmann with a diffuse part, to the plugin running
    lightlab's formula."""
    scene = load_scene("lambert_sphere")
    (ball,) = scene.shapes
    cases = ((make_brdf("beckmann", kd=0.0, ks=1.0, alpha=0.3), "RoughConductor["),
             (make_brdf("blinn-phong", kd=0.1, ks=0.5, exponent=16), "LightlabBSDF[BlinnPhong("),
             (make_brdf("beckmann", kd=0.1, ks=1.0, alpha=0.3), "LightlabBSDF[Beckmann("))
    for brdf, expected in cases:
        s = dataclasses.replace(scene, shapes=(dataclasses.replace(ball, bsdf=brdf),))
        loaded = mi.load_dict(translate.scene_dict(mi, s, s.cameras[0], 4, moment=False))
        text = str(loaded.shapes()[0].bsdf())
        assert text.startswith(expected), text


# ---------------------------------------------------------------------------------------------
# The reference cache
# ---------------------------------------------------------------------------------------------
TINY = """\
name = "tiny"
description = "A point light over a Lambertian plane, 16 x 16 pixels"

[[lights]]
type = "point"
position = [0.3, -0.2, 1.0]
intensity = {intensity}

[[shapes]]
name = "floor"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [2.0, 2.0]
bsdf = {{ type = "lambert", kd = 0.5 }}

[camera]
origin = [0.0, 0.0, 2.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = 60.0
width = 16
height = 16
spp = 16
"""

TINY_SPP = 256


def write_tiny(folder: Path, intensity: float = 2.0) -> Path:
    path = folder / "tiny.toml"
    path.write_text(TINY.format(intensity=intensity))
    return path


def test_reference_cache_round_trip_and_staleness(tmp_path, mi):
    refs = tmp_path / "refs"
    scene = load_scene(write_tiny(tmp_path, 2.0))
    camera = scene.cameras[0]
    first = ensure_reference(scene, camera, TINY_SPP, root=refs)
    assert first.status.startswith("rendered")
    files = {p.name for p in (refs / "tiny").iterdir()}
    assert files == {"camera.mean.exr", "camera.xyz.exr", "camera.var.exr"}
    assert first.image.spp == TINY_SPP and first.image.mean.shape == (16, 16, 3)

    loaded, meta = load_reference(scene, camera, refs)
    for key in ("mean", "mean_xyz", "var_xyz"):  # stored as float32: the float64 render rounded once
        np.testing.assert_array_equal(getattr(loaded, key), getattr(first.image, key).astype(np.float32))
    assert loaded.spp == TINY_SPP and loaded.seeds == first.image.seeds and loaded.variant == first.image.variant
    assert meta["scene_hash"] == scene.content_hash and meta["mitsuba"] == metadata.version("mitsuba")
    assert meta["bridge_version"] == translate.BRIDGE_VERSION

    # Mitsuba's XYZ AOVs are compare's matrix applied to its RGB (float32)
    np.testing.assert_allclose(first.image.mean_xyz, first.image.mean @ SRGB_TO_XYZ.T, rtol=0,
                               atol=2e-6 * float(first.image.mean.max()))

    assert ensure_reference(scene, camera, TINY_SPP, root=refs).status == "cached"

    # the scene file changes: the reference is stale and re-rendered with the new light
    scene2 = load_scene(write_tiny(tmp_path, 4.0))
    assert scene2.content_hash != scene.content_hash
    second = ensure_reference(scene2, camera, TINY_SPP, root=refs)
    assert second.status.startswith("rendered (stale: scene_hash changed"), second.status
    assert scene.content_hash in second.status and scene2.content_hash in second.status
    lit = first.image.mean > 0
    assert lit.mean() > 0.5
    # same seeds, same samples: radiance is linear in I (float32 x 2 is exact)
    np.testing.assert_allclose(second.image.mean[lit] / first.image.mean[lit], 2.0, rtol=1e-6)
    assert load_reference(scene2, camera, refs)[1]["scene_hash"] == scene2.content_hash

    # more samples asked for than stored: stale too
    third = ensure_reference(scene2, camera, 2 * TINY_SPP, root=refs)
    assert third.status == f"rendered (stale: has {TINY_SPP} spp, {2 * TINY_SPP} asked for)"
    assert third.image.spp == 2 * TINY_SPP


@pytest.mark.parametrize("which", ["mean", "var"])
def test_corrupted_reference_is_an_error_naming_the_file(tmp_path, mi, which):
    refs = tmp_path / "refs"
    scene = load_scene(write_tiny(tmp_path))
    camera = scene.cameras[0]
    ensure_reference(scene, camera, 64, root=refs)
    path = refs / "tiny" / f"camera.{which}.exr"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(LightlabError) as info:
        load_reference(scene, camera, refs)
    assert str(path) in str(info.value)
    with pytest.raises(LightlabError, match="truncated|corrupted"):
        ensure_reference(scene, camera, 64, root=refs)
    with pytest.raises(LightlabError) as info:
        validate_scene(scene, refs=refs)
    assert str(path) in str(info.value)


def test_tiny_scene_validates_against_a_fresh_reference(tmp_path, mi):
    scene = load_scene(write_tiny(tmp_path))
    v = validate_scene(scene, spp=TINY_SPP, refs=tmp_path / "refs")
    (r,) = v.images
    assert r.reference_status.startswith("rendered") and r.reference_spp == TINY_SPP
    assert r.comparison.passed, r.comparison.summary()
    # and a 1 % brighter light fails against it
    v2 = validate_scene(brighter(scene, 1.01), spp=TINY_SPP, refs=tmp_path / "refs")
    assert v2.images[0].reference_status == "cached" and not v2.passed


# ---------------------------------------------------------------------------------------------
# Sample budget for a standard error
# ---------------------------------------------------------------------------------------------
AREA = """\
name = "tiny_area"

[[shapes]]
name = "floor"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [2.0, 2.0]
bsdf = { type = "lambert", kd = 0.5 }

[[shapes]]
name = "lamp"
type = "rectangle"
center = [0.0, 0.0, 0.5]
normal = [0.0, 0.0, -1.0]
size = [0.5, 0.5]

[[lights]]
type = "area"
shape = "lamp"
radiance = 3.0

[camera]
origin = [0.0, -1.5, 1.5]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
fov = 60.0
width = 16
height = 16
spp = 16
"""

TARGET_RELATIVE_ERROR = 0.03
"""Chosen so the budget falls between the clamp (256) and one pass (4096): no rounding."""
N_REPLICATES = 32
SE_FACTOR = 1.5
"""The empirical 95th percentile of the per-pixel relative standard error must lie within a
factor 1.5 of the target: the pilot's variance (256 samples per pixel) is accurate to ~10 %, the
replicates' standard deviation (31 degrees of freedom) to ~13 % per pixel, which moves a 95th
percentile over ~150 lit pixels by well under 1.5."""


def test_spp_for_standard_error_reaches_the_target(tmp_path, mi):
    path = tmp_path / "area.toml"
    path.write_text(AREA)
    scene = load_scene(path)
    camera = scene.cameras[0]
    pilot = render_image(scene, camera, 256, seed=1)
    n = spp_for_standard_error(pilot, TARGET_RELATIVE_ERROR)
    assert 256 < n <= 4096, n
    renders = np.stack([render_image(scene, camera, n, seed=1000 + k).mean_xyz[..., 1] for k in range(N_REPLICATES)])
    mean = renders.mean(axis=0)
    lit = mean > 0.01 * mean.max()
    assert lit.sum() > 100
    rel_se = renders.std(axis=0, ddof=1)[lit] / mean[lit]  # standard error of ONE render at n spp
    q95 = float(np.quantile(rel_se, 0.95))
    assert TARGET_RELATIVE_ERROR / SE_FACTOR <= q95 <= TARGET_RELATIVE_ERROR * SE_FACTOR, (n, q95)
    # and a render at n/4 samples is about twice as noisy (the budget is not a constant)
    quarter = np.stack([render_image(scene, camera, n // 4, seed=5000 + k).mean_xyz[..., 1]
                        for k in range(N_REPLICATES)])
    q95_quarter = float(np.quantile(quarter.std(axis=0, ddof=1)[lit] / mean[lit], 0.95))
    assert 1.6 < q95_quarter / q95 < 2.5, (q95, q95_quarter)
