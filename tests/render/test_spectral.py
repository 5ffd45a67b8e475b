"""Spectral scenes: spectra in scene files, photometric input, the per-wavelength renderer, Mitsuba's
spectral variant.

Every expected value is computed here, independently of the code under test:

- the CIE 1931 2 degree colour-matching functions are colour-science's 1 nm table
  (``colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]``), linearly interpolated with
  ``np.interp`` and 0 outside 360..830 nm; D65 is colour-science's ``SDS_ILLUMINANTS["D65"]``, likewise
  (``np.interp`` holds its 780 nm value to 830 nm, the constant extrapolation the README documents);
- Planck's law is written out below with the exact CODATA 2018 constants;
- integrals over wavelength use a midpoint rule on 0.01 nm cells over 360..830 nm (every kink of the
  integrands -- the 1 nm CMF grid, D65's 5 nm grid, the sample wavelengths used here -- falls on a cell
  edge, so on each cell the integrand is a smooth function; its convergence is asserted in
  :func:`test_reference_integrals_converge`), or, where an exact value is wanted, Simpson's rule on
  each 1 nm cell (exact for the product of two functions linear on the cell);
- geometry is the closed form I cos(theta) / d^2 of a point light (camera pixels cover a patch so
  small that its variation is below the stated tolerances, see :data:`TINY_FOV`).

Mitsuba tests are skipped, with the reason, where no spectral Mitsuba variant is usable.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pytest

import cie_d65

# lightlab.physics.colour imports colour-science with its SciPy warning silenced; import it first so that the
# plain ``import colour`` below finds the module already loaded (and does not warn again)
import lightlab.physics.colour as lc  # noqa: I001
import colour

from lightlab.cli import main
from lightlab.physics.colour import rgb_to_xyz
from lightlab.errors import LightlabError
from lightlab.physics.lights import DirectionalLight, PointLight
from lightlab.render.renderer import Renderer
from lightlab.render.spectral import scene_terms, probe_spectral, render_spectral, scene_nodes
from lightlab.scene import load_scene
from lightlab.scene.schema import AreaLight

# ---------------------------------------------------------------------------------------------
# Independent reference data and integrals
# ---------------------------------------------------------------------------------------------
_CMF_TABLE = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
CMF_WL = np.asarray(_CMF_TABLE.wavelengths, dtype=float)
CMF_VALUES = np.asarray(_CMF_TABLE.values, dtype=float)
_D65 = colour.SDS_ILLUMINANTS["D65"]
D65_WL = np.asarray(_D65.wavelengths, dtype=float)
D65_VALUES = np.asarray(_D65.values, dtype=float)

H_PLANCK = 6.62607015e-34  # J s, CODATA 2018 (exact)
C_LIGHT = 299792458.0  # m/s (exact)
K_BOLTZMANN = 1.380649e-23  # J/K (exact)
K_M = 683.0  # lm/W, the candela's definition


def planck(wavelength_nm, temperature: float) -> np.ndarray:
    """Planck's spectral radiance B(lambda, T) in W/(m^2 sr nm)."""
    lam = np.asarray(wavelength_nm, dtype=float) * 1e-9
    x = H_PLANCK * C_LIGHT / (lam * K_BOLTZMANN * temperature)
    return 2.0 * H_PLANCK * C_LIGHT**2 / lam**5 / np.expm1(x) * 1e-9


def cmf(wavelength_nm) -> np.ndarray:
    """(..., 3) xbar, ybar, zbar: the 1 nm table interpolated linearly, 0 outside 360..830 nm."""
    w = np.asarray(wavelength_nm, dtype=float)
    return np.stack([np.interp(w, CMF_WL, CMF_VALUES[:, i], left=0.0, right=0.0) for i in range(3)], axis=-1)


def d65(wavelength_nm) -> np.ndarray:
    """D65 relative SPD: the CIE's 5 nm table to 830 nm (tests/cie_d65.py), interpolated linearly."""
    return cie_d65.d65(wavelength_nm)


def midpoint_nodes(h: float, lo: float = 360.0, hi: float = 830.0) -> np.ndarray:
    n = int(round((hi - lo) / h))
    return lo + (np.arange(n) + 0.5) * h


MIDPOINT_H = 0.01
"""nm: the midpoint cells. On a cell the integrands are products of functions linear on it times Planck's
law (smooth): the rule errs by h^2/24 of the integrand's curvature. Measured: halving the cells changes
the integrals of this file by at most 1.2e-9 relative (the blackbody times the paint, Y), so they are
within ~1.6e-9 of the exact integrals; D65 and ybar alone (no Planck factor) to 1e-10."""
LAM = midpoint_nodes(MIDPOINT_H)
CMF_AT_LAM = cmf(LAM)


def integral(values: np.ndarray) -> np.ndarray:
    """Midpoint rule over 360..830 nm of values sampled at :data:`LAM` (axis 0)."""
    return np.sum(values, axis=0) * MIDPOINT_H


Y_NORM = float(integral(CMF_AT_LAM[:, 1]))
"""int ybar dl over 360..830 nm (exact here: ybar is linear on every cell, and the midpoint rule is
exact for linear functions)."""


def xyz_relative(spectral_values: np.ndarray) -> np.ndarray:
    """XYZ of a spectrum sampled at :data:`LAM`, relative convention: int s cmf dl / int ybar dl."""
    return integral(spectral_values[:, None] * CMF_AT_LAM) / Y_NORM


def simpson_1nm(f, lo: float, hi: float) -> np.ndarray:
    """Simpson's rule on every 1 nm cell of [lo, hi] (integers): exact when f is, on each cell, a product
    of two linear functions (a quadratic), e.g. a spectrum with integer kinks times the CMFs."""
    a = np.arange(lo, hi)
    b = a + 1.0
    fa, fm, fb = f(a), f(0.5 * (a + b)), f(b)
    return np.sum((fa + 4.0 * fm + fb) / 6.0, axis=0)


# ---------------------------------------------------------------------------------------------
# Tolerances
# ---------------------------------------------------------------------------------------------
ROUNDING_RTOL = 1e-12
"""Two float64 computations of the same closed form or exact quadrature (sums of up to ~1e5 terms,
condition ~1): measured differences 1e-15..1e-13."""

MIDPOINT_RTOL = 1e-8
"""This file's midpoint integrals against an exact value: within ~1.6e-9 (see :data:`MIDPOINT_H`); 1e-8
still catches a change of K_m = 683 in its 7th digit (3e-6), and any wrong table or range (>= 1e-4)."""

GRID_5NM_RTOL = 5e-4
"""lightlab's 5 nm wavelength grid on a 3000 K blackbody times a sampled reflectance (its samples are
nodes, the blackbody is not): the render integrates the nodes' piecewise-linear interpolant, which errs by
~step^2/12 of the spectrum's curvature. Measured against the continuous integral: 3.6e-4 (Y of L), 2.5e-4
(X), 3.3e-4 (Z); on the irradiance alone (no reflectance) 1.4e-4 (Z). The error falls as step^2 (10 nm:
1.5e-3, 2 nm: 6.1e-5, 1 nm: 1.9e-5)."""

GRID_1NM_RTOL = 3e-5
"""The same with ``spectral_step = 1``: measured 1.9e-5 (Z of L), 1.5e-5 (Y)."""

GRID_REFINEMENT = 10.0
"""5 nm -> 1 nm must shrink every channel's error by at least this factor (step^2 predicts 25; measured
17..25 per channel)."""

TINY_FOV = 1e-3
"""Degrees: a camera 1 m above the floor, looking straight down under a light 1 m above it, sees a patch
of half-width 8.7e-6 m; E = I h / (h^2 + r^2)^(3/2) varies over it by 1.5 (r / h)^2 < 1e-10 relative."""

TINY_PATCH_RTOL = 1e-9
"""Pixel values of that camera against the closed form at the patch centre (see :data:`TINY_FOV`)."""

