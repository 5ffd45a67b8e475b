"""
Results schema
==============

The parts of the results document (version 2) as :class:`~typing.TypedDict` types, and the check
of a document against the JSON Schema (draft 2020-12) shipped beside this module,
``results.schema.json``. The two describe the same document: :data:`DEFINITIONS` maps each
``$defs`` name of the file (and ``"Document"``, the top level) to its type here, and the tests
compare their keys (required and optional) so that they cannot drift. :data:`CLOSED` names the
parts that admit no unknown key (the file's ``additionalProperties: false``); the other parts
require their keys but take additions (free-form ``data``/``extra`` objects and measurement blobs).

This is the only module that imports ``jsonschema``. (No ``from __future__ import annotations`` here:
the TypedDicts' ``NotRequired`` keys must be seen at class creation.)

- :func:`validate_document` the one check (raises :class:`ResultsSchemaError`: the JSON path and
  the problem, one line); :func:`parse_json` reads JSON text keeping NaN/Infinity tokens and
  out-of-range numbers visible to that check; :func:`load_schema`, :data:`SCHEMA_FILE`.
- :data:`FLOAT64_MAX`, :data:`FLOAT32_MAX` the capped values.
"""

import functools
import json
import math
import re
from pathlib import Path
from typing import Any, Literal, NotRequired, TypedDict

from lightlab.physics.arrays import FLOAT32_MAX, FLOAT64_MAX

__all__ = ["SCHEMA_FILE", "DEFINITIONS", "CLOSED", "FLOAT64_MAX", "FLOAT32_MAX", "ResultsSchemaError",
           "load_schema", "validate_document", "parse_json", "json_path", "Document", "CheckRecord", "Summary"]

SCHEMA_FILE = Path(__file__).with_name("results.schema.json")
"""The JSON Schema of version 2 (package data)."""




# -- the parts ------------------------------------------------------------------------------------

class Environment(TypedDict):
    """``environment``: lightlab doctor's fields (``mitsuba`` and ``llvm`` are the probes' objects)."""

    lightlab: str
    python: str
    platform: str
    cpu: str
    cpu_count: int
    packages: dict[str, str | None]
    mitsuba: dict[str, Any]
    llvm: dict[str, Any]
    usable_variants: list[str]
    preferred_variant: str | None
    ok: bool
    fix: str | None
    warnings: list[str]


class LeftOut(TypedDict):
    """``options.left_out[]``: what the run left out, and why: a scene ``--quick`` left out, a global
    section a report of given scenes did not run (``scene`` is the section's label, ``why`` what ran
    instead and how to add it), or a scene BRDF the energy engine could not analyse."""

    scene: str
    why: str


class Options(TypedDict):
    """``options``: how the run was asked for."""

    quick: bool
    refresh: bool
    variant: str | None
    scenes: list[str]
    left_out: list[LeftOut]
    threads: NotRequired[int | None]
    variant_used: NotRequired[str]
    sections: NotRequired[list[str]]
    """The global sections the run measured (lightlab.results.measure.GLOBAL_SECTIONS)."""


class Summary(TypedDict):
    """``summary``: counts over every check record (``scenes[].checks`` and ``colour.checks``)."""

    checks: int
    passed: int
    failed: int
    not_evaluated: int
    error: int
    verdict: Literal["pass", "fail"]
    scenes: int
    analytic_only: int


class CheckRecord(TypedDict):
    """``scenes[].checks[]`` and ``colour.checks[]``: one verdict; ``passed`` is ``status == "pass"``."""

    name: str
    status: Literal["pass", "fail", "not_evaluated", "error"]
    passed: bool
    metric: str
    value: float | None
    tolerance: float | None
    unit: str
    renderer: str
    detail: str
    truth: str
    reason: str | None
    data: dict[str, Any]


