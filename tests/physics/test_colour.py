"""Tests of lightlab.physics.colour against published CIE / IEC values and integrals computed here.

Expected values come from CIE 015:2018 and IEC 61966-2-1 (four or five published decimals),
from colour-science's own functions (an independent path), or from brute-force integration
written in this file (a 0.01 nm midpoint rule over np.interp of the raw tables).
"""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import lightlab.physics.colour as lc
from lightlab.physics.colour import (
    CMF_RANGE,
    D65_XY,
    GAMUT_TOLERANCE,
    SRGB_PRIMARIES_XY,
    Y_NORMALISATION,
    GamutCheck,
    Spectrum,
    XYZ_to_linear_sRGB,
    XYZ_to_xy,
    cmf,
    gamut_check,
    linear_sRGB_to_XYZ,
    node_weights,
    planck_radiance,
    sRGB_encode,
    spectral_locus_wavelengths,
    spectral_locus_xy,
    spectral_nodes,
    spectrum_to_XYZ,
    xy_to_XYZ,
)

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour-science's SciPy notice, if lightlab.physics.colour did not already import it
    import colour

import cie_d65

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")  # no overflow / invalid-value warnings

REPO = Path(__file__).resolve().parents[2]

# Independent data for the brute-force integrals: the raw 1 nm CIE 1931 table from colour-science.
_TABLE = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
TABLE_WL = np.asarray(_TABLE.wavelengths, dtype=float)
TABLE_CMF = np.asarray(_TABLE.values, dtype=float)

# CODATA 2018 exact constants, written here again (not taken from the module under test).
H, C, K_B = 6.62607015e-34, 299792458.0, 1.380649e-23
WIEN_B = 2.897771955e-3  # m K, CODATA 2018 Wien wavelength displacement law constant (10 digits)

D65_PUBLISHED = (0.3127, 0.3290)  # CIE 015:2018, D65 white point, 4 decimals
E_PUBLISHED = (1 / 3, 1 / 3)  # equal-energy illuminant E
SRGB_PRIMARIES_PUBLISHED = ((0.64, 0.33), (0.30, 0.60), (0.15, 0.06))  # IEC 61966-2-1
IEC_RGB_TO_XYZ = np.array([  # IEC 61966-2-1, four decimals
    [0.4124, 0.3576, 0.1805],
    [0.2126, 0.7152, 0.0722],
    [0.0193, 0.1192, 0.9505],
])
MITSUBA_RGB_TO_XYZ = np.array([  # Mitsuba 3, include/mitsuba/core/spectrum.h, srgb_to_xyz
    [0.412453, 0.357580, 0.180423],
    [0.212671, 0.715160, 0.072169],
    [0.019334, 0.119193, 0.950227],
])


def planck_here(wavelength_nm: np.ndarray, T: float) -> np.ndarray:
    """Planck's law, W m^-2 sr^-1 nm^-1, written out again for the tests."""
    lam = np.asarray(wavelength_nm, dtype=float) * 1e-9
    return 2 * H * C**2 / lam**5 / np.expm1(H * C / (lam * K_B * T)) * 1e-9


def brute_force_XYZ(fn, lo: float = 360.0, hi: float = 830.0, step: float = 0.01) -> np.ndarray:
    """int fn(l) cmf(l) dl over [lo, hi] by the midpoint rule, cmf = np.interp of the raw table."""
    n = int(math.ceil((hi - lo) / step))
    h = (hi - lo) / n
    lam = lo + h * (np.arange(n) + 0.5)
    bar = np.stack([np.interp(lam, TABLE_WL, TABLE_CMF[:, i]) for i in range(3)], axis=-1)
    return h * (fn(lam)[:, None] * bar).sum(axis=0)


def xyz_from_xy(x: float, y: float) -> np.ndarray:
    return np.array([x / y, 1.0, (1 - x - y) / y])


def npm_here(primaries, white) -> np.ndarray:
    """Normalised primary matrix built here: columns = primaries' XYZ scaled so white has Y = 1."""
    P = np.stack([xyz_from_xy(*p) for p in primaries], axis=-1)
    S = np.linalg.solve(P, xyz_from_xy(*white))
    return P * S


