"""lightlab.testing as a user's pytest sees it: a user's own test file, run by pytest in a child
process from another folder, with the plugin lightlab's entry point registers (``pytest11``).

Checks: specs resolve beside the test file, a failure is a short message naming the BRDF's class,
parameters and worst incidence with no lightlab source in the traceback, the helper and ``lightlab
energy`` draw the line at the same tolerance, and ``--lightlab-report DIR`` writes the energy pages
of the BRDFs the tests checked."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from lightlab.checks.energy.engine import ENERGY_TOLERANCE

BRDFS = '''
import numpy as np


class ScaledLambert:
    """kd / pi: its directional albedo is kd at every incidence (a closed form)."""

    def __init__(self, kd=1.0):
        self.kd = float(kd)

    def eval(self, wi, wo):
        return np.full(len(wi), self.kd / np.pi)
'''

TESTS = '''
from lightlab.testing import assert_energy_conserving


def test_conserving():
    assert_energy_conserving("brdfs/scaled.py:ScaledLambert", params={"kd": 0.9})


def test_gaining():
    assert_energy_conserving("brdfs/scaled.py:ScaledLambert", params={"kd": 1.25})


def test_just_above_the_tolerance():
    assert_energy_conserving("brdfs/scaled.py:ScaledLambert", params={"kd": 1 + 5 * TOL})


def test_just_below_the_tolerance():
    assert_energy_conserving("brdfs/scaled.py:ScaledLambert", params={"kd": 1 + 0.5 * TOL})
'''


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("user_project")
    (root / "tests" / "brdfs").mkdir(parents=True)
    (root / "tests" / "brdfs" / "scaled.py").write_text(BRDFS)
    (root / "tests" / "test_mine.py").write_text(f"TOL = {ENERGY_TOLERANCE!r}\n" + TESTS)
    (root / "elsewhere").mkdir()
    return root


@pytest.fixture(scope="module")
def session(project) -> subprocess.CompletedProcess:
    report = project / "report"
    # from another folder: the specs must resolve beside the test file, not in the current folder
    return subprocess.run([sys.executable, "-m", "pytest", str(project / "tests" / "test_mine.py"), "-q",
                           "-p", "no:cacheprovider", "--lightlab-report", str(report)],
                          capture_output=True, text=True, timeout=300, cwd=project / "elsewhere",
                          env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))


def test_the_verdicts(session):
    out = session.stdout
    assert session.returncode == 1, out + session.stderr
    assert "2 failed, 2 passed" in out, out
    assert "FAILED" in out and "test_gaining" in out and "test_just_above_the_tolerance" in out
    assert "no such file" not in out


def test_a_failure_is_short_and_names_the_brdf(session):
    failure = session.stdout.split("_ test_gaining _")[1].split("\n_")[0]
    assert "ScaledLambert(kd=1.25) from brdfs/scaled.py:ScaledLambert gains energy" in failure
    assert "theta_i =" in failure and "exceeds 1 by 0.25" in failure
    # the helper's frames are hidden: the user's line, not lightlab's source
    assert "lightlab/testing" not in failure and "def assert_energy_conserving" not in failure
    assert len([line for line in failure.splitlines() if line.strip()]) <= 12, failure


def test_the_helper_and_the_cli_share_the_tolerance(project):
    """kd = 1 + 5 tol exceeds the allowed excess for both; kd = 1 + tol/2 is within it for both (the
    quadrature of a constant f is exact to rounding, far below tol = 1e-7)."""
    spec = str(project / "tests" / "brdfs" / "scaled.py") + ":ScaledLambert"
    for kd, expected in ((1 + 5 * ENERGY_TOLERANCE, 1), (1 + 0.5 * ENERGY_TOLERANCE, 0)):
        res = subprocess.run([sys.executable, "-m", "lightlab", "energy", spec, "--param", f"kd={kd!r}"],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == expected, (kd, res.stdout, res.stderr)


def test_the_report_of_the_brdfs_checked(session, project):
    index = project / "report" / "index.html"
    assert index.is_file(), session.stdout
    text = index.read_text()
    for kd in ("0.9", "1.25"):
        assert f"ScaledLambert(kd={kd})" in text
    assert ">GAINS<" in text and ">CONSERVES<" in text and "max albedo − 1" in text
    pages = sorted(p.name for p in (project / "report").glob("*.html") if p.name != "index.html")
    assert len(pages) == 4 and all(f'href=\'{p}\'' in text for p in pages)
    gaining = next(p for p in pages if "1.25" in p)
    assert ">GAINS<" in (project / "report" / gaining).read_text()


SAMPLING_TESTS = '''
from lightlab.testing import assert_sampling_consistent


def test_visible_normals():
    assert_sampling_consistent("brdf_sampling.py:GGXVisible", params={"alpha": 0.3}, angles_deg=[0, 60],
                               samples=200_000)


def test_swapped_pdf():
    assert_sampling_consistent("brdf_sampling.py:GGXSwappedPdf", params={"alpha": 0.3}, angles_deg=[0, 60],
                               samples=200_000)
'''


def test_the_sampling_audit_in_a_users_suite(tmp_path):
    """assert_sampling_consistent is ``lightlab audit``: the correct visible-normal GGX passes, the one
    whose pdf swaps wi and wo fails with the audit's verdict line naming the failing test."""
    here = Path(__file__).resolve().parents[1] / "user_brdfs" / "brdf_sampling.py"
    (tmp_path / "brdf_sampling.py").write_text(here.read_text())
    (tmp_path / "test_sampling.py").write_text(SAMPLING_TESTS)
    res = subprocess.run([sys.executable, "-m", "pytest", str(tmp_path / "test_sampling.py"), "-q", "-p", "no:cacheprovider"],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path.parent)
    assert res.returncode == 1 and "1 failed, 1 passed" in res.stdout, res.stdout + res.stderr
    failure = res.stdout.split("_ test_swapped_pdf _")[1].split("\n_")[0]
    assert "GGXSwappedPdf(alpha=0.3) from brdf_sampling.py:GGXSwappedPdf: sampling audit: FAIL:" in failure
    assert "lightlab/checks" not in failure


