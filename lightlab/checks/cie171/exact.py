"""
Exact values of the CIE 171:2006 analytical cases
=================================================

The closed forms the standard's analytical cases rest on, written here from the textbook
derivations and never taken from :mod:`lightlab.physics` (whose laws lightlab's renderer uses):

- a point source over a plane: E = I(theta) cos(theta) / d^2 (the inverse-square and cosine laws),
  :func:`point_illuminance`;
- a uniform Lambertian rectangle: E = pi L F, with F the configuration factor from a differential
  element to the rectangle, built by superposition of the corner rectangles of Siegel & Howell's
  catalogue ("Thermal Radiation Heat Transfer", differential planar element to a parallel
  rectangle, :func:`corner_factor_parallel`, and to a rectangle in a perpendicular plane,
  :func:`corner_factor_perpendicular`), :func:`factor_parallel`, :func:`factor_perpendicular`;
- the solid angle of a rectangle seen from a point (luminous flux received from an isotropic source:
  Phi = I Omega), :func:`corner_solid_angle`, :func:`solid_angle_rectangle`.

The superposition: with the receiver's foot on the emitter's plane at the origin, the rectangle
[x1, x2] x [y1, y2] is the signed sum of four corner rectangles [0, x] x [0, y], each counted with
the signs of x and y (the corner forms are odd in each side length). Where the rectangle lies far to
one side of the foot, the four terms cancel in part: against Lambert's contour formula the relative
error is below 1e-15 at the standard's points, 1e-13 for rectangles within a few metres, and reached
8e-13 on wide random draws (tests/checks/test_cie171.py).

- :func:`point_illuminance`, :func:`corner_factor_parallel`, :func:`corner_factor_perpendicular`,
  :func:`factor_parallel`, :func:`factor_perpendicular`, :func:`corner_solid_angle`,
  :func:`solid_angle_rectangle`.
"""

from __future__ import annotations

import math

__all__ = ["point_illuminance", "corner_factor_parallel", "corner_factor_perpendicular", "factor_parallel",
           "factor_perpendicular", "corner_solid_angle", "solid_angle_rectangle"]


def point_illuminance(I: float, h: float, r: float) -> float:
    """Illuminance (lx) on a plane at height ``h`` (m) below a point source, at horizontal distance
    ``r`` (m) from its foot, from the intensity ``I`` (cd) towards that point: E = I cos(theta) / d^2
    with d^2 = h^2 + r^2 and cos(theta) = h / d.

    Examples
    --------
    Under the source, and 45 degrees off (d^2 = 18 m^2, cos = 1 / sqrt 2):

    >>> point_illuminance(1000.0, 3.0, 0.0)
    111.11111111111111
    >>> round(point_illuminance(1000.0, 3.0, 3.0) * 18 * math.sqrt(2), 9)
    1000.0
    """
    d2 = h * h + r * r
    return I * h / (d2 * math.sqrt(d2))


def corner_factor_parallel(a: float, b: float, c: float) -> float:
    """Configuration factor from a differential element to a parallel rectangle a x b (m) at
    distance ``c`` (m), the element facing it opposite one of its corners.

    Siegel & Howell: with X = a / c and Y = b / c,

    .. math:: F = \\frac{1}{2\\pi}\\left[\\frac{X}{\\sqrt{1+X^2}}\\arctan\\frac{Y}{\\sqrt{1+X^2}}
              + \\frac{Y}{\\sqrt{1+Y^2}}\\arctan\\frac{X}{\\sqrt{1+Y^2}}\\right].

    Odd in ``a`` and in ``b`` (the superposition's signed corners).

    Examples
    --------
    Four unit corners 1 m away make the 2 m square of Lambert's classic example:

    >>> round(4 * corner_factor_parallel(1.0, 1.0, 1.0) * math.pi, 12)
    1.740839502734
    >>> corner_factor_parallel(-1.0, 1.0, 1.0) == -corner_factor_parallel(1.0, 1.0, 1.0)
    True
    """
    X, Y = a / c, b / c
    sx, sy = math.sqrt(1.0 + X * X), math.sqrt(1.0 + Y * Y)
    return (X / sx * math.atan(Y / sx) + Y / sy * math.atan(X / sy)) / (2.0 * math.pi)