# -- constants -------------------------------------------------------------------------------------
def test_constants_are_the_published_values():
    assert CMF_RANGE == (360.0, 830.0)
    # D65_XY is colour's CCS_ILLUMINANTS entry: CIE's four decimals exactly
    assert D65_XY.tolist() == list(D65_PUBLISHED)
    assert SRGB_PRIMARIES_XY.tolist() == [list(p) for p in SRGB_PRIMARIES_PUBLISHED]
    with pytest.raises(ValueError):
        D65_XY[0] = 0.0  # read-only


def test_y_normalisation_is_the_integral_of_ybar():
    # the trapezoidal rule on the 1 nm table is the exact integral of its linear interpolant;
    # np.trapezoid sums in another order: a few ulp of 107, so 1e-13 relative
    assert Y_NORMALISATION == pytest.approx(np.trapezoid(TABLE_CMF[:, 1], TABLE_WL), rel=1e-13)
    # and the brute-force midpoint rule, exact for a piecewise-linear integrand: only rounding
    # over 47000 terms remains (measured 8e-15), so 1e-13
    assert Y_NORMALISATION == pytest.approx(brute_force_XYZ(np.ones_like)[1], rel=1e-13)
    assert 106.85 < Y_NORMALISATION < 106.86


# -- Spectrum --------------------------------------------------------------------------------------
def test_spectrum_interpolates_linearly_and_is_zero_outside():
    s = Spectrum.from_samples([400.0, 410.5, 700.0], [1.0, 3.0, 0.5])
    lam = np.array([399.9, 400.0, 405.25, 410.5, 555.25, 700.0, 700.1])
    expected = [0.0, 1.0, 2.0, 3.0, 3.0 + (0.5 - 3.0) * (555.25 - 410.5) / (700.0 - 410.5), 0.5, 0.0]
    np.testing.assert_allclose(s(lam), expected, rtol=1e-15, atol=0)  # one interpolation: ~1 ulp
    assert s(np.zeros((2, 3))).shape == (2, 3)


def test_spectrum_total_is_its_integral():
    s = Spectrum.from_samples([400.0, 410.5, 700.0], [1.0, 3.0, 0.5])
    assert s.total() == pytest.approx(10.5 * 2.0 + 289.5 * 1.75, rel=1e-15)  # trapezoids by hand
    assert Spectrum.monochromatic(600.0, 2.5).total() == 2.5
    assert Spectrum.constant(2.0).total() == pytest.approx(940.0, rel=1e-15)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Spectrum.from_samples([500, 400], [1, 1]), "wavelengths must increase strictly"),
        (lambda: Spectrum.from_samples([400, 400], [1, 1]), "wavelengths must increase strictly"),
        (lambda: Spectrum.from_samples([400], [1]), "at least 2 samples"),
        (lambda: Spectrum.from_samples([400, 500], [1, -1]), "values must be finite and >= 0"),
        (lambda: Spectrum.from_samples([400, 500], [1, math.nan]), "values must be finite and >= 0"),
        (lambda: Spectrum.from_samples([400, 500], [1, math.inf]), "values must be finite and >= 0"),
        (lambda: Spectrum.from_samples([400, math.nan], [1, 1]), "wavelengths must be finite"),
        (lambda: Spectrum.from_samples([400, 500, 600], [1, 1]), "differ in length"),
        (lambda: Spectrum.from_samples([-400, 500], [1, 1]), "wavelengths must be > 0"),
        (lambda: Spectrum.from_samples("abc", [1, 1]), "wavelengths must be numbers"),
        (lambda: Spectrum.constant(-1.0), "constant value must be finite and >= 0"),
        (lambda: Spectrum.constant(math.nan), "constant value must be finite"),
        (lambda: Spectrum.illuminant("D66"), "unknown illuminant 'D66' (known: A, "),
        (lambda: Spectrum.illuminant("D65", -2.0), "scale must be finite and >= 0"),
        (lambda: Spectrum.blackbody(0.0), "temperature must be > 0 K"),
        (lambda: Spectrum.blackbody(-10.0), "temperature must be > 0 K"),
        (lambda: Spectrum.blackbody(math.inf), "temperature must be > 0 K"),
        (lambda: Spectrum.blackbody(math.nan), "temperature must be > 0 K"),
        (lambda: Spectrum.monochromatic(0.0), "wavelength must be finite and > 0"),
        (lambda: Spectrum.monochromatic(500.0, math.nan), "power must be finite"),
        (lambda: Spectrum((400.0, 500.0), (1.0, 1.0), "gaussian", "x"), "unknown spectrum kind"),
        (lambda: Spectrum((400.0, 500.0), (1.0, 1.0), "monochromatic", "x"), "exactly one wavelength"),
        (lambda: Spectrum.constant(1.0).scaled(-1.0), "scale must be finite and >= 0"),
    ],
)
def test_spectrum_rejects_bad_input_with_a_message(build, message):
    with pytest.raises(ValueError) as info:
        build()
    assert message in str(info.value)


