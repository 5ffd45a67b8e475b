"""Tests of lightlab.physics.photometry against the candela's definition, colour-science and closed forms here."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightlab.physics.colour import Spectrum
from lightlab.physics.lights import (
    AmbientLight,
    Attenuation,
    CosineProfile,
    DirectionalLight,
    MitsubaProfile,
    PointLight,
    SpotLight,
)
from lightlab.physics.photometry import (
    K_D65,
    QUANTITIES,
    RGB_LUMINANCE,
    K_m,
    LightRow,
    Quantity,
    V,
    convert,
    light_table,
    luminous,
    luminous_efficacy,
    luminous_from_rgb,
    quantity,
)
from lightlab.scene.schema import AreaLight

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour-science's SciPy notice, if not already imported
    import colour

import cie_d65

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

_TABLE = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
TABLE_WL = np.asarray(_TABLE.wavelengths, dtype=float)
YBAR = np.asarray(_TABLE.values, dtype=float)[:, 1]

RTOL_CLOSED_FORM = 1e-12
"""A handful of float64 products (I x 4 pi x K): a few ulp, far below 1e-12."""

RGB_BASIS = "RGB, assumed D65 white"


def brute_force_luminous(fn, lo: float, hi: float, step: float = 0.002) -> float:
    """K_m int fn V dl by the midpoint rule over [lo, hi], V = np.interp of colour's ybar table."""
    n = int(math.ceil((hi - lo) / step))
    h = (hi - lo) / n
    lam = lo + h * (np.arange(n) + 0.5)
    return 683.0 * h * float(np.sum(fn(lam) * np.interp(lam, TABLE_WL, YBAR, left=0.0, right=0.0)))


# -- luminous efficiency and efficacy -------------------------------------------------------------
def test_k_m_and_v_at_555nm():
    # the candela: 683 lm/W at 540 THz; CIE's table has V(555 nm) = 1.000000 exactly
    assert K_m == 683.0
    assert V(555.0) == 1.0
    assert K_m * V(555.0) == 683.0


def test_one_watt_at_555nm_is_683_lumens():
    assert luminous(Spectrum.monochromatic(555.0, 1.0)) == pytest.approx(683.0, rel=1e-15)
    assert luminous(Spectrum.monochromatic(555.0, 2.5)) == pytest.approx(2.5 * 683.0, rel=1e-15)
    assert luminous_efficacy(Spectrum.monochromatic(555.0, 7.0)) == pytest.approx(683.0, rel=1e-15)


@pytest.mark.parametrize("wavelength", [380.0, 450.5, 507.0, 600.25, 700.0, 829.5])
def test_line_efficacy_is_k_m_v(wavelength):
    expected = 683.0 * float(np.interp(wavelength, TABLE_WL, YBAR))  # one interpolation: ~1 ulp
    assert luminous_efficacy(Spectrum.monochromatic(wavelength, 3.0)) == pytest.approx(expected, rel=1e-14)
    assert luminous_efficacy(Spectrum.monochromatic(900.0)) == 0.0  # invisible


def test_v_is_ybar():
    lam = np.linspace(350.0, 840.0, 981)
    np.testing.assert_allclose(V(lam), np.interp(lam, TABLE_WL, YBAR, left=0.0, right=0.0), rtol=1e-15, atol=0)


def test_luminous_of_a_sampled_spectrum_against_brute_force():
    s = Spectrum.from_samples([380.3, 420.0, 555.55, 610.01, 790.7], [0.5, 2.0, 1.0, 3.0, 0.25])
    # midpoint rule at 0.002 nm with kinks inside cells: O(h^2) ~ 1e-10 relative; 1e-8
    assert luminous(s) == pytest.approx(brute_force_luminous(s, 380.3, 790.7), rel=1e-8)


