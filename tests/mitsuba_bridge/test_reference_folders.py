"""Where the references of a scene are written (issue 15): a user's own scene never into the package.

The rule under test (:mod:`lightlab.mitsuba_bridge.references`), restated here so that the expected
folders come from this file, not from the code under test:

- ``--refs DIR`` / ``$LIGHTLAB_REFS_DIR``: ``DIR/<scene name>/``, for every scene;
- a shipped scene (its file in ``reference_scenes/``), run from this checkout:
  ``reference_scenes/refs/<scene name>/``, the committed references;
- any other scene: ``<cache>/refs/<scene name>-<first 8 hex digits of SHA-256(absolute path of the
  scene file)>/``, ``<cache>`` being ``$LIGHTLAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/lightlab``.

The fast tests resolve folders only; one end-to-end test runs ``lightlab reference`` and
``lightlab compare`` on a tiny probe scene of the user's with Mitsuba (a point light: 16
deterministic samples per probe) and checks that the file lies in the cache and that the checkout's
``reference_scenes/`` is as it was.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lightlab.mitsuba_bridge import references
from lightlab.scene import load_scene
from lightlab.scene.schema import Scene

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "reference_scenes" / "refs"
PACKAGE = REPO / "lightlab"

LAMP = """\
name = "{name}"

[[lights]]
type = "point"
position = [0.0, 0.0, 1.0]
intensity = 2.0

[[shapes]]
name = "floor"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [2.0, 2.0]
bsdf = {{ type = "lambert", kd = 0.5 }}

[[probes]]
name = "below"
shape = "floor"
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
"""
"""A user's lamp: one point light 1 m above a Lambertian floor, one probe under it, no camera."""


def write_lamp(folder: Path, name: str = "my_lamp") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.toml"
    path.write_text(LAMP.format(name=name))
    return path


def expected_user_folder(cache: Path, name: str, scene_file: Path) -> Path:
    """The rule: ``<cache>/refs/<name>-<8 hex digits of SHA-256 of the file's absolute path>``."""
    digest = hashlib.sha256(str(scene_file.resolve()).encode("utf-8")).hexdigest()[:8]
    return cache / "refs" / f"{name}-{digest}"


def _in_checkout() -> bool:
    return (not references._installed(references.REFERENCE_SCENES_DIR)
            and os.access(references.SHIPPED_REFS_DIR, os.W_OK))