def test_spectrum_is_frozen_and_hashable():
    s = Spectrum.constant(1.0)
    with pytest.raises(AttributeError):
        s.values = (2.0, 2.0)  # type: ignore[misc]
    assert hash(s) == hash(Spectrum.constant(1.0)) and s == Spectrum.constant(1.0)


def test_line_has_no_value_at_a_wavelength():
    with pytest.raises(ValueError, match="a line spectrum has no value at a wavelength; integrate it"):
        Spectrum.monochromatic(500.0)(500.0)
    assert Spectrum.monochromatic(500.0).is_line and not Spectrum.constant(1.0).is_line


def test_labels_and_scaling():
    assert Spectrum.illuminant("D65", 0.01).label == "D65 x 0.01"
    assert Spectrum.illuminant("D65").label == "D65"
    assert Spectrum.blackbody(3000.0, 1e-4).label == "blackbody 3000 K x 1e-4"
    assert Spectrum.from_samples([400, 450, 500, 600, 700], [1] * 5).label == "samples (5 values, 400-700 nm)"
    assert Spectrum.monochromatic(700.0).label == "700 nm line"
    s = Spectrum.illuminant("D65", 0.01).scaled(3.0)
    assert s.label == "D65 x 0.03"
    np.testing.assert_allclose(s.values, 0.03 * np.asarray(Spectrum.illuminant("D65").values), rtol=1e-15)
    assert s.kind == "illuminant"


def test_to_dict_is_json_ready():
    s = Spectrum.from_samples([400.0, 500.0], [1.0, 2.0], label="lamp")
    d = json.loads(json.dumps(s.to_dict()))
    assert d == {"kind": "samples", "label": "lamp", "wavelengths": [400.0, 500.0], "values": [1.0, 2.0]}
    assert Spectrum(tuple(d["wavelengths"]), tuple(d["values"]), d["kind"], d["label"]) == s


def test_illuminant_is_colours_table_on_the_1nm_grid():
    d65 = Spectrum.illuminant("D65")
    assert d65.wavelengths == tuple(float(w) for w in range(360, 831))
    assert d65(560.0) == 100.0  # relative SPD, 100 at 560 nm
    # the CIE's table, linear between its 5 nm samples: colour-science's to 780 nm, then the CIE's
    # published values to 830 nm (lightlab continues colour's table with the CIE daylight formula,
    # which reproduces the published values to their 4-6 printed digits: 1e-5)
    lam = np.arange(360.0, 831.0)
    np.testing.assert_allclose(d65(lam[:421]), cie_d65.d65(lam[:421]), rtol=1e-14)
    np.testing.assert_allclose(d65(lam[420:]), cie_d65.d65(lam[420:]), rtol=1e-5)


# -- Planck ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("T", [1000.0, 2856.0, 5000.0, 6504.0, 20000.0])
def test_planck_against_colour_science(T):
    lam = np.linspace(360.0, 830.0, 95)
    # colour's planck_law is per metre of wavelength (W sr^-1 m^-2 m^-1), so * 1e-9 for per nm;
    # with CODATA c1 = 2 pi h c^2 and c2 = h c / k it is the same formula: a few ulp apart
    c1, c2 = 2 * math.pi * H * C**2, H * C / K_B
    reference = colour.colorimetry.planck_law(lam * 1e-9, T, c1=c1, c2=c2) * 1e-9
    np.testing.assert_allclose(planck_radiance(lam, T), reference, rtol=1e-13)
    # colour's defaults: c1 = 3.741771e-16 (2.3e-7 low) and c2 = 1.4388e-2 (ITS-90, 1.6e-5 above
    # CODATA); the c2 difference moves L by x e^x / (e^x - 1) * 1.6e-5 with x = c2 / (l T) <= 40
    # here: at most 6.4e-4 relative
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sd = colour.sd_blackbody(T, colour.SpectralShape(360, 830, 1))
    np.testing.assert_allclose(Spectrum.blackbody(T).values, sd.values, rtol=7e-4)


