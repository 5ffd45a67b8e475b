"""
Colour
======

Spectra, the CIE 1931 colorimetry that turns them into XYZ, chromaticities and linear sRGB, and
the sRGB gamut test. The only module of lightlab that imports colour-science (its data: the CMF
table, the illuminants, the sRGB primaries and matrices, the sRGB transfer curve); the integrals
are lightlab's own, exact for the piecewise-linear functions they integrate.

Constants

- :data:`CMF_RANGE`          (360, 830) nm: the CIE 1931 table's range and Mitsuba's spectral range.
- :data:`D65_XY`             the CIE D65 white point (0.3127, 0.3290).
- :data:`SRGB_PRIMARIES_XY`  the R, G, B primaries of sRGB, (3, 2).
- :data:`Y_NORMALISATION`    integral of ybar over 360..830 nm (nm): Y of a unit spectrum is 1.
- :data:`MATRIX_LINEAR_sRGB_TO_XYZ`, :data:`MATRIX_XYZ_TO_LINEAR_sRGB` the sRGB matrices.
- :data:`PLANCK_CONSTANT`, :data:`SPEED_OF_LIGHT`, :data:`BOLTZMANN_CONSTANT` (CODATA 2018, exact).
- :data:`GAMUT_TOLERANCE`    the relative tolerance of :func:`gamut_check` (1e-12 of Y).

Spectra

- :class:`Spectrum`          a sampled (piecewise-linear) spectrum or a monochromatic line.
- :func:`planck_radiance`    Planck's law, W m^-2 sr^-1 nm^-1.

Colorimetry

- :func:`cmf`                the CIE 1931 2 degree colour-matching functions xbar, ybar, zbar.
- :func:`spectrum_to_XYZ`    tristimulus values (relative, Mitsuba's convention, or absolute).
- :func:`spectral_nodes`, :func:`node_weights`  wavelength nodes and their XYZ quadrature weights.
- :func:`XYZ_to_xy`, :func:`xy_to_XYZ`  chromaticity coordinates.
- :func:`XYZ_to_linear_sRGB`, :func:`linear_sRGB_to_XYZ`, :func:`sRGB_encode`  sRGB.
- :func:`spectral_locus_xy`, :func:`spectral_locus_wavelengths`  the spectral locus.
- :class:`GamutCheck`, :func:`gamut_check`  is a colour inside the sRGB gamut, and by how much not.

Conventions
-----------
- Wavelengths are in nm. A spectrum's values are a spectral quantity per nm (W/nm, W/sr/nm,
  W/m^2/nm, W/m^2/sr/nm) or a relative SPD; XYZ carry the spectrum's unit (times nm for
  ``absolute=True``).
- Relative XYZ (the default) follow Mitsuba 3's ``spectrum_to_xyz``: ``XYZ = int s cmf dl /
  Y_NORMALISATION``, so a constant spectrum of 1 has Y = 1. Absolute XYZ are the bare integrals
  (no K_m: :mod:`lightlab.physics.photometry` multiplies by K_m = 683 lm/W).
- Integrals are exact for the product of two piecewise-linear functions, the spectrum's linear
  interpolant and the CMF table's, on the union of their breakpoints (clipped to 360..830 nm).
- Invalid input (NaN, Inf, negative spectral values, wrong shapes) raises :class:`ValueError`
  with a short message naming the problem; no function returns NaN.

References
----------
-   :cite:`CIE2018` CIE 015:2018 Colorimetry, 4th edition. Commission Internationale de
    l'Eclairage, Vienna (2018). DOI 10.25039/TR.015.2018. (Tristimulus integrals, chromaticity
    coordinates, the D65 and A illuminants, the white point of D65 to four decimals.)
-   :cite:`CIE1931` CIE 1931 2 degree standard colorimetric observer, tabulated at 1 nm from 360
    to 830 nm in CIE 015:2018 (and ISO/CIE 11664-1:2019); the table colour-science ships as
    ``MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]``.
-   :cite:`IEC1999` IEC 61966-2-1:1999 Multimedia systems and equipment - Colour measurement and
    management - Part 2-1: Default RGB colour space - sRGB. (Primaries, D65 white, transfer curve.)
-   :cite:`CODATA2018` Tiesinga, E., Mohr, P. J., Newell, D. B., & Taylor, B. N. (2021). CODATA
    recommended values of the fundamental physical constants: 2018. Reviews of Modern Physics,
    93, 025010. (h, c, k exact since the 2019 SI; Wien's displacement constant b.)
-   :cite:`Jakob2022` Jakob, W., et al. Mitsuba 3, ``include/mitsuba/core/spectrum.h``:
    ``MI_CIE_MIN`` = 360, ``MI_CIE_MAX`` = 830, ``spectrum_to_xyz`` and
    ``MI_CIE_Y_NORMALIZATION`` (the Y normalisation convention; Mitsuba's constant,
    1/106.7502593994140625, belongs to its own 95-sample table and is 0.1 % from this module's
    :data:`Y_NORMALISATION`), and its own sRGB matrix (0.412453, 0.357580, ...).
-   :cite:`Mansencal2024` Mansencal, T., et al. Colour 0.4 (colour-science), https://www.colour-science.org/.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np

_NUMPY_PRINT_OPTIONS = np.get_printoptions()
with warnings.catch_warnings():
    # colour-science warns at import when SciPy is missing; nothing lightlab uses needs SciPy.
    warnings.filterwarnings("ignore", message=r'.*"?SciPy"? related API features are not available')
    import colour
# colour-science switches numpy to its 1.13 print style process-wide on import; put numpy back
np.set_printoptions(**_NUMPY_PRINT_OPTIONS)
del _NUMPY_PRINT_OPTIONS

__all__ = [
    "CMF_RANGE",
    "D65_XY",
    "SRGB_PRIMARIES_XY",
    "Y_NORMALISATION",
    "MATRIX_LINEAR_sRGB_TO_XYZ",
    "MATRIX_XYZ_TO_LINEAR_sRGB",
    "SRGB_TO_XYZ",
    "rgb_to_xyz",
    "xyz_to_rgb",
    "PLANCK_CONSTANT",
    "SPEED_OF_LIGHT",
    "BOLTZMANN_CONSTANT",
    "GAMUT_TOLERANCE",
    "Spectrum",
    "planck_radiance",
    "cmf",
    "spectrum_to_XYZ",
    "spectral_nodes",
    "node_weights",
    "XYZ_to_xy",
    "xy_to_XYZ",
    "XYZ_to_linear_sRGB",
    "linear_sRGB_to_XYZ",
    "sRGB_encode",
    "spectral_locus_xy",
    "spectral_locus_wavelengths",
    "GamutCheck",
    "gamut_check",
]

_OBSERVER = "CIE 1931 2 Degree Standard Observer"


def _read_only(a: Any) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


# -- constants ------------------------------------------------------------------------------------
CMF_RANGE: tuple[float, float] = (360.0, 830.0)
"""Wavelength range (nm) of the CIE 1931 table and of Mitsuba's spectra (MI_CIE_MIN, MI_CIE_MAX)."""

