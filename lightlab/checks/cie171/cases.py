"""
The CIE 171:2006 analytical test cases
======================================

CIE 171:2006, "Test cases to assess the accuracy of lighting computer programs", defines
analytical cases whose reference values follow from closed forms. Each :class:`Case` here holds one
case as the standard states it: the configuration, the measurement points (by the standard's
letters), the exact value at each point (:mod:`lightlab.checks.cie171.exact`), and the standard's
printed table (:class:`Published`, typed in with its table number and where the numbers were
found: the CIE document itself is not held here; the tables were read from their reproductions
in validation reports of other programs).

Which cases direct lighting covers (:data:`LEFT_OUT` says why the others are not shipped):

- 5.2 a point source over a plane, Lambertian (I = 1000 cos(theta) cd) and isotropic (1000 cd);
- 5.3 a 1 m x 1 m Lambertian panel of 1000 cd/m^2 at the centre of a black 4 x 4 x 3 m room's
  ceiling, at wall and floor points;
- 5.4 luminous flux conservation: the flux an isotropic 10,000 lm source at the centre of the
  closed black room sends to its six faces sums to the flux it emits;
- 5.6 diffuse reflection from a uniformly lit Lambertian floor (exitance rho E), modelled as an
  area emitter of luminance rho E / pi: the configuration factors to a wall and to the ceiling;
- 5.7 the same reflection from a wall, with a black box in the way (one reflection, no
  interreflection: the reflector is modelled as an emitter as in 5.6; lightlab integrates the
  box's shadow on the lamp exactly, :mod:`lightlab.render.polygon_shadow`);
- 5.8 the internally reflected component in a closed cube (many bounces): Mitsuba alone, against
  the closed form rho Phi / (S_T (1 - rho)) over the standard's sweep of reflectances (lightlab
  renders direct light only; it gives the direct component the interreflections start from).

The standard's pass criterion (common practice for its analytical cases) is 5 % per point:
:data:`STANDARD_TOLERANCE`.

- :class:`Point`, :class:`Published`, :class:`Case`, :data:`CASES`, :data:`LEFT_OUT`,
  :data:`STANDARD_TOLERANCE`, :func:`printed_precision`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from lightlab.checks.cie171 import exact

__all__ = ["Point", "Published", "Sweep", "Case", "CASES", "room_faces", "SWEEP_58", "interreflected_average", "LEFT_OUT", "STANDARD_TOLERANCE", "printed_precision",
           "ROOM", "FLUX_54_LM"]

STANDARD_TOLERANCE = 0.05
"""Relative deviation from the reference value the standard's analytical cases accept per point
(5 %; the convention of the validation reports that apply CIE 171, e.g. the DAU report on NVIDIA
Iray, 2016)."""

ROOM = (4.0, 4.0, 3.0)
"""The black room of cases 5.3 to 5.7: x, y in [0, 4] m, z in [0, 3] m."""

FLUX_54_LM = 10000.0
"""Luminous flux of case 5.4's isotropic source (lm)."""

_REPRODUCED_IN = ("read from the reproduction in the public CyclesCIEtest repository (engine/cie171/test_cases.py, "
                  "jjathompson4 on GitHub)")
_DAU = ("as reproduced in the DAU report 'Validation of NVIDIA Iray against CIE 171:2006' (2016), read from the "
        "public villa-designer repository (knowledge/lighting/L6-reference-results.json)")


@dataclass(frozen=True)
class Point:
    """A measurement point of a case: the standard's letter, position (m) and receiver normal."""

    name: str
    position: tuple[float, float, float]
    normal: tuple[float, float, float]


