"""Scene files with the microfacet BRDFs' options: ``ggx`` and its ``masking``, the ``fresnel`` mode and
its ``f0`` / ``eta`` / ``k`` (:func:`lightlab.scene.loader.load_scene`, reference_scenes/README.md).

Expected: the values reach the BRDF unchanged (strings as strings, scalars or RGB triples as RGB
tuples); a wrong value is one line naming the file, ``shapes[i].bsdf.<key>`` and the allowed values;
a spectral scene refuses an RGB Fresnel parameter like any other non-grey RGB colour.
"""

from __future__ import annotations

import pytest

from lightlab.errors import LightlabError
from lightlab.physics.brdfs.ggx import GGX
from lightlab.scene import load_scene


def scene(bsdf: dict, light: dict | None = None) -> dict:
    return {"name": "s",
            "lights": [light or {"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 1.0}],
            "shapes": [{"name": "ball", "type": "sphere", "radius": 0.5, "bsdf": bsdf}]}


def test_ggx_options_reach_the_brdf(scene_file):
    s = load_scene(scene_file(scene({"type": "ggx", "ks": 0.8, "alpha": 0.3, "masking": "height-correlated",
                                     "fresnel": "conductor", "eta": [0.2, 0.4, 1.5], "k": 3})))
    b = s.shapes[0].bsdf
    assert b == GGX(ks=0.8, alpha=0.3, masking="height-correlated", fresnel="conductor", eta=(0.2, 0.4, 1.5), k=3.0)
    s = load_scene(scene_file(scene({"type": "beckmann", "alpha": 0.2, "fresnel": "schlick", "f0": 0.04})))
    assert s.shapes[0].bsdf.fresnel == "schlick" and s.shapes[0].bsdf.f0 == (0.04,) * 3


def test_defaults_are_separable_and_no_fresnel(scene_file):
    b = load_scene(scene_file(scene({"type": "ggx"}))).shapes[0].bsdf
    assert (b.masking, b.fresnel, b.alpha, b.f0, b.eta, b.k) == ("separable", "none", 0.1, None, None, None)


@pytest.mark.parametrize("bsdf,words", [
    ({"type": "ggx", "masking": "smith"}, ("shapes[0].bsdf.masking", "separable, height-correlated")),
    ({"type": "ggx", "masking": 1}, ("shapes[0].bsdf.masking", "string")),
    ({"type": "ggx", "fresnel": "dielectric"}, ("shapes[0].bsdf.fresnel", "none, schlick, conductor")),
    ({"type": "ggx", "fresnel": "schlick"}, ("shapes[0].bsdf", "needs f0")),
    ({"type": "ggx", "f0": 0.04}, ("shapes[0].bsdf", 'f0 is used only with fresnel = "schlick"')),
    ({"type": "ggx", "fresnel": "schlick", "f0": [0.1, 0.2]}, ("shapes[0].bsdf.f0", "3 numbers")),
    ({"type": "ggx", "fresnel": "conductor", "eta": -0.2, "k": 3.0}, ("shapes[0].bsdf.eta", ">= 0")),
    ({"type": "beckmann", "masking": "height-correlated"}, ("shapes[0].bsdf", "masking")),
    ({"type": "phong", "fresnel": "schlick"}, ("shapes[0].bsdf", "fresnel")),
])
def test_bad_values_are_one_line_naming_the_key(scene_file, bsdf, words):
    with pytest.raises(LightlabError) as err:
        load_scene(scene_file(scene(bsdf)))
    msg = str(err.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_a_spectral_scene_needs_grey_fresnel_parameters(scene_file):
    light = {"type": "point", "position": [0.0, 0.0, 2.0], "intensity": {"type": "blackbody", "temperature": 3000.0}}
    grey = {"type": "ggx", "alpha": 0.3, "fresnel": "conductor", "eta": 0.2, "k": 3.0}
    assert load_scene(scene_file(scene(grey, light))).is_spectral
    with pytest.raises(LightlabError, match=r"shapes\[0\]\.bsdf\.eta.*must be grey"):
        load_scene(scene_file(scene({**grey, "eta": [0.2, 0.4, 1.5]}, light)))
