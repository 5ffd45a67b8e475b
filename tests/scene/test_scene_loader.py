"""Tests of lightlab.scene.loader: broken scene files fail with one line, valid ones load.

The broken scenes live in ``tests/scenes/broken/``, one defect per file (its first line says which).
For each, :func:`load_scene` must raise :class:`LightlabError` with a single line
``FILE: key.path: problem``, and ``python -m lightlab probe FILE`` / ``render FILE --out tmp/x.exr``
must exit with status 2, print exactly that line (prefixed ``lightlab: error:``) on stderr, no
traceback, and write nothing.
"""

from __future__ import annotations

import math
import os
import re
import runpy
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import lightlab

from lightlab.physics.brdfs import Beckmann, Lambert, Phong
from lightlab.errors import EXIT_BAD_INPUT, LightlabError
from lightlab.physics.lights import AmbientLight, DirectionalLight, MitsubaProfile, PointLight, SpotLight
from lightlab.scene import load_scene, reference_scene_paths
from lightlab.scene.checks import CHECKS
from lightlab.scene.loader import REFERENCE_SCENES_DIR
from lightlab.scene.schema import AreaLight, Disk, Mesh, Rectangle

ROOT = Path(__file__).resolve().parents[2]
BROKEN = Path(__file__).resolve().parents[1] / "scenes" / "broken"

RTOL = 1e-15
"""Normalising a vector or summing three numbers: one or two roundings of float64."""

# file stem -> (key path the message must name, or None where there is none; text of the problem)
CASES: dict[str, tuple[str | None, str]] = {
    "malformed_toml": (None, "malformed TOML"),
    "unknown_top_level_key": ("colour_space", "unknown key"),
    "unknown_light_key": ("lights[0].radius", "unknown key"),
    "wrong_type": ("lights[0].intensity", "must be a number, got string 'bright'"),
    "negative_intensity": ("lights[0].intensity", "must be >= 0, got -1"),
    "nan_value": ("lights[0].intensity", "must be a number, got nan"),
    "inf_value": ("lights[0].position[2]", "must be finite, got inf"),
    "zero_direction": ("lights[0].direction", "must be a non-zero direction"),
    "wrong_length_vector": ("lights[0].position", "must be a list of 3 numbers, got 2 values"),
    "negative_exponent": ("shapes[0].bsdf.exponent", "must be >= 0, got -2"),
    "unknown_brdf": ("shapes[0].bsdf.type", "unknown value 'cook-torrance' (allowed: lambert, phong"),
    "unknown_brdf_parameter": ("shapes[0].bsdf.exponent", "unknown key"),
    "alpha_zero": ("shapes[0].bsdf.alpha", "must be > 0, got 0"),
    "unknown_check": ("checks", "unknown check 'brightness' (allowed: inverse_square"),
    "check_needs_probes": ("checks", "check 'inverse_square' needs [[probes]]"),
    "area_light_missing_shape": ("lights[0].shape", "no shape named 'lamp' (shapes: floor)"),
    "duplicate_shape_names": ("shapes[1].name", "duplicate shape name 'floor'"),
    "probe_off_surface": ("probes[0].position", "lies on no rectangle, disk or sphere"),
    "probe_back_side": ("probes[0].view", "must point to the lit (front) side of shape 'floor'"),
    "fog_end_before_start": ("fog.end", "must be greater than start (5), got 1"),
    "missing_mesh_file": ("shapes[0].file", "no_such_mesh.obj"),
    "camera_up_parallel": ("camera.up", "must not be parallel to the viewing direction"),
    "width_zero": ("camera.width", "must be between 1 and 4096, got 0"),
    "huge_resolution": ("camera.width", "must be between 1 and 4096, got 100000"),
    "missing_required_key": ("lights[0].position", "is required"),
}

VALID = """\
name = "valid_control"
checks = ["inverse_square"]

[[lights]]
type = "point"
position = [0.0, 0.0, 2.0]
intensity = 1.0

[[shapes]]
name = "floor"
type = "rectangle"
size = [4.0, 4.0]

[[probes]]
name = "centre"
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]

[camera]
origin = [0.0, -4.0, 2.0]
target = [0.0, 0.0, 0.0]
width = 4
height = 3
spp = 1
"""
"""A scene in the style of the broken ones, without a defect (the positive control of the CLI runs)."""


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def load_text(tmp_path: Path, text: str, name: str = "scene.toml"):
    return load_scene(write(tmp_path / name, text))