def test_blackbody_spectrum_is_planck_on_the_grid():
    s = Spectrum.blackbody(3000.0, 2.0)
    np.testing.assert_allclose(s.values, 2.0 * planck_here(np.arange(360.0, 831.0), 3000.0), rtol=1e-13)
    assert Spectrum.blackbody(10.0).total() == 0.0  # exp overflows to inf: exactly 0, no warning


@pytest.mark.parametrize("T", [3600.0, 4500.0, 5778.0, 6500.0, 8000.0])
def test_wien_displacement_law(T):
    # peak inside 360..830 nm for 3491 K < T < 8049 K
    lam_peak = WIEN_B / T * 1e9
    # 1 nm grid: the sampled maximum is within half a nanometre of the peak
    s = Spectrum.blackbody(T)
    assert abs(s.wavelengths[int(np.argmax(s.values))] - lam_peak) <= 0.5
    # refine: 1e-3 nm grid around it, then a parabola through the three highest points (the
    # parabola's error is ~ h^2 L'''/L'' ~ 1e-9 nm); b has 10 digits, so 1e-9 relative
    lam = lam_peak + np.arange(-2.0, 2.0, 1e-3) + 3.7e-4  # offset: the true peak is not a node
    L = planck_radiance(lam, T)
    i = int(np.argmax(L))
    y0, y1, y2 = L[i - 1 : i + 2]
    peak = lam[i] + 1e-3 * 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    assert peak * 1e-9 * T == pytest.approx(WIEN_B, rel=1e-9)


def test_planck_rejects_bad_input():
    with pytest.raises(ValueError, match="temperature must be > 0 K"):
        planck_radiance(500.0, 0.0)
    with pytest.raises(ValueError, match="wavelengths must be > 0"):
        planck_radiance([0.0, 500.0], 5000.0)
    with pytest.raises(ValueError, match="wavelengths must be finite"):
        planck_radiance(math.nan, 5000.0)


# -- CMFs and the tristimulus integral ------------------------------------------------------------
def test_cmf_table_values_and_zero_outside():
    np.testing.assert_array_equal(cmf(555.0), TABLE_CMF[195])  # 555 nm: (0.5120501, 1.0, 0.00575)
    assert cmf(555.0)[1] == 1.0
    np.testing.assert_allclose(cmf(555.5), 0.5 * (TABLE_CMF[195] + TABLE_CMF[196]), rtol=1e-15)
    assert cmf([359.999, 830.001]).tolist() == [[0.0] * 3, [0.0] * 3]
    assert cmf(np.zeros((4, 5))).shape == (4, 5, 3)
    with pytest.raises(ValueError, match="finite"):
        cmf([500.0, math.inf])


def test_constant_spectrum_has_Y_one_and_the_chromaticity_of_E():
    XYZ = spectrum_to_XYZ(Spectrum.constant(1.0))
    assert abs(XYZ[1] - 1.0) <= 1e-15  # same rule as Y_NORMALISATION: exactly 1
    # E is (1/3, 1/3); the 1931 table's xbar and zbar integrals exceed ybar's by 8e-5 and 3.3e-4,
    # so the tabulated observer puts E at (0.33331, 0.33329): 1e-4 covers it (CIE rounds to 4 places)
    np.testing.assert_allclose(XYZ_to_xy(XYZ), E_PUBLISHED, atol=1e-4)
    # colour's illuminant E (100 everywhere) has the same chromaticity, to rounding
    np.testing.assert_allclose(XYZ_to_xy(spectrum_to_XYZ(Spectrum.illuminant("E"))), XYZ_to_xy(XYZ), atol=1e-15)


@settings(max_examples=30, deadline=None)
@given(st.floats(min_value=1e-12, max_value=1e12))
def test_achromatic_spectra_map_to_the_grey_axis(level):
    # any constant level: Y = level, to the rounding of 470 scaled terms (seen: 1.1e-15; 1e-14), and
    # the xy of E (1e-15: only rounding)
    XYZ = spectrum_to_XYZ(Spectrum.constant(level))
    assert XYZ[1] == pytest.approx(level, rel=1e-14)
    np.testing.assert_allclose(XYZ_to_xy(XYZ), XYZ_to_xy(spectrum_to_XYZ(Spectrum.constant(1.0))), atol=1e-15)


