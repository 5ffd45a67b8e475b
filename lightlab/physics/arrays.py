"""
Array namespace
===============

The few array operations lightlab's formulas are written against, so that one formula runs in
float64 numpy here and, through the Mitsuba bridge's own namespace with the same names, inside
Mitsuba's JIT (a BRDF is written once and runs in both renderers).

- :data:`NUMPY` the numpy implementation (float64 unless the inputs are float32).
- :class:`Vec3` three components of a direction or point, ``x, y, z`` (arrays of one shape).
- :func:`vec3` split an (..., 3) array into a :class:`Vec3`; :func:`dot`, :func:`length`.
- :func:`float_dtype` the working precision of lightlab's float64 / float32 modes, checked;
  :func:`as_float_array` a value in that precision (clipped to its range, never Inf);
  :func:`float_dtype_of` the precision of an array argument; :func:`float_max`, :func:`float_tiny`.

Precision modes
---------------
Everything numerical in lightlab runs in float64 by default. The renderer and the energy engine
also take ``dtype=np.float32``: then every array is float32 and every constant enters as a Python
float (numpy >= 2 keeps ``float32 array * python float`` in float32, where a ``np.float64``
scalar or a float64 array would silently promote the whole expression to float64). A parameter
beyond float32's range enters as the largest float32 (:func:`as_float_array`), and results are
capped there: never Inf, never NaN.

A namespace offers ``sqrt, exp, log1p, power, maximum, minimum, where, abs, clip, erf, sin, cos, pi``;
nothing else may be assumed by a formula that must also run in Mitsuba (built-in lobes and portable
user BRDFs, :mod:`lightlab.physics.brdfs.user`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "FLOAT64_MAX",
    "FLOAT32_MAX",
    "NumpyNamespace",
    "NUMPY",
    "Vec3",
    "dot_rows",
    "norm_rows",
    "max_abs_rows",
    "vec3",
    "dot",
    "length",
    "FLOAT_DTYPES",
    "float_dtype",
    "float_dtype_of",
    "as_float_array",
    "float_max",
    "float_tiny",
]

FLOAT64_MAX = 1.7976931348623157e308
"""The largest float64: where lightlab caps a value beyond range (it never writes inf)."""
FLOAT32_MAX = 3.4028234663852886e38
"""The largest float32: the cap of float32 renders and of values written to float32 EXR files."""

FLOAT_DTYPES = (np.dtype(np.float64), np.dtype(np.float32))
"""The working precisions lightlab supports: float64 (the default) and float32."""


def float_dtype(dtype: Any) -> np.dtype:
    """The working precision ``dtype`` names, checked: float64 or float32, else a ValueError.

    Accepts ``np.float64``, ``np.float32``, their ``np.dtype`` and names (``"float32"``, ``float``).

    Examples
    --------
    >>> float_dtype(np.float32), float_dtype("float64")
    (dtype('float32'), dtype('float64'))
    >>> float_dtype(np.float16)
    Traceback (most recent call last):
    ...
    ValueError: dtype must be numpy.float64 or numpy.float32, got float16
    """
    if dtype is None or isinstance(dtype, (bool, np.bool_)):
        raise ValueError(f"dtype must be numpy.float64 or numpy.float32, got {dtype!r}")
    try:
        dt = np.dtype(dtype)
    except (TypeError, ValueError):
        raise ValueError(f"dtype must be numpy.float64 or numpy.float32, got {dtype!r}") from None
    if dt not in FLOAT_DTYPES:
        raise ValueError(f"dtype must be numpy.float64 or numpy.float32, got {dt.name if dt.isnative else dt.str}")
    return dt


def float_dtype_of(a: Any) -> np.dtype:
    """float32 for a float32 array or scalar, float64 for anything else (lists, ints, floats).

    How lightlab's helpers follow the precision of the arrays they are handed.

    Examples
    --------
    >>> float_dtype_of(np.zeros(2, np.float32)), float_dtype_of([1, 2])
    (dtype('float32'), dtype('float64'))
    """
    dt = getattr(a, "dtype", None)
    return FLOAT_DTYPES[1] if dt == FLOAT_DTYPES[1] else FLOAT_DTYPES[0]


def float_max(dtype: Any) -> float:
    """The largest finite number of the precision (1.8e308, 3.4e38), as a Python float."""
    return float(np.finfo(dtype).max)


def float_tiny(dtype: Any) -> float:
    """The smallest positive normal number of the precision (2.2e-308, 1.2e-38), as a Python float."""
    return float(np.finfo(dtype).tiny)


def as_float_array(x: Any, dtype: Any = np.float64) -> np.ndarray:
    """``x`` as an array of the precision, finite values clipped to its range.

    float64: exactly ``np.asarray(x, dtype=np.float64)``. float32: values beyond +-3.4e38 become
    +-3.4e38 (not Inf), values below its smallest subnormal (1.4e-45) round to 0.

    Examples
    --------
    >>> as_float_array([1e39, -2.0, 1e-50], np.float32).tolist()
    [3.4028234663852886e+38, -2.0, 0.0]
    """
    dt = float_dtype(dtype)
    if isinstance(x, np.ndarray) and x.dtype == dt:
        return x
    if dt == FLOAT_DTYPES[0]:
        return np.asarray(x, dtype=dt)
    big = float_max(dt)
    a = np.asarray(x, dtype=np.float64)
    return np.clip(a, -big, big).astype(dt)


class NumpyNamespace:
    """numpy as an array namespace for lightlab's formulas.

    Examples
    --------
    >>> NUMPY.where(NUMPY.maximum(np.array([-1.0, 2.0]), 0.0) > 0, 1.0, 0.0)
    array([0., 1.])
    """

    name = "numpy"
    pi = math.pi
    sqrt = staticmethod(np.sqrt)
    exp = staticmethod(np.exp)
    power = staticmethod(np.power)
    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)
    where = staticmethod(np.where)
    abs = staticmethod(np.abs)
    clip = staticmethod(np.clip)
    log1p = staticmethod(np.log1p)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)

    @staticmethod
    def erf(x: Any) -> np.ndarray:
        """Error function, elementwise (float64, |error| < 1e-15 via ``math.erf``)."""
        x = np.asarray(x, dtype=float)
        return np.vectorize(math.erf, otypes=[x.dtype])(x) if x.ndim else np.asarray(math.erf(float(x)))


NUMPY = NumpyNamespace()
"""The default namespace: numpy."""


class Vec3(NamedTuple):
    """Components of a 3-vector (each an array of one common shape).

    Examples
    --------
    >>> v = vec3(np.array([[1.0, 2.0, 2.0]]))
    >>> float(length(v)[0])
    3.0
    """

    x: Any
    y: Any
    z: Any


def vec3(a: Any) -> Vec3:
    """Split an (..., 3) array into its components.

    Parameters
    ----------
    a
        Array of shape (..., 3).

    Returns
    -------
    Vec3
        ``a[..., 0], a[..., 1], a[..., 2]``.

    Examples
    --------
    >>> float(vec3(np.array([0.0, 0.0, 1.0])).z)
    1.0
    """
    a = np.asarray(a)
    if a.shape[-1:] != (3,):
        raise ValueError(f"expected an array of shape (..., 3), got {a.shape}")
    return Vec3(a[..., 0], a[..., 1], a[..., 2])


def dot(a: Vec3, b: Vec3) -> Any:
    """Dot product of two :class:`Vec3`.

    Examples
    --------
    >>> float(dot(Vec3(1.0, 2.0, 3.0), Vec3(4.0, 5.0, 6.0)))
    32.0
    """
    return a.x * b.x + a.y * b.y + a.z * b.z


def length(a: Vec3, xp: Any = NUMPY) -> Any:
    """Euclidean length of a :class:`Vec3`.

    Examples
    --------
    >>> float(length(Vec3(3.0, 4.0, 0.0)))
    5.0
    """
    return xp.sqrt(dot(a, a))


def dot_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products over the last axis (length 3) of two arrays, ``a0 b0 + a1 b1 + a2 b2``.

    The same sums, in the same order, as ``np.sum(a * b, axis=-1)`` (numpy adds a length-3 axis
    left to right), about 5x faster on (N, 3) arrays: a reduction over a short last axis costs
    numpy a loop per row, the three products are three whole-array passes.

    Examples
    --------
    >>> a = np.array([[1.0, 2.0, 3.0], [0.1, 0.2, 0.3]])
    >>> bool(np.array_equal(dot_rows(a, a), np.sum(a * a, axis=-1)))
    True
    """
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def norm_rows(a: np.ndarray) -> np.ndarray:
    """Euclidean lengths over the last axis (length 3): ``sqrt(dot_rows(a, a))``, the value of
    ``np.linalg.norm(a, axis=-1)``.

    Examples
    --------
    >>> norm_rows(np.array([[3.0, 4.0, 0.0]])).tolist()
    [5.0]
    """
    return np.sqrt(dot_rows(a, a))


def max_abs_rows(a: np.ndarray) -> np.ndarray:
    """Largest absolute component over the last axis (length 3), ``np.max(np.abs(a), axis=-1)``.

    Examples
    --------
    >>> max_abs_rows(np.array([[1.0, -5.0, 2.0]])).tolist()
    [5.0]
    """
    m = np.abs(a)
    return np.maximum(np.maximum(m[..., 0], m[..., 1]), m[..., 2])

