"""Tests of lightlab.checks.cie171: the closed forms against independent references written here
(Lambert's contour formula for a polygon, Van Oosterom & Strackee's triangle solid angle, the
inverse-square and cosine laws from vectors), every case's exact values and printed tables, the
check on the shipped scenes (with the committed Mitsuba references, copied into a temporary folder so
that nothing is ever written into reference_scenes/), and planted faults that must flip its records.

Every expected value is computed in this file from the case's geometry as the standard states it;
no number printed by the implementation is asserted."""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from lightlab.checks.cie171 import exact
from lightlab.checks.cie171.cases import CASES, STANDARD_TOLERANCE, face_flux_fraction
from lightlab.checks.cie171.check import check_cie171, configuration_mismatch
from lightlab.checks.context import SceneRun
from lightlab.checks.faults import _point_lights_one_over_d, brighter
from lightlab.errors import LightlabError
from lightlab.results.environment import inspect_environment
from lightlab.scene import load_scene
from lambert_reference import lambert_polygon  # tests/lambert_reference.py: Lambert's contour formula

ROOT = Path(__file__).resolve().parents[2]
SHIPPED_DIR = ROOT / "reference_scenes"
COMMITTED_REFS = SHIPPED_DIR / "refs"
SHIPPED = {"5.2-lambertian": "cie171_5_2_lambertian", "5.2-isotropic": "cie171_5_2_isotropic",
           "5.3": "cie171_5_3_area", "5.4": "cie171_5_4_flux", "5.6": "cie171_5_6_diffuse",
           "5.7": "cie171_5_7_obstruction"}
"""The shipped scene of each point-by-point case (by its stem; 5.8, a sweep, is tested in
tests/checks/test_cie171_sweep.py)."""
OBSTRUCTION = SHIPPED_DIR / "cie171_5_7_obstruction.toml"
WITH_PUBLISHED = ("5.2-lambertian", "5.3", "5.6", "5.7")
"""The shipped cases with a printed table of point values."""

WITH_MITSUBA = inspect_environment().ok
_SKIP_WITHOUT_MITSUBA = pytest.mark.skipif(not WITH_MITSUBA, reason="needs a usable Mitsuba 3 variant to read or "
                                           "render the probe references ('lightlab doctor' says why)")


def needs_mitsuba(test):
    """A test of Mitsuba's records: marked ``mitsuba`` (the full tier) and skipped, with the reason, without it."""
    return pytest.mark.mitsuba(_SKIP_WITHOUT_MITSUBA(test))


NO_MITSUBA = "no Mitsuba in this test"

CLOSED_RTOL = 1e-12
"""Closed forms against independent closed forms: two float64 evaluations of exact expressions, so
only rounding separates them. Measured: at most 1.3e-15 at the cases' points, 1e-13 over 1000 random
rectangles (the superposition's four signed corner terms cancel in part where the rectangle lies to
one side of the element; :func:`_random_rectangles`)."""
ZERO_ATOL = 1e-12
"""Absolute tolerance where the exact value is 0 (5.7's J and K: the box hides the whole wall; one side
may land a rounding error above 0, a sliver of 1e-16 m of wall)."""

# ---- independent references -------------------------------------------------------------------


def triangle_solid_angle(p, a, b, c) -> float:
    """Signed solid angle of the triangle (a, b, c) seen from p (Van Oosterom & Strackee, 1983):
    tan(Omega / 2) = r1 . (r2 x r3) / (l1 l2 l3 + (r1.r2) l3 + (r1.r3) l2 + (r2.r3) l1)."""
    r1, r2, r3 = (np.asarray(q, float) - np.asarray(p, float) for q in (a, b, c))
    l1, l2, l3 = (float(np.linalg.norm(r)) for r in (r1, r2, r3))
    num = float(r1 @ np.cross(r2, r3))
    den = l1 * l2 * l3 + float(r1 @ r2) * l3 + float(r1 @ r3) * l2 + float(r2 @ r3) * l1
    return 2.0 * math.atan2(num, den)


def rectangle_solid_angle(p, v) -> float:
    """Solid angle of the planar quadrilateral v[0..3] from p: two triangles of the same orientation."""
    return abs(triangle_solid_angle(p, v[0], v[1], v[2]) + triangle_solid_angle(p, v[0], v[2], v[3]))