def test_d65_chromaticity_published_and_against_colour_science():
    d65 = Spectrum.illuminant("D65")
    xy = XYZ_to_xy(spectrum_to_XYZ(d65))
    np.testing.assert_allclose(xy, D65_PUBLISHED, atol=1e-4)  # CIE's 4 decimals (measured 2.8e-5)
    # independent path: colour's 'Integration' (a 1 nm Riemann sum of S cmf) on the same SPD;
    # it differs from the exact piecewise-linear product integral by O(h^2): measured 1.4e-6 in xy
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sd = colour.SDS_ILLUMINANTS["D65"].copy().align(colour.SpectralShape(360, 830, 1))
        XYZ_colour = colour.sd_to_XYZ(sd, _TABLE, method="Integration")
        xy_colour = colour.XYZ_to_xy(XYZ_colour)
    np.testing.assert_allclose(xy, xy_colour, atol=5e-6)
    # colour normalises to Y = 100 for the illuminant itself; its ratios X/Y, Z/Y agree the same way
    XYZ = spectrum_to_XYZ(d65)
    np.testing.assert_allclose(XYZ / XYZ[1], XYZ_colour / XYZ_colour[1], rtol=2e-5)


def test_spectrum_to_XYZ_of_a_blackbody_against_brute_force():
    s = Spectrum.blackbody(3000.0)
    # the integrand (product of two linear pieces) is quadratic on each 1 nm cell, and the
    # midpoint rule's error is h^2/24 of its second derivative: measured 6e-10 relative, so 1e-8
    expected = brute_force_XYZ(s)
    np.testing.assert_allclose(spectrum_to_XYZ(s, absolute=True), expected, rtol=1e-8)
    np.testing.assert_allclose(spectrum_to_XYZ(s), expected / np.trapezoid(TABLE_CMF[:, 1], TABLE_WL), rtol=1e-8)
    # and the 1 nm samples stand for Planck's curve itself to 1e-5 (h^2 L''/8 at 1 nm; measured 5.7e-6)
    np.testing.assert_allclose(expected, brute_force_XYZ(lambda lam: planck_here(lam, 3000.0)), rtol=1e-5)


def test_spectrum_to_XYZ_with_breakpoints_off_the_grid():
    wl = [351.37, 401.37, 455.55, 523.213, 600.003, 712.9, 799.999]
    values = [0.2, 1.3, 0.1, 2.7, 0.0, 0.9, 1.1]
    s = Spectrum.from_samples(wl, values)
    # the spectrum starts before 360 and ends before 830: integrate over where both are defined
    # (the brute force respects the jump to 0 at 799.999). Kinks off the grid fall inside midpoint
    # cells and cost O(h^2 x slope change) each: 1.2e-8 relative at h = 0.01 nm, so h = 0.002 nm
    # (measured 4e-10) and 1e-8
    expected = brute_force_XYZ(s, lo=360.0, hi=799.999, step=0.002)
    np.testing.assert_allclose(spectrum_to_XYZ(s, absolute=True), expected, rtol=1e-8)
    # a spectrum entirely outside the table has XYZ = 0
    assert spectrum_to_XYZ(Spectrum.from_samples([900.0, 1000.0], [1.0, 1.0])).tolist() == [0.0, 0.0, 0.0]


def test_line_XYZ_is_power_times_cmf():
    XYZ = spectrum_to_XYZ(Spectrum.monochromatic(600.25, 3.0), absolute=True)
    np.testing.assert_allclose(XYZ, 3.0 * (0.75 * TABLE_CMF[240] + 0.25 * TABLE_CMF[241]), rtol=1e-15)
    assert spectrum_to_XYZ(Spectrum.monochromatic(900.0)).tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="expected a Spectrum"):
        spectrum_to_XYZ([1.0, 2.0])  # type: ignore[arg-type]


# -- spectral nodes and their weights -------------------------------------------------------------
def test_spectral_nodes():
    n = spectral_nodes(5.0)
    assert n.size == 95 and n[0] == 360.0 and n[-1] == 830.0
    np.testing.assert_allclose(np.diff(n), 5.0, rtol=1e-12)
    assert spectral_nodes(470.0).tolist() == [360.0, 830.0]
    assert spectral_nodes(0.5).size == 941
    for bad in (7.0, 0.0, -5.0, math.nan, 1000.0):
        with pytest.raises(ValueError, match="step_nm"):
            spectral_nodes(bad)


