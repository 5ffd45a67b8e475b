"""Tests of ``lightlab compare``, ``reference``, ``render --renderer mitsuba`` and
``probe --renderer mitsuba`` as a user runs them: ``python -m lightlab ...`` in a subprocess, in a
scratch folder, with references in temporary folders (``--refs``), reading back what was written.

Expected values come from this file: the scene files read with :mod:`tomllib`, closed forms
(E = E_perp cos theta), the Sidak formula, SHA-256 of the scene file, and an in-process Mitsuba
render with the same seed for "the file holds what Mitsuba computed".
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

_MITSUBA = probe_mitsuba()
_LLVM = probe_llvm() if _MITSUBA.version else None
USABLE = usable_variants(_MITSUBA, _LLVM) if _LLVM is not None else []
if not USABLE:
    pytest.skip(f"no usable Mitsuba variant: {_MITSUBA.message}"
                + (f"; {_LLVM.message}" if _LLVM is not None else ""), allow_module_level=True)

pytestmark = pytest.mark.mitsuba

from lightlab.io.exr import read_exr, write_exr  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "reference_scenes"
COMMITTED_REFS = SCENES / "refs"

COMPARE_KEYS = {"scene", "passed", "analytic_only", "notes", "images", "probes", "probe_reference", "timings"}
"""Top-level keys of ``lightlab compare --json`` (SceneValidation.to_dict)."""
IMAGE_KEYS = {"camera", "reference", "reference_spp", "lightlab_s", "mitsuba_s", "passed", "rejected", "total", "tests",
              "allowed", "alpha", "max_z", "rel_l2", "max_rel", "relmse", "spp"}
PROBE_KEYS = {"name", "quantity", "test", "reference", "rel_error", "z", "passed", "method", "ratio"}
MITSUBA_PROBE_KEYS = {"name", "E", "L", "E_var_xyz", "L_var_xyz", "spp", "position", "E_v_lx", "L_v_cd_per_m2"}

PROBE_RTOL = 1e-5
"""Mitsuba's float32 radiancemeter under a directional light (measured 1e-7; JSON carries the
float64 values it printed with repr, so nothing is lost in transit)."""

RENDER_RTOL = 1e-5
"""The file against an in-process render with the same seed and variant: identical samples, but
Dr.Jit may accumulate a pixel's 16 samples in another order (<= 16 float32 roundings, 2e-6)."""