def error_of(path: Path) -> str:
    with pytest.raises(LightlabError) as info:
        load_scene(path)
    return str(info.value)


# -- broken scenes: load_scene ------------------------------------------------------------------

def test_every_fixture_is_a_case_and_says_what_is_wrong():
    files = {p.stem: p for p in BROKEN.glob("*.toml")}
    assert set(files) == set(CASES)
    for p in files.values():
        assert p.read_text(encoding="utf-8").startswith("# BROKEN: "), p


@pytest.mark.parametrize("case", sorted(CASES))
def test_broken_scene_raises_one_line_naming_file_key_and_problem(case):
    path = BROKEN / f"{case}.toml"
    key, problem = CASES[case]
    msg = error_of(path)
    assert "\n" not in msg and "\r" not in msg, msg
    prefix = f"{path}: " if key is None else f"{path}: {key}: "
    assert msg.startswith(prefix), msg
    assert problem in msg, msg


def test_malformed_toml_names_the_line():
    assert "line 7" in error_of(BROKEN / "malformed_toml.toml")


def test_unknown_key_message_lists_the_allowed_keys():
    msg = error_of(BROKEN / "unknown_light_key.toml")
    assert re.search(r"\(allowed here: [^)]*\bintensity\b[^)]*\bposition\b", msg), msg


def test_relative_path_is_reported_as_given(monkeypatch):
    monkeypatch.chdir(BROKEN)
    msg = error_of(Path("negative_intensity.toml"))
    assert msg.startswith("negative_intensity.toml: lights[0].intensity: "), msg


def test_missing_scene_file_lists_the_reference_scenes(tmp_path):
    msg = error_of(tmp_path / "nope.toml")
    assert msg.startswith(f"{tmp_path / 'nope.toml'}: no such scene file (reference scenes: ")
    assert "inverse_square" in msg and "\n" not in msg


# -- broken scenes: the CLI --------------------------------------------------------------------

COMMANDS = {
    "probe": lambda scene: ["probe", str(scene)],
    "render": lambda scene: ["render", str(scene), "--out", "tmp/x.exr"],
}

SUBPROCESS_CASES = ("malformed_toml", "nan_value", "missing_mesh_file")
"""Cases also run as a real ``python -m lightlab`` process (each start costs ~0.2 s of imports;
every case runs the same ``__main__`` in-process below)."""


def _written(workdir: Path) -> list[Path]:
    return sorted(p.relative_to(workdir) for p in workdir.rglob("*") if p != workdir / "tmp")


def _run_module(args: list[str], workdir: Path, monkeypatch, capsys) -> tuple[int, str, str, list[Path]]:
    """``python -m lightlab ARGS`` in this process: the same ``lightlab/__main__.py``, without the start-up."""
    (workdir / "tmp").mkdir(parents=True)
    monkeypatch.chdir(workdir)
    monkeypatch.setattr(sys, "argv", ["lightlab", *args])
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        # run_path, not run_module: lightlab's pytest plugin (entry point pytest11) makes pytest mark the
        # lightlab package for assertion rewriting, and the rewriting loader has no get_code for runpy
        runpy.run_path(str(Path(lightlab.__file__).with_name("__main__.py")), run_name="__main__")
    out, err = capsys.readouterr()
    return info.value.code, out, err, _written(workdir)


def _run_process(args: list[str], workdir: Path) -> tuple[int, str, str, list[Path]]:
    (workdir / "tmp").mkdir(parents=True)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "lightlab", *args], cwd=workdir, env=env,
                          capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stdout, proc.stderr, _written(workdir)


def _check_cli_failure(result, case: str) -> None:
    rc, out, err, written = result
    expected = error_of(BROKEN / f"{case}.toml")
    assert rc == EXIT_BAD_INPUT == 2, err
    assert "Traceback" not in err
    assert err.splitlines() == [f"lightlab: error: {expected}"]
    assert out == ""
    assert written == []


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("case", sorted(CASES))
def test_cli_exits_2_with_one_stderr_line_and_writes_nothing(tmp_path, monkeypatch, capsys, case, command):
    _check_cli_failure(_run_module(COMMANDS[command](BROKEN / f"{case}.toml"), tmp_path, monkeypatch, capsys), case)


