"""
Photometry
==========

Radiometric quantities weighted by the eye: lumens, candelas, lux and nits from watts, for spectra
(exactly, with the CIE photopic luminous efficiency V(lambda)) and for lightlab's RGB lights
(under a stated assumption: an RGB light is D65-white light of the same luminance-weighted
radiant value).

Constants

- :data:`K_m`            683 lm/W, the maximum luminous efficacy of photopic vision.
- :data:`K_D65`          luminous efficacy of D65 over 360..830 nm (about 184.4 lm/W): the RGB assumption.
- :data:`RGB_LUMINANCE`  (0.2126, 0.7152, 0.0722): the Y row of linear sRGB (IEC 61966-2-1).
- :data:`QUANTITIES`     the six radiometric quantities and their photometric partners.

Functions and types

- :func:`V`                   photopic luminous efficiency V(lambda) = ybar of CIE 1931.
- :func:`luminous`            K_m int s V dl: the photometric counterpart of a spectral quantity.
- :func:`luminous_efficacy`   lm/W of a spectrum.
- :func:`luminous_from_rgb`   K_D65 Y(rgb): the photometric value of an RGB radiometric value.
- :class:`Quantity`, :func:`quantity`  names, symbols and units of the quantity pairs.
- :func:`convert`             between a radiometric unit and its photometric partner.
- :class:`LightRow`, :func:`light_table`  the radiometric and photometric values of a light.

Conventions
-----------
A spectrum's values are a spectral quantity per nm; its photometric counterpart is
``K_m int s(l) V(l) dl``: W/nm -> lm, W/sr/nm -> cd, W/m^2/nm -> lx, W/m^2/sr/nm -> cd/m^2. Its
radiometric total is ``int s dl`` over its own range (:meth:`lightlab.physics.colour.Spectrum.total`).
Invalid input raises :class:`ValueError` with a short message naming the problem.

RGB has no spectrum. For an RGB value lightlab reports ``Y = RGB_LUMINANCE . rgb`` as the
radiometric value (the luminance-weighted radiant value, in the light's unit) and ``K_D65 Y`` as
the photometric one: that is exact for D65-white light and an *assumption* for anything else,
and every table row says which basis it used.

References
----------
-   :cite:`CIE2018` CIE 015:2018 Colorimetry, 4th edition. CIE, Vienna (2018). DOI
    10.25039/TR.015.2018. (The CIE 1931 2 degree observer, whose ybar is V(lambda); D65.)
-   :cite:`CIE1926` CIE (1926). The CIE 1924 photopic luminous efficiency function V(lambda),
    identical to ybar of the CIE 1931 2 degree observer.
-   :cite:`BIPM2019` BIPM (2019). The International System of Units (SI), 9th edition: the candela,
    K_cd = 683 lm/W for monochromatic radiation of frequency 540e12 Hz.
-   :cite:`CIE2019` ISO/CIE 23539:2023 (CIE S 010/E:2004) Photometry - The CIE system of physical
    photometry (K_m = 683 lm/W; quantities, symbols and units).
-   :cite:`IEC1999` IEC 61966-2-1:1999 sRGB (the Y row 0.2126, 0.7152, 0.0722).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lightlab.physics.colour import Y_NORMALISATION, Spectrum, cmf, rgb_to_xyz, spectrum_to_XYZ
from lightlab.physics.lights import AmbientLight, DirectionalLight, PointLight, SpotLight

__all__ = [
    "probe_photometry",
    "K_m",
    "V",
    "luminous",
    "luminous_efficacy",
    "K_D65",
    "RGB_LUMINANCE",
    "luminous_from_rgb",
    "Quantity",
    "is_photometric",
    "QUANTITIES",
    "quantity",
    "convert",
    "LightRow",
    "light_table",
]

K_m = 683.0
"""Maximum luminous efficacy of photopic vision, lm/W.

The candela's definition fixes 683 lm/W at 540e12 Hz (555.17 nm in vacuum, 555.016 nm in
standard air); V(555 nm) = 1 in the CIE table, so 1 W at 555 nm is 683 lm.
"""

RGB_LUMINANCE: tuple[float, float, float] = (0.2126, 0.7152, 0.0722)
"""The Y row of linear sRGB to XYZ, IEC 61966-2-1's four decimals (sums to 1: RGB white has Y = 1).