EQUAL_ENERGY_XY_TOL = 1e-6
"""xy of a flat spectrum: the plain sums of the 1 nm CMF table (the test's expected value) differ from
the integral of the linearly interpolated table (the renderer's) by half the end values (xbar(360) / 2 =
6.5e-5 of sum 106.9); that moves xy by 3.8e-7."""

PLANTED_FACTOR = 1.05
"""The planted error in lightlab's scene: a 5 % brighter light (the reference's per-pixel standard error
is 0.5 %; a probe's 0.03 % (E) to 0.07 % (L): measured z 72 on the worst pixel, 120 and 418 on the probes)."""

Z_CRIT = NormalDist().inv_cdf(1.0 - 1e-3 / 2.0)
"""Two-sided z threshold at a false-alarm probability of 1e-3 per test (3.29)."""

# ---------------------------------------------------------------------------------------------
# Scene text helpers
# ---------------------------------------------------------------------------------------------
RED_PAINT_WL = [380.0, 450.0, 500.0, 550.0, 580.0, 600.0, 650.0, 700.0, 780.0]
RED_PAINT = [0.05, 0.06, 0.07, 0.1, 0.3, 0.55, 0.7, 0.72, 0.75]
"""A sampled reflectance (spectral_blackbody's floor)."""


def toml_list(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def down_camera(fov: float = TINY_FOV, width: int = 4, height: int = 4, spp: int = 1) -> str:
    """A camera 1 m above the origin looking straight down."""
    return f"""
[camera]
origin = [0.0, 0.0, 1.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov = {fov!r}
width = {width}
height = {height}
spp = {spp}
"""


def tiny_patch(folder: Path, name: str, intensity: str, kd: str, step: float) -> Path:
    """A point light 2 m above the origin of a Lambertian floor; the tiny-patch camera; two probes:
    under the light (cos = 1, d = 2) and at (0.5, 0, 0) (d^2 = 4.25, cos = 2 / sqrt(4.25))."""
    return write(folder, name, f"""\
name = "{name}"
spectral_step = {step!r}

[[lights]]
type = "point"
position = [0.0, 0.0, 2.0]
intensity = {intensity}

[[shapes]]
name = "floor"
type = "rectangle"
size = [4.0, 4.0]
bsdf = {{ type = "lambert", kd = {kd} }}
{down_camera()}
[[probes]]
name = "under"
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]

[[probes]]
name = "aside"
position = [0.5, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
""")


PROBE_GEOMETRY = {"under": 1.0 / 4.0, "aside": (2.0 / math.sqrt(4.25)) / 4.25}
"""cos(theta) / d^2 at the probes of :func:`tiny_patch`."""

BLACKBODY_T, BLACKBODY_SCALE = 3000.0, 2e-3
BLACKBODY_TOML = f'{{ type = "blackbody", temperature = {BLACKBODY_T!r}, scale = {BLACKBODY_SCALE!r} }}'
RED_PAINT_TOML = f'{{ type = "samples", wavelengths = {toml_list(RED_PAINT_WL)}, values = {toml_list(RED_PAINT)} }}'


def with_step(scene, step: float):
    return dataclasses.replace(scene, spectral_step=step)


def rel_err(got, want) -> np.ndarray:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return np.abs(got - want) / np.abs(want)


# ---------------------------------------------------------------------------------------------
# The reference integrals themselves
# ---------------------------------------------------------------------------------------------
def test_reference_integrals_converge():
    """The midpoint rule of this file: halving the cells changes its integrals by < 2e-9 relative (measured
    1.2e-9; error ~ h^2, so the 0.01 nm rule is within ~1.6e-9 of the exact integral, well inside
    MIDPOINT_RTOL), and int ybar matches the exact trapezoid of the 1 nm table (ybar is linear between
    table entries, where the midpoint rule is exact)."""
    fine = midpoint_nodes(MIDPOINT_H / 2.0)

    def both(f):
        return integral(f(LAM)), np.sum(f(fine), axis=0) * (MIDPOINT_H / 2.0)

    cases = [
        lambda w: (np.interp(w, RED_PAINT_WL, RED_PAINT, left=0.0, right=0.0) * planck(w, 3000.0))[:, None] * cmf(w),
        lambda w: d65(w) * cmf(w)[:, 1],
        lambda w: planck(w, 2700.0)[:, None] * cmf(w),
    ]
    for f in cases:
        a, b = both(f)
        assert np.all(rel_err(a, b) < 2e-9), rel_err(a, b)
    trapezoid = float(np.sum(0.5 * (CMF_VALUES[1:, 1] + CMF_VALUES[:-1, 1])))
    assert abs(Y_NORM - trapezoid) <= ROUNDING_RTOL * trapezoid
    assert 106.85 < Y_NORM < 106.86  # the README's / Mitsuba's "106.857"


# ---------------------------------------------------------------------------------------------
# 1. Loader: spectrum tables
# ---------------------------------------------------------------------------------------------
ALL_TYPES = f"""\
name = "all_types"
checks = ["images"]

[[shapes]]
name = "floor"
type = "rectangle"
size = [4.0, 4.0]
bsdf = {{ type = "lambert", kd = {{ type = "samples", wavelengths = [400.0, 550.0, 700.0], values = [0.1, 0.4, 0.3], scale = 2.0 }} }}

[[shapes]]
name = "lamp"
type = "disk"
center = [0.0, 0.0, 3.0]
normal = [0.0, 0.0, -1.0]
radius = 0.25
bsdf = {{ type = "lambert", kd = 0.0 }}

[[lights]]
type = "point"
position = [0.5, 0.0, 2.0]
intensity = {BLACKBODY_TOML}

[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
irradiance = {{ type = "illuminant", name = "D65", scale = 0.01 }}

[[lights]]
type = "area"
shape = "lamp"
radiance = {{ type = "constant", value = 0.25 }}
{down_camera(fov=30.0)}
"""


def test_each_spectrum_type_parses_to_its_values(tmp_path):
    scene = load_scene(write(tmp_path, "all_types", ALL_TYPES))
    assert scene.is_spectral
    assert scene.spectral_step == 5.0  # the documented default
    keys = {(sc.owner, sc.index, sc.attr): sc.key for sc in scene.spectra}
    assert keys == {("shapes", 0, "kd"): "shapes[0].bsdf.kd",
                    ("lights", 0, "intensity"): "lights[0].intensity",
                    ("lights", 1, "irradiance"): "lights[1].irradiance",
                    ("lights", 2, "radiance"): "lights[2].radiance"}
    roles = {sc.key: sc.role for sc in scene.spectra}
    assert roles["shapes[0].bsdf.kd"] == "reflectance" and roles["lights[0].intensity"] == "emission"

    # samples: linear between the samples, 0 outside, times scale
    kd = scene.spectrum_of("shapes", 0, "kd")
    w = np.array([350.0, 400.0, 475.0, 550.0, 612.5, 700.0, 701.0])
    np.testing.assert_allclose(kd(w), 2.0 * np.interp(w, [400.0, 550.0, 700.0], [0.1, 0.4, 0.3], left=0.0, right=0.0),
                               rtol=ROUNDING_RTOL, atol=0.0)
    # blackbody: Planck on the 1 nm grid 360..830, times scale
    bb = scene.spectrum_of("lights", 0, "intensity")
    np.testing.assert_array_equal(bb.wavelengths, np.arange(360.0, 831.0))
    np.testing.assert_allclose(bb.values, BLACKBODY_SCALE * planck(np.arange(360.0, 831.0), BLACKBODY_T),
                               rtol=ROUNDING_RTOL)
    # D65: the CIE's table on 360..830 nm (100 at 560 nm), times scale
    illum = scene.spectrum_of("lights", 1, "irradiance")
    np.testing.assert_allclose(illum(np.arange(360.0, 781.0)), 0.01 * d65(np.arange(360.0, 781.0)), rtol=ROUNDING_RTOL)
    # beyond 780 nm lightlab continues colour's table with the CIE daylight formula: the published
    # tail's printed digits (1e-5)
    np.testing.assert_allclose(illum(np.arange(781.0, 831.0)), 0.01 * d65(np.arange(781.0, 831.0)), rtol=1e-5)
    assert float(illum(560.0)) == pytest.approx(1.0, rel=ROUNDING_RTOL)
    # constant: the value on 360..830 nm
    const = scene.spectrum_of("lights", 2, "radiance")
    np.testing.assert_array_equal(const(np.array([360.0, 555.5, 830.0])), [0.25, 0.25, 0.25])
    assert isinstance(scene.lights[2], AreaLight)
    # grey or absent colours are not spectra
    assert scene.spectrum_of("shapes", 1, "kd") is None
    assert scene.spectrum_of("shapes", 0, "ks") is None


# -- errors -------------------------------------------------------------------------------------
BAD_BASE = """\
name = "bad"
{top}
[[lights]]
type = "point"
position = [0.0, 0.0, 2.0]
{light}

[[shapes]]
name = "floor"
type = "rectangle"
size = [4.0, 4.0]
bsdf = {{ type = "lambert", kd = {kd} }}
{extra}
[camera]
origin = [0.0, -3.0, 2.0]
target = [0.0, 0.0, 0.0]
width = 4
height = 3
spp = 1

[[probes]]
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
"""

SPECTRAL_LIGHT = f"intensity = {BLACKBODY_TOML}"


def bad_scene(light: str = SPECTRAL_LIGHT, kd: str = "0.5", top: str = "", extra: str = "") -> str:
    return BAD_BASE.format(light=light, kd=kd, top=top, extra=extra)


# id -> (scene text, key path the message names, text of the problem)
BAD_CASES: dict[str, tuple[str, str, str]] = {
    "unknown_spectrum_type": (bad_scene('intensity = { type = "gaussian", mean = 550.0 }'), "lights[0].intensity.type",
                              "unknown value 'gaussian' (allowed: samples, illuminant, blackbody, constant)"),
    "wavelengths_not_increasing": (bad_scene('intensity = { type = "samples", wavelengths = [500.0, 400.0, 600.0], '
                                             'values = [1.0, 1.0, 1.0] }'),
                                   "lights[0].intensity", "wavelengths must increase strictly"),
    "length_mismatch": (bad_scene('intensity = { type = "samples", wavelengths = [400.0, 500.0, 600.0], '
                                  'values = [1.0, 1.0] }'),
                        "lights[0].intensity.values", "must have as many values as wavelengths (3), got 2"),
    "negative_value": (bad_scene('intensity = { type = "samples", wavelengths = [400.0, 500.0, 600.0], '
                                 'values = [1.0, -0.5, 1.0] }'),
                       "lights[0].intensity.values[1]", "must be >= 0, got -0.5"),
    "nan_value": (bad_scene('intensity = { type = "samples", wavelengths = [400.0, 500.0, 600.0], '
                            'values = [1.0, nan, 1.0] }'),
                  "lights[0].intensity.values[1]", "must be a number, got nan"),
    "unknown_illuminant": (bad_scene('intensity = { type = "illuminant", name = "D66" }'), "lights[0].intensity",
                           "unknown illuminant 'D66'"),
    "reflectance_above_one": (bad_scene("intensity = 1.0", kd='{ type = "samples", wavelengths = [400.0, 700.0], '
                                                             'values = [0.5, 1.2] }'),
                              "shapes[0].bsdf.kd",
                              "a reflectance spectrum must lie in [0, 1], its largest value is 1.2"),
    "non_grey_rgb_in_spectral_scene": (bad_scene(kd="[0.2, 0.4, 0.6]"), "shapes[0].bsdf.kd",
                                       "in a spectral scene (some colour is a spectrum) every RGB colour must be grey, "
                                       "got [0.2, 0.4, 0.6]"),
    "analytic_check_in_spectral_scene": (bad_scene(top='checks = ["inverse_square"]'), "checks",
                                         "check 'inverse_square' applies to RGB scenes"),
    "spectral_step_not_allowed": (bad_scene(top="spectral_step = 3.0"), "spectral_step",
                                  "must be one of 1, 2, 5, 10 (nm), got 3"),
    "spectral_step_in_rgb_scene": (bad_scene("intensity = 1.0", top="spectral_step = 5.0"), "spectral_step",
                                   "applies to spectral scenes only"),
    "intensity_and_luminous_intensity": (bad_scene("intensity = 1.0\nluminous_intensity = 100.0"),
                                         "lights[0].luminous_intensity",
                                         "give one of 'intensity' (radiometric) and 'luminous_intensity' "
                                         "(photometric), not both"),
    "spectrum_without_photometric_key": (bad_scene('intensity = 1.0\n'
                                                   'spectrum = { type = "blackbody", temperature = 3000.0 }'),
                                         "lights[0].spectrum",
                                         "'spectrum' gives the spectral shape of 'luminous_intensity'"),
    "photometric_spectrum_not_visible": (bad_scene('luminous_intensity = 100.0\nspectrum = { type = "samples", '
                                                   'wavelengths = [200.0, 300.0], values = [1.0, 1.0] }'),
                                         "lights[0].spectrum", "the spectrum has no visible light"),
    "spectrum_on_ambient_light": (bad_scene(extra='\n[[lights]]\ntype = "ambient"\n'
                                                  'irradiance = { type = "constant", value = 0.1 }\n'),
                                  "lights[1].irradiance", "must be a number or a list of 3 numbers (RGB)"),
    "spectrum_on_fog_colour": (bad_scene(extra='\n[fog]\nmode = "exponential"\ndensity = 0.1\n'
                                               'color = { type = "constant", value = 0.1 }\n'),
                               "fog.color", "must be a number or a list of 3 numbers (RGB)"),
}


def files_under(folder: Path) -> set[Path]:
    return set(folder.rglob("*"))


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_spectral_input_is_one_line_naming_file_and_key(case, tmp_path, capsys):
    text, key, problem = BAD_CASES[case]
    path = write(tmp_path, "bad", text)
    with pytest.raises(LightlabError) as info:
        load_scene(path)
    msg = str(info.value)
    assert "\n" not in msg and "\r" not in msg, msg
    assert msg.startswith(f"{path}: {key}: "), msg
    assert problem in msg, msg

    out_dir = tmp_path / "out"
    out_dir.mkdir()
    before = files_under(tmp_path)
    for argv in (["probe", str(path)], ["render", str(path), "--out", str(out_dir / "x.exr")]):
        status, out, err = run_cli(argv, capsys)
        assert status == 2, (argv, status, out, err)
        assert "Traceback" not in err
        assert err.splitlines() == [f"lightlab: error: {msg}"], err
        assert out == "", out
        assert files_under(tmp_path) == before  # nothing written


def test_good_control_scene_loads_and_runs_through_the_cli(tmp_path, capsys):
    """The bad scenes' template without a defect: the CLI succeeds (so the failures above are the defects')."""
    path = write(tmp_path, "good", bad_scene(top='checks = ["images"]\nspectral_step = 10.0'))
    assert load_scene(path).is_spectral
    status, out, err = run_cli(["probe", str(path)], capsys)
    assert status == 0, err
    assert "probe0" in out
    (tmp_path / "out").mkdir()
    status, out, err = run_cli(["render", str(path), "--out", str(tmp_path / "out" / "x.exr")], capsys)
    assert status == 0, err
    assert (tmp_path / "out" / "x.exr").is_file()


def test_bad_spectrum_in_a_real_process(tmp_path):
    text, key, problem = BAD_CASES["nan_value"]
    path = write(tmp_path, "bad", text)
    before = files_under(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "lightlab", "probe", str(path)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"lightlab: error: {path}: {key}: ") and problem in lines[0], proc.stderr
    assert files_under(tmp_path) == before


# ---------------------------------------------------------------------------------------------
# 2. Scene.at_wavelengths
# ---------------------------------------------------------------------------------------------
AT_WAVELENGTHS = f"""\
name = "at_wavelengths"

[[shapes]]
name = "floor"
type = "rectangle"
size = [4.0, 4.0]
bsdf = {{ type = "lambert", kd = {RED_PAINT_TOML} }}

[[shapes]]
name = "ball"
type = "sphere"
center = [0.0, 0.0, 0.5]
radius = 0.5
bsdf = {{ type = "blinn-phong-exact", exponent = 40.0, kd = 0.3, ks = {{ type = "samples", wavelengths = [400.0, 600.0], values = [0.1, 0.5] }} }}

[[lights]]
type = "point"
position = [1.0, 0.0, 2.0]
intensity = {BLACKBODY_TOML}

[[lights]]
type = "point"
position = [-1.0, 0.0, 2.0]
intensity = 0.7

[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
irradiance = {{ type = "illuminant", name = "D65", scale = 0.01 }}

[[lights]]
type = "ambient"
irradiance = 0.05
"""


def test_at_wavelengths_gives_the_spectra_values_and_keeps_grey_colours(tmp_path):
    scene = load_scene(write(tmp_path, "at_wavelengths", AT_WAVELENGTHS))
    lam = (370.0, 512.25, 700.0)  # 370: below the paint's first sample (0 there); 512.25: between samples
    rgb = scene.at_wavelengths(lam)
    assert not rgb.is_spectral and rgb.spectra == ()
    grid = np.arange(360.0, 831.0)
    want = {
        ("shapes", 0, "kd"): np.interp(lam, RED_PAINT_WL, RED_PAINT, left=0.0, right=0.0),
        ("shapes", 1, "ks"): np.interp(lam, [400.0, 600.0], [0.1, 0.5], left=0.0, right=0.0),
        # the blackbody is Planck on the 1 nm grid, linear between (the README's table)
        ("lights", 0, "intensity"): BLACKBODY_SCALE * np.interp(lam, grid, planck(grid, BLACKBODY_T)),
        ("lights", 2, "irradiance"): 0.01 * d65(lam),
    }
    for (owner, index, attr), values in want.items():
        obj = rgb.lights[index] if owner == "lights" else rgb.shapes[index].bsdf
        np.testing.assert_allclose(getattr(obj, attr), values, rtol=ROUNDING_RTOL, atol=0.0,
                                   err_msg=f"{owner}[{index}].{attr}")
    assert rgb.shapes[0].bsdf.kd[0] == 0.0
    # grey colours and everything else stay as they are
    assert rgb.shapes[1].bsdf.kd == (0.3, 0.3, 0.3) and rgb.shapes[1].bsdf.exponent == 40.0
    assert rgb.lights[1].intensity == (0.7, 0.7, 0.7)
    assert rgb.ambient.irradiance == (0.05, 0.05, 0.05)
    assert rgb.lights[0].position == scene.lights[0].position
    assert isinstance(rgb.lights[0], PointLight) and isinstance(rgb.lights[2], DirectionalLight)
    # the spectral scene itself is unchanged
    assert scene.is_spectral and len(scene.spectra) == 4
    assert scene.at_wavelengths(lam) == rgb


# ---------------------------------------------------------------------------------------------
# 3. The spectral renderer against the continuous integral
# ---------------------------------------------------------------------------------------------
def blackbody_on_paint_expected() -> tuple[np.ndarray, np.ndarray]:
    """Per unit cos/d^2: XYZ of E = int I cmf / int ybar and of L = int R I cmf / (pi int ybar), with the
    continuous Planck I and the paint's linear interpolant R."""
    intensity = BLACKBODY_SCALE * planck(LAM, BLACKBODY_T)
    reflectance = np.interp(LAM, RED_PAINT_WL, RED_PAINT, left=0.0, right=0.0)
    return xyz_relative(intensity), xyz_relative(reflectance * intensity) / math.pi


def test_spectral_render_of_blackbody_on_sampled_reflectance_matches_the_continuous_integral(tmp_path):
    scene = load_scene(tiny_patch(tmp_path, "blackbody_paint", BLACKBODY_TOML, RED_PAINT_TOML, 5.0))
    _, L_unit = blackbody_on_paint_expected()
    want = PROBE_GEOMETRY["under"] * L_unit  # the camera's patch lies under the light
    errors = {}
    for step in (5.0, 1.0):
        image = render_spectral(with_step(scene, step), method="nodes")
        assert image.xyz.shape == (4, 4, 3)
        # the RGB image is the XYZ through Mitsuba's matrix
        np.testing.assert_allclose(rgb_to_xyz(image.radiance), image.xyz, rtol=ROUNDING_RTOL, atol=1e-15)
        # the patch is uniform to the closed form's own variation over it
        assert np.all(rel_err(image.xyz, image.xyz[0, 0]) <= TINY_PATCH_RTOL)
        errors[step] = np.max(rel_err(image.xyz.reshape(-1, 3), want), axis=0)
    assert np.all(errors[5.0] <= GRID_5NM_RTOL), errors
    assert np.all(errors[1.0] <= GRID_1NM_RTOL), errors
    assert np.all(errors[1.0] * GRID_REFINEMENT <= errors[5.0]), errors
    # the default method integrates each term's spectral product on its own breakpoints: no grid error
    terms = render_spectral(scene)
    assert terms.method == "terms" and terms.passes == 1  # one light, one Lambertian shape: one term
    err = np.max(rel_err(terms.xyz.reshape(-1, 3), want), axis=0)
    print(f"terms method: relative error {err}")
    assert np.all(err <= TERMS_RTOL), err


TERMS_RTOL = 3e-5
"""The terms method against the continuous integral (analytic Planck): lightlab's blackbody spectrum is
Planck sampled at 1 nm, whose linear interpolant errs by h^2 (d ln B / d lambda)^2 / 8, about 4e-5 locally
near 400 nm at 3000 K; weighted by the CMFs and the paint, measured 1.4e-5 (Y), 9.7e-6 (X), 1.2e-5 (Z).
The same floor as the 1 nm node rule (1.9e-5): the terms method adds no error of its own beyond the
spectra's own sampling, and is 25x below the 5 nm rule."""


def test_probe_spectral_matches_the_continuous_integral(tmp_path):
    scene = load_scene(tiny_patch(tmp_path, "blackbody_paint", BLACKBODY_TOML, RED_PAINT_TOML, 5.0))
    E_unit, L_unit = blackbody_on_paint_expected()
    errors = {}
    for step in (5.0, 1.0):
        results = probe_spectral(with_step(scene, step))
        assert [r.name for r in results] == ["under", "aside"]
        errs = []
        for r in results:
            g = PROBE_GEOMETRY[r.name]
            errs.append(rel_err(rgb_to_xyz(r.E), g * E_unit))
            errs.append(rel_err(rgb_to_xyz(r.L), g * L_unit))
        errors[step] = np.array(errs)  # (E, L of each probe) x (X, Y, Z)
    assert np.all(errors[5.0] <= GRID_5NM_RTOL), errors
    assert np.all(errors[1.0] <= GRID_1NM_RTOL), errors
    assert np.all(errors[1.0] * GRID_REFINEMENT <= errors[5.0]), errors


# ---------------------------------------------------------------------------------------------
# 4. A narrow sampled line is integrated exactly
# ---------------------------------------------------------------------------------------------
LINE_WL, LINE_VALUES = [695.0, 700.0, 705.0], [0.0, 2.0, 0.0]
LINE_TOML = f'{{ type = "samples", wavelengths = {toml_list(LINE_WL)}, values = {toml_list(LINE_VALUES)} }}'


def test_narrow_line_on_a_10nm_grid_is_integrated_exactly(tmp_path):
    """A triangle 695/700/705 nm (peak 2 W/(sr nm)) with spectral_step 10: its samples are nodes, so the
    render integrates it exactly; the closed form is Simpson's rule on each 1 nm cell (exact: the
    triangle and the CMFs are both linear on every cell)."""
    kd = 0.8
    scene = load_scene(tiny_patch(tmp_path, "line", LINE_TOML, repr(kd), 10.0))

    def triangle(w):
        return np.interp(w, LINE_WL, LINE_VALUES, left=0.0, right=0.0)

    line_xyz = simpson_1nm(lambda w: triangle(w)[:, None] * cmf(w), 690.0, 710.0) / Y_NORM

    # a 10 nm grid without the line's samples would see a hat of twice the triangle's area at 700 nm:
    # exactness here can only come from the sample nodes
    def hat(w):
        return np.interp(w, [690.0, 700.0, 710.0], [0.0, 2.0, 0.0])

    bare = simpson_1nm(lambda w: hat(w)[:, None] * cmf(w), 690.0, 710.0) / Y_NORM
    assert np.all(bare[:2] > 1.5 * line_xyz[:2])

    scale = float(np.max(line_xyz))  # zbar is 0 at 700 nm: Z is compared absolutely, against Y
    for r in probe_spectral(scene):
        g = PROBE_GEOMETRY[r.name]
        np.testing.assert_allclose(rgb_to_xyz(r.E), g * line_xyz, rtol=ROUNDING_RTOL, atol=ROUNDING_RTOL * g * scale)
        np.testing.assert_allclose(rgb_to_xyz(r.L), kd / math.pi * g * line_xyz, rtol=ROUNDING_RTOL,
                                   atol=ROUNDING_RTOL * g * scale)
    want = kd / math.pi * PROBE_GEOMETRY["under"] * line_xyz
    for method in ("nodes", "terms"):  # per-wavelength nodes, and the exact term integrals
        image = render_spectral(scene, method=method)
        np.testing.assert_allclose(image.xyz.reshape(-1, 3), np.broadcast_to(want, (16, 3)), rtol=TINY_PATCH_RTOL,
                                   atol=TINY_PATCH_RTOL * float(np.max(want)))
        if method == "nodes":
            assert image.nodes == 50  # 48 grid nodes + 695 and 705 (700 is on the grid)
    assert {695.0, 700.0, 705.0} <= set(scene_nodes(scene).tolist())


MIXED_SCENE = """\
name = "mixed"
spectral_step = 1.0

[[shapes]]
name = "lamp"
type = "rectangle"
center = [0.0, 0.0, 1.5]
normal = [0.3, 0.0, -1.0]
size = [0.6, 0.4]
bsdf = { type = "lambert", kd = 0.3 }

[[lights]]
type = "area"
shape = "lamp"
radiance = { type = "illuminant", name = "A", scale = 0.01 }
samples = 6

[[lights]]
type = "spot"
position = [1.0, -1.0, 2.0]
target = [0.3, -0.2, 0.0]
intensity = { type = "blackbody", temperature = 4500.0, scale = 1e-3 }

[[lights]]
type = "ambient"
irradiance = 0.05

[[shapes]]
name = "floor"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [4.0, 4.0]
bsdf = { type = "lambert", kd = { type = "samples", wavelengths = [400.0, 550.0, 700.0], values = [0.2, 0.6, 0.3] } }

[[shapes]]
name = "ball"
type = "sphere"
center = [0.2, 0.3, 0.35]
radius = 0.35
bsdf = { type = "modified-phong", exponent = 20.0, kd = { type = "samples", wavelengths = [380.0, 480.0, 780.0], values = [0.1, 0.5, 0.1] }, ks = { type = "samples", wavelengths = [380.0, 780.0], values = [0.3, 0.1] } }

[fog]
mode = "linear"
start = 2.0
end = 6.0
color = 0.02

[camera]
origin = [0.0, -3.0, 2.5]
target = [0.0, 0.2, 0.5]
up = [0.0, 0.0, 1.0]
fov = 55.0
width = 12
height = 9
spp = 1
"""


def test_terms_and_nodes_agree_on_a_scene_with_every_kind_of_term(tmp_path):
    """The two spectral methods are independent computations: per-wavelength radiance at 1 nm nodes
    integrated against the CMFs, and geometric factors times exactly integrated spectral products. A scene
    with an area light seen directly (the emission term, subtracted from the channels it lights), a spot,
    ambient light, linear fog with a colour, shadows, and a sampled diffuse and specular BRDF: they agree to
    1e-8 of the image's largest value: every spectrum here is piecewise linear on the 1 nm grid (the
    samples, illuminant A and the blackbody as lightlab holds them), so both integrate the same functions
    except that products of two such are quadratic within a 1 nm cell (nodes: linear through the products;
    terms: sampled on the union of breakpoints): measured 6.4e-11. A missing or doubled term (the emission
    not subtracted: the lamp's pixels off by a factor of 2; the fog colour dropped: 1e-2) is >= 1e-2."""
    scene = load_scene(write(tmp_path, "mixed", MIXED_SCENE))
    kinds = {t.kind for t in scene_terms(scene)}
    assert kinds == {"kd", "ks", "emission", "fog"}
    terms = render_spectral(scene, method="terms")
    nodes = render_spectral(scene, method="nodes")
    assert terms.passes < nodes.passes
    scale = float(np.max(np.abs(nodes.xyz)))
    diff = float(np.max(np.abs(terms.xyz - nodes.xyz))) / scale
    print(f"terms vs 1 nm nodes: {diff:.2e} of the image maximum; passes {terms.passes} vs {nodes.passes}")
    assert diff <= 1e-8


UNSHADOWED_SPECULAR_SCENE = """\
name = "unshadowed"
spectral_step = 10.0
shadows = false
[[shapes]]
name = "lamp"
type = "rectangle"
center = [0.0, 0.0, 0.05]
normal = [0.0, 0.0, -1.0]
size = [1.0, 1.0]
bsdf = { type = "lambert", kd = 0.0 }
[[shapes]]
name = "ball"
type = "sphere"
center = [1.5, 0.0, 0.5]
radius = 0.4
bsdf = { type = "lambert", kd = 0.5 }
[[shapes]]
name = "floor"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [4.0, 4.0]
bsdf = { type = "phong", kd = { type = "samples", wavelengths = [400.0, 550.0, 700.0], values = [0.2, 0.6, 0.4] }, ks = 0.3, exponent = 10.0 }
[[lights]]
type = "area"
shape = "lamp"
radiance = { type = "constant", value = 0.5 }
[camera]
origin = [0.0, -3.0, 2.0]
target = [0.0, 0.0, 0.0]
fov = 60.0
width = 6
height = 5
spp = 4
"""


def test_terms_do_not_depend_on_how_they_share_passes(tmp_path):
    """An area light over a receiver with a specular part and no possible occluder (shadows off): the renderer
    integrates it by quadrature because of the specular part. A pass carrying that receiver's kd term without its
    ks term would see a Lambertian receiver and use the closed form instead (2.9e-3 apart with D65 light, at 16
    samples); kd and ks of one (light, shape) share a pass, so the terms agree with the per-wavelength render.
    Every spectrum here is piecewise linear with its breakpoints on the 10 nm nodes (a flat lamp, a sampled kd
    at 400/550/700 nm), so both methods are exact: 1e-8 as above."""
    scene = load_scene(write(tmp_path, "unshadowed", UNSHADOWED_SPECULAR_SCENE))
    terms = render_spectral(scene, method="terms")
    nodes = render_spectral(scene, method="nodes")
    diff = float(np.max(np.abs(terms.xyz - nodes.xyz))) / float(np.max(np.abs(nodes.xyz)))
    assert diff <= 1e-8, diff


def test_clamp_is_refused_for_spectral_scenes(tmp_path):
    # the seed's clamp acts per RGB channel: no spectral meaning; refused at load and by the renderer
    with pytest.raises(LightlabError, match="clamp"):
        load_scene(write(tmp_path, "clamped", "clamp = 1.0\n" + MIXED_SCENE))
    scene = load_scene(write(tmp_path, "mixed", MIXED_SCENE))
    with pytest.raises(ValueError, match="clamp"):
        render_spectral(dataclasses.replace(scene, clamp=1.0))


BOX_TOML = '{ type = "samples", wavelengths = [500.0, 600.0], values = [1.0, 1.0] }'


def test_sampled_spectrum_with_nonzero_ends_is_integrated_exactly(tmp_path):
    """A box 500-600 nm (1 W/(sr nm)): its samples are nodes and it is constant between them, so, like the
    line above, the only correct result is the exact integral int_500^600 cmf / int ybar."""
    scene = load_scene(tiny_patch(tmp_path, "box", BOX_TOML, "1.0", 5.0))
    box_xyz = simpson_1nm(cmf, 500.0, 600.0) / Y_NORM
    for r in probe_spectral(scene):
        # 1e-6: room for any representation of the jump (e.g. extra nodes within 1e-4 nm of the ends);
        # the ramp errs by 2.8e-2 (Y)
        np.testing.assert_allclose(rgb_to_xyz(r.E), PROBE_GEOMETRY[r.name] * box_xyz, rtol=1e-6)


# ---------------------------------------------------------------------------------------------
# 5. The seed's RGB facts, and the achromatic points
# ---------------------------------------------------------------------------------------------
RGB_SCENE = """\
name = "rgb"

[[lights]]
type = "point"
position = [0.6, -0.3, 1.6]
intensity = {intensity}

[[shapes]]
name = "floor"
type = "rectangle"
size = [6.0, 6.0]
bsdf = {{ type = "lambert", kd = {kd} }}

[camera]
origin = [0.0, -2.5, 2.0]
target = [0.0, 0.0, 0.0]
width = 8
height = 6
spp = 1

[[probes]]
name = "origin"
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]

[[probes]]
name = "off"
position = [-0.7, 0.5, 0.0]
view = [0.3, 0.0, 1.0]
"""
RGB_LIGHT_POSITION = np.array([0.6, -0.3, 1.6])


def rgb_scene(tmp_path, intensity: str, kd: str):
    return load_scene(write(tmp_path, "rgb", RGB_SCENE.format(intensity=intensity, kd=kd)))


def point_geometry(p) -> float:
    """cos(theta) / d^2 at floor point p (normal +z) from the RGB scene's light."""
    to_light = RGB_LIGHT_POSITION - np.asarray(p, dtype=float)
    d2 = float(to_light @ to_light)
    return to_light[2] / math.sqrt(d2) / d2


def test_yellow_light_on_a_blue_surface_reflects_exactly_nothing(tmp_path):
    scene = rgb_scene(tmp_path, "[1.0, 1.0, 0.0]", "[0.0, 0.0, 0.8]")
    image = Renderer(scene).render().radiance
    assert np.all(image == 0.0)
    assert all(np.all(r.L == 0.0) for r in Renderer(scene).probes())
    # positive control: the same scene under white light is blue and lit in every pixel
    white = Renderer(rgb_scene(tmp_path, "1.0", "[0.0, 0.0, 0.8]")).render().radiance
    assert np.all(white[..., 2] > 0.0) and np.all(white[..., :2] == 0.0)


def test_rgb_light_and_kd_multiply_channel_by_channel(tmp_path):
    intensity, kd = np.array([0.5, 1.0, 2.0]), np.array([0.2, 0.4, 0.6])
    scene = rgb_scene(tmp_path, toml_list(intensity), toml_list(kd))
    for r in Renderer(scene).probes():
        g = point_geometry(r.position)
        np.testing.assert_allclose(r.E, intensity * g, rtol=ROUNDING_RTOL, atol=0.0)
        np.testing.assert_allclose(r.L, kd * intensity * g / math.pi, rtol=ROUNDING_RTOL, atol=0.0)
    # in the image the geometry is common to the channels: L_c / (kd_c I_c) is one number per pixel
    image = Renderer(scene).render().radiance
    per_channel = image / (kd * intensity)
    assert np.all(per_channel > 0.0)
    assert np.all(rel_err(per_channel, per_channel[..., 1:2]) <= ROUNDING_RTOL)


def test_flat_spectrum_on_grey_is_equal_energy_white(tmp_path):
    kd = 0.5
    scene = load_scene(tiny_patch(tmp_path, "flat", '{ type = "constant", value = 1.0 }', repr(kd), 5.0))
    sums = CMF_VALUES.sum(axis=0)
    xy_e = sums[:2] / sums.sum()
    xyz = render_spectral(scene).xyz
    xy = xyz[..., :2] / xyz.sum(axis=-1, keepdims=True)
    assert np.all(np.abs(xy - xy_e) <= EQUAL_ENERGY_XY_TOL), (xy[0, 0], xy_e)
    # and a flat spectrum of 1 has Y = 1 (the relative convention): Y = kd I cos / (pi d^2) exactly
    for r in probe_spectral(scene):
        g = PROBE_GEOMETRY[r.name]
        assert rgb_to_xyz(r.L)[1] == pytest.approx(kd * g / math.pi, rel=ROUNDING_RTOL)
        assert rgb_to_xyz(r.E)[1] == pytest.approx(g, rel=ROUNDING_RTOL)


def test_rgb_grey_scene_is_d65_white(tmp_path):
    scene = rgb_scene(tmp_path, "1.0", "0.5")
    image = Renderer(scene).render().radiance
    lit = image[..., 1] > 0
    assert lit.all()
    xy = lc.XYZ_to_xy(lc.linear_sRGB_to_XYZ(image))
    np.testing.assert_allclose(xy, np.broadcast_to([0.3127, 0.3290], xy.shape), rtol=0.0, atol=ROUNDING_RTOL)


# ---------------------------------------------------------------------------------------------
# 6. Photometric input
# ---------------------------------------------------------------------------------------------
def k_d65() -> float:
    """Luminous efficacy of D65 over 360..830 nm: 683 int D65 ybar / int D65."""
    s = d65(LAM)
    return K_M * float(integral(s * CMF_AT_LAM[:, 1])) / float(integral(s))


def luminous(spectrum) -> float:
    """683 int s ybar dl of a scene spectrum (its samples, linear between them, 0 outside)."""
    s = np.interp(LAM, spectrum.wavelengths, spectrum.values, left=0.0, right=0.0)
    return K_M * float(integral(s * CMF_AT_LAM[:, 1]))


def test_photometric_point_is_100_cd_of_d65_white():
    k = k_d65()
    assert round(k, 1) == 184.4  # the README's K_D65
    (light,) = load_scene("photometric_point").lights
    # 1e-7: lightlab's D65 past 780 nm is the CIE daylight formula, equal to the published tail to its printed
    # digits (1e-5 there, where ybar is below 1e-4 of its peak): K_D65 moves by 2e-8; a wrong K_m digit is 3e-6
    np.testing.assert_allclose(light.intensity, 100.0 / k, rtol=1e-7)


PHOTOMETRIC = """\
name = "photometric_spectra"
spectral_step = 1.0      # the spectra's kinks are all 1 nm nodes: the probes are exact
shadows = false          # the lamp hangs over the probe; without shadows its disk has a closed form

[[shapes]]
name = "floor"
type = "rectangle"
size = [6.0, 6.0]
bsdf = { type = "lambert", kd = 0.5 }

[[shapes]]
name = "lamp"
type = "disk"
center = [1.0, 0.0, 1.0]
normal = [0.0, 0.0, -1.0]
radius = 0.2
bsdf = { type = "lambert", kd = 0.0 }

[[lights]]
type = "point"
position = [0.0, 0.0, 2.0]
luminous_intensity = 50.0
spectrum = { type = "blackbody", temperature = 2700.0 }

[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
illuminance = 20.0
spectrum = { type = "constant", value = 1.0 }

[[lights]]
type = "area"
shape = "lamp"
luminance = 500.0
# zero at both ends: see test_sampled_spectrum_with_nonzero_ends_is_integrated_exactly
spectrum = { type = "samples", wavelengths = [440.0, 450.0, 550.0, 650.0, 660.0], values = [0.0, 0.2, 1.0, 0.4, 0.0] }

[[probes]]
name = "floor"
position = [1.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]

[[probes]]
name = "lamp"
position = [1.0, 0.0, 1.0]
view = [0.0, 0.0, -1.0]
"""


def test_photometric_values_with_spectra_are_honoured(tmp_path):
    scene = load_scene(write(tmp_path, "photometric", PHOTOMETRIC))
    assert scene.is_spectral
    point = scene.spectrum_of("lights", 0, "intensity")
    sun = scene.spectrum_of("lights", 1, "irradiance")
    lamp = scene.spectrum_of("lights", 2, "radiance")
    # the shapes are the given ones
    ratio = np.asarray(point.values) / planck(point.wavelengths, 2700.0)
    assert np.all(rel_err(ratio, ratio[0]) <= ROUNDING_RTOL)
    np.testing.assert_allclose(sun.values, 20.0 / (K_M * Y_NORM), rtol=ROUNDING_RTOL)
    np.testing.assert_array_equal(lamp.wavelengths, [440.0, 450.0, 550.0, 650.0, 660.0])
    np.testing.assert_allclose(np.asarray(lamp.values) / lamp.values[2], [0.0, 0.2, 1.0, 0.4, 0.0], rtol=ROUNDING_RTOL)
    # scaled so that K_m int S V dl is the stated cd, lx and cd/m^2
    assert luminous(point) == pytest.approx(50.0, rel=MIDPOINT_RTOL)
    assert luminous(sun) == pytest.approx(20.0, rel=MIDPOINT_RTOL)
    assert luminous(lamp) == pytest.approx(500.0, rel=MIDPOINT_RTOL)

    # and the renderer delivers them: E_v = K_m int E_l V dl = K_m Y_rel int ybar
    probes = {r.name: r for r in probe_spectral(scene)}
    cos, d2 = 2.0 / math.sqrt(5.0), 5.0
    disk = 500.0 * math.pi * 0.2**2 / (1.0 + 0.2**2)  # on the disk's axis, 1 m below it
    E_v = 50.0 * cos / d2 + 20.0 + disk
    # (spectral_step 1: every kink of these spectra is a node, so the render is exact; measured 4e-16)
    floor = probes["floor"]
    assert K_M * Y_NORM * rgb_to_xyz(floor.E)[1] == pytest.approx(E_v, rel=ROUNDING_RTOL)
    assert K_M * Y_NORM * rgb_to_xyz(floor.L)[1] == pytest.approx(0.5 / math.pi * E_v, rel=ROUNDING_RTOL)
    # seen on the lamp itself: L = Le (kd = 0), 500 cd/m^2
    assert K_M * Y_NORM * rgb_to_xyz(probes["lamp"].L)[1] == pytest.approx(500.0, rel=ROUNDING_RTOL)


PHOTOMETRIC_GREY_IN_SPECTRAL = """\
name = "photometric_grey"

[[lights]]
type = "point"
position = [0.0, 0.0, 1.0]
luminous_intensity = 100.0

[[shapes]]
name = "floor"
type = "rectangle"
size = [4.0, 4.0]
bsdf = { type = "lambert", kd = { type = "constant", value = 0.5 } }

[[probes]]
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
"""


def test_photometric_grey_light_in_a_spectral_scene_is_refused(tmp_path):
    # a grey light in a spectral scene is a flat spectrum per nm; a photometric value without its spectral
    # shape (the RGB D65-white assumption) cannot become one: one clear line naming the key, not a silent x398
    path = write(tmp_path, "photometric_grey", PHOTOMETRIC_GREY_IN_SPECTRAL)
    with pytest.raises(LightlabError) as info:
        load_scene(path)
    msg = str(info.value)
    assert "\n" not in msg and "luminous_intensity" in msg and "spectrum" in msg


# ---------------------------------------------------------------------------------------------
# 7. Mitsuba's spectral variant
# ---------------------------------------------------------------------------------------------
def _usable_mitsuba() -> tuple[list[str], str]:
    from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

    m = probe_mitsuba()
    llvm = probe_llvm() if m.version else None
    usable = usable_variants(m, llvm) if llvm is not None else []
    why = m.message + (f"; {llvm.message}" if llvm is not None else "")
    return usable, why


USABLE, _WHY = _usable_mitsuba()
needs_spectral_mitsuba = pytest.mark.skipif(
    not any("spectral" in v and "polarized" not in v for v in USABLE),
    reason=f"no usable spectral Mitsuba variant ({_WHY}; usable: {USABLE})")
needs_llvm_spectral = pytest.mark.skipif(
    "llvm_ad_spectral" not in USABLE,
    reason=f"the 1e6-sample bias measurement needs llvm_ad_spectral ({_WHY}; usable: {USABLE})")

FLAT_PASSES = 256
"""Passes of render.PASS_SPP (4096) samples: 1,048,576 radiancemeter samples. The per-sample spread of Y
of a flat spectrum (Mitsuba's wavelength sampling) is measured at 3.1 % of its mean, so the standard error
is 3e-5 of Y: the 1.0e-3 bias stands ~33 standard errors from 1."""

FLAT = """\
name = "flat"

[[lights]]
type = "point"
position = [0.0, 0.0, 2.0]
intensity = { type = "constant", value = 1.0 }

[[shapes]]
name = "floor"
type = "rectangle"
size = [4.0, 4.0]
bsdf = { type = "lambert", kd = 1.0 }

[[probes]]
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
"""


def mitsuba_ybar_integral(mi) -> float:
    """int Mitsuba's cie1931_y over 360..830 nm: its table is 95 values at 5 nm, linear between them, so
    the trapezoid rule on those 95 nodes is exact."""
    nodes = np.linspace(360.0, 830.0, 95)
    y = np.array(mi.cie1931_y(mi.Float(nodes.astype(np.float32))), dtype=np.float64).reshape(-1)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(nodes)))