@pytest.fixture
def cache(monkeypatch, tmp_path) -> Path:
    """``$LIGHTLAB_CACHE_DIR`` set to a fresh folder; no ``$LIGHTLAB_REFS_DIR``."""
    monkeypatch.delenv("LIGHTLAB_REFS_DIR", raising=False)
    monkeypatch.setenv("LIGHTLAB_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


# ---------------------------------------------------------------------------------------------
# The rule, folder by folder
# ---------------------------------------------------------------------------------------------

def test_a_user_scene_goes_to_the_user_cache(cache, tmp_path):
    path = write_lamp(tmp_path / "lamps")
    scene = load_scene(path)
    want = expected_user_folder(cache, "my_lamp", path)
    assert references.scene_refs_dir(scene) == want
    assert references.refs_dir(scene=scene) == cache / "refs"
    assert references._read_dirs(scene, None) == [want]  # read from its own folder only
    for forbidden in (COMMITTED, PACKAGE, references.REFERENCE_SCENES_DIR):
        assert not want.resolve().is_relative_to(forbidden.resolve())


def test_a_user_scene_follows_xdg_cache_home(monkeypatch, tmp_path):
    monkeypatch.delenv("LIGHTLAB_REFS_DIR", raising=False)
    monkeypatch.delenv("LIGHTLAB_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    path = write_lamp(tmp_path / "lamps")
    assert references.scene_refs_dir(load_scene(path)) == expected_user_folder(tmp_path / "xdg" / "lightlab",
                                                                               "my_lamp", path)


def test_a_shipped_scene_keeps_the_committed_folder(cache):
    if not _in_checkout():
        pytest.skip("lightlab is installed here (or its reference_scenes/refs is read-only), not run from a checkout")
    assert references.scene_refs_dir(load_scene("inverse_square")) == COMMITTED / "inverse_square"
    assert references.scene_refs_dir(load_scene(REPO / "reference_scenes" / "inverse_square.toml")) == (
        COMMITTED / "inverse_square")


def test_a_copy_of_a_shipped_scene_elsewhere_is_a_user_scene(cache, tmp_path):
    copy = tmp_path / "inverse_square.toml"
    shutil.copy(REPO / "reference_scenes" / "inverse_square.toml", copy)
    assert references.scene_refs_dir(load_scene(copy)) == expected_user_folder(cache, "inverse_square", copy)


def test_two_user_scenes_of_one_name_in_two_folders_do_not_collide(cache, tmp_path):
    a, b = write_lamp(tmp_path / "a"), write_lamp(tmp_path / "b")
    assert a.read_bytes() == b.read_bytes()  # even with the same content
    folder_a, folder_b = (references.scene_refs_dir(load_scene(p)) for p in (a, b))
    assert folder_a == expected_user_folder(cache, "my_lamp", a)
    assert folder_b == expected_user_folder(cache, "my_lamp", b)
    assert folder_a != folder_b


def test_a_scene_without_a_file_is_keyed_by_its_name(cache):
    assert references.scene_refs_dir(Scene("in_memory")) == cache / "refs" / "in_memory"


def test_a_chosen_folder_wins_for_every_scene(cache, tmp_path, monkeypatch):
    user = load_scene(write_lamp(tmp_path / "lamps"))
    shipped = load_scene("inverse_square")
    mine = tmp_path / "mine"
    assert references.scene_refs_dir(user, mine) == mine / "my_lamp"
    assert references.scene_refs_dir(shipped, mine) == mine / "inverse_square"
    assert references._read_dirs(user, mine) == [mine / "my_lamp"]
    assert references._read_dirs(shipped, mine) == [mine / "inverse_square"]
    env = tmp_path / "env"
    monkeypatch.setenv("LIGHTLAB_REFS_DIR", str(env))
    assert references.scene_refs_dir(user) == env / "my_lamp"
    assert references.scene_refs_dir(shipped) == env / "inverse_square"
    assert references.scene_refs_dir(user, mine) == mine / "my_lamp"  # --refs over the environment


# ---------------------------------------------------------------------------------------------
# End to end: lightlab reference / compare on a user's scene, with Mitsuba
# ---------------------------------------------------------------------------------------------

def _git_status_of_reference_scenes() -> str | None:
    if shutil.which("git") is None or not (REPO / ".git").exists():
        return None
    return subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=all",
                           "reference_scenes"], capture_output=True, text=True, check=True).stdout


@pytest.mark.mitsuba
def test_reference_of_a_user_scene_lands_in_the_cache(tmp_path):
    from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

    found = probe_mitsuba()
    llvm = probe_llvm() if found.version else None
    if llvm is None or not usable_variants(found, llvm):
        pytest.skip(f"no usable Mitsuba variant: {found.message}")
    name = "issue15_lamp"
    scene_file = write_lamp(tmp_path / "lamps", name)
    cache = tmp_path / "cache"
    env = {k: v for k, v in os.environ.items() if k != "LIGHTLAB_REFS_DIR"} | {
        "LIGHTLAB_CACHE_DIR": str(cache), "MPLCONFIGDIR": str(tmp_path / "mpl")}
    want = expected_user_folder(cache, name, scene_file) / "probes.json"
    before = _git_status_of_reference_scenes()

    def lightlab(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "lightlab", *args], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=300)

    made = lightlab("reference", str(scene_file))
    assert made.returncode == 0, made.stdout + made.stderr
    assert made.stdout.split()[0] == str(want)  # it says where the reference was written
    doc = json.loads(want.read_text())
    assert [p["name"] for p in doc["probes"]] == ["below"] and doc["provenance"]["scene"] == name
    assert [p for p in (cache / "refs").rglob("*") if p.is_file()] == [want]
    # compare finds it there
    compared = lightlab("compare", str(scene_file))
    assert compared.returncode == 0, compared.stdout + compared.stderr
    assert "reference cached" in compared.stdout
    # nothing in the checkout
    assert not list(COMMITTED.glob(f"{name}*"))
    assert _git_status_of_reference_scenes() == before
