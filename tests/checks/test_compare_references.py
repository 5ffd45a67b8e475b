"""compare_image against the committed Mitsuba references (no Mitsuba needed: the references are
read from reference_scenes/refs through lightlab's loader, lightlab renders its own image).

The premise of the aggregate tests: a reference whose mean is 1 % too high everywhere (or only
where the image is lit) is a ~60-sigma event in aggregate, yet below each pixel's noise on these
scenes; the per-pixel z-test alone passes it on spotlight (the measured weakness), the image
comparison must not. Scaling by exactly 1.0 must pass.
"""

from __future__ import annotations

import numpy as np
import pytest

from lightlab.checks.compare import compare_image
from lightlab.mitsuba_bridge.references import load_reference
from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene
from lightlab.scene.loader import REFERENCE_SCENES_DIR
from lightlab.checks.validation import comparable_scene

COMMITTED = REFERENCE_SCENES_DIR / "refs"
"""The committed references (not $LIGHTLAB_REFS_DIR: these tests are about the shipped ones)."""

LIT = 0.1
"""'Lit' pixels: reference Y above 10 % of its peak (as in the 1.01-on-the-lit-part experiment)."""


def lightlab_and_reference(name: str):
    scene, _ = comparable_scene(load_scene(name))
    camera = scene.cameras[0]
    loaded = load_reference(scene, camera, COMMITTED)
    if loaded is None:
        pytest.fail(f"{name}: no committed reference under {COMMITTED}")
    ref, _meta = loaded
    return Renderer(scene).render(camera).radiance, ref


def by_name(c) -> dict:
    return {t.name: t for t in c.tests}


@pytest.fixture(scope="module", params=["spotlight", "lambert_sphere"])
def scene_images(request):
    return request.param, *lightlab_and_reference(request.param)


def test_unperturbed_reference_passes(scene_images):
    name, image, ref = scene_images
    c = compare_image(image, ref.mean, ref.mean_xyz, ref.var_xyz, ref.spp)
    assert c.passed, f"{name}: {c.summary()} " + "; ".join(t.description for t in c.tests)


def test_reference_one_percent_brighter_fails(scene_images):
    name, image, ref = scene_images
    c = compare_image(image, ref.mean * 1.01, ref.mean_xyz * 1.01, ref.var_xyz, ref.spp)
    t = by_name(c)
    assert not c.passed
    assert not t["mean_bias"].passed and not t["mean_bias_lit"].passed
    # lightlab - reference relative to lightlab: 1 - 1.01 = -0.0099 within its standard errors
    assert t["mean_bias"].estimate == pytest.approx(-0.01, abs=1e-3 + 5 * t["mean_bias"].std_error)
    if name == "spotlight":
        # the measured weakness: the per-pixel z-test alone passes it there
        assert t["per_pixel"].passed and c.rejected <= c.allowed


def test_reference_one_percent_brighter_where_lit_fails(scene_images):
    name, image, ref = scene_images
    y = ref.mean_xyz[..., 1]
    factor = np.where(y > LIT * y.max(), 1.01, 1.0)[..., None]
    c = compare_image(image, ref.mean * factor, ref.mean_xyz * factor, ref.var_xyz, ref.spp)
    assert not c.passed and not by_name(c)["mean_bias_lit"].passed, c.summary()