@dataclass(frozen=True)
class Published:
    """A case's printed reference table.

    Attributes
    ----------
    values
        The printed value at each point (by letter), in the case's unit.
    decimals
        Decimal places printed (the precision a correct value carries: half a unit of the last
        place); ``decimals_at`` gives the points printed to another number of places.
    table
        Where in the standard, e.g. "CIE 171:2006 Table 12".
    source
        Where the numbers were read (the CIE document is not held here).
    note
        What else to know (an erratum, a corrected table).
    """

    values: dict[str, float]
    decimals: int
    table: str
    source: str
    note: str = ""
    decimals_at: dict[str, int] = field(default_factory=dict)

    def places(self, point: str) -> int:
        """Decimal places printed at ``point``.

        >>> Published({"A": 1.5, "B": 1.25}, 1, "T", "S", decimals_at={"B": 2}).places("B")
        2
        """
        return self.decimals_at.get(point, self.decimals)


@dataclass(frozen=True)
class Sweep:
    """A case's table over a parameter: 5.8's average interreflected illuminance against the
    rooms' reflectance.

    Attributes
    ----------
    parameter, unit
        The swept parameter (its name on the page) and the tabulated value's unit.
    values
        The parameter's values.
    exact
        The exact tabulated value at a parameter value.
    printed
        The standard's printed values as printed (strings: their digits give their precision).
    table, source
        As :class:`Published`.
    """

    parameter: str
    unit: str
    values: tuple[float, ...]
    exact: Callable[[float], float]
    printed: tuple[str, ...]
    table: str
    source: str

    def precision(self, k: int) -> float:
        """Half a unit of the last printed digit of the k-th printed value.

        >>> SWEEP_58.precision(1), SWEEP_58.precision(6)  # "5.48", "104"
        (0.005, 0.5)
        """
        text = self.printed[k]
        return printed_precision(len(text.split(".")[1]) if "." in text else 0)


@dataclass(frozen=True)
class Case:
    """One analytical case of CIE 171:2006.

    Attributes
    ----------
    id
        The id a scene's ``[cie171] case`` names ("5.2-lambertian", "5.3", ...).
    clause, title
        The standard's clause and what it tests.
    points
        The measurement points (the scene's probes, by name).
    exact
        The exact value at a point, in ``unit`` (a closed form of
        :mod:`lightlab.checks.cie171.exact`).
    unit
        "lx", or "%" (E / (rho E_hz) in per cent: the reflector's configuration factor).
    published
        The standard's table, or None with ``published_missing`` saying why.
    configuration
        The configuration in words (the page's caption).
    light
        What the scene's one light must be: (type, position or emitter corners, value) checked by
        :mod:`lightlab.checks.cie171.check`.
    interreflection
        The interreflection the case involves and how the scene models it.
    sweep
        A case tabulated over a parameter rather than over points (5.8: the reflectance).
    exact_seen_from
        For a case with shadows: the exact value at a point with its shadows as seen from another
        point (``exact_seen_from(point, eye)``); renderers test visibility from a point lifted off
        the surface.
    """

    id: str
    clause: str
    title: str
    points: tuple[Point, ...]
    exact: Callable[[Point], float]
    unit: str
    published: Published | None
    configuration: str
    light: dict
    interreflection: str = "none (the room is black)"
    published_missing: str = ""
    faces: tuple[dict, ...] = field(default=())
    exact_seen_from: Callable[[Point, Point], float] | None = None
    sweep: "Sweep | None" = None


def printed_precision(decimals: int) -> float:
    """Half a unit of the last printed place: how far a correctly rounded printed value may lie from
    the exact one.

    >>> printed_precision(2)
    0.005
    """
    return 0.5 * 10.0 ** (-decimals)


UP, DOWN = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)
NORTH = (0.0, 1.0, 0.0)  # the wall y = 0 faces +y, into the room

# ---- 5.2: a point source over a plane ------------------------------------------------------------
_52_XY = {"A": (0.0, 0.0), "B": (0.5, 0.0), "C": (1.0, 0.0), "D": (1.5, 0.0), "E": (0.5, 0.5), "F": (1.0, 0.5),
          "G": (1.5, 0.5), "H": (1.0, 1.0), "I": (1.5, 1.0), "J": (1.5, 1.5)}
_52_POINTS = tuple(Point(k, (x, y, 0.0), UP) for k, (x, y) in _52_XY.items())
_52_H, _52_I = 3.0, 1000.0


