"""A portable user BRDF in Mitsuba: the GGX of tests/user_brdfs/ggx.py, written once against the
array namespace xp, runs unchanged inside Mitsuba's Python BSDF plugin (llvm_ad_rgb).

What is checked, and where the expected values come from:

- The plugin's ``eval`` of the user's formula against Mitsuba's own ``roughconductor`` GGX with
  ``material = "none"`` (F = 1, separable Smith G1: an independent float32 implementation of the same
  closed form), on 1e5 random direction pairs.
- The shipped demonstration scene tests/user_brdfs/ggx_sphere.toml, rendered from the one file by
  lightlab and by Mitsuba, passes ``lightlab compare`` (a point light, and an area light that
  Mitsuba's multiple importance sampling reaches through the BRDF's own sample and pdf); the same
  scene with a pdf planted 1.5x too large fails (so the user's pdf is what Mitsuba uses).
- ``lightlab energy ggx.py:GGX --furnace --angles 0,45``: rows at exactly 0 and 45 degrees, each
  agreeing with lightlab's quadrature, and the furnace at 0 degrees against the normal-incidence
  albedo computed here by a 1-D Gauss-Legendre integral of the closed form.
- A portable BRDF that fails only under Dr.Jit is one line naming the scene file and the shape.

Every command runs as a user runs it (``python -m lightlab`` in a subprocess, in a scratch folder),
with ``--refs`` and ``LIGHTLAB_CACHE_DIR`` in temporary folders: nothing is written to the checkout
or to the user's cache.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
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
JIT_VARIANT = next((v for v in USABLE if v.startswith("llvm_") and v.endswith("_rgb")), None)
if JIT_VARIANT is None:
    pytest.skip(f"the user BRDF's plugin tests need an llvm_*_rgb variant; usable here: {USABLE}",
                allow_module_level=True)

pytestmark = pytest.mark.mitsuba

from lightlab.physics.brdfs.user import load_brdf  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
USER_BRDFS = REPO / "tests" / "user_brdfs"
GGX_FILE = USER_BRDFS / "ggx.py"
DEMO = USER_BRDFS / "ggx_sphere.toml"

F32 = 2.0 ** -24
"""Unit roundoff of float32."""

GGX_K = 32
"""Tolerance of the plugin's eval against Mitsuba's roughconductor, in units of F32 (1 + 1/t) f cos,
t = (alpha^2 - 1) cos^2 theta_h + 1 (D ~ 1/t^2, and t is computed as 1 minus a number near 1: a
float32 error of F32 in it is F32 / t relative). Measured against the float64 closed form: the
plugin <= 8.0 units, roughconductor <= 8.4 (alpha 0.05, 0.3, 1); 32 covers both with a margin of 2."""

REFERENCE_SPP = 16384
"""Reference samples per pixel for the demonstration scene (3 s here; the budget rule would take
65536): the comparison's per-pixel z-test uses the reference's own variance."""

FURNACE_SPP = 4096
"""White-furnace samples per angle: standard error about 6e-3 at alpha 0.3 (measured)."""


def run_cli(*args: str, cwd: Path, env_extra: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env["LIGHTLAB_CACHE_DIR"] = str(cwd / "cache")
    env.pop("LIGHTLAB_REFS_DIR", None)
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "lightlab", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def ggx_albedo_normal_incidence(alpha: float) -> float:
    """rho(0) of GGX with separable Smith G1 and F = 1: 2 pi int f cos_o sin_o d theta_o, h at
    theta_o / 2, with D = alpha^2 / (pi ((alpha^2 - 1) cos^2 + 1)^2), G1 = 2 / (1 + sqrt(1 + alpha^2 tan^2))."""
    x, w = np.polynomial.legendre.leggauss(400)
    t = 0.25 * math.pi * (x + 1.0)
    ch = np.cos(t / 2.0)
    D = alpha**2 / (math.pi * ((alpha**2 - 1.0) * ch**2 + 1.0) ** 2)
    G1 = 2.0 / (1.0 + np.sqrt(1.0 + alpha**2 * np.tan(t) ** 2))
    f = D * 1.0 * G1 / (4.0 * np.cos(t))  # G1(wi = n) = 1, cos_i = 1
    return 2.0 * math.pi * float(np.sum(w * 0.25 * math.pi * f * np.cos(t) * np.sin(t)))


@pytest.mark.parametrize("alpha", [0.05, 0.3, 1.0])
def test_plugin_matches_mitsuba_roughconductor_ggx(alpha):
    import drjit as dr

    from lightlab.mitsuba_bridge.plugin import bsdf_object
    from lightlab.mitsuba_bridge.runtime import mitsuba

    mi = mitsuba(JIT_VARIANT)
    rng = np.random.default_rng(int(alpha * 1000))
    n = 100_000

    def hemisphere() -> np.ndarray:
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[:, 2] = np.abs(v[:, 2])
        return v.astype(np.float32).astype(np.float64)

    def vectors(v: np.ndarray):
        return mi.Vector3f(*[v[:, k].astype(np.float32) for k in range(3)])

    wi, wo = hemisphere(), hemisphere()
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    si.sh_frame = mi.Frame3f(si.n)
    si.wi = vectors(wi)
    brdf = load_brdf(f"{GGX_FILE}:GGX", {"alpha": alpha})
    ours = np.array(bsdf_object(mi, brdf).eval(mi.BSDFContext(), si, vectors(wo)))[1]
    theirs_bsdf = mi.load_dict({"type": "roughconductor", "material": "none", "distribution": "ggx", "alpha": alpha})
    theirs = np.array(theirs_bsdf.eval(mi.BSDFContext(), si, vectors(wo)))[1]
    h = wi + wo
    c = h[:, 2] / np.linalg.norm(h, axis=1)
    t = (alpha**2 - 1.0) * c * c + 1.0
    units = np.abs(ours - theirs) / (F32 * (1.0 + 1.0 / t) * theirs)
    assert float(units.max()) <= GGX_K, f"alpha {alpha}: {units.max():.1f} units"


def test_demonstration_scene_passes_compare(tmp_path):
    """lightlab and Mitsuba render the one scene file and agree; the reference goes to --refs only."""
    refs = tmp_path / "refs"
    out = run_cli("compare", str(DEMO), "--refs", str(refs), "--spp", str(REFERENCE_SPP), "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    doc = json.loads(out.stdout)
    assert doc["passed"] and not doc["analytic_only"]
    (image,) = doc["images"]
    assert image["passed"] and image["reference_spp"] == REFERENCE_SPP and image["rejected"] <= image["allowed"]
    assert (refs / "ggx_sphere").is_dir()
    assert not (tmp_path / "cache" / "refs").exists()  # nothing in the user cache


def test_planted_wrong_pdf_fails_compare(tmp_path):
    """The same scene with the BRDF's pdf 1.5x too large (its sample unchanged): the area light's
    MIS estimate in Mitsuba is biased, so the comparison must fail. lightlab's render does not use the
    pdf, so this also shows that Mitsuba samples with the user's own sample and pdf."""
    shutil.copy(GGX_FILE, tmp_path / "ggx.py")
    (tmp_path / "planted.py").write_text(
        "from ggx import GGX as _GGX\n\n\n"
        "class GGX(_GGX):\n"
        "    def pdf(self, wi, wo, xp=None):\n"
        "        return 1.5 * super().pdf(wi, wo, xp)\n")
    scene = tmp_path / "planted.toml"
    scene.write_text(DEMO.read_text().replace('spec = "ggx.py:GGX"', 'spec = "planted.py:GGX"'))
    out = run_cli("compare", str(scene), "--refs", str(tmp_path / "refs"), "--spp", str(REFERENCE_SPP), "--json",
                  cwd=tmp_path, env_extra={"PYTHONPATH": str(tmp_path) + os.pathsep + str(REPO)})
    assert out.returncode == 1, out.stdout[-2000:] + out.stderr[-2000:]
    assert not json.loads(out.stdout)["passed"]


