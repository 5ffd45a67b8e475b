"""
Results
=======

The versioned results document of a validation run (``results.json``): measured first, published
second. The HTML report is built from it alone (:mod:`lightlab.report`), so a run can be re-published
with ``lightlab report --from DIR/results.json``.

Schema version 1 (top level)::

    {"version": 1, "created": ISO-8601 UTC, "environment": {doctor's fields}, "options": {...},
     "summary": {"passed": n, "failed": n, "analytic_only": n},
     "scenes": [{"name", "description", "checks": [CheckResult...], "timings": {"lightlab_s",
                 "mitsuba_s"}, "images": [{"camera", "lightlab", "mitsuba", "diff", "z", ...}],
                 "probes": [...], "analytic_only": reason or null, "notes": [...]}],
     "energy": [{"brdf", "params", "angles_deg", "albedo", "verdict", ...}],
     "phases": {"scenes_s", "references_s", "energy_s"}}

Artefact paths in ``images`` are relative to the folder holding results.json.

- :data:`SCHEMA_VERSION`, :func:`write_results`, :func:`read_results`, :func:`summarise`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from lightlab.errors import LightlabError
from lightlab.io import write_text_atomically

__all__ = ["SCHEMA_VERSION", "write_results", "read_results", "summarise", "jsonable"]

SCHEMA_VERSION = 1
"""Version of the results document."""

REQUIRED = ("version", "created", "environment", "summary", "scenes", "energy")


def jsonable(value: Any) -> Any:
    """Plain JSON values: numpy scalars and arrays to Python, non-finite floats to strings.

    Examples
    --------
    >>> import numpy as np
    >>> jsonable({"a": np.float64(1.5), "b": [np.inf], "c": np.arange(2)})
    {'a': 1.5, 'b': ['inf'], 'c': [0, 1]}
    """
    import numpy as np

    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(value, Path):
        return str(value)
    return value


def summarise(scenes: list[dict], colour_checks: list[dict] | None = None) -> dict:
    """Passed/failed counts over every scene's checks and the published colour values (``colour.checks``).

    Examples
    --------
    >>> summarise([{"checks": [{"passed": True}, {"passed": False}], "analytic_only": None}])
    {'passed': 1, 'failed': 1, 'analytic_only': 0}
    >>> summarise([], [{"passed": True}])["passed"]
    1
    """
    checks = [c for s in scenes for c in s["checks"]] + list(colour_checks or [])
    passed = sum(1 for c in checks if c["passed"])
    failed = sum(1 for c in checks if not c["passed"])
    return {"passed": passed, "failed": failed, "analytic_only": sum(1 for s in scenes if s.get("analytic_only"))}


def write_results(path: Path, doc: dict) -> Path:
    """Write results.json atomically."""
    text = json.dumps(jsonable(doc), indent=1)

    return write_text_atomically(path, text)


def read_results(path: str | Path) -> dict:
    """Read and check a results document.

    Raises
    ------
    LightlabError
        Missing or unreadable file, not JSON, a missing key, or another schema version.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise LightlabError(f"{path}: no such results file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LightlabError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise LightlabError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict):
        raise LightlabError(f"{path}: not a lightlab results document (top level is not an object)")
    if "version" in doc and doc["version"] != SCHEMA_VERSION:
        raise LightlabError(f"{path}: results schema version {doc['version']!r}, this lightlab reads {SCHEMA_VERSION}")
    for key in REQUIRED:
        if key not in doc:
            raise LightlabError(f"{path}: not a lightlab results document (no '{key}')")
    if not isinstance(doc["scenes"], list) or not isinstance(doc["energy"], list):
        raise LightlabError(f"{path}: 'scenes' and 'energy' must be lists")
    for i, scene in enumerate(doc["scenes"]):
        if not isinstance(scene, dict) or not isinstance(scene.get("name"), str) or not isinstance(scene.get("checks"), list):
            raise LightlabError(f"{path}: scenes[{i}] needs a 'name' and a list of 'checks'")
        for j, check in enumerate(scene["checks"]):
            if not isinstance(check, dict) or not isinstance(check.get("passed"), bool) or "name" not in check:
                raise LightlabError(f"{path}: scenes[{i}].checks[{j}] needs a 'name' and a boolean 'passed'")
    return doc