def test_node_weights_integrate_piecewise_linear_spectra_exactly():
    nodes = spectral_nodes(5.0)
    W = node_weights(nodes)
    rng = np.random.default_rng(7)
    for _ in range(5):
        L = rng.uniform(0.0, 3.0, nodes.size)
        # the same exact integral, summed in another order: 1e-13 (values of order 1)
        np.testing.assert_allclose(L @ W, spectrum_to_XYZ(Spectrum.from_samples(nodes, L)), rtol=0, atol=1e-13)
    # irregular nodes, some outside the table (their weights are 0)
    nodes = np.array([300.0, 355.0, 401.3, 480.0, 480.5, 615.2, 829.0, 900.0])
    L = rng.uniform(0.0, 3.0, nodes.size)
    np.testing.assert_allclose(node_weights(nodes).T @ L, spectrum_to_XYZ(Spectrum.from_samples(nodes, L)),
                               rtol=0, atol=1e-13)
    assert node_weights(nodes)[0].tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="increase strictly"):
        node_weights([500.0, 400.0])


def test_node_weights_for_smooth_blackbodies():
    W = node_weights(spectral_nodes(5.0))
    for T, rel in [(5000.0, 1e-4), (6500.0, 1e-4), (10000.0, 1e-4), (2000.0, 1e-3)]:
        exact = brute_force_XYZ(lambda lam: planck_here(lam, T)) / Y_NORMALISATION
        approx = planck_here(spectral_nodes(5.0), T) @ W
        # linear interpolation between 5 nm nodes errs by h^2 L''/8: measured relative XYZ errors
        # <= 5.7e-5 for 5000..10000 K, but 8.1e-4 (Z) at 2000 K, where Planck's curve is steep
        np.testing.assert_allclose(approx, exact, rtol=rel)
        # in chromaticity the 5 nm nodes are within 1e-4 at every T here (measured <= 3.2e-5)
        np.testing.assert_allclose(XYZ_to_xy(approx), XYZ_to_xy(exact), atol=1e-4)


