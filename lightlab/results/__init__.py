"""
Results
=======

The versioned results document of a validation run (``results.json``): measured first, published
second. The HTML report is built from it alone (:mod:`lightlab.report`), so a run can be re-published
with ``lightlab report --from DIR/results.json``. Every document lightlab writes is checked against
the schema before it is written (:func:`write_results`: nothing is written when it fails) and every
document it reads is checked after reading (:func:`read_results`). The package also holds the run
that measures it (:mod:`lightlab.results.measure`), the benchmark (:mod:`lightlab.results.bench`)
and the environment record (:mod:`lightlab.results.environment`). May import every layer up to and
including :mod:`lightlab.checks`; only the report and the CLI import it.

Schema version 2
----------------

Described twice, kept in agreement by the tests: :mod:`lightlab.results.schema` (a ``TypedDict``
per part) and the JSON Schema (draft 2020-12) ``results.schema.json`` shipped with the package.
The top level has exactly these keys (no others)::

    {"version": 2,
     "created": ISO-8601 UTC time of the run,
     "environment": {"lightlab", "python", "platform", "cpu", "cpu_count", "packages", "mitsuba",
                     "llvm", "usable_variants", "preferred_variant", "ok", "fix", "warnings"},
     "options": {"quick", "refresh", "variant", "scenes", "left_out": [{"scene", "why"}],
                 "threads"?, "variant_used"? (where Mitsuba ran), "sections"?},
     "summary": {"checks", "passed", "failed", "not_evaluated", "error", "verdict": "pass"|"fail",
                 "scenes", "analytic_only"},
     "scenes": [{"name", "description", "declared_checks": [check names], "checks": [check record],
                 "images": [{"camera", "lightlab", "lightlab_s", and where Mitsuba rendered the
                             reference "mitsuba", "diff", "z", "mitsuba_s", "reference",
                             "reference_spp", "passed", "rejected", "total", "allowed", "alpha",
                             "max_z", "rel_l2", "max_rel", "relmse", "spp"}],
                 "probes": [{"name", "quantity", "test", "reference", "rel_error", "z", "passed",
                             "method", "ratio"}],
                 "notes": [str], "analytic_only": reason or null,
                 "timings": {"lightlab_s", "mitsuba_s", "wall_s", "validation_s"},
                 "spectral"?, "spectral_info"? (spectral scenes), "error_vs_time"? (benchmark)}],
     "energy": [{"brdf", "params", "angles_deg", "albedo", "albedo_error_estimate", "max_albedo",
                 "argmax_deg", "hemispherical_albedo", "reciprocity_error", "min_value", "min_at",
                 "verdict": "conserving"|"gains energy", "excess", "seconds",
                 "used_by"?: [{"scene", "surface"}] (a scene's BRDF), "note"? (a spectral colour)}],
     "stability": {"cases": [{"group", "name", "quantity", "lightlab", "truth", "mitsuba",
                              "lightlab_rel_error", "mitsuba_rel_error", "tolerance",
                              "verdict": "ok"|"fail"|"data", "overflow", "finding", "extra": {...}}],
                   "summary": {"cases", "ok", "failed", "data", "groups", "findings", "mitsuba",
                               "seconds"},
                   "selection"?: {"features": [{"feature", "scenes", "case_sets"}],
                                  "case_sets": [{"name", "description", "kind", "selected_by",
                                                 "cases"}]} (the cases of the scenes' features)},
     "colour": {"observer", "white_point_xy", "K_m", "K_D65", "checks": [check record],
                "items": [{"scene", "element", "kind", "label", "source", "XYZ", "xy", ...}],
                "photometry": [{"scene", "light", "rows": [{"quantity", "radiometric",
                                "radiometric_unit", "photometric", "photometric_unit", "basis"}]}],
                "quantities": [{"radiometric", "symbol", "unit", "photometric",
                                "photometric_symbol", "photometric_unit"}]},
     "phases": {"scenes_s", "energy_s", "stability_s", "colour_s", "error_vs_time_s", "total_s"},
     "white_furnace"?: [{"brdf", "params", "theta_deg", "mitsuba", "standard_error", "lightlab",
                         "z", "passed", "spp"}]                       (where Mitsuba ran),
     "error_vs_time"?: {"metric", "case", "lightlab": [{"samples", "seconds", "error"}],
                        "mitsuba": [{"spp", "seconds", "error", "seeds"}], "target", "threshold"}
                                                                      (where the benchmark ran)}

(``?``: optional.) A check record (``scenes[].checks[]`` and ``colour.checks[]``) has exactly::

    {"name", "status": "pass"|"fail"|"not_evaluated"|"error", "passed": status == "pass",
     "metric", "value": number|null, "tolerance": number|null, "unit", "renderer", "detail",
     "truth", "reason": str|null, "data": {...free-form...}}

Artefact paths in ``images`` are relative to the folder holding results.json. The top level,
``summary`` and check records admit no unknown key; other parts require their keys and take
additions; ``data``, ``extra``, ``spectral_info``, the environment's probes and the benchmark's
curves are free-form.

Numbers: one rule
-----------------

Finite floats are written as JSON numbers; **NaN and +-inf are refused** (:func:`jsonable` raises
``ValueError`` naming the JSON path: it is a bug). lightlab promises never to emit inf or a silent
NaN, so a producer that can meet an unbounded value (the z of a zero-variance pixel, a ratio over
a zero bound, a truth beyond the float range) caps it itself at the largest float,
+-1.7976931348623157e308 (:data:`FLOAT64_MAX`), or at the float32 maximum 3.4028234663852886e38
(:data:`FLOAT32_MAX`) for float32 renders, and says so where it matters (an ``overflow`` flag);
``null`` only where the schema allows it ("no such value"). Strings standing in for numbers
(``"inf"``, ``"nan"``, ``"1e-400"``) are refused anywhere in the document, as are the ``NaN`` and
``Infinity`` tokens and out-of-range literals (``1e400``) in a file read. The report prints a
capped value as capped ("> 1.8e308 (capped)").

Version 1 documents are refused with one line ("results schema version 1: re-run lightlab report
to get version 2"): their check records lack what version 2 requires (status, truth, reason), which
cannot be recovered from them.

- :data:`SCHEMA_VERSION`, :func:`write_results`, :func:`read_results`, :func:`validate_document`,
  :func:`summarise`, :func:`jsonable`.
"""

