"""
Tests of ``lightlab units`` as a user runs it (``python -m lightlab units ...`` in a subprocess).

Expected values are computed here: K_m V(555) = 683 lm/W (the CIE's definition, V(555) = 1 in the
CIE 1931 table); K_D65 = 683 int(D65 ybar) / int(D65) over 360..830 nm from colour-science's own
tables, integrated with a midpoint rule written in this file; Planck's law in numpy.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import colour
import numpy as np
import pytest

import cie_d65

REPO = Path(__file__).resolve().parents[2]

K_M = 683.0


def run_lightlab(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "lightlab", *args], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=120)


def run_units(*args: str) -> subprocess.CompletedProcess:
    return run_lightlab("units", *args)


def _fine() -> np.ndarray:
    return np.arange(360.0 + 0.005, 830.0, 0.01)  # 0.01 nm midpoints


def _ybar(wl: np.ndarray) -> np.ndarray:
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    return np.interp(wl, cmfs.wavelengths, cmfs.values[:, 1])


def k_d65() -> float:
    """683 int(S ybar) / int(S) for the CIE's D65 (360..830 nm), midpoint rule at 0.01 nm (error ~1e-9)."""
    wl = _fine()
    s = cie_d65.d65(wl)
    return K_M * float(np.sum(s * _ybar(wl)) / np.sum(s))


def k_blackbody(T: float) -> float:
    """Luminous efficacy of a blackbody over 360..830 nm (Planck in numpy, CODATA 2018)."""
    h, c, k = 6.62607015e-34, 299792458.0, 1.380649e-23
    wl = _fine()
    lam = wl * 1e-9
    B = 2 * h * c * c / lam**5 / np.expm1(h * c / (lam * k * T))
    return K_M * float(np.sum(B * _ybar(wl)) / np.sum(B))


