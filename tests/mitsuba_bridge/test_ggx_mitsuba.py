"""lightlab's built-in GGX and Fresnel terms against Mitsuba 3 (an independent float32 implementation).

What is checked, and where the expected values come from:

- lightlab's ``ggx`` (separable masking, F = 1 or the conductor Fresnel term with RGB eta, k)
  against Mitsuba's own ``roughconductor`` (distribution ggx; material "none", or eta / k), built
  from the very spec :func:`lightlab.mitsuba_bridge.translate.mitsuba_bsdf` gives the renders and
  queried through :class:`lightlab.mitsuba_bridge.bsdfs.MitsubaBSDF`: a grid of directions
  (theta_i, theta_o in 0 .. 89.5 degrees, phi_o in steps of 15 degrees) and 1e5 random pairs, for
  alpha = 1e-3 .. 1, to float32 precision. Both sides get the same float32-rounded directions.
- The same for Beckmann with the conductor Fresnel term (roughconductor, distribution beckmann).
- What goes where: kd = 0 with separable masking and F = 1 or conductor is Mitsuba's
  roughconductor; height-correlated masking, Schlick's Fresnel and a diffuse part are lightlab's
  formula in the Python plugin, whose eval (a chromatic lobe: a tuple of three Dr.Jit arrays)
  equals lightlab's numpy eval to float32 precision.
- The shipped scene reference_scenes/ggx_spheres.toml is validated against its committed
  reference by tests/mitsuba_bridge/test_mitsuba_bridge.py (every shipped scene).

References: Mitsuba 3 src/bsdfs/roughconductor.cpp (eval = F D G / (4 cos_i), G = G1(wi) G1(wo),
F = fresnel_conductor(wi.h, eta + i k)), include/mitsuba/render/microfacet.h (GGX D and smith_g1).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

_MITSUBA = probe_mitsuba()
_LLVM = probe_llvm() if _MITSUBA.version else None
USABLE = usable_variants(_MITSUBA, _LLVM) if _LLVM is not None else []
if not USABLE:
    pytest.skip(f"no usable Mitsuba variant: {_MITSUBA.message}"
                + (f"; {_LLVM.message}" if _LLVM is not None else ""), allow_module_level=True)
JIT_VARIANT = next((v for v in USABLE if v.startswith("llvm_") and v.endswith("_rgb")), None)
if JIT_VARIANT is None:
    pytest.skip(f"vectorised BSDF queries need an llvm_*_rgb variant; usable here: {USABLE}", allow_module_level=True)

pytestmark = pytest.mark.mitsuba

from lightlab.mitsuba_bridge import translate  # noqa: E402
from lightlab.mitsuba_bridge.bsdfs import MitsubaBSDF  # noqa: E402
from lightlab.mitsuba_bridge.runtime import mitsuba  # noqa: E402
from lightlab.physics.brdfs import make_brdf  # noqa: E402
from lightlab.scene import load_scene  # noqa: E402

F32 = 2.0 ** -24
"""Unit roundoff of float32."""

GGX_K = 32
"""Tolerance in units of F32 (1 + 1 / cos theta_d), cos theta_d = wi.h: Mitsuba evaluates in float32
from h = normalize(wi + wo), whose direction errs by ~F32 / |wi + wo| = F32 / (2 wi.h) (the Fresnel
term depends on wi.h; GGX's D, a sum of positive squares, is well conditioned). Measured on the grid
and the random pairs below, alpha 1e-3 .. 1: <= 8.8 units with F = 1 (1.1e-6 relative) and <= 13.3
with gold's eta, k (2.5e-6 relative; other samples reached 1.2e-5 relative at wi.h = 0.007, 1.4
units: the 1 / wi.h growth); 32 leaves a margin of 2.4."""

ALPHAS = (1e-3, 1e-2, 0.05, 0.1, 0.3, 0.7, 1.0)
GOLD = {"fresnel": "conductor", "eta": (0.143, 0.374, 1.442), "k": (3.983, 2.385, 1.603)}


@pytest.fixture(scope="module")
def mi():
    return mitsuba()


def sph(theta, phi):
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


def grid_pairs() -> tuple[np.ndarray, np.ndarray]:
    """theta_i, theta_o in 0 .. 89.5 degrees, phi_i = 0, phi_o every 15 degrees; float32-rounded."""
    t = np.radians([0.0, 5.0, 15.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0, 88.0, 89.5])
    p = np.radians(np.arange(0.0, 360.0, 15.0))
    TI, TO, PO = np.meshgrid(t, t, p, indexing="ij")
    wi, wo = sph(TI, np.zeros_like(TI)).reshape(-1, 3), sph(TO, PO).reshape(-1, 3)
    return wi.astype(np.float32).astype(float), wo.astype(np.float32).astype(float)


def random_pairs(seed: int, n: int = 100_000) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)

    def hemi():
        v = rng.normal(size=(n, 3))
        v[:, 2] = np.abs(v[:, 2])
        return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32).astype(float)

    return hemi(), hemi()


def units(brdf, theirs: np.ndarray, wi: np.ndarray, wo: np.ndarray) -> float:
    """Largest |Mitsuba - lightlab| / (F32 (1 + 1 / wi.h) lightlab) over pairs and channels."""
    ours = brdf.eval(wi, wo)
    ok = ours[:, 1] > 0
    cos_d = np.linalg.norm(wi + wo, axis=1) / 2.0
    rel = np.abs(theirs[ok] - ours[ok]) / ours[ok]
    return float(np.max(rel / (F32 * (1.0 + 1.0 / cos_d[ok, None]))))


@pytest.mark.parametrize("fresnel", [{}, GOLD], ids=["F=1", "gold"])
@pytest.mark.parametrize("alpha", ALPHAS)
def test_ggx_matches_mitsuba_roughconductor(mi, alpha, fresnel):
    brdf = make_brdf("ggx", alpha=alpha, **fresnel)
    spec = translate.mitsuba_bsdf(mi, brdf)
    assert isinstance(spec, dict) and spec["type"] == "roughconductor" and spec["distribution"] == "ggx"
    assert ("material" in spec) == (not fresnel)
    theirs_bsdf = MitsubaBSDF("ggx", spec)
    for wi, wo in (grid_pairs(), random_pairs(int(alpha * 1e4) + len(fresnel))):
        theirs = theirs_bsdf.eval(wi, wo)
        assert np.all(np.isfinite(theirs))
        u = units(brdf, theirs, wi, wo)
        assert u <= GGX_K, f"alpha {alpha} {fresnel.get('fresnel', 'none')}: {u:.1f} units"


@pytest.mark.parametrize("alpha", [0.05, 0.3])
def test_beckmann_with_conductor_fresnel_matches_mitsuba(mi, alpha):
    """Beckmann with eta / k: the Fresnel factor only (D G as in test_mitsuba_bridge, where its float32
    exp needs its own tolerance): Mitsuba's (F D G) / (D G) against lightlab's F, both evaluated at the
    same pairs, i.e. the ratio of each renderer's conductor lobe to its own F = 1 lobe."""
    wi, wo = random_pairs(7)
    s = wi + wo
    keep = (s[:, 0] ** 2 + s[:, 1] ** 2) / s[:, 2] ** 2 / alpha**2 < 40.0  # where Mitsuba's D is not cut
    wi, wo = wi[keep], wo[keep]
    with_f = make_brdf("beckmann", alpha=alpha, **GOLD)
    plain = make_brdf("beckmann", alpha=alpha)
    spec = translate.mitsuba_bsdf(mi, with_f)
    assert spec["distribution"] == "beckmann" and "eta" in spec and "material" not in spec
    theirs = MitsubaBSDF("b", spec).eval(wi, wo) / MitsubaBSDF("b", translate.mitsuba_bsdf(mi, plain)).eval(wi, wo)
    ours = with_f.eval(wi, wo) / plain.eval(wi, wo)
    cos_d = np.linalg.norm(wi + wo, axis=1) / 2.0
    u = np.max(np.abs(theirs - ours) / ours / (F32 * (1.0 + 1.0 / cos_d[:, None])))
    assert u <= GGX_K, f"{u:.1f} units"