@pytest.fixture(scope="module")
def process_runs(tmp_path_factory):
    """The real-process runs, started concurrently."""
    control = write(tmp_path_factory.mktemp("control") / "valid_control.toml", VALID)
    jobs = {(case, cmd): make(BROKEN / f"{case}.toml") for case in SUBPROCESS_CASES for cmd, make in COMMANDS.items()}
    jobs.update({("valid_control", cmd): make(control) for cmd, make in COMMANDS.items()})
    base = tmp_path_factory.mktemp("cli")
    with ThreadPoolExecutor(max_workers=len(jobs)) as pool:
        futures = {job: pool.submit(_run_process, args, base / f"{job[0]}-{job[1]}") for job, args in jobs.items()}
        return {job: f.result() for job, f in futures.items()}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("case", SUBPROCESS_CASES)
def test_cli_process_exits_2_with_one_stderr_line_and_writes_nothing(process_runs, case, command):
    _check_cli_failure(process_runs[case, command], case)


def test_cli_process_positive_control(process_runs):
    rc, out, err, written = process_runs["valid_control", "probe"]
    assert (rc, written) == (0, []), err
    assert "centre" in out
    rc, out, err, written = process_runs["valid_control", "render"]
    assert rc == 0, err
    assert Path("tmp/x.exr") in written  # the folder the broken runs leave empty is where output goes


# -- valid scenes --------------------------------------------------------------------------------

@pytest.mark.parametrize("path", reference_scene_paths(), ids=lambda p: p.stem)
def test_reference_scene_loads(path):
    scene = load_scene(path)
    assert scene.name == path.stem
    assert scene.checks and set(scene.checks) <= set(CHECKS)
    assert scene.path == path.resolve()
    assert re.fullmatch(r"[0-9a-f]{64}", scene.content_hash)
    assert scene.lights


def test_reference_scene_by_name():
    by_name = load_scene("inverse_square")
    by_path = load_scene(REFERENCE_SCENES_DIR / "inverse_square.toml")
    assert by_name.path == by_path.path == (REFERENCE_SCENES_DIR / "inverse_square.toml").resolve()
    assert by_name.content_hash == by_path.content_hash
    assert by_name.checks == ("inverse_square", "cosine_law", "probes")


def test_readme_documents_every_reference_scene_and_check():
    readme = (REFERENCE_SCENES_DIR / "README.md").read_text(encoding="utf-8")
    for path in reference_scene_paths():
        assert f"`{path.stem}`" in readme, path.stem
    for name in CHECKS:
        assert f"`{name}`" in readme, name


def test_readme_minimal_example_loads_and_gives_the_stated_numbers(tmp_path):
    from lightlab.render.renderer import Renderer

    readme = (REFERENCE_SCENES_DIR / "README.md").read_text(encoding="utf-8")
    example = re.search(r"```toml\n(.*?)```", readme, re.S).group(1)
    scene = load_text(tmp_path, example, "minimal.toml")
    (result,) = Renderer(scene).probes()
    assert _close(result.E, (0.25,) * 3)  # I / d^2
    assert _close(result.L, (0.5 * 0.25 / math.pi,) * 3)  # kd E / pi
    assert "0.25 W/m^2" in readme and f"{0.5 * 0.25 / math.pi:.3g} W/(m^2 sr)" in readme