class Image(TypedDict):
    """``scenes[].images[]``: one camera; artefact paths relative to the folder of results.json."""

    camera: str
    lightlab: str
    lightlab_s: float | None
    mitsuba: NotRequired[str]
    diff: NotRequired[str]
    z: NotRequired[str]
    mitsuba_s: NotRequired[float | None]
    reference: NotRequired[str]
    reference_spp: NotRequired[int]
    passed: NotRequired[bool]
    rejected: NotRequired[int]
    total: NotRequired[int]
    allowed: NotRequired[int]
    alpha: NotRequired[float]
    max_z: NotRequired[float]
    rel_l2: NotRequired[float]
    max_rel: NotRequired[float]
    relmse: NotRequired[float]
    spp: NotRequired[int]
    tests: NotRequired[list[dict[str, Any]]]
    """The comparison's tests (per pixel, mean bias, lit mean bias, dispersion): name, statistic,
    threshold, passed, description, count, estimate, std_error."""


class Probe(TypedDict):
    """``scenes[].probes[]``: one probe quantity against Mitsuba."""

    name: str
    quantity: str
    test: list[float]
    reference: list[float]
    rel_error: float
    z: float | None
    passed: bool
    method: str
    ratio: float


class Timings(TypedDict):
    """``scenes[].timings``: seconds."""

    lightlab_s: float | None
    mitsuba_s: float | None
    wall_s: float


class Scene(TypedDict):
    """``scenes[]``: one scene."""

    name: str
    description: str
    declared_checks: list[str]
    checks: list[CheckRecord]
    images: list[Image]
    probes: list[Probe]
    notes: list[str]
    analytic_only: str | None
    timings: Timings
    spectral: NotRequired[bool]
    spectral_info: NotRequired[dict[str, Any]]
    error_vs_time: NotRequired[dict[str, Any]]


class EnergyUse(TypedDict):
    """``energy[].used_by[]``: a scene surface with this BRDF."""

    scene: str
    surface: str


class EnergyRow(TypedDict):
    """``energy[]``: one BRDF of the energy table (albedo values: a number, or RGB lists). A row of a
    scene's BRDF (a report of given scenes) has ``used_by``, every surface with that BRDF; a row of
    the built-in table has none (or the surfaces of the run equal to it). ``note``: how a spectral
    colour was analysed."""

    brdf: str
    params: dict[str, Any]
    angles_deg: list[float]
    albedo: list[float | list[float]]
    albedo_error_estimate: list[float | list[float]]
    max_albedo: float | list[float]
    argmax_deg: float
    hemispherical_albedo: float | list[float]
    reciprocity_error: float
    min_value: float
    min_at: dict[str, float]
    verdict: Literal["conserving", "gains energy"]
    excess: float
    seconds: float
    used_by: NotRequired[list[EnergyUse]]
    note: NotRequired[str]


class StabilityCase(TypedDict):
    """``stability.cases[]``: one extreme case (``extra`` is free-form)."""

    group: str
    name: str
    quantity: str
    lightlab: float | None
    truth: float | None
    mitsuba: float | None
    lightlab_rel_error: float | None
    mitsuba_rel_error: float | None
    tolerance: float | None
    verdict: Literal["ok", "fail", "data"]
    overflow: bool
    finding: str
    extra: dict[str, Any]


class StabilitySummary(TypedDict):
    """``stability.summary``."""

    cases: int
    ok: int
    failed: int
    data: int
    groups: dict[str, int]
    findings: list[str]
    mitsuba: str
    seconds: float


class StabilityFeature(TypedDict):
    """``stability.selection.features[]``: a feature of the run's scenes and the case sets it selects
    (empty: it has no stability cases of its own; lightlab.checks.stability.FEATURE_CASES)."""

    feature: str
    scenes: list[str]
    case_sets: list[str]


class StabilityCaseSet(TypedDict):
    """``stability.selection.case_sets[]``: a case set that ran, the features that selected it, and
    how many of its cases ran (0: Mitsuba skipped or unusable)."""

    name: str
    description: str
    kind: Literal["float64", "float32", "mitsuba"]
    selected_by: list[str]
    cases: int


class StabilitySelection(TypedDict):
    """``stability.selection``: why each case of a report of given scenes ran."""

    features: list[StabilityFeature]
    case_sets: list[StabilityCaseSet]