:data:`lightlab.physics.colour.MATRIX_LINEAR_sRGB_TO_XYZ` (derived from the primaries and D65) agrees to 4e-5.
"""


def _finite(value: Any, name: str) -> float:
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _spectrum(s: Any) -> Spectrum:
    if not isinstance(s, Spectrum):
        raise ValueError(f"expected a Spectrum, got {type(s).__name__}")
    return s


def V(wavelength_nm: Any) -> np.ndarray:
    """Photopic luminous efficiency V(lambda), dimensionless: ybar of the CIE 1931 2 degree observer.

    (The CIE 1924 V(lambda).) Linear interpolation of the 1 nm table, 0 outside 360..830 nm.

    Parameters
    ----------
    wavelength_nm
        Wavelengths, nm, any shape.

    Returns
    -------
    np.ndarray
        V at each wavelength, the same shape.

    Examples
    --------
    >>> float(V(555.0)), float(K_m * V(555.0))
    (1.0, 683.0)
    """
    return cmf(wavelength_nm)[..., 1]


def luminous(s: Spectrum) -> float:
    """``K_m int s(l) V(l) dl``: the photometric counterpart of a spectral radiometric quantity.

    W/nm -> lm, W/sr/nm -> cd, W/m^2/nm -> lx, W/m^2/sr/nm -> cd/m^2 (a line's power in W, W/sr,
    ... gives ``K_m V(lambda0) power``). Exact for the piecewise-linear spectrum
    (:func:`lightlab.physics.colour.spectrum_to_XYZ` with ``absolute=True``, times K_m).

    Parameters
    ----------
    s
        The spectrum.

    Returns
    -------
    float
        The photometric value (lm, cd, lx or cd/m^2).

    Examples
    --------
    >>> luminous(Spectrum.monochromatic(555.0, 1.0))  # 1 W at 555 nm
    683.0
    """
    return K_m * float(spectrum_to_XYZ(_spectrum(s), absolute=True)[1])


def luminous_efficacy(s: Spectrum) -> float:
    """Luminous efficacy of radiation, lm/W: ``luminous(s) / s.total()``.

    Parameters
    ----------
    s
        The spectrum (relative or absolute; the ratio does not depend on its scale).

    Returns
    -------
    float
        lm/W; a line gives ``K_m V(lambda0)``.

    Examples
    --------
    >>> luminous_efficacy(Spectrum.monochromatic(555.0, 3.0))
    683.0
    >>> luminous_efficacy(Spectrum.constant(0.0))
    Traceback (most recent call last):
    ...
    ValueError: luminous efficacy of a zero spectrum is undefined
    """
    total = _spectrum(s).total()
    if not total > 0.0:
        raise ValueError("luminous efficacy of a zero spectrum is undefined")
    return luminous(s) / total


K_D65: float = luminous_efficacy(Spectrum.illuminant("D65"))
"""Luminous efficacy of CIE D65 over 360..830 nm, lm/W (about 184.4): the assumption for RGB lights.

