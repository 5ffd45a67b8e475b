"""
Statistics of the checks
========================

The fits the checks judge by: :func:`fit_slope` (a log-log slope and its standard error).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["fit_slope"]


def fit_slope(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of log y against log x, and its standard error.

    Examples
    --------
    >>> d = np.array([0.1, 1.0, 10.0]); s, se = fit_slope(d, 3.0 / d**2)
    >>> round(s, 12), se < 1e-12
    (-2.0, True)
    """
    lx, ly = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    A = np.stack([lx, np.ones_like(lx)], axis=1)
    coef, *_ = np.linalg.lstsq(A, ly, rcond=None)
    resid = ly - A @ coef
    s2 = float(resid @ resid) / max(len(lx) - 2, 1)
    var = s2 * np.linalg.inv(A.T @ A)[0, 0]
    return float(coef[0]), float(math.sqrt(max(var, 0.0)))