def _e52_lambertian(p: Point) -> float:
    r = math.hypot(p.position[0], p.position[1])
    cos = _52_H / math.hypot(_52_H, r)
    return exact.point_illuminance(_52_I * cos, _52_H, r)  # I(theta) = I0 cos(theta)


def _e52_isotropic(p: Point) -> float:
    return exact.point_illuminance(_52_I, _52_H, math.hypot(p.position[0], p.position[1]))


# ---- 5.3: a Lambertian panel in a black room --------------------------------------------------------
_53_L = 1000.0
_53_PANEL = (1.5, 2.5, 1.5, 2.5)  # x1, x2, y1, y2 at z = 3, facing down
_WALL_Z = {"A": 2.75, "B": 2.25, "C": 1.75, "D": 1.25, "E": 0.75, "F": 0.25}
_FLOOR_Y = {"G": 0.25, "H": 0.75, "I": 1.25, "J": 1.75, "K": 2.25, "L": 2.75, "M": 3.25, "N": 3.75}
_53_POINTS = (tuple(Point(k, (2.0, 0.0, z), NORTH) for k, z in _WALL_Z.items())
              + tuple(Point(k, (2.0, y, 0.0), UP) for k, y in _FLOOR_Y.items()))


def _e53(p: Point) -> float:
    x, y, z = p.position
    x1, x2, y1, y2 = _53_PANEL
    if p.normal == UP:  # the floor: the panel is parallel, 3 m above
        F = exact.factor_parallel(x1 - x, x2 - x, y1 - y, y2 - y, ROOM[2] - z)
    else:  # the wall y = 0: the panel's plane z = 3 is perpendicular, 3 - z away; y is the distance from the wall
        F = exact.factor_perpendicular(x1 - x, x2 - x, y1, y2, ROOM[2] - z)
    return math.pi * _53_L * F


# ---- 5.4: luminous flux conservation ----------------------------------------------------------------
_54_I = FLUX_54_LM / (4.0 * math.pi)
_54_SOURCE = (2.0, 2.0, 1.5)


def room_faces(x: float, y: float, z: float) -> tuple[dict, ...]:
    """The six inward-facing faces of the closed room [0, x] x [0, y] x [0, z] (m): name, centre,
    normal and size (along the face's first in-plane axis, then its second, in x, y, z order).

    >>> [f["name"] for f in room_faces(4, 4, 3)], room_faces(4, 4, 3)[2]["size"]
    (['floor', 'ceiling', 'wall_south', 'wall_north', 'wall_west', 'wall_east'], (4.0, 3.0))
    """
    x, y, z = float(x), float(y), float(z)
    return (
        {"name": "floor", "centre": (x / 2, y / 2, 0.0), "normal": UP, "size": (x, y)},
        {"name": "ceiling", "centre": (x / 2, y / 2, z), "normal": DOWN, "size": (x, y)},
        {"name": "wall_south", "centre": (x / 2, 0.0, z / 2), "normal": (0.0, 1.0, 0.0), "size": (x, z)},
        {"name": "wall_north", "centre": (x / 2, y, z / 2), "normal": (0.0, -1.0, 0.0), "size": (x, z)},
        {"name": "wall_west", "centre": (0.0, y / 2, z / 2), "normal": (1.0, 0.0, 0.0), "size": (y, z)},
        {"name": "wall_east", "centre": (x, y / 2, z / 2), "normal": (-1.0, 0.0, 0.0), "size": (y, z)},
    )


_54_FACES = room_faces(*ROOM)
_54_POINTS = tuple(Point(f["name"].replace("_", " "), f["centre"], f["normal"]) for f in _54_FACES)
"""Case 5.4's probes: each face's centre, named after the face ("wall south" on the face wall_south)."""


def _e54(p: Point) -> float:
    h = math.dist(p.position, _54_SOURCE)  # a face's centre lies on the perpendicular from the source
    return exact.point_illuminance(_54_I, h, 0.0)