PLANCK_CONSTANT = 6.62607015e-34
"""h, J s (CODATA 2018, exact)."""

SPEED_OF_LIGHT = 299792458.0
"""c, m/s (CODATA 2018, exact)."""

BOLTZMANN_CONSTANT = 1.380649e-23
"""k, J/K (CODATA 2018, exact)."""

GAMUT_TOLERANCE = 1e-12
"""A colour is inside the sRGB gamut when every linear sRGB component is >= -GAMUT_TOLERANCE * Y."""

_CMF_TABLE = colour.MSDS_CMFS[_OBSERVER]
_CMF_WAVELENGTHS = _read_only(_CMF_TABLE.wavelengths)
_CMF_VALUES = _read_only(_CMF_TABLE.values)
if not (
    _CMF_WAVELENGTHS[0] == CMF_RANGE[0]
    and _CMF_WAVELENGTHS[-1] == CMF_RANGE[1]
    and np.all(np.diff(_CMF_WAVELENGTHS) > 0)
    and _CMF_VALUES.shape == (_CMF_WAVELENGTHS.size, 3)
):  # pragma: no cover - a colour-science release with another table
    raise ImportError(f"colour-science's {_OBSERVER} table does not span {CMF_RANGE} nm")

D65_XY: np.ndarray = _read_only(colour.CCS_ILLUMINANTS[_OBSERVER]["D65"])
"""CIE D65 chromaticity (x, y) = (0.3127, 0.3290) (CIE 015:2018, four decimals; read-only)."""

SRGB_PRIMARIES_XY: np.ndarray = _read_only(colour.RGB_COLOURSPACES["sRGB"].primaries)
"""sRGB primaries (x, y) of R, G, B: (0.64, 0.33), (0.30, 0.60), (0.15, 0.06) (IEC 61966-2-1)."""

MATRIX_LINEAR_sRGB_TO_XYZ: np.ndarray = _read_only(
    colour.normalised_primary_matrix(SRGB_PRIMARIES_XY, D65_XY)
)
"""Linear sRGB -> XYZ (Y of RGB white = 1), derived from :data:`SRGB_PRIMARIES_XY` and :data:`D65_XY`.

colour-science's normalised primary matrix; its rows agree with IEC 61966-2-1's four-decimal
matrix (0.4124, 0.3576, 0.1805, ...) to 4e-5, and, unlike that rounded one, it maps RGB grey
exactly onto D65 and is the exact inverse of :data:`MATRIX_XYZ_TO_LINEAR_sRGB`.
"""

MATRIX_XYZ_TO_LINEAR_sRGB: np.ndarray = _read_only(np.linalg.inv(MATRIX_LINEAR_sRGB_TO_XYZ))
"""XYZ -> linear sRGB, the inverse of :data:`MATRIX_LINEAR_sRGB_TO_XYZ`."""