@needs_llvm_spectral
@pytest.mark.mitsuba
def test_mitsuba_spectral_y_bias(tmp_path):
    from lightlab.mitsuba_bridge import translate
    from lightlab.mitsuba_bridge.render import PASS_SPP, spectral_y_bias
    from lightlab.mitsuba_bridge.runtime import mitsuba

    mi = mitsuba("llvm_ad_spectral", spectral=True)
    bias = mitsuba_ybar_integral(mi) * float(mi.MI_CIE_Y_NORMALIZATION)
    # the bridge's factor is this integral times MI_CIE_Y_NORMALIZATION (float32 table lookups: 1e-6)
    assert spectral_y_bias(mi) == pytest.approx(bias, rel=1e-6)
    assert abs(bias - 1.0010) < 5e-5  # the documented 1.0010

    scene = load_scene(write(tmp_path, "flat", FLAT))
    (probe,) = scene.probes
    d = translate.probe_scene_dict(mi, scene, probe, PASS_SPP, irradiance=False)
    assert d["light_0"]["intensity"]["type"] == "irregular"
    assert d["shape_0"]["bsdf"]["reflectance"] == {"type": "uniform", "value": 1.0}
    loaded = mi.load_dict(d)
    assert list(loaded.integrator().aov_names()) == ["nested.X", "nested.Y", "nested.Z",
                                                     "m2_nested.X", "m2_nested.Y", "m2_nested.Z"]
    acc = np.zeros(9)
    for seed in range(FLAT_PASSES):
        img = np.array(mi.render(loaded, seed=seed), dtype=np.float64).reshape(-1)
        assert img.size == 9  # R, G, B, then the moments' X, Y, Z and X^2, Y^2, Z^2
        acc += img
    acc /= FLAT_PASSES  # equal passes: the mean of the pass means is the mean of all samples
    y, y2 = acc[4], acc[7]
    n = FLAT_PASSES * PASS_SPP
    se = math.sqrt(max(y2 - y * y, 0.0) / n)
    assert 0.0 < se < 1e-4 * y  # the budget reaches the precision the test needs
    closed = 1.0 * 1.0 / (math.pi * 2.0**2)  # rho I cos / (pi d^2) per nm; a flat spectrum has Y = that
    z_with_bias = (y - bias * closed) / se
    z_without = (y - closed) / se
    assert abs(z_with_bias) < Z_CRIT, (y / closed, bias, z_with_bias)
    assert z_without > Z_CRIT, (y / closed, z_without)  # the bias is real: raw Mitsuba is brighter

    # RGB variants carry no such factor
    assert spectral_y_bias(mitsuba("llvm_ad_rgb")) == 1.0