def face_flux_fraction(face: dict, source: tuple[float, float, float] = _54_SOURCE) -> float:
    """The fraction of an isotropic source's flux a face receives: its solid angle from the source
    (default case 5.4's) over 4 pi.

    >>> round(sum(face_flux_fraction(f) for f in _54_FACES), 14)
    1.0
    """
    c, n = face["centre"], face["normal"]
    s = source
    h = abs(sum((s[i] - c[i]) * n[i] for i in range(3)))
    axes = [i for i in range(3) if n[i] == 0.0]  # the face's two in-plane axes, in the order of "size"
    a, b = face["size"]
    u = [s[i] - c[i] for i in axes]
    half = (0.5 * a, 0.5 * b)
    W = exact.solid_angle_rectangle(-half[0] - u[0], half[0] - u[0], -half[1] - u[1], half[1] - u[1], h)
    return W / (4.0 * math.pi)


# ---- 5.6: diffuse reflection from a uniformly lit floor ----------------------------------------------
_56_WALL_Z = {"B": 0.75, "C": 1.25, "D": 1.75, "E": 2.25, "F": 2.75}
_56_POINTS = (tuple(Point(k, (2.0, 0.0, z), NORTH) for k, z in _56_WALL_Z.items())
              + tuple(Point(k, (2.0, y, 3.0), DOWN) for k, y in _FLOOR_Y.items()))


def _e56(p: Point) -> float:
    x, y, z = p.position
    if p.normal == DOWN:  # the ceiling, parallel to the floor 3 m below
        F = exact.factor_parallel(-x, 4.0 - x, -y, 4.0 - y, z)
    else:  # the wall y = 0 meets the floor along y = 0, z = 0: the floor is perpendicular, z away
        F = exact.factor_perpendicular(-x, 4.0 - x, 0.0, 4.0, z)
    return 100.0 * F


# ---- 5.7: diffuse reflection from a wall, with an obstruction ----------------------------------------
BOX_57 = {"y": (2.5, 2.7), "z": (0.0, 1.0)}
"""Case 5.7's black box: the room's full width (x in [0, 4] m), y in [2.5, 2.7] m, z in [0, 1] m."""
_57_FLOOR_Y = {"G": 0.25, "H": 0.75, "I": 1.25, "J": 1.75, "K": 2.25}
_57_POINTS = (tuple(Point(k, (2.0, 0.0, z), NORTH) for k, z in _WALL_Z.items())
              + tuple(Point(k, (2.0, y, 0.0), UP) for k, y in _57_FLOOR_Y.items()))


def shadow_line_57(p: Point) -> float:
    """Height (m) on the reflecting wall y = 4 below which case 5.7's box hides the wall from ``p``.

    A ray from p to the wall point (4, Z) passes over the box only where its height is above the
    box's top z = 1 at both of the box's faces y = 2.5 and y = 2.7 (it is straight, so those are
    its lowest points inside the box); solving for Z at each face gives the line, the box spanning
    the room's width so the visible part of the wall is a rectangle.

    >>> round(shadow_line_57(Point("J", (2.0, 1.75, 0.0), UP)), 12)  # exactly the wall's top: J sees none of it
    3.0
    """
    y0, z0 = p.position[1], p.position[2]
    top = BOX_57["z"][1]
    cuts = []
    for yb in BOX_57["y"]:
        if yb <= y0:
            return math.inf  # the point lies under or beyond the box
        s = (yb - y0) / (4.0 - y0)  # the ray's fraction of the way at the box face
        cuts.append(z0 + (top - z0) / s)
    return max(cuts)


def _e57(p: Point, eye: Point | None = None) -> float:
    """Case 5.7's exact value at ``p``, the box's shadow line as seen from ``eye`` (default p)."""
    x, y, z = p.position
    z_cut = min(max(shadow_line_57(eye or p), 0.0), ROOM[2])
    if p.normal == NORTH:  # the wall y = 0, parallel to the reflecting wall 4 m away
        F = exact.factor_parallel(-x, 4.0 - x, z_cut - z, ROOM[2] - z, 4.0 - y)
    else:  # the floor meets the reflecting wall along y = 4, z = 0: the wall is perpendicular, 4 - y away
        F = exact.factor_perpendicular(-x, 4.0 - x, z_cut, ROOM[2], 4.0 - y)
    return 100.0 * F