# -- validation helpers ---------------------------------------------------------------------------
def _finite_array(value: Any, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be numbers, got {value!r}")
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {value!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _triples(value: Any, name: str) -> np.ndarray:
    a = _finite_array(value, name)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    return a


def _scalar(value: Any, name: str, *, positive: bool = False) -> float:
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0.0 or (positive and v == 0.0):
        raise ValueError(f"{name} must be finite and {'> 0' if positive else '>= 0'}, got {value!r}")
    return v


def _format_number(x: float) -> str:
    """Short form for labels: 0.01, 2, 3000, 1e-4, 2.5e+06 -> 2.5e6."""
    if x != 0.0 and (abs(x) < 1e-3 or abs(x) >= 1e6):
        mantissa, exponent = f"{x:.6g}".split("e") if "e" in f"{x:.6g}" else (f"{x:.6g}", "0")
        if exponent == "0":  # .6g chose fixed notation; force scientific
            mantissa, exponent = f"{x:.5e}".split("e")
            mantissa = mantissa.rstrip("0").rstrip(".")
        return f"{mantissa}e{int(exponent)}"
    return f"{x:.6g}"


_SCALED_LABEL = re.compile(r"^(?P<base>.*) x (?P<scale>[-+0-9.eE]+)$")


def _scaled_label(label: str, k: float) -> str:
    """``label x k``, folding k into a trailing `` x <factor>`` ("D65 x 0.01" x 2 -> "D65 x 0.02")."""
    m = _SCALED_LABEL.match(label)
    if m and m.group("base"):
        try:
            k *= float(m.group("scale"))
            label = m.group("base")
        except ValueError:
            pass
    return label if k == 1.0 else f"{label} x {_format_number(k)}"


# -- Planck's law ---------------------------------------------------------------------------------
def planck_radiance(wavelength_nm: Any, temperature_K: float) -> np.ndarray:
    """Spectral radiance of a blackbody (Planck's law), W m^-2 sr^-1 nm^-1.

    ``L(l, T) = 2 h c^2 / l^5 / (exp(h c / (l k T)) - 1)`` with the exact CODATA 2018 values of
    h, c and k, in vacuum (n = 1), per nanometre of wavelength (1e-9 times the SI per-metre value).

    Parameters
    ----------
    wavelength_nm
        Wavelengths l, nm, > 0, any shape.
    temperature_K
        Thermodynamic temperature T, K, > 0.

    Returns
    -------
    np.ndarray
        L, W m^-2 sr^-1 nm^-1, the shape of ``wavelength_nm``; 0 where exp overflows (very cold).

    Examples
    --------
    >>> float(planck_radiance(500.0, 5500.0))  # doctest: +NUMBER
    20474.437
    """
    w = _finite_array(wavelength_nm, "wavelengths")
    if np.any(w <= 0.0):
        raise ValueError("wavelengths must be > 0 nm")
    try:
        t = _scalar(temperature_K, "temperature", positive=True)
    except ValueError:
        raise ValueError(f"temperature must be > 0 K, got {temperature_K!r}") from None
    lam = w * 1e-9  # m
    h, c, k = PLANCK_CONSTANT, SPEED_OF_LIGHT, BOLTZMANN_CONSTANT
    with np.errstate(over="ignore"):
        denominator = np.expm1(h * c / (lam * k * t))
        return 2.0 * h * c * c / lam**5 / denominator * 1e-9


# -- spectra --------------------------------------------------------------------------------------
_KINDS = ("samples", "constant", "illuminant", "blackbody", "monochromatic")


D_SERIES_CCT = {"D50": 5000.0, "D55": 5500.0, "D65": 6500.0, "D75": 7500.0}
"""Nominal correlated colour temperatures (K) of the CIE daylight illuminants; the CIE computes their
SPDs at ``T x 1.4388 / 1.4380`` (the 1968 revision of c2), e.g. 6504 K for D65."""


@lru_cache(maxsize=None)
def _illuminant_values(name: str) -> tuple[float, ...]:
    sd = colour.SDS_ILLUMINANTS[name].copy()
    end = float(sd.shape.end)
    if name in D_SERIES_CCT and end < CMF_RANGE[1]:
        # colour-science's daylight tables stop at 780 nm; the CIE's run to 830 nm. Beyond the table,
        # the CIE's own definition: S0 + M1 S1 + M2 S2 at the illuminant's CCT (reproduces D65's table
        # to 8e-6), scaled to meet the table at its last sample.
        xy = colour.temperature.CCT_to_xy_CIE_D(D_SERIES_CCT[name] * 1.4388 / 1.4380)
        daylight = colour.colorimetry.sd_CIE_illuminant_D_series(xy)
        tail = np.arange(end + 5.0, CMF_RANGE[1] + 1.0, 5.0)
        k = float(sd[end]) / float(daylight[end])
        wavelengths = np.concatenate([sd.wavelengths, tail])
        values = np.concatenate([sd.values, k * daylight[tail]])
    else:
        wavelengths, values = sd.wavelengths, sd.values
    grid = np.arange(CMF_RANGE[0], CMF_RANGE[1] + 1.0, 1.0)
    # linear between the table's samples; beyond a table that ends early, its last value
    return tuple(float(v) for v in np.interp(grid, wavelengths, values))


def _grid_1nm() -> tuple[float, ...]:
    return tuple(float(w) for w in _CMF_WAVELENGTHS)


@dataclass(frozen=True, repr=False)
class Spectrum:
    """A spectrum: a piecewise-linear function of wavelength, or a monochromatic line.

    Sampled spectra are the linear interpolant of their samples and 0 outside their first and
    last sample (as Mitsuba's ``regular`` and ``irregular`` spectra). A *line* (``kind =
    "monochromatic"``) is a Dirac delta at ``wavelengths[0]`` of integral ``values[0]``: it has
    no value at a wavelength, only integrals.

    Parameters
    ----------
    wavelengths
        Sample wavelengths, nm, finite, > 0, strictly increasing, at least 2 samples; a line has
        exactly one.
    values
        Spectral values at the samples, finite and >= 0, in the spectrum's unit per nm (W/sr/nm,
        W/m^2/sr/nm, ..., or a relative SPD); for a line its power (the unit without /nm).
    kind
        ``"samples"``, ``"constant"``, ``"illuminant"``, ``"blackbody"`` or ``"monochromatic"``.
    label
        Human-readable description, e.g. ``"D65 x 0.01"``, ``"700 nm line"``.

    Build spectra with the classmethods (:meth:`from_samples`, :meth:`constant`,
    :meth:`illuminant`, :meth:`blackbody`, :meth:`monochromatic`); each raises ValueError with a
    short message naming the problem.

    Examples
    --------
    >>> s = Spectrum.from_samples([400.0, 500.0, 600.0], [0.0, 2.0, 1.0])
    >>> s.label
    'samples (3 values, 400-600 nm)'
    >>> [float(v) for v in s([350.0, 450.0, 550.0, 600.0, 650.0])]
    [0.0, 1.0, 1.5, 1.0, 0.0]
    >>> s.total()  # nm x value: (100 * 2 + 100 * 3) / 2
    250.0
    >>> Spectrum.monochromatic(700.0).label, Spectrum.monochromatic(700.0).is_line
    ('700 nm line', True)
    """

    wavelengths: tuple[float, ...]
    values: tuple[float, ...]
    kind: str = "samples"
    label: str = ""

    KINDS: ClassVar[tuple[str, ...]] = _KINDS

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"unknown spectrum kind {self.kind!r} (known: {', '.join(_KINDS)})")
        w = _finite_array(self.wavelengths, "wavelengths")
        try:
            v = _finite_array(self.values, "values")
        except ValueError:
            raise ValueError("values must be finite and >= 0") from None
        if w.ndim != 1 or v.ndim != 1:
            raise ValueError("wavelengths and values must be one-dimensional")
        if w.size != v.size:
            raise ValueError(f"wavelengths and values differ in length ({w.size} and {v.size})")
        if self.kind == "monochromatic":
            if w.size != 1:
                raise ValueError("a line spectrum has exactly one wavelength and one power")
        elif w.size < 2:
            raise ValueError(f"a sampled spectrum needs at least 2 samples, got {w.size}")
        if np.any(w <= 0.0):
            raise ValueError("wavelengths must be > 0 nm")
        if np.any(np.diff(w) <= 0.0):
            raise ValueError("wavelengths must increase strictly")
        if np.any(v < 0.0):
            raise ValueError("values must be finite and >= 0")
        if not isinstance(self.label, str):
            raise ValueError(f"label must be a string, got {self.label!r}")
        object.__setattr__(self, "wavelengths", tuple(float(x) for x in w))
        object.__setattr__(self, "values", tuple(float(x) for x in v))

    def __repr__(self) -> str:
        if self.is_line:
            return f"Spectrum({self.label!r}, line at {self.wavelengths[0]:g} nm, power {self.values[0]:g})"
        return (
            f"Spectrum({self.label!r}, kind={self.kind!r}, {len(self.values)} samples, "
            f"{self.wavelengths[0]:g}-{self.wavelengths[-1]:g} nm)"
        )

    # -- constructors ---------------------------------------------------------------------------
    @classmethod
    def from_samples(cls, wavelengths: Any, values: Any, label: str | None = None) -> Spectrum:
        """A spectrum from samples (nm, spectral values), linearly interpolated, 0 outside.

        Examples
        --------
        >>> Spectrum.from_samples([500, 400], [1, 1])
        Traceback (most recent call last):
        ...
        ValueError: wavelengths must increase strictly
        >>> Spectrum.from_samples([400, 500], [1, float("nan")])
        Traceback (most recent call last):
        ...
        ValueError: values must be finite and >= 0
        """
        w = _finite_array(wavelengths, "wavelengths")
        if label is None:
            label = f"samples ({w.size} values, {w[0]:g}-{w[-1]:g} nm)" if w.ndim == 1 and w.size else "samples"
        return cls(w, values, "samples", label)

    @classmethod
    def constant(cls, value: float) -> Spectrum:
        """A constant spectrum on 360..830 nm (samples at both ends, 0 outside).

        Examples
        --------
        >>> s = Spectrum.constant(0.5)
        >>> s.wavelengths, s.values, s.label
        ((360.0, 830.0), (0.5, 0.5), 'constant 0.5')
        """
        v = _scalar(value, "constant value")
        return cls(CMF_RANGE, (v, v), "constant", f"constant {_format_number(v)}")

    @classmethod
    def illuminant(cls, name: str, scale: float = 1.0) -> Spectrum:
        """A CIE illuminant's relative SPD (D65 = 100 at 560 nm) on the 1 nm grid 360..830, times scale.

        The data are colour-science's ``SDS_ILLUMINANTS[name]`` on 360..830 nm at 1 nm, linear between
        the table's samples. colour-science's daylight tables (D50, D55, D65, D75) end at 780 nm; beyond,
        the CIE's definition of daylight (S0 + M1 S1 + M2 S2, CIE 015:2018 section 4.1) continues them
        to 830 nm as the CIE's tables do (D65: 60.3125 at 830 nm). Any other table ending early holds
        its last value.

        Parameters
        ----------
        name
            A key of ``colour.SDS_ILLUMINANTS``: ``"A"``, ``"D50"``, ``"D65"``, ``"E"``, ``"FL2"``, ...
        scale
            Factor (>= 0) giving the SPD its unit, e.g. W/m^2/sr/nm per relative unit.

        Examples
        --------
        >>> d65 = Spectrum.illuminant("D65", 0.01)
        >>> d65.label, float(d65(560.0)), len(d65.values)
        ('D65 x 0.01', 1.0, 471)
        >>> Spectrum.illuminant("d65", 0.01) == d65   # names ignore case, as colour-science's do
        True
        >>> Spectrum.illuminant("D66")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: unknown illuminant 'D66' (known: A, B, C, D50, D55, D60, D65, D75, E, FL1, ...)
        """
        names = list(colour.SDS_ILLUMINANTS.keys())
        # colour-science's mapping ignores case; use its own spelling so that "d65" is "D65" throughout
        canonical = next((n for n in names if isinstance(name, str) and n.lower() == name.strip().lower()), None)
        if canonical is None:
            shown = ", ".join(names[:10])
            raise ValueError(f"unknown illuminant {name!r} (known: {shown}, ... {len(names)} in all)")
        k = _scalar(scale, "scale")
        values = tuple(k * v for v in _illuminant_values(canonical))
        return cls(_grid_1nm(), values, "illuminant", _scaled_label(canonical, k))

    @classmethod
    def blackbody(cls, temperature_K: float, scale: float = 1.0) -> Spectrum:
        """Planck spectral radiance, W m^-2 sr^-1 nm^-1, on the 1 nm grid 360..830, times scale.

        See :func:`planck_radiance` (CODATA 2018 exact h, c, k; vacuum).

        Examples
        --------
        >>> s = Spectrum.blackbody(3000.0, 1e-4)
        >>> s.label
        'blackbody 3000 K x 1e-4'
        >>> Spectrum.blackbody(-1.0)
        Traceback (most recent call last):
        ...
        ValueError: temperature must be > 0 K, got -1.0
        """
        k = _scalar(scale, "scale")
        values = k * planck_radiance(_CMF_WAVELENGTHS, temperature_K)
        t = float(temperature_K)
        return cls(_grid_1nm(), tuple(float(v) for v in values), "blackbody",
                   _scaled_label(f"blackbody {_format_number(t)} K", k))

    @classmethod
    def monochromatic(cls, wavelength_nm: float, power: float = 1.0) -> Spectrum:
        """A line: a Dirac delta at ``wavelength_nm`` (nm, > 0) of integral ``power`` (>= 0).

        Examples
        --------
        >>> line = Spectrum.monochromatic(555.0, 2.0)
        >>> line.label, line.total()
        ('555 nm line x 2', 2.0)
        >>> line(555.0)
        Traceback (most recent call last):
        ...
        ValueError: a line spectrum has no value at a wavelength; integrate it
        """
        w = _scalar(wavelength_nm, "wavelength", positive=True)
        p = _scalar(power, "power")
        return cls((w,), (p,), "monochromatic", _scaled_label(f"{_format_number(w)} nm line", p))

    # -- queries --------------------------------------------------------------------------------
    @property
    def is_line(self) -> bool:
        """True for a monochromatic line (a Dirac delta), False for a sampled spectrum.

        Examples
        --------
        >>> Spectrum.constant(1.0).is_line
        False
        """
        return self.kind == "monochromatic"

    def __call__(self, wavelength_nm: Any) -> np.ndarray:
        """Values at wavelengths (nm): linear interpolation, 0 outside [first, last] sample.

        Examples
        --------
        >>> s = Spectrum.constant(2.0)
        >>> [float(v) for v in s([359.0, 360.0, 600.0, 830.0, 831.0])]
        [0.0, 2.0, 2.0, 2.0, 0.0]
        """
        if self.is_line:
            raise ValueError("a line spectrum has no value at a wavelength; integrate it")
        w = _finite_array(wavelength_nm, "wavelengths")
        return np.interp(w, self.wavelengths, self.values, left=0.0, right=0.0)

    def scaled(self, k: float) -> Spectrum:
        """This spectrum times k (>= 0); the label records the factor.

        Examples
        --------
        >>> Spectrum.illuminant("D65", 0.01).scaled(2.0).label
        'D65 x 0.02'
        """
        f = _scalar(k, "scale")
        return Spectrum(self.wavelengths, tuple(f * v for v in self.values), self.kind,
                        _scaled_label(self.label, f))

    def total(self) -> float:
        """Integral over the spectrum's own range (nm x value unit); a line's power.

        Exact for the linear interpolant (the trapezoidal rule on the samples).

        Examples
        --------
        >>> Spectrum.constant(1.0).total()
        470.0
        """
        if self.is_line:
            return self.values[0]
        return float(np.trapezoid(self.values, self.wavelengths))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready ``{"kind", "label", "wavelengths", "values"}`` (nm, spectral values).

        Examples
        --------
        >>> Spectrum.monochromatic(700.0).to_dict()
        {'kind': 'monochromatic', 'label': '700 nm line', 'wavelengths': [700.0], 'values': [1.0]}
        """
        return {
            "kind": self.kind,
            "label": self.label,
            "wavelengths": list(self.wavelengths),
            "values": list(self.values),
        }


# -- colour-matching functions and the tristimulus integral ---------------------------------------
def cmf(wavelength_nm: Any) -> np.ndarray:
    """CIE 1931 2 degree colour-matching functions (xbar, ybar, zbar), dimensionless.

    Linear interpolation of the 1 nm table (colour-science's ``MSDS_CMFS``), 0 outside 360..830 nm.

    Parameters
    ----------
    wavelength_nm
        Wavelengths, nm, any shape.

    Returns
    -------
    np.ndarray
        (..., 3): xbar, ybar, zbar at each wavelength.

    Examples
    --------
    >>> [float(c) for c in cmf(555.0)]
    [0.5120501, 1.0, 0.00575]
    >>> cmf([300.0, 900.0]).tolist()
    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    """
    w = _finite_array(wavelength_nm, "wavelengths")
    return np.stack(
        [np.interp(w, _CMF_WAVELENGTHS, _CMF_VALUES[:, i], left=0.0, right=0.0) for i in range(3)],
        axis=-1,
    )


def _product_integral(t: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact integral of a(l) b(l) for a, b linear on each [t_i, t_i+1].

    ``a`` is (n,) or (n, K), ``b`` is (n, 3); per interval of width h with end values (a0, a1),
    (b0, b1): ``h (2 a0 b0 + a0 b1 + a1 b0 + 2 a1 b1) / 6``. Returns (3,) or (K, 3).
    """
    h = np.diff(t)
    b0, b1 = b[:-1], b[1:]
    left = h[:, None] * (2.0 * b0 + b1)  # multiplies a0
    right = h[:, None] * (b0 + 2.0 * b1)  # multiplies a1
    a0, a1 = a[:-1], a[1:]
    return (a0.T @ left + a1.T @ right) / 6.0


def _union_grid(breakpoints: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """Union of ``breakpoints`` and the CMF table's, clipped to their common range (may be empty)."""
    lo = max(CMF_RANGE[0], float(breakpoints[0]))
    hi = min(CMF_RANGE[1], float(breakpoints[-1]))
    if not lo < hi:
        return np.zeros(0)
    t = np.union1d(_CMF_WAVELENGTHS, np.asarray(breakpoints, dtype=np.float64))
    return t[(t >= lo) & (t <= hi)]


def _absolute_XYZ(s: Spectrum) -> np.ndarray:
    if s.is_line:
        return s.values[0] * cmf(s.wavelengths[0])
    t = _union_grid(s.wavelengths)
    if t.size < 2:
        return np.zeros(3)
    a = np.interp(t, s.wavelengths, s.values)
    b = np.stack([np.interp(t, _CMF_WAVELENGTHS, _CMF_VALUES[:, i]) for i in range(3)], axis=-1)
    return _product_integral(t, a, b)


Y_NORMALISATION: float = float(_absolute_XYZ(Spectrum(CMF_RANGE, (1.0, 1.0), "constant"))[1])
"""Integral of ybar over 360..830 nm, nm (about 106.857): Mitsuba's MI_CIE_Y_NORMALIZATION convention.

Computed from colour-science's 1 nm CIE 1931 table with the exact piecewise-linear rule of
:func:`spectrum_to_XYZ` (the trapezoidal rule for ybar alone), so that a constant spectrum of 1
has Y = 1 exactly. Mitsuba's own constant is 1/106.7502593994140625 (its 95-sample table), 0.1 %
smaller.
"""


def spectrum_to_XYZ(s: Spectrum, absolute: bool = False) -> np.ndarray:
    """CIE 1931 tristimulus values (X, Y, Z) of a spectrum.

    Relative (default, Mitsuba 3's ``spectrum_to_xyz``): ``XYZ = int s(l) cmf(l) dl /
    Y_NORMALISATION``, in the spectrum's own unit (W/m^2/sr/nm gives W/m^2/sr-like "Y = radiance
    weighted by ybar"); a constant spectrum of 1 has Y = 1. Absolute: ``int s cmf dl`` (unit x nm,
    no K_m; :func:`lightlab.physics.photometry.luminous` multiplies Y by K_m).

    The integral is exact for the product of the spectrum's linear interpolant and the CMF
    table's, over the union of their breakpoints clipped to 360..830 nm; a line adds
    ``power * cmf(lambda0)``.

    Parameters
    ----------
    s
        The spectrum.
    absolute
        False for Mitsuba's normalisation, True for the bare integral.

    Returns
    -------
    np.ndarray
        (3,) X, Y, Z.

    Examples
    --------
    >>> float(spectrum_to_XYZ(Spectrum.constant(1.0))[1])
    1.0
    >>> [round(float(c), 4) for c in XYZ_to_xy(spectrum_to_XYZ(Spectrum.illuminant("D65")))]
    [0.3127, 0.329]
    >>> float(spectrum_to_XYZ(Spectrum.monochromatic(555.0), absolute=True)[1])
    1.0
    """
    if not isinstance(s, Spectrum):
        raise ValueError(f"expected a Spectrum, got {type(s).__name__}")
    XYZ = _absolute_XYZ(s)
    return XYZ if absolute else XYZ / Y_NORMALISATION


def _check_step(step_nm: Any) -> int:
    step = _scalar(step_nm, "step_nm", positive=True)
    span = CMF_RANGE[1] - CMF_RANGE[0]
    n = round(span / step)
    if n < 1 or abs(n * step - span) > 1e-9 * span:
        raise ValueError(f"step_nm must divide 470 nm (360..830), got {step_nm!r}")
    return n


def spectral_nodes(step_nm: float = 5.0) -> np.ndarray:
    """Wavelength nodes 360, 360 + step, ..., 830 nm (inclusive); step (nm) must divide 470.

    Examples
    --------
    >>> n = spectral_nodes(5.0)
    >>> n.size, float(n[0]), float(n[-1])
    (95, 360.0, 830.0)
    >>> spectral_nodes(7.0)
    Traceback (most recent call last):
    ...
    ValueError: step_nm must divide 470 nm (360..830), got 7.0
    """
    n = _check_step(step_nm)
    nodes = CMF_RANGE[0] + (CMF_RANGE[1] - CMF_RANGE[0]) * np.arange(n + 1) / n
    nodes[-1] = CMF_RANGE[1]
    return nodes


def node_weights(nodes: Any) -> np.ndarray:
    """XYZ quadrature weights of wavelength nodes (relative convention), (K, 3).

    ``XYZ = sum_k L(lambda_k) W[k]`` equals, to rounding, :func:`spectrum_to_XYZ` of the
    piecewise-linear interpolant of L through the nodes (0 outside them): ``W[k] = int phi_k(l)
    cmf(l) dl / Y_NORMALISATION`` with phi_k the hat function of node k, integrated exactly. The
    spectral renderer renders radiance at the nodes and integrates it with these weights.

    Parameters
    ----------
    nodes
        Wavelengths, nm, finite, strictly increasing, at least 2 (e.g. :func:`spectral_nodes`).

    Returns
    -------
    np.ndarray
        (K, 3) weights, 1/(unit of L) x (unit of XYZ): dimensionless in the relative convention.

    Examples
    --------
    >>> W = node_weights(spectral_nodes(5.0))
    >>> W.shape, round(float(W[:, 1].sum()), 12)  # a constant 1 at the nodes: Y = 1
    ((95, 3), 1.0)
    """
    n = _finite_array(nodes, "nodes")
    if n.ndim != 1 or n.size < 2:
        raise ValueError("nodes must be a one-dimensional array of at least 2 wavelengths")
    if np.any(np.diff(n) <= 0.0):
        raise ValueError("nodes must increase strictly")
    W = np.zeros((n.size, 3))
    t = _union_grid(n)
    if t.size < 2:
        return W
    k = np.arange(n.size)
    # hat functions at the grid points: phi[i, k] = interpolant of the k-th unit vector at t_i
    phi = np.stack([np.interp(t, n, (k == j).astype(float)) for j in range(n.size)], axis=-1)
    b = np.stack([np.interp(t, _CMF_WAVELENGTHS, _CMF_VALUES[:, i]) for i in range(3)], axis=-1)
    return _product_integral(t, phi, b) / Y_NORMALISATION


# -- chromaticity ---------------------------------------------------------------------------------
def XYZ_to_xy(XYZ: Any, black: Any = D65_XY) -> np.ndarray:
    """Chromaticity coordinates ``x = X / (X + Y + Z)``, ``y = Y / (X + Y + Z)``, dimensionless.

    Parameters
    ----------
    XYZ
        (..., 3) tristimulus values, finite.
    black
        (2,) chromaticity returned where X + Y + Z = 0 (default the D65 white point).

    Returns
    -------
    np.ndarray
        (..., 2) x, y.

    Examples
    --------
    >>> XYZ_to_xy([1.0, 1.0, 1.0]).tolist()
    [0.3333333333333333, 0.3333333333333333]
    >>> XYZ_to_xy([0.0, 0.0, 0.0]).tolist()
    [0.3127, 0.329]
    """
    XYZ = _triples(XYZ, "XYZ")
    b = _finite_array(black, "black")
    if b.shape != (2,):
        raise ValueError(f"black must be a chromaticity (x, y), got shape {b.shape}")
    total = XYZ.sum(axis=-1)
    zero = total == 0.0
    xy = XYZ[..., :2] / np.where(zero, 1.0, total)[..., None]
    return np.where(zero[..., None], b, xy)


def xy_to_XYZ(xy: Any, Y: Any = 1.0) -> np.ndarray:
    """Tristimulus values of chromaticity (x, y) at luminance-like Y: ``(x Y / y, Y, (1 - x - y) Y / y)``.

    Parameters
    ----------
    xy
        (..., 2) chromaticities with y != 0.
    Y
        Y (the unit of the result), scalar or (...,).

    Returns
    -------
    np.ndarray
        (..., 3) X, Y, Z.

    Examples
    --------
    >>> xy_to_XYZ([1 / 3, 1 / 3], 2.0).round(12).tolist()
    [2.0, 2.0, 2.0]
    """
    xy = _finite_array(xy, "xy")
    if xy.shape[-1:] != (2,):
        raise ValueError(f"xy must have shape (..., 2), got {xy.shape}")
    Y = _finite_array(Y, "Y")
    x, y = xy[..., 0], xy[..., 1]
    if np.any(y == 0.0):
        raise ValueError("xy: y must be non-zero")
    return np.stack(np.broadcast_arrays(x * Y / y, Y * np.ones_like(y), (1.0 - x - y) * Y / y), axis=-1)


# -- sRGB -----------------------------------------------------------------------------------------

SRGB_TO_XYZ = np.array([
    [0.412453, 0.357580, 0.180423],
    [0.212671, 0.715160, 0.072169],
    [0.019334, 0.119193, 0.950227],
])
"""Linear sRGB (Rec. 709 primaries, D65) to CIE XYZ, the matrix Mitsuba 3 uses (``mi.srgb_to_xyz``):
lightlab compares with Mitsuba in XYZ through it (:func:`rgb_to_xyz`), while colorimetry uses
:data:`MATRIX_LINEAR_sRGB_TO_XYZ`, derived from the primaries."""


def rgb_to_xyz(rgb: np.ndarray) -> np.ndarray:
    """Linear sRGB (..., 3) to CIE XYZ (..., 3).

    Examples
    --------
    >>> rgb_to_xyz(np.array([1.0, 1.0, 1.0])).round(4).tolist()
    [0.9505, 1.0, 1.0888]
    """
    return np.asarray(rgb, dtype=float) @ SRGB_TO_XYZ.T


def xyz_to_rgb(xyz: np.ndarray) -> np.ndarray:
    """CIE XYZ (..., 3) to linear sRGB (..., 3): the inverse of :data:`SRGB_TO_XYZ` (Mitsuba's
    ``xyz_to_srgb`` to its 7 printed digits), so ``rgb_to_xyz(xyz_to_rgb(x))`` returns x.

    Examples
    --------
    >>> x = np.array([0.3, 0.2, 0.7])
    >>> bool(np.allclose(rgb_to_xyz(xyz_to_rgb(x)), x, rtol=1e-14, atol=0.0))
    True
    """
    return np.asarray(xyz, dtype=float) @ np.linalg.inv(SRGB_TO_XYZ).T



def XYZ_to_linear_sRGB(XYZ: Any) -> np.ndarray:
    """Linear sRGB (IEC 61966-2-1: its primaries, D65 white, no chromatic adaptation) of XYZ.

    Uses :data:`MATRIX_XYZ_TO_LINEAR_sRGB`, colour-science's normalised primary matrix of the sRGB
    primaries and D65 (Y of RGB white = 1), inverted. Not clipped: out-of-gamut colours have
    negative components. Mitsuba's own matrix (:data:`SRGB_TO_XYZ`: 0.412453,
    0.357580, 0.180423, ...) differs in the 4th decimal; the comparison with Mitsuba keeps
    Mitsuba's.

    Parameters
    ----------
    XYZ
        (..., 3) tristimulus values.

    Returns
    -------
    np.ndarray
        (..., 3) linear R, G, B, in XYZ's unit.

    Examples
    --------
    >>> XYZ_to_linear_sRGB(xy_to_XYZ(D65_XY)).round(12).tolist()
    [1.0, 1.0, 1.0]
    """
    return _triples(XYZ, "XYZ") @ MATRIX_XYZ_TO_LINEAR_sRGB.T


def linear_sRGB_to_XYZ(RGB: Any) -> np.ndarray:
    """XYZ of linear sRGB (the inverse of :func:`XYZ_to_linear_sRGB`), same unit.

    Parameters
    ----------
    RGB
        (..., 3) linear R, G, B.

    Returns
    -------
    np.ndarray
        (..., 3) X, Y, Z; RGB white (1, 1, 1) has Y = 1 and the chromaticity of D65.

    Examples
    --------
    >>> linear_sRGB_to_XYZ([1.0, 1.0, 1.0]).round(4).tolist()
    [0.9505, 1.0, 1.089]
    """
    return _triples(RGB, "RGB") @ MATRIX_LINEAR_sRGB_TO_XYZ.T


def sRGB_encode(linear: Any) -> np.ndarray:
    """The sRGB transfer curve (IEC 61966-2-1, colour's ``eotf_inverse_sRGB``), for display previews.

    ``12.92 L`` for L <= 0.0031308, else ``1.055 L^(1/2.4) - 0.055``; not clipped.

    Parameters
    ----------
    linear
        Linear values (any shape), dimensionless (1 = display white).

    Returns
    -------
    np.ndarray
        Encoded values, the same shape.

    Examples
    --------
    >>> sRGB_encode([0.0, 1.0]).tolist()
    [0.0, 1.0]
    >>> round(float(sRGB_encode(0.5)), 6)
    0.735357
    """
    v = _finite_array(linear, "linear")
    return np.asarray(colour.models.eotf_inverse_sRGB(v), dtype=np.float64)


def spectral_locus_wavelengths(step_nm: float = 1.0) -> np.ndarray:
    """Wavelengths (nm) of :func:`spectral_locus_xy`: 360..830 inclusive, step must divide 470.

    Examples
    --------
    >>> spectral_locus_wavelengths(10.0)[:3].tolist()
    [360.0, 370.0, 380.0]
    """
    return spectral_nodes(step_nm)


def spectral_locus_xy(step_nm: float = 1.0) -> np.ndarray:
    """Chromaticities (N, 2) of monochromatic light from 360 to 830 nm (the horseshoe of the diagram).

    Examples
    --------
    >>> [round(float(c), 4) for c in spectral_locus_xy(10.0)[np.searchsorted(spectral_locus_wavelengths(10.0), 520.0)]]
    [0.0743, 0.8338]
    """
    return XYZ_to_xy(cmf(spectral_locus_wavelengths(step_nm)))


# -- gamut ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GamutCheck:
    """Is a colour inside the sRGB gamut (the triangle of its primaries in xy)?

    Attributes
    ----------
    inside
        True when every linear sRGB component is >= -GAMUT_TOLERANCE * Y (equivalently, xy lies in
        the primaries' triangle, boundary included).
    distance_xy
        0 inside; else the Euclidean distance in the xy plane from the chromaticity to the triangle.
    min_rgb
        The most negative linear sRGB component divided by Y (dimensionless), 0 when none is negative.
    rgb
        Linear sRGB, not clipped (XYZ's unit).
    xy
        Chromaticity.

    Examples
    --------
    >>> g = gamut_check(xy_to_XYZ(D65_XY))
    >>> g.inside, g.distance_xy, g.min_rgb
    (True, 0.0, 0.0)
    """

    inside: bool
    distance_xy: float
    min_rgb: float
    rgb: tuple[float, float, float]
    xy: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready ``{"inside", "distance_xy", "min_rgb", "rgb", "xy"}``.

        Examples
        --------
        >>> sorted(gamut_check([0.0, 0.0, 0.0]).to_dict())
        ['distance_xy', 'inside', 'min_rgb', 'rgb', 'xy']
        """
        return {
            "inside": self.inside,
            "distance_xy": self.distance_xy,
            "min_rgb": self.min_rgb,
            "rgb": list(self.rgb),
            "xy": list(self.xy),
        }


def _distance_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = min(max(float(np.dot(p - a, ab) / np.dot(ab, ab)), 0.0), 1.0)
    return float(np.hypot(*(p - (a + t * ab))))


def gamut_check(XYZ: Any) -> GamutCheck:
    """Whether XYZ is inside the sRGB gamut, with its distance outside and its most negative component.

    ``inside`` is decided on linear sRGB (all components >= -GAMUT_TOLERANCE * Y); since the
    components are, up to positive factors, the barycentric coordinates of xy in the primaries'
    triangle, this agrees with the point-in-triangle test. Black (X = Y = Z = 0) is inside, with
    xy = D65_XY.

    Parameters
    ----------
    XYZ
        (3,) tristimulus values, finite, Y > 0 and X + Y + Z > 0 (or all three 0).

    Returns
    -------
    GamutCheck

    Examples
    --------
    >>> g = gamut_check(spectrum_to_XYZ(Spectrum.monochromatic(700.0)))
    >>> g.inside, round(g.distance_xy, 4), g.min_rgb < 0
    (False, 0.1147, True)
    """
    XYZ = _triples(XYZ, "XYZ")
    if XYZ.shape != (3,):
        raise ValueError(f"XYZ must be one colour, shape (3,), got {XYZ.shape}")
    if np.all(XYZ == 0.0):
        xy0 = (float(D65_XY[0]), float(D65_XY[1]))
        return GamutCheck(True, 0.0, 0.0, (0.0, 0.0, 0.0), xy0)
    Y = float(XYZ[1])
    if not Y > 0.0 or not float(XYZ.sum()) > 0.0:
        raise ValueError("XYZ must have Y > 0 and X + Y + Z > 0 (or be black, 0, 0, 0)")
    rgb = XYZ_to_linear_sRGB(XYZ)
    xy = XYZ_to_xy(XYZ)
    lowest = float(rgb.min()) / Y
    inside = lowest >= -GAMUT_TOLERANCE
    if inside:
        distance = 0.0
    else:
        p = SRGB_PRIMARIES_XY
        distance = min(_distance_to_segment(xy, p[i], p[(i + 1) % 3]) for i in range(3))
    return GamutCheck(
        inside=bool(inside),
        distance_xy=distance,
        min_rgb=min(lowest, 0.0),
        rgb=(float(rgb[0]), float(rgb[1]), float(rgb[2])),
        xy=(float(xy[0]), float(xy[1])),
    )