class Stability(TypedDict):
    """``stability``: the extreme-case suite; ``selection`` where the scenes' features chose the
    cases (absent: the full suite ran)."""

    cases: list[StabilityCase]
    summary: StabilitySummary
    selection: NotRequired[StabilitySelection]


class ColourItem(TypedDict):
    """``colour.items[]``: one light or surface colour of the run."""

    scene: str
    element: str
    kind: str
    label: str
    source: str
    XYZ: list[float]
    xy: list[float]
    rgb: NotRequired[list[float]]
    min_rgb: NotRequired[float]
    inside_srgb: NotRequired[bool]
    distance_xy: NotRequired[float]


class PhotometryRow(TypedDict):
    """``colour.photometry[].rows[]``."""

    quantity: str
    radiometric: float
    radiometric_unit: str
    photometric: float
    photometric_unit: str
    basis: str


class Photometry(TypedDict):
    """``colour.photometry[]``: one light's radiometric and photometric values."""

    scene: str
    light: str
    rows: list[PhotometryRow]


class Quantity(TypedDict):
    """``colour.quantities[]``: a radiometric quantity and its photometric counterpart."""

    radiometric: str
    symbol: str
    unit: str
    photometric: str
    photometric_symbol: str
    photometric_unit: str


class Colour(TypedDict):
    """``colour``: colours and photometry of the run's scenes; ``checks`` against published values."""

    observer: str
    white_point_xy: list[float]
    K_m: float
    K_D65: float
    checks: list[CheckRecord]
    items: list[ColourItem]
    photometry: list[Photometry]
    quantities: list[Quantity]


class FurnaceRow(TypedDict):
    """``white_furnace[]``: one viewing angle of the white furnace."""

    brdf: str
    params: dict[str, Any]
    theta_deg: float
    mitsuba: float
    standard_error: float
    lightlab: float
    z: float
    passed: bool
    spp: int


class Audit(TypedDict):
    """``audit[]``: the sampling audit of a BRDF named with ``lightlab report --brdf`` that has
    ``sample`` and ``pdf`` (:meth:`lightlab.checks.audit.BRDFAudit.to_dict`; ``incidences[]`` hold
    the figures and each test's verdict and one-line detail)."""

    brdf: str
    params: dict[str, Any]
    samples: int
    seed: int
    passed: bool
    incidences: list[dict[str, Any]]


class CurvePoint(TypedDict):
    """``error_vs_time.lightlab[]`` / ``.mitsuba[]``: one point of a curve."""

    seconds: float
    error: float | None
    samples: NotRequired[int | None]
    spp: NotRequired[int]
    seeds: NotRequired[Any]


class ErrorVsTime(TypedDict):
    """``error_vs_time``: the energy table's error against run time (only where the benchmark ran)."""

    metric: str
    case: str
    lightlab: list[CurvePoint]
    mitsuba: list[CurvePoint]
    target: Any
    threshold: Any


class Phases(TypedDict):
    """``phases``: wall time of each phase of the run, in seconds."""

    scenes_s: float
    energy_s: float
    stability_s: float
    colour_s: float
    error_vs_time_s: float
    total_s: float
    selftest_s: NotRequired[float]


class Backend(TypedDict):
    """``execution.backend``: where the units ran (:class:`lightlab.execution.Backend`)."""

    kind: Literal["serial", "processes", "dask"]
    workers: int
    address: str | None
    batch: NotRequired[int]


class ExecutionPhase(TypedDict):
    """One phase's units: how many, on how many worker processes, failed, resumed, seconds."""

    phase: str
    units: int
    worker_processes: int
    failed: int
    resumed: int
    seconds: float
    work_s: NotRequired[float]  # the units' own seconds, summed (on whatever worker ran them)
    slowest: NotRequired[dict[str, Any] | None]  # the longest unit: {"unit": its id, "seconds"}


class Execution(TypedDict):
    """``execution``: where the run's units of work ran (:mod:`lightlab.execution`); like the
    timings, the only part of a document that changes with the backend."""

    backend: Backend
    where: str
    phases: list[ExecutionPhase]