def test_defaults(tmp_path):
    scene = load_text(tmp_path, """
[[lights]]
type = "point"
position = [0.0, 0.0, 2.0]
intensity = 1.0

[[lights]]
type = "spot"
position = [1.0, 0.0, 2.0]
target = [1.0, 0.0, 0.0]
intensity = 2.0

[[lights]]
type = "spot"
position = [1.0, 0.0, 2.0]
target = [1.0, 0.0, 0.0]
intensity = 2.0
cutoff_angle = 30.0

[[lights]]
type = "area"
shape = "lamp"
radiance = 1.0

[[shapes]]
type = "rectangle"

[[shapes]]
name = "lamp"
type = "disk"
center = [0.0, 0.0, 3.0]
normal = [0.0, 0.0, -1.0]

[[shapes]]
name = "bare"
type = "sphere"
center = [0.0, 0.0, 9.0]
bsdf = { type = "lambert" }

[[shapes]]
name = "shiny"
type = "sphere"
center = [5.0, 0.0, 9.0]
bsdf = { type = "phong" }

[[shapes]]
name = "rough"
type = "sphere"
center = [9.0, 0.0, 9.0]
bsdf = { type = "beckmann" }

[[shapes]]
name = "ball"
type = "mesh"
generator = "uv_sphere"
center = [0.0, 9.0, 0.0]

[camera]
origin = [0.0, -4.0, 2.0]
target = [0.0, 0.0, 0.0]

[[probes]]
position = [0.1, 0.2, 0.0]
view = [0.0, 0.0, 1.0]
""")
    assert (scene.name, scene.description, scene.checks) == ("scene", "", ())
    assert (scene.shadows, scene.clamp, scene.fog) == (True, None, None)

    (cam,) = scene.cameras
    assert (cam.up, cam.fov, cam.width, cam.height, cam.spp, cam.name) == ((0.0, 0.0, 1.0), 40.0, 64, 64, 16, "camera")

    point, spot, spot30, area = scene.lights
    assert isinstance(point, PointLight) and point.attenuation is None
    assert isinstance(spot, SpotLight) and spot.profile == MitsubaProfile(20.0, 15.0)
    assert spot30.profile.cutoff_angle == 30.0 and spot30.profile.beam_width == 0.75 * 30.0
    assert area == AreaLight("lamp", (1.0, 1.0, 1.0), 16)

    floor = scene.shapes[0]
    assert isinstance(floor, Rectangle) and floor.name == "rectangle0"
    assert (floor.centre, floor.normal, floor.size) == ((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 1.0))
    assert floor.bsdf == Lambert(kd=0.5)
    assert floor.bsdf.kd == (0.5, 0.5, 0.5) and floor.bsdf.ks == (0.0, 0.0, 0.0)
    assert isinstance(scene.shape("lamp"), Disk) and scene.shape("lamp").radius == 1.0
    # an explicit bsdf table takes the BRDF's own defaults, not the 0.5 of a missing table
    assert scene.shape("bare").bsdf == Lambert(kd=1.0)
    assert scene.shape("shiny").bsdf == Phong(kd=0.0, ks=1.0, exponent=32.0)
    assert scene.shape("rough").bsdf == Beckmann(kd=0.0, ks=1.0, alpha=0.1)
    ball = scene.shape("ball")
    assert isinstance(ball, Mesh) and ball.shading == "phong"
    assert len(ball.mesh.faces) == 2 * 32 * (16 - 1) and ball.mesh.vertex_normals is not None

    (probe,) = scene.probes
    assert (probe.name, probe.shape, probe.normal) == ("probe0", "rectangle0", (0.0, 0.0, 1.0))


def test_camera_array_default_names(tmp_path):
    scene = load_text(tmp_path, VALID.replace("[camera]", "[[camera]]") + """
[[camera]]
name = "side"
origin = [4.0, 0.0, 1.0]
target = [0.0, 0.0, 0.0]
""")
    assert [c.name for c in scene.cameras] == ["camera0", "side"]


def _close(a, b) -> bool:
    return all(math.isclose(x, y, rel_tol=RTOL, abs_tol=RTOL) for x, y in zip(a, b, strict=True))


def test_vectors_are_normalised(tmp_path):
    scene = load_text(tmp_path, """
[[lights]]
type = "directional"
direction = [0.0, 0.0, -2.0]
irradiance = 1.0

[[lights]]
type = "spot"
position = [0.0, 0.0, 4.0]
target = [0.0, 0.0, 1.0]
intensity = 1.0

[[shapes]]
name = "floor"
type = "rectangle"
normal = [0.0, 0.0, 5.0]
tangent = [2.0, 0.0, 1.0]

[[shapes]]
name = "wall"
type = "disk"
center = [10.0, 0.0, 0.0]
normal = [3.0, 4.0, 0.0]

[camera]
origin = [0.0, -4.0, 2.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 3.0]

[[probes]]
position = [0.0, 0.0, 0.0]
view = [0.0, 3.0, 4.0]
""")
    sun, spot = scene.lights
    assert isinstance(sun, DirectionalLight) and _close(sun.direction, (0.0, 0.0, -1.0))
    assert _close(spot.direction, (0.0, 0.0, -1.0))
    assert spot.position == (0.0, 0.0, 4.0) and spot.target == (0.0, 0.0, 1.0)  # points are not scaled
    floor, wall = scene.shapes
    assert _close(floor.normal, (0.0, 0.0, 1.0))
    assert _close(floor.tangent, (1.0, 0.0, 0.0))  # made orthogonal to the normal, then unit
    assert _close(wall.normal, (0.6, 0.8, 0.0))
    (cam,) = scene.cameras
    assert _close(cam.up, (0.0, 0.0, 1.0)) and cam.origin == (0.0, -4.0, 2.0)
    assert _close(scene.probes[0].view, (0.0, 0.6, 0.8))