from __future__ import annotations

import enum
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.checks.summary import summarise
from lightlab.errors import LightlabError
from lightlab.io import write_text_atomically
from lightlab.results.schema import (FLOAT32_MAX, FLOAT64_MAX, ResultsSchemaError, json_path, parse_json,
                                     validate_document)

__all__ = ["SCHEMA_VERSION", "write_results", "read_results", "validate_document", "summarise", "jsonable",
           "ResultsSchemaError", "FLOAT64_MAX", "FLOAT32_MAX"]

SCHEMA_VERSION = 2
"""Version of the results document."""


def jsonable(value: Any, _path: tuple = ()) -> Any:
    """Plain JSON values: numpy scalars and arrays to Python, enums to their values, paths to
    strings; NaN and +-inf refused (the module's one rule for numbers).

    Raises
    ------
    ValueError
        A NaN or infinite float, or a value JSON cannot hold, with its JSON path.

    Examples
    --------
    >>> import numpy as np
    >>> jsonable({"a": np.float64(1.5), "b": [1.7976931348623157e308], "c": np.arange(2)})
    {'a': 1.5, 'b': [1.7976931348623157e308], 'c': [0, 1]}
    >>> jsonable({"s": [{"z": np.inf}]})
    Traceback (most recent call last):
    ...
    lightlab.results.schema.ResultsSchemaError: s[0].z: inf is not JSON data lightlab writes (NaN and +-inf are refused; cap unbounded values at +-1.7976931348623157e+308)
    """
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, enum.Enum):
        return jsonable(value.value, _path)
    if isinstance(value, str):
        return str(value)
    if isinstance(value, dict):
        return {str(k): jsonable(v, _path + (str(k),)) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, _path + (i,)) for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), _path)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            raise ResultsSchemaError(json_path(_path), f"{v!r} is not JSON data lightlab writes (NaN and +-inf are "
                                                       f"refused; cap unbounded values at +-{FLOAT64_MAX!r})")
        return v
    if isinstance(value, Path):
        return str(value)
    raise ResultsSchemaError(json_path(_path), f"a {type(value).__name__} is not JSON data")


def write_results(path: Path, doc: dict) -> Path:
    """Check ``doc`` against version 2, then write results.json atomically.

    Raises
    ------
    ResultsSchemaError
        (a ``ValueError``: a bug in a producer) ``doc`` holds a NaN or inf, or does not fit the
        schema: the file, the JSON path and the problem; nothing is written.
    """
    try:
        data = jsonable(doc)
        validate_document(data)
    except ResultsSchemaError as exc:
        raise ResultsSchemaError(exc.path, f"{exc.problem} (results document for {path}; not written)") from exc
    text = json.dumps(data, indent=1, allow_nan=False)
    return write_text_atomically(path, text)


def read_results(path: str | Path) -> dict:
    """Read and check a results document (version 2).

    Raises
    ------
    LightlabError
        One line naming the file: missing or unreadable, not JSON, version 1 or another version,
        or the JSON path and the problem where the document does not fit the schema.
    """
    path = Path(path)
    try:
        doc = parse_json(path.read_text())
    except FileNotFoundError:
        raise LightlabError(f"{path}: no such results file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LightlabError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise LightlabError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict):
        raise LightlabError(f"{path}: not a lightlab results document (top level is not an object)")
    if "version" not in doc:
        raise LightlabError(f"{path}: not a lightlab results document (no 'version')")
    if doc["version"] == 1:
        raise LightlabError(f"{path}: results schema version 1: re-run lightlab report to get version 2")
    if doc["version"] != SCHEMA_VERSION:
        raise LightlabError(f"{path}: results schema version {doc['version']!r}, this lightlab reads "
                            f"{SCHEMA_VERSION}")
    try:
        validate_document(doc)
    except ResultsSchemaError as exc:
        raise LightlabError(f"{path}: not a lightlab results document of version {SCHEMA_VERSION}: {exc}") from None
    return doc