class SelfTest(TypedDict):
    """``selftest``: the planted-fault matrix and each check's smallest detected error
    (:mod:`lightlab.checks.selftest`)."""

    faults: list[dict[str, Any]]
    sensitivity: list[dict[str, Any]]
    summary: dict[str, Any]
    seconds: float


class Document(TypedDict):
    """The whole document (see :mod:`lightlab.results`)."""

    version: Literal[2]
    created: str
    environment: Environment
    options: Options
    summary: Summary
    scenes: list[Scene]
    energy: list[EnergyRow]
    stability: NotRequired[Stability]
    colour: Colour
    phases: Phases
    white_furnace: NotRequired[list[FurnaceRow]]
    audit: NotRequired[list[Audit]]
    brdf_checks: NotRequired[list[CheckRecord]]  # the --brdf BRDFs' verdicts, counted in the summary
    error_vs_time: NotRequired[ErrorVsTime]
    selftest: NotRequired[SelfTest]
    execution: NotRequired[Execution]


DEFINITIONS: dict[str, type] = {
    "Document": Document, "Environment": Environment, "LeftOut": LeftOut, "Options": Options, "Summary": Summary,
    "CheckRecord": CheckRecord, "Image": Image, "Probe": Probe, "Timings": Timings, "Scene": Scene,
    "EnergyRow": EnergyRow, "EnergyUse": EnergyUse, "StabilityCase": StabilityCase,
    "StabilitySummary": StabilitySummary, "Stability": Stability, "StabilityFeature": StabilityFeature,
    "StabilityCaseSet": StabilityCaseSet, "StabilitySelection": StabilitySelection, "ColourItem": ColourItem,
    "PhotometryRow": PhotometryRow, "Photometry": Photometry,
    "Quantity": Quantity, "Colour": Colour, "FurnaceRow": FurnaceRow, "Audit": Audit, "CurvePoint": CurvePoint,
    "ErrorVsTime": ErrorVsTime, "Phases": Phases, "SelfTest": SelfTest, "Backend": Backend,
    "ExecutionPhase": ExecutionPhase, "Execution": Execution,
}
"""``$defs`` name of results.schema.json (``"Document"``: its top level) -> the type here."""

CLOSED = frozenset({"Document", "Summary", "CheckRecord"})
"""The parts that admit no unknown key."""


# -- checking -------------------------------------------------------------------------------------

class ResultsSchemaError(ValueError):
    """A document that is not a valid version-2 results document: ``path`` (a JSON path such as
    ``scenes[0].checks[1].status``, ``""`` for the top level) and ``problem``, on one line."""

    def __init__(self, path: str, problem: str):
        self.path = path
        self.problem = problem
        super().__init__(f"{path or '(top level)'}: {problem}")


def json_path(parts: Any) -> str:
    """A JSON path in lightlab's spelling.

    Examples
    --------
    >>> json_path(["scenes", 0, "checks", 1, "status"])
    'scenes[0].checks[1].status'
    >>> json_path([])
    ''
    """
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


@functools.cache
def load_schema() -> dict:
    """The JSON Schema of version 2 (read once)."""
    return json.loads(SCHEMA_FILE.read_text())


@functools.cache
def _validator() -> Any:
    from jsonschema import Draft202012Validator

    schema = load_schema()
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


class _NonFinite:
    """What :func:`parse_json` puts where the text has NaN, Infinity or a number beyond float64."""

    def __init__(self, text: str):
        self.text = text


def parse_json(text: str) -> Any:
    """JSON text to Python; ``NaN``/``Infinity`` tokens and numbers beyond the float64 range
    (``1e400``) are kept as markers that :func:`validate_document` refuses with their path
    (``json.loads`` would turn them into silent floats)."""

    def number(s: str) -> Any:
        f = float(s)
        return f if math.isfinite(f) else _NonFinite(s)

    return json.loads(text, parse_constant=_NonFinite, parse_float=number)


_NON_FINITE_WORDS = frozenset({"inf", "+inf", "-inf", "infinity", "+infinity", "-infinity", "nan", "+nan", "-nan"})
_E_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)[eE][+-]?\d+")