MITSUBA_TESTS = '''
from lightlab.testing import assert_matches_mitsuba


def test_ggx_sphere():
    assert_matches_mitsuba("ggx_sphere.toml")


def test_planted():
    assert_matches_mitsuba("planted.toml")
'''


@pytest.mark.mitsuba
def test_assert_matches_mitsuba_in_a_users_suite(tmp_path):
    """The demonstration scene (a user GGX written once for both renderers) passes; the same scene
    with the BRDF's pdf planted 1.5x too large fails (Mitsuba samples the area light's MIS with the
    user's pdf, lightlab does not use it), with one message naming the camera."""
    from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

    if not any(v.startswith("llvm") and v.endswith("rgb") for v in usable_variants(probe_mitsuba(), probe_llvm())):
        pytest.skip("the user BRDF's plugin needs an llvm_*_rgb Mitsuba variant")
    here = Path(__file__).resolve().parents[1] / "user_brdfs"
    project = tmp_path / "project"
    project.mkdir()
    for name in ("ggx.py", "ggx_sphere.toml"):
        (project / name).write_text((here / name).read_text())
    (project / "planted.py").write_text("from ggx import GGX as _GGX\n\n\nclass GGX(_GGX):\n"
                                        "    def pdf(self, wi, wo, xp=None):\n        return 1.5 * super().pdf(wi, wo, xp)\n")
    (project / "planted.toml").write_text((here / "ggx_sphere.toml").read_text()
                                          .replace('spec = "ggx.py:GGX"', 'spec = "planted.py:GGX"'))
    (project / "test_scenes.py").write_text(MITSUBA_TESTS)
    env = dict(os.environ, LIGHTLAB_REFS_DIR=str(tmp_path / "refs"), PYTHONPATH=str(project))
    res = subprocess.run([sys.executable, "-m", "pytest", str(project / "test_scenes.py"), "-q", "-p", "no:cacheprovider"],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path, env=env)
    assert res.returncode == 1 and "1 failed, 1 passed" in res.stdout, res.stdout[-3000:] + res.stderr[-2000:]
    failure = res.stdout.split("_ test_planted _")[1].split("\n_")[0]
    assert "lightlab and Mitsuba disagree: camera" in failure and "lightlab/checks" not in failure
    assert (tmp_path / "refs" / "ggx_sphere").is_dir()  # its reference where the user said
