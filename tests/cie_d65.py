"""
The CIE D65 table beyond 780 nm, for the tests' independent computations.

colour-science's ``SDS_ILLUMINANTS["D65"]`` is the CIE's table from 300 to 780 nm; CIE S 014-2/E:2006
(CIE 015:2018 table 5) continues it to 830 nm with the values below (5 nm; the same numbers as Mitsuba 3's
``d65_table``). Typed in from the published table, not computed by lightlab.
"""

from __future__ import annotations

import colour
import numpy as np

TAIL_WAVELENGTHS = np.arange(785.0, 831.0, 5.0)
TAIL_VALUES = np.array([63.8434, 64.304, 61.8779, 59.4519, 55.7054, 51.959, 54.6998, 57.4406, 58.8765, 60.3125])


def table() -> tuple[np.ndarray, np.ndarray]:
    """(wavelengths nm, relative SPD) of CIE D65 from 300 to 830 nm at 5 nm."""
    sd = colour.SDS_ILLUMINANTS["D65"]
    return (np.concatenate([np.asarray(sd.wavelengths, dtype=float), TAIL_WAVELENGTHS]),
            np.concatenate([np.asarray(sd.values, dtype=float), TAIL_VALUES]))


def d65(wavelength_nm) -> np.ndarray:
    """CIE D65 interpolated linearly between its 5 nm samples."""
    wl, values = table()
    return np.interp(np.asarray(wavelength_nm, dtype=float), wl, values)
