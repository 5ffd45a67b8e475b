"""The conftest's scene builder writes the TOML a test's dict describes (tomllib reads it back)."""

from __future__ import annotations

import tomllib

from conftest import scene_toml

from lightlab.scene import load_scene


def test_the_dict_round_trips_through_toml():
    scene = {"name": "s", "checks": ["fog"], "shadows": False, "description": 'a "quoted" \\ path',
             "fog": {"mode": "linear", "start": 1.0, "end": 5.0, "color": [0.1, 0.2, 0.3]},
             "lights": [{"type": "directional", "direction": [0.0, 0.0, -1.0], "irradiance": 1.0},
                        {"type": "ambient", "irradiance": 0.25}],
             "shapes": [{"name": "floor", "type": "rectangle", "size": [4.0, 4.0],
                         "bsdf": {"type": "lambert", "kd": 0.5}}],
             "camera": {"origin": [0.0, -3.0, 1.0], "target": [0.0, 0.0, 0.0], "width": 8, "height": 8}}
    assert tomllib.loads(scene_toml(scene)) == scene


def test_the_fixture_writes_a_loadable_scene(scene_file):
    path = scene_file({"name": "lit", "lights": [{"type": "point", "position": [0.0, 0.0, 1.0], "intensity": 2.0}],
                       "shapes": [{"name": "floor", "type": "rectangle", "size": [2.0, 2.0]}],
                       "probes": [{"name": "p", "shape": "floor", "position": [0.0, 0.0, 0.0],
                                   "view": [0.0, 0.0, 1.0]}]})
    scene = load_scene(path)
    assert scene.name == "lit" and [p.name for p in scene.probes] == ["p"]
