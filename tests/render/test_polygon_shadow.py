"""A rectangle lamp shadowed by rectangles (:mod:`lightlab.render.polygon_shadow` and the renderer's use
of it in ``Renderer._area``), against references written here and nowhere else.

The reference, :func:`reference`, integrates E / Le = int cos_r cos_e / r^2 dA over the lamp with
exact visibility, independently of the module (which clips 3-D polygons by half-spaces and sums
Lambert's contour formula by inclusion-exclusion):

- visibility: a lamp point y = C + a u + b v is hidden by a rectangle Q when the segment p -> y meets
  Q's plane at t* = N / D in (0, 1] (N = (c - p).m, D = (y - p).m) and the meeting point lies within
  Q's half-sizes. Multiplied through by |D| > 0, each of these five conditions is linear in (a, b):
  the hidden part of each line a = const is an interval, found in closed form;
- integration: along b, Gauss-Legendre over each visible sub-interval (the integrand is analytic
  there); along a, Gauss-Legendre over the pieces between the a-coordinates where any two of the
  boundary lines (occluder conditions, lamp edges b = +-h, the receiver's horizon) cross, so the line
  integral F(a) is analytic on every piece and both rules converge exponentially. Its error is
  estimated by doubling the orders and panels (:func:`reference_error`): ~1e-16 of E.

The reference's visibility conditions are checked against a plain pointwise brute force (a midpoint
grid over the lamp, each node's segment tested against each rectangle, :func:`midpoint_grid`).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from conftest import scene_toml
from lambert_reference import lambert_polygon  # tests/lambert_reference.py: Lambert's contour formula
from lightlab.render.polygon_shadow import MAX_OCCLUDERS, shadowed_polygon_irradiance
from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene


# --------------------------------------------------------------------------------------------------
# independent geometry and references


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


class Rect:
    """A rectangle as the scene format states it: centre, unit normal m (front), tangent u (made
    orthogonal to m), v = m x u, size [along u, along v]."""

    def __init__(self, center, normal, tangent, size):
        self.c = np.asarray(center, float)
        self.m = unit(normal)
        t = np.asarray(tangent, float)
        self.u = unit(t - (t @ self.m) * self.m)
        self.v = np.cross(self.m, self.u)
        self.hu, self.hv = size[0] / 2.0, size[1] / 2.0

    def corners(self) -> np.ndarray:
        """Counter-clockwise seen from the front (m towards the viewer)."""
        c, u, v, a, b = self.c, self.u, self.v, self.hu, self.hv
        return np.array([c - a * u - b * v, c + a * u - b * v, c + a * u + b * v, c - a * u + b * v])

    def moved(self, d) -> "Rect":
        r = Rect(self.c + np.asarray(d, float), self.m, self.u, [2 * self.hu, 2 * self.hv])
        return r


def segment_hits(p, Y, Q: Rect) -> np.ndarray:
    """(K,) pointwise: does the segment p -> Y[k] meet the rectangle Q? (its plane at t in [0, 1],
    the meeting point within the half-sizes)."""
    d = Y - p
    N = float((Q.c - p) @ Q.m)
    D = d @ Q.m
    with np.errstate(divide="ignore", invalid="ignore"):
        t = N / D
        x = p + t[:, None] * d - Q.c
        return (D != 0) & (t >= 0) & (t <= 1) & (np.abs(x @ Q.u) <= Q.hu) & (np.abs(x @ Q.v) <= Q.hv)


def sphere_hits(p, Y, q, R) -> np.ndarray:
    """(K,) pointwise: does the segment p -> Y[k] come within R of q?"""
    d = Y - p
    t = np.clip(((np.asarray(q) - p) @ d.T) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    x = p + t[:, None] * d - q
    return np.einsum("ij,ij->i", x, x) <= R * R


def occluder_rows(p, lamp: Rect, Q: Rect):
    """Rows (c0, c1, c2): y = C + a u + b v is hidden by Q iff c0 + c1 a + c2 b >= 0 for every row;
    None when p lies in Q's plane."""
    N = float((Q.c - p) @ Q.m)
    if N == 0.0:
        return None
    s = math.copysign(1.0, N)

    def lin(w):  # (y - p) . w = k0 + k1 a + k2 b
        return np.array([(lamp.c - p) @ w, lamp.u @ w, lamp.v @ w])

    D = lin(Q.m)
    rows = [s * D - np.array([abs(N), 0.0, 0.0])]  # s D >= |N|: the segment reaches Q's plane, t* in (0, 1]
    for axis, h in ((Q.u, Q.hu), (Q.v, Q.hv)):
        # (hit - c).axis times s D > 0: s [(p - c).axis D + N (y - p).axis], within +-h s D
        g = s * (float((p - Q.c) @ axis) * D + N * lin(axis))
        rows.append(h * s * D - g)
        rows.append(h * s * D + g)
    return np.array(rows)


