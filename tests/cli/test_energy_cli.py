"""``lightlab energy`` and ``lightlab audit-mitsuba`` as a user runs them (subprocesses)."""

from __future__ import annotations

import re
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parents[1]
LOBES = HERE / "user_brdfs" / "brdf_lobes.py"
BROKEN = HERE / "user_brdfs" / "brdf_broken.py"

KEYS = {"brdf", "params", "angles_deg", "albedo", "albedo_error_estimate", "max_albedo", "argmax_deg",
        "reciprocity_error", "min_value", "min_at", "verdict", "excess", "seconds"}
"""What ``lightlab energy --json`` prints; ``--hemispherical`` adds ``hemispherical_albedo``."""


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lightlab", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd, env=dict(os.environ))


def test_builtin_conserving_json_exit_0():
    res = run("energy", "blinn-phong-exact", "--param", "kd=0", "--param", "ks=1", "--param", "exponent=1e6",
              "--angles", "0,30,60,89", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert set(doc) == KEYS
    assert doc["verdict"] == "conserving" and doc["angles_deg"] == [0.0, 30.0, 60.0, 89.0]
    # Giesen's exact normalisation: albedo 1 at normal incidence (closed form), to the engine's 1e-7
    assert abs(doc["albedo"][0] - 1.0) <= 1e-7


def test_hemispherical_albedo_only_when_asked():
    """Lambert kd = 0.4: rho_hh = kd (closed form); without the flag the key is absent and the text
    says how to ask for it."""
    res = run("energy", "lambert", "--param", "kd=0.4", "--angles", "0,45", "--json", "--hemispherical")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert set(doc) == KEYS | {"hemispherical_albedo"} and abs(doc["hemispherical_albedo"] - 0.4) <= 1e-14
    text = run("energy", "lambert", "--param", "kd=0.4", "--angles", "0,45")
    assert text.returncode == 0 and "hemispherical albedo: not computed (ask with --hemispherical)" in text.stdout


def test_seed_normalisation_gains_energy_exit_1():
    """(m+8)/(8 pi) at m = 8: albedo (m+8)(2^(-m/2)+m)/((m+2)(m+4)) = 1.075 at normal incidence."""
    res = run("energy", "normalized-blinn-phong", "--param", "exponent=8", "--json")
    assert res.returncode == 1
    doc = json.loads(res.stdout)
    m = 8.0
    closed = (m + 8) * (2 ** (-m / 2) + m) / ((m + 2) * (m + 4))
    assert doc["verdict"] == "gains energy"
    assert abs(doc["max_albedo"] - closed) <= 1e-7 and doc["argmax_deg"] <= 1.0


def test_planted_user_brdf_caught_with_its_worst_angle():
    res = run("energy", f"{LOBES}:ScaledModifiedPhong", "--param", "scale=1.05", "--param", "exponent=20", "--json")
    assert res.returncode == 1, res.stderr
    doc = json.loads(res.stdout)
    # 1.05 x modified Phong: albedo 1.05 exactly at normal incidence, its maximum
    assert doc["verdict"] == "gains energy"
    assert abs(doc["max_albedo"] - 1.05) <= 1e-6 and doc["argmax_deg"] <= 1.0


@pytest.mark.parametrize("spec, words", [
    (f"{BROKEN}:NaNBelow", ["NaN"]),
    (f"{BROKEN}:Raising", ["raise"]),
    (f"{BROKEN}:WrongShape", ["shape"]),
    ("no-such-brdf", ["no-such-brdf"]),
    (f"{LOBES}:Missing", ["Missing"]),
])
def test_bad_brdf_one_line_exit_2(spec, words):
    res = run("energy", spec)
    assert res.returncode == 2
    line = res.stderr.strip()
    assert "\n" not in line and "Traceback" not in line and line.startswith("lightlab: error:")
    assert all(w.lower() in line.lower() for w in words), line


@pytest.mark.parametrize("args", [["--angles", "0,95"], ["--angles", "a"], ["--param", "exponent"],
                                  ["--param", "exponent=-1"], ["--param", "bogus=1"]])
def test_bad_arguments_exit_2(args):
    res = run("energy", "phong", *args)
    assert res.returncode == 2 and "Traceback" not in res.stderr and res.stderr.count("\n") == 1


def test_html_page_written_offline(tmp_path):
    out = tmp_path / "e.html"
    res = run("energy", "beckmann", "--param", "alpha=0.3", "--html", str(out))
    assert res.returncode == 0, res.stderr
    text = out.read_text()
    assert "<svg" in text and "conserving" in text
    assert 'src="http' not in text and "href=\"http" not in text and "@import" not in text


def test_html_page_reads_like_the_report(tmp_path):
    """Issue 15: labels and units, the report's number format, no Python reprs."""
    out = tmp_path / "e.html"
    res = run("energy", "blinn-phong", "--param", "exponent=1", "--html", str(out))
    assert res.returncode == 1, res.stderr  # unnormalised Blinn-Phong at m = 1 gains energy
    text = out.read_text()
    body = re.sub(r"<style>.*?</style>|<svg.*?</svg>", "", text, flags=re.S)
    assert "{'" not in body and "exponent':" not in body
    assert not re.search(r"\d\.\d{6,}", body)  # 3 significant digits, never a raw float
    assert "blinn-phong, m = 1" in body and ">GAINS<" in body
    for label in ("max albedo − 1", "hemispherical albedo", "reciprocity error", "1/sr", "quadrature error"):
        assert label in body, label


def test_help_describes_the_user_brdf_interface():
    res = run("energy", "--help")
    assert res.returncode == 0
    for text in ("path/to/file.py:ClassName", "def eval(self, wi, wo)", "1/sr", "no cosine", "--param"):
        assert text in res.stdout, text
    for text in ("portable", "def eval(self, wi, wo, xp=NUMPY)", "def sample(self, u1, u2, wi, xp=NUMPY)"):
        assert text in res.stdout, text


def test_furnace_of_a_numpy_only_brdf_is_one_line_exit_2(tmp_path):
    """Mitsuba cannot run an eval that does not take xp: said before anything is measured, nothing written."""
    res = run("energy", f"{LOBES}:ScaledModifiedPhong", "--furnace", "--angles", "0,45", "--html",
              str(tmp_path / "page.html"), cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == "" and "Traceback" not in res.stderr, res.stderr
    (line,) = res.stderr.splitlines()
    assert line == (f"lightlab: error: --furnace: user BRDF {LOBES}:ScaledModifiedPhong is numpy-only (its eval does "
                    "not take the array namespace xp), so Mitsuba cannot run it (write eval(self, wi, wo, xp) against "
                    "the array namespace: see lightlab energy --help)")
    assert list(tmp_path.iterdir()) == []
