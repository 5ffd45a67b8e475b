"""Shadow rays to an area light only where some shape may cast a shadow
(:meth:`lightlab.render.renderer.Renderer._may_shadow`): the test must be conservative (every
point with a blocked emitter node is flagged; checked here with the renderer's own shadow rays to
every node, the ground truth of what its quadrature sees) and useful (most lit points are free)."""

from __future__ import annotations

import numpy as np
import pytest

from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene
from conftest import scene_toml


def _scene(tmp_path, occluder: dict, lamp: dict):
    doc = {"name": "shadowed", "checks": [],
           "shapes": [{"name": "floor", "type": "rectangle", "center": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                       "size": [6.0, 6.0], "bsdf": {"type": "lambert", "kd": 0.5}},
                      occluder, dict(lamp, name="lamp")],
           "lights": [{"type": "area", "shape": "lamp", "radiance": 1.0, "samples": 8}]}
    path = tmp_path / "shadowed.toml"
    path.write_text(scene_toml(doc))
    return load_scene(path)


LAMPS = [
    {"type": "rectangle", "center": [0.3, -0.2, 2.0], "normal": [0.0, 0.0, -1.0], "tangent": [1.0, 0.0, 0.0],
     "size": [0.8, 0.5]},
    {"type": "disk", "center": [-0.4, 0.3, 1.8], "normal": [0.3, 0.0, -1.0], "radius": 0.4},
    {"type": "sphere", "center": [0.5, 0.5, 2.2], "radius": 0.3},
]
OCCLUDERS = [
    {"name": "ball", "type": "sphere", "center": [0.1, 0.0, 0.7], "radius": 0.4, "bsdf": {"type": "lambert", "kd": 0.5}},
    {"name": "card", "type": "rectangle", "center": [0.0, 0.2, 1.0], "normal": [0.2, 0.1, 1.0],
     "size": [0.6, 0.4], "bsdf": {"type": "lambert", "kd": 0.5}},
    {"name": "coin", "type": "disk", "center": [0.2, -0.1, 0.9], "normal": [0.0, 0.3, 1.0], "radius": 0.3,
     "bsdf": {"type": "lambert", "kd": 0.5}},
    # a wide tilted sheet cutting a sphere lamp off axis (a plane-side test that bounds the sphere
    # by its axis points alone would call it apart)
    {"name": "sheet", "type": "rectangle", "center": [0.5, 0.5, 1.6], "normal": [1.0, 0.0, 1.0],
     "size": [3.0, 3.0], "bsdf": {"type": "lambert", "kd": 0.5}},
]


@pytest.mark.parametrize("lamp", LAMPS, ids=["rectangle", "disk", "sphere"])
@pytest.mark.parametrize("occluder", OCCLUDERS, ids=["sphere", "rectangle", "disk", "tilted-sheet"])
def test_every_blocked_point_is_flagged(tmp_path, occluder, lamp):
    scene = _scene(tmp_path, occluder, lamp)
    r = Renderer(scene)
    light = scene.area_lights[0]
    floor = scene.shape("floor")
    g = np.linspace(-2.5, 2.5, 41)
    x, y = np.meshgrid(g, g)
    p = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=-1)
    n = np.broadcast_to([0.0, 0.0, 1.0], p.shape).copy()
    flagged = r._may_shadow(light, floor, p)
    nodes, normals, _ = r._area_nodes(light)
    lamp = [x.name for x in scene.shapes].index("lamp")
    blocked = np.zeros(p.shape[0], dtype=bool)
    for yj, nj in zip(nodes, normals):
        d = yj - p
        dist = np.linalg.norm(d, axis=-1)
        wi = d / dist[:, None]
        seen = (wi @ nj < 0) & (wi[:, 2] > 0)  # the nodes the quadrature weighs: facing both ways
        vis = r.visible(p, n, wi, dist * (1 - 1e-7), skip=lamp)  # by another shape (a convex lamp hides none of
        # its own front: a grazing node of a sphere lamp may meet the lamp a rounding error early)
        blocked |= seen & (vis < 0.5)
    assert blocked.any(), "the case must cast a shadow on the floor"
    assert not np.any(blocked & ~flagged), "a point with a blocked node was not flagged"
    if occluder["name"] != "sheet":  # a small occluder: most of the floor is free of it
        assert flagged.mean() < 0.6, f"the test flags {flagged.mean():.0%} of the floor: too conservative to help"