def run_cli(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "lightlab", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def read_toml(name: str) -> dict:
    with open(SCENES / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def scene_hash(path: Path) -> str:
    """SHA-256 over the SHA-256 of the parsed file as canonical JSON without checks and description
    (a scene without mesh files or derived colours)."""
    with open(path, "rb") as f:
        data = {k: v for k, v in tomllib.load(f).items() if k not in ("checks", "description")}
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode("ascii")
    return hashlib.sha256(hashlib.sha256(canonical).digest()).hexdigest()


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


def assert_one_line_error(res: subprocess.CompletedProcess, *fragments: str) -> None:
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("lightlab: error: ")
    assert "Traceback" not in res.stderr + res.stdout
    for f in fragments:
        assert f in lines[0], lines[0]


@pytest.fixture
def refs_copy(tmp_path) -> Path:
    """The committed references of lambert_sphere and cosine_law in a scratch folder."""
    dst = tmp_path / "refs"
    for name in ("lambert_sphere", "cosine_law"):
        shutil.copytree(COMMITTED_REFS / name, dst / name)
    return dst


# -- compare -----------------------------------------------------------------------------------
def test_compare_json_passes_with_the_documented_keys(tmp_path, refs_copy):
    res = run_cli("compare", "lambert_sphere", "--json", "--refs", str(refs_copy), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert set(doc) == COMPARE_KEYS
    assert doc["scene"] == "lambert_sphere" and doc["passed"] is True and doc["analytic_only"] is None
    (image,) = doc["images"]
    assert set(image) == IMAGE_KEYS
    cam = read_toml("lambert_sphere")["camera"]
    n = cam["width"] * cam["height"] * 3
    assert image["camera"] == "camera" and image["reference"] == "cached" and image["passed"] is True
    assert image["total"] == n and image["allowed"] == math.floor(0.0025 * n)
    # Sidak over the pixel-channels of a family of four image tests (per pixel, mean bias, lit mean
    # bias, dispersion) at 0.01: 1 - 0.99^(1 / (4 n)), in the cancellation-free form
    assert image["alpha"] == pytest.approx(-math.expm1(math.log1p(-0.01) / (4 * n)), rel=1e-12)
    assert image["rejected"] <= image["allowed"]
    _, meta = read_exr(refs_copy / "lambert_sphere" / "camera.mean.exr")
    assert image["spp"] == image["reference_spp"] == meta["spp"]
    assert doc["probes"] == [] and doc["probe_reference"] is None
    assert set(doc["timings"]) == {"lightlab_s", "mitsuba_s"}
    assert set(p.name for p in tmp_path.iterdir()) == {"refs"}  # nothing else written


def test_compare_probes_json(tmp_path, refs_copy):
    res = run_cli("compare", "cosine_law", "--json", "--refs", str(refs_copy), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    n = len(read_toml("cosine_law")["probes"])
    assert doc["images"] == [] and len(doc["probes"]) == 2 * n
    assert all(set(p) == PROBE_KEYS and p["passed"] and p["z"] is None for p in doc["probes"])
    assert doc["probe_reference"] == "cached"


def test_compare_text_and_exit_one_on_failure(tmp_path):
    """A reference 1 % darker than lightlab (the tiny scene's own, rescaled, provenance kept):
    compare says FAIL and exits 1."""
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY)
    refs = tmp_path / "refs"
    res = run_cli("reference", str(scene), "--refs", str(refs), "--spp", "256", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    ok = run_cli("compare", str(scene), "--refs", str(refs), cwd=tmp_path)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert ok.stdout.startswith("tiny: PASS") and "reference cached" in ok.stdout
    for kind in ("mean", "xyz", "var"):
        path = refs / "tiny" / f"camera.{kind}.exr"
        rgb, meta = read_exr(path)
        write_exr(path, rgb * (0.99 if kind != "var" else 0.99**2), meta)
    bad = run_cli("compare", str(scene), "--refs", str(refs), cwd=tmp_path)
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert bad.stdout.startswith("tiny: FAIL")
    assert "image [camera] FAIL" in bad.stdout and "Traceback" not in bad.stderr


def test_compare_scene_without_counterpart_says_analytic_only(tmp_path):
    res = run_cli("compare", "fog_linear", "--refs", str(tmp_path / "refs"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "analytic only" in res.stdout and "linear fog" in res.stdout
    res = run_cli("compare", "fog_linear", "--json", "--refs", str(tmp_path / "refs"), cwd=tmp_path)
    doc = json.loads(res.stdout)
    assert "linear fog" in doc["analytic_only"] and doc["images"] == [] and doc["probes"] == []
    assert not (tmp_path / "refs").exists()


# -- render / probe with Mitsuba ---------------------------------------------------------------
def test_render_with_mitsuba_writes_exr_and_png(tmp_path):
    res = run_cli("render", "lambert_sphere", "--renderer", "mitsuba", "--spp", "16", "--out", "x.exr", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert {p.name for p in tmp_path.iterdir()} == {"x.exr", "x.png"}
    rgb, meta = read_exr(tmp_path / "x.exr")
    cam = read_toml("lambert_sphere")["camera"]
    assert rgb.shape == (cam["height"], cam["width"], 3)
    assert png_size(tmp_path / "x.png") == (cam["width"], cam["height"])
    assert meta["lightlab_renderer"] == "mitsuba" and meta["lightlab_spp"] == 16
    assert meta["lightlab_variant"] in USABLE and meta["lightlab_scene"] == "lambert_sphere"
    assert meta["lightlab_scene_hash"] == scene_hash(SCENES / "lambert_sphere.toml")
    assert str(meta["lightlab_seeds"]) == "0"
    # the file holds Mitsuba's render: the same seed in this process gives the same image
    from lightlab.mitsuba_bridge.render import render_image
    from lightlab.mitsuba_bridge.runtime import mitsuba
    from lightlab.scene import load_scene

    mitsuba(meta["lightlab_variant"])
    scene = load_scene("lambert_sphere")
    mine = render_image(scene, scene.cameras[0], 16, seed=0, variant=meta["lightlab_variant"]).mean
    np.testing.assert_allclose(rgb, mine, rtol=RENDER_RTOL, atol=RENDER_RTOL * float(mine.max()))
    assert float(rgb.max()) > 0


def test_probe_with_mitsuba_json(tmp_path):
    res = run_cli("probe", "cosine_law", "--renderer", "mitsuba", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["scene"] == "cosine_law" and doc["renderer"] == "mitsuba" and doc["variant"] in USABLE
    assert doc["scene_hash"] == scene_hash(SCENES / "cosine_law.toml")
    assert doc["units"] == {"E": "W/m^2", "L": "W/(m^2 sr)", "E_v": "lx", "L_v": "cd/m^2"}
    toml = read_toml("cosine_law")
    assert [p["name"] for p in doc["probes"]] == [p["name"] for p in toml["probes"]]
    shapes = {s["name"]: s for s in toml["shapes"]}
    (light,) = toml["lights"]
    for p, spec in zip(doc["probes"], toml["probes"], strict=True):
        assert set(p) == MITSUBA_PROBE_KEYS
        assert p["position"] == pytest.approx(spec["position"], abs=1e-12)
        assert len(p["E"]) == len(p["L"]) == 3 and p["spp"] >= 1
        normal = np.asarray(shapes[spec["shape"]]["normal"], float)
        cos = float(np.dot(normal / np.linalg.norm(normal), -np.asarray(light["direction"], float)))
        E = light["irradiance"] * cos
        np.testing.assert_allclose(p["E"], E, rtol=PROBE_RTOL)
        np.testing.assert_allclose(p["L"], shapes[spec["shape"]]["bsdf"]["kd"] * E / math.pi, rtol=PROBE_RTOL)
        assert p["E_var_xyz"] == [0.0, 0.0, 0.0] and p["L_var_xyz"] == [0.0, 0.0, 0.0]
    assert not list(tmp_path.iterdir())


# -- reference ---------------------------------------------------------------------------------
def test_reference_writes_images_and_probes(tmp_path):
    refs = tmp_path / "r"
    res = run_cli("reference", "lambert_sphere", "cosine_law", "--refs", str(refs), "--spp", "64", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert {str(p.relative_to(refs)) for p in refs.rglob("*") if p.is_file()} == {
        "lambert_sphere/camera.mean.exr", "lambert_sphere/camera.xyz.exr", "lambert_sphere/camera.var.exr",
        "cosine_law/probes.json"}
    assert "camera.mean.exr" in res.stdout and "probes.json" in res.stdout
    cam = read_toml("lambert_sphere")["camera"]
    for kind in ("mean", "xyz", "var"):
        rgb, meta = read_exr(refs / "lambert_sphere" / f"camera.{kind}.exr")
        assert rgb.shape == (cam["height"], cam["width"], 3) and np.all(np.isfinite(rgb))
        assert meta["spp"] == 64 and meta["scene"] == "lambert_sphere"
        assert meta["scene_hash"] == scene_hash(SCENES / "lambert_sphere.toml")
        assert meta["variant"] in USABLE
    var, _ = read_exr(refs / "lambert_sphere" / "camera.var.exr")
    assert float(var.min()) >= 0.0
    doc = json.loads((refs / "cosine_law" / "probes.json").read_text())
    assert doc["provenance"]["scene_hash"] == scene_hash(SCENES / "cosine_law.toml")
    assert len(doc["probes"]) == len(read_toml("cosine_law")["probes"])


def test_reference_of_scene_without_counterpart_says_so(tmp_path):
    res = run_cli("reference", "fog_linear", "--refs", str(tmp_path / "r"), "--spp", "16", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "no Mitsuba reference" in res.stdout and "linear fog" in res.stdout
    assert not (tmp_path / "r" / "fog_linear").exists()


# -- bad input ---------------------------------------------------------------------------------
def test_unknown_variant_is_one_line(tmp_path):
    res = run_cli("compare", "lambert_sphere", "--variant", "bogus_rgb", "--refs", str(tmp_path / "r"), cwd=tmp_path)
    assert_one_line_error(res, "--variant bogus_rgb", "not a Mitsuba variant")
    assert not list(tmp_path.iterdir())


def test_render_with_mitsuba_of_scene_without_counterpart_is_one_line(tmp_path):
    res = run_cli("render", "fog_linear", "--renderer", "mitsuba", "--spp", "4", "--out", "x.exr", cwd=tmp_path)
    assert_one_line_error(res, "fog_linear.toml", "no Mitsuba counterpart", "linear fog")
    assert not list(tmp_path.iterdir())


def test_probe_with_mitsuba_of_scene_without_counterpart_is_one_line(tmp_path):
    res = run_cli("probe", "attenuation", "--renderer", "mitsuba", cwd=tmp_path)
    assert_one_line_error(res, "attenuation.toml", "no Mitsuba counterpart")


TINY = """\
name = "tiny"

[[lights]]
type = "point"
position = [0.3, -0.2, 1.0]
intensity = 2.0

[[shapes]]
name = "floor"
type = "rectangle"
size = [2.0, 2.0]
bsdf = { type = "lambert", kd = 0.5 }

[camera]
origin = [0.0, 0.0, 2.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = 60.0
width = 16
height = 16
spp = 16
"""