D65 as :meth:`lightlab.physics.colour.Spectrum.illuminant` gives it (colour-science's table to 780 nm,
continued to 830 nm by the CIE daylight formula, as the CIE's own table is).
"""


def luminous_from_rgb(rgb: Any) -> float | np.ndarray:
    """``K_D65 * Y(rgb)``: the photometric value of an RGB radiometric value, *assuming D65 white*.

    RGB has no spectrum, so no photometric value follows from it. lightlab assumes that an RGB
    light is D65-white light of the same luminance-weighted radiant value ``Y = RGB_LUMINANCE .
    rgb`` and reports the result as such an assumption (exact for grey RGB of D65-white light).

    Parameters
    ----------
    rgb
        Linear RGB radiometric value(s) (W, W/sr, W/m^2 or W/(m^2 sr)), a scalar (grey) or
        (..., 3), finite and >= 0.

    Returns
    -------
    float or np.ndarray
        lm, cd, lx or cd/m^2; a float for one value.

    Examples
    --------
    >>> luminous_from_rgb([1.0, 1.0, 1.0]) == K_D65
    True
    """
    a = _rgb(rgb, "rgb")
    y = a @ np.asarray(RGB_LUMINANCE)
    out = K_D65 * y
    return float(out) if np.ndim(out) == 0 else out


def _rgb(rgb: Any, name: str) -> np.ndarray:
    if isinstance(rgb, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name} must be a number or RGB triples, got {rgb!r}")
    try:
        a = np.asarray(rgb, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or RGB triples, got {rgb!r}") from None
    if a.ndim == 0:
        a = np.full(3, float(a))
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name} must be a number or RGB triples (..., 3), got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise ValueError(f"{name} must be finite and >= 0")
    return a


# -- quantities and units -------------------------------------------------------------------------
@dataclass(frozen=True)
class Quantity:
    """A radiometric quantity and its photometric partner: names, symbols, SI units.

    Attributes
    ----------
    radiometric, symbol, unit
        e.g. ``"radiant intensity"``, ``"I"``, ``"W/sr"``.
    photometric, photometric_symbol, photometric_unit
        e.g. ``"luminous intensity"``, ``"I_v"``, ``"cd"``.

    Examples
    --------
    >>> quantity("cd").radiometric
    'radiant intensity'
    """

    radiometric: str
    symbol: str
    unit: str
    photometric: str
    photometric_symbol: str
    photometric_unit: str

    def to_dict(self) -> dict[str, str]:
        """JSON-ready dict of the six fields.

        Examples
        --------
        >>> quantity("lx").to_dict()["photometric"]
        'illuminance'
        """
        return {
            "radiometric": self.radiometric,
            "symbol": self.symbol,
            "unit": self.unit,
            "photometric": self.photometric,
            "photometric_symbol": self.photometric_symbol,
            "photometric_unit": self.photometric_unit,
        }


QUANTITIES: tuple[Quantity, ...] = (
    Quantity("radiant energy", "Q", "J", "luminous energy", "Q_v", "lm s"),
    Quantity("radiant flux", "Phi", "W", "luminous flux", "Phi_v", "lm"),
    Quantity("radiant intensity", "I", "W/sr", "luminous intensity", "I_v", "cd"),
    Quantity("irradiance", "E", "W/m^2", "illuminance", "E_v", "lx"),
    Quantity("radiant exitance", "M", "W/m^2", "luminous exitance", "M_v", "lm/m^2"),
    Quantity("radiance", "L", "W/(m^2 sr)", "luminance", "L_v", "cd/m^2"),
)
"""The six radiometric quantities (SI units) and their photometric partners (CIE S 010)."""

# unit -> (dimension, photometric?); irradiance and exitance share a dimension (per area)
_UNITS: dict[str, tuple[str, bool]] = {
    "J": ("energy", False),
    "lm s": ("energy", True),
    "W": ("flux", False),
    "lm": ("flux", True),
    "W/sr": ("intensity", False),
    "cd": ("intensity", True),
    "W/m^2": ("per area", False),
    "lx": ("per area", True),
    "lm/m^2": ("per area", True),
    "W/(m^2 sr)": ("radiance", False),
    "cd/m^2": ("radiance", True),
}

_ALIASES = {
    "lm*s": "lm s",
    "lm.s": "lm s",
    "W/m2": "W/m^2",
    "lm/m2": "lm/m^2",
    "W/m^2/sr": "W/(m^2 sr)",
    "W/(sr m^2)": "W/(m^2 sr)",
    "W/m2/sr": "W/(m^2 sr)",
    "cd/m2": "cd/m^2",
    "nit": "cd/m^2",
}


def _unit(unit: Any) -> str:
    if isinstance(unit, str):
        u = _ALIASES.get(unit.strip(), unit.strip())
        if u in _UNITS:
            return u
    raise ValueError(f"unknown unit {unit!r} (known: {', '.join(_UNITS)})")


def is_photometric(unit: str) -> bool:
    """Whether ``unit`` is a photometric unit (lm, cd, lx, lm/m^2, cd/m^2, lm s).

    Examples
    --------
    >>> is_photometric("cd"), is_photometric("W/m^2/sr")
    (True, False)
    """
    return _UNITS[_unit(unit)][1]


def quantity(name: str) -> Quantity:
    """The :class:`Quantity` named by a radiometric or photometric name (any case) or unit.

    ``"W/m^2"`` is the unit of both irradiance and radiant exitance; it gives irradiance (use the
    name for exitance).

    Examples
    --------
    >>> quantity("luminous flux").unit, quantity("W/sr").photometric_unit
    ('W', 'cd')
    >>> quantity("brightness")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: unknown quantity 'brightness' (known: radiant energy, luminous energy, ...
    """
    if isinstance(name, str):
        key = name.strip().lower()
        for q in QUANTITIES:
            if key in (q.radiometric, q.photometric):
                return q
        try:
            u = _unit(name)
        except ValueError:
            u = None
        for q in QUANTITIES:
            if u in (q.unit, q.photometric_unit):
                return q
    names = ", ".join(f"{q.radiometric}, {q.photometric}" for q in QUANTITIES)
    raise ValueError(f"unknown quantity {name!r} (known: {names}; or a unit: {', '.join(_UNITS)})")


def convert(value: float, from_unit: str, to_unit: str, spectrum: Spectrum | None = None) -> float:
    """Convert a value between a radiometric unit and its photometric partner.

    ``photometric = radiometric x efficacy``: the efficacy is :func:`luminous_efficacy` of
    ``spectrum`` (a line gives K_m V(lambda0)), or :data:`K_D65` without one (the RGB
    assumption: D65-white light). The value is a *total* (integrated over wavelength). Pairs:
    J <-> lm s, W <-> lm, W/sr <-> cd, W/m^2 <-> lx (and lm/m^2), W/(m^2 sr) <-> cd/m^2; a unit to
    itself (and lx <-> lm/m^2) is the identity.

    Parameters
    ----------
    value
        The value in ``from_unit``, finite.
    from_unit, to_unit
        Units, e.g. ``"W/sr"`` and ``"cd"``.
    spectrum
        The light's spectrum (its scale does not matter), or None for the D65 assumption.

    Returns
    -------
    float
        The value in ``to_unit``.

    Examples
    --------
    >>> convert(1.0, "W", "lm", Spectrum.monochromatic(555.0))
    683.0
    >>> convert(683.0, "cd", "W/sr", Spectrum.monochromatic(555.0))
    1.0
    >>> convert(1.0, "W/sr", "lx")
    Traceback (most recent call last):
    ...
    ValueError: W/sr and lx measure different quantities
    """
    v = _finite(value, "value")
    a, b = _unit(from_unit), _unit(to_unit)
    (dim_a, photo_a), (dim_b, photo_b) = _UNITS[a], _UNITS[b]
    if dim_a != dim_b:
        raise ValueError(f"{from_unit} and {to_unit} measure different quantities")
    if photo_a == photo_b:
        return v
    efficacy = K_D65 if spectrum is None else luminous_efficacy(_spectrum(spectrum))
    if not photo_a:
        return v * efficacy
    if efficacy == 0.0:
        raise ValueError(f"the spectrum has no luminous efficacy (invisible); cannot convert {from_unit} to {to_unit}")
    return v / efficacy


# -- light tables ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class LightRow:
    """One quantity of a light, radiometric and photometric.

    Attributes
    ----------
    quantity
        The radiometric quantity's name (a :class:`Quantity` name: ``"radiant intensity"``, ...).
    radiometric, radiometric_unit
        Its value and SI unit (for an RGB light, the Y row of the RGB value).
    photometric, photometric_unit
        The photometric value and unit.
    basis
        ``"spectrum <label>"`` or ``"RGB, assumed D65 white"``.

    Examples
    --------
    >>> row = light_table(PointLight(intensity=1.0))[0]
    >>> row.quantity, row.radiometric, row.radiometric_unit, row.photometric_unit, row.basis
    ('radiant intensity', 1.0, 'W/sr', 'cd', 'RGB, assumed D65 white')
    """

    quantity: str
    radiometric: float
    radiometric_unit: str
    photometric: float
    photometric_unit: str
    basis: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the six fields.

        Examples
        --------
        >>> sorted(light_table(AmbientLight(1.0))[0].to_dict())
        ['basis', 'photometric', 'photometric_unit', 'quantity', 'radiometric', 'radiometric_unit']
        """
        return {
            "quantity": self.quantity,
            "radiometric": self.radiometric,
            "radiometric_unit": self.radiometric_unit,
            "photometric": self.photometric,
            "photometric_unit": self.photometric_unit,
            "basis": self.basis,
        }


_RGB_BASIS = "RGB, assumed D65 white"


def _is_area_light(light: Any) -> bool:
    """An area light (:class:`lightlab.scene.schema.AreaLight`) by its ``kind``: physics knows no
    Scene."""
    return getattr(light, "kind", None) == "area"


def light_table(light: Any, spectrum: Spectrum | None = None, area_m2: float | None = None) -> list[LightRow]:
    """The radiometric and photometric values of a lightlab light.

    - :class:`~lightlab.physics.lights.PointLight`: intensity I (W/sr -> cd) and flux 4 pi I (W -> lm).
    - :class:`~lightlab.physics.lights.SpotLight`: peak (on-axis) intensity (W/sr -> cd) and
      ``light.flux()`` = I x profile solid angle (W -> lm).
    - :class:`~lightlab.physics.lights.DirectionalLight`, :class:`~lightlab.physics.lights.AmbientLight`:
      irradiance (W/m^2 -> lx).
    - :class:`lightlab.scene.schema.AreaLight`: radiance (W/(m^2 sr) -> cd/m^2) and, with
      ``area_m2``, the flux ``pi L A`` of a one-sided Lambertian emitter (W -> lm).

    Fluxes are those of the physical light (a seed attenuation changes none of them).

    Parameters
    ----------
    light
        The light.
    spectrum
        None: the light's RGB value gives the radiometric value ``RGB_LUMINANCE . rgb`` and the
        photometric one :func:`luminous_from_rgb` (the D65 assumption). A spectrum: the light's
        *spectral* quantity (W/sr/nm for point and spot lights, W/m^2/nm for directional and
        ambient, W/m^2/sr/nm for area lights) replaces its RGB value: the radiometric value is
        ``spectrum.total()`` and the photometric one :func:`luminous` (times the geometric factor
        for fluxes).
    area_m2
        Emitting area of an area light, m^2, > 0 (area lights only).

    Returns
    -------
    list[LightRow]

    Examples
    --------
    >>> rows = light_table(PointLight(intensity=1.0), Spectrum.monochromatic(555.0))
    >>> [(r.quantity, round(r.radiometric / math.pi, 12), round(r.photometric / math.pi, 9)) for r in rows][1]
    ('radiant flux', 4.0, 2732.0)
    >>> rows[1].basis
    'spectrum 555 nm line'
    """
    if area_m2 is not None:
        area = _finite(area_m2, "area_m2")
        if not area > 0.0:
            raise ValueError(f"area_m2 must be > 0, got {area_m2!r}")
    if spectrum is not None:
        s = _spectrum(spectrum)
        basis = f"spectrum {s.label}"
        radiometric, photometric = s.total(), luminous(s)

        def pair(rgb: Any, factor: float = 1.0) -> tuple[float, float]:
            return factor * radiometric, factor * photometric
    else:
        basis = _RGB_BASIS

        def pair(rgb: Any, factor: float = 1.0) -> tuple[float, float]:
            y = float(_rgb(rgb, "light value") @ np.asarray(RGB_LUMINANCE))
            return factor * y, factor * K_D65 * y

    def row(name: str, values: tuple[float, float]) -> LightRow:
        q = quantity(name)
        return LightRow(q.radiometric, values[0], q.unit, values[1], q.photometric_unit, basis)

    if _is_area_light(light):
        rows = [row("radiance", pair(light.radiance))]
        if area_m2 is not None:
            rows.append(row("radiant flux", pair(light.radiance, math.pi * area)))
        return rows
    if area_m2 is not None:
        raise ValueError("area_m2 applies to area lights only")
    if isinstance(light, SpotLight):
        flux = pair(light.flux()) if spectrum is None else pair(None, light.profile.solid_angle())
        return [row("radiant intensity", pair(light.intensity)), row("radiant flux", flux)]
    if isinstance(light, PointLight):
        flux = pair(light.flux()) if spectrum is None else pair(None, 4.0 * math.pi)
        return [row("radiant intensity", pair(light.intensity)), row("radiant flux", flux)]
    if isinstance(light, (DirectionalLight, AmbientLight)):
        return [row("irradiance", pair(light.irradiance))]
    raise ValueError(f"no photometric table for a {type(light).__name__}")


# -- probes ---------------------------------------------------------------------------------------
_SPECTRAL_BASIS = "spectral: K_m integral(ybar) Y"


def probe_photometry(values: Any, spectral: bool) -> tuple[list[tuple[float, float]], str]:
    """Illuminance (lx) and luminance (cd/m^2) of probes from their irradiance E and radiance L.

    Parameters
    ----------
    values
        (E, L) pairs of linear RGB triples, one per probe: W/m^2 and W/(m^2 sr) for an RGB scene;
        for a spectral scene the relative XYZ of the spectral E and L as linear RGB (Mitsuba's
        matrix, :func:`lightlab.physics.colour.rgb_to_xyz` gives the XYZ back).
    spectral
        True: exact, ``K_m * Y_NORMALISATION * Y`` (K_m times the integral of the spectrum
        against ybar); False: :func:`luminous_from_rgb`, under the D65-white assumption.

    Returns
    -------
    list of (E_v, L_v), str
        One pair per probe (a value beyond the float range, or NaN, is the largest float, like
        every lightlab value), and the basis the values rest on.
    """
    big = float(np.finfo(float).max)

    def capped(x: float) -> float:  # beyond the float range: the largest float, like every lightlab value
        return min(x, big) if x == x else big

    with np.errstate(over="ignore", invalid="ignore"):
        if spectral:
            k = K_m * Y_NORMALISATION
            return [(capped(k * float(rgb_to_xyz(E)[1])), capped(k * float(rgb_to_xyz(L)[1]))) for E, L in values], \
                _SPECTRAL_BASIS
        return [(capped(float(luminous_from_rgb(E))), capped(float(luminous_from_rgb(L)))) for E, L in values], \
            _RGB_BASIS