VALIDATE = f"""\
name = "tiny_spectral"
checks = ["images"]

[[lights]]
type = "point"
position = [0.4, -0.3, 1.5]
intensity = {BLACKBODY_TOML}

[[shapes]]
name = "floor"
type = "rectangle"
size = [3.0, 3.0]
bsdf = {{ type = "lambert", kd = {RED_PAINT_TOML} }}

[camera]
origin = [0.0, -2.0, 1.5]
target = [0.0, 0.0, 0.0]
fov = 40.0
width = 8
height = 6
spp = 4

[[probes]]
name = "under"
position = [0.4, -0.3, 0.0]
view = [0.0, 0.0, 1.0]

[[probes]]
name = "oblique"
position = [-0.5, 0.4, 0.0]
view = [0.0, -0.6, 0.8]
"""


@needs_spectral_mitsuba
@pytest.mark.mitsuba
def test_tiny_spectral_scene_validates_and_a_brighter_light_fails(tmp_path):
    from lightlab.checks.validation import validate_scene

    refs = tmp_path / "refs"
    scene = load_scene(write(tmp_path, "tiny_spectral", VALIDATE))
    v = validate_scene(scene, refs=refs)
    assert v.analytic_only is None
    (r,) = v.images
    assert r.reference_status.startswith("rendered")
    assert r.comparison.passed, r.comparison.summary()
    assert float(np.min(r.mitsuba[..., 1])) > 0.0  # every pixel sees the lit floor
    assert len(v.probes) == 4
    assert all(p.passed and p.method.startswith("z-test") for p in v.probes), \
        [(p.name, p.quantity, p.z) for p in v.probes]
    assert any("spectral scene" in n for n in v.notes)

    # 5 % more light in lightlab's scene only (same file, same hash: the cached reference is used)
    brighter = dataclasses.replace(scene, spectra=tuple(
        dataclasses.replace(sc, spectrum=sc.spectrum.scaled(PLANTED_FACTOR)) if sc.owner == "lights" else sc
        for sc in scene.spectra))
    v2 = validate_scene(brighter, refs=refs)
    (r2,) = v2.images
    assert r2.reference_status == "cached" and v2.probe_reference_status == "cached"
    c = r2.comparison
    assert not c.passed and c.rejected > 0.9 * c.total, c.summary()
    assert float(np.median(c.z)) > 0.0  # lightlab is the brighter one
    assert not any(p.passed for p in v2.probes), [(p.name, p.quantity, p.z) for p in v2.probes]
    assert all(p.rel_error == pytest.approx(PLANTED_FACTOR - 1.0, abs=0.01) for p in v2.probes)