def _gauss(order: int, panels: int):
    x, w = np.polynomial.legendre.leggauss(order)
    t = ((np.arange(panels)[:, None] + (x[None, :] + 1) / 2) / panels).ravel()  # nodes in (0, 1)
    return t, np.tile(w / 2, panels) / panels


def _line_integrals(lamp, p, n, occ_rows, base, a, order, panels) -> np.ndarray:
    """F(a) = int over the visible b of cos_r cos_e / r^2 db, for each a."""
    K = a.size

    def interval(rows):
        lo, hi, empty = np.full(K, -np.inf), np.full(K, np.inf), np.zeros(K, bool)
        for c0, c1, c2 in rows:
            al = c0 + c1 * a
            if c2 > 0:
                lo = np.maximum(lo, -al / c2)
            elif c2 < 0:
                hi = np.minimum(hi, -al / c2)
            else:
                empty |= al < 0
        return np.where(empty, np.inf, lo), np.where(empty, -np.inf, hi)

    lo, hi = interval(base)
    hidden = [interval(r) for r in occ_rows]
    rows, pieces = [], []
    for k in range(K):
        L, H = lo[k], hi[k]
        if not L < H:
            continue
        cur = L
        for s0, s1 in sorted((max(l[k], L), min(h[k], H)) for l, h in hidden if min(h[k], H) > max(l[k], L)):
            if s0 > cur:
                rows.append(k)
                pieces.append((cur, s0))
            cur = max(cur, s1)
        if H > cur:
            rows.append(k)
            pieces.append((cur, H))
    F = np.zeros(K)
    if not rows:
        return F
    rows, pieces = np.asarray(rows), np.asarray(pieces)
    t, w = _gauss(order, panels)
    b = pieces[:, :1] + (pieces[:, 1:] - pieces[:, :1]) * t
    R = (lamp.c - p) + a[rows][:, None, None] * lamp.u + b[..., None] * lamp.v
    r2 = np.einsum("ijk,ijk->ij", R, R)
    f = (R @ n) * (-(R @ lamp.m)) / r2**2
    np.add.at(F, rows, (f * w).sum(axis=1) * (pieces[:, 1] - pieces[:, 0]))
    return F


def reference(lamp: Rect, p, n, occluders, order: int = 16, panels: int = 2) -> float:
    """E / Le (sr) at p (receiver normal n) from the lamp's front, the rectangles ``occluders`` hiding
    part of it, the receiver's horizon cutting it (module docstring)."""
    p = np.asarray(p, float)
    n = unit(n)
    if (p - lamp.c) @ lamp.m <= 0:
        return 0.0
    base = np.array([[lamp.hv, 0.0, 1.0], [lamp.hv, 0.0, -1.0],  # |b| <= h_v
                     [n @ (lamp.c - p), n @ lamp.u, n @ lamp.v]])  # above the horizon: n.(y - p) >= 0
    occ_rows = [r for r in (occluder_rows(p, lamp, Q) for Q in occluders) if r is not None]
    every = np.vstack([base] + occ_rows)
    cuts = {-lamp.hu, lamp.hu}
    for (a0, a1, a2), (b0, b1, b2) in itertools.combinations(every, 2):
        det = a1 * b2 - b1 * a2
        if det != 0:
            cuts.add(float((b0 * a2 - a0 * b2) / det))
    for c0, c1, c2 in every:  # a line a = const (F jumps there)
        if c2 == 0 and c1 != 0:
            cuts.add(float(-c0 / c1))
    cuts = np.array(sorted(c for c in cuts if -lamp.hu <= c <= lamp.hu))
    lo, hi = cuts[:-1], cuts[1:]
    keep = hi > lo
    lo, hi = lo[keep], hi[keep]
    t, w = _gauss(order, panels)
    a = lo[:, None] + (hi - lo)[:, None] * t
    F = _line_integrals(lamp, p, n, occ_rows, base, a.ravel(), order, panels).reshape(a.shape)
    return float(((F * w).sum(axis=1) * (hi - lo)).sum())


def reference_error(lamp, p, n, occluders) -> float:
    """The reference's error estimate: its change when both rules' orders and panels are raised."""
    return abs(reference(lamp, p, n, occluders) - reference(lamp, p, n, occluders, order=24, panels=4))


def midpoint_grid(lamp: Rect, p, n, rects, spheres=(), N: int = 1000) -> float:
    """E / Le by the N x N midpoint rule over the lamp, each node's visibility by the pointwise
    segment tests (rectangles and spheres (centre, radius)), horizon and lamp side by max(cos, 0)."""
    p = np.asarray(p, float)
    n = unit(n)
    g = (np.arange(N) + 0.5) / N * 2 - 1
    total = 0.0
    for i0 in range(0, N, 250):
        A, B = np.meshgrid(g[i0:i0 + 250] * lamp.hu, g * lamp.hv, indexing="ij")
        Y = lamp.c + A.ravel()[:, None] * lamp.u + B.ravel()[:, None] * lamp.v
        R = Y - p
        r2 = np.einsum("ij,ij->i", R, R)
        f = np.maximum(R @ n, 0) * np.maximum(-(R @ lamp.m), 0) / r2**2
        vis = np.ones(len(Y), bool)
        for Q in rects:
            vis &= ~segment_hits(p, Y, Q)
        for q, rad in spheres:
            vis &= ~sphere_hits(p, Y, np.asarray(q, float), rad)
        total += float(f[vis].sum())
    return total * (2 * lamp.hu / N) * (2 * lamp.hv / N)


