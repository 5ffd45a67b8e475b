"""
Parameter sweeps
================

``lightlab sweep BRDF --grid exponent=0.1:1e6:log:1000 --grid kd=0,0.2,0.5``: the energy analysis
(:func:`lightlab.checks.energy.engine.analyse_brdf`) of every point of a parameter grid, each point
one unit of work (:mod:`lightlab.execution`), merged into one document sorted by grid position.
Each point records its largest directional albedo, the incidence where it is reached (the worst
direction), the quadrature's error estimate and the verdict (gains energy when the maximum exceeds
1 by more than max(error estimate, ENERGY_TOLERANCE), the rule of ``lightlab energy``).

A grid axis is ``name=start:stop:log:N`` (N values spaced evenly in log), ``name=start:stop:lin:N``
(evenly), or ``name=a,b,c`` (those values, numbers or words such as ``separable``).

- :class:`Axis`, :func:`parse_axis`, :func:`grid_points`, :func:`sweep_units`, :func:`sweep_point`,
  :func:`sweep_document`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lightlab.checks.energy.engine import ENERGY_TOLERANCE, analyse_brdf
from lightlab.errors import LightlabError
from lightlab.execution import Unit
from lightlab.physics.brdfs.user import load_brdf, parse_value

__all__ = ["Axis", "parse_axis", "grid_points", "sweep_units", "sweep_point", "sweep_document", "SWEEP_VERSION"]

SWEEP_VERSION = 1
"""Version of the sweep document's layout (``sweep.json``)."""


@dataclass(frozen=True)
class Axis:
    """One axis of the grid: a parameter's name, its values and how they were spaced."""

    name: str
    values: tuple
    scale: str
    """``"log"``, ``"linear"`` or ``"list"``."""

    def to_dict(self) -> dict:
        return {"name": self.name, "values": list(self.values), "scale": self.scale}


