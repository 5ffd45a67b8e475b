"""
Statistics of the checks
========================

The fits the checks judge by: :func:`fit_slope` (a log-log slope and its standard error; the
probes' inverse-square fit and the benchmark's error-against-time curves use it alike).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from statistics import NormalDist
from typing import Any

import numpy as np

__all__ = ["fit_slope", "positive_pairs"]


def positive_pairs(x: Sequence[Any], y: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """The points of (x, y) a log-log fit can use: both finite and positive (a None y is missing).

    Examples
    --------
    >>> positive_pairs([1.0, 2.0, 0.0, 4.0], [1.0, None, 3.0, 0.5])
    (array([1., 4.]), array([1. , 0.5]))
    """
    t = np.asarray(x, dtype=float)
    e = np.asarray([np.nan if v is None else v for v in y], dtype=float)
    ok = np.isfinite(t) & np.isfinite(e) & (t > 0) & (e > 0)
    return t[ok], e[ok]


def fit_slope(x: Sequence[Any], y: Sequence[Any]) -> tuple[float, float]:
    """Least-squares slope of log y against log x, and its standard error.

    Points with a non-positive, non-finite or missing (None) x or y are left out
    (:func:`positive_pairs`). With ``X = log x``, ``Y = log y`` over the n points left, the slope is
    ``Sxy / Sxx`` and its standard error ``sqrt(RSS / (n - 2) / Sxx)`` (NaN with only two points:
    they leave no residual to estimate it from).

    Raises
    ------
    ValueError
        Fewer than two usable points, or all at one x.

    Examples
    --------
    >>> d = np.array([0.1, 1.0, 10.0]); s, se = fit_slope(d, 3.0 / d**2)
    >>> round(s, 12), se < 1e-12
    (-2.0, True)
    >>> s, se = fit_slope([1.0, 4.0, 16.0], [3.0, 1.5, 0.75])
    >>> round(s, 12), round(se, 12)
    (-0.5, 0.0)
    >>> fit_slope([1.0, 4.0], [1.0, 0.5])[1]
    nan
    """
    t, e = positive_pairs(x, y)
    if t.size < 2:
        raise ValueError(f"fit_slope needs two points with positive x and y, got {t.size}")
    lx, ly = np.log(t), np.log(e)
    xm = lx.mean()
    sxx = float(np.sum((lx - xm) ** 2))
    if sxx <= 0:
        raise ValueError("fit_slope: all points at one x")
    slope = float(np.sum((lx - xm) * (ly - ly.mean())) / sxx)
    if t.size == 2:
        return slope, math.nan
    resid = ly - (ly.mean() + slope * (lx - xm))
    return slope, math.sqrt(float(np.sum(resid * resid)) / (t.size - 2) / sxx)


def t_critical(alpha: float, dof: float) -> float:
    """|t| of Student's t with ``dof`` degrees of freedom at two-sided level ``alpha``, from the
    normal quantile z by the Cornish-Fisher expansion of Abramowitz & Stegun 26.7.5 (four terms;
    within about 1e-3 of the exact quantile for dof >= 10 at the levels the checks use; the normal
    one for infinite dof).

    Examples
    --------
    Tables: t(0.05, 10) = 2.228, t(0.01, 30) = 2.750, t(0.001, 60) = 3.460:

    >>> round(t_critical(0.05, 10), 3), round(t_critical(0.01, 30), 3), round(t_critical(0.001, 60), 3)
    (2.228, 2.75, 3.46)
    """
    if alpha <= 0.0:
        return math.inf
    z = -NormalDist().inv_cdf(0.5 * alpha)
    if math.isinf(dof):
        return z
    n = float(dof)
    g1 = (z ** 3 + z) / 4.0
    g2 = (5 * z ** 5 + 16 * z ** 3 + 3 * z) / 96.0
    g3 = (3 * z ** 7 + 19 * z ** 5 + 17 * z ** 3 - 15 * z) / 384.0
    g4 = (79 * z ** 9 + 776 * z ** 7 + 1482 * z ** 5 - 1920 * z ** 3 - 945 * z) / 92160.0
    return z + g1 / n + g2 / n ** 2 + g3 / n ** 3 + g4 / n ** 4
