"""
Check records
=============

The verdict of one check on one scene: a :class:`CheckRecord`, the ``checks`` entries of
results.json. Every record has a :class:`Status`; only ``pass`` passes. A check that cannot be
evaluated says so (``not_evaluated``, with its reason) and a check that raised says that
(``error``, with the message): neither ever counts as passed.

- :class:`Status`, :class:`CheckRecord`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

__all__ = ["Status", "CheckRecord"]

_FLOAT_MAX = 1.7976931348623157e308


class Status(str, Enum):
    """A record's outcome: pass, fail, not_evaluated (with a reason), error (with the message)."""

    PASS = "pass"
    FAIL = "fail"
    NOT_EVALUATED = "not_evaluated"
    ERROR = "error"


def _finite(x: float | None) -> float | None:
    """A JSON-ready number: infinities capped at the largest float (a z of a zero-variance pixel,
    a ratio over a zero bound); NaN is refused (lightlab never writes a silent NaN)."""
    if x is None:
        return None
    x = float(x)
    if math.isnan(x):
        raise ValueError("a check's figure is NaN")
    return max(-_FLOAT_MAX, min(_FLOAT_MAX, x))


@dataclass(frozen=True)
class CheckRecord:
    """One verdict and its headline figure.

    Attributes
    ----------
    name
        The check's name (a key of :data:`lightlab.checks.registry.REGISTRY`).
    status
        :class:`Status`.
    metric
        What ``value`` measures, in words.
    value, tolerance
        The headline figure and the bound it is judged against (None where there is none).
    unit
        ``value``'s unit ("1" for a relative error, "ratio", "count", "W/m^2", ...).
    renderer
        Whose result is judged: "lightlab", "mitsuba" or "lightlab vs mitsuba".
    detail
        One line for a reader.
    truth
        Where the expected value comes from (a closed form written in the check, the Mitsuba
        reference, ...), and what code it shares with what it judges, if any.
    reason
        Why the check was not evaluated, or the error's message.
    data
        Free-form measurements behind the figure (tables of the report).

    Examples
    --------
    >>> r = CheckRecord.judge("fog", 3e-13, 1e-9, metric="max relative error", truth="closed form")
    >>> r.status.value, r.passed
    ('pass', True)
    >>> CheckRecord.not_evaluated("fog", "needs a camera").passed
    False
    """

    name: str
    status: Status
    metric: str = ""
    value: float | None = None
    tolerance: float | None = None
    unit: str = ""
    renderer: str = "lightlab"
    detail: str = ""
    truth: str = ""
    reason: str | None = None
    data: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """Only ``pass`` passes."""
        return self.status is Status.PASS

    @classmethod
    def judge(cls, name: str, value: float, tolerance: float, passed: bool | None = None, **kw: Any) -> "CheckRecord":
        """A verdict from a figure and its bound: pass when ``value <= tolerance`` (or as ``passed``
        says, for checks whose rule is not a plain bound). A NaN figure fails."""
        if passed is None:
            passed = bool(value <= tolerance) if value is not None and tolerance is not None else False
        if value is not None and math.isnan(float(value)):
            passed = False
            kw["detail"] = (kw.get("detail", "") + "; the figure is NaN").lstrip("; ")
            value = None
        return cls(name, Status.PASS if passed else Status.FAIL, value=value, tolerance=tolerance, **kw)

    @classmethod
    def not_evaluated(cls, name: str, reason: str, **kw: Any) -> "CheckRecord":
        """A check that could not be evaluated, and why."""
        return cls(name, Status.NOT_EVALUATED, metric=kw.pop("metric", "not evaluated"), reason=reason, **kw)

    @classmethod
    def error(cls, name: str, message: str, **kw: Any) -> "CheckRecord":
        """A check whose evaluation raised."""
        return cls(name, Status.ERROR, metric=kw.pop("metric", "error"), reason=message, **kw)

    def to_dict(self) -> dict:
        """JSON-ready fields (``passed`` is ``status == "pass"``)."""
        return {"name": self.name, "status": self.status.value, "passed": self.passed, "metric": self.metric,
                "value": _finite(self.value), "tolerance": _finite(self.tolerance), "unit": self.unit,
                "renderer": self.renderer, "detail": self.detail, "truth": self.truth, "reason": self.reason,
                "data": self.data}