def test_furnace_at_the_requested_angles(tmp_path):
    out = run_cli("energy", f"{GGX_FILE}:GGX", "--param", "alpha=0.3", "--furnace", "--angles", "0,45",
                  "--furnace-spp", str(FURNACE_SPP), "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]  # GGX with F = 1 loses energy: conserving, and the furnace agrees
    doc = json.loads(out.stdout)
    assert doc["angles_deg"] == [0.0, 45.0]
    rows = doc["white_furnace"]
    assert [r["theta_deg"] for r in rows] == [0.0, 45.0]
    assert all(r["passed"] and r["spp"] == FURNACE_SPP for r in rows), rows
    expected = ggx_albedo_normal_incidence(0.3)
    assert abs(rows[0]["lightlab"] - expected) < 1e-6
    assert abs(rows[0]["mitsuba"] - expected) < 4.5 * rows[0]["standard_error"], rows[0]
    assert doc["verdict"] == "conserving"
    # the text form prints the same two rows, z against lightlab's quadrature
    text = run_cli("energy", f"{GGX_FILE}:GGX", "--param", "alpha=0.3", "--furnace", "--angles", "0,45",
                   "--furnace-spp", "256", cwd=tmp_path)
    lines = [ln for ln in text.stdout.splitlines() if "white furnace" in ln]
    assert len(lines) == 2 and " at 0 deg: " in lines[0] and " at 45 deg: " in lines[1], text.stdout
    assert all("vs lightlab's quadrature" in ln and "(z " in ln for ln in lines)


def test_formula_failing_under_drjit_is_one_line(tmp_path):
    """eval takes xp but calls numpy: fine in lightlab, impossible in Mitsuba; the bridge runs the
    formula once with the Dr.Jit namespace before rendering and says so in one line."""
    (tmp_path / "npcall.py").write_text(
        "import numpy as np\n\n\n"
        "class Sneaky:\n"
        "    def eval(self, wi, wo, xp=None):\n"
        "        return np.sqrt(0.01 + 0.0 * wo.z)\n")
    scene = tmp_path / "sneaky.toml"
    scene.write_text(DEMO.read_text().replace('spec = "ggx.py:GGX", params = { alpha = 0.3 }', 'spec = "npcall.py:Sneaky"'))
    out = run_cli("compare", str(scene), "--refs", str(tmp_path / "refs"), "--spp", "64", cwd=tmp_path)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr[-2000:]
    (line,) = out.stderr.splitlines()
    assert line.startswith(f"lightlab: error: {scene}: shapes[0].bsdf: npcall.py:Sneaky: eval in Mitsuba"), line
    assert "returned numpy arrays: it calls numpy directly" in line