def test_bridge_picks_roughconductor_or_the_plugin(mi):
    """roughconductor for kd = 0 with separable masking and F = 1 or conductor; lightlab's plugin for
    height-correlated masking, Schlick's term or a diffuse part."""
    scene = load_scene("lambert_sphere")
    (ball,) = scene.shapes
    cases = ((make_brdf("ggx", alpha=0.3), "RoughConductor["),
             (make_brdf("ggx", alpha=0.3, **GOLD), "RoughConductor["),
             (make_brdf("beckmann", alpha=0.3, **GOLD), "RoughConductor["),
             (make_brdf("ggx", alpha=0.3, masking="height-correlated"), "LightlabBSDF[GGX("),
             (make_brdf("ggx", alpha=0.3, fresnel="schlick", f0=0.04), "LightlabBSDF[GGX("),
             (make_brdf("ggx", kd=0.1, alpha=0.3), "LightlabBSDF[GGX("))
    for brdf, expected in cases:
        s = dataclasses.replace(scene, shapes=(dataclasses.replace(ball, bsdf=brdf),))
        loaded = mi.load_dict(translate.scene_dict(mi, s, s.cameras[0], 4, moment=False))
        text = str(loaded.shapes()[0].bsdf())
        assert text.startswith(expected), (brdf, text)
    # F = 1 Beckmann keeps today's translation (BRIDGE_VERSION unchanged)
    assert translate.mitsuba_bsdf(mi, make_brdf("beckmann", alpha=0.3)) == {
        "type": "roughconductor", "material": "none", "distribution": "beckmann", "alpha": 0.3, "sample_visible": True,
        "specular_reflectance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}


@pytest.mark.parametrize("brdf", [
    make_brdf("ggx", alpha=0.3, masking="height-correlated", fresnel="schlick", f0=(0.9, 0.5, 0.1)),
    make_brdf("ggx", kd=(0.1, 0.0, 0.2), alpha=0.05, **GOLD),
    make_brdf("ggx", alpha=1e-3, masking="height-correlated"),
    make_brdf("beckmann", alpha=0.3, fresnel="schlick", f0=0.04),
], ids=["hc-schlick-rgb", "kd-gold", "hc-tiny-alpha", "beckmann-schlick"])
def test_plugin_runs_lightlabs_formula(mi, brdf):
    """The plugin traces lightlab's lobe (a tuple of three Dr.Jit arrays for a chromatic Fresnel term)
    into Mitsuba's float32 kernel: its eval / cos(theta_o) equals lightlab's float64 eval. Units of F32
    (1 + 1 / wi.h) as above; Beckmann's float32 exp(-tan^2 / alpha^2) errs by ~x F32 (x the exponent,
    < 40 where D is not negligible), hence its own allowance."""
    obj = translate.mitsuba_bsdf(mi, brdf)
    assert not isinstance(obj, dict)
    wi, wo = random_pairs(11)
    import drjit as dr

    theirs = np.empty_like(wi)
    si = dr.zeros(mi.SurfaceInteraction3f, wi.shape[0])
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    si.sh_frame = mi.Frame3f(mi.Normal3f(0.0, 0.0, 1.0))
    si.wi = mi.Vector3f(*(wi[:, k].astype(np.float32) for k in range(3)))
    v = obj.eval(mi.BSDFContext(), si, mi.Vector3f(*(wo[:, k].astype(np.float32) for k in range(3))))
    theirs[:] = np.array(v, dtype=np.float64).reshape(3, -1).T / wo[:, 2:3]
    ours = brdf.eval(wi, wo)
    ok = ours[:, 1] > 1e-30
    s = wi + wo
    cos_d = np.linalg.norm(s, axis=1) / 2.0
    scale = 1.0 + 1.0 / cos_d
    if brdf.name == "beckmann":
        scale = scale + (s[:, 0] ** 2 + s[:, 1] ** 2) / s[:, 2] ** 2 / brdf.alpha**2
        ok &= (s[:, 0] ** 2 + s[:, 1] ** 2) / s[:, 2] ** 2 / brdf.alpha**2 < 40.0
    u = np.max(np.abs(theirs[ok] - ours[ok]) / ours[ok] / (F32 * scale[ok, None]))
    assert u <= GGX_K, f"{u:.1f} units"


def test_spectral_scene_with_rgb_fresnel_is_untranslatable(mi):
    """An RGB Fresnel term means nothing per wavelength: the bridge says so rather than guess."""
    scene = load_scene("spectral_blackbody")
    shapes = tuple(dataclasses.replace(s, bsdf=make_brdf("ggx", alpha=0.3, **GOLD)) if i == 1 else s
                   for i, s in enumerate(scene.shapes))
    with pytest.raises(translate.Untranslatable, match="spectral"):
        translate.mitsuba_bsdf(mi, shapes[1].bsdf, dataclasses.replace(scene, shapes=shapes), 1)


def test_white_furnace_of_a_chromatic_fresnel_compares_luminance(mi):
    """Mitsuba's furnace reads the luminance Y of the reflected sky: lightlab's RGB albedo of gold GGX
    enters as its Y (0.2127 R + 0.7152 G + 0.0722 B, Mitsuba's sRGB row), and the two agree; the
    largest channel (R, 0.848 at normal incidence against Y 0.704) would not."""
    from lightlab.checks.energy.engine import directional_albedo
    from lightlab.checks.furnace import white_furnace

    brdf = make_brdf("ggx", alpha=0.3, **GOLD)
    (row,) = white_furnace(brdf, angles_deg=(0.0,), spp=16384)
    rgb, _ = directional_albedo(brdf, 0.0)
    assert abs(row.lightlab - float(rgb @ np.array([0.212671, 0.71516, 0.072169]))) <= 1e-12
    assert row.passed and abs(row.mitsuba - float(np.max(rgb))) > 50 * row.standard_error