ROUND_TRIP_SPECTRA = [
    lc.Spectrum.from_samples(LINE_WL, LINE_VALUES),
    lc.Spectrum.from_samples([380.5, 512.25, 700.125], [1.0 / 3.0, 2.0 / 7.0, 1e-5 / 3.0]),
    lc.Spectrum.blackbody(2700.0, 2e-3),
    lc.Spectrum.illuminant("D65", 0.01),
]
SEVEN_DIGITS = 5e-7
"""Values go to Mitsuba as 7 significant digits: half a unit of the 7th digit is <= 5e-7 relative."""


@pytest.mark.parametrize("scale", [1.0, 1.05])
def test_spectrum_dict_round_trips(scale):
    from lightlab.mitsuba_bridge.translate import spectrum_dict

    for s in ROUND_TRIP_SPECTRA:
        d = spectrum_dict(s, scale)
        assert d["type"] == "irregular" and set(d) == {"type", "wavelengths", "values"}
        wl = [float(x) for x in d["wavelengths"].split(",")]
        values = np.array([float(x) for x in d["values"].split(",")])
        assert wl == list(s.wavelengths)  # every wavelength here has <= 9 significant digits: exact
        want = scale * np.asarray(s.values)
        assert np.all(np.abs(values - want) <= SEVEN_DIGITS * want), s.label