# ---- 5.8: the internally reflected component in a closed cube ---------------------------------------
CUBE_58 = 4.0
"""Case 5.8's cube: x, y, z in [0, 4] m, the 10,000 lm isotropic source at its centre."""
_58_SOURCE = (2.0, 2.0, 2.0)
_58_FACES = room_faces(CUBE_58, CUBE_58, CUBE_58)
_58_POINTS = tuple(Point(f["name"].replace("_", " "), f["centre"], f["normal"]) for f in _58_FACES)


def _e58(p: Point) -> float:
    return exact.point_illuminance(_54_I, math.dist(p.position, _58_SOURCE), 0.0)


def interreflected_average(rho: float) -> float:
    """Case 5.8's exact average interreflected illuminance (lx) over the cube's 96 m^2 at
    reflectance ``rho``: each bounce returns rho of the flux, so the surfaces receive rho Phi (1 +
    rho + rho^2 + ...) = rho Phi / (1 - rho) after the direct light, spread over the area S_T.

    >>> round(interreflected_average(0.5), 10)  # 10000 / 96
    104.1666666667
    """
    area = 6.0 * CUBE_58 * CUBE_58
    return rho * FLUX_54_LM / (area * (1.0 - rho))


SWEEP_58 = Sweep("reflectance", "lx", (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95),
                 interreflected_average,
                 ("0", "5.48", "11.6", "26.0", "44.6", "69.4", "104", "156", "243", "417", "937", "1979"),
                 "CIE 171:2006 Table 20", _REPRODUCED_IN + "; the values at 0.2, 0.5 and 0.8 also " + _DAU + " (Table 15)")
"""Case 5.8's table: the average interreflected illuminance against the surfaces' reflectance."""