def corner_factor_perpendicular(a: float, b: float, c: float) -> float:
    """Configuration factor from a differential element to a rectangle in a perpendicular plane:
    the rectangle spans ``a`` (m) along the line where the planes meet, from the point of that
    line nearest the element, and ``b`` (m) away from the element's plane (into the side its normal
    faces); ``c`` (m) is the element's distance from the rectangle's plane.

    Integrating cos(theta_1) cos(theta_2) / (pi r^2) = y c / (pi (x^2 + y^2 + c^2)^2) over
    [0, a] x [0, b] (Siegel & Howell's element-to-perpendicular-rectangle entry):

    .. math:: F = \\frac{1}{2\\pi}\\left[\\arctan\\frac{a}{c}
              - \\frac{c}{\\sqrt{b^2+c^2}}\\arctan\\frac{a}{\\sqrt{b^2+c^2}}\\right].

    Odd in ``a``; increasing in ``b`` from 0 at b = 0.

    Examples
    --------
    A whole half-plane meeting the element's plane at 1 m (two corners, one each side of the
    foot) is half of the element's hemisphere, F = 1/2:

    >>> round(2 * corner_factor_perpendicular(1e9, 1e9, 1.0), 6)
    0.5
    >>> corner_factor_perpendicular(1.0, 0.0, 1.0)
    0.0
    """
    s = math.sqrt(b * b + c * c)
    return (math.atan(a / c) - c / s * math.atan(a / s)) / (2.0 * math.pi)


def factor_parallel(x1: float, x2: float, y1: float, y2: float, c: float) -> float:
    """Configuration factor from an element to the parallel rectangle [x1, x2] x [y1, y2] (m,
    coordinates from the element's foot on the rectangle's plane) at distance ``c`` (m).

    Examples
    --------
    >>> round(factor_parallel(-1, 1, -1, 1, 1.0) * math.pi, 12)
    1.740839502734
    """
    F = corner_factor_parallel
    return F(x2, y2, c) - F(x1, y2, c) - F(x2, y1, c) + F(x1, y1, c)


def factor_perpendicular(x1: float, x2: float, y1: float, y2: float, c: float) -> float:
    """Configuration factor from an element to the rectangle [x1, x2] x [y1, y2] (m) in a
    perpendicular plane: x along the line where the planes meet (from the point nearest the
    element), y >= 0 away from the element's plane; ``c`` (m) the element's distance from the
    rectangle's plane.

    Examples
    --------
    >>> round(factor_perpendicular(-1e9, 1e9, 0, 1e9, 1.0), 6)
    0.5
    """
    if y1 < 0.0:
        raise ValueError("the rectangle must lie on the front side of the element's plane (y1 >= 0)")
    F = corner_factor_perpendicular
    return F(x2, y2, c) - F(x1, y2, c) - F(x2, y1, c) + F(x1, y1, c)


def corner_solid_angle(a: float, b: float, h: float) -> float:
    """Solid angle (sr) of a rectangle a x b (m) seen from a point at distance ``h`` (m) from its
    plane, opposite one of its corners: Omega = arctan(a b / (h sqrt(a^2 + b^2 + h^2))).

    Examples
    --------
    A cube's face seen from its centre is a sixth of the sphere (four corners):

    >>> round(4 * corner_solid_angle(1.0, 1.0, 1.0) / (4 * math.pi / 6), 14)
    1.0
    """
    return math.atan(a * b / (h * math.sqrt(a * a + b * b + h * h)))


def solid_angle_rectangle(x1: float, x2: float, y1: float, y2: float, h: float) -> float:
    """Solid angle (sr) of the rectangle [x1, x2] x [y1, y2] (m, from the point's foot) seen from a
    point at distance ``h`` (m) from its plane.

    Examples
    --------
    >>> round(solid_angle_rectangle(-1, 1, -1, 1, 1.0) * 6 / (4 * math.pi), 14)
    1.0
    """
    W = corner_solid_angle
    return W(x2, y2, h) - W(x1, y2, h) - W(x2, y1, h) + W(x1, y1, h)
