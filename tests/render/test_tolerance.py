"""Rendering to a tolerance (``lightlab.render.tolerance``, ``lightlab render --tolerance``).

The truth is computed here, independently of the renderer: a Lambertian rectangle on black seen
straight down by a pinhole camera, lit by a point light. The film maps linearly onto the plane, so
a pixel's footprint average is ``kd I Omega(patch and rectangle) / (pi A_patch)``: the patch is the
pixel's square on the plane, clipped here by the rectangle (Sutherland-Hodgman), Omega its solid
angle from the light (Van Oosterom and Strackee's triangle formula over a fan). The rectangle is
turned 17 degrees in its plane, so its edges cross pixels at general angles and positions.

Tolerances of these tests: the image's true relative L2 error must be at most the tolerance asked
for (the renderer's promise); the per-pixel estimate must be at least the true error on 99 % of
the pixels (the issue's bound); the estimated image error at least the true one.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import lightlab.render.tolerance as tolerance_module
from conftest import scene_toml
from lightlab.io.exr import read_exr, read_exr_layer
from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene

KD, I, D, TURN = 0.7, 3.0, 2.0, math.radians(17.0)
LIGHT = np.array([0.4, -0.3, 1.2])
W, H, FOV = 24, 16, 60.0


def _rect_corners(half: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(TURN), math.sin(TURN)
    pts = [(-half[0], -half[1]), (half[0], -half[1]), (half[0], half[1]), (-half[0], half[1])]
    return np.array([(c * x - s * y, s * x + c * y) for x, y in pts])


def _clip(subject: list, clip: np.ndarray) -> list:
    """Sutherland-Hodgman: the part of the convex polygon ``subject`` inside the convex ``clip``
    (both counter-clockwise, 2-D)."""
    out = list(subject)
    for k in range(len(clip)):
        a, b = clip[k], clip[(k + 1) % len(clip)]
        inside = lambda p: (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0  # noqa: E731
        src, out = out, []
        for i in range(len(src)):
            p, q = np.asarray(src[i]), np.asarray(src[(i + 1) % len(src)])
            if inside(q):
                if not inside(p):
                    out.append(_cross_point(p, q, a, b))
                out.append(q)
            elif inside(p):
                out.append(_cross_point(p, q, a, b))
        if not out:
            break
    return out


def _cross_point(p, q, a, b):
    d1, d2 = q - p, b - a
    t = ((a[0] - p[0]) * d2[1] - (a[1] - p[1]) * d2[0]) / (d1[0] * d2[1] - d1[1] * d2[0])
    return p + t * d1


def _solid_angle(poly2d: list) -> float:
    """Solid angle of a planar polygon (z = 0) seen from LIGHT: a fan of triangles, each by Van
    Oosterom and Strackee, tan(Omega / 2) = |a.(b x c)| / (abc + (a.b)c + (a.c)b + (b.c)a)."""
    v = [np.array([p[0], p[1], 0.0]) - LIGHT for p in poly2d]
    total = 0.0
    for k in range(1, len(v) - 1):
        a, b, c = v[0], v[k], v[k + 1]
        la, lb, lc = (np.linalg.norm(x) for x in (a, b, c))
        num = abs(float(np.dot(a, np.cross(b, c))))
        den = la * lb * lc + np.dot(a, b) * lc + np.dot(a, c) * lb + np.dot(b, c) * la
        total += 2.0 * math.atan2(num, den)
    return total


def truth_image(half: tuple[float, float]) -> np.ndarray:
    """Each pixel's exact footprint average (grey, W/(m^2 sr))."""
    X = D * math.tan(math.radians(FOV) / 2)
    Y = X * H / W
    rect = _rect_corners(half)
    img = np.zeros((H, W))
    for r in range(H):
        for c in range(W):
            x0, x1 = (2 * c / W - 1) * X, (2 * (c + 1) / W - 1) * X
            y1, y0 = (1 - 2 * r / H) * Y, (1 - 2 * (r + 1) / H) * Y
            patch = [np.array(p) for p in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
            part = _clip(patch, rect)
            if len(part) >= 3:
                img[r, c] = KD * I * _solid_angle(part) / (math.pi * (x1 - x0) * (y1 - y0))
    return img


def scene_dict(half: tuple[float, float]) -> dict:
    return {
        "name": "turned_panel", "checks": [],
        "lights": [{"type": "point", "position": LIGHT.tolist(), "intensity": I}],
        "shapes": [{"name": "panel", "type": "rectangle", "center": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                    "tangent": [math.cos(TURN), math.sin(TURN), 0.0], "size": [2 * half[0], 2 * half[1]],
                    "bsdf": {"type": "lambert", "kd": KD}}],
        "camera": {"origin": [0.0, 0.0, D], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": FOV,
                   "width": W, "height": H, "spp": 4},
    }


def validate(image, truth: np.ndarray) -> dict:
    """True error, estimate and how often the estimate bounds it (grey truth against RGB)."""
    err = np.sqrt(np.sum((image.radiance - truth[..., None]) ** 2, axis=-1))
    est = np.sqrt(np.sum(image.error ** 2, axis=-1))
    true_rel = float(np.sqrt(np.sum(err ** 2) / (3 * np.sum(truth ** 2))))
    return {"true": true_rel, "estimated": image.tolerance["estimated_error"],
            "bounded": float(np.mean(est >= err))}


@pytest.fixture(scope="module")
def edge_case(tmp_path_factory):
    half = (0.55, 0.35)
    path = tmp_path_factory.mktemp("tol") / "turned_panel.toml"
    path.write_text(scene_toml(scene_dict(half)))
    scene = load_scene(path)
    return scene, truth_image(half)


def test_truth_is_right_on_a_full_patch():
    """The test's own truth: a rectangle covering the whole view gives the plane's closed form at
    a pixel patch of the middle, E ~ I cos / r^2 averaged (checked against a 200 x 200 midpoint
    grid of kd I cos / (pi r^2) over that patch, to 1e-8)."""
    img = truth_image((5.0, 5.0))
    X = D * math.tan(math.radians(FOV) / 2)
    Y = X * H / W
    r, c = 5, 9
    x0, x1 = (2 * c / W - 1) * X, (2 * (c + 1) / W - 1) * X
    y1, y0 = (1 - 2 * r / H) * Y, (1 - 2 * (r + 1) / H) * Y
    g = (np.arange(200) + 0.5) / 200
    x, y = np.meshgrid(x0 + (x1 - x0) * g, y0 + (y1 - y0) * g)
    d2 = (x - LIGHT[0]) ** 2 + (y - LIGHT[1]) ** 2 + LIGHT[2] ** 2
    L = KD * I * LIGHT[2] / np.sqrt(d2) / d2 / math.pi
    assert abs(img[r, c] - L.mean()) < 1e-8 * L.mean()


@pytest.mark.parametrize("tol", [1e-3, 1e-5])
def test_meets_the_tolerance_and_the_estimate_bounds_the_error(edge_case, tol):
    scene, truth = edge_case
    renderer = Renderer(scene)
    image = renderer.render(tolerance=tol)
    v = validate(image, truth)
    assert image.tolerance["met"] and image.tolerance["edge_pixels"] > 0
    assert v["true"] <= tol, v
    assert v["estimated"] >= v["true"], v
    assert v["bounded"] >= 0.99, v
    assert renderer.lit_keys is False  # the render's kink keys are switched off again


def test_smooth_image_closed_form_to_1e_9():
    """radiance_invariance at 1e-9 against this file's truth of its plane (kd = 0.5, I = 1 at
    (0.5, 0.3, 1), the 2 m x 2 m patch under the d = 1 camera): every pixel smooth."""
    scene = load_scene("radiance_invariance")
    cam = scene.cameras[0]
    image = Renderer(scene).render(cam, tolerance=1e-9)
    X = 1.0
    g = np.linspace(-X, X, cam.width + 1)
    light = np.array([0.5, 0.3, 1.0])
    img = np.zeros((cam.height, cam.width))
    for r in range(cam.height):
        for c in range(cam.width):
            patch = [(g[c], -g[r + 1]), (g[c + 1], -g[r + 1]), (g[c + 1], -g[r]), (g[c], -g[r])]
            v = [np.array([p[0], p[1], 0.0]) - light for p in patch]
            om = 0.0
            for k in (1, 2):
                a, b, cc = v[0], v[k], v[k + 1]
                la, lb, lc = (np.linalg.norm(x) for x in (a, b, cc))
                om += 2 * math.atan2(abs(np.dot(a, np.cross(b, cc))),
                                     la * lb * lc + np.dot(a, b) * lc + np.dot(a, cc) * lb + np.dot(b, cc) * la)
            img[r, c] = 0.5 * om / (math.pi * (g[1] - g[0]) ** 2)
    rel = float(np.sqrt(np.sum((image.radiance[..., 0] - img) ** 2) / np.sum(img ** 2)))
    assert rel <= 1e-9 and image.tolerance["estimated_error"] >= rel


def test_a_blind_estimate_is_caught(edge_case, monkeypatch):
    """A planted fault: the two first rules made identical (orders 1 and 1), so a smooth pixel's
    estimate is 0 and the renderer believes it converged at once. The validation above must flip:
    the image misses a tolerance its estimate claims."""
    scene, truth = edge_case
    monkeypatch.setattr(tolerance_module, "FIRST_ORDERS", (1, 1))
    image = Renderer(scene).render(tolerance=1e-5)
    v = validate(image, truth)
    # it believes itself more accurate than it is, and the validation sees through it
    assert v["estimated"] < v["true"] and v["true"] > 1e-5 and v["bounded"] < 0.99, v


def test_unreachable_tolerance_says_so(edge_case, monkeypatch):
    """With room for only 8 cells per pixel (the floor of the budget), 1e-9 cannot be reached on
    edges: the image is what the budget allowed, and it says it missed (met False, the budget
    reached), with an estimate above the tolerance."""
    scene, truth = edge_case
    monkeypatch.setattr(tolerance_module, "MAX_CELLS", 1)
    image = Renderer(scene).render(tolerance=1e-9)
    assert image.tolerance["met"] is False and image.tolerance["cell_budget_reached"] is True
    assert image.tolerance["cells"] <= 8 * W * H
    assert image.tolerance["estimated_error"] > 1e-9 and validate(image, truth)["true"] > 1e-9


def test_cli_writes_the_error_layer(edge_case, tmp_path):
    scene, _ = edge_case
    out = tmp_path / "panel.exr"
    res = subprocess.run([sys.executable, "-m", "lightlab", "render", str(scene.path), "--tolerance", "1e-4",
                          "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "estimated relative L2 error" in res.stdout and "layer 'error'" in res.stdout
    rgb, meta = read_exr(out)
    err = read_exr_layer(out, "error")
    assert err is not None and err.shape == rgb.shape and np.all(err >= 0) and np.any(err > 0)
    assert meta["lightlab_tolerance"] == 1e-4 and 0 < meta["lightlab_estimated_error"] <= 1e-4
    again = Renderer(scene).render(tolerance=1e-4)  # deterministic: the same image, rounded to float32
    np.testing.assert_array_equal(err, again.error.astype(np.float32))


@pytest.mark.parametrize("args, words", [
    (["--tolerance", "0"], "argument --tolerance: must lie in [1e-12, 0.5]"),
    (["--tolerance", "nan"], "argument --tolerance: must lie in"),
    (["--tolerance", "abc"], "expected a number such as 1e-5"),
    (["--tolerance", "1e-4", "--spp", "4"], "--tolerance and --spp: give one"),
    (["--tolerance", "1e-4", "--renderer", "mitsuba"], "--tolerance: only for --renderer lightlab"),
    (["--tolerance", "1e-7", "--dtype", "float32"], "below float32's resolution"),
])
def test_bad_tolerance_one_line_exit_2_nothing_written(tmp_path, args, words):
    out = tmp_path / "x.exr"
    res = subprocess.run([sys.executable, "-m", "lightlab", "render", "lambert_sphere", "--out", str(out), *args],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and words in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert not list(tmp_path.iterdir())


def test_spectral_scene_refused(tmp_path):
    res = subprocess.run([sys.executable, "-m", "lightlab", "render", "spectral_area", "--tolerance", "1e-3",
                          "--out", str(tmp_path / "s.exr")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "spectral scene" in res.stderr and not list(tmp_path.iterdir())