# -- chromaticity ---------------------------------------------------------------------------------
def test_XYZ_to_xy_and_back():
    assert XYZ_to_xy([2.0, 1.0, 1.0]).tolist() == [0.5, 0.25]
    assert XYZ_to_xy(np.zeros(3)).tolist() == list(D65_PUBLISHED)
    assert XYZ_to_xy(np.zeros(3), black=(0.1, 0.2)).tolist() == [0.1, 0.2]
    assert XYZ_to_xy(np.ones((4, 2, 3))).shape == (4, 2, 2)
    np.testing.assert_allclose(xy_to_XYZ([0.5, 0.25], 1.0), [2.0, 1.0, 1.0], rtol=1e-15)
    np.testing.assert_allclose(xy_to_XYZ([[0.5, 0.25], [0.2, 0.4]], [1.0, 2.0]), [[2.0, 1.0, 1.0], [1.0, 2.0, 2.0]],
                               rtol=1e-15)
    with pytest.raises(ValueError, match="y must be non-zero"):
        xy_to_XYZ([0.3, 0.0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        XYZ_to_xy([1.0, 2.0])
    with pytest.raises(ValueError, match="finite"):
        XYZ_to_xy([1.0, math.nan, 1.0])


@settings(max_examples=100, deadline=None)
@given(
    st.tuples(*[st.floats(min_value=1e-6, max_value=1e6)] * 3),
    st.floats(min_value=1e-100, max_value=1e100),
)
def test_chromaticity_does_not_depend_on_scale(XYZ, k):
    # x = kX / (kX + kY + kZ): the two roundings of k*X, k*Y, ... shift x by a few ulp
    np.testing.assert_allclose(XYZ_to_xy(k * np.asarray(XYZ)), XYZ_to_xy(XYZ), rtol=0, atol=1e-15)


def test_spectral_locus_published_points():
    lam = spectral_locus_wavelengths(1.0)
    xy = spectral_locus_xy(1.0)
    assert lam.size == 471 and xy.shape == (471, 2)
    # CIE 015:2018 chromaticities of the spectrum (5 decimals): 520 nm (0.07430, 0.83380),
    # 700 nm (0.73469, 0.26531); 5e-6 is half a unit of the last decimal
    np.testing.assert_allclose(xy[lam == 520.0][0], (0.07430, 0.83380), atol=5e-6)
    np.testing.assert_allclose(xy[lam == 700.0][0], (0.73469, 0.26531), atol=5e-6)


# -- sRGB -----------------------------------------------------------------------------------------
def test_srgb_matrix_is_built_from_the_primaries_and_d65():
    npm = npm_here(SRGB_PRIMARIES_PUBLISHED, D65_PUBLISHED)
    # same construction, other solver: a few ulp
    np.testing.assert_allclose(linear_sRGB_to_XYZ(np.eye(3)).T, npm, rtol=0, atol=1e-12)
    # IEC 61966-2-1 publishes it to 4 decimals: within half a unit of the 4th decimal
    np.testing.assert_allclose(npm, IEC_RGB_TO_XYZ, rtol=0, atol=5e-5)
    # Mitsuba's matrix differs in the 4th decimal (up to 3.1e-4): the two must not be confused
    assert 1e-4 < np.abs(npm - MITSUBA_RGB_TO_XYZ).max() < 1e-3


def test_srgb_round_trip():
    rng = np.random.default_rng(3)
    XYZ = rng.uniform(-2.0, 5.0, (200, 3))
    # M^-1 M: condition number ~ 10, values of order 5: 1e-12 absolute
    np.testing.assert_allclose(linear_sRGB_to_XYZ(XYZ_to_linear_sRGB(XYZ)), XYZ, rtol=0, atol=1e-12)
    np.testing.assert_allclose(XYZ_to_linear_sRGB(linear_sRGB_to_XYZ(XYZ)), XYZ, rtol=0, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(min_value=1e-9, max_value=1e9))
def test_rgb_grey_has_the_d65_chromaticity(g):
    np.testing.assert_allclose(XYZ_to_xy(linear_sRGB_to_XYZ([g, g, g])), D65_PUBLISHED, rtol=0, atol=1e-12)


def test_srgb_encode_is_the_iec_curve():
    v = np.array([0.0, 0.001, 0.0031308, 0.01, 0.2, 0.5, 1.0, 2.0])
    expected = np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(sRGB_encode(v), expected, rtol=1e-14, atol=1e-15)
    with pytest.raises(ValueError, match="finite"):
        sRGB_encode([0.5, math.nan])


# -- gamut ----------------------------------------------------------------------------------------
def _distance_to_triangle_boundary(p: np.ndarray, n: int = 200_001) -> float:
    """Brute force: the nearest of n points on each edge of the primaries' triangle."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    P = np.asarray(SRGB_PRIMARIES_PUBLISHED)
    return min(float(np.hypot(*(P[i] + t * (P[(i + 1) % 3] - P[i]) - p).T).min()) for i in range(3))


@pytest.mark.parametrize("wavelength", [400.0, 520.0, 700.0])
def test_monochromatic_light_is_outside_srgb(wavelength):
    g = gamut_check(spectrum_to_XYZ(Spectrum.monochromatic(wavelength)))
    assert isinstance(g, GamutCheck)
    assert not g.inside and g.distance_xy > 0.0 and g.min_rgb < 0.0
    assert min(g.rgb) < 0.0
    # edges sampled every 5e-6 of their length (s <= 2.8e-6 in xy): the sampled distance exceeds the
    # true one by at most (s/2)^2 / (2 d) ~ 2e-11 for d >= 0.05, so 1e-10
    assert g.distance_xy == pytest.approx(_distance_to_triangle_boundary(np.asarray(g.xy)), abs=1e-10)


@pytest.mark.parametrize("xy", [(0.5, 0.5), (0.1, 0.3), (0.4, 0.1), (0.7, 0.31), (0.3, 0.7), (0.14, 0.03)])
def test_distance_beyond_each_edge_and_vertex(xy):
    # beyond the R-G, G-B and B-R edges, then near each vertex; brute force as above
    g = gamut_check(xy_to_XYZ(xy, 0.2))
    assert not g.inside and g.min_rgb < 0.0
    assert g.distance_xy == pytest.approx(_distance_to_triangle_boundary(np.asarray(xy)), abs=1e-10)


def test_d65_black_and_the_primaries_are_inside():
    g = gamut_check(spectrum_to_XYZ(Spectrum.illuminant("D65")))
    assert g.inside and g.distance_xy == 0.0 and g.min_rgb == 0.0
    assert gamut_check([0.0, 0.0, 0.0]) == GamutCheck(True, 0.0, 0.0, (0.0, 0.0, 0.0), D65_PUBLISHED)
    for i, p in enumerate(SRGB_PRIMARIES_PUBLISHED):
        g = gamut_check(xy_to_XYZ(p, 0.3))
        # on the boundary: the other two components are 0 up to rounding (measured 2e-16 of Y),
        # far inside the stated GAMUT_TOLERANCE = 1e-12 of Y
        assert g.inside and g.distance_xy == 0.0 and g.min_rgb >= -GAMUT_TOLERANCE
        assert max(abs(c) for j, c in enumerate(g.rgb) if j != i) <= 1e-15
    assert GAMUT_TOLERANCE == 1e-12


def test_gamut_tolerance_is_tight():
    # built with the matrix computed here: a blue component of -1e-9 Y is outside, -1e-13 Y inside
    M = npm_here(SRGB_PRIMARIES_PUBLISHED, D65_PUBLISHED)
    for tiny, inside in [(-1e-9, False), (-1e-11, False), (-1e-13, True), (0.0, True)]:
        XYZ = M @ np.array([0.5, 0.5, tiny])
        g = gamut_check(XYZ)
        assert g.inside is inside, tiny
        # min_rgb = -1e-9 / Y to the rounding of M^-1 M (~1e-16 absolute)
        assert g.min_rgb == pytest.approx(min(tiny, 0.0) / XYZ[1], abs=1e-15)
        assert (g.distance_xy > 0.0) is not inside


def test_gamut_check_rejects_bad_input():
    for bad in ([1.0, math.nan, 1.0], [1.0, 0.0, 1.0], [1.0, -1.0, 1.0], [-5.0, 1.0, 1.0], [[1.0, 1.0, 1.0]]):
        with pytest.raises(ValueError):
            gamut_check(bad)


def _in_triangle_margin(p: np.ndarray) -> float:
    """Signed distance-like margin of p to the primaries' triangle (> 0 inside), cross products."""
    P = np.asarray(SRGB_PRIMARIES_PUBLISHED)
    m = []
    for i in range(3):
        a, b = P[i], P[(i + 1) % 3]
        e = b - a
        m.append((e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])) / math.hypot(*e))
    return min(m)  # the triangle R, G, B runs counter-clockwise