def module(lamp: Rect, p, n, occluders) -> float:
    return shadowed_polygon_irradiance(lamp.corners(), p, n, [Q.corners() for Q in occluders])


# --------------------------------------------------------------------------------------------------
# the cases: a 2 m square lamp 2 m up, facing down, and a receiver below it

LAMP = Rect([0.0, 0.0, 2.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [2.0, 2.0])
P, N_UP = np.array([0.1, -0.2, 0.0]), np.array([0.0, 0.0, 1.0])
PLATE_A = Rect([0.3, 0.2, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.8, 0.6])
PLATE_B = Rect([0.0, 0.35, 1.3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.9, 0.5])  # its shadow overlaps A's
CARD_C = Rect([-0.2, 0.1, 0.8], [0.0, 0.1, 1.0], [1.0, 0.3, 0.0], [0.5, 0.7])
TILTED = Rect([0.2, 0.1, 1.1], [0.3, -0.4, 1.0], [1.0, 1.0, 0.1], [0.9, 0.5])
# vertical plates: z in [-0.5, 1.5] (through the receiver's plane z = 0), z in [1, 3] (through the lamp's, z = 2)
STRADDLE_RECEIVER = Rect([0.5, 0.0, 0.5], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 2.0])
STRADDLE_LAMP = Rect([0.5, 0.0, 2.0], [1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [1.0, 2.0])
TILTED_LAMP = Rect([0.2, -0.1, 2.1], [0.2, 0.1, -1.0], [1.0, 0.5, 0.0], [1.6, 1.1])

CASES = {
    # name: (lamp, p, n, occluders)
    "one-partly": (LAMP, P, N_UP, [PLATE_A]),
    "two-overlapping": (LAMP, P, N_UP, [PLATE_A, PLATE_B]),
    "three-overlapping": (LAMP, P, N_UP, [PLATE_A, PLATE_B, CARD_C]),
    "straddles-receiver-plane": (LAMP, P, N_UP, [STRADDLE_RECEIVER]),
    "straddles-lamp-plane": (LAMP, P, N_UP, [STRADDLE_LAMP]),
    "tilted": (LAMP, P, N_UP, [TILTED]),
    "tilted-and-plate": (LAMP, P, N_UP, [TILTED, PLATE_B]),
    "tilted-lamp-tilted-receiver": (TILTED_LAMP, [0.3, 0.2, 0.1], [0.1, -0.2, 1.0], [TILTED, PLATE_B]),
    # the receiver's horizon x + 0.2 z = 0 crosses the lamp at x = -0.4; the plate's shadow spans it
    "horizon-and-shadow": (LAMP, [0.0, 0.0, 0.0], [1.0, 0.0, 0.2],
                           [Rect([-0.15, 0.1, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.5, 0.6])]),
}

# module vs reference: the reference's error is ~1e-16 of E (reference_error, asserted below 1e-15 of
# E0); the module's rounding is ~1e-16 (distance / size) per Lambert term (irradiance_polygon's note),
# a few terms: 1e-13 of the unshadowed value leaves two orders of margin, and the planted faults
# below move the result by >= 1e-3 of it. The 1e-16 absolute term covers the grazing receivers of
# the random cases, whose unshadowed value is small beside the terms' own size (~0.5 sr).
REL = 1e-13
ABS = 1e-16


def _tol(E0: float) -> float:
    return REL * E0 + ABS


# --------------------------------------------------------------------------------------------------
# the reference itself


def test_reference_reproduces_lamberts_formula_unshadowed():
    # no occluder, lamp wholly above the horizon: the quadrature against Lambert's closed form, both
    # written here. A 1 m half-side square 1 m up (lambert_polygon's own check: 4 arctan(1/sqrt 2) / sqrt 2)
    sq = Rect([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [2.0, 2.0])
    exact = 4 * math.atan(1 / math.sqrt(2)) / math.sqrt(2)
    assert lambert_polygon([0, 0, 0], N_UP, sq.corners()) == pytest.approx(exact, rel=1e-15)
    # reference's Gauss rules on analytic integrands: agreement to rounding (1e-14 relative)
    for lamp, p, n in [(sq, [0, 0, 0], N_UP), (LAMP, P, N_UP), (TILTED_LAMP, [0.3, 0.2, 0.1], [0.1, -0.2, 1.0])]:
        assert reference(lamp, p, n, []) == pytest.approx(lambert_polygon(p, n, lamp.corners()), rel=1e-14)


@pytest.mark.parametrize("name", list(CASES))
def test_reference_is_converged(name):
    # "halving": the same integral with Gauss orders 16 -> 24 and twice the panels in each direction;
    # the change, the reference's error estimate, is below 1e-15 of the unshadowed value (measured ~1e-16)
    lamp, p, n, occ = CASES[name]
    E0 = reference(lamp, p, n, [])
    assert reference_error(lamp, p, n, occ) < 1e-15 * E0


@pytest.mark.parametrize("name", list(CASES))
def test_reference_visibility_is_the_segment_test(name):
    # the reference's visibility (five linear conditions per occluder in the lamp's (a, b)) against the
    # pointwise segment-rectangle test at 100,000 random lamp points: the same verdict at every point
    # (exact: a point within rounding of a shadow edge has probability ~1e-11 here)
    lamp, p, n, occ = CASES[name]
    p = np.asarray(p, float)
    rng = np.random.default_rng(7)
    a = rng.uniform(-lamp.hu, lamp.hu, 100_000)
    b = rng.uniform(-lamp.hv, lamp.hv, 100_000)
    Y = lamp.c + a[:, None] * lamp.u + b[:, None] * lamp.v
    for Q in occ:
        rows = occluder_rows(p, lamp, Q)
        by_rows = np.all(rows[:, :1] + rows[:, 1:2] * a + rows[:, 2:] * b >= 0, axis=0)
        by_segment = segment_hits(p, Y, Q)
        assert 0.01 < by_segment.mean() < 0.99  # the occluder hides part of the lamp (a real test)
        assert np.array_equal(by_rows, by_segment)


@pytest.mark.parametrize("name", ["two-overlapping", "straddles-receiver-plane", "tilted-and-plate"])
def test_reference_agrees_with_pointwise_brute_force(name):
    # the whole reference against a 1000^2 midpoint grid whose nodes' visibility is the segment test.
    # The grid errs by O(h) where shadow edges cut its cells (each such cell off by up to half its area,
    # measured 7e-5 to 2.4e-4 E0 here); its error estimated by halving (|g_1000 - g_500|, measured up to
    # 7e-4 E0) must stay below 1e-3 E0, and the grid must agree with the reference within 1e-3 E0
    # (a wrong bound in a visibility condition moves a strip of the lamp, >= 1e-2 E0).
    lamp, p, n, occ = CASES[name]
    E0 = reference(lamp, p, n, [])
    g500 = midpoint_grid(lamp, p, n, occ, N=500)
    g1000 = midpoint_grid(lamp, p, n, occ, N=1000)
    assert abs(g1000 - g500) < 1e-3 * E0
    assert abs(g1000 - reference(lamp, p, n, occ)) < 1e-3 * E0


# --------------------------------------------------------------------------------------------------
# shadowed_polygon_irradiance against the reference


@pytest.mark.parametrize("name", list(CASES))
def test_matches_reference(name):
    lamp, p, n, occ = CASES[name]
    E0 = reference(lamp, p, n, [])
    ref = reference(lamp, p, n, occ)
    assert 0.05 * E0 < ref < 0.95 * E0  # each case hides a real part of the lamp, not all of it
    assert abs(module(lamp, p, n, occ) - ref) <= _tol(E0)


def test_cases_are_what_they_claim():
    # the straddling plates really cross the planes, the horizon really cuts the lamp and the plate's
    # shadow, and the overlapping plates' shadows really overlap (each alone hides more than their union
    # minus the other): guards the cases above against edits that make them trivial
    z = STRADDLE_RECEIVER.corners()[:, 2]
    assert z.min() < 0 < z.max()
    z = STRADDLE_LAMP.corners()[:, 2]
    assert z.min() < 2 < z.max()
    lamp, p, n, occ = CASES["horizon-and-shadow"]
    side = (lamp.corners() - p) @ unit(n)
    assert side.min() < 0 < side.max()
    assert reference(lamp, p, n, occ) < reference(lamp, p, n, []) - 0.05 * reference(lamp, p, n, [])
    E0 = reference(LAMP, P, N_UP, [])
    hid_a = E0 - reference(LAMP, P, N_UP, [PLATE_A])
    hid_b = E0 - reference(LAMP, P, N_UP, [PLATE_B])
    hid_ab = E0 - reference(LAMP, P, N_UP, [PLATE_A, PLATE_B])
    assert hid_a + hid_b - hid_ab > 0.02 * E0  # the overlap inclusion-exclusion must not count twice


@pytest.mark.parametrize("seed", range(4))
def test_matches_reference_random(seed):
    # 1 to 4 tilted rectangles of random size and pose between a random receiver (some tilted, some
    # grazing, some below the plates' range) and a tilted lamp; tolerance as above
    rng = np.random.default_rng(seed)
    checked = 0
    for _ in range(12):
        occ = [Rect(rng.uniform([-0.6, -0.6, 0.4], [0.6, 0.6, 1.7]), rng.normal(size=3), rng.normal(size=3),
                    rng.uniform(0.2, 1.2, 2)) for _ in range(rng.integers(1, 5))]
        p = rng.uniform([-1.5, -1.5, -0.2], [1.5, 1.5, 0.3])
        n = unit(rng.normal(size=3) + [0.0, 0.0, 1.5])
        lamp = TILTED_LAMP if rng.random() < 0.5 else LAMP
        E0 = reference(lamp, p, n, [])
        if E0 == 0:
            continue
        checked += 1
        assert abs(module(lamp, p, n, occ) - reference(lamp, p, n, occ)) <= _tol(E0), (seed, p, n)
    assert checked >= 8


FULL_COVER = {
    "big-plate": Rect([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [10.0, 10.0]),
    "big-tilted-plate": Rect([0.2, -0.1, 1.2], [0.4, 0.3, 1.0], [1.0, -0.7, 0.0], [6.0, 5.0]),
    # its shadow is exactly the lamp (similar triangles from p = 0: half the lamp's size at half its height)
    "exact-cover": Rect([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 1.0]),
}


@pytest.mark.parametrize("name", list(FULL_COVER))
def test_fully_hidden(name):
    p = np.zeros(3)
    E0 = lambert_polygon(p, N_UP, LAMP.corners())
    assert abs(reference(LAMP, p, N_UP, [FULL_COVER[name]])) < 1e-14 * E0  # the reference agrees it hides it all
    # E(P) - E(P) up to the clipped copies' rounding: 1e-14 of the unshadowed value
    assert abs(module(LAMP, p, N_UP, [FULL_COVER[name]])) < 1e-14 * E0


HIDES_NOTHING = {
    "beside-the-cone": Rect([2.5, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 1.0]),
    "beyond-the-lamp": Rect([0.0, 0.0, 3.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [5.0, 5.0]),
    "behind-the-receiver": Rect([0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [5.0, 5.0]),
    # in the plane x = 0.1 + z through p, edge-on to it
    "edge-on": Rect([0.6, -0.2, 0.5], [1.0, 0.0, -1.0], [0.0, 1.0, 0.0], [0.8, 0.6]),
    # shadow x in [1, 3] at the lamp (p = (0.1, ...), plate at z = 1): shares the lamp's edge x = 1
    "touches-an-edge": Rect([1.05, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 1.0]),
}


@pytest.mark.parametrize("name", list(HIDES_NOTHING))
def test_hides_nothing(name):
    occ = [HIDES_NOTHING[name]]
    E0 = lambert_polygon(P, N_UP, LAMP.corners())
    assert abs(reference(LAMP, P, N_UP, occ) - E0) < 1e-14 * E0  # the reference sees the whole lamp
    # the unshadowed value by Lambert's formula written here, to 1e-14 relative (both are the same
    # closed form: rounding ~1e-16 per term)
    assert abs(module(LAMP, P, N_UP, occ) - E0) < 1e-14 * E0


# --------------------------------------------------------------------------------------------------
# exact closed forms


SQUARE = Rect([0.0, 0.0, 2.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [2.0, 2.0])
HALF_COVERS = {
    # p = 0; the lamp's mirror x -> -x maps the lamp, the receiver (n has no x) and the plate's shadow
    # edge x = 0 onto themselves, so E = E0 / 2 exactly. Each plate covers the whole cone over x > 0.
    "plate-at-1m": (Rect([0.5, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 2.0]), [0.0, 0.3, 1.0]),
    # a plate tilted about its inner edge (the line x = 0, z = 1): hit points of rays to x in (0, 1]
    # lie at s = x / (2 + 0.3 x) <= 0.44 along it, |y| <= 0.5
    "tilted-plate": (Rect(np.array([0.3, 0.0, -0.09]) / math.hypot(1, 0.3) + [0, 0, 1.0], [0.3, 0.0, 1.0],
                          [1.0, 0.0, -0.3], [0.6, 1.2]), [0.0, 0.3, 1.0]),
    # the mirror (x, y) -> (y, x): the shadow edge x = y runs through two lamp corners (clipping there
    # makes repeated vertices); n = (0.2, 0.2, 1) is mirrored onto itself
    "diagonal": (Rect([0.5, -0.5, 1.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [3.0, math.sqrt(2)]), [0.2, 0.2, 1.0]),
}


@pytest.mark.parametrize("name", list(HALF_COVERS))
def test_half_covered_by_symmetry(name):
    plate, n = HALF_COVERS[name]
    p = np.zeros(3)
    E0 = lambert_polygon(p, n, SQUARE.corners())
    # the reference, which knows nothing of the symmetry, agrees (to its 1e-15)
    assert abs(reference(SQUARE, p, n, [plate]) - E0 / 2) < 1e-14 * E0
    # 1e-13: the module's rounding (a few Lambert terms, ~1e-16 each) with margin
    assert abs(module(SQUARE, p, n, [plate]) - E0 / 2) < 1e-13 * E0


def _full_width(y0: float, z: float, upward: bool) -> Rect:
    """A plate at height z over x in [-3, 3] covering y >= y0 (upward) or y <= y0, out to |y| = 5."""
    far = 5.0 if upward else -5.0
    return Rect([0.0, (y0 + far) / 2, z], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [6.0, abs(far - y0)])


def _shadow_line(p, y0: float, z: float) -> float:
    """Where the plate edge y = y0 at height z casts its shadow on the lamp plane z = 2, seen from p
    (p_z = 0): similar triangles, y_hit = p_y + (y - p_y) z / 2."""
    return p[1] + (y0 - p[1]) * 2.0 / z


def _band(lo: float, hi: float) -> np.ndarray:
    """The lamp's part y in [lo, hi], counter-clockwise from below as the lamp's own corners."""
    return Rect([0.0, (lo + hi) / 2, 2.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [2.0, hi - lo]).corners()


FULL_WIDTH = {
    # name: plates as (y0, height, covers y >= y0)
    "one-plate": [(0.15, 1.2, True)],
    "two-overlapping-plates": [(0.15, 1.2, True), (0.05, 0.7, True)],  # shadows y >= 0.383 and y >= 0.543
    "strip-between-plates": [(0.15, 1.2, True), (-0.5, 1.4, False)],
}


@pytest.mark.parametrize("name", list(FULL_WIDTH))
def test_full_width_plates_leave_a_rectangle(name):
    # p and the tilted receiver normal see the whole lamp above their horizon; the plates span x beyond
    # every ray's hit point (|x_hit| <= 0.55), so the visible part is the band between the shadow lines
    p, n = np.array([0.1, -0.2, 0.0]), np.array([0.1, 0.2, 1.0])
    plates = FULL_WIDTH[name]
    lo, hi = -1.0, 1.0
    for y0, z, up in plates:
        s = _shadow_line(p, y0, z)
        assert -1.0 < s < 1.0
        hi, lo = (min(hi, s), lo) if up else (hi, max(lo, s))
    exact = lambert_polygon(p, n, _band(lo, hi))
    occ = [_full_width(*pl) for pl in plates]
    # the reference agrees to its 1e-15; the module to 1e-12 (its rounding ~1e-16 per term, a few terms)
    assert abs(reference(SQUARE, p, n, occ) - exact) < 1e-14 * exact
    assert abs(module(SQUARE, p, n, occ) - exact) < 1e-12 * exact
    if name == "two-overlapping-plates":  # the overlap is real: counting it twice would be 28 % off
        naive = lambert_polygon(p, n, SQUARE.corners()) - sum(
            lambert_polygon(p, n, SQUARE.corners()) - lambert_polygon(p, n, _band(-1.0, _shadow_line(p, y0, z)))
            for y0, z, _ in plates)
        assert abs(naive - exact) > 0.1 * exact


# --------------------------------------------------------------------------------------------------
# planted faults: the comparisons above would catch these


def test_planted_faults_are_detected():
    lamp, p, n, occ = CASES["two-overlapping"]
    E0 = reference(lamp, p, n, [])
    ref = reference(lamp, p, n, occ)
    tol = _tol(E0)
    # one of the two overlapping plates forgotten
    assert abs(module(lamp, p, n, [occ[0]]) - ref) > 1e6 * tol
    assert abs(module(lamp, p, n, [occ[1]]) - ref) > 1e6 * tol
    # an occluder shifted by 1 cm (in x, then in z)
    assert abs(module(lamp, p, n, [occ[0].moved([0.01, 0, 0]), occ[1]]) - ref) > 1e6 * tol
    assert abs(module(lamp, p, n, [occ[0], occ[1].moved([0, 0, 0.01])]) - ref) > 1e6 * tol
    # inclusion-exclusion without the pair term (the overlap hidden twice)
    naive = E0 - sum(E0 - module(lamp, p, n, [Q]) for Q in occ)
    assert abs(naive - ref) > 1e6 * tol
    # a tilted occluder's tilt dropped
    lamp, p, n, occ = CASES["tilted"]
    flat = Rect(TILTED.c, [0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [2 * TILTED.hu, 2 * TILTED.hv])
    assert abs(module(lamp, p, n, [flat]) - reference(lamp, p, n, occ)) > 1e6 * _tol(E0)
    # the receiver's horizon ignored (the lamp's whole shadowed part, by the reference with n = z)
    lamp, p, n, occ = CASES["horizon-and-shadow"]
    E0 = reference(lamp, p, n, [])
    assert abs(module(lamp, p, n, occ) - reference(lamp, p, N_UP, occ)) > 1e6 * _tol(E0)


# --------------------------------------------------------------------------------------------------
# the renderer


LAMP_SPEC = {"center": [0.1, -0.1, 2.0], "normal": [0.0, 0.0, -1.0], "tangent": [1.0, 0.0, 0.0], "size": [1.2, 0.8]}
LE = np.array([2.0, 3.0, 5.0])
KD = 0.5
CARDS = [
    {"name": "card1", "type": "rectangle", "center": [0.2, 0.0, 1.0], "normal": [0.0, 0.0, 1.0],
     "tangent": [1.0, 0.0, 0.0], "size": [0.5, 0.4]},
    {"name": "card2", "type": "rectangle", "center": [0.0, 0.15, 1.2], "normal": [0.3, -0.2, 1.0],
     "tangent": [1.0, 1.0, 0.0], "size": [0.45, 0.3]},
]
BALL = {"name": "ball", "type": "sphere", "center": [-0.5, 0.3, 0.8], "radius": 0.2}
FLOOR_PROBES = [(0.2, 0.0, 0.0), (0.5, 0.2, 0.0), (-0.3, 0.3, 0.0), (0.0, -0.4, 0.0)]


def _scene(tmp_path, extra, probes, samples=2, name="polygon_shadow"):
    # samples = 2: the fixed Gauss rule with shadow rays would be far off in a penumbra, so agreement to
    # 1e-12 shows the exact path was taken; the exact path does not use it
    doc = {"name": name, "checks": [],
           "shapes": [{"name": "floor", "type": "rectangle", "center": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                       "size": [6.0, 6.0], "bsdf": {"type": "lambert", "kd": KD}},
                      dict(LAMP_SPEC, name="lamp", type="rectangle", bsdf={"type": "lambert", "kd": 0.0})]
                     + [dict(s, bsdf={"type": "lambert", "kd": 0.5}) for s in extra],
           "lights": [{"type": "area", "shape": "lamp", "radiance": LE.tolist(), "samples": samples}],
           "probes": [{"name": f"P{i}", "shape": "floor", "position": [float(c) for c in q], "view": [0.0, 0.0, 1.0]}
                      for i, q in enumerate(probes)]}
    path = tmp_path / f"{name}.toml"
    path.write_text(scene_toml(doc))
    return load_scene(path)


def _lamp() -> Rect:
    return Rect(LAMP_SPEC["center"], LAMP_SPEC["normal"], LAMP_SPEC["tangent"], LAMP_SPEC["size"])


def _rects(specs) -> list[Rect]:
    return [Rect(s["center"], s["normal"], s["tangent"], s["size"]) for s in specs]


def test_renderer_probes_are_exact(tmp_path):
    scene = _scene(tmp_path, CARDS, FLOOR_PROBES)
    r = Renderer(scene)
    results = r.probes()
    lamp, occ = _lamp(), _rects(CARDS)
    for pr, q in zip(results, FLOOR_PROBES):
        E0 = reference(lamp, q, N_UP, [])
        ref = reference(lamp, q, N_UP, occ)
        assert 0.05 * E0 < ref < 0.95 * E0  # every probe in a penumbra
        # E = Le * (E / Le): the reference's 1e-15 and the module's rounding, as above, per channel
        np.testing.assert_allclose(pr.E, LE * ref, rtol=0, atol=float(np.max(LE)) * _tol(E0))
        # the Lambertian floor's radiance from the same light, kd / pi E
        np.testing.assert_allclose(pr.L, KD / math.pi * pr.E, rtol=1e-13)
    counts = r.emitter_points
    assert counts["fixed"] == 0
    assert counts["exact"] >= len(FLOOR_PROBES)  # each probe's E (and its L) by the exact path


@pytest.mark.parametrize("fault", ["card2-ignored", "card1-1cm-off"])
def test_renderer_planted_fault_is_detected(tmp_path, fault):
    # the test above would fail against a wrong reference: with card2 left out, or card1 1 cm off in x,
    # the worst probe differs by > 1e6 of its tolerance
    scene = _scene(tmp_path, CARDS, FLOOR_PROBES)
    results = Renderer(scene).probes()
    lamp, occ = _lamp(), _rects(CARDS)
    wrong = occ[:1] if fault == "card2-ignored" else [occ[0].moved([0.01, 0.0, 0.0]), occ[1]]
    worst = 0.0
    for pr, q in zip(results, FLOOR_PROBES):
        E0 = reference(lamp, q, N_UP, [])
        miss = float(np.max(np.abs(pr.E - LE * reference(lamp, q, N_UP, wrong))))
        worst = max(worst, miss / (float(np.max(LE)) * _tol(E0)))
    assert worst > 1e6


def test_renderer_falls_back_where_a_sphere_may_shadow(tmp_path):
    # P0 lies in the ball's penumbra (the ball hides ~70 % of the lamp from it, card1 ~2 %); P1 only
    # the cards may shadow
    probes = [(-0.7, 0.6, 0.0), (0.5, 0.0, 0.0)]
    scene = _scene(tmp_path, CARDS[:1] + [BALL], probes, samples=32, name="with_ball")
    r = Renderer(scene)
    results = r.probes()
    counts = r.emitter_points
    assert counts["fixed"] > 0  # the ball's penumbra: the fixed rule with shadow rays
    assert counts["exact"] > 0  # the point only rectangles may shadow stays exact
    lamp, occ = _lamp(), _rects(CARDS[:1])
    q = np.asarray(probes[0])
    E0 = reference(lamp, q, N_UP, [])
    ball = [(BALL["center"], BALL["radius"])]
    g1000 = midpoint_grid(lamp, q, N_UP, occ, ball, N=1000)
    g500 = midpoint_grid(lamp, q, N_UP, occ, ball, N=500)
    # the grid's error, estimated by halving, ~3e-4 E0 (asserted < 2e-3 E0). The fixed 32 x 32 Gauss
    # rule converges slowly across the ball's soft shadow edge (measured 1e-3 to 1e-2 E0 for 24 to 40
    # nodes per axis at points near this one): 2e-2 E0, against the ball's ~0.73 E0, which a renderer
    # that ignored the ball (the cards' exact path alone) would miss
    assert abs(g1000 - g500) < 2e-3 * E0
    assert g1000 < 0.5 * E0
    np.testing.assert_allclose(results[0].E, LE * g1000, rtol=0, atol=float(np.max(LE)) * 2e-2 * E0)
    assert np.all(np.abs(results[0].E - LE * reference(lamp, q, N_UP, occ)) > LE * 0.5 * E0)
    # the other probe: exact, to the tolerance above
    q = np.asarray(probes[1])
    E0 = reference(lamp, q, N_UP, [])
    ref = reference(lamp, q, N_UP, occ)
    assert ref < 0.95 * E0
    np.testing.assert_allclose(results[1].E, LE * ref, rtol=0, atol=float(np.max(LE)) * _tol(E0))


def test_renderer_falls_back_beyond_max_occluders(tmp_path):
    # MAX_OCCLUDERS + 1 narrow cards over one probe, every one shadowing part of the lamp: the fixed rule
    k = MAX_OCCLUDERS + 1
    cards = [{"name": f"c{i}", "type": "rectangle", "center": [-0.4 + 0.1 * i, 0.0, 1.0 + 0.02 * i],
              "normal": [0.0, 0.0, 1.0], "tangent": [1.0, 0.0, 0.0], "size": [0.08, 0.3]} for i in range(k)]
    r = Renderer(_scene(tmp_path, cards, [(0.0, 0.0, 0.0)], name="many"))
    r.probes()
    assert r.emitter_points["fixed"] > 0


# --------------------------------------------------------------------------------------------------
# two faults these tests found, fixed: Renderer._probes hands _area a white copy of the probe's shape, which
# _shadowing took for another shape (it skipped the receiver by identity), so the receiver's own plane was an
# occluder


def test_probe_just_below_its_surface_is_lit(tmp_path):
    # far from the cards, on the floor and 1e-10 m below it (the loader accepts 1e-9 (1 + |p|) m off the
    # surface): the same light to 1e-6 (it changes by ~1e-10 over that distance)
    probes = [(2.5, 2.5, 0.0), (2.5, 2.5, -1e-10)]
    on, below = Renderer(_scene(tmp_path, CARDS, probes, name="below")).probes()
    ref = reference(_lamp(), probes[0], N_UP, _rects(CARDS))
    np.testing.assert_allclose(on.E, LE * ref, rtol=1e-12)
    np.testing.assert_allclose(below.E, on.E, rtol=1e-6)


def test_probe_with_max_occluders_is_exact(tmp_path):
    cards = [{"name": f"c{i}", "type": "rectangle", "center": [-0.4 + 0.1 * i, 0.0, 1.0 + 0.02 * i],
              "normal": [0.0, 0.0, 1.0], "tangent": [1.0, 0.0, 0.0], "size": [0.08, 0.3]}
             for i in range(MAX_OCCLUDERS)]
    r = Renderer(_scene(tmp_path, cards, [(0.0, 0.0, 0.0)], name="eight"))
    r.probes()
    assert r.emitter_points["fixed"] == 0


def test_an_occluder_in_the_lamps_plane_or_without_area_hides_nothing():
    # review findings: a plate lying in the lamp's own plane (segments from p end on that plane, so it hides
    # nothing: the half-spaces alone would count the whole lamp as beyond it), and a degenerate occluder (collinear
    # corners: no normal), which must neither hide anything nor give NaN; against Lambert's value to 1e-14
    lamp = np.array([[-1, 1, 2], [1, 1, 2], [1, -1, 2], [-1, -1, 2]], float)
    p, n = np.zeros(3), np.array([0.0, 0.0, 1.0])
    E0 = lambert_polygon(p, n, lamp)
    in_plane = np.array([[-0.5, -0.5, 2], [0.5, -0.5, 2], [0.5, 0.5, 2], [-0.5, 0.5, 2]], float)
    collinear = np.array([[0, 0, 1], [1, 0, 1], [2, 0, 1], [3, 0, 1]], float)
    for occ in (in_plane, collinear):
        E = shadowed_polygon_irradiance(lamp, p, n, [occ])
        assert np.isfinite(E) and abs(E - E0) <= 1e-14 * E0, (occ, E, E0)