def rotation(rng) -> np.ndarray:
    """A random proper rotation (QR of a Gaussian matrix, signs fixed, det +1)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def rel_err(got: float, want: float) -> float:
    return abs(got - want) / abs(want)


def close(got: float, want: float) -> bool:
    """Equal to CLOSED_RTOL relative, or to ZERO_ATOL where the exact value is 0."""
    return abs(got - want) <= (ZERO_ATOL if want == 0.0 else CLOSED_RTOL * abs(want))


def test_lambert_polygon_reproduces_lamberts_classic_example():
    # a 2 m square 1 m above the receiver, facing it: E / L = 4 / sqrt 2 atan(1 / sqrt 2), in either vertex order
    square = [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]
    want = 4 / math.sqrt(2) * math.atan(1 / math.sqrt(2))
    assert lambert_polygon([0, 0, 0], [0, 0, 1], square) == pytest.approx(want, rel=1e-15)
    assert lambert_polygon([0, 0, 0], [0, 0, 1], square[::-1]) == pytest.approx(want, rel=1e-15)
    # a huge square fills the hemisphere: E / L = pi
    huge = [[-1e7, -1e7, 1], [1e7, -1e7, 1], [1e7, 1e7, 1], [-1e7, 1e7, 1]]
    assert lambert_polygon([0, 0, 0], [0, 0, 1], huge) == pytest.approx(math.pi, rel=1e-6)


def test_triangle_solid_angle_reference():
    # a cube's face from its centre is a sixth of the sphere; an octant triangle an eighth
    face = [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]
    assert rectangle_solid_angle([0, 0, 0], face) == pytest.approx(4 * math.pi / 6, rel=1e-15)
    octant = triangle_solid_angle([0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1])
    assert abs(octant) == pytest.approx(math.pi / 2, rel=1e-15)


# ---- 1. the closed forms of exact.py ----------------------------------------------------------


def _random_rectangles(seed: int, count: int, y_from_zero: bool):
    """Random rectangles [x1, x2] x [y1, y2] at distance c from an element at their plane's origin, with a random
    rotation and translation of the whole. Drawn within a few metres, as the standard's rooms are: where the
    rectangle lies far off to one side (c small against its offset) the four signed corner terms of the
    superposition cancel, and both float64 sides lose digits (1e-12 is then no longer a safe bound)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        x1 = rng.uniform(-2.0, 1.0)
        x2 = x1 + rng.uniform(0.2, 3.0)
        y1 = rng.uniform(0.0, 2.0) if y_from_zero else rng.uniform(-2.0, 1.0)
        if y_from_zero and rng.uniform() < 0.2:
            y1 = 0.0  # the rectangle's edge on the receiver's horizon (as case 5.6's wall points see the floor)
        y2 = y1 + rng.uniform(0.2, 3.0)
        c = rng.uniform(0.3, 3.0)
        yield x1, x2, y1, y2, c, rotation(rng), rng.uniform(-2.0, 2.0, 3)


@pytest.mark.parametrize("seed", [1, 2])
def test_factor_parallel_against_lamberts_formula(seed):
    # the element at the origin facing +z, the rectangle [x1, x2] x [y1, y2] in the plane z = c; the whole
    # configuration rotated and moved at random (the reference is frame-free: it works on world vectors)
    worst = 0.0
    for x1, x2, y1, y2, c, R, t in _random_rectangles(seed, 100, y_from_zero=False):
        local = np.array([[x1, y1, c], [x2, y1, c], [x2, y2, c], [x1, y2, c]])
        want = lambert_polygon(t, R @ [0, 0, 1], local @ R.T + t)
        worst = max(worst, rel_err(math.pi * exact.factor_parallel(x1, x2, y1, y2, c), want))
    assert worst <= CLOSED_RTOL


@pytest.mark.parametrize("seed", [3, 4])
def test_factor_perpendicular_against_lamberts_formula(seed):
    # the element at the origin facing +y (its plane y = 0); the rectangle in the plane z = c, x along the line
    # y = 0, z = c where the planes meet, y in [y1, y2] >= 0 on the element's front side
    worst = 0.0
    for x1, x2, y1, y2, c, R, t in _random_rectangles(seed, 100, y_from_zero=True):
        local = np.array([[x1, y1, c], [x2, y1, c], [x2, y2, c], [x1, y2, c]])
        want = lambert_polygon(t, R @ [0, 1, 0], local @ R.T + t)
        worst = max(worst, rel_err(math.pi * exact.factor_perpendicular(x1, x2, y1, y2, c), want))
    assert worst <= CLOSED_RTOL


def test_factor_perpendicular_refuses_a_rectangle_behind_the_element():
    with pytest.raises(ValueError):
        exact.factor_perpendicular(-1.0, 1.0, -0.5, 1.0, 1.0)


@pytest.mark.parametrize("seed", [5, 6])
def test_solid_angle_rectangle_against_van_oosterom_strackee(seed):
    worst = 0.0
    for x1, x2, y1, y2, h, R, t in _random_rectangles(seed, 100, y_from_zero=False):
        local = np.array([[x1, y1, h], [x2, y1, h], [x2, y2, h], [x1, y2, h]])
        want = rectangle_solid_angle(t, local @ R.T + t)
        worst = max(worst, rel_err(exact.solid_angle_rectangle(x1, x2, y1, y2, h), want))
    assert worst <= CLOSED_RTOL


def test_point_illuminance_against_vectors():
    rng = np.random.default_rng(7)
    for _ in range(200):
        I, h, r, phi = rng.uniform(1, 5000), rng.uniform(0.1, 5), rng.uniform(0, 6), rng.uniform(0, 2 * math.pi)
        source, n = np.array([0.0, 0.0, h]), np.array([0.0, 0.0, 1.0])
        p = np.array([r * math.cos(phi), r * math.sin(phi), 0.0])
        w = source - p
        d = float(np.linalg.norm(w))
        want = I * float(n @ w) / d / d ** 2  # I cos(theta) / d^2
        assert rel_err(exact.point_illuminance(I, h, r), want) <= CLOSED_RTOL


# ---- 2. every case's exact values, from the standard's geometry -------------------------------

UP, DOWN, NORTH = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)
_52 = {"A": (0.0, 0.0), "B": (0.5, 0.0), "C": (1.0, 0.0), "D": (1.5, 0.0), "E": (0.5, 0.5), "F": (1.0, 0.5),
       "G": (1.5, 0.5), "H": (1.0, 1.0), "I": (1.5, 1.0), "J": (1.5, 1.5)}
