"""
Energy conservation
===================

Directional albedo, hemispherical albedo, reciprocity and positivity of a BRDF, by deterministic
quadrature, and a verdict: does the BRDF conserve energy?

.. math:: \\rho(\\theta_i) = \\int_{H^2} f(\\omega_i, \\omega_o) \\cos\\theta_o \\, d\\omega_o,
   \\qquad \\rho_{hh} = 2 \\int_0^{\\pi/2} \\rho(\\theta) \\cos\\theta \\sin\\theta \\, d\\theta .

A BRDF conserves energy when rho(theta_i) <= 1 for every incidence (per RGB channel).

Quadrature
----------
Built-in BRDFs (``kd / pi + ks lobe``): the diffuse part integrates to kd exactly; the lobe (ks = 1)
is integrated in polar coordinates (a, phi) around its peak, so that a lobe of any sharpness is a
smooth bump in a (:class:`LobeLayout`):

- Phong family: a is the angle of wo from the mirror direction r of wi, d omega_o = sin a da dphi.
- Blinn-Phong family, Beckmann and GGX: half-vector space, a = 2 theta_h (h around the normal),
  wo = 2 (wi.h) h - wi, d omega_o = 4 (wo.h) d omega_h = 2 (wi.h) sin(a/2) da dphi.

In both, wo.z = cos a cos ti + sin a sin ti cos phi (wi = (sin ti, 0, cos ti)), so the part of each
ring above the horizon is |phi| < phi0(a) = arccos(-cot a cot ti), in closed form; Beckmann's
rational Smith G1 switch (a jump of 2e-5 at tan theta_o = 1 / (1.6 alpha)) is split the same way.
GGX's G1(wo) = 2 c / (c + sqrt(c^2 + alpha^2 sin^2)) varies along every ring and turns on within
c ~ alpha of the horizon: its rings are split where cos theta_o = alpha 4^j (j = 0, 1, ...), so
each piece sees that scale, and its tail, D ~ alpha^2 / theta_h^4, gets radial panels in geometric
steps (ratio 2) of its width up to the horizon. A Fresnel term (microfacet BRDFs) varies along the
rings too (through wi.h): every piece of such a ring gets the higher azimuthal rule; an RGB
Fresnel term is integrated per channel.
Radial panels: geometric multiples of the lobe width sigma (1/sqrt(m), 2/sqrt(m) or sqrt(2) alpha)
up to where the lobe is below exp(-50) of its peak, plus the points where the horizon or the G1
switch starts or stops cutting the rings; the integral over phi has (a - a*)^(1/2) or ^(3/2)
behaviour there, removed by a polynomial map with zero slope at that end of its panel, and panels
are graded geometrically (ratio 3) towards such points, and towards the poles of cot a at 0 and pi,
when one lies just outside them. Gauss-Legendre on every panel at two orders (16 radial x 10 or 14
azimuthal nodes, and 12 x 8 or 10): the higher is the result, |difference| plus a rounding floor the
error estimate. Measured against this package's tests' closed forms, semi-analytic and brute-force
references: errors below 1e-14 for the Phong and Blinn-Phong families (exponents 0.5 .. 1e6) and
below 1.2e-10 for Beckmann (alpha 1e-3 .. 1), at every incidence 0 .. 89.99 degrees, always below
the error estimate (itself below 2e-8: the verdict's tolerance is ENERGY_TOLERANCE for all of them);
GGX (alpha 0.01 .. 1, both maskings, 0 .. 89 degrees; an RGB conductor Fresnel term): within 4e-13 of
an independent tanh-sinh quadrature in (theta_o, phi_o) (tests/checks/test_energy_ggx.py), always
below the error estimate; without the ring splits the error reached 6e-7 (alpha 0.01, 80 degrees).

Other BRDFs (user classes, :mod:`lightlab.physics.brdfs.user`): the lobe is found first. Candidate peaks
of f cos(theta_o) (the mirror direction, the normal, retro-reflection, the user's ``lobe_axis`` and
``sample`` hints and a 24 x 48 grid) are ranked; the mirror direction is kept when f or the
integrand there is at least half the peak's, else a compass search refines the best candidate.
Widths of f along five rays from the peak, in polar coordinates around it and in half-vector
coordinates around the normal, tell which of the two makes the lobe round (a Blinn-type lobe near
grazing incidence is 1/cos(theta_i) times longer than wide around its peak). The chosen
coordinates (a, phi) are integrated by adaptive cubature on rectangles in (a, t), phi = t phi0(a)
(the horizon in closed form again): radial panels graded by the width, Gauss-Legendre 12 x 12 and
8 x 8 on each rectangle, the worst rectangles split in four until the differences sum to
:data:`ADAPTIVE_TARGET` per incidence, or :data:`ADAPTIVE_MAX_EVALUATIONS` are spent (then the
estimate reports what was reached: a jump of f across a curve converges slowly).

Precision
---------
Every entry point (:func:`directional_albedo`, :func:`hemispherical_albedo`,
:func:`albedo_maximum`, :func:`reciprocity`, :func:`positivity`, :func:`analyse_brdf`) takes
``dtype``: ``np.float64`` (the default, as above) or ``np.float32``. In float32 the rule is built
as in float64 (panel breaks, Gauss nodes and weights, a user BRDF's lobe search: the rule's
geometry), rounded to float32, and everything the integrand does -- directions, the BRDF, cosines,
Jacobians, weights and the sums -- runs in float32; the rounding floor of the error estimate is
then 64 float32 ulps (7.6e-6). That shows what single precision costs an albedo (measured in
:mod:`lightlab.checks.stability`, group ``float32``). A user BRDF gets float32 directions; what its own
code does with them is its business (its result is taken in float32).

Public names: :func:`directional_albedo`, :func:`hemispherical_albedo`, :func:`albedo_maximum`,
:func:`reciprocity`, :func:`positivity`, :func:`closed_form_albedo`, :func:`analyse_brdf`,
:class:`EnergyReport`, :class:`AlbedoMaximum`, :class:`Reciprocity`, :class:`Positivity`,
:class:`LobeLayout`, :func:`lobe_layout`, :func:`parse_angles`, :data:`ENERGY_TOLERANCE`,
:data:`DEFAULT_ANGLES_DEG`.

References: Lafortune & Willems 1994 (modified Phong); F. Giesen 2009 (Blinn-Phong normalisation);
Akenine-Moller et al., *Real-Time Rendering* ((m+8)/(8 pi)); Walter et al. 2007 (Beckmann, rational
Smith G1, half-vector Jacobian 1 / (4 wo.h)); Heitz 2014 (white furnace); pbrt-v4's energy
conservation test (mean of f |cos| / pdf < 1.01). See Giesen 2009; Lafortune & Willems 1994; Akenine-Moller et al., Real-Time Rendering.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.polynomial.legendre import leggauss

from lightlab.physics.arrays import NUMPY, Vec3, as_float_array, float_dtype
from lightlab.errors import LightlabError
from lightlab.physics.brdfs import BRDFS
from lightlab.physics.brdfs.base import BRDF
from lightlab.physics.brdfs.beckmann import Beckmann
from lightlab.physics.brdfs.blinn_phong import BlinnPhong, BlinnPhongExact, NormalizedBlinnPhong, normalisation_exact
from lightlab.physics.brdfs.ggx import GGX
from lightlab.physics.brdfs.phong import ModifiedPhong, Phong
from lightlab.physics.brdfs.user import UserBRDF, load_brdf, wrap_brdf

__all__ = [
    "ENERGY_TOLERANCE",
    "ADAPTIVE_TARGET",
    "DEFAULT_ANGLES_DEG",
    "GRAZING_LIMIT_DEG",
    "LobeLayout",
    "lobe_layout",
    "directional_albedo",
    "hemispherical_albedo",
    "AlbedoMaximum",
    "albedo_maximum",
    "Reciprocity",
    "reciprocity",
    "Positivity",
    "positivity",
    "closed_form_albedo",
    "EnergyReport",
    "analyse_brdf",
    "parse_angles",
]

# ---------------------------------------------------------------------------------------------
# Constants
# ---------------------------------------------------------------------------------------------
ENERGY_TOLERANCE = 1e-7
"""A BRDF conserves energy when max rho <= 1 + max(error estimate, ENERGY_TOLERANCE)."""

ADAPTIVE_TARGET = 1e-9
"""Absolute error estimate the adaptive cubature (user BRDFs) refines to, per incidence."""

ADAPTIVE_TARGET_FLOAT32 = 1e-6
"""The target in float32 mode: 1e-9 lies below float32's rounding (6e-8 of each rectangle's
value), which would refine until the evaluation budget is spent."""

DEFAULT_ANGLES_DEG = tuple(float(d) for d in range(90)) + (89.9,)
"""The default incidence sweep: 0, 1, ..., 89 and 89.9 degrees (91 angles)."""

GRAZING_LIMIT_DEG = 89.9
"""Upper end of the incidence range searched for the maximum albedo (degrees)."""

RULE_HIGH = (16, 10, 14)
"""Gauss-Legendre nodes per panel of the result (built-in lobes): radial; azimuthal where the
integrand is a trigonometric polynomial of degree <= 2 in phi (Phong and Blinn-Phong lobes are
constant on each ring; Beckmann where G1(wo) = 1); azimuthal where Beckmann's rational G1 varies."""

RULE_LOW = (12, 8, 10)
"""... and of the lower order it is compared with for the error estimate."""

GGX_SPLIT_MAX = 0.5
"""GGX rings are split at cos theta_o = alpha 4^j below this (the scale on which G1(wo) turns on
near the horizon, :func:`lobe_layout`)."""

ADAPTIVE_RULES = (12, 8)
"""Nodes per side of the adaptive cubature's two tensor rules (user BRDFs)."""

ADAPTIVE_MAX_ROUNDS = 24
"""Refinement rounds of the adaptive cubature before it reports what it reached."""

ADAPTIVE_MAX_EVALUATIONS = 40_000
"""BRDF evaluations per incidence after which the adaptive cubature stops refining and reports
the error estimate it reached (a discontinuity of f across a curve converges only slowly)."""

LOBE_GRADING = (0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0)
"""Radial panel breaks in units of the lobe width sigma (the lobe ~ exp(-a^2 / (2 sigma^2)))."""

LOBE_CUT = 50.0
"""The lobe is dropped where it is below exp(-LOBE_CUT) of its peak (< 2e-22 relative)."""

