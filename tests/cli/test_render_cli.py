"""
Tests of ``lightlab render``, ``lightlab probe`` and ``lightlab scenes`` as a user runs them:
``python -m lightlab ...`` in a subprocess, in a scratch folder, reading back what it wrote.

Expected values come from this file (closed forms, the scene files read with :mod:`tomllib`, the
file system) or from the in-process renderer for the "the file holds what the renderer computed"
round trip; never from the command's own output.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from lightlab.io.exr import read_exr
from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "reference_scenes"

PROBE_RTOL = 1e-12
"""The JSON carries Python floats printed with repr (shortest round-trip), so E and L come back
bit-exact; 1e-12 is the closed-form tolerance of the probe tests (float64 rounding of E = 2 cos)."""


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "lightlab", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def files_in(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's signature and IHDR chunk (read here, byte by byte)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def read_toml(name: str) -> dict:
    with open(SCENES / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


# -- render ------------------------------------------------------------------------------------
def test_render_writes_exr_and_png_holding_the_renderers_image(tmp_path):
    res = run_cli("render", "lambert_sphere", "--out", "ball.exr", "--spp", "4", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert files_in(tmp_path) == {"ball.exr", "ball.png"}
    assert "ball.exr" in res.stdout

    rgb, meta = read_exr(tmp_path / "ball.exr")
    scene = load_scene("lambert_sphere")
    expected = Renderer(scene).render(spp=4).radiance
    assert rgb.dtype == np.float32 and rgb.shape == (64, 64, 3)
    # float32 storage: exactly the float64 image rounded to nearest float32
    np.testing.assert_array_equal(rgb, expected.astype(np.float32))
    assert float(np.max(rgb)) > 0.0

    assert meta["lightlab_renderer"] == "lightlab"
    assert meta["lightlab_camera"] == "camera"
    assert meta["lightlab_spp"] == 4  # 2 x 2 footprint nodes for --spp 4
    assert isinstance(meta["lightlab_render_seconds"], float) and meta["lightlab_render_seconds"] >= 0
    # the hash identifies the scene file: SHA-256 over the SHA-256 of its bytes (no mesh files)
    # the recipe, written here: SHA-256 of the SHA-256 of the parsed file as canonical JSON without the
    # keys that do not change the render (checks, description)
    data = {k: v for k, v in read_toml("lambert_sphere").items() if k not in ("checks", "description")}
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode("ascii")
    own = hashlib.sha256(hashlib.sha256(canonical).digest()).hexdigest()
    assert meta["lightlab_scene_hash"] == own == scene.content_hash

    assert png_size(tmp_path / "ball.png") == (64, 64)


def test_render_metadata_names_the_scene(tmp_path):
    res = run_cli("render", "lambert_sphere", "--out", "ball.exr", "--spp", "1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert read_exr(tmp_path / "ball.exr")[1]["lightlab_scene"] == read_toml("lambert_sphere")["name"]


def test_render_spp_rounds_up_to_a_square_rule(tmp_path):
    """--spp 5 -> k = ceil(sqrt(5)) = 3: the metadata records the 9 nodes actually used."""
    res = run_cli("render", "lambert_sphere", "--out", "b.exr", "--spp", "5", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    _, meta = read_exr(tmp_path / "b.exr")
    assert meta["lightlab_spp"] == 9


def test_render_default_output_name(tmp_path):
    res = run_cli("render", "lambert_sphere", "--spp", "1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert files_in(tmp_path) == {"lambert_sphere.exr", "lambert_sphere.png"}


def test_render_multi_camera_writes_one_file_per_camera(tmp_path):
    data = read_toml("radiance_invariance")
    names = [c["name"] for c in data["camera"]]
    assert len(names) == 3
    res = run_cli("render", "radiance_invariance", "--out", "ri.exr", "--spp", "1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    stems = [f"ri-{n.replace('=', '')}" for n in names]  # "d=10" -> "ri-d10"
    assert files_in(tmp_path) == {f"{s}.{ext}" for s in stems for ext in ("exr", "png")}
    images = []
    for stem, name, cam in zip(stems, names, data["camera"]):
        rgb, meta = read_exr(tmp_path / f"{stem}.exr")
        assert meta["lightlab_camera"] == name
        assert rgb.shape == (cam["height"], cam["width"], 3)
        images.append(rgb)
    # the scene's promise survives the trip through the files (float32: 6e-8 relative)
    for other in images[1:]:
        np.testing.assert_allclose(other, images[0], rtol=2 ** -22)


def test_render_one_named_camera(tmp_path):
    res = run_cli("render", "radiance_invariance", "--camera", "d=10", "--out", "one.exr", "--spp", "1",
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert files_in(tmp_path) == {"one.exr", "one.png"}
    assert read_exr(tmp_path / "one.exr")[1]["lightlab_camera"] == "d=10"


def test_render_creates_the_folders_of_out(tmp_path):
    res = run_cli("render", "lambert_sphere", "--out", "out/x.exr", "--spp", "1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert files_in(tmp_path) == {"out", "out/x.exr", "out/x.png"}
    res = run_cli("render", "lambert_sphere", "--out", str(tmp_path / "a" / "b" / "y.exr"), "--spp", "1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "a" / "b" / "y.exr").is_file() and (tmp_path / "a" / "b" / "y.png").is_file()


def test_render_refused_before_writing_makes_no_folder(tmp_path):
    """A bad argument is refused before the folder of --out is made."""
    res = run_cli("render", "lambert_sphere", "--out", "out/x.exr", "--camera", "nope", cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1, res.stderr
    assert files_in(tmp_path) == set()


# -- probe -------------------------------------------------------------------------------------
def test_probe_json_document(tmp_path):
    res = run_cli("probe", "cosine_law", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert files_in(tmp_path) == set()  # probe writes nothing
    doc = json.loads(res.stdout)
    assert doc["scene"] == "cosine_law"
    assert doc["renderer"] == "lightlab"
    data = read_toml("cosine_law")
    assert [p["name"] for p in doc["probes"]] == [p["name"] for p in data["probes"]]
    shapes = {s["name"]: s for s in data["shapes"]}
    for got, pr in zip(doc["probes"], data["probes"]):
        assert {"name", "position", "E", "L"} <= set(got)
        assert got["position"] == pytest.approx(pr["position"], abs=0.0)
        assert len(got["E"]) == 3 and len(got["L"]) == 3
        n = np.asarray(shapes[pr["shape"]]["normal"], dtype=float)
        E = 2.0 * n[2] / np.linalg.norm(n)  # directional light straight down, 2 W/m^2
        assert got["E"] == pytest.approx([E] * 3, rel=PROBE_RTOL)
        assert got["L"] == pytest.approx([0.8 / math.pi * E] * 3, rel=PROBE_RTOL)


def test_probe_text_output(tmp_path):
    res = run_cli("probe", "cosine_law", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    for pr in read_toml("cosine_law")["probes"]:
        assert pr["name"] in res.stdout


# -- scenes ------------------------------------------------------------------------------------
def test_scenes_lists_every_reference_scene(tmp_path):
    stems = sorted(p.stem for p in SCENES.glob("*.toml"))
    assert len(stems) >= 13
    res = run_cli("scenes", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    assert sorted(r["file"] for r in rows) == [f"{s}.toml" for s in stems]
    for r in rows:
        data = read_toml(Path(r["file"]).stem)
        assert r["checks"] == data.get("checks", [])
        assert r["description"] == data.get("description", "")
        assert r["cameras"] == len(data["camera"] if isinstance(data.get("camera"), list) else
                                   [data["camera"]] if "camera" in data else [])
        assert r["probes"] == len(data.get("probes", []))
    text = run_cli("scenes", cwd=tmp_path)
    assert text.returncode == 0
    assert len([line for line in text.stdout.splitlines() if line.strip()]) == len(stems)


def test_scenes_lists_every_reference_scene_by_name(tmp_path):
    names = sorted(read_toml(p.stem).get("name", p.stem) for p in SCENES.glob("*.toml"))
    rows = json.loads(run_cli("scenes", "--json", cwd=tmp_path).stdout)
    assert sorted(r["name"] for r in rows) == names
    text = run_cli("scenes", cwd=tmp_path)
    listed = [line.split()[0] for line in text.stdout.splitlines() if line.strip()]
    assert sorted(listed) == names


# -- broken inputs -----------------------------------------------------------------------------
BROKEN = [
    pytest.param(["render", "lambert_sphere", "--out", "bad.toml/x.exr"], "bad.toml is not a folder",
                 id="out-below-a-file"),
    pytest.param(["render", "lambert_sphere", "--out", "x.png"], ".exr", id="out-not-exr"),
    pytest.param(["render", "lambert_sphere", "--spp", "0"], "positive integer", id="spp-zero"),
    pytest.param(["render", "lambert_sphere", "--spp", "many"], "positive integer", id="spp-text"),
    pytest.param(["render", "no_such_scene"], "no such scene", id="unknown-scene"),
    pytest.param(["probe", "no_such_scene", "--json"], "no such scene", id="probe-unknown-scene"),
    pytest.param(["render", "cosine_law"], "no [camera]", id="no-camera"),
    pytest.param(["render", "radiance_invariance", "--camera", "d=2"], "no such camera", id="unknown-camera"),
    pytest.param(["probe", "lambert_sphere"], "no [[probes]]", id="no-probes"),
    pytest.param(["render", "bad.toml"], "malformed TOML", id="malformed-toml"),
    pytest.param(["render"], "", id="no-scene-argument"),
]


@pytest.mark.parametrize("args, says", BROKEN)
def test_broken_input_exits_2_with_one_line_and_writes_nothing(tmp_path, args, says):
    (tmp_path / "bad.toml").write_text('name = "bad"\n[camera\n')
    before = files_in(tmp_path)
    res = run_cli(*args, cwd=tmp_path)
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("lightlab: error: ")
    assert "Traceback" not in res.stderr
    assert says in lines[0]
    assert res.stdout == ""
    assert files_in(tmp_path) == before  # nothing written, not even a partial file


BIG_SCENE = """\
name = "big"
[[lights]]
type = "point"
position = [0.0, 0.0, 1.0]
intensity = 1e300
[[shapes]]
name = "floor"
type = "rectangle"
size = [2.0, 2.0]
bsdf = { type = "lambert", kd = 0.5 }
[camera]
origin = [0.0, -2.0, 2.0]
target = [0.0, 0.0, 0.0]
width = 8
height = 8
spp = 1
"""


@pytest.mark.parametrize("dtype", [None, "float32"])
def test_radiance_beyond_float32_is_capped_in_the_exr_and_said(tmp_path, dtype):
    """A 1e300 W/sr light: L ~ 1e299 W/(m^2 sr) exceeds float32's 3.4e38 (the EXR's and, with --dtype
    float32, the computation's). The EXR holds 3.4e38 there, never inf or NaN; one warning line says so;
    no numpy RuntimeWarning leaks out."""
    (tmp_path / "big.toml").write_text(BIG_SCENE)
    args = ["render", "big.toml", "--out", "big.exr"] + (["--dtype", dtype] if dtype else [])
    r = run_cli(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    # the warning lines (progress lines, "lightlab: <phase>: n/N done", go to stderr too when it is not a terminal)
    warnings = [ln for ln in r.stderr.splitlines() if ln.strip() and " done, " not in ln]
    assert len(warnings) == 1 and warnings[0].startswith("lightlab: warning:"), r.stderr
    assert "RuntimeWarning" not in r.stderr
    rgb, _ = read_exr(tmp_path / "big.exr")
    assert np.all(np.isfinite(rgb))
    assert float(np.max(rgb)) == float(np.finfo(np.float32).max)