_WALL_DOWN = dict(zip("ABCDEF", (2.75, 2.25, 1.75, 1.25, 0.75, 0.25)))  # z of the points on the wall y = 0
LAYOUT = {
    "5.2-lambertian": {k: ((x, y, 0.0), UP) for k, (x, y) in _52.items()},
    "5.2-isotropic": {k: ((x, y, 0.0), UP) for k, (x, y) in _52.items()},
    "5.3": {**{k: ((2.0, 0.0, z), NORTH) for k, z in _WALL_DOWN.items()},
            **{k: ((2.0, 0.25 + 0.5 * i, 0.0), UP) for i, k in enumerate("GHIJKLMN")}},
    "5.4": {"floor": ((2.0, 2.0, 0.0), UP), "ceiling": ((2.0, 2.0, 3.0), DOWN),
            "wall_south": ((2.0, 0.0, 1.5), NORTH), "wall_north": ((2.0, 4.0, 1.5), (0.0, -1.0, 0.0)),
            "wall_west": ((0.0, 2.0, 1.5), (1.0, 0.0, 0.0)), "wall_east": ((4.0, 2.0, 1.5), (-1.0, 0.0, 0.0))},
    "5.6": {**{k: ((2.0, 0.0, 0.75 + 0.5 * i), NORTH) for i, k in enumerate("BCDEF")},
            **{k: ((2.0, 0.25 + 0.5 * i, 3.0), DOWN) for i, k in enumerate("GHIJKLMN")}},
    "5.7": {**{k: ((2.0, 0.0, z), NORTH) for k, z in _WALL_DOWN.items()},
            **{k: ((2.0, 0.25 + 0.5 * i, 0.0), UP) for i, k in enumerate("GHIJK")}},
}
"""The standard's measurement points (position, receiver normal) of each case, written from its
description: 5.2 on the plane under the source, 5.3 and 5.7 down the wall y = 0's centre line and
along the floor's, 5.4 the centres of the room's six faces (each facing in), 5.6 up the wall and
along the ceiling."""