def test_several_ambient_lights_are_summed(tmp_path):
    scene = load_text(tmp_path, """
[[lights]]
type = "ambient"
irradiance = 0.1

[[lights]]
type = "point"
position = [0.0, 0.0, 2.0]
intensity = 1.0

[[lights]]
type = "ambient"
irradiance = [0.2, 0.3, 0.4]

[[lights]]
type = "ambient"
irradiance = 0.5
""")
    ambients = [light for light in scene.lights if isinstance(light, AmbientLight)]
    assert len(ambients) == 1 and scene.ambient is ambients[0]
    assert _close(scene.ambient.irradiance, (0.8, 0.9, 1.0))
    assert [type(light) for light in scene.lights] == [PointLight, AmbientLight]


def test_content_hash_follows_the_scene_file(tmp_path):
    path = write(tmp_path / "s.toml", VALID)
    h1 = load_scene(path).content_hash
    assert load_scene(path).content_hash == h1
    write(path, VALID.replace("intensity = 1.0", "intensity = 2.0"))
    assert load_scene(path).content_hash != h1


TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def test_content_hash_follows_a_referenced_mesh_file(tmp_path, monkeypatch):
    (tmp_path / "meshes").mkdir()
    obj = write(tmp_path / "meshes" / "tri.obj", TRIANGLE_OBJ)
    path = write(tmp_path / "s.toml", """
[[lights]]
type = "point"
position = [0.0, 0.0, 2.0]
intensity = 1.0

[[shapes]]
name = "tri"
type = "mesh"
file = "meshes/tri.obj"
shading = "flat"
""")
    monkeypatch.chdir(tmp_path / "meshes")  # the mesh path is relative to the scene file, not the cwd
    scene = load_scene(path)
    mesh = scene.shape("tri")
    assert (mesh.shading, mesh.source, len(mesh.mesh.faces)) == ("flat", "meshes/tri.obj", 1)
    h1 = scene.content_hash
    write(obj, TRIANGLE_OBJ.replace("v 0 1 0", "v 0 2 0"))
    h2 = load_scene(path).content_hash
    assert h2 != h1
    write(obj, TRIANGLE_OBJ)
    assert load_scene(path).content_hash == h1


# -- regressions of loader bugs found by these tests ----------------------------------------------

@pytest.mark.parametrize("text, allowed", [
    ("fogg = 1\n" + VALID, "fog"),
    (VALID.replace("intensity = 1.0", "intensity = 1.0\nradius = 0.1"), "attenuation"),
    (VALID.replace('size = [4.0, 4.0]', 'bsdf = { type = "lambert", exponent = 3 }'), "ks"),
    (VALID.replace('size = [4.0, 4.0]', 'bsdf = { type = "beckmann", exponent = 3 }'), "alpha"),
], ids=["top-level-fog", "point-attenuation", "lambert-ks", "beckmann-alpha"])
def test_unknown_key_message_lists_every_allowed_key(tmp_path, text, allowed):
    msg = error_of(write(tmp_path / "s.toml", text))
    listed = re.search(r"\(allowed here: ([^)]*)\)", msg).group(1).split(", ")
    assert allowed in listed, msg


def test_duplicate_camera_names_are_rejected(tmp_path):
    text = VALID.replace("[camera]", "[[camera]]") + """
[[camera]]
name = "camera0"
origin = [4.0, 0.0, 1.0]
target = [0.0, 0.0, 0.0]
"""
    msg = error_of(write(tmp_path / "s.toml", text))
    assert ": camera[1].name: " in msg


@pytest.mark.parametrize("scale", [1e200, 1e-200])
def test_direction_of_extreme_magnitude_is_normalised(tmp_path, scale):
    text = VALID.replace("[[lights]]", f"[[lights]]\ntype = \"directional\"\ndirection = [0.0, 0.0, {-scale!r}]\n"
                         "irradiance = 1.0\n\n[[lights]]", 1)
    sun = load_scene(write(tmp_path / "s.toml", text)).lights[0]
    assert sun.direction == (0.0, 0.0, -1.0)


def test_open_range_message_excludes_its_bound(tmp_path):
    msg = error_of(write(tmp_path / "s.toml", VALID.replace("spp = 1", "spp = 1\nfov = 0")))
    assert msg.startswith(f"{tmp_path / 's.toml'}: camera.fov: ")
    assert "[0, 179]" not in msg, msg