def _numbers(value: Any, path: list) -> None:
    """Refuse non-finite numbers anywhere, and strings standing in for numbers JSON cannot hold."""
    if isinstance(value, dict):
        for k, v in value.items():
            _numbers(v, path + [k])
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _numbers(v, path + [i])
    elif isinstance(value, _NonFinite):
        raise ResultsSchemaError(json_path(path), f"{value.text} is not a finite number (lightlab writes finite "
                                                  f"numbers only, capped at +-{FLOAT64_MAX!r})")
    elif isinstance(value, float) and not math.isfinite(value):
        raise ResultsSchemaError(json_path(path), f"{value!r} is not a finite number (lightlab writes finite "
                                                  f"numbers only, capped at +-{FLOAT64_MAX!r})")
    elif isinstance(value, str):
        s = value.strip()
        if s.lower() in _NON_FINITE_WORDS:
            raise ResultsSchemaError(json_path(path), f"the string {value!r} stands for a non-finite number "
                                                      "(lightlab writes finite JSON numbers only)")
        if _E_NUMBER.fullmatch(s):
            f = float(s)
            if not math.isfinite(f) or (f == 0.0 and re.search(r"[1-9]", s.lower().split("e")[0])):
                raise ResultsSchemaError(json_path(path), f"the string {value!r} is a number outside the float64 "
                                                          "range written as a string (not allowed)")


def _short(x: Any) -> str:
    try:
        text = json.dumps(x)
    except (TypeError, ValueError):
        text = repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


_JSON_TYPES = {dict: "an object", list: "an array", str: "a string", bool: "a boolean", int: "an integer",
               float: "a number", type(None): "null"}


def _describe(err: Any) -> ResultsSchemaError:
    """One line for a jsonschema error: the path and the problem."""
    parts = list(err.absolute_path)
    kind, inst, schema = err.validator, err.instance, err.schema
    if kind == "required" and isinstance(inst, dict):
        missing = [k for k in err.validator_value if k not in inst]
        return ResultsSchemaError(json_path(parts), f"missing required key '{missing[0] if missing else '?'}'")
    if kind == "additionalProperties" and isinstance(inst, dict):
        known = set(schema.get("properties", {}))
        extra = [k for k in inst if k not in known]
        if extra:
            return ResultsSchemaError(json_path(parts + [extra[0]]),
                                      f"unknown key (allowed: {', '.join(sorted(known))})")
    if kind == "enum":
        return ResultsSchemaError(json_path(parts), f"{_short(inst)} is not one of "
                                                    f"{', '.join(_short(v) for v in err.validator_value)}")
    if kind == "const":
        why = schema.get("description") or f"expected {_short(err.validator_value)}"
        return ResultsSchemaError(json_path(parts), f"{_short(inst)}: {why}")
    if kind == "type":
        want = err.validator_value if isinstance(err.validator_value, list) else [err.validator_value]
        return ResultsSchemaError(json_path(parts), f"{_short(inst)} is {_JSON_TYPES.get(type(inst), type(inst).__name__)}"
                                                    f", expected {' or '.join(want)}")
    message = " ".join(str(err.message).split())
    return ResultsSchemaError(json_path(parts), message if len(message) <= 160 else message[:157] + "...")


def validate_document(doc: Any) -> None:
    """Check a results document (plain JSON data: the output of :func:`lightlab.results.jsonable`,
    or of :func:`parse_json`) against version 2.

    Raises
    ------
    ResultsSchemaError
        The first problem: its JSON path and what is wrong, one line. Non-finite numbers and
        strings standing in for them are refused anywhere in the document, free-form parts too.

    Examples
    --------
    >>> validate_document({"version": 2})
    Traceback (most recent call last):
    ...
    lightlab.results.schema.ResultsSchemaError: (top level): missing required key 'created'
    """
    _numbers(doc, [])
    from jsonschema.exceptions import best_match

    err = best_match(_validator().iter_errors(doc))
    if err is not None:
        raise _describe(err)
