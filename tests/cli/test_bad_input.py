"""Bad input everywhere input enters lightlab, through the real CLI.

Each case runs ``lightlab.cli.main`` in-process (the function ``python -m lightlab`` calls; a few
cases also run as a real subprocess) and must give: exit status 2, exactly one line on stderr
starting with ``lightlab: error:``, no traceback, nothing on stdout, and no new file in the
folder the command would have written to.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lightlab.cli import main
from lightlab.scene.loader import REFERENCE_SCENES_DIR

OBJ_TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
MESH_SCENE = """
[[lights]]
type = "point"
position = [0.0, 0.0, 3.0]
intensity = 1.0

[[shapes]]
type = "mesh"
file = "{file}"

[camera]
origin = [0.0, -4.0, 2.0]
target = [0.0, 0.0, 0.0]
width = 4
height = 4
"""

BRDFS_PY = '''
import math, time
import numpy as np

class Raises:
    def eval(self, wi, wo):
        raise ValueError("refusing to evaluate")

class NaNs:
    def eval(self, wi, wo):
        return np.full(wi.shape[0], np.nan)

class WrongShape:
    def eval(self, wi, wo):
        return np.zeros((wi.shape[0], 2))

class Slow:
    def eval(self, wi, wo):
        time.sleep(1e-3 * wi.shape[0])  # ~4000 s for an analysis: refused by the load-time probe
        return np.full(wi.shape[0], 0.1)
'''


def files_under(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")} if folder.exists() else set()


def run_cli(argv: list[str], capsys, cwd: Path):
    old = os.getcwd()
    os.chdir(cwd)
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's --help/--version only
        status = exc.code
    finally:
        os.chdir(old)
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line_error(status, out: str, err: str, *fragments: str) -> None:
    assert status == 2, (status, out, err)
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, f"stderr is not one line: {err!r}"
    assert lines[0].startswith("lightlab: error: "), lines[0]
    assert out == "", f"stdout was written: {out[:300]!r}"
    for f in fragments:
        assert f in lines[0], (f, lines[0])


# -- the table ----------------------------------------------------------------------------------
# Each entry: id -> (setup(tmp) -> argv, fragments expected in the message). ``tmp / "out"`` is
# the output folder that must stay unchanged.

def _scene(tmp: Path, text: str, name: str = "s.toml") -> str:
    (tmp / name).write_text(text)
    return str(tmp / name)


def _mesh_scene(tmp: Path, obj: str) -> str:
    (tmp / "m.obj").write_text(obj)
    return _scene(tmp, MESH_SCENE.format(file="m.obj"))


def _brdf(tmp: Path, cls: str) -> str:
    (tmp / "mybrdfs.py").write_text(BRDFS_PY)
    return f"{tmp / 'mybrdfs.py'}:{cls}"


def _other_store(tmp: Path) -> list[str]:
    """A --resume folder made by another sweep (another grid), and a sweep that names it."""
    from lightlab.execution import UnitStore

    UnitStore(tmp / "store", {"command": "sweep", "brdf": "lambert", "grid": ["kd=0.1,0.2"], "param": [],
                              "angles": None})
    return ["sweep", "lambert", "--grid", "kd=0.3", "--resume", str(tmp / "store")]


def _results(tmp: Path, doc) -> str:
    p = tmp / "results.json"
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return str(p)


def _good_results() -> dict:
    """A minimal valid version-2 results document (``validate_document`` accepts it; the same shape
    as tests/results/test_results_schema.py's ``minimal``, without scenes)."""
    from lightlab.results import summarise

    doc = {
        "version": 2, "created": "2024-01-01T00:00:00+00:00",
        "environment": {"lightlab": "0.1.0", "python": "3.11", "platform": "x", "cpu": "x", "cpu_count": 2,
                        "packages": {"numpy": "2.0"}, "mitsuba": {}, "llvm": {}, "usable_variants": [],
                        "preferred_variant": None, "ok": False, "fix": "install", "warnings": []},
        "options": {"quick": True, "refresh": False, "variant": None, "scenes": [], "left_out": []},
        "summary": {}, "scenes": [], "energy": [],
        "stability": {"cases": [], "summary": {"cases": 0, "ok": 0, "failed": 0, "data": 0, "groups": {},
                                               "findings": [], "mitsuba": "skipped", "seconds": 0.0}},
        "colour": {"observer": "CIE 1931 2 degree", "white_point_xy": [0.3127, 0.329], "K_m": 683.0, "K_D65": 184.4,
                   "checks": [], "items": [], "photometry": [], "quantities": []},
        "phases": {"scenes_s": 0.0, "energy_s": 0.0, "stability_s": 0.0, "colour_s": 0.0, "error_vs_time_s": 0.0,
                   "total_s": 0.0},
    }
    doc["summary"] = summarise(doc["scenes"], doc["colour"]["checks"])
    return doc


GOOD_RESULTS = _good_results()

BAD_CHECK_SCENE = {"name": "a", "description": "", "declared_checks": [], "checks": [{}], "images": [], "probes": [],
                   "notes": [], "analytic_only": None,
                   "timings": {"lightlab_s": None, "mitsuba_s": None, "wall_s": 0.0, "validation_s": None}}
"""A valid scene but for its one check record (empty)."""

CASES = {
    # CLI arguments
    "unknown-command": (lambda t: ["frobnicate"], ("invalid choice",)),
    "spp-zero": (lambda t: ["render", "lambert_sphere", "--spp", "0", "--out", str(t / "out" / "x.exr")], ("--spp",)),
    "spp-text": (lambda t: ["render", "lambert_sphere", "--spp", "many", "--out", str(t / "out" / "x.exr")], ("--spp",)),
    "angles-text": (lambda t: ["energy", "lambert", "--angles", "0,thirty"], ("--angles",)),
    "angles-90": (lambda t: ["energy", "lambert", "--angles", "0,90"], ("--angles",)),
    "angles-nan": (lambda t: ["energy", "lambert", "--angles", "nan"], ("--angles",)),
    "angles-empty": (lambda t: ["energy", "lambert", "--angles", ""], ("--angles",)),
    "param-no-equals": (lambda t: ["energy", "phong", "--param", "exponent"], ("--param",)),
    "param-unknown": (lambda t: ["energy", "lambert", "--param", "exponent=3"], ("exponent",)),
    "param-negative": (lambda t: ["energy", "phong", "--param", "exponent=-1"], ()),
    "unknown-brdf": (lambda t: ["energy", "cook-torrance"], ()),
    # lightlab sweep and the options of where the work runs (the sweep writes into t / "out" / "s")
    "sweep-log-zero": (lambda t: ["sweep", "phong", "--grid", "exponent=0:10:log:3", "--out", str(t / "out" / "s")],
                       ("--grid exponent=0:10:log:3", "start > 0")),
    "sweep-grid-no-equals": (lambda t: ["sweep", "phong", "--grid", "exponent", "--out", str(t / "out" / "s")],
                             ("--grid exponent",)),
    "sweep-grid-bad-count": (lambda t: ["sweep", "phong", "--grid", "exponent=1:10:log:many", "--out",
                                        str(t / "out" / "s")], ("N must be a positive whole number",)),
    "sweep-grid-unknown-param": (lambda t: ["sweep", "lambert", "--grid", "exponent=1,2", "--out", str(t / "out" / "s")],
                                 ("unknown parameter 'exponent'",)),
    "sweep-grid-and-param": (lambda t: ["sweep", "phong", "--grid", "exponent=1,2", "--param", "exponent=3", "--out",
                                        str(t / "out" / "s")], ("--param exponent", "--grid")),
    "sweep-two-axes-one-name": (lambda t: ["sweep", "phong", "--grid", "exponent=1,2", "--grid", "exponent=3,4",
                                           "--out", str(t / "out" / "s")], ("two axes",)),
    "workers-and-scheduler": (lambda t: ["sweep", "lambert", "--grid", "kd=0.1", "--workers", "2", "--scheduler",
                                         "local:2", "--out", str(t / "out" / "s")], ("--workers and --scheduler",)),
    "workers-zero": (lambda t: ["sweep", "lambert", "--grid", "kd=0.1", "--workers", "0", "--out", str(t / "out" / "s")],
                     ("--workers",)),
    "scheduler-local-zero": (lambda t: ["sweep", "lambert", "--grid", "kd=0.1", "--scheduler", "local:0", "--out",
                                        str(t / "out" / "s")], ("local:N",)),
    "resume-another-run": (lambda t: _other_store(t) + ["--out", str(t / "out" / "s")], ("holds the units of another run",)),
    "unknown-variant": (lambda t: ["render", "lambert_sphere", "--renderer", "mitsuba", "--variant", "cuda_bogus_rgb",
                                   "--out", str(t / "out" / "x.exr")], ("cuda_bogus_rgb",)),
    # render creates the missing folders of --out (tests/cli/test_render_cli.py); a file in the way is refused
    "render-out-below-a-file": (lambda t: (t / "a-file").write_text("x") and
                                ["render", "lambert_sphere", "--out", str(t / "a-file" / "no" / "x.exr")],
                                ("a-file is not a folder",)),
    "render-out-not-exr": (lambda t: ["render", "lambert_sphere", "--out", str(t / "out" / "x.png")], (".exr",)),
    "report-out-missing-folder": (lambda t: ["report", "--from", _results(t, GOOD_RESULTS),
                                             "--out", str(t / "out" / "no" / "latest")], ("does not exist",)),
    "compare-out-missing-folder": (lambda t: ["compare", "lambert_sphere", "--out", str(t / "out" / "no" / "cmp")],
                                   ("does not exist",)),
    "unknown-camera": (lambda t: ["render", "lambert_sphere", "--camera", "nope", "--out", str(t / "out" / "x.exr")],
                       ("--camera",)),
    # scene files
    "scene-missing": (lambda t: ["probe", str(t / "nope.toml")], ("no such scene file",)),
    "scene-malformed-toml": (lambda t: ["probe", _scene(t, "name = \n[[lights]\n")], ("malformed TOML",)),
    "scene-not-utf8": (lambda t: (t / "s.toml").write_bytes(b"name = 'caf\xe9'\n") and ["probe", str(t / "s.toml")],
                       ("UTF-8",)),
    "scene-huge-array": (lambda t: ["render", _scene(t, "[camera]\norigin = [" + ", ".join(["1.0"] * 100_000) + "]\n"
                                                  "target = [0.0, 0.0, 0.0]\n"), "--out", str(t / "out" / "x.exr")],
                         ("camera.origin",)),
    "scene-folder": (lambda t: ["probe", str(t / "out")], ("folder",)),
    "mesh-file-missing": (lambda t: ["render", _scene(t, MESH_SCENE.format(file="gone.obj")),
                                     "--out", str(t / "out" / "x.exr")], ("shapes[0].file",)),
    "mesh-nan-vertex": (lambda t: ["render", _mesh_scene(t, "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"),
                                   "--out", str(t / "out" / "x.exr")], ("shapes[0].file", "not finite")),
    "mesh-degenerate-face": (lambda t: ["render", _mesh_scene(t, "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"),
                                        "--out", str(t / "out" / "x.exr")], ("shapes[0].file", "degenerate")),
    "mesh-bad-index": (lambda t: ["render", _mesh_scene(t, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
                                  "--out", str(t / "out" / "x.exr")], ("shapes[0].file",)),
    "mesh-garbage": (lambda t: ["render", _mesh_scene(t, "\x00\x01 garbage \xff\n"), "--out", str(t / "out" / "x.exr")],
                     ("shapes[0].file",)),
    # user BRDF files
    "brdf-raises": (lambda t: ["energy", _brdf(t, "Raises"), "--html", str(t / "out" / "e.html")], ("refusing",)),
    "brdf-nan": (lambda t: ["energy", _brdf(t, "NaNs"), "--json"], ("NaN",)),
    "brdf-wrong-shape": (lambda t: ["energy", _brdf(t, "WrongShape"), "--json"], ("shape",)),
    "brdf-too-slow": (lambda t: ["energy", _brdf(t, "Slow")], ("too slow",)),
    "brdf-missing-class": (lambda t: ["energy", _brdf(t, "Nope")], ("Nope",)),
    "brdf-missing-file": (lambda t: ["energy", str(t / "none.py") + ":X"], ("no such file",)),
    "brdf-syntax-error": (lambda t: ["energy", (t / "bad.py").write_text("def (:\n") and f"{t / 'bad.py'}:X"],
                          ("syntax error",)),
    # results.json for report --from
    "results-not-json": (lambda t: ["report", "--from", _results(t, "{not json"), "--out", str(t / "out" / "latest")],
                         ("not JSON",)),
    "results-wrong-version": (lambda t: ["report", "--from", _results(t, GOOD_RESULTS | {"version": 99}),
                                         "--out", str(t / "out" / "latest")], ("version",)),
    "results-missing-keys": (lambda t: ["report", "--from", _results(t, {"version": 2, "scenes": []}),
                                        "--out", str(t / "out" / "latest")], ("not a lightlab results",)),
    "results-list": (lambda t: ["report", "--from", _results(t, "[1, 2]"), "--out", str(t / "out" / "latest")], ()),
    "results-bad-check": (lambda t: ["report", "--from", _results(t, GOOD_RESULTS | {"scenes": [BAD_CHECK_SCENE]}),
                                     "--out", str(t / "out" / "latest")], ("scenes[0].checks[0]",)),
    "results-missing": (lambda t: ["report", "--from", str(t / "none.json"), "--out", str(t / "out" / "latest")],
                        ("no such results file",)),
}

XFAIL: dict[str, str] = {}


def _mitsuba_usable() -> bool:
    try:
        from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

        return bool(usable_variants(probe_mitsuba(), probe_llvm()))
    except Exception:  # noqa: BLE001
        return False


MITSUBA = _mitsuba_usable()
needs_mitsuba = pytest.mark.skipif(not MITSUBA, reason="no usable Mitsuba variant on this machine")


@pytest.mark.parametrize("case", [pytest.param(k, marks=[pytest.mark.xfail(strict=True, reason=XFAIL[k])] if k in XFAIL
                                               else []) for k in CASES])
def test_bad_input_is_one_line_exit_2(case, tmp_path, capsys):
    if case == "unknown-variant" and not MITSUBA:
        pytest.skip("no usable Mitsuba variant: the variant error path is not reached")
    setup, fragments = CASES[case]
    (tmp_path / "out").mkdir()
    argv = setup(tmp_path)
    before = files_under(tmp_path / "out")
    status, out, err = run_cli(argv, capsys, tmp_path)
    assert_one_line_error(status, out, err, *fragments)
    assert files_under(tmp_path / "out") == before, "files were written for a refused input"


# -- cached references --------------------------------------------------------------------------

@pytest.fixture()
def refs_copy(tmp_path) -> Path:
    src = REFERENCE_SCENES_DIR / "refs" / "lambert_sphere"
    if not (src / "camera.mean.exr").exists():
        pytest.skip("no cached lambert_sphere reference in reference_scenes/refs")
    dst = tmp_path / "refs" / "lambert_sphere"
    shutil.copytree(src, dst)
    return tmp_path / "refs"


def _corrupt(kind: str, mean: Path) -> None:
    if kind == "truncated":
        data = mean.read_bytes()
        mean.write_bytes(data[: len(data) // 2])
    elif kind == "garbage":
        mean.write_bytes(np.random.default_rng(0).bytes(4096))
    elif kind == "header-only":
        mean.write_bytes(mean.read_bytes()[:400])
    elif kind == "wrong-resolution":
        from lightlab.io.exr import read_exr, write_exr

        _, meta = read_exr(mean)
        write_exr(mean, np.full((8, 8, 3), 0.1), {k: v for k, v in meta.items() if isinstance(v, (str, int, float))})
    elif kind == "nan-pixels":
        from lightlab.io.exr import read_exr, write_exr

        rgb, meta = read_exr(mean)
        rgb = rgb.copy()
        rgb[0, 0, 0] = np.nan
        write_exr(mean, rgb, {k: v for k, v in meta.items() if isinstance(v, (str, int, float))})


@needs_mitsuba
@pytest.mark.parametrize("kind", ["truncated", "garbage", "header-only", "wrong-resolution", "nan-pixels"])
def test_corrupted_reference_names_the_file(kind, refs_copy, tmp_path, capsys):
    mean = refs_copy / "lambert_sphere" / "camera.mean.exr"
    _corrupt(kind, mean)
    status, out, err = run_cli(["compare", "lambert_sphere", "--refs", str(refs_copy), "--out", str(tmp_path / "cmp")],
                               capsys, tmp_path)
    assert_one_line_error(status, out, err, str(mean))
    assert not (tmp_path / "cmp").exists()


@needs_mitsuba
def test_stale_reference_is_rerendered_not_compared(refs_copy, tmp_path, capsys):
    scene = tmp_path / "lambert_sphere.toml"
    # a rendered value changed (a comment is no change of the content hash): the reference is stale
    text = (REFERENCE_SCENES_DIR / "lambert_sphere.toml").read_text()
    assert "intensity = 10.0" in text
    scene.write_text(text.replace("intensity = 10.0", "intensity = 10.5"))
    status, out, err = run_cli(["compare", str(scene), "--refs", str(refs_copy), "--spp", "16"], capsys, tmp_path)
    assert status in (0, 1), err
    assert "Traceback" not in err
    assert "reference rendered (stale: scene_hash changed" in out, out
    # the cache now holds the fresh one: a second run uses it
    status, out, err = run_cli(["compare", str(scene), "--refs", str(refs_copy), "--spp", "16"], capsys, tmp_path)
    assert "reference cached" in out, out


# -- the real process ---------------------------------------------------------------------------

def _subprocess(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lightlab", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120, env=dict(os.environ))


def test_real_process_exit_2_one_line(tmp_path):
    (tmp_path / "s.toml").write_text("[[lights]]\ntype = 'point'\nposition = [0, 0, nan]\nintensity = 1\n")
    res = _subprocess("probe", "s.toml", "--json", cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.splitlines() == [f"lightlab: error: s.toml: lights[0].position[2]: must be a number, got nan"]
    res = _subprocess("frobnicate", cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1 and "Traceback" not in res.stderr


def test_debug_shows_the_traceback(tmp_path):
    (tmp_path / "s.toml").write_text("name = \n")
    res = _subprocess("--debug", "probe", "s.toml", cwd=tmp_path)
    assert res.returncode != 0
    assert "Traceback (most recent call last)" in res.stderr
    assert "LightlabError" in res.stderr and "malformed TOML" in res.stderr