@needs_spectral_mitsuba
@pytest.mark.mitsuba
def test_spectrum_dict_evaluates_in_mitsuba_as_in_lightlab():
    """Mitsuba's irregular spectrum is linear between the samples and 0 outside, lightlab's rule."""
    import drjit as dr

    from lightlab.mitsuba_bridge.runtime import mitsuba
    from lightlab.mitsuba_bridge.translate import spectrum_dict

    mi = mitsuba(spectral=True)
    for s in ROUND_TRIP_SPECTRA[:2]:
        tex = mi.load_dict(spectrum_dict(s, 1.5))
        lo, hi = s.wavelengths[0], s.wavelengths[-1]
        w = np.concatenate([[lo - 5.0, lo - 0.5], np.linspace(lo, hi, 41), [hi + 0.5, hi + 5.0]])
        si = dr.zeros(mi.SurfaceInteraction3f, w.size)
        f = mi.Float(w.astype(np.float32))
        si.wavelengths = mi.Spectrum(f, f, f, f)
        got = np.array(tex.eval(si), dtype=np.float64)[0]
        want = 1.5 * np.interp(w.astype(np.float32), s.wavelengths, s.values, left=0.0, right=0.0)
        # float32 evaluation (1e-7 relative) on top of the 7-digit values
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6 * float(np.max(want)))
        assert got[0] == got[1] == got[-1] == got[-2] == 0.0


