"""
An installed lightlab (a wheel, not the checkout) runs on its own
=================================================================

The shipped scenes and their committed references are package data of ``lightlab.reference_scenes``
(pyproject.toml maps it to ``reference_scenes/`` at the top of the repository). These tests build a
wheel from a copy of the working tree, install it into a fresh virtual environment that borrows only
the dependencies of this one (a ``.pth`` line: the editable lightlab of this environment is not
seen), prove that the imported lightlab is the wheel's, and run the command from a folder outside the
checkout: ``lightlab scenes``, ``lightlab compare``, ``lightlab report --quick`` on two scenes. Nothing
may be written into the new environment's site-packages (new references go to the user cache,
``$XDG_CACHE_HOME/lightlab/refs``; a user's scene's in ``<name>-<hash of its path>/``) nor into the checkout.

The fast tests first: pyproject's package list against the folders of lightlab/, and the rule of
:func:`lightlab.mitsuba_bridge.references.refs_dir` in a checkout and in an installed package.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

from lightlab.mitsuba_bridge import references
from lightlab.scene import loader
from lightlab.scene.schema import Scene

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


# ---------------------------------------------------------------------------------------------
# pyproject.toml: every folder of modules is a listed package; the scenes are mapped package data
# ---------------------------------------------------------------------------------------------

def test_every_folder_of_modules_is_a_listed_package():
    """The package list is explicit (a mapped package cannot be found): a folder of modules under
    lightlab/ missing from it would be missing from the wheel, and a listed folder that is gone
    fails the build."""
    folders = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "lightlab").rglob("*.py")
               if "__pycache__" not in p.parts}
    listed = set(SETUPTOOLS["packages"]) - {loader.SHIPPED_PACKAGE}
    assert not folders - listed, (f"add {sorted(folders - listed)} to [tool.setuptools] packages in pyproject.toml "
                                  "(else the wheel lacks them)")
    assert not listed - folders, f"pyproject.toml lists packages with no modules: {sorted(listed - folders)}"


def test_the_scenes_are_mapped_package_data():
    assert loader.SHIPPED_PACKAGE in SETUPTOOLS["packages"]
    assert SETUPTOOLS["package-dir"][loader.SHIPPED_PACKAGE] == "reference_scenes"
    globs = SETUPTOOLS["package-data"][loader.SHIPPED_PACKAGE]
    assert {"*.toml", "*.md", "refs/**/*"} <= set(globs)


# ---------------------------------------------------------------------------------------------
# refs_dir: the checkout's committed references, else the user cache; never site-packages
# ---------------------------------------------------------------------------------------------

@pytest.fixture
def fresh_env(monkeypatch, tmp_path):
    for name in ("LIGHTLAB_REFS_DIR", "LIGHTLAB_CACHE_DIR"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path


def _ship_at(monkeypatch, scenes: Path) -> Path:
    (scenes / "refs").mkdir(parents=True)
    monkeypatch.setattr(references, "REFERENCE_SCENES_DIR", scenes)
    monkeypatch.setattr(references, "SHIPPED_REFS_DIR", scenes / "refs")
    return scenes / "refs"


def _shipped_scene(shipped_refs: Path) -> Scene:
    """A scene whose file lies among the shipped scenes of :func:`_ship_at` (``s.toml``)."""
    return Scene("s", path=shipped_refs.parent / "s.toml")


def test_refs_dir_in_a_checkout_is_the_committed_folder(fresh_env, monkeypatch):
    shipped = _ship_at(monkeypatch, fresh_env / "checkout" / "reference_scenes")
    assert references.refs_dir() == references.refs_dir(scene=_shipped_scene(shipped)) == shipped
    assert references._read_dirs(_shipped_scene(shipped), None) == [shipped / "s"]


def test_refs_dir_of_the_real_checkout_is_unchanged(fresh_env):
    """This test suite runs from the checkout: references are read and regenerated where they are
    committed, unless lightlab runs from an installed package."""
    if references._installed(loader.REFERENCE_SCENES_DIR):
        pytest.skip("lightlab is installed here, not run from a checkout")
    assert loader.REFERENCE_SCENES_DIR == REPO / "reference_scenes"
    if os.access(REPO / "reference_scenes" / "refs", os.W_OK):
        assert references.refs_dir() == REPO / "reference_scenes" / "refs"


@pytest.mark.parametrize("folder", ["site-packages", "dist-packages"])
def test_refs_dir_of_an_installed_package_is_the_user_cache(fresh_env, monkeypatch, folder):
    shipped = _ship_at(monkeypatch, fresh_env / "lib" / folder / "lightlab" / "reference_scenes")
    cache = fresh_env / "xdg" / "lightlab" / "refs"
    assert references.refs_dir() == references.refs_dir(scene=_shipped_scene(shipped)) == cache
    # read: the cache first (re-rendered references win), then the committed ones
    assert references._read_dirs(_shipped_scene(shipped), None) == [cache / "s", shipped / "s"]
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(fresh_env / "home"))
    assert references.refs_dir() == fresh_env / "home" / ".cache" / "lightlab" / "refs"
    monkeypatch.setenv("LIGHTLAB_CACHE_DIR", str(fresh_env / "mine"))
    assert references.refs_dir() == fresh_env / "mine" / "refs"


def test_refs_dir_of_a_read_only_checkout_is_the_user_cache(fresh_env, monkeypatch):
    shipped = _ship_at(monkeypatch, fresh_env / "checkout" / "reference_scenes")
    monkeypatch.setattr(references.os, "access", lambda path, mode: False)
    assert references.refs_dir() == fresh_env / "xdg" / "lightlab" / "refs"
    assert references._read_dirs(_shipped_scene(shipped), None)[1] == shipped / "s"


def test_a_chosen_folder_is_the_only_one(fresh_env, monkeypatch):
    shipped = _ship_at(monkeypatch, fresh_env / "lib" / "site-packages" / "lightlab" / "reference_scenes")
    mine = fresh_env / "mine"
    assert references.refs_dir(mine) == mine
    assert references._read_dirs(_shipped_scene(shipped), mine) == [mine / "s"]
    monkeypatch.setenv("LIGHTLAB_REFS_DIR", str(mine))
    assert references.refs_dir() == mine
    assert references._read_dirs(_shipped_scene(shipped), None) == [mine / "s"]


# ---------------------------------------------------------------------------------------------
# The wheel, installed into a fresh environment
# ---------------------------------------------------------------------------------------------

def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True, check=True).stdout


def _can_build_offline() -> bool:
    """The running environment's setuptools can build the wheel itself (>= 77: bdist_wheel, and the
    SPDX license string of pyproject.toml)."""
    try:
        import setuptools
    except ImportError:
        return False
    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    return (major, minor) >= (77, 0)


def _listing(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts}


def _checkout_outputs() -> set[str]:
    """What the checkout holds that lightlab could have written: git's view (ignored files too) of
    reference_scenes/ and reports/, and any image, page or JSON file anywhere."""
    lines = _git("status", "--porcelain", "--ignored", "--untracked-files=all").splitlines()
    keep = (".exr", ".png", ".json", ".html")
    return {line for line in lines if ".venv/" not in line and (
        "reference_scenes/" in line or "reports/" in line or line.endswith(keep))}


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """(python, lightlab script, site-packages, run folder, environment) of the installed wheel."""
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("needs the git checkout (the wheel is built from a copy of its working tree)")
    tmp = tmp_path_factory.mktemp("install")
    src = tmp / "src"
    for rel in _git("ls-files", "-z", "--cached", "--others", "--exclude-standard").split("\0"):
        path = REPO / rel
        if rel and path.is_file():  # a tracked file deleted in the working tree is left out
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, src / rel)
    build = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"), str(src)]
    if _can_build_offline():
        build.insert(5, "--no-build-isolation")
    r = subprocess.run(build, capture_output=True, text=True)
    assert r.returncode == 0, f"building the wheel failed:\n{r.stdout}\n{r.stderr}"
    (wheel,) = (tmp / "dist").glob("lightlab-*.whl")

    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # the dependencies from this environment: its site-packages as a plain path entry, so its .pth
    # files (this environment's editable lightlab) are not run
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "_lightlab_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
                        "-q", str(wheel)], capture_output=True, text=True)
    assert r.returncode == 0, f"installing the wheel failed:\n{r.stdout}\n{r.stderr}"

    run = tmp / "run"
    run.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "LIGHTLAB_REFS_DIR", "LIGHTLAB_CACHE_DIR", "VIRTUAL_ENV")}
    env |= {"XDG_CACHE_HOME": str(tmp / "cache"), "MPLCONFIGDIR": str(tmp / "mpl"),
            "PATH": f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"}
    return {"python": python, "lightlab": venv / "bin" / "lightlab", "site": site, "run": run, "env": env,
            "wheel": wheel, "cache": tmp / "cache" / "lightlab" / "refs"}


def _run(w: dict, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(w["lightlab"]), *args], cwd=w["run"], env=w["env"], capture_output=True, text=True,
                          timeout=timeout)


def test_the_wheel_holds_every_shipped_file(wheel_env):
    names = set(zipfile.ZipFile(wheel_env["wheel"]).namelist())
    shipped = [rel for rel in _git("ls-files", "reference_scenes").splitlines() if (REPO / rel).is_file()]
    assert shipped
    missing = [rel for rel in shipped if "lightlab/" + rel not in names]
    assert not missing, f"the wheel lacks {missing}"


def test_the_imported_lightlab_is_the_wheels(wheel_env):
    code = ("import lightlab, json; from lightlab.scene import loader, reference_scene_paths; "
            "from lightlab.mitsuba_bridge.references import refs_dir, SHIPPED_REFS_DIR; "
            "print(json.dumps([lightlab.__file__, str(loader.REFERENCE_SCENES_DIR), str(SHIPPED_REFS_DIR), "
            "str(refs_dir()), [p.stem for p in reference_scene_paths()], str(loader.load_scene('lambert_sphere').path)]))")
    r = subprocess.run([str(wheel_env["python"]), "-c", code], cwd=wheel_env["run"], env=wheel_env["env"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    init, scenes, shipped_refs, refs, names, lambert = json.loads(r.stdout)
    site = wheel_env["site"]
    assert Path(init) == site / "lightlab" / "__init__.py"
    assert Path(scenes) == site / "lightlab" / "reference_scenes"
    assert Path(shipped_refs) == site / "lightlab" / "reference_scenes" / "refs"
    assert Path(lambert) == site / "lightlab" / "reference_scenes" / "lambert_sphere.toml"
    assert Path(refs) == wheel_env["cache"]
    assert names == [p.stem for p in loader.reference_scene_paths()]


def _usable_mitsuba() -> str | None:
    from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

    found = probe_mitsuba()
    llvm = probe_llvm() if found.version else None
    return None if llvm is not None and usable_variants(found, llvm) else found.message


@pytest.mark.mitsuba
def test_the_installed_command_runs_outside_the_checkout(wheel_env):
    why = _usable_mitsuba()
    if why:
        pytest.skip(f"no usable Mitsuba variant: {why}")
    w = wheel_env
    site_before = _listing(w["site"])
    checkout_before = _checkout_outputs()
    scenes_before = _listing(REPO / "reference_scenes")

    r = _run(w, "scenes")
    assert r.returncode == 0, r.stderr
    assert all(p.stem in r.stdout for p in loader.reference_scene_paths())

    # a shipped scene: its committed reference, read from the package
    r = _run(w, "compare", "lambert_sphere")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "reference cached" in r.stdout

    # a user's scene of the same name, changed: its reference goes to the user cache, in a folder of
    # its own (<name>-<8 hex digits of SHA-256 of the file's absolute path>: the shipped scene's
    # references are neither read for it nor overwritten), and is read from there the next time
    mine = w["run"] / "mine.toml"
    mine.write_text(loader.REFERENCE_SCENES_DIR.joinpath("lambert_sphere.toml").read_text()
                    .replace("kd = [0.8, 0.5, 0.3]", "kd = [0.3, 0.5, 0.8]")
                    .replace("width = 64", "width = 16").replace("height = 64", "height = 16"))
    r = _run(w, "compare", str(mine), "--spp", "256")
    assert "reference rendered" in r.stdout, r.stdout + r.stderr
    own = w["cache"] / f"lambert_sphere-{hashlib.sha256(str(mine.resolve()).encode()).hexdigest()[:8]}"
    assert (own / "camera.mean.exr").is_file()
    assert not (w["cache"] / "lambert_sphere").exists()
    r = _run(w, "compare", str(mine))
    assert "reference cached" in r.stdout, r.stdout + r.stderr
    # the shipped scene still reads its committed reference
    r = _run(w, "compare", "lambert_sphere")
    assert r.returncode == 0 and "reference cached" in r.stdout, r.stdout + r.stderr

    out = w["run"] / "report"
    r = _run(w, "report", "--quick", "--scenes", "lambert_sphere,inverse_square", "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    assert (out / "results.json").is_file() and (out / "index.html").is_file()

    assert _listing(w["site"]) == site_before, "the installed lightlab wrote into its site-packages"
    assert _listing(REPO / "reference_scenes") == scenes_before, "the installed lightlab wrote into the checkout"
    assert _checkout_outputs() - checkout_before == set(), "the installed lightlab wrote into the checkout"