def _number(text: str, where: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise LightlabError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(x):
        raise LightlabError(f"{where}: {text!r} is not a finite number")
    return x


def parse_axis(text: str) -> Axis:
    """``--grid NAME=SPEC``: an axis of the grid.

    Examples
    --------
    >>> parse_axis("exponent=1:1e4:log:5").values
    (1.0, 10.0, 100.0, 1000.0, 10000.0)
    >>> parse_axis("kd=0,0.2,0.5"), parse_axis("masking=separable,height-correlated").values
    (Axis(name='kd', values=(0.0, 0.2, 0.5), scale='list'), ('separable', 'height-correlated'))
    >>> parse_axis("alpha=0:1:log:3")
    Traceback (most recent call last):
    ...
    lightlab.errors.LightlabError: --grid alpha=0:1:log:3: a log axis needs start > 0 and stop > 0
    """
    where = f"--grid {text}"
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name or not spec.strip():
        raise LightlabError(f"{where}: expected NAME=start:stop:log:N, NAME=start:stop:lin:N or NAME=a,b,c")
    parts = spec.split(":")
    if len(parts) == 1:
        values = tuple(parse_value(v.strip()) for v in spec.split(",") if v.strip())
        if not values:
            raise LightlabError(f"{where}: no values")
        if len(set(map(repr, values))) != len(values):
            raise LightlabError(f"{where}: a value repeats")
        return Axis(name, values, "list")
    if len(parts) != 4 or parts[2] not in ("log", "lin", "linear"):
        raise LightlabError(f"{where}: a range is start:stop:log:N or start:stop:lin:N")
    start, stop = _number(parts[0], where), _number(parts[1], where)
    if not parts[3].strip().isdigit() or int(parts[3]) < 1:
        raise LightlabError(f"{where}: N must be a positive whole number, got {parts[3]!r}")
    n = int(parts[3])
    if parts[2] == "log":
        if start <= 0 or stop <= 0:
            raise LightlabError(f"{where}: a log axis needs start > 0 and stop > 0")
        values = np.geomspace(start, stop, n) if n > 1 else np.array([start])
        values[0], values[-1] = start, stop if n > 1 else start  # the end points exactly as written
        return Axis(name, tuple(float(v) for v in values), "log")
    values = np.linspace(start, stop, n) if n > 1 else np.array([start])
    return Axis(name, tuple(float(v) for v in values), "linear")


def grid_points(axes: list[Axis]) -> list[tuple[tuple[int, ...], dict]]:
    """Every point of the grid: (its index on each axis, its parameters), the first axis slowest.

    >>> grid_points([parse_axis("kd=0,1"), parse_axis("exponent=1,8")])[1]
    ((0, 1), {'kd': 0.0, 'exponent': 8.0})
    """
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise LightlabError(f"--grid: the parameter {next(n for n in names if names.count(n) > 1)!r} has two axes")
    return [(index, {a.name: a.values[i] for a, i in zip(axes, index)})
            for index in itertools.product(*(range(len(a.values)) for a in axes))]


def _largest(x: Any) -> float:
    return float(max(x)) if isinstance(x, (list, tuple)) else float(x)


def sweep_point(spec: str, params: dict, angles: list[float] | None) -> dict:
    """One grid point's energy analysis (a unit of work): the BRDF built from ``spec`` and
    ``params`` and analysed at ``angles`` (None: the engine's default sweep of incidences).

    Returns the point's figures: ``max_albedo`` (the largest channel), ``excess`` (max albedo - 1),
    ``argmax_deg`` (the incidence of the maximum: the worst direction), ``error_estimate``,
    ``tolerance`` (max(error estimate, ENERGY_TOLERANCE)), ``verdict``, ``hemispherical_albedo``,
    ``reciprocity_error``, ``min_value`` and, with ``angles``, the albedo curve.

    >>> p = sweep_point("blinn-phong-exact", {"exponent": 100.0}, None)
    >>> p["verdict"], abs(p["max_albedo"] - 1) < 1e-9
    ('conserving', True)
    """
    report = analyse_brdf(load_brdf(spec, params, time_limit_s=None), angles_deg=angles).to_dict()
    error = max(_largest(e) for e in report["albedo_error_estimate"])
    out = {"max_albedo": _largest(report["max_albedo"]), "excess": _largest(report["excess"]),
           "argmax_deg": float(report["argmax_deg"]), "error_estimate": error,
           "tolerance": max(error, ENERGY_TOLERANCE), "verdict": report["verdict"],
           "hemispherical_albedo": _largest(report["hemispherical_albedo"]),
           "reciprocity_error": float(report["reciprocity_error"]), "min_value": _largest(report["min_value"])}
    if angles is not None:
        out["angles_deg"] = report["angles_deg"]
        out["albedo"] = [_largest(a) for a in report["albedo"]]
    return out


def point_id(index: tuple[int, ...], params: dict, axes: list[Axis]) -> str:
    """A grid point's unit id: its position (zero-padded, so ids sort in grid order) and its values.

    >>> point_id((3,), {"exponent": 8.0}, [Axis("exponent", tuple(range(12)), "list")])
    'sweep/03 exponent=8'
    """
    widths = [len(str(len(a.values) - 1)) for a in axes]
    position = ".".join(f"{i:0{w}d}" for i, w in zip(index, widths))
    values = " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())
    return f"sweep/{position} {values}"


def sweep_units(spec: str, axes: list[Axis], fixed: dict, angles: list[float] | None) -> list[tuple[Unit, tuple, dict]]:
    """The units of a sweep, each with its grid index and its grid parameters (``fixed``: the
    ``--param`` values every point shares)."""
    out = []
    for index, params in grid_points(axes):
        out.append((Unit(point_id(index, params, axes), sweep_point, (spec, {**fixed, **params}, angles)), index, params))
    return out


def sweep_document(spec: str, axes: list[Axis], fixed: dict, angles: list[float] | None,
                   records: dict[str, dict], units: list[tuple[Unit, tuple, dict]], execution: dict) -> dict:
    """The sweep's document: the grid, every point (sorted by grid position), the errors, and a
    summary (points, gains, conserving, errors, the worst point). ``execution`` says where it ran
    (and how long: the only figures that change from one run to the next)."""
    points, errors = [], []
    for unit, index, params in units:
        record = records[unit.id]
        if "result" in record:
            points.append({"id": unit.id, "index": list(index), "params": params, **record["result"]})
        else:
            errors.append({"id": unit.id, "index": list(index), "params": params, "error": record["error"]})
    gains = [p for p in points if p["verdict"] != "conserving"]
    worst = max(points, key=lambda p: p["excess"], default=None)
    summary = {"points": len(units), "evaluated": len(points), "gains": len(gains),
               "conserving": len(points) - len(gains), "errors": len(errors),
               "max_excess": worst["excess"] if worst else None, "worst": worst["id"] if worst else None,
               "verdict": ("not evaluated" if not points else "gains energy" if gains else
                           "conserving" if not errors else "incomplete")}
    return {"kind": "lightlab sweep", "version": SWEEP_VERSION, "brdf": spec, "fixed": fixed,
            "grid": [a.to_dict() for a in axes], "angles_deg": angles, "summary": summary, "points": points,
            "errors": errors, "execution": execution}