SNAP = 0.3
"""A grading break within SNAP x its panel spacing of a singular point moves onto that point."""

KAPPA = 0.5
"""Panels keep a singular point outside them at least KAPPA x their length away (grading ratio
1 + 1/KAPPA = 3): Gauss-Legendre then converges like (2 + sqrt 3)^(-2n)."""

END_LEVELS = 10
"""Geometric panels (ratio 3) towards a = pi/2 for a Phong lobe with a small non-integer exponent."""

MERGE = 1e-13
"""Breaks closer than this (rad) are one break."""

CHUNK = 32_768
"""Quadrature nodes evaluated per numpy pass: small enough that a pass's temporaries stay in the
CPU's caches (32768 nodes: 2.2x faster than 1.5 million on the development machine, identical
sums, since each angle's nodes are summed whole within one pass)."""

ROUNDING = 64 * float(np.finfo(float).eps)
"""Rounding floor added to every error estimate, relative to the albedo (a sum of ~1e4 terms)."""

ROUNDING_FLOAT32 = 64 * float(np.finfo(np.float32).eps)
"""The same floor in float32 mode: 64 float32 ulps, 7.6e-6."""

_F64 = np.dtype(np.float64)


def _rounding(dt: np.dtype) -> float:
    return ROUNDING if dt == _F64 else ROUNDING_FLOAT32


def _sum_by(idx: np.ndarray, w: np.ndarray, T: int, dt: np.dtype) -> np.ndarray:
    """Sum of w per index (T,): np.bincount in float64, an accumulation in float32 otherwise
    (bincount always sums in float64)."""
    if dt == _F64:
        return np.bincount(idx, weights=w, minlength=T)
    out = np.zeros(T, dtype=dt)
    np.add.at(out, idx, w.astype(dt, copy=False))
    return out

HEMI_BREAKS = (0.0, 1e-4, 1e-3, 1e-2, 0.05, 0.2, 0.5, 0.8, 0.95, 0.99, 0.999, 1.0)
"""Panels in mu = cos(theta_i) for the hemispherical albedo, graded towards grazing and normal
incidence (where rho has (1 - mu)^(m/2) or lobe-width terms)."""

HEMI_ORDERS = (8, 5)
"""Gauss-Legendre nodes per mu-panel of the hemispherical albedo and of its check."""

BRENT_XTOL_DEG = 1e-4
"""The search for the maximising incidence stops at this bracket (degrees)."""

REFINE_POINTS = 8
"""Incidences evaluated at once (one vectorised quadrature) per round of the maximum's bracket
refinement: each round shrinks the bracket by (REFINE_POINTS + 1) / 2."""

REFINE_ROUNDS = 12
"""At most this many rounds (a 2 degree bracket reaches :data:`BRENT_XTOL_DEG` in 7)."""

RECIPROCITY_DIRECTIONS = 256
"""Spherical-Fibonacci directions whose every ordered pair is checked for reciprocity and sign."""

RECIPROCITY_NEAR = tuple(10.0 ** -k for k in range(1, 7))
"""Offsets (rad) from the mirror direction of extra pairs, so that sharp lobes are exercised."""

RECIPROCITY_FLOOR = 1e-12
"""Relative reciprocity error is |f_io - f_oi| / max(|f_io|, |f_oi|, RECIPROCITY_FLOOR x max |f|)."""


# ---------------------------------------------------------------------------------------------
# Gauss-Legendre and graded maps
# ---------------------------------------------------------------------------------------------
_GAUSS: dict[int, tuple[np.ndarray, np.ndarray]] = {}
_MAPS: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray]] = {}


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss-Legendre nodes and weights on [0, 1]."""
    if n not in _GAUSS:
        x, w = leggauss(n)
        _GAUSS[n] = ((x + 1.0) / 2.0, w / 2.0)
    return _GAUSS[n]


def _graded(pl: int, pr: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Map s -> I(s) of [0, 1] onto itself with I' ~ s^(pl-1) (1-s)^(pr-1) (the regularised
    incomplete beta function, a polynomial), at the n Gauss nodes: (I(s_j), w_j I'(s_j)).

    An end with power p turns (a - a*)^(k/2) into s^(p k / 2) times the slope s^(p-1): analytic
    for p = 2 and the half-integer powers of a horizon or G1-switch crossing.
    """
    key = (pl, pr, n)
    if key not in _MAPS:
        s, w = _gauss(n)
        d = npoly.polymul(npoly.polypow([0.0, 1.0], pl - 1), npoly.polypow([1.0, -1.0], pr - 1))
        integral = npoly.polyint(d)
        c = npoly.polyval(1.0, integral)
        _MAPS[key] = (npoly.polyval(s, integral) / c, w * npoly.polyval(s, d) / c)
    return _MAPS[key]


