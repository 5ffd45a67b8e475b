"""The run's render cache (``lightlab.render.cache``): units of one run share lightlab's render of
the declared scene, never a planted fault's scene, and a cache that cannot be used is a miss."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from lightlab.checks.context import SceneRun
from lightlab.physics.brdfs import make_brdf
from lightlab.render import cache
from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene


def test_keys_name_the_render():
    s = load_scene("radiance_invariance")
    keys = {cache.render_key(s, c, comparable) for c in s.cameras for comparable in (False, True)}
    assert len(keys) == 2 * len(s.cameras)  # each camera, comparable or not, its own key
    built = dataclasses.replace(s, content_hash="")
    assert cache.render_key(built, s.cameras[0], False) is None  # a scene built in code: never cached


def test_a_second_run_reuses_the_first_render(monkeypatch):
    scene = load_scene("lambert_sphere")
    cam = scene.cameras[0]
    with cache.run_cache() as folder:
        first = SceneRun(scene, with_mitsuba=False).image(cam)
        assert len(list(folder.glob("*.npy"))) == 1

        def no_render(*args, **kwargs):
            raise AssertionError("rendered again: the cache was not used")

        monkeypatch.setattr(Renderer, "render", no_render)
        again = SceneRun(scene, with_mitsuba=False).image(cam)
        np.testing.assert_array_equal(again, first)
    assert not folder.exists() and cache.ENV not in os.environ


def test_a_planted_scene_fault_is_rendered_as_it_is():
    """A fault that hands the renderer another scene (here kd halved) must not get the declared
    scene's cached image: the image is half as bright (Lambert: L proportional to kd)."""
    scene = load_scene("lambert_sphere")
    cam = scene.cameras[0]
    ball = scene.shapes[0]
    faulty = dataclasses.replace(scene, shapes=(dataclasses.replace(ball, bsdf=make_brdf("lambert", kd=(0.4, 0.25, 0.15))),))
    with cache.run_cache():
        clean = SceneRun(scene, with_mitsuba=False).image(cam)
        dim = SceneRun(scene, with_mitsuba=False, lightlab_scene=faulty).image(cam)
    lit = clean > 1e-3 * clean.max()
    np.testing.assert_allclose(dim[lit] / clean[lit], 0.5, rtol=1e-9)


def test_an_unusable_folder_is_a_miss(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.ENV, str(tmp_path / "missing" / "folder"))
    scene = load_scene("radiance_invariance")
    img = SceneRun(scene, with_mitsuba=False).image(scene.cameras[0])
    assert img.shape == (32, 32, 3) and cache.cached_image(cache.render_key(scene, scene.cameras[0], False)) is None