def test_one_watt_at_555_nm_is_683_lumen():
    r = run_units("1", "W", "--spectrum", "555nm", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["converted_unit"] == "lm" and doc["converted_quantity"] == "luminous flux"
    assert doc["converted"] == pytest.approx(683.0, rel=1e-12)  # exact: V(555) = 1.0000 in the table


def test_candela_of_rgb_white_uses_the_d65_assumption():
    r = run_units("100", "cd", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["converted_unit"] == "W/sr"
    # 2e-6: lightlab continues colour-science's D65 past 780 nm with the CIE daylight formula, which matches
    # the published tail to its printed digits (1e-5 there, where ybar is 1e-4 of its peak)
    assert doc["converted"] == pytest.approx(100.0 / k_d65(), rel=2e-6)
    assert "D65" in doc["basis"]


@pytest.mark.parametrize("T", [2700.0, 6500.0])
def test_blackbody_conversion_against_planck(T):
    r = run_units("2.5", "W/m^2", "--spectrum", f"{T:g}K", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["converted_unit"] == "lx"
    # 1e-5: lightlab samples Planck on a 1 nm grid and integrates the piecewise-linear product exactly;
    # the smooth curve differs from its 1 nm interpolant by h^2 B''/8: (d ln B / d lambda)^2 / 8 ~ 5e-5
    # at 400 nm for 2700 K, where ybar is small; measured 1.1e-6 in all
    assert doc["converted"] == pytest.approx(2.5 * k_blackbody(T), rel=1e-5)


def test_table_lists_the_six_quantity_pairs():
    r = run_units("--table", "--json")
    assert r.returncode == 0, r.stderr
    pairs = {(q["unit"], q["photometric_unit"]) for q in json.loads(r.stdout)}
    assert {("W", "lm"), ("W/sr", "cd"), ("W/m^2", "lx"), ("W/(m^2 sr)", "cd/m^2"), ("J", "lm s")} <= pairs


def test_scene_table_of_photometric_point():
    r = run_units("reference_scenes/photometric_point.toml", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    (light,) = doc["photometry"]
    rows = {row["quantity"]: row for row in light["rows"]}
    # the scene says luminous_intensity = 100 cd; radiant intensity I = 100 / K_D65, flux 4 pi I, 4 pi 100 lm
    assert rows["radiant intensity"]["photometric"] == pytest.approx(100.0, rel=1e-12)
    assert rows["radiant intensity"]["radiometric"] == pytest.approx(100.0 / k_d65(), rel=2e-6)
    assert rows["radiant flux"]["photometric"] == pytest.approx(4 * np.pi * 100.0, rel=1e-12)


def test_scene_flags_the_700_nm_line_outside_srgb():
    r = run_units("reference_scenes/spectral_area.toml")
    assert r.returncode == 0, r.stderr
    line = [ln for ln in r.stdout.splitlines() if "695-705 nm" in ln and "colour" in ln]
    assert line and "OUTSIDE sRGB" in line[0] and "not clipped" in line[0]


@pytest.mark.parametrize("args, needle", [
    (("2", "furlong"), "unknown quantity"),
    (("x", "W"), "not a number"),
    (("nan", "W"), "finite"),
    (("1", "W", "--spectrum", "9000Q"), "--spectrum"),
    (("1", "W", "--spectrum", "-5nm"), "--spectrum"),
    (("1", "2", "3"), "units:"),
    (("no_such_scene.toml",), "no such scene file"),
])
def test_bad_input_is_one_line_exit_2(args, needle):
    r = run_units(*args)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""



def test_probe_reports_illuminance_of_the_candela_source():
    """photometric_point: 100 cd, 2 m above the first probe and 2 sqrt(2) m from the second at 45 degrees:
    E_v = I_v cos / d^2 = 25 lx and 100 cos(45) / 8 = 8.8388 lx (the inverse-square law in lux). The D65
    assumption cancels (cd -> W/sr -> lx through the same K_D65): 1e-12, float64 rounding."""
    r = run_lightlab("probe", "photometric_point", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    by_name = {p["name"]: p for p in doc["probes"]}
    assert by_name["d=2"]["E_v_lx"] == pytest.approx(25.0, rel=1e-12)
    assert by_name["d=2.83 (45 deg)"]["E_v_lx"] == pytest.approx(100.0 * np.cos(np.pi / 4) / 8.0, rel=1e-12)
    # L_v of the kd = 0.6 Lambertian floor: kd E_v / pi
    assert by_name["d=2"]["L_v_cd_per_m2"] == pytest.approx(0.6 * 25.0 / np.pi, rel=1e-12)
    assert doc["units"]["E_v"] == "lx" and "D65" in doc["photometric_basis"]


GREY_LIGHT_IN_SPECTRAL_SCENE = """\
name = "greyspec"
[[shapes]]
name = "floor"
type = "rectangle"
size = [4.0, 4.0]
bsdf = { type = "lambert", kd = { type = "samples", wavelengths = [400.0, 700.0], values = [0.5, 0.5] } }
[[lights]]
type = "point"
position = [0.0, 0.0, 1.0]
intensity = 1.0
[[probes]]
name = "p"
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
"""


def test_grey_light_in_a_spectral_scene_is_a_flat_spectrum_in_the_tables(tmp_path):
    """In a spectral scene a grey light of 1 is the flat spectrum 1 W/(sr nm) (both renderers take it so): its
    luminous intensity is K_m int ybar = 683 x 106.857 cd, computed here from colour-science's table, and its
    chromaticity is the equal-energy point, not D65. The probe's illuminance 1 m below says the same."""
    (tmp_path / "g.toml").write_text(GREY_LIGHT_IN_SPECTRAL_SCENE)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    ybar_integral = float(np.trapezoid(cmfs.values[:, 1][(cmfs.wavelengths >= 360) & (cmfs.wavelengths <= 830)],
                                       cmfs.wavelengths[(cmfs.wavelengths >= 360) & (cmfs.wavelengths <= 830)]))
    r = run_units(str(tmp_path / "g.toml"), "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    row = {x["quantity"]: x for x in doc["photometry"][0]["rows"]}["radiant intensity"]
    # 1e-9: the 1 nm table's trapezoid is exactly the integral of its linear interpolant
    assert row["photometric"] == pytest.approx(K_M * ybar_integral, rel=1e-9)
    light = [c for c in doc["colours"] if c["kind"] == "light"][0]
    assert light["xy"] == pytest.approx([1 / 3, 1 / 3], abs=1e-4)  # E's chromaticity (CMF table rounding)
    p = run_lightlab("probe", str(tmp_path / "g.toml"), "--json")
    assert json.loads(p.stdout)["probes"][0]["E_v_lx"] == pytest.approx(K_M * ybar_integral, rel=1e-9)
