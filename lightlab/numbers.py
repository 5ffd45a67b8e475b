"""
Numbers for people
==================

The one rule by which lightlab writes a measured figure for a reader, on the report's page
(:func:`lightlab.report.sections.fmt` adds the document's conventions: None, capped values) and in the
tables of the CLI (``lightlab audit``): :data:`SIGNIFICANT` significant digits with their trailing
zeros (a column reads at one precision), scientific below 1e-3 and from 1e5 up with a bare exponent
(``2.50e-12``), exact zeros and whole numbers below 1e5 as they are.

- :func:`significant`, :data:`SIGNIFICANT`, :data:`SCIENTIFIC_BELOW`, :data:`SCIENTIFIC_FROM`.
"""

from __future__ import annotations

import math

__all__ = ["significant", "SIGNIFICANT", "SCIENTIFIC_BELOW", "SCIENTIFIC_FROM"]

SIGNIFICANT = 3
"""Significant digits of every figure written for a reader."""
SCIENTIFIC_BELOW, SCIENTIFIC_FROM = 1e-3, 1e5
"""Magnitudes written in scientific notation: below 1e-3 and from 1e5 up."""


def significant(v: float, digits: int = SIGNIFICANT) -> str:
    """A finite number by the rule above.

    Examples
    --------
    >>> [significant(v) for v in (0.0, 3.0, 0.91743, 0.5, 4938.05, 2.5e-12, 91402860.15, -0.0298, 0.00099949)]
    ['0', '3', '0.917', '0.500', '4940', '2.50e-12', '9.14e7', '-0.0298', '9.99e-4']
    """
    if v == 0:
        return "0"
    if float(v).is_integer() and abs(v) < SCIENTIFIC_FROM:
        return str(int(v))  # an exact whole number (a count, a parameter) has no digits to round
    fixed = f"{v:#.{digits}g}"
    if SCIENTIFIC_BELOW <= abs(float(fixed)) < SCIENTIFIC_FROM:
        if "e" not in fixed:
            return fixed.rstrip(".")
        return f"{round(v, digits - 1 - math.floor(math.log10(abs(v)))):.0f}"  # 4938 -> 4940
    mantissa, exponent = f"{v:.{max(digits - 1, 0)}e}".split("e")
    return f"{mantissa}e{int(exponent)}"