def test_k_d65_against_colour_science():
    # the CIE's D65 to 830 nm (colour-science's table to 780 nm, the published values beyond)
    wl = np.arange(360.0, 831.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d65 = colour.SpectralDistribution(cie_d65.d65(wl), wl)
        expected = colour.luminous_efficacy(d65)
    # colour: trapezoid of the product on the 1 nm samples; lightlab: the exact integral of the
    # product of the two linear interpolants; they differ by O(h^2), measured 1.6e-6 relative
    assert K_D65 == pytest.approx(expected, rel=1e-5)
    assert 184.0 < K_D65 < 185.0


def test_luminous_efficacy_rejects_a_zero_spectrum():
    for s in (Spectrum.constant(0.0), Spectrum.monochromatic(555.0, 0.0)):
        with pytest.raises(ValueError, match="zero spectrum"):
            luminous_efficacy(s)
    with pytest.raises(ValueError, match="expected a Spectrum"):
        luminous([1.0, 2.0])  # type: ignore[arg-type]


def test_efficacy_does_not_depend_on_scale():
    a = luminous_efficacy(Spectrum.blackbody(2856.0))
    b = luminous_efficacy(Spectrum.blackbody(2856.0, 1e-6))
    assert a == pytest.approx(b, rel=1e-14)  # both integrals scale exactly; only rounding


def test_luminous_from_rgb():
    assert luminous_from_rgb([1.0, 1.0, 1.0]) == pytest.approx(K_D65, rel=1e-15)
    assert luminous_from_rgb(2.0) == pytest.approx(2.0 * K_D65, rel=1e-15)
    assert luminous_from_rgb([1.0, 0.0, 0.0]) == pytest.approx(0.2126 * K_D65, rel=1e-15)
    np.testing.assert_allclose(luminous_from_rgb([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
                               [0.7152 * K_D65, 0.0722 * K_D65], rtol=1e-15)
    assert RGB_LUMINANCE == (0.2126, 0.7152, 0.0722) and sum(RGB_LUMINANCE) == pytest.approx(1.0, abs=1e-15)
    for bad in ([1.0, math.nan, 0.0], [-1.0, 0.0, 0.0], [1.0, 2.0], "white"):
        with pytest.raises(ValueError, match="rgb"):
            luminous_from_rgb(bad)


# -- quantities and conversion --------------------------------------------------------------------
def test_quantities_table():
    pairs = {(q.unit, q.photometric_unit) for q in QUANTITIES}
    assert pairs == {("J", "lm s"), ("W", "lm"), ("W/sr", "cd"), ("W/m^2", "lx"), ("W/m^2", "lm/m^2"),
                     ("W/(m^2 sr)", "cd/m^2")}
    assert all(isinstance(q, Quantity) for q in QUANTITIES) and len(QUANTITIES) == 6
    assert quantity("radiant intensity") is quantity("luminous intensity") is quantity("cd") is quantity("W/sr")
    assert quantity("lx").radiometric == "irradiance"
    assert quantity("lm/m^2").radiometric == "radiant exitance"
    assert quantity("W/m^2").radiometric == "irradiance"  # shared by exitance: documented choice
    assert quantity("Luminance").symbol == "L" and quantity("luminance").photometric_symbol == "L_v"
    with pytest.raises(ValueError, match="unknown quantity 'brightness'"):
        quantity("brightness")


@pytest.mark.parametrize(("radiometric", "photometric"),
                         [("J", "lm s"), ("W", "lm"), ("W/sr", "cd"), ("W/m^2", "lx"), ("W/m^2", "lm/m^2"),
                          ("W/(m^2 sr)", "cd/m^2")])
def test_convert_pairs(radiometric, photometric):
    line = Spectrum.monochromatic(600.0)
    k_line = 683.0 * float(np.interp(600.0, TABLE_WL, YBAR))
    assert convert(2.0, radiometric, photometric) == pytest.approx(2.0 * K_D65, rel=1e-15)
    assert convert(2.0, radiometric, photometric, line) == pytest.approx(2.0 * k_line, rel=1e-14)
    assert convert(2.0 * K_D65, photometric, radiometric) == pytest.approx(2.0, rel=1e-15)
    assert convert(5.0, radiometric, radiometric) == 5.0 and convert(5.0, photometric, photometric) == 5.0


@settings(max_examples=50, deadline=None)
@given(st.floats(min_value=-1e12, max_value=1e12), st.sampled_from(["W", "W/sr", "W/m^2", "W/(m^2 sr)", "J"]),
       st.floats(min_value=1500.0, max_value=20000.0))
def test_convert_round_trips(value, unit, T):
    s = Spectrum.blackbody(T)
    partner = quantity(unit).photometric_unit
    back = convert(convert(value, unit, partner, s), partner, unit, s)
    assert back == pytest.approx(value, rel=1e-15, abs=1e-300)  # x e / e: one rounding each way


def test_convert_rejects_incompatible_and_unknown():
    with pytest.raises(ValueError, match="W/sr and lx measure different quantities"):
        convert(1.0, "W/sr", "lx")
    with pytest.raises(ValueError, match="W and W/sr measure different quantities"):
        convert(1.0, "W", "W/sr")
    with pytest.raises(ValueError, match="cd/m\\^2 and lm measure different quantities"):
        convert(1.0, "cd/m^2", "lm")
    with pytest.raises(ValueError, match="unknown unit 'furlong'"):
        convert(1.0, "furlong", "lm")
    with pytest.raises(ValueError, match="value must be finite"):
        convert(math.nan, "W", "lm")
    with pytest.raises(ValueError, match="no luminous efficacy"):
        convert(1.0, "lm", "W", Spectrum.monochromatic(900.0))
    with pytest.raises(ValueError, match="zero spectrum"):
        convert(1.0, "W", "lm", Spectrum.constant(0.0))
    assert convert(1.0, "W", "lm", Spectrum.monochromatic(900.0)) == 0.0
    assert convert(3.0, "lx", "lm/m^2") == 3.0  # the same unit by another name
    assert convert(1.0, "W/m^2/sr", "nit") == pytest.approx(K_D65, rel=1e-15)  # aliases


# -- light tables ---------------------------------------------------------------------------------
def _by_quantity(rows: list[LightRow]) -> dict[str, LightRow]:
    return {r.quantity: r for r in rows}


def test_point_light_rgb_white():
    rows = _by_quantity(light_table(PointLight((0.0, 0.0, 1.0), intensity=1.0)))
    i, f = rows["radiant intensity"], rows["radiant flux"]
    assert (i.radiometric_unit, i.photometric_unit) == ("W/sr", "cd")
    # RGB_LUMINANCE . (1, 1, 1): a 3-term float64 dot product, 1 to within its rounding (summation
    # order and FMA depend on the CPU's SIMD path; see test_directional_and_ambient_lights): rel 1e-14
    assert i.radiometric == pytest.approx(1.0, rel=1e-14)
    assert i.photometric == pytest.approx(K_D65, rel=RTOL_CLOSED_FORM)
    assert (f.radiometric_unit, f.photometric_unit) == ("W", "lm")
    assert f.radiometric == pytest.approx(4.0 * math.pi, rel=RTOL_CLOSED_FORM)
    assert f.photometric == pytest.approx(4.0 * math.pi * K_D65, rel=RTOL_CLOSED_FORM)
    assert i.basis == f.basis == RGB_BASIS
    # an attenuation models no physical emitter and changes no flux
    attenuated = light_table(PointLight(intensity=1.0, attenuation=Attenuation(1.0, 0.5, 0.25)))
    assert attenuated == light_table(PointLight(intensity=1.0))


def test_coloured_rgb_light_uses_the_y_row():
    rows = _by_quantity(light_table(PointLight(intensity=(2.0, 1.0, 0.5))))
    y = 0.2126 * 2.0 + 0.7152 * 1.0 + 0.0722 * 0.5
    assert rows["radiant intensity"].radiometric == pytest.approx(y, rel=RTOL_CLOSED_FORM)
    assert rows["radiant intensity"].photometric == pytest.approx(K_D65 * y, rel=RTOL_CLOSED_FORM)


@pytest.mark.parametrize(
    ("profile", "solid_angle"),
    [
        (CosineProfile(1.0), math.pi),  # 2 pi / (m + 1)
        (CosineProfile(20.0), 2.0 * math.pi / 21.0),
        (MitsubaProfile(30.0, 30.0), 2.0 * math.pi * (1.0 - math.cos(math.radians(30.0)))),  # hard edge
        # Mitsuba's ramp: 2 pi [(1 - cos b) + ((c - b) cos b + sin b - sin c) / (c - b)]
        (MitsubaProfile(20.0, 15.0), 2.0 * math.pi * ((1.0 - math.cos(math.radians(15.0)))
                                                      + (math.radians(5.0) * math.cos(math.radians(15.0))
                                                         + math.sin(math.radians(15.0)) - math.sin(math.radians(20.0)))
                                                      / math.radians(5.0))),
    ],
)
def test_spot_light_flux(profile, solid_angle):
    spot = SpotLight((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), intensity=3.0, profile=profile)
    rows = _by_quantity(light_table(spot))
    f = rows["radiant flux"]
    assert f.radiometric == pytest.approx(float(spot.flux()[1]), rel=RTOL_CLOSED_FORM)  # the light's own
    # closed form; the naive Mitsuba form loses ~eps/(c-b)^2 to cancellation: 1e-9 (see test_lights)
    assert f.radiometric == pytest.approx(3.0 * solid_angle, rel=1e-9)
    assert f.photometric == pytest.approx(K_D65 * 3.0 * solid_angle, rel=1e-9)
    assert rows["radiant intensity"].photometric == pytest.approx(3.0 * K_D65, rel=RTOL_CLOSED_FORM)
    # spectral: the spectrum's cd times the profile's solid angle
    s = Spectrum.blackbody(3000.0, 1e-4)
    rows = _by_quantity(light_table(spot, s))
    assert rows["radiant flux"].photometric == pytest.approx(luminous(s) * solid_angle, rel=1e-9)
    assert rows["radiant flux"].radiometric == pytest.approx(s.total() * solid_angle, rel=1e-9)


def test_spectral_point_light_candela_is_k_m_integral():
    s = Spectrum.blackbody(2856.0, 1e-5)  # W/sr/nm
    rows = _by_quantity(light_table(PointLight(intensity=1.0), s))
    i = rows["radiant intensity"]
    # K_m int s V: midpoint at 0.002 nm (O(h^2), ~1e-11) against the exact rule; 1e-8
    assert i.photometric == pytest.approx(brute_force_luminous(s, 360.0, 830.0), rel=1e-8)
    assert i.radiometric == pytest.approx(np.trapezoid(s.values, s.wavelengths), rel=1e-14)
    assert rows["radiant flux"].photometric == pytest.approx(4.0 * math.pi * i.photometric, rel=RTOL_CLOSED_FORM)
    assert i.basis == "spectrum blackbody 2856 K x 1e-5"


def test_directional_and_ambient_lights():
    for light in (DirectionalLight((0.0, 0.0, -1.0), irradiance=5.0), AmbientLight(5.0)):
        (row,) = light_table(light)
        assert (row.quantity, row.radiometric_unit, row.photometric_unit) == ("irradiance", "W/m^2", "lx")
        # RGB_LUMINANCE . (5, 5, 5): a 3-term float64 dot product whose weights sum to 1 only to the last
        # bit, summed in an order (and with or without FMA) that depends on the CPU's BLAS/SIMD path:
        # 5.0 on one machine, 4.999999999999999 (1 ulp) on another. A few ulps: rel 1e-14.
        assert row.radiometric == pytest.approx(5.0, rel=1e-14)
        assert row.photometric == pytest.approx(5.0 * K_D65, rel=RTOL_CLOSED_FORM)
    (row,) = light_table(DirectionalLight(irradiance=1.0), Spectrum.monochromatic(555.0, 2.0))
    assert row.photometric == pytest.approx(2.0 * 683.0, rel=1e-15)  # 2 W/m^2 at 555 nm: 1366 lx


def test_area_light():
    light = AreaLight("panel", (2.0, 2.0, 2.0))
    (row,) = light_table(light)
    assert (row.quantity, row.radiometric_unit, row.photometric_unit) == ("radiance", "W/(m^2 sr)", "cd/m^2")
    assert row.photometric == pytest.approx(2.0 * K_D65, rel=RTOL_CLOSED_FORM)
    rows = _by_quantity(light_table(light, area_m2=0.5))
    # one-sided Lambertian emitter: Phi = pi L A
    assert rows["radiant flux"].radiometric == pytest.approx(math.pi * 2.0 * 0.5, rel=RTOL_CLOSED_FORM)
    assert rows["radiant flux"].photometric == pytest.approx(math.pi * 2.0 * 0.5 * K_D65, rel=RTOL_CLOSED_FORM)
    s = Spectrum.monochromatic(555.0, 1.0)  # 1 W/(m^2 sr) at 555 nm
    rows = _by_quantity(light_table(light, s, area_m2=2.0))
    assert rows["radiance"].photometric == pytest.approx(683.0, rel=1e-15)
    assert rows["radiant flux"].photometric == pytest.approx(683.0 * 2.0 * math.pi, rel=RTOL_CLOSED_FORM)


def test_light_table_rejects_bad_input():
    with pytest.raises(ValueError, match="area_m2 applies to area lights only"):
        light_table(PointLight(), area_m2=1.0)
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="area_m2"):
            light_table(AreaLight("panel", (1.0, 1.0, 1.0)), area_m2=bad)
    with pytest.raises(ValueError, match="no photometric table for a str"):
        light_table("sun")
    with pytest.raises(ValueError, match="expected a Spectrum"):
        light_table(PointLight(), spectrum=[1.0])  # type: ignore[arg-type]


def test_rows_are_json_ready():
    rows = light_table(SpotLight(direction=(0.0, 0.0, -1.0)), Spectrum.illuminant("D65", 0.01))
    d = json.loads(json.dumps([r.to_dict() for r in rows]))
    assert [r["quantity"] for r in d] == ["radiant intensity", "radiant flux"]
    assert d[0]["basis"] == "spectrum D65 x 0.01"
    assert json.loads(json.dumps(quantity("cd").to_dict()))["photometric"] == "luminous intensity"
