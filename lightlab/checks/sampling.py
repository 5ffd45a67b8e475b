"""
Goodness of fit of a direction sampler
======================================

The statistics of a sampling audit (:mod:`lightlab.checks.audit`), in the shape of Mitsuba 3's
chi-square tester (``src/python/python/chi2.py``: ``ChiSquareTest`` over a ``SphericalDomain``):

- :class:`HemisphereGrid`: an equal-area grid over the upper hemisphere of directions, cells
  uniform in phi (azimuth, rad) and in z = cos(theta) (the solid angle is d omega = d phi dz, so
  every cell spans the same solid angle, 2 pi / cells sr); :meth:`HemisphereGrid.cell_of` bins
  sampled directions, :meth:`HemisphereGrid.integrate` integrates a density over every cell (an
  adaptive Gauss-Legendre cubature per cell, with an error estimate), which gives the expected
  counts of the chi-square test.
- :func:`chi_square`: Pearson's statistic of observed against expected counts, cells with an
  expected count below :data:`POOL_THRESHOLD` (5) pooled in order of increasing expected count
  (Mitsuba's ``math::chi2``), and its p-value; samples in a cell of expected count 0 reject outright.
- :func:`chi2_sf`: the chi-square survival function, the regularized upper incomplete gamma
  function Q(dof / 2, x / 2) (series and continued fraction, Numerical Recipes' ``gser``/``gcf``;
  Mitsuba uses Cephes' ``rlgamma``, 1 - P).
- :func:`binomial_tails`, :func:`binomial_p_value`: exact binomial tails (the regularized
  incomplete beta function, Numerical Recipes' ``betacf``), for the count of failed samples
  against the probability the pdf leaves to failure.

Differences from Mitsuba's tester, each deliberate: the domain is the upper hemisphere (a BRDF
reflects; a direction on or below the horizon is a failed sample, counted by the audit), so the
horizon is a cell boundary; the expected counts come from an adaptive cubature with an error
estimate, not a fixed 4 x 4 trapezoid rule; and the audit normalises them to the number of valid
samples, so the chi-square test judges the shape of the sampled distribution and the normalisation
is judged apart (the pdf's integral against the fraction of valid samples).

References: Mitsuba 3, ``src/python/python/chi2.py`` and ``include/mitsuba/core/math.h``
(``chi2``); pbrt-v4, ``src/pbrt/bsdfs_test.cpp`` (chi-square tests of BxDF sampling, 1e6 samples,
significance 0.01); W. H. Press et al., *Numerical Recipes*, 3rd ed., 6.2 and 6.4 (incomplete
gamma and beta functions); K. Pearson (1900), *Phil. Mag.* 50, 157-175.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "HemisphereGrid",
    "CellIntegrals",
    "ChiSquare",
    "chi_square",
    "chi2_sf",
    "binomial_tails",
    "binomial_p_value",
    "POOL_THRESHOLD",
    "GRID_ROWS",
    "CELL_ORDER",
    "CELL_REL_TOL",
    "CELL_ABS_TOL",
    "CELL_MAX_DEPTH",
]

POOL_THRESHOLD = 5.0
"""Cells whose expected count is below this are pooled (Mitsuba's and Pearson's usual 5)."""

GRID_ROWS = 50
"""Default rows of the grid (bands of equal width in cos theta); columns (phi) are twice as many:
5000 cells of 1.26e-3 sr (Mitsuba's default sphere grid has 5050 cells of 2.5e-3 sr)."""

CELL_ORDER = 4
"""Gauss-Legendre nodes per axis of a panel (exact for polynomials of degree 7 in phi and z)."""

CELL_REL_TOL = 1e-6
"""A panel is accepted when its integral and the sum of its four halves' agree to this relative
difference (or :data:`CELL_ABS_TOL`); at 1e8 samples a cell with 1e4 expected counts is then known
to 0.01 counts, 1e-4 of its Poisson noise."""

CELL_ABS_TOL = 1e-10
"""The absolute part of the acceptance (probability per steradian of the panel)."""

CELL_MAX_DEPTH = 10
"""Halvings of a cell's sides at most (a panel 1/1024 of the cell's width); a panel still
unresolved there is accepted with its difference counted in the error estimate."""

_MAX_NODES = 1 << 21
"""Density evaluations per call of the density (memory: a few (M, 3) float64 arrays)."""


# ---------------------------------------------------------------------------------------------
# The chi-square distribution
# ---------------------------------------------------------------------------------------------
def _gamma_p_series(a: float, x: float, log_prefactor: float) -> float:
    """P(a, x) by its series, for x < a + 1 (Numerical Recipes' gser)."""
    term = total = 1.0 / a
    ap = a
    for _ in range(100_000):
        ap += 1.0
        term *= x / ap
        total += term
        if abs(term) < abs(total) * 1e-16:
            break
    return total * math.exp(log_prefactor)


def _gamma_q_fraction(a: float, x: float, log_prefactor: float) -> float:
    """Q(a, x) by its continued fraction (modified Lentz), for x >= a + 1 (Numerical Recipes' gcf)."""
    tiny = 1e-300
    b = x + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    h = d
    for i in range(1, 100_000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-16:
            break
    return math.exp(log_prefactor) * h


def chi2_sf(x: float, dof: int) -> float:
    """P(X >= x) for X chi-square distributed with ``dof`` degrees of freedom: the regularized upper
    incomplete gamma function Q(dof / 2, x / 2).

    Accurate to about 1e-14 relative at a few degrees of freedom and 1e-11 at thousands (the
    precision of ``math.lgamma``; checked against mpmath), also far in the tail (the continued
    fraction computes Q itself, not 1 - P); 0.0 where it underflows.

    Parameters
    ----------
    x
        The statistic (>= 0; a negative x gives 1).
    dof
        Degrees of freedom (>= 1).

    Examples
    --------
    With 2 degrees of freedom Q = exp(-x / 2); the 5 % point of 1 degree of freedom is 3.8415;
    with many degrees of freedom the median is close to dof:

    >>> round(chi2_sf(3.0, 2) / math.exp(-1.5), 12), round(chi2_sf(3.841458820694124, 1), 12)
    (1.0, 0.05)
    >>> 0.49 < chi2_sf(5000.0, 5000) < 0.51, chi2_sf(1e5, 10)
    (True, 0.0)
    """
    if dof < 1:
        raise ValueError(f"chi2_sf: dof must be >= 1, got {dof}")
    if not x > 0.0:
        return 1.0
    if math.isinf(x):
        return 0.0
    a, h = 0.5 * dof, 0.5 * float(x)
    log_prefactor = -h + a * math.log(h) - math.lgamma(a)
    if log_prefactor < -745.0:  # exp underflows: Q is 0 (far tail) or 1 (x far below the mean)
        return 0.0 if h > a else 1.0
    if h < a + 1.0:
        return max(0.0, 1.0 - _gamma_p_series(a, h, log_prefactor))
    return min(1.0, _gamma_q_fraction(a, h, log_prefactor))


def _beta_fraction(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (modified Lentz; Numerical Recipes'
    betacf), for x < (a + 1) / (a + b + 2)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = 1.0
    d = 1.0 - qab * x / qap
    d = tiny if abs(d) < tiny else d
    d = 1.0 / d
    h = d
    for m in range(1, 1_000_000):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = tiny if abs(d) < tiny else d
        c = 1.0 + aa / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = tiny if abs(d) < tiny else d
        c = 1.0 + aa / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h


def _beta_inc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b), a, b > 0."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _beta_fraction(a, b, x) / a
    return 1.0 - math.exp(log_front) * _beta_fraction(b, a, 1.0 - x) / b


def binomial_tails(k: int, n: int, p: float) -> tuple[float, float]:
    """P(X <= k) and P(X >= k) for X ~ Binomial(n, p), by the regularized incomplete beta
    function (P(X >= k) = I_p(k, n - k + 1)); exact in the far tails too (no normal approximation).

    Examples
    --------
    >>> lo, hi = binomial_tails(1, 10, 0.5)
    >>> round(lo * 1024, 9), round(hi * 1024, 9)
    (11.0, 1023.0)
    >>> binomial_tails(0, 1_000_000, 0.0), binomial_tails(3, 1_000_000, 1e-7)[1] < 2e-4
    ((1.0, 1.0), True)
    """
    if not 0 <= k <= n:
        raise ValueError(f"binomial_tails: need 0 <= k <= n, got k = {k}, n = {n}")
    p = min(max(float(p), 0.0), 1.0)
    at_least = 1.0 if k == 0 else (0.0 if p == 0.0 else (1.0 if p == 1.0 else _beta_inc(k, n - k + 1, p)))
    at_most = 1.0 if k == n else (1.0 if p == 0.0 else (0.0 if p == 1.0 else _beta_inc(n - k, k + 1, 1.0 - p)))
    return at_most, at_least


def binomial_p_value(k: int, n: int, p_low: float, p_high: float) -> float:
    """Two-sided p-value of k successes in n trials against success probabilities anywhere in
    [p_low, p_high] (a probability known to within an error bound): ``2 min(P(X >= k | p_high),
    P(X <= k | p_low))``, at most 1.

    Examples
    --------
    One failure in 1e6 samples where the pdf leaves 1e-7 +- 1e-8 to failures is no evidence; ten
    are:

    >>> binomial_p_value(1, 1_000_000, 0.9e-7, 1.1e-7) > 0.1, binomial_p_value(10, 1_000_000, 0.9e-7, 1.1e-7) < 1e-12
    (True, True)
    """
    at_most = binomial_tails(k, n, p_low)[0]
    at_least = binomial_tails(k, n, p_high)[1]
    return min(1.0, 2.0 * min(at_most, at_least))


@dataclass(frozen=True)
class ChiSquare:
    """Pearson's test of observed against expected counts (:func:`chi_square`).

    Attributes
    ----------
    statistic
        sum (O - E)^2 / E over the cells and pooled groups.
    dof
        Degrees of freedom: cells and groups that contribute, minus 1.
    p_value
        P(chi-square(dof) >= statistic); 0 when samples fell in a cell of expected count 0, or
        when there are fewer than 2 contributing cells (the test cannot run: it rejects).
    pooled_in, pooled_out
        Cells of expected count below the threshold, and the groups they were pooled into.
    worst_cell
        The cell with the largest contribution (O - E)^2 / E (for a pooled group, its cell with
        the most observed samples); -1 when there is none.
    worst_observed, worst_expected
        That cell's (or group's) counts.
    zero_support
        Samples that fell in cells of expected count exactly 0 (Mitsuba rejects on any).
    """

    statistic: float
    dof: int
    p_value: float
    pooled_in: int
    pooled_out: int
    worst_cell: int
    worst_observed: float
    worst_expected: float
    zero_support: int


def chi_square(observed: np.ndarray, expected: np.ndarray, pool_threshold: float = POOL_THRESHOLD) -> ChiSquare:
    """Pearson's chi-square test of ``observed`` against ``expected`` counts, Mitsuba's pooling.

    Cells are sorted by increasing expected count; those at or above ``pool_threshold`` contribute
    (O - E)^2 / E each; the others (empty ones left out) are accumulated in that order into groups
    that close once their expected count exceeds the threshold, each group contributing as one
    cell (a last, unclosed group is dropped, as in Mitsuba). dof = contributing cells - 1.

    Parameters
    ----------
    observed, expected
        Counts per cell, (cells,). The expected counts should sum to the observed total.
    pool_threshold
        Smallest expected count of a cell that contributes on its own.

    Examples
    --------
    A fair die rolled 600 times, then a loaded one:

    >>> fair = chi_square(np.array([96, 104, 101, 99, 95, 105]), np.full(6, 100.0))
    >>> round(fair.statistic, 6), fair.dof, fair.p_value > 0.9
    (0.84, 5, True)
    >>> loaded = chi_square(np.array([60, 104, 101, 99, 95, 141]), np.full(6, 100.0))
    >>> loaded.p_value < 1e-5, int(loaded.worst_cell)
    (True, 5)
    """
    o = np.asarray(observed, dtype=np.float64).ravel()
    e = np.asarray(expected, dtype=np.float64).ravel()
    zero_support = int(o[(e <= 0.0) & (o > 0)].sum())
    order = np.argsort(e, kind="stable")
    o_s, e_s = o[order], e[order]
    high = e_s >= pool_threshold
    contrib = np.zeros_like(e_s)
    contrib[high] = (o_s[high] - e_s[high]) ** 2 / e_s[high]
    statistic = float(contrib.sum())
    cells = int(high.sum())
    worst_cell, worst_o, worst_e, worst_c = -1, 0.0, 0.0, -1.0
    if cells:
        k = int(np.argmax(contrib))
        worst_cell, worst_o, worst_e, worst_c = int(order[k]), float(o_s[k]), float(e_s[k]), float(contrib[k])
    low = np.flatnonzero(~high & ((o_s != 0) | (e_s != 0)))
    pooled_in = pooled_out = 0
    go = ge = 0.0
    members: list[int] = []
    for j in low:
        go += o_s[j]
        ge += e_s[j]
        members.append(int(j))
        pooled_in += 1
        if ge > pool_threshold:
            c = float((go - ge) ** 2 / ge)
            statistic += c
            pooled_out += 1
            cells += 1
            if c > worst_c:
                m = max(members, key=lambda i: o_s[i])
                worst_cell, worst_o, worst_e, worst_c = int(order[m]), float(go), float(ge), c
            go = ge = 0.0
            members = []
    dof = cells - 1
    if zero_support:
        z = int(np.argmax(np.where(e <= 0.0, o, -1.0)))
        worst_cell, worst_o, worst_e = z, float(o[z]), 0.0
    p = 0.0 if (zero_support or dof < 1) else float(chi2_sf(statistic, dof))
    return ChiSquare(statistic, dof, p, pooled_in, pooled_out, worst_cell, worst_o, worst_e, zero_support)


# ---------------------------------------------------------------------------------------------
# The grid
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CellIntegrals:
    """A density integrated over every cell of a :class:`HemisphereGrid`.

    Attributes
    ----------
    values
        (cells,) integrals (for a pdf in 1/sr: probabilities).
    errors
        (cells,) error estimates: |difference| of each accepted panel's rule and its halves'
        (the halves' sum is what is kept, so this bounds the error generously).
    min_value
        The smallest density value met at any node (a negative pdf is an error of the pdf).
    min_direction
        The direction (3,) where it was met.
    evaluations
        Density evaluations spent.
    """

    values: np.ndarray
    errors: np.ndarray
    min_value: float
    min_direction: np.ndarray
    evaluations: int

    @property
    def total(self) -> float:
        """The integral over the hemisphere."""
        return float(self.values.sum())

    @property
    def total_error(self) -> float:
        """Its error estimate (the sum of the cells')."""
        return float(self.errors.sum())


@dataclass(frozen=True)
class HemisphereGrid:
    """An equal-area grid over the upper hemisphere: ``rows`` bands of equal width in z = cos theta
    (row 0 at the horizon, z in [0, 1/rows)) times ``columns`` sectors of equal width in phi
    (column 0 at phi = -pi; phi = atan2(y, x)). Cell index = row * columns + column; every cell
    spans 2 pi / (rows columns) sr.

    Examples
    --------
    >>> g = HemisphereGrid(rows=4, columns=8)
    >>> g.cells, round(g.cell_solid_angle * g.cells / math.pi, 12)
    (32, 2.0)
    >>> g.cell_of(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.6, 0.0, -0.8]])).tolist()
    [28, -1, -1]
    >>> g.cell_of(np.array([[0.6, 0.0, 0.8], [-0.6, -1e-9, 0.8]])).tolist()
    [28, 24]
    """

    rows: int = GRID_ROWS
    columns: int = 2 * GRID_ROWS

    def __post_init__(self) -> None:
        if self.rows < 1 or self.columns < 1:
            raise ValueError(f"HemisphereGrid: rows and columns must be >= 1, got {self.rows} x {self.columns}")

    @property
    def cells(self) -> int:
        """Number of cells."""
        return self.rows * self.columns

    @property
    def cell_solid_angle(self) -> float:
        """Solid angle of each cell (sr)."""
        return 2.0 * math.pi / self.cells

    def cell_of(self, wo: np.ndarray) -> np.ndarray:
        """The cell of each direction (N, 3) (need not be normalised), -1 for a direction on or
        below the horizon, zero-length or not finite."""
        wo = np.asarray(wo, dtype=np.float64)
        norm = np.linalg.norm(wo, axis=-1)
        ok = np.isfinite(norm) & (norm > 0)
        safe = np.where(ok, norm, 1.0)
        z = np.where(ok, wo[:, 2] / safe, -1.0)
        ok &= z > 0.0
        row = np.clip(np.floor(z * self.rows), 0, self.rows - 1)
        phi = np.arctan2(np.where(ok, wo[:, 1], 0.0), np.where(ok, wo[:, 0], 1.0))
        col = np.clip(np.floor((phi + math.pi) / (2.0 * math.pi) * self.columns), 0, self.columns - 1)
        return np.where(ok, (row * self.columns + col).astype(np.int64), -1)

    def histogram(self, cells: np.ndarray) -> np.ndarray:
        """Counts per cell of the cell indices ``cells`` (those < 0 left out), (cells,) float64."""
        c = np.asarray(cells)
        return np.bincount(c[c >= 0], minlength=self.cells).astype(np.float64)

    def cell_bounds(self, cell: int) -> tuple[float, float, float, float]:
        """(z0, z1, phi0, phi1) of a cell (phi in rad)."""
        row, col = divmod(int(cell), self.columns)
        dphi = 2.0 * math.pi / self.columns
        return row / self.rows, (row + 1) / self.rows, -math.pi + col * dphi, -math.pi + (col + 1) * dphi

    def cell_centre_deg(self, cell: int) -> tuple[float, float]:
        """(theta, phi) of a cell's centre in (z, phi), in degrees (phi in [0, 360)).

        Examples
        --------
        >>> HemisphereGrid(rows=2, columns=4).cell_centre_deg(7)
        (41.40962210927086, 135.0)
        """
        z0, z1, p0, p1 = self.cell_bounds(cell)
        return math.degrees(math.acos(0.5 * (z0 + z1))), math.degrees(0.5 * (p0 + p1)) % 360.0

    def integrate(self, density: Callable[[np.ndarray], np.ndarray], *, rel_tol: float = CELL_REL_TOL,
                  abs_tol: float = CELL_ABS_TOL, max_depth: int = CELL_MAX_DEPTH,
                  order: int = CELL_ORDER) -> CellIntegrals:
        """The integral of ``density`` (a function of direction, e.g. a pdf in 1/sr) over every
        cell, with d omega = d phi dz.

        Each cell starts as one panel; a panel's ``order`` x ``order`` Gauss-Legendre rule in
        (phi, theta) (d omega = sin(theta) d theta d phi, smooth at the pole) is compared with the sum of the same rule on its four halves: the panel is
        accepted (keeping the halves' sum) when they agree to ``rel_tol`` relative or ``abs_tol``
        times its solid angle, else its halves become panels. Vectorised level by level.

        Parameters
        ----------
        density
            (M, 3) unit directions -> (M,) values; called with at most about 2 million directions.

        Examples
        --------
        The uniform density 1 / (2 pi) gives every cell 1 / cells; the cosine density cos / pi
        gives the band [z0, z1] the fraction z1^2 - z0^2, shared by its columns (to the default
        relative tolerance, on a coarse grid):

        >>> g = HemisphereGrid(rows=3, columns=2)
        >>> u = g.integrate(lambda w: np.full(len(w), 0.5 / np.pi))
        >>> np.allclose(u.values, 1 / 6, rtol=1e-8, atol=0), u.total_error < 1e-9
        (True, True)
        >>> c = g.integrate(lambda w: w[:, 2] / np.pi)
        >>> np.allclose(c.values, np.repeat([1 / 9, 3 / 9, 5 / 9], 2) / 2, rtol=1e-8, atol=0)
        True
        """
        x, w = np.polynomial.legendre.leggauss(order)
        x, w = 0.5 * (x + 1.0), 0.5 * w  # on [0, 1]
        ww = (w[:, None] * w[None, :]).ravel()
        xz = np.repeat(x, order)  # node k = (iz, ip) with iz = k // order
        xp = np.tile(x, order)
        k2 = order * order
        values = np.zeros(self.cells)
        errors = np.zeros(self.cells)
        state = {"min": math.inf, "dir": np.array([0.0, 0.0, 1.0]), "evals": 0}

        def rule(z0: np.ndarray, dz: np.ndarray, p0: np.ndarray, dp: np.ndarray) -> np.ndarray:
            # the panel [z0, z0 + dz] x [p0, p0 + dp] in polar angle: theta from acos(z0 + dz) to
            # acos(z0), d omega = sin(theta) d theta d phi (smooth at the pole, where z is not)
            t0 = np.arccos(np.minimum(z0 + dz, 1.0))
            dt = np.arccos(z0) - t0
            out = np.empty(z0.size)
            step = max(1, _MAX_NODES // k2)
            for a in range(0, z0.size, step):
                s = slice(a, a + step)
                tt = (t0[s, None] + dt[s, None] * xz[None, :]).ravel()
                pp = (p0[s, None] + dp[s, None] * xp[None, :]).ravel()
                st = np.sin(tt)
                d = np.stack([st * np.cos(pp), st * np.sin(pp), np.cos(tt)], axis=-1)
                v = np.asarray(density(d), dtype=np.float64).reshape(-1, k2)
                state["evals"] += d.shape[0]
                m = int(np.argmin(v))
                if v.flat[m] < state["min"]:
                    state["min"], state["dir"] = float(v.flat[m]), d[m].copy()
                out[s] = (v * st.reshape(-1, k2) * ww).sum(axis=1) * dt[s] * dp[s]
            return out

        rows, cols = np.divmod(np.arange(self.cells), self.columns)
        cell = np.arange(self.cells)
        dz = np.full(self.cells, 1.0 / self.rows)
        dp = np.full(self.cells, 2.0 * math.pi / self.columns)
        z0 = rows * dz
        p0 = -math.pi + cols * dp
        coarse = rule(z0, dz, p0, dp)
        for depth in range(1, max_depth + 1):
            hz, hp = 0.5 * dz, 0.5 * dp
            cz0 = np.concatenate([z0, z0 + hz, z0, z0 + hz])
            cp0 = np.concatenate([p0, p0, p0 + hp, p0 + hp])
            chz, chp = np.tile(hz, 4), np.tile(hp, 4)
            halves = rule(cz0, chz, cp0, chp)
            fine = halves.reshape(4, -1).sum(axis=0)
            diff = np.abs(fine - coarse)
            accept = (diff <= np.maximum(rel_tol * np.abs(fine), abs_tol * dz * dp)) | (depth == max_depth)
            np.add.at(values, cell[accept], fine[accept])
            np.add.at(errors, cell[accept], diff[accept])
            if accept.all():
                break
            keep = np.tile(~accept, 4)
            cell = np.tile(cell, 4)[keep]
            z0, p0, dz, dp = cz0[keep], cp0[keep], chz[keep], chp[keep]
            coarse = halves[keep]
        return CellIntegrals(values, errors, state["min"], state["dir"], state["evals"])