PANEL_53 = [(1.5, 1.5, 3.0), (2.5, 1.5, 3.0), (2.5, 2.5, 3.0), (1.5, 2.5, 3.0)]
FLOOR_56 = [(0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (4.0, 4.0, 0.0), (0.0, 4.0, 0.0)]
BOX_57 = {"y": (2.5, 2.7), "z": (0.0, 1.0), "x": (0.0, 4.0)}
SOURCE_54, FLUX_54 = np.array([2.0, 2.0, 1.5]), 10000.0


def visible_from_57(p) -> float:
    """The height on the reflecting wall y = 4 above which a point in front of case 5.7's box sees it.

    The box spans the room's width, so whether the segment from p to a wall point (x, 4, Z) meets it
    depends on its (y, z) projection alone. That projection is a straight line: over the box's depth
    y in [2.5, 2.7] its height is lowest at one of the two ends, the box's top edges; it clears the box
    when it passes above both. The boundary ray through the top edge (y_e, 1) reaches y = 4 at
    Z = z0 + (1 - z0) (4 - y0) / (y_e - y0); the higher of the two is the line (clipped to the wall)."""
    y0, z0 = p[1], p[2]
    assert y0 < BOX_57["y"][0]  # every point of the case stands in front of the box
    top = BOX_57["z"][1]
    line = max(z0 + (top - z0) * (4.0 - y0) / (ye - y0) for ye in BOX_57["y"])
    return min(max(line, 0.0), 3.0)


def _blocked_by_box(p, q) -> bool:
    """Whether the segment p -> q meets case 5.7's box (slab test, written apart from the line above)."""
    p, d = np.asarray(p, float), np.asarray(q, float) - np.asarray(p, float)
    lo, hi = 0.0, 1.0
    for axis, (a, b) in zip(range(3), (BOX_57["x"], BOX_57["y"], BOX_57["z"])):
        if d[axis] == 0.0:
            if not a <= p[axis] <= b:
                return False
            continue
        t1, t2 = sorted(((a - p[axis]) / d[axis], (b - p[axis]) / d[axis]))
        lo, hi = max(lo, t1), min(hi, t2)
    return lo <= hi


def _key(point_name: str) -> str:
    """A point's key in LAYOUT: its letter, or 5.4's face ("wall south" or "wall_south" on the face wall_south)."""
    return point_name.replace(" ", "_")


def mine(case_id: str, point_name: str) -> float:
    """The independent exact value at a case's point, by the point's name."""
    return independent_exact(case_id, *LAYOUT[case_id][_key(point_name)])


def independent_exact(case_id: str, position, normal) -> float:
    """The exact value at a point, in the case's unit, computed here from the geometry."""
    p, n = np.asarray(position, float), np.asarray(normal, float)
    if case_id.startswith("5.2"):
        source, axis, I0 = np.array([0.0, 0.0, 3.0]), np.array([0.0, 0.0, -1.0]), 1000.0
        w = p - source
        d = float(np.linalg.norm(w))
        cos_axis, cos_in = float(axis @ w) / d, float(n @ -w) / d
        intensity = I0 * cos_axis if case_id == "5.2-lambertian" else I0  # I(theta) = I0 cos(theta), or isotropic
        return intensity * cos_in / d ** 2
    if case_id == "5.3":
        return 1000.0 * lambert_polygon(p, n, PANEL_53)  # E = L x (E / L), L = 1000 cd/m^2
    if case_id == "5.4":
        w = SOURCE_54 - p
        d = float(np.linalg.norm(w))
        return FLUX_54 / (4 * math.pi) * float(n @ w) / d / d ** 2
    if case_id == "5.6":
        return 100.0 * lambert_polygon(p, n, FLOOR_56) / math.pi  # the configuration factor E / (pi L), in per cent
    if case_id == "5.7":
        zc = visible_from_57(p)
        if zc >= 3.0:
            return 0.0
        wall = [(0.0, 4.0, zc), (4.0, 4.0, zc), (4.0, 4.0, 3.0), (0.0, 4.0, 3.0)]
        return 100.0 * lambert_polygon(p, n, wall) / math.pi
    raise KeyError(case_id)


@pytest.mark.parametrize("case_id", list(LAYOUT))
def test_case_points_are_the_standards(case_id):
    case = CASES[case_id]
    assert {_key(p.name): (p.position, p.normal) for p in case.points} == LAYOUT[case_id]


@pytest.mark.parametrize("case_id", list(LAYOUT))
def test_case_exact_values_against_independent_computation(case_id):
    case = CASES[case_id]
    bad = []
    assert {_key(p.name) for p in case.points} == set(LAYOUT[case_id])
    for pt in case.points:
        want = mine(case_id, pt.name)
        if not close(case.exact(pt), want):
            bad.append((pt.name, case.exact(pt), want))
    assert not bad


def test_57_visible_line_agrees_with_a_ray_box_test():
    # the derivation of visible_from_57 checked by rays: a ray to just below the line is blocked, just above it
    # clears the box (1e-9 m either side, far above rounding and far below the line's scale of metres)
    for name, (position, _) in LAYOUT["5.7"].items():
        zc = visible_from_57(position)
        for x in (0.3, 2.0, 3.9):
            if zc < 3.0:
                assert not _blocked_by_box(position, (x, 4.0, zc + 1e-9)), name
            if zc > 0.0:
                assert _blocked_by_box(position, (x, 4.0, zc - 1e-9)), name
    # J's line is exactly the wall's top (its ray through the near top edge grazes it) and K sees nothing
    assert visible_from_57(LAYOUT["5.7"]["J"][0]) == 3.0 and visible_from_57(LAYOUT["5.7"]["K"][0]) == 3.0


# ---- 3. case 5.4's face fractions -------------------------------------------------------------


def _face_corners(face) -> np.ndarray:
    c, n = np.asarray(face["centre"], float), np.asarray(face["normal"], float)
    axes = [i for i in range(3) if n[i] == 0.0]
    a, b = face["size"]
    out = []
    for u, v in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        q = c.copy()
        q[axes[0]] += 0.5 * a * u
        q[axes[1]] += 0.5 * b * v
        out.append(q)
    return np.array(out)


def test_54_faces_close_the_room():
    # the six faces of the 4 x 4 x 3 m room, each facing in: every corner of the room is a corner of three faces
    faces = CASES["5.4"].faces
    assert len(faces) == 6
    corners = {tuple(q) for f in faces for q in _face_corners(f)}
    assert corners == {(x, y, z) for x in (0.0, 4.0) for y in (0.0, 4.0) for z in (0.0, 3.0)}
    for f in faces:
        assert np.asarray(f["normal"]) @ (np.array([2.0, 2.0, 1.5]) - np.asarray(f["centre"])) > 0  # faces inward


def test_54_face_fractions_sum_to_one_and_are_solid_angles():
    faces = CASES["5.4"].faces
    fractions = [face_flux_fraction(f) for f in faces]
    # a closed room's faces see the whole sphere: the sum is 1 up to the rounding of six terms
    assert abs(sum(fractions) - 1.0) <= 1e-14
    for f, got in zip(faces, fractions):
        want = rectangle_solid_angle(SOURCE_54, _face_corners(f)) / (4 * math.pi)
        assert rel_err(got, want) <= CLOSED_RTOL, f["name"]


# ---- 4. the published tables ------------------------------------------------------------------


def printed_places(value: float, declared: int) -> int:
    """Decimal places the table printed: its declared places, or more where the number itself shows more
    (5.6's wall points are printed to 3 places; a trailing 0 such as 39.90 is kept by ``declared``)."""
    text = repr(float(value))
    shown = len(text.split(".")[1].rstrip("0")) if "." in text else 0
    return max(declared, shown)


@pytest.mark.parametrize("case_id", ["5.2-lambertian", "5.3", "5.6", "5.7"])
def test_published_values_within_the_standards_tolerance(case_id):
    case = CASES[case_id]
    pub = case.published
    assert set(pub.values) == set(LAYOUT[case_id])
    for name, (position, normal) in LAYOUT[case_id].items():
        want = independent_exact(case_id, position, normal)
        if want == 0.0:  # a point the box hides wholly: the table must print 0
            assert abs(pub.values[name]) <= 0.5 * 10.0 ** -printed_places(pub.values[name], pub.decimals), name
        else:
            assert abs(pub.values[name] - want) <= STANDARD_TOLERANCE * want, name


def _scene(case_id: str):
    return load_scene(OBSTRUCTION) if case_id == "5.7" else load_scene(SHIPPED[case_id])


def _lightlab_passes(case_id: str, records) -> None:
    """lightlab's records are evaluated and pass, and its values (the table's lightlab column) equal the
    independent exact ones to rounding."""
    assert all(close(r["lightlab"], mine(case_id, r["point"])) for r in records[0].data["rows"])
    assert _by(records, "lightlab", "exact").passed
    if CASES[case_id].published is not None:
        assert _by(records, "lightlab", "published").passed


@pytest.mark.parametrize("case_id", ["5.2-lambertian", "5.3", "5.6", "5.7"])
def test_published_rows_flag_exactly_the_values_beyond_their_printed_precision(case_id):
    pub = CASES[case_id].published
    first = check_cie171(SceneRun(_scene(case_id), with_mitsuba=False, mitsuba_reason=NO_MITSUBA))[0]
    rows = {r["point"]: r for r in first.data["rows"]}
    assert set(rows) == set(LAYOUT[case_id])
    for name, (position, normal) in LAYOUT[case_id].items():
        want = independent_exact(case_id, position, normal)
        printed = pub.values[name]
        half_unit = 0.5 * 10.0 ** -printed_places(printed, pub.decimals)
        # the nearest call is 5.6's B (|35.901 - 35.9005...| = 0.000495 of 0.0005): far from float64 rounding
        assert rows[name]["flagged"] == (abs(printed - want) > half_unit), name
        assert rows[name]["published"] == printed
        assert close(rows[name]["exact"], want), name


def test_known_flags():
    def rows(case_id):
        first = check_cie171(SceneRun(_scene(case_id), with_mitsuba=False))[0]
        return {r["point"]: r for r in first.data["rows"]}

    rows53, rows56 = rows("5.3"), rows("5.6")
    # 5.3 G: printed 61.27, exact 61.424 (0.154 off, 31 units of the last place); 5.6 B: 35.901 for 35.9005
    assert independent_exact("5.3", *LAYOUT["5.3"]["G"]) == pytest.approx(61.424, abs=5e-4)
    assert rows53["G"]["flagged"] is True
    assert rows56["B"]["flagged"] is False


# ---- 5., 6. the check on the shipped scenes -------------------------------------------------------


@pytest.fixture(scope="module")
def refs(tmp_path_factory) -> Path:
    """A references folder holding copies of the committed Mitsuba probe references: runs read them from
    here (``SceneRun(refs=...)``), and a stale one is re-rendered here, never in reference_scenes/refs."""
    root = tmp_path_factory.mktemp("cie171_refs")
    for name in SHIPPED.values():
        shutil.copytree(COMMITTED_REFS / name, root / name)
    return root


@pytest.fixture(scope="module")
def shipped_records(refs):
    """check_cie171's records of each shipped case with Mitsuba, computed once for the module."""
    memo: dict[str, tuple[SceneRun, list]] = {}

    def get(case_id: str):
        if case_id not in memo:
            run = SceneRun(_scene(case_id), refs=refs)
            memo[case_id] = (run, check_cie171(run))
        return memo[case_id]

    return get


def _by(records, renderer: str, kind: str):
    (rec,) = [r for r in records if r.renderer == renderer and r.data.get("kind") == kind]
    return rec


_FOUR = {("lightlab", "exact"), ("lightlab", "published"), ("mitsuba", "exact"), ("mitsuba", "published")}
EXPECTED_RECORDS = {
    "5.2-lambertian": _FOUR,
    "5.2-isotropic": {("lightlab", "exact"), ("mitsuba", "exact")},
    "5.3": _FOUR,
    "5.4": {("lightlab", "exact"), ("mitsuba", "exact"), ("lightlab", "flux"), ("mitsuba", "flux")},
    "5.6": _FOUR,
    "5.7": _FOUR,
}
"""The records of each case's scene (a shipped case must pass for lightlab: all of them evaluated)."""


@needs_mitsuba
@pytest.mark.parametrize("case_id", list(SHIPPED))
def test_shipped_scene_passes_with_mitsuba(case_id, shipped_records):
    run, records = shipped_records(case_id)
    assert all(r.name == "cie171" for r in records)
    assert [(r.renderer, r.status.value) for r in records if not r.passed] == []
    assert len(records) == len(EXPECTED_RECORDS[case_id])
    assert {(r.renderer, r.data.get("kind")) for r in records} == EXPECTED_RECORDS[case_id]
    ll = _by(records, "lightlab", "exact")
    assert ll.value <= 1e-12  # the check's LIGHTLAB_RTOL: two float64 closed forms
    first = records[0]
    assert first.data["case"] == case_id
    # the table's exact column is the independent value, lightlab's column agrees with it to rounding
    for row in first.data["rows"]:
        want = mine(case_id, row["point"])
        assert close(row["exact"], want) and close(row["lightlab"], want), row["point"]
        assert "mitsuba" in row and "mitsuba_sd" in row
    # the Mitsuba reference used belongs to this very scene file (the committed one, or one rendered anew)
    probes, meta, status = run.mitsuba_probes
    assert meta["scene_hash"] == run.scene.content_hash


@needs_mitsuba
def test_54_flux_balance(shipped_records):
    _, records = shipped_records("5.4")
    ll, mi = _by(records, "lightlab", "flux"), _by(records, "mitsuba", "flux")
    assert ll.passed and mi.passed
    emitted = 4 * math.pi * 795.7747154594767  # the scene's intensity over the whole sphere
    assert ll.data["emitted_lm"] == pytest.approx(FLUX_54, rel=1e-15) == pytest.approx(emitted, rel=1e-15)
    # the bound: |received / emitted - 1| <= 1e-9 (Gauss-Legendre leaves ~1e-15, so this is no stretch)
    assert abs(ll.data["received_lm"] / ll.data["emitted_lm"] - 1.0) <= 1e-9
    assert ll.data["received_lm"] == pytest.approx(FLUX_54, rel=1e-9)
    assert ll.value <= 1e-9
    # each face's share against its own solid angle / 4 pi, computed here
    faces = {f["face"]: f for f in records[0].data["faces"]}
    assert set(faces) == {f["name"] for f in CASES["5.4"].faces}
    for f in CASES["5.4"].faces:
        want = FLUX_54 * rectangle_solid_angle(SOURCE_54, _face_corners(f)) / (4 * math.pi)
        assert rel_err(faces[f["name"]]["exact_lm"], want) <= CLOSED_RTOL, f["name"]
        assert rel_err(faces[f["name"]]["lightlab_lm"], want) <= 1e-9, f["name"]  # the flux bound, per face
        # Mitsuba's face by an orthographic sensor: Monte Carlo, judged by the record's z-test; here only that
        # its estimate is a sane one (within 10 standard errors: a bound no honest render misses)
        assert abs(faces[f["name"]]["mitsuba_lm"] - want) <= 10 * faces[f["name"]]["mitsuba_sd_lm"] + 1e-6 * want


@pytest.mark.parametrize("case_id", list(SHIPPED))
def test_shipped_scene_without_mitsuba(case_id):
    records = check_cie171(SceneRun(_scene(case_id), with_mitsuba=False, mitsuba_reason=NO_MITSUBA))
    lightlab = [r for r in records if r.renderer == "lightlab"]
    mitsuba = [r for r in records if r.renderer == "mitsuba"]
    assert lightlab and all(r.passed for r in lightlab)
    assert {r.data.get("kind") for r in lightlab} == {k for who, k in EXPECTED_RECORDS[case_id] if who == "lightlab"}
    assert mitsuba  # stated, never dropped
    assert all(r.status.value == "not_evaluated" and r.reason == NO_MITSUBA for r in mitsuba)
    if case_id == "5.4":
        assert len(mitsuba) == 2  # the probe comparison and the flux balance


# ---- 7. planted faults ----------------------------------------------------------------------------


def test_lightlab_one_permille_brighter_fails_exact_but_not_the_standard():
    scene = load_scene(SHIPPED["5.3"])
    clean = check_cie171(SceneRun(scene, with_mitsuba=False))
    planted = check_cie171(SceneRun(scene, with_mitsuba=False, lightlab_scene=brighter(scene, 1.001)))
    assert _by(clean, "lightlab", "exact").passed and _by(clean, "lightlab", "published").passed
    ex = _by(planted, "lightlab", "exact")
    assert not ex.passed and ex.value == pytest.approx(1e-3, rel=1e-9)  # every point 0.1 % high, exactly
    # a 0.1 % error is nothing to the standard's 5 %: the published record still passes
    assert _by(planted, "lightlab", "published").passed


@pytest.mark.parametrize("case_id", WITH_PUBLISHED)
@pytest.mark.parametrize("factor, passes", [(1.06, False), (0.94, False), (1.04, True)])
def test_lightlab_published_record_holds_the_five_percent(case_id, factor, passes):
    # the published tables lie within 0.3 % of the exact values (5.3's worst: 0.25 %), so a light 4 % off
    # deviates at most ~4.3 % from the table (passes) and one 6 % off at least ~5.7 % (fails)
    scene = _scene(case_id)
    planted = check_cie171(SceneRun(scene, with_mitsuba=False, lightlab_scene=brighter(scene, factor)))
    assert _by(planted, "lightlab", "published").passed is passes
    assert not _by(planted, "lightlab", "exact").passed


def _scaled(factor: float):
    return lambda probes: [dict(p, E=[v * factor for v in p["E"]]) for p in probes]


@needs_mitsuba
@pytest.mark.parametrize("case_id", ["5.3", "5.2-lambertian"])
@pytest.mark.parametrize("factor", [1.01, 0.99])
def test_mitsuba_probes_one_percent_off_fail_mitsubas_exact_record(case_id, factor, shipped_records):
    # 5.3: Monte Carlo at 65536 spp, ~0.15 % standard error per point, so 1 % is a z of ~7 (critical ~3.7);
    # 5.2: deterministic, 1e-5 plus the baked spot's 8e-4 of the brightest probe: 1 % is far outside
    run, clean = shipped_records(case_id)
    assert _by(clean, "mitsuba", "exact").passed
    planted = check_cie171(run.with_faults(mitsuba_probe_fault=_scaled(factor)))
    mi = _by(planted, "mitsuba", "exact")
    assert not mi.passed and mi.value > 1.0
    assert _by(planted, "mitsuba", "published").passed  # 1 % is within the standard's 5 %
    assert all(r.passed for r in planted if r.renderer == "lightlab")  # Mitsuba's fault is Mitsuba's alone


@needs_mitsuba
@pytest.mark.parametrize("case_id", WITH_PUBLISHED)
def test_mitsuba_probes_six_percent_off_fail_mitsubas_published_record(case_id, shipped_records):
    # the tables lie within 0.3 % of the exact values: Mitsuba 6 % high deviates from them by ~5.7 % or more
    run, clean = shipped_records(case_id)
    assert _by(clean, "mitsuba", "published").passed
    planted = check_cie171(run.with_faults(mitsuba_probe_fault=_scaled(1.06)))
    assert not _by(planted, "mitsuba", "published").passed and not _by(planted, "mitsuba", "exact").passed


@needs_mitsuba
def test_54_a_stray_panel_in_the_room_fails_both_flux_balances(tmp_path):
    # a black 1 m x 1 m panel 0.75 m under the source (shadows on): it takes its solid angle's share of the flux
    # from the faces, ~10 %, against bounds of 1e-9 (lightlab) and a z-test with ~2e-5 standard error (Mitsuba);
    # the room's faces, light and probes are the case's, so the configuration check lets it through
    text = _edit(_shipped_text("5.4"), "\nshadows = false", "\nshadows = true") + (
        '\n[[shapes]]\nname = "stray_panel"\ntype = "rectangle"\ncenter = [2.0, 2.0, 0.75]\nnormal = [0.0, 0.0, 1.0]\n'
        'tangent = [1.0, 0.0, 0.0]\nsize = [1.0, 1.0]\nbsdf = { type = "lambert", kd = 0.0 }\n')
    scene = load_scene(_write(tmp_path, "stray_panel", text))
    assert configuration_mismatch(scene, CASES["5.4"]) is None
    records = check_cie171(SceneRun(scene, refs=tmp_path / "refs"))
    # the panel's share of the flux, by the solid angle of its corners seen from the source (computed here)
    panel = [(1.5, 1.5, 0.75), (2.5, 1.5, 0.75), (2.5, 2.5, 0.75), (1.5, 2.5, 0.75)]
    lost = rectangle_solid_angle(SOURCE_54, panel) / (4 * math.pi)
    for renderer in ("lightlab", "mitsuba"):
        flux = _by(records, renderer, "flux")
        assert not flux.passed, renderer
        # what the faces still receive is the rest (lightlab's quadrature, blind to the shadow's edge, to 1 %;
        # Mitsuba's sensors to a few standard errors, 1 % as well)
        assert flux.data["received_lm"] == pytest.approx(FLUX_54 * (1 - lost), rel=1e-2), renderer


def test_54_one_over_d_fails_the_flux_balance():
    scene = load_scene(SHIPPED["5.4"])
    clean = check_cie171(SceneRun(scene, with_mitsuba=False))
    assert _by(clean, "lightlab", "flux").passed
    planted = check_cie171(SceneRun(scene, with_mitsuba=False, lightlab_scene=_point_lights_one_over_d(scene)))
    flux = _by(planted, "lightlab", "flux")
    # 1/d instead of 1/d^2 at 1.5 to 3.6 m: the received flux is off by tens of per cent
    assert not flux.passed and flux.value > 0.1
    assert not _by(planted, "lightlab", "exact").passed


def test_54_faulted_probes_reach_the_flux():
    # a planted fault of lightlab's probes (every E 1e-6 high) must reach the flux integral, not only the probes:
    # 1e-6 is a thousand times the flux bound 1e-9
    run = SceneRun(load_scene(SHIPPED["5.4"]), with_mitsuba=False)
    scale = lambda probes: [dataclasses.replace(p, E=np.asarray(p.E) * (1 + 1e-6)) for p in probes]  # noqa: E731
    planted = check_cie171(run.with_faults(probe_fault=scale))
    flux = _by(planted, "lightlab", "flux")
    assert not flux.passed and flux.value == pytest.approx(1e-6, rel=1e-3)


def _edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def _write(tmp_path: Path, scene_name: str, text: str) -> Path:
    path = tmp_path / f"{scene_name}.toml"
    path.write_text(text)
    return path


def _shipped_text(case_id: str) -> str:
    return (SHIPPED_DIR / f"{SHIPPED[case_id]}.toml").read_text()


@pytest.mark.parametrize("case_id, point, old, new", [
    ("5.3", "G", 'name = "G"\nshape = "floor"\nposition = [2.0, 0.25, 0.0]',
     'name = "G"\nshape = "floor"\nposition = [2.01, 0.25, 0.0]'),
    ("5.6", "B", 'name = "B"\nshape = "wall_south"\nposition = [2.0, 0.0, 0.75]',
     'name = "B"\nshape = "wall_south"\nposition = [2.0, 0.0, 0.76]'),
    ("5.2-isotropic", "J", 'name = "J"\nshape = "plane"\nposition = [1.5, 1.5, 0.0]',
     'name = "J"\nshape = "plane"\nposition = [1.5, 1.49, 0.0]'),
])
def test_a_probe_moved_one_centimetre_is_an_error_naming_the_point(tmp_path, case_id, point, old, new):
    text = _shipped_text(case_id)
    control = load_scene(_write(tmp_path, "control", text))  # the copy itself states the case
    assert configuration_mismatch(control, CASES[case_id]) is None
    scene = load_scene(_write(tmp_path, "moved", _edit(text, old, new)))
    # Mitsuba allowed (any reference would go to tmp_path): the check must stop before any comparison
    records = check_cie171(SceneRun(scene, refs=tmp_path / "refs"))
    assert len(records) == 1
    (rec,) = records
    assert rec.status.value == "error" and not rec.passed
    assert f"point {point}" in rec.reason and case_id in rec.reason


@pytest.mark.parametrize("case_id, old, new, words", [
    ("5.3", "luminance = 1000.0", "luminance = 1001.0", "luminance"),
    ("5.2-isotropic", "luminous_intensity = 1000.0", "luminous_intensity = 1001.0", "luminous intensity"),
    ("5.2-lambertian", "exponent = 1.0", "exponent = 2.0", "exponent 1"),
    ("5.2-isotropic", "position = [0.0, 0.0, 3.0]", "position = [0.0, 0.0, 3.01]", "source must be at"),
])
def test_a_scene_whose_light_is_not_the_cases_is_an_error(tmp_path, case_id, old, new, words):
    scene = load_scene(_write(tmp_path, "wrong_light", _edit(_shipped_text(case_id), old, new)))
    records = check_cie171(SceneRun(scene, refs=tmp_path / "refs"))
    assert len(records) == 1
    (rec,) = records
    assert rec.status.value == "error" and words in rec.reason


# ---- 8. the loader --------------------------------------------------------------------------------

CASE_LINE = 'case = "5.2-isotropic"'


@pytest.mark.parametrize("old, new", [
    ('[cie171]\n' + CASE_LINE + '\n', ''),            # the check without the table
    ('checks = ["cie171"]\n', ''),                     # the table without the check
    ('checks = ["cie171"]', 'checks = []'),            # ditto, an empty list
    (CASE_LINE, 'case = "9.9"'),                       # a case the standard's list does not hold
])
def test_loader_refuses_an_inconsistent_cie171_scene(tmp_path, old, new):
    text = _shipped_text("5.2-isotropic")
    assert load_scene(_write(tmp_path, "control", text)).cie171 == "5.2-isotropic"  # the copy loads as it is
    with pytest.raises(LightlabError, match="cie171"):
        load_scene(_write(tmp_path, "broken", _edit(text, old, new)))


# ---- 9. case 5.7 -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def obstruction_run(refs):
    run = SceneRun(load_scene(OBSTRUCTION), refs=refs)  # a reference not committed is rendered into the module's folder
    return run, check_cie171(run)


@needs_mitsuba
def test_57_through_mitsuba(obstruction_run):
    run, records = obstruction_run
    assert _by(records, "mitsuba", "exact").passed
    assert _by(records, "mitsuba", "published").passed
    rows = records[0].data["rows"]
    assert {_key(r["point"]) for r in rows} == set(LAYOUT["5.7"])
    for row in rows:
        assert close(row["exact"], mine("5.7", row["point"])), row["point"]
    _lightlab_passes("5.7", records)


@needs_mitsuba
def test_57_mitsuba_records_can_fail(obstruction_run):
    # Mitsuba's 5.7 reference carries 0.1 % to 0.7 % standard error per point (J and K, exactly 0, aside): a 6 %
    # bias is a z of 9 or more, and beyond the standard's 5 %
    run, _ = obstruction_run
    planted = check_cie171(run.with_faults(mitsuba_probe_fault=_scaled(1.06)))
    assert not _by(planted, "mitsuba", "exact").passed
    assert not _by(planted, "mitsuba", "published").passed


def test_57_without_mitsuba():
    records = check_cie171(SceneRun(load_scene(OBSTRUCTION), with_mitsuba=False, mitsuba_reason=NO_MITSUBA))
    _lightlab_passes("5.7", records)
    assert [r.reason for r in records if r.renderer == "mitsuba"] == [NO_MITSUBA]


@pytest.mark.parametrize("case_id", ["5.3", "5.6"])
def test_an_unshadowed_lamp_is_judged_with_shadows_on(tmp_path, case_id):
    # the shipped 5.3 and 5.6 scenes turn shadows off (nothing in a convex room occludes the lamp); with shadows on
    # (the default) the renderer still integrates the lamp exactly (the walls are rectangles: the visible lamp is
    # the lamp minus their shadows, which are empty), so the check judges lightlab's values and they pass
    text = _edit(_shipped_text(case_id), "\nshadows = false", "\nshadows = true")
    records = check_cie171(SceneRun(load_scene(_write(tmp_path, "shadows_on", text)), with_mitsuba=False))
    _lightlab_passes(case_id, records)


def test_a_lamp_a_sphere_may_shadow_sets_lightlabs_values_aside(tmp_path):
    # a small ball hung between 5.3's panel and the floor: lightlab has no exact integral of a rectangle lamp that a
    # sphere and rectangles may both shadow, so some points use its fixed rule, and its record says so (not evaluated)
    text = _edit(_shipped_text("5.3"), "\nshadows = false", "\nshadows = true")
    text += ('\n[[shapes]]\nname = "ball"\ntype = "sphere"\ncenter = [2.0, 1.0, 1.5]\nradius = 0.2\n'
             'bsdf = { type = "lambert", kd = 0.0 }\n')
    records = check_cie171(SceneRun(load_scene(_write(tmp_path, "ball", text)), with_mitsuba=False))
    ll = [r for r in records if r.renderer == "lightlab"]
    assert len(ll) == 1 and ll[0].status.value == "not_evaluated", ll
    assert "fixed" in ll[0].reason and "rule" in ll[0].reason