CASES: dict[str, Case] = {c.id: c for c in (
    Case("5.2-lambertian", "5.2", "Point source over a plane, Lambertian distribution", _52_POINTS, _e52_lambertian,
         "lx",
         Published(dict(zip(_52_XY, (111.11, 105.21, 90.02, 71.11, 99.73, 85.64, 68.06, 74.36, 59.98, 49.39))), 2,
                   "CIE 171:2006 Table 11", _DAU + " (Table 7)"),
         "a point source 3 m above a plane, I(θ) = 1000 cos θ cd, points A to J on the plane",
         {"type": "spot-cosine-1", "position": (0.0, 0.0, _52_H), "direction": DOWN, "cd": _52_I}),
    Case("5.2-isotropic", "5.2", "Point source over a plane, isotropic distribution", _52_POINTS, _e52_isotropic, "lx",
         None, "an isotropic 1000 cd point source 3 m above a plane, the same points A to J",
         {"type": "point", "position": (0.0, 0.0, _52_H), "cd": _52_I},
         published_missing="no printed table for the isotropic distribution was found in the sources held here "
                           "(the reproductions give the Lambertian table and a second, asymmetric photometry)"),
    Case("5.3", "5.3", "Area source: a Lambertian panel on the ceiling", _53_POINTS, _e53, "lx",
         Published(dict(zip("ABCDEFGHIJKLMN", (32.68, 75.09, 81.38, 69.12, 53.41, 39.90, 61.27, 79.18, 95.52, 105.89,
                                               105.89, 95.52, 79.18, 61.27))), 2,
                   "CIE 171:2006 Table 12", _REPRODUCED_IN),
         "a 1 m × 1 m panel of 1000 cd/m² at the centre of the ceiling of a black 4 m × 4 m × 3 m room; points A to F "
         "on a wall's centre line, G to N on the floor's",
         {"type": "area", "corners": _53_PANEL, "z": 3.0, "normal": DOWN, "cd_m2": _53_L}),
    Case("5.4", "5.4", "Luminous flux conservation in a closed black room", _54_POINTS, _e54, "lx", None,
         "an isotropic 10,000 lm source at the centre of a closed black 4 m × 4 m × 3 m room; the flux its six faces "
         "receive must sum to the flux it emits (the probes: each face's centre)",
         {"type": "point", "position": _54_SOURCE, "cd": _54_I},
         published_missing="the standard's reference is the balance itself (received flux = emitted flux, ratio 1), "
                           "judged in the flux table; it prints no point values for this case in the sources held here",
         faces=_54_FACES),
    Case("5.6", "5.6", "Diffuse reflection from a uniformly lit floor", _56_POINTS, _e56, "%",
         Published(dict(zip("BCDEFGHIJKLMN", (35.901, 27.992, 21.639, 16.716, 12.967, 26.80, 30.94, 33.98, 35.57,
                                              35.57, 33.98, 30.94, 26.80))), 2,
                   "CIE 171:2006 Table 17 (scenario 2)", _REPRODUCED_IN,
                   note="the wall points B to F are printed to 3 decimals, the ceiling points to 2",
                   decimals_at=dict.fromkeys("BCDEF", 3)),
         "a 4 m × 4 m Lambertian floor of reflectance ρ under a uniform illuminance E (exitance ρE), modelled as "
         "an emitter of luminance ρE/π; points B to F on a wall, G to N on the ceiling; values E/(ρE) in per cent",
         {"type": "area", "corners": (0.0, 4.0, 0.0, 4.0), "z": 0.0, "normal": UP},
         interreflection="one diffuse reflection, modelled as an emitter of luminance ρE/π (the standard's own "
                         "statement of the case); the receivers are black"),
    Case("5.7", "5.7", "Diffuse reflection from a wall, with an obstruction", _57_POINTS, _e57, "%",
         Published(dict(zip("ABCDEFGHIJK", (16.07, 16.33, 15.40, 13.32, 10.32, 7.08, 3.38, 3.63, 3.01, 0.0, 0.0))), 2,
                   "CIE 171:2006 Table 19, corrected", _DAU + " (Table 14)",
                   note="the standard's printed Table 19 is wrong (I. Ashdown, 'CIE 171:2006 errata', Lighting "
                        "Analysts); these are the corrected values the DAU report uses"),
         "a 4 m × 3 m Lambertian wall lit uniformly (exitance ρE), modelled as an emitter of luminance ρE/π; a black "
         "box across the room (y from 2.5 to 2.7 m, z from 0 to 1 m) in the way; points A to F on the opposite wall, G "
         "to K on the floor; values E/(ρE) in per cent",
         {"type": "area-wall", "corners": (0.0, 4.0, 0.0, 3.0), "y": 4.0, "normal": (0.0, -1.0, 0.0)},
         interreflection="one diffuse reflection, modelled as an emitter as in 5.6; the box and the receivers are "
                         "black", exact_seen_from=_e57),
    Case("5.8", "5.8", "Internally reflected component in a closed cube", _58_POINTS, _e58, "lx", None,
         "an isotropic 10,000 lm source at the centre of a closed 4 m cube of uniform reflectance ρ; the standard "
         "tabulates the average interreflected illuminance ρΦ/(S_T (1 − ρ)) over the 96 m² of its faces; the probes: "
         "each face's centre (direct light)",
         {"type": "point", "position": _58_SOURCE, "cd": _54_I},
         interreflection="many bounces: lightlab renders direct light only, so the interreflected component is "
                         "Mitsuba's alone (path tracing to unbounded depth); lightlab and Mitsuba both give the direct "
                         "component it starts from (the flux balance)",
         published_missing="the standard tabulates the average over the surfaces, not point values (the sweep table)",
         faces=_58_FACES, sweep=SWEEP_58),
)}
"""The shipped cases, by the id a scene's ``[cie171] case`` names."""

LEFT_OUT: dict[str, str] = {
    "5.5": "directional light (sky and sun) on diffuse surfaces through openings: its daylight definitions are not "
           "held here, so its configuration and tables could not be typed in",
    "5.9-5.14": "interreflection with obstructions, daylight factors and measured (experimental) cases: outside "
                "direct lighting",
}
"""The analytical cases not shipped, and why."""