# ---------------------------------------------------------------------------------------------
# 8. Cached references know about derived colours
# ---------------------------------------------------------------------------------------------
def test_content_hash_covers_derived_colours(monkeypatch):
    """A reference is stale when its scene's content hash changes. Colours lightlab derives (a photometric
    value's W/sr, a spectrum table's samples) enter that hash through the explicit
    ``DERIVATION_VERSION`` (bumped with any change of how they are derived), not as floats computed at
    run time (whose last bits depend on the CPU); literal RGB scenes keep the plain hash of their file
    bytes. tests/scene/test_content_hash.py checks the recipe in detail."""
    import hashlib

    import lightlab.physics.photometry as photometry
    import lightlab.scene.loader as loader
    from lightlab.scene.loader import REFERENCE_SCENES_DIR

    import tomllib

    rgb = load_scene("lambert_sphere")
    raw = loader.canonical_render_text(tomllib.loads((REFERENCE_SCENES_DIR / "lambert_sphere.toml").read_text()))
    assert rgb.content_hash == hashlib.sha256(hashlib.sha256(raw).digest()).hexdigest()

    before = load_scene("photometric_point").content_hash
    monkeypatch.setattr(photometry, "K_D65", photometry.K_D65 * 1.001)
    assert load_scene("photometric_point").content_hash == before  # floats do not enter the hash
    monkeypatch.setattr(loader, "DERIVATION_VERSION", loader.DERIVATION_VERSION + 1)
    assert load_scene("photometric_point").content_hash != before  # the version does
    assert load_scene("lambert_sphere").content_hash == rgb.content_hash