@settings(max_examples=100, deadline=None)
@given(st.tuples(st.floats(0.0, 1.0), st.floats(1e-3, 1.0), st.floats(0.0, 1.0)))
def test_gamut_inside_iff_rgb_nonnegative_iff_in_triangle(XYZ):
    XYZ = np.asarray(XYZ)
    g = gamut_check(XYZ)
    rgb = np.linalg.solve(npm_here(SRGB_PRIMARIES_PUBLISHED, D65_PUBLISHED), XYZ)
    margin = _in_triangle_margin(XYZ[:2] / XYZ.sum())
    assume(abs(margin) > 1e-9 and np.abs(rgb).min() > 1e-9 * XYZ[1])  # decided cases only
    assert g.inside == bool(np.all(rgb >= 0.0)) == (margin > 0.0)
    if g.inside:
        assert g.distance_xy == 0.0 and g.min_rgb == 0.0
    else:
        assert g.distance_xy > 0.0 and g.min_rgb == pytest.approx(rgb.min() / XYZ[1], rel=1e-9)
        # the triangle is farther than the line of its most violated edge
        assert g.distance_xy >= -margin - 1e-12


def test_gamut_check_to_dict():
    d = json.loads(json.dumps(gamut_check(spectrum_to_XYZ(Spectrum.monochromatic(700.0))).to_dict()))
    assert set(d) == {"inside", "distance_xy", "min_rgb", "rgb", "xy"} and d["inside"] is False


# -- packaging ------------------------------------------------------------------------------------
def test_import_prints_nothing_and_leaves_numpy_alone():
    # colour-science warns about SciPy and sets numpy's legacy 1.13 printing on import
    code = (
        "import numpy as np; before = np.get_printoptions(); import lightlab.physics.colour; "
        "assert np.get_printoptions() == before, np.get_printoptions()"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert (done.returncode, done.stderr, done.stdout) == (0, "", "")


def test_only_lightlab_colour_imports_colour_science():
    offenders = []
    for path in (REPO / "lightlab").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        if "colour" not in text:
            continue
        for node in ast.walk(ast.parse(text)):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            if any(n == "colour" or n.startswith("colour.") for n in names):
                offenders.append(str(path.relative_to(REPO)))
    assert sorted(set(offenders)) == ["lightlab/physics/colour.py"]
    assert lc.__name__ == "lightlab.physics.colour"