def _ratio_arccos(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """arccos(clip(num / den)) for den >= 0, with num / 0 read as +-inf."""
    with np.errstate(divide="ignore", invalid="ignore"):
        signed_inf = np.where(num > 0, np.inf, -np.inf).astype(np.result_type(num, den), copy=False)
        r = np.where(den > 0, num / np.where(den > 0, den, 1.0), signed_inf)
    return np.arccos(np.clip(r, -1.0, 1.0))


# ---------------------------------------------------------------------------------------------
# Radial panels
# ---------------------------------------------------------------------------------------------
def _panels(grading: list[float], special: list[tuple[float, int, int]], end: float, end_power: int) -> list[tuple[float, float, int, int]]:
    """Panels (lo, hi, pl, pr) of [0, end] for one incidence.

    ``grading``: breaks where the lobe changes scale (no singularity). ``special``: (a*, pl, pr)
    points where the integrand over phi is singular on their right (pl > 1: the panel starting
    there is mapped) or left (pr > 1). Grading breaks near a special point snap onto it; panels
    with a singular point just outside are graded towards it (ratio 1 + 1/KAPPA).
    """
    if end <= 0.0:
        return []
    grid = sorted(g for g in grading if 0.0 < g < end)
    sp = [(v, pl, pr) for v, pl, pr in special if 0.0 <= v <= end]
    if grid:
        ext = [0.0] + grid + [end]
        snapped = []
        for j, g in enumerate(grid):
            radius = SNAP * min(ext[j + 1] - ext[j], ext[j + 2] - ext[j + 1])
            near = [v for v, _, _ in sp if abs(v - g) < radius]
            snapped.append(min(near, key=lambda v: abs(v - g)) if near else g)
        grid = snapped
    pts = [(0.0, 1, 1), (end, 1, end_power)] + [(g, 1, 1) for g in grid] + sp
    # cot a, in phi0(a) = arccos(-cot a cot ti), has poles at a = 0 and pi: where the horizon
    # crossing a0 lies near one of them, the rings' geometry changes on the scale of that distance
    poles = [(0.0, 2, 1), (math.pi, 1, 2)]
    pts.sort(key=lambda p: p[0])
    merged: list[list[float]] = []
    for v, pl, pr in pts:
        if merged and v - merged[-1][0] <= MERGE:
            merged[-1][1] = max(merged[-1][1], pl)
            merged[-1][2] = max(merged[-1][2], pr)
        else:
            merged.append([v, pl, pr])
    merged[0][0], merged[-1][0] = 0.0, end
    right_sing = [v for v, pl, _ in merged if pl > 1] + [v for v, pl, _ in poles if pl > 1]  # singular for a > v
    left_sing = [v for v, _, pr in merged if pr > 1] + [v for v, _, pr in poles if pr > 1]  # singular for a < v
    out: list[tuple[float, float, int, int]] = []
    for (lo0, pl0, _), (hi0, _, pr0) in zip(merged[:-1], merged[1:]):
        stack = [(lo0, hi0, pl0, pr0)]
        pieces = []
        while stack:
            lo, hi, pl, pr = stack.pop()
            length = hi - lo
            dl = min((lo - v for v in right_sing if v < lo - MERGE), default=math.inf)
            dr = min((v - hi for v in left_sing if v > hi + MERGE), default=math.inf)
            limit = 0.999 * KAPPA * length  # the margin keeps rounding from splitting a piece again
            if dl < limit and dl <= dr and len(pieces) < 400:
                x = lo + dl / KAPPA  # [lo, x] keeps the singular point KAPPA x its length away
                stack += [(x, hi, 1, pr), (lo, x, pl, 1)]
            elif dr < limit and len(pieces) < 400:
                x = hi - dr / KAPPA
                stack += [(x, hi, 1, pr), (lo, x, pl, 1)]
            else:
                pieces.append((lo, hi, pl, pr))
        out.extend(sorted(pieces))
    return out


def _pad(panel_lists: list[list[tuple[float, float, int, int]]]) -> tuple[np.ndarray, ...]:
    """Per-incidence panel lists as (T, P) arrays lo, hi, pl, pr (zero-length padding)."""
    n = max(1, max(len(p) for p in panel_lists))
    lo = np.zeros((len(panel_lists), n))
    hi = np.zeros_like(lo)
    pl = np.ones(lo.shape, dtype=int)
    pr = np.ones(lo.shape, dtype=int)
    for t, ps in enumerate(panel_lists):
        for j, (a, b, l, r) in enumerate(ps):
            lo[t, j], hi[t, j], pl[t, j], pr[t, j] = a, b, l, r
        if len(ps) < n:
            last = ps[-1][1] if ps else 0.0
            lo[t, len(ps):] = hi[t, len(ps):] = last
    return lo, hi, pl, pr


def _radial_nodes(lo: np.ndarray, hi: np.ndarray, pl: np.ndarray, pr: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights (..., P * n) of the panels (..., P) with their graded maps."""
    a = np.empty(lo.shape + (n,))
    w = np.empty_like(a)
    length = hi - lo
    for cl, cr in {(int(x), int(y)) for x, y in zip(pl.ravel(), pr.ravel())}:
        I, D = _graded(cl, cr, n)
        m = (pl == cl) & (pr == cr)
        a[m] = lo[m][:, None] + length[m][:, None] * I
        w[m] = length[m][:, None] * D
    return a.reshape(lo.shape[:-1] + (-1,)), w.reshape(lo.shape[:-1] + (-1,))


# ---------------------------------------------------------------------------------------------
# Built-in lobes: layouts and the fixed two-order quadrature
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LobeLayout:
    """Where a built-in lobe lives, for its quadrature.

    Parameters
    ----------
    space
        ``"mirror"`` (a = angle of wo from the mirror direction) or ``"half"`` (a = 2 theta_h).
    sigma
        Width of the lobe in a (rad): lobe ~ exp(-a^2 / (2 sigma^2)) near its peak; inf when flat.
    cut
        a (rad) beyond which the lobe is below exp(-LOBE_CUT) of its peak; inf when never.
    end_power
        Map power at a = pi/2 in mirror space, where max(cos a, 0)^m stops (> 2 for small
        non-integer m, whose (pi/2 - a)^m is singular).
    switch_theta
        theta_o (rad) of Walter's G1 switch, tan theta_o = 1 / (1.6 alpha) (Beckmann only).
    grading
        Radial panel breaks in units of sigma; None: :data:`LOBE_GRADING` (GGX: powers of 2 up to
        the horizon, for its polynomial tail).
    ring_splits
        theta_o (rad) where each ring is split (no singularity: the lobe varies on a finer scale
        beyond; GGX's G1(wo) near the horizon).
    ring_varies
        The lobe varies along every ring (GGX's G1(wo), a Fresnel term): every piece gets the
        higher azimuthal rule.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> lay = lobe_layout(make_brdf("blinn-phong", exponent=1e6))
    >>> lay.space, round(lay.sigma, 6)
    ('half', 0.002)
    """

    space: str
    sigma: float
    cut: float
    end_power: int = 1
    switch_theta: float | None = None
    grading: tuple[float, ...] | None = None
    ring_splits: tuple[float, ...] = ()
    ring_varies: bool = False


def lobe_layout(brdf: Any) -> LobeLayout | None:
    """The :class:`LobeLayout` of a built-in BRDF's lobe; None for Lambert and for other classes.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> lobe_layout(make_brdf("modified-phong", exponent=100)).sigma
    0.1
    >>> lobe_layout(make_brdf("lambert")) is None
    True
    """
    kind = type(brdf)
    if kind in (Phong, ModifiedPhong):
        m = brdf.exponent
        if m == 0:
            return LobeLayout("mirror", math.inf, math.inf, 1)
        cut = math.acos(math.exp(-LOBE_CUT / m)) if m > LOBE_CUT / 700 else math.inf
        integer = float(m).is_integer()
        power = 2 if integer or m >= 12 else max(2, math.ceil(12.0 / (m + 1.0)))
        return LobeLayout("mirror", 1.0 / math.sqrt(m), cut, power)
    if kind in (BlinnPhong, NormalizedBlinnPhong, BlinnPhongExact):
        m = brdf.exponent
        if m == 0:
            return LobeLayout("half", math.inf, math.inf)
        cut = 2.0 * math.acos(math.exp(-LOBE_CUT / m)) if m > LOBE_CUT / 700 else math.inf
        return LobeLayout("half", 2.0 / math.sqrt(m), cut)
    if kind is Beckmann:
        al = brdf.alpha
        return LobeLayout("half", math.sqrt(2.0) * al, 2.0 * math.atan(math.sqrt(LOBE_CUT) * al),
                          switch_theta=math.atan(1.0 / (1.6 * al)), ring_varies=brdf.fresnel != "none")
    if kind is GGX:
        al = brdf.alpha
        sigma = math.sqrt(2.0) * al
        steps = max(0, math.ceil(math.log2(math.pi / sigma))) + 1 if sigma < math.pi else 0
        grading = tuple(2.0**k for k in range(-1, steps) if 2.0**k * sigma < math.pi)
        levels = max(0, math.ceil(math.log(GGX_SPLIT_MAX / al, 4.0))) if al < GGX_SPLIT_MAX else 0
        splits = tuple(math.acos(al * 4.0**j) for j in range(levels) if al * 4.0**j < GGX_SPLIT_MAX)
        return LobeLayout("half", sigma, math.inf, grading=grading, ring_splits=splits, ring_varies=True)
    return None


def _layout_panels(layout: LobeLayout, ti: np.ndarray) -> tuple[np.ndarray, ...]:
    """Radial panels (T, P) for each incidence."""
    multiples = LOBE_GRADING if layout.grading is None else layout.grading
    grading = [g * layout.sigma for g in multiples if g * layout.sigma < math.pi]
    if layout.space == "mirror" and layout.end_power > 2:
        # (pi/2 - a)^m with small non-integer m: geometric panels towards the end as well
        grading += [math.pi / 2 * (1.0 - 3.0**-k) for k in range(1, END_LEVELS + 1)]
    lists = []
    for t in ti.tolist():
        special = [(math.pi / 2 - t, 2, 1)]  # the horizon starts cutting the rings
        if layout.space == "mirror":
            natural, natural_power = math.pi / 2, layout.end_power  # cos a = 0: the lobe ends
        else:
            natural, natural_power = math.pi / 2 + t, 2  # the rings leave the hemisphere
            for ts in ((layout.switch_theta,) if layout.switch_theta is not None else ()) + layout.ring_splits:
                # the rings start and stop crossing the circle theta_o = ts
                special += [(abs(ts - t), 2, 1), (ts + t, 1, 2)]
        cut = layout.cut if layout.cut < natural else natural
        lists.append(_panels(grading, special, cut, natural_power if cut == natural else 1))
    return _pad(lists)


def _lobe_albedo_fixed(brdf: Any, layout: LobeLayout, ti: np.ndarray, panels: tuple[np.ndarray, ...], rule: tuple[int, int],
                       dt: np.dtype = _F64) -> np.ndarray:
    """Albedo of ``brdf.lobe`` (ks = 1) at incidences ti (T,) with one tensor rule, in precision dt."""
    na, n_ring, n_g1 = rule
    lo, hi, pl, pr = panels
    splits = sorted(((layout.switch_theta,) if layout.switch_theta is not None else ()) + layout.ring_splits)
    first = n_g1 if layout.ring_varies else n_ring
    channels = None  # 3 once a chromatic lobe (a tuple of three) is seen
    out = np.zeros((ti.size, 3), dtype=dt)
    # angles in order of their panel count, each chunk trimmed to its own largest count: the
    # zero-length padding panels (up to 40 % of the nodes) are never evaluated
    real = hi > lo
    count = np.where(real.any(axis=1), real.shape[1] - np.argmax(real[:, ::-1], axis=1), 1)  # through the last real panel
    order = np.argsort(-count, kind="stable")  # largest first: a chunk's first angle sizes it
    start = 0
    while start < ti.size:
        per_angle = int(count[order[start]]) * na * (first + n_g1 * len(splits))
        stop = start + max(1, CHUNK // per_angle)
        sl = order[start:stop]
        P = int(count[sl].max())
        start = stop
        t = ti[sl].astype(dt, copy=False)
        a, wa = (x.astype(dt, copy=False) for x in _radial_nodes(lo[sl, :P], hi[sl, :P], pl[sl, :P], pr[sl, :P], na))
        st, ct = np.sin(t)[:, None], np.cos(t)[:, None]
        ca, sa = np.cos(a), np.sin(a)
        phi0 = _ratio_arccos(-ca * ct, sa * st)
        # each ring split where it crosses the circles wo.z = cos(ts) (ascending ts: ascending phi);
        # Beckmann: G1(wo) = 1 where wo.z > cos(switch), phi < phis, Walter's rational form beyond
        edges = [np.zeros_like(phi0)] + [np.minimum(_ratio_arccos(math.cos(ts) - ca * ct, sa * st), phi0)
                                         for ts in splits] + [phi0]
        bounds = [(p_lo, p_hi, first if j == 0 else n_g1) for j, (p_lo, p_hi) in enumerate(zip(edges[:-1], edges[1:]))]
        st3, ct3 = st[..., None], ct[..., None]
        wi = Vec3(st3, np.zeros_like(st3), ct3)
        total = np.zeros((t.size, 3), dtype=dt)
        for p_lo, p_hi, nphi in bounds:
            s, ws = (x.astype(dt, copy=False) for x in _gauss(nphi))
            width = (p_hi - p_lo)[..., None]
            phi = p_lo[..., None] + width * s
            cp, sp = np.cos(phi), np.sin(phi)
            if layout.space == "mirror":
                # wo = cos a r + sin a (cos phi e1 + sin phi e2), r = (-st, 0, ct), e1 = (ct, 0, st)
                cA, sA = ca[..., None], sa[..., None]
                wo = Vec3(-cA * st3 + sA * cp * ct3, sA * sp, cA * ct3 + sA * cp * st3)
                jac = sA
            else:
                # h = (sin th cos phi, sin th sin phi, cos th), th = a / 2; wo = 2 (wi.h) h - wi
                th = a[..., None] / 2.0
                sth, cth = np.sin(th), np.cos(th)
                hx, hy = sth * cp, sth * sp
                wih = st3 * hx + ct3 * cth
                wo = Vec3(2.0 * wih * hx - st3, 2.0 * wih * hy, 2.0 * wih * cth - ct3)
                jac = 2.0 * wih * sth
            if dt == _F64:
                lobe = brdf.lobe(wi, wo, NUMPY)
            else:
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                    lobe = brdf.lobe(wi, wo, NUMPY)
            parts = lobe if isinstance(lobe, tuple) else (lobe,)
            if len(parts) == 3:
                channels = 3
            for c, part in enumerate(parts):
                g = np.where(wo.z > 0, part * wo.z * jac, 0.0)
                total[:, c] += np.einsum("tnk,tn,k->t", g * width, wa, ws)
        out[sl] = 2.0 * total  # the integrand is even in phi
    return out if channels == 3 else out[:, 0]


def _quadrature_rules(rules: Any) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(result rule, error-estimate rule): :data:`RULE_HIGH` and :data:`RULE_LOW` unless given.

    Raises
    ------
    ValueError
        A rule that is not as many positive node counts as :data:`RULE_HIGH` has axes.

    Examples
    --------
    >>> _quadrature_rules(None) == (RULE_HIGH, RULE_LOW)
    True
    >>> _quadrature_rules(((8, 8, 8), (6, 6, 6)))
    ((8, 8, 8), (6, 6, 6))
    """
    if rules is None:
        return tuple(RULE_HIGH), tuple(RULE_LOW)
    high, low = rules
    out = (tuple(int(n) for n in high), tuple(int(n) for n in low))
    for rule in out:
        if len(rule) != len(RULE_HIGH) or min(rule) < 1:
            raise ValueError(f"quadrature rule {rule}: expected {len(RULE_HIGH)} positive node counts "
                             f"(radial, azimuthal, azimuthal where G1 varies), like RULE_HIGH {RULE_HIGH}")
    return out


def _builtin_albedo(brdf: Any, ti: np.ndarray, dt: np.dtype = _F64, rules: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) albedo and error estimate of a built-in BRDF: kd + ks rho_lobe (in precision dt), with
    the (result, estimate) rules of :func:`_quadrature_rules`."""
    rule_high, rule_low = _quadrature_rules(rules)
    kd = as_float_array(brdf.kd, dt)
    ks = as_float_array(brdf.ks, dt)
    rho = np.broadcast_to(kd, (ti.size, 3)).copy()
    err = np.zeros((ti.size, 3), dtype=dt)
    layout = lobe_layout(brdf)
    rounding = _rounding(dt)
    if layout is not None and brdf.has_lobe and np.any(ks > 0):
        panels = _layout_panels(layout, ti)
        high = _lobe_albedo_fixed(brdf, layout, ti, panels, rule_high, dt)
        low = _lobe_albedo_fixed(brdf, layout, ti, panels, rule_low, dt)
        e = np.abs(high - low) + rounding * np.abs(high)
        # (T,) for a grey lobe, (T, 3) for a chromatic one (an RGB Fresnel term)
        rho += ks * (high if high.ndim == 2 else high[:, None])
        err += ks * (e if e.ndim == 2 else e[:, None])
    err += rounding * kd
    return rho, err


# ---------------------------------------------------------------------------------------------
# Generic BRDFs: peak search and adaptive cubature
# ---------------------------------------------------------------------------------------------
def _evaluator(brdf: Any, dt: np.dtype = _F64) -> tuple[Any, int]:
    """(f(wi (N,3), wo (N,3)) -> (N, C), C) for any BRDF-like object, evaluated in precision dt."""
    if isinstance(brdf, UserBRDF):
        if dt == _F64:
            return brdf.eval_channels, brdf.channels
        return (lambda wi, wo: brdf.eval_channels(wi, wo, dtype=dt)), brdf.channels
    if isinstance(brdf, BRDF):
        if dt == _F64:
            return (lambda wi, wo: np.asarray(brdf.eval(wi, wo), dtype=float)), 3
        return (lambda wi, wo: brdf.eval(wi, wo, dtype=dt)), 3
    return _evaluator(wrap_brdf(brdf), dt)


def _as_analysable(brdf: Any) -> Any:
    """Built-in BRDFs and UserBRDFs as they are; a spec string loaded; other objects wrapped."""
    if isinstance(brdf, str):
        return load_brdf(brdf, {})
    if isinstance(brdf, (BRDF, UserBRDF)):
        return brdf
    return wrap_brdf(brdf)


def _frame(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Polar angle tp of axes p (T, 3) and tangents e1 (e1.z = sin tp, pointing up) and e2
    (horizontal), so that wo(a, phi) has wo.z = cos a cos tp + sin a sin tp cos phi."""
    tp = np.arctan2(np.hypot(p[:, 0], p[:, 1]), p[:, 2])
    fp = np.arctan2(p[:, 1], p[:, 0])
    c, s = np.cos(tp), np.sin(tp)
    e1 = np.stack([-c * np.cos(fp), -c * np.sin(fp), s], axis=-1)
    e2 = np.stack([-np.sin(fp), np.cos(fp), np.zeros_like(fp)], axis=-1)
    return tp, e1, e2, np.stack([s * np.cos(fp), s * np.sin(fp), c], axis=-1)


def _axis_directions(p: np.ndarray, e1: np.ndarray, e2: np.ndarray, a: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """wo = cos a p + sin a (cos phi e1 + sin phi e2); p, e1, e2 (M, 3), a and phi (M, ...)."""
    ex = (slice(None),) + (None,) * (np.ndim(a) - 1)
    ca, sa, cp, sp = np.cos(a), np.sin(a), np.cos(phi), np.sin(phi)
    return np.stack([ca * p[ex + (c,)] + sa * (cp * e1[ex + (c,)] + sp * e2[ex + (c,)]) for c in range(3)], axis=-1)


def _half_directions(wi: np.ndarray, a: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """wo = 2 (wi.h) h - wi for h at polar angle a/2, azimuth phi; wi (M, 3) in the xz plane.
    Returns wo (M, ..., 3) and wi.h (M, ...)."""
    ex = (slice(None),) + (None,) * (np.ndim(a) - 1)
    sth, cth = np.sin(a / 2.0), np.cos(a / 2.0)
    h = [sth * np.cos(phi), sth * np.sin(phi), cth * np.ones_like(phi)]
    wih = wi[ex + (0,)] * h[0] + wi[ex + (2,)] * h[2]
    return np.stack([2.0 * wih * h[c] - wi[ex + (c,)] for c in range(3)], axis=-1), wih


def _summed(evaluate: Any, wi: np.ndarray, wo: np.ndarray, cosine: bool = True) -> np.ndarray:
    """sum_c f_c(wi[t], wo[t, ...]), times cos(theta_o) (the integrand) unless ``cosine`` is
    False; -inf on or below the horizon."""
    shape = wo.shape[:-1]
    wi_b = np.broadcast_to(wi.reshape((wi.shape[0],) + (1,) * (len(shape) - 1) + (3,)), wo.shape)
    w = wo.reshape(-1, 3)
    val = np.sum(evaluate(wi_b.reshape(-1, 3), w), axis=-1) * (w[:, 2] if cosine else 1.0)
    return np.where(w[:, 2] > 0, val, -np.inf).reshape(shape)


def _ray_widths(values: np.ndarray, peak: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Half-widths (T, K) of a peak from values (T, D, K) along K rays at distances d (D,),
    descending: the smallest d where the value falls below half way between peak and base."""
    finite = np.where(np.isfinite(values), values, np.inf)
    base = np.maximum(np.minimum(np.min(finite, axis=(1, 2)), peak), 0.0)
    half = base + 0.5 * (peak - base)
    below = values < half[:, None, None]
    k = d.size - 1 - np.argmax(below[:, ::-1, :], axis=1)
    w = np.where(below.any(axis=1), d[k], 1.0)
    flat = ~(np.isfinite(peak) & (peak > base * (1.0 + 1e-9)))
    return np.where(flat[:, None], 1.0, w)


def _find_lobe(evaluate: Any, brdf: Any, wi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the lobe is and which coordinates make it round.

    Returns ``half`` (T,) bool (half-vector coordinates around the normal rather than polar
    coordinates around the peak), the peak direction p (T, 3) and the lobe's width sigma (T,)
    (rad, in the chosen coordinate a).
    """
    T = wi.shape[0]
    mirror = wi * np.array([-1.0, -1.0, 1.0])
    cands = [mirror, np.broadcast_to([0.0, 0.0, 1.0], wi.shape), wi]
    hint = brdf.lobe_axis(wi) if callable(getattr(brdf, "lobe_axis", None)) else None
    if hint is not None:
        cands.append(np.asarray(hint, dtype=float))
    if getattr(brdf, "has_sample", False):
        u = (np.arange(3) + 0.5) / 3.0
        for u1 in u:
            for u2 in u:
                cands.append(brdf.sample(np.full(T, u1), np.full(T, u2), wi))
    nz, nphi = 24, 48
    z = (np.arange(nz) + 0.5) / nz
    ph = (np.arange(nphi) + 0.5) * 2.0 * math.pi / nphi
    zz, pp = np.meshgrid(z, ph, indexing="ij")
    rr = np.sqrt(1.0 - zz * zz)
    grid = np.stack([rr * np.cos(pp), rr * np.sin(pp), zz], axis=-1).reshape(-1, 3)
    cand = np.concatenate([np.stack([np.broadcast_to(c, (T, 3)) for c in cands], axis=1),
                           np.broadcast_to(grid, (T,) + grid.shape)], axis=1)
    cand[..., 2] = np.maximum(cand[..., 2], 1e-9)
    cand /= np.linalg.norm(cand, axis=-1, keepdims=True)
    vals = _summed(evaluate, wi, cand)
    best = np.argmax(vals, axis=1)
    rows = np.arange(T)
    p, pv = cand[rows, best], vals[rows, best]
    # centre on the mirror direction whenever f or the integrand there is at least half its peak
    # (specular lobes: then r.wo = 0, where Phong-type lobes end, is a ring of the coordinates)
    f_vals = vals / cand[..., 2]
    at_mirror = (vals[:, 0] >= 0.5 * pv) | (f_vals[:, 0] >= 0.5 * np.max(f_vals, axis=1))
    p = np.where(at_mirror[:, None], mirror, p)
    pv = np.where(at_mirror, vals[:, 0], pv)
    # otherwise a compass search on the tangent plane
    h = np.where(at_mirror, 0.0, 0.5 * math.pi / nz)
    for _ in range(80):
        active = h > 1e-9
        if not np.any(active):
            break
        _, e1, e2, _ = _frame(p)
        trial = p[:, None, :] + np.stack([e1, -e1, e2, -e2], axis=1) * h[:, None, None]
        trial[..., 2] = np.maximum(trial[..., 2], 1e-9)
        trial /= np.linalg.norm(trial, axis=-1, keepdims=True)
        tv = _summed(evaluate, wi, trial)
        k = np.argmax(tv, axis=1)
        better = (tv[rows, k] > pv) & active
        p = np.where(better[:, None], trial[rows, k], p)
        pv = np.where(better, tv[rows, k], pv)
        h = np.where(better | ~active, h, h / 2.0)
    # widths along rays that point up or sideways (never into the horizon), in both coordinates
    d = 2.0 ** -np.arange(0, 28)
    psi = np.linspace(-math.pi / 2, math.pi / 2, 5)
    A = np.broadcast_to(d[None, :, None], (T, d.size, psi.size))
    Psi = np.broadcast_to(psi[None, None, :], A.shape)
    _, e1, e2, p = _frame(p)
    # (of f, not of the integrand: near grazing cos(theta_o) changes on the scale of the elevation)
    f_peak = _summed(evaluate, wi, p[:, None, :], cosine=False)[:, 0]
    f_mirror = _summed(evaluate, wi, mirror[:, None, :], cosine=False)[:, 0]
    w_axis = _ray_widths(_summed(evaluate, wi, _axis_directions(p, e1, e2, A, Psi), cosine=False), f_peak, d)
    wo_half, _ = _half_directions(wi, A, Psi)
    w_half = _ray_widths(_summed(evaluate, wi, wo_half, cosine=False), f_mirror, d)
    peak_at_mirror = at_mirror | (f_mirror >= 0.5 * f_peak)
    aniso_axis = w_axis.max(axis=1) / w_axis.min(axis=1)
    aniso_half = w_half.max(axis=1) / w_half.min(axis=1)
    half = peak_at_mirror & (aniso_half * 1.5 < aniso_axis)
    sigma = np.where(half, w_half.min(axis=1), w_axis.min(axis=1))
    width = getattr(brdf, "lobe_width", None)
    if isinstance(width, (int, float)) and width > 0:
        sigma = np.where(half, 2.0 * float(width), float(width))
    return half, p, sigma


def _adaptive_albedo(brdf: Any, ti: np.ndarray, target: float = ADAPTIVE_TARGET,
                     dt: np.dtype = _F64) -> tuple[np.ndarray, np.ndarray]:
    """(T, C) albedo and error estimate by adaptive cubature around the lobe.

    In float32 (``dt``) the lobe search and the rectangles stay float64 (the rule's geometry),
    the integrand runs in float32, and the target is at least :data:`ADAPTIVE_TARGET_FLOAT32`.
    """
    evaluate, C = _evaluator(brdf)
    T = ti.size
    wi = np.stack([np.sin(ti), np.zeros(T), np.cos(ti)], axis=-1)
    half, p, sigma = _find_lobe(evaluate, brdf, wi)
    tp, e1, e2, p = _frame(p)
    tp = np.where(half, ti, tp)  # half-vector rings: wo.z = cos a cos ti + sin a sin ti cos phi
    if dt != _F64:
        evaluate, C = _evaluator(brdf, dt)
        target = max(target, ADAPTIVE_TARGET_FLOAT32)
        wi, tp, e1, e2, p = (x.astype(dt) for x in (wi, tp, e1, e2, p))
    rects = []
    for t in range(T):
        a_end = math.pi / 2 + float(tp[t])
        grading = [float(sigma[t]) * 2.0**k for k in range(-1, 40) if sigma[t] * 2.0**k < a_end]
        special = [(math.pi / 2 - float(tp[t]), 2, 1)]
        if not half[t]:
            special.append((math.pi / 2, 1, 2))  # r.wo = 0 when p = r: Phong-type lobes end there
        for lo, hi, pl, pr in _panels(grading, special, a_end, 2):
            rects.append((t, lo, hi, pl, pr, -1.0, 0.0))
            rects.append((t, lo, hi, pl, pr, 0.0, 1.0))
    R = np.array(rects, dtype=float)
    idx, lo, hi = R[:, 0].astype(int), R[:, 1], R[:, 2]
    pl, pr, tl, th = R[:, 3].astype(int), R[:, 4].astype(int), R[:, 5], R[:, 6]

    def integrate(idx, lo, hi, pl, pr, tl, th, n):
        """Tensor Gauss rule of order n on each rectangle (a, t), phi = t phi0(a): (M, C)."""
        a, wa = (x.astype(dt, copy=False) for x in _radial_nodes(lo[:, None], hi[:, None], pl[:, None], pr[:, None], n))  # (M, n)
        s, ws = (x.astype(dt, copy=False) for x in _gauss(n))
        tl, th = tl.astype(dt, copy=False), th.astype(dt, copy=False)
        cos_tp, sin_tp = np.cos(tp[idx])[:, None], np.sin(tp[idx])[:, None]
        phi0 = _ratio_arccos(-np.cos(a) * cos_tp, np.sin(a) * sin_tp)  # (M, n)
        tt = tl[:, None] + (th - tl)[:, None] * s
        phi = phi0[:, :, None] * tt[:, None, :]  # (M, n, n)
        A = np.broadcast_to(a[:, :, None], phi.shape)
        wo = np.empty(phi.shape + (3,), dtype=dt)
        jac = np.empty(phi.shape, dtype=dt)
        hm = half[idx]
        if np.any(~hm):
            m = ~hm
            wo[m] = _axis_directions(p[idx[m]], e1[idx[m]], e2[idx[m]], A[m], phi[m])
            jac[m] = np.sin(A[m])
        if np.any(hm):
            wo[hm], wih = _half_directions(wi[idx[hm]], A[hm], phi[hm])
            jac[hm] = 2.0 * wih * np.sin(A[hm] / 2.0)
        wz = np.maximum(wo[..., 2], 0.0)
        wi_b = np.broadcast_to(wi[idx][:, None, None, :], wo.shape)
        f = evaluate(wi_b.reshape(-1, 3), wo.reshape(-1, 3)).reshape(wo.shape[:-1] + (C,))
        weight = (wa * phi0)[:, :, None] * ((th - tl)[:, None] * ws)[:, None, :] * wz * jac
        return np.einsum("mij,mijc->mc", weight, f)

    nh, nl = ADAPTIVE_RULES
    cost = nh * nh + nl * nl

    def evaluate_all(idx, lo, hi, pl, pr, tl, th):
        qh = np.empty((idx.size, C), dtype=dt)
        ql = np.empty((idx.size, C), dtype=dt)
        step = max(1, CHUNK // cost)
        for s0 in range(0, idx.size, step):
            sl = slice(s0, s0 + step)
            args = (idx[sl], lo[sl], hi[sl], pl[sl], pr[sl], tl[sl], th[sl])
            qh[sl] = integrate(*args, nh)
            ql[sl] = integrate(*args, nl)
        return qh, np.max(np.abs(qh - ql), axis=1)

    q, e = evaluate_all(idx, lo, hi, pl, pr, tl, th)
    spent = np.bincount(idx, minlength=T) * cost
    for _ in range(ADAPTIVE_MAX_ROUNDS):
        total = _sum_by(idx, e, T, dt)
        counts = np.bincount(idx, minlength=T)
        todo = (total > target) & (spent < ADAPTIVE_MAX_EVALUATIONS)
        if not np.any(todo):
            break
        # per incidence, split the largest-error rectangles until the rest sum to <= target / 4
        order = np.lexsort((-e, idx))
        e_sorted, idx_sorted = e[order], idx[order]
        csum = np.cumsum(e_sorted)
        start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        before = csum - e_sorted - np.concatenate([[0.0], csum])[start[idx_sorted]]
        split = np.zeros(idx.size, dtype=bool)
        split[order] = todo[idx_sorted] & (total[idx_sorted] - before > target / 4.0)
        keep = ~split
        si, slo, shi, spl, spr, stl, sth = idx[split], lo[split], hi[split], pl[split], pr[split], tl[split], th[split]
        mid, tmid = (slo + shi) / 2.0, (stl + sth) / 2.0
        ones = np.ones_like(spl)
        n_idx = np.concatenate([si] * 4)
        n_lo, n_hi = np.concatenate([slo, slo, mid, mid]), np.concatenate([mid, mid, shi, shi])
        n_pl, n_pr = np.concatenate([spl, spl, ones, ones]), np.concatenate([ones, ones, spr, spr])
        n_tl, n_th = np.concatenate([stl, tmid, stl, tmid]), np.concatenate([tmid, sth, tmid, sth])
        nq, ne = evaluate_all(n_idx, n_lo, n_hi, n_pl, n_pr, n_tl, n_th)
        spent += np.bincount(n_idx, minlength=T) * cost
        idx = np.concatenate([idx[keep], n_idx])
        lo, hi = np.concatenate([lo[keep], n_lo]), np.concatenate([hi[keep], n_hi])
        pl, pr = np.concatenate([pl[keep], n_pl]), np.concatenate([pr[keep], n_pr])
        tl, th = np.concatenate([tl[keep], n_tl]), np.concatenate([th[keep], n_th])
        q, e = np.concatenate([q[keep], nq]), np.concatenate([e[keep], ne])
    rho = np.stack([_sum_by(idx, q[:, c], T, dt) for c in range(C)], axis=-1)
    err = _sum_by(idx, e, T, dt)[:, None] + _rounding(dt) * np.abs(rho)
    return rho, np.broadcast_to(err, rho.shape).copy()


# ---------------------------------------------------------------------------------------------
# Directional albedo
# ---------------------------------------------------------------------------------------------
def _is_achromatic(brdf: Any) -> bool:
    return bool(getattr(brdf, "is_achromatic", False))


def _check_angles(theta: np.ndarray, unit: str = "rad") -> None:
    bad = ~np.isfinite(theta) | (theta < 0) | (theta > (90.0 if unit == "deg" else math.pi / 2))
    if np.any(bad):
        v = float(theta[bad][0])
        shown = v if unit == "deg" else math.degrees(v)
        raise LightlabError(f"incidence angles must lie in [0, 90] degrees, got {shown:g}")


def _albedo_channels(brdf: Any, ti: np.ndarray, dt: np.dtype = _F64, rules: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """(T, C) albedo and error at incidences ti (rad, flat); rho = 0 at ti = pi/2 (f = 0 there).
    ``rules``: the built-in lobes' quadrature rules (:func:`directional_albedo`)."""
    brdf = _as_analysable(brdf)
    builtin = isinstance(brdf, BRDF) and type(brdf) in BRDFS.values()
    C = 3 if isinstance(brdf, BRDF) else brdf.channels
    rho = np.zeros((ti.size, C), dtype=dt)
    err = np.zeros((ti.size, C), dtype=dt)
    inside = ti < math.pi / 2
    if np.any(inside):
        if builtin:
            r, e = _builtin_albedo(brdf, ti[inside], dt, rules)
        else:
            r, e = _adaptive_albedo(brdf, ti[inside], dt=dt)
        rho[inside], err[inside] = r, e
    return rho, err


def directional_albedo(brdf: Any, theta_i: Any, dtype: Any = np.float64, rules: Any = None) -> tuple[Any, Any]:
    """Directional albedo rho(theta_i) = integral of f cos(theta_o) d omega_o, and its error estimate.

    Parameters
    ----------
    brdf
        A built-in BRDF, a :class:`lightlab.physics.brdfs.user.UserBRDF`, or any object with
        ``eval(wi, wo)`` (wrapped and validated first).
    theta_i
        Incidence angle(s) in radians, in [0, pi/2], any shape. wi = (sin theta_i, 0, cos theta_i)
        (azimuth 0; an anisotropic user BRDF is measured in that plane). At exactly pi/2 the albedo
        is 0 (f is 0 on the horizon).
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of the integrand and the sums
        (module docstring, "Precision"); the arrays returned have it.
    rules
        The fixed tensor rules of a built-in BRDF's lobe, ``(result, estimate)``: Gauss-Legendre
        nodes per panel on each axis of :data:`RULE_HIGH` (radial; azimuthal; azimuthal where
        Beckmann's G1 varies) for the result, and those of the lower order it is compared with for
        the error estimate. Default (None): :data:`RULE_HIGH` and :data:`RULE_LOW`. User BRDFs
        (integrated by the adaptive cubature, :data:`ADAPTIVE_RULES`) do not use it.

    Returns
    -------
    albedo, error_estimate
        Dimensionless. Shape ``theta_i.shape`` for an achromatic BRDF (grey parameters, or a user
        eval returning (N,)), ``theta_i.shape + (3,)`` (linear RGB) otherwise; floats for a scalar
        angle of an achromatic BRDF. The estimate is |difference| of two quadrature orders plus a
        rounding floor.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> rho, err = directional_albedo(make_brdf("modified-phong", exponent=1e6), 0.0)
    >>> round(rho, 12), err < 1e-12
    (1.0, True)
    >>> rho, _ = directional_albedo(make_brdf("blinn-phong-exact", exponent=1e4, kd=0.0), math.radians(60))
    >>> round(rho, 12) == round((1e4 * 0.25 + 2 * 0.75) / 1e4, 12)
    True
    >>> rho, _ = directional_albedo(make_brdf("modified-phong", exponent=100.0), np.array([0.0]), dtype=np.float32)
    >>> rho.dtype, bool(abs(rho[0] - 1.0) < 1e-5)
    (dtype('float32'), True)
    """
    dt = float_dtype(dtype)
    theta = np.asarray(theta_i, dtype=float)
    _check_angles(theta)
    b = _as_analysable(brdf)
    rho, err = _albedo_channels(b, theta.ravel(), dt, rules)
    if _is_achromatic(b):
        c = 0 if rho.shape[1] == 1 else 1
        rho, err = rho[:, c].reshape(theta.shape), err[:, c].reshape(theta.shape)
        if theta.ndim == 0:
            return float(rho), float(err)
        return rho, err
    rho = np.broadcast_to(rho, (rho.shape[0], 3)).reshape(theta.shape + (3,))
    err = np.broadcast_to(err, (err.shape[0], 3)).reshape(theta.shape + (3,))
    return rho, err


def _rgb_albedo(brdf: Any, ti: np.ndarray, dt: np.dtype = _F64) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) albedo and error (grey BRDFs repeated)."""
    rho, err = _albedo_channels(brdf, ti, dt)
    return np.broadcast_to(rho, (ti.size, 3)).copy(), np.broadcast_to(err, (ti.size, 3)).copy()


# ---------------------------------------------------------------------------------------------
# Hemispherical albedo, maximum over incidence
# ---------------------------------------------------------------------------------------------
def _hemi_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    b = np.asarray(HEMI_BREAKS)
    s, w = _gauss(n)
    mu = (b[:-1, None] + (b[1:] - b[:-1])[:, None] * s).ravel()
    wm = ((b[1:] - b[:-1])[:, None] * w).ravel()
    return mu, wm


def hemispherical_albedo(brdf: Any, dtype: Any = np.float64) -> tuple[np.ndarray, np.ndarray]:
    """Hemispherical-hemispherical albedo 2 integral_0^{pi/2} rho(theta) cos(theta) sin(theta) dtheta.

    The integral runs over mu = cos(theta) on panels graded towards grazing and normal incidence
    (:data:`HEMI_BREAKS`), Gauss-Legendre at two orders.

    Returns
    -------
    h, error_estimate
        (3,) arrays (linear RGB), dimensionless: the albedo under uniform illumination.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> h, err = hemispherical_albedo(make_brdf("lambert", kd=0.5))
    >>> h.round(12).tolist()
    [0.5, 0.5, 0.5]
    """
    dt = float_dtype(dtype)
    b = _as_analysable(brdf)
    (mu_h, w_h), (mu_l, w_l) = _hemi_rule(HEMI_ORDERS[0]), _hemi_rule(HEMI_ORDERS[1])
    mu = np.concatenate([mu_h, mu_l])
    rho, err = _rgb_albedo(b, np.arccos(np.clip(mu, 0.0, 1.0)), dt)
    if dt != _F64:  # the rule's nodes and weights, rounded to the working precision
        mu_h, w_h, mu_l, w_l = (x.astype(dt) for x in (mu_h, w_h, mu_l, w_l))
    n = mu_h.size
    h = np.einsum("k,kc->c", 2.0 * w_h * mu_h, rho[:n])
    h_low = np.einsum("k,kc->c", 2.0 * w_l * mu_l, rho[n:])
    e = np.abs(h - h_low) + np.einsum("k,kc->c", 2.0 * w_h * mu_h, err[:n])
    return h, e


@dataclass(frozen=True)
class AlbedoMaximum:
    """The largest directional albedo over incidence.

    Attributes
    ----------
    value
        max over channels and theta_i in [0, GRAZING_LIMIT_DEG] of rho (dimensionless).
    theta_deg
        The maximising incidence (degrees).
    channel
        0, 1, 2 (R, G, B) of the maximum (1 for grey BRDFs).
    error_estimate
        The quadrature's error estimate there.
    """

    value: float
    theta_deg: float
    channel: int
    error_estimate: float


def albedo_maximum(brdf: Any, angles_deg: Any = None, dtype: Any = np.float64,
                   sweep: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> AlbedoMaximum:
    """The maximum of rho over incidence: a dense sweep, then a bracket refinement around its best angle.

    The sweep is :data:`DEFAULT_ANGLES_DEG` with ``angles_deg`` added. Each refinement round
    evaluates :data:`REFINE_POINTS` incidences inside the bracket (the best node's neighbours) in
    one vectorised quadrature and moves the bracket to the neighbours of the new best node. It
    stops when the bracket is :data:`BRENT_XTOL_DEG` wide, or when a round raised the maximum by no
    more than the quadrature's error estimate there (near a smooth maximum each round's gain is
    about ((REFINE_POINTS + 1) / 2)^-2 = 1/20 of the previous one, so what is left is below that
    estimate; a maximum at 0 or 89.9 degrees that the first round does not beat stops there).

    Parameters
    ----------
    brdf
        Any BRDF :func:`directional_albedo` takes.
    angles_deg
        Extra sweep angles (degrees) besides :data:`DEFAULT_ANGLES_DEG`.
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of every albedo evaluated.
    sweep
        ``(angles_deg, rho, error)`` already computed for the sweep (sorted angles, (T, 3) arrays):
        what :func:`analyse_brdf` passes so that the requested curve and the sweep cost one pass.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> mx = albedo_maximum(make_brdf("normalized-blinn-phong", exponent=8.0))
    >>> round(mx.value, 6), mx.theta_deg
    (1.075, 0.0)
    """
    dt = float_dtype(dtype)
    b = _as_analysable(brdf)
    if sweep is None:
        sweep_arr = sweep_angles(angles_deg)
        rho, err = _rgb_albedo(b, np.radians(sweep_arr), dt)
    else:
        sweep_arr, rho, err = sweep
        keep = sweep_arr <= GRAZING_LIMIT_DEG
        sweep_arr, rho, err = sweep_arr[keep], rho[keep], err[keep]
    best = np.unravel_index(int(np.argmax(rho)), rho.shape)
    k, c = int(best[0]), int(best[1])
    value, theta, e = float(rho[k, c]), float(sweep_arr[k]), float(err[k, c])
    lo = float(sweep_arr[max(k - 1, 0)])
    hi = float(sweep_arr[min(k + 1, len(sweep_arr) - 1)])
    for _ in range(REFINE_ROUNDS):
        if hi - lo <= BRENT_XTOL_DEG:
            break
        x = np.linspace(lo, hi, REFINE_POINTS + 2)
        r, er = _rgb_albedo(b, np.radians(x[1:-1]), dt)
        peak = r.max(axis=1)
        j = int(np.argmax(peak))
        gain = float(peak[j]) - value
        if gain > 0:
            c = int(np.argmax(r[j]))
            value, theta, e = float(r[j, c]), float(x[j + 1]), float(er[j, c])
        i = int(np.searchsorted(x, theta))  # the best node's place among the bracket's nodes
        lo, hi = float(x[max(i - 1, 0)]), float(x[min(i + 1, x.size - 1)])
        if gain <= e:
            break
    if _is_achromatic(b):
        c = 1
    return AlbedoMaximum(value=value, theta_deg=theta, channel=c, error_estimate=e)


def sweep_angles(angles_deg: Any = None) -> np.ndarray:
    """The incidences (degrees, sorted) searched for the maximum: :data:`DEFAULT_ANGLES_DEG` and
    the given ones up to :data:`GRAZING_LIMIT_DEG`.

    Examples
    --------
    >>> sweep_angles([30.5, 90.0]).size, float(sweep_angles()[-1])
    (92, 89.9)
    """
    extra = np.atleast_1d(np.asarray(angles_deg if angles_deg is not None else [], dtype=float))
    return np.asarray(sorted(set(DEFAULT_ANGLES_DEG) | {float(x) for x in extra if float(x) <= GRAZING_LIMIT_DEG}))


# ---------------------------------------------------------------------------------------------
# Reciprocity and positivity
# ---------------------------------------------------------------------------------------------
def _fibonacci_hemisphere(n: int) -> np.ndarray:
    """n spherical-Fibonacci directions over the upper hemisphere (z from 1 - 1/(2n) to 1/(2n))."""
    k = np.arange(n) + 0.5
    z = 1.0 - k / n
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)


def _check_pairs() -> tuple[np.ndarray, np.ndarray]:
    """The deterministic pair set: every ordered pair of the Fibonacci set, and pairs near the
    mirror direction of every 4th direction at the offsets RECIPROCITY_NEAR (4 directions each)."""
    d = _fibonacci_hemisphere(RECIPROCITY_DIRECTIONS)
    n = d.shape[0]
    wi = np.repeat(d, n, axis=0)
    wo = np.tile(d, (n, 1))
    base = d[::4]
    r = base * np.array([-1.0, -1.0, 1.0])
    _, e1, e2, r = _frame(r)
    near_i, near_o = [], []
    for delta in RECIPROCITY_NEAR:
        for u, v in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            w = math.cos(delta) * r + math.sin(delta) * (u * e1 + v * e2)
            ok = w[:, 2] > 1e-6
            near_i.append(base[ok])
            near_o.append(w[ok] / np.linalg.norm(w[ok], axis=-1, keepdims=True))
    return np.concatenate([wi] + near_i), np.concatenate([wo] + near_o)


_PAIRS: tuple[np.ndarray, np.ndarray] | None = None


def _pairs() -> tuple[np.ndarray, np.ndarray]:
    global _PAIRS
    if _PAIRS is None:
        _PAIRS = _check_pairs()
    return _PAIRS


def _angles_dict(wi: np.ndarray, wo: np.ndarray) -> dict[str, float]:
    def ang(v):
        th = math.degrees(math.atan2(math.hypot(v[0], v[1]), v[2]))
        ph = math.degrees(math.atan2(v[1], v[0])) % 360.0
        return round(th, 6), round(ph, 6) % 360.0

    ti, pi_ = ang(wi)
    to, po = ang(wo)
    return {"theta_i_deg": ti, "phi_i_deg": pi_, "theta_o_deg": to, "phi_o_deg": po}


@dataclass(frozen=True)
class Reciprocity:
    """max |f(wi, wo) - f(wo, wi)| over the deterministic pair set.

    Attributes
    ----------
    absolute
        The largest difference (1/sr), over channels.
    relative
        The largest |difference| / max(|f_io|, |f_oi|) (floored, :data:`RECIPROCITY_FLOOR`).
    at
        Where the relative error is largest: theta/phi of wi and wo in degrees.
    pairs
        How many pairs were checked.
    """

    absolute: float
    relative: float
    at: dict[str, float]
    pairs: int


@dataclass(frozen=True)
class Positivity:
    """The smallest f over the pair set (1/sr) and where (theta/phi of wi and wo in degrees)."""

    min_value: float
    at: dict[str, float]
    channel: int


def _pair_values(brdf: Any, dt: np.dtype = _F64) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    wi, wo = _pairs()
    if dt != _F64:  # the pair set, rounded to the working precision
        wi, wo = wi.astype(dt), wo.astype(dt)
    evaluate, _ = _evaluator(_as_analysable(brdf), dt)
    f_io = evaluate(wi, wo)
    f_oi = evaluate(wo, wi)
    return wi, wo, f_io, f_oi


def reciprocity(brdf: Any, _values: Any = None, dtype: Any = np.float64) -> Reciprocity:
    """Reciprocity error max |f(wi, wo) - f(wo, wi)| over a dense deterministic pair set.

    The set: every ordered pair of 256 spherical-Fibonacci directions (theta 3.6 .. 89.9 deg), and
    pairs 1e-1 .. 1e-6 rad from the mirror direction (sharp lobes).

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> reciprocity(make_brdf("beckmann", alpha=0.01)).relative < 1e-12
    True
    """
    wi, wo, f_io, f_oi = _values if _values is not None else _pair_values(brdf, float_dtype(dtype))
    diff = np.abs(f_io - f_oi)
    scale = np.maximum(np.abs(f_io), np.abs(f_oi))
    floor = RECIPROCITY_FLOOR * max(float(np.max(scale)), 1e-300)
    if diff.dtype != _F64:  # 1e-300 is 0 in float32: keep the floor a normal number
        floor = max(floor, float(np.finfo(diff.dtype).tiny))
    rel = diff / np.maximum(scale, floor)
    k = np.unravel_index(int(np.argmax(rel)), rel.shape)[0]
    return Reciprocity(absolute=float(np.max(diff)), relative=float(np.max(rel)), at=_angles_dict(wi[k], wo[k]),
                       pairs=int(wi.shape[0]))


def positivity(brdf: Any, _values: Any = None, dtype: Any = np.float64) -> Positivity:
    """The minimum of f over the pair set of :func:`reciprocity` (both orders), and where.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> positivity(make_brdf("lambert", kd=0.5)).min_value * math.pi
    0.5
    """
    wi, wo, f_io, f_oi = _values if _values is not None else _pair_values(brdf, float_dtype(dtype))
    both = np.concatenate([f_io, f_oi])
    k, c = np.unravel_index(int(np.argmin(both)), both.shape)
    n = wi.shape[0]
    a, b = (wi[k], wo[k]) if k < n else (wo[k - n], wi[k - n])
    return Positivity(min_value=float(both[k, c]), at=_angles_dict(a, b), channel=int(c))


# ---------------------------------------------------------------------------------------------
# Closed forms
# ---------------------------------------------------------------------------------------------
_NEGLIGIBLE = 1e-15


def closed_form_albedo(brdf: Any, theta_i: float) -> tuple[np.ndarray, str] | None:
    """The directional albedo in closed form where one applies, with the formula; else None.

    - lambert: kd.
    - modified-phong: 1 at normal incidence; cos(theta_i) while the horizon does not cut the lobe
      (sin^m theta_i negligible); phong: 2 pi / (m + 2) times the same.
    - blinn-phong-exact: 1 at normal incidence (Giesen 2009); (m cos^2 + 2 sin^2) / (m + 2^(-m/2))
      while the horizon does not cut the lobe (cos^m((pi/2 - theta_i)/2) negligible). The other
      Blinn-Phong normalisations scale it: normalized-blinn-phong at normal incidence gives
      (m+8)(2^(-m/2)+m) / ((m+2)(m+4)) (> 1 for every m > 0).
    - beckmann: 1 - exp(-1/alpha^2) at normal incidence, and 1 at oblique incidence, while neither
      the horizon nor the G1 switch reaches the lobe (int D (wi.h) d omega_h = cos theta_i); F = 1 only.
    - ggx, alpha = 1, normal incidence (either masking, F = 1): 1 - ln 2 (D = 1 / pi,
      G1(theta_o) = 2 cos / (1 + cos), the integral over theta_h in [0, pi/4] in closed form).

    Returns
    -------
    (rgb, formula) or None
        rgb: (3,) kd + ks rho_lobe.

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> rgb, formula = closed_form_albedo(make_brdf("normalized-blinn-phong", exponent=8.0), 0.0)
    >>> round(float(rgb[0]), 12), formula
    (1.075, '(m+8)(2^(-m/2)+m)/((m+2)(m+4))')
    """
    if not isinstance(brdf, BRDF):
        return None
    kd, ks = np.asarray(brdf.kd, float), np.asarray(brdf.ks, float)
    t = float(theta_i)
    if not 0.0 <= t < math.pi / 2:
        return None
    name = brdf.name
    lobe: float | None = None
    formula = ""
    if name == "lambert":
        return kd.copy(), "kd"
    if name in ("phong", "modified-phong"):
        m = brdf.exponent
        scale = 1.0 if name == "modified-phong" else 2.0 * math.pi / (m + 2.0)
        if t == 0.0:
            lobe, formula = scale, "1" if name == "modified-phong" else "2 pi/(m+2)"
        elif m > 0 and (m + 2.0) * math.exp(m * math.log(math.sin(t))) < _NEGLIGIBLE:
            lobe = scale * math.cos(t)
            formula = "cos(theta_i)" if name == "modified-phong" else "2 pi cos(theta_i)/(m+2)"
    elif name in ("blinn-phong", "normalized-blinn-phong", "blinn-phong-exact"):
        m = brdf.exponent
        scale = brdf.normalisation() / normalisation_exact(m)
        labels = {"blinn-phong": "8 pi (2^(-m/2)+m)/((m+2)(m+4))",
                  "normalized-blinn-phong": "(m+8)(2^(-m/2)+m)/((m+2)(m+4))", "blinn-phong-exact": "1"}
        if t == 0.0:
            lobe, formula = scale, labels[name]
        elif m > 0 and (m + 8.0) * math.exp(m * math.log(math.cos((math.pi / 2 - t) / 2))) < _NEGLIGIBLE:
            lobe = scale * (m * math.cos(t) ** 2 + 2.0 * math.sin(t) ** 2) / (m + 2.0 ** (-m / 2.0))
            formula = "(m cos^2 + 2 sin^2)/(m + 2^(-m/2))" + ("" if name == "blinn-phong-exact" else " x normalisation ratio")
    elif name == "ggx":
        if brdf.fresnel == "none" and brdf.alpha == 1.0 and t == 0.0:
            lobe, formula = 1.0 - math.log(2.0), "1 - ln 2 (alpha = 1)"
    elif name == "beckmann" and brdf.fresnel == "none":
        al = brdf.alpha
        ts = math.atan(1.0 / (1.6 * al))
        reach = min((ts - t) / 2.0, (math.pi / 2 - t) / 2.0)
        if reach > 0 and math.exp(-math.tan(reach) ** 2 / al**2) / math.cos(t) < _NEGLIGIBLE:
            if t == 0.0:
                lobe, formula = -math.expm1(-1.0 / al**2), "1 - exp(-1/alpha^2)"
            else:
                lobe, formula = 1.0, "1 (int D (wi.h) d omega_h = cos theta_i)"
    if lobe is None:
        return None
    return kd + ks * lobe, formula


# ---------------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------------
def _number_or_rgb(v: Any, grey: bool) -> Any:
    v = np.asarray(v, dtype=float)
    return float(v[1]) if grey else [float(x) for x in v]


@dataclass(frozen=True)
class EnergyReport:
    """Energy analysis of one BRDF (:func:`analyse_brdf`).

    Albedo values are dimensionless; ``reciprocity_error`` and ``min_value`` are in 1/sr. Per-angle
    values are numbers for achromatic BRDFs and [R, G, B] lists otherwise.

    Attributes
    ----------
    brdf, params
        Name (a built-in's name or a user spec) and parameters.
    angles_deg, albedo, albedo_error_estimate
        The requested incidences and rho there, with the quadrature's error estimates.
    max_albedo, argmax_deg, max_channel, max_error_estimate
        The maximum over incidence (:func:`albedo_maximum`).
    hemispherical_albedo, hemispherical_error_estimate
        rho_hh (:func:`hemispherical_albedo`); None when not asked for.
    reciprocity_error, reciprocity_relative, reciprocity_at
        :func:`reciprocity`.
    min_value, min_at
        :func:`positivity` (a negative minimum is a finding, not an error).
    verdict, excess, tolerance
        ``"conserving"`` when max_albedo <= 1 + tolerance, tolerance = max(max_error_estimate,
        ENERGY_TOLERANCE), else ``"gains energy"``; excess = max_albedo - 1 (negative: margin).
    checks
        Closed forms at the requested angles where one applies: dicts with ``angle_deg``,
        ``closed_form``, ``quadrature``, ``difference``, ``formula``.
    seconds
        Wall time of the analysis (s).
    dtype
        ``"float64"`` or ``"float32"``: the precision of the quadrature (:func:`analyse_brdf`).
    """

    brdf: str
    params: dict[str, Any]
    angles_deg: tuple[float, ...]
    albedo: tuple[Any, ...]
    albedo_error_estimate: tuple[Any, ...]
    max_albedo: float
    argmax_deg: float
    max_channel: int
    max_error_estimate: float
    hemispherical_albedo: Any
    hemispherical_error_estimate: Any
    reciprocity_error: float
    reciprocity_relative: float
    reciprocity_at: dict[str, float]
    min_value: float
    min_at: dict[str, float]
    verdict: str
    excess: float
    tolerance: float
    seconds: float
    checks: tuple[dict[str, Any], ...] = field(default=())
    dtype: str = "float64"

    def to_dict(self) -> dict[str, Any]:
        """The report as JSON-ready data (the keys of the ``lightlab energy --json`` output).

        Examples
        --------
        >>> from lightlab.physics.brdfs import make_brdf
        >>> d = analyse_brdf(make_brdf("lambert", kd=0.5), [0, 60]).to_dict()
        >>> d["albedo"], d["verdict"], d["excess"]
        ([0.5, 0.5], 'conserving', -0.5)
        """
        return {
            "brdf": self.brdf,
            "params": dict(self.params),
            "angles_deg": list(self.angles_deg),
            "albedo": list(self.albedo),
            "albedo_error_estimate": list(self.albedo_error_estimate),
            "max_albedo": self.max_albedo,
            "argmax_deg": self.argmax_deg,
            "reciprocity_error": self.reciprocity_error,
            "min_value": self.min_value,
            "min_at": dict(self.min_at),
            "verdict": self.verdict,
            "excess": self.excess,
            "seconds": self.seconds,
        } | ({} if self.hemispherical_albedo is None else {"hemispherical_albedo": self.hemispherical_albedo}) \
          | ({} if self.dtype == "float64" else {"dtype": self.dtype})

    def to_text(self) -> str:
        """The same as :meth:`summary`."""
        return self.summary()

    def summary(self) -> str:
        """A human-readable summary (the CLI's output without ``--json``): the verdict, albedo per
        angle with error estimates, hemispherical albedo, reciprocity (absolute and relative),
        the minimum of f and the closed-form checks.

        Examples
        --------
        >>> from lightlab.physics.brdfs import make_brdf
        >>> print(analyse_brdf(make_brdf("lambert", kd=0.5), [0]).summary().splitlines()[0])
        lambert (kd=0.5, ks=0.0): conserving (max albedo 0.5 at 0 deg, 1 - max = 0.5)
        """
        params = ", ".join(f"{k}={v}" for k, v in self.params.items())
        head = f"{self.brdf} ({params})" if params else self.brdf
        if self.dtype != "float64":
            head += f" [{self.dtype}]"
        if self.verdict == "conserving" and self.excess > 0:
            verdict = (f"conserving (max albedo {self.max_albedo:.10g} at {self.argmax_deg:.6g} deg, above 1 by "
                       f"{self.excess:.2g}, within the tolerance {self.tolerance:.1g})")
        elif self.verdict == "conserving":
            verdict = f"conserving (max albedo {self.max_albedo:.10g} at {self.argmax_deg:.6g} deg, 1 - max = {-self.excess:.3g})"
        else:
            verdict = (f"GAINS ENERGY: max albedo {self.max_albedo:.10g} at {self.argmax_deg:.6g} deg "
                       f"(excess {self.excess:.3g} > tolerance {self.tolerance:.1g})")
        lines = [f"{head}: {verdict}", "  theta_i (deg)   albedo                          error estimate"]
        for a, r, e in zip(self.angles_deg, self.albedo, self.albedo_error_estimate):
            rs = f"{r:.12f}" if not isinstance(r, list) else ", ".join(f"{x:.9f}" for x in r)
            es = f"{e:.1e}" if not isinstance(e, list) else ", ".join(f"{x:.1e}" for x in e)
            lines.append(f"  {a:13.6g}   {rs:30s}  {es}")
        h = self.hemispherical_albedo
        if h is None:
            lines.append("  hemispherical albedo: not computed (ask with --hemispherical)")
        else:
            hs = f"{h:.12f}" if not isinstance(h, list) else ", ".join(f"{x:.9f}" for x in h)
            lines.append(f"  hemispherical albedo: {hs}")
        at = self.reciprocity_at
        lines.append(f"  reciprocity: max |f(wi,wo) - f(wo,wi)| = {self.reciprocity_error:.3g} 1/sr "
                     f"(relative {self.reciprocity_relative:.3g}, worst at theta_i {at['theta_i_deg']:g}, "
                     f"theta_o {at['theta_o_deg']:g} deg)")
        m = self.min_at
        sign = "NEGATIVE " if self.min_value < 0 else ""
        lines.append(f"  {sign}min f = {self.min_value:.6g} 1/sr at theta_i {m['theta_i_deg']:g}, phi_i {m['phi_i_deg']:g}, "
                     f"theta_o {m['theta_o_deg']:g}, phi_o {m['phi_o_deg']:g} deg")
        for c in self.checks:
            cf = c["closed_form"]
            cs = f"{cf:.12f}" if not isinstance(cf, list) else ", ".join(f"{x:.9f}" for x in cf)
            lines.append(f"  closed form at {c['angle_deg']:g} deg: {c['formula']} = {cs} (difference {c['difference']:.1e})")
        lines.append(f"  ({self.seconds:.2f} s)")
        return "\n".join(lines)


def parse_angles(text: str) -> list[float]:
    """The CLI's ``--angles 0,30,60,89``: incidence angles in degrees, each in [0, 90].

    Examples
    --------
    >>> parse_angles("0, 30,89.9")
    [0.0, 30.0, 89.9]
    >>> parse_angles("0,95")
    Traceback (most recent call last):
    ...
    lightlab.errors.LightlabError: --angles '0,95': incidence angles must lie in [0, 90] degrees, got 95
    """
    try:
        angles = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise LightlabError(f"--angles {text!r}: expected comma-separated angles in degrees") from None
    if not angles:
        raise LightlabError(f"--angles {text!r}: expected comma-separated angles in degrees")
    try:
        _check_angles(np.asarray(angles), "deg")
    except LightlabError as exc:
        raise LightlabError(f"--angles {text!r}: {exc}") from None
    return angles


def analyse_brdf(brdf: Any, angles_deg: Any = None, dtype: Any = np.float64,
                 hemispherical: bool = True) -> EnergyReport:
    """Energy analysis of a BRDF: albedo per angle, maximum over incidence, hemispherical albedo,
    reciprocity, positivity, closed-form checks and the verdict.

    The requested curve and the maximum's sweep are one quadrature pass over their union; the
    verdict needs only the maximum, so the hemispherical albedo (about as much work again) is
    computed only when ``hemispherical`` (``lightlab energy --hemispherical``; the report's energy
    table shows it).

    Parameters
    ----------
    brdf
        A built-in BRDF, a :class:`lightlab.physics.brdfs.user.UserBRDF`, a spec string for
        :func:`lightlab.physics.brdfs.user.load_brdf`, or any object with ``eval(wi, wo)``.
    angles_deg
        Incidences to report (degrees, in [0, 90]); default :data:`DEFAULT_ANGLES_DEG`. The
        maximum is always searched over the dense default sweep as well.
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of every quadrature, reciprocity
        and positivity evaluation (``lightlab energy --dtype float32``); anything else a ValueError.

    Raises
    ------
    LightlabError
        An angle outside [0, 90] degrees; a user BRDF that fails (see :mod:`lightlab.physics.brdfs.user`).

    Examples
    --------
    >>> from lightlab.physics.brdfs import make_brdf
    >>> r = analyse_brdf(make_brdf("normalized-blinn-phong", exponent=8.0), [0, 30])
    >>> r.verdict, round(r.excess, 6), r.argmax_deg
    ('gains energy', 0.075, 0.0)
    """
    t0 = time.perf_counter()
    dt = float_dtype(dtype)
    b = _as_analysable(brdf)
    angles = np.asarray(DEFAULT_ANGLES_DEG if angles_deg is None else angles_deg, dtype=float).ravel()
    _check_angles(angles, "deg")
    grey = _is_achromatic(b)
    # one quadrature pass for the requested curve and the maximum's sweep (their union)
    nodes = np.union1d(sweep_angles(angles), angles)
    rho_all, err_all = _rgb_albedo(b, np.radians(nodes), dt)
    at = np.searchsorted(nodes, angles)
    rho, err = rho_all[at], err_all[at]
    mx = albedo_maximum(b, dtype=dt, sweep=(nodes, rho_all, err_all))
    h, h_err = hemispherical_albedo(b, dt) if hemispherical else (None, None)
    values = _pair_values(b, dt)
    rec = reciprocity(b, values)
    pos = positivity(b, values)
    tolerance = max(mx.error_estimate, ENERGY_TOLERANCE)
    verdict = "conserving" if mx.value <= 1.0 + tolerance else "gains energy"
    checks = []
    for a, r in zip(angles.tolist(), rho):
        cf = closed_form_albedo(b, math.radians(a))
        if cf is not None:
            checks.append({"angle_deg": a, "closed_form": _number_or_rgb(cf[0], grey), "quadrature": _number_or_rgb(r, grey),
                           "difference": float(np.max(np.abs(r - cf[0]))), "formula": cf[1]})
    name = getattr(b, "name", type(b).__name__)
    params = dict(getattr(b, "params", {}))
    return EnergyReport(
        brdf=str(name),
        params=params,
        angles_deg=tuple(float(a) for a in angles),
        albedo=tuple(_number_or_rgb(r, grey) for r in rho),
        albedo_error_estimate=tuple(_number_or_rgb(e, grey) for e in err),
        max_albedo=mx.value,
        argmax_deg=mx.theta_deg,
        max_channel=mx.channel,
        max_error_estimate=mx.error_estimate,
        hemispherical_albedo=None if h is None else _number_or_rgb(h, grey),
        hemispherical_error_estimate=None if h_err is None else _number_or_rgb(h_err, grey),
        reciprocity_error=rec.absolute,
        reciprocity_relative=rec.relative,
        reciprocity_at=rec.at,
        min_value=pos.min_value,
        min_at=pos.at,
        verdict=verdict,
        excess=mx.value - 1.0,
        tolerance=tolerance,
        seconds=time.perf_counter() - t0,
        checks=tuple(checks),
        dtype=dt.name,
    )
