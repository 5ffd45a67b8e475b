"""The results document's schema (version 2): its two descriptions agree, every document lightlab
writes or reads is checked, one rule for non-finite numbers, capped values shown as capped."""

from __future__ import annotations

import copy
import json
import typing
from pathlib import Path

import numpy as np
import pytest

from lightlab.errors import LightlabError
from lightlab.report import sections
from lightlab.results import SCHEMA_VERSION, jsonable, read_results, summarise, write_results
from lightlab.results import schema as rs

F64 = 1.7976931348623157e308
F32 = 3.4028234663852886e38


def record(name: str, status: str = "pass", **kw) -> dict:
    """A check record of version 2."""
    r = {"name": name, "status": status, "passed": status == "pass", "metric": "max relative error",
         "value": 1e-12, "tolerance": 1e-9, "unit": "1", "renderer": "lightlab", "detail": "", "truth": "closed form",
         "reason": None if status in ("pass", "fail") else "why", "data": {"anything": [1, "x", {"y": None}]}}
    return r | kw


def minimal() -> dict:
    """A small valid version-2 document, by hand."""
    scene = {"name": "inverse_square", "description": "a point light", "declared_checks": ["inverse_square"],
             "checks": [record("inverse_square", value=F64, tolerance=None)],
             "images": [{"camera": "camera", "lightlab": "artefacts/inverse_square/camera.lightlab.exr",
                         "lightlab_s": 0.5}],
             "probes": [{"name": "p0", "quantity": "E", "test": [1.0, 1.0, 1.0], "reference": [1.0, 1.0, 1.0],
                         "rel_error": 0.0, "z": None, "passed": True, "method": "closed form", "ratio": 0.0}],
             "notes": [], "analytic_only": None,
             "timings": {"lightlab_s": None, "mitsuba_s": None, "wall_s": 1.0, "validation_s": None}}
    doc = {
        "version": 2, "created": "2024-01-01T00:00:00+00:00",
        "environment": {"lightlab": "0.1.0", "python": "3.11", "platform": "x", "cpu": "x", "cpu_count": 2,
                        "packages": {"numpy": "2.0", "mitsuba": None}, "mitsuba": {}, "llvm": {},
                        "usable_variants": [], "preferred_variant": None, "ok": False, "fix": "install", "warnings": []},
        "options": {"quick": True, "refresh": False, "variant": None, "scenes": ["inverse_square"], "left_out": [],
                    "threads": None},
        "summary": {},
        "scenes": [scene],
        "energy": [{"brdf": "lambert", "params": {"kd": 1.0}, "angles_deg": [0.0], "albedo": [1.0],
                    "albedo_error_estimate": [1e-14], "max_albedo": 1.0, "argmax_deg": 0.0,
                    "hemispherical_albedo": 1.0, "reciprocity_error": 0.0, "min_value": 0.318,
                    "min_at": {"theta_i_deg": 1.0}, "verdict": "conserving", "excess": 0.0, "seconds": 0.01}],
        "stability": {"cases": [{"group": "magnitudes", "name": "overflow", "quantity": "E", "lightlab": F64,
                                 "truth": F64, "mitsuba": None, "lightlab_rel_error": 0.0, "mitsuba_rel_error": None,
                                 "tolerance": None, "verdict": "ok", "overflow": True, "finding": "",
                                 "extra": {"truth_log10": 316.0}}],
                      "summary": {"cases": 1, "ok": 1, "failed": 0, "data": 0, "groups": {"magnitudes": 1},
                                  "findings": [], "mitsuba": "not run", "seconds": 0.1}},
        "colour": {"observer": "CIE 1931 2 degree", "white_point_xy": [0.3127, 0.329], "K_m": 683.0, "K_D65": 184.4,
                   "checks": [record("D65 white point x", truth="CIE 015:2018")], "items": [], "photometry": [],
                   "quantities": []},
        "phases": {"scenes_s": 1.0, "energy_s": 1.0, "stability_s": 1.0, "colour_s": 0.1, "error_vs_time_s": 0.0,
                   "total_s": 3.1},
    }
    doc["summary"] = summarise(doc["scenes"], doc["colour"]["checks"])
    return doc


def write(tmp_path: Path, doc) -> Path:
    p = tmp_path / "results.json"
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def refused(tmp_path: Path, doc, *fragments: str) -> str:
    """read_results refuses ``doc`` with one line naming the file and each fragment."""
    p = write(tmp_path, doc)
    with pytest.raises(LightlabError) as info:
        read_results(p)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(p)), msg
    for f in fragments:
        assert f in msg, msg
    return msg


# --- the two descriptions ------------------------------------------------------------------------

def test_schema_file_is_a_valid_draft_2020_12_schema():
    from jsonschema import Draft202012Validator

    schema = rs.load_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    Draft202012Validator.check_schema(schema)


def test_schema_module_and_file_agree_on_every_part():
    schema = rs.load_schema()
    parts = {"Document": schema} | schema["$defs"]
    assert set(parts) == set(rs.DEFINITIONS)
    for name, part in parts.items():
        td = rs.DEFINITIONS[name]
        hints = typing.get_type_hints(td)
        assert set(part["required"]) == set(td.__required_keys__), name
        assert set(part["properties"]) == set(hints), name
        assert (part.get("additionalProperties") is False) == (name in rs.CLOSED), name
    assert schema["properties"]["version"]["const"] == SCHEMA_VERSION == 2


def test_check_record_statuses_agree_with_the_producers_enum():
    status = rs.load_schema()["$defs"]["CheckRecord"]["properties"]["status"]["enum"]
    assert status == list(typing.get_args(typing.get_type_hints(rs.CheckRecord)["status"]))
    try:
        from lightlab.checks.record import Status
    except ImportError:  # the records module is newer than this schema
        return
    assert set(status) == {s.value for s in Status}


# --- round trip and refusals ----------------------------------------------------------------------

def test_minimal_document_round_trips(tmp_path):
    doc = minimal()
    p = write_results(tmp_path / "results.json", doc)
    back = read_results(p)
    assert back == jsonable(doc)
    assert back["scenes"][0]["checks"][0]["value"] == F64  # capped, exactly
    assert back["summary"] == {"checks": 2, "passed": 2, "failed": 0, "not_evaluated": 0, "error": 0,
                               "verdict": "pass", "scenes": 1, "analytic_only": 0}


def test_optional_parts_validate(tmp_path):
    doc = minimal()
    doc["white_furnace"] = [{"brdf": "lambert", "params": {"kd": 1.0}, "theta_deg": 0.0, "mitsuba": 0.999,
                             "standard_error": 0.004, "lightlab": 1.0, "z": -0.25, "passed": True, "spp": 4096}]
    doc["error_vs_time"] = {"metric": "absolute albedo error", "case": "lambert", "target": None, "threshold": 1e-3,
                            "lightlab": [{"samples": None, "seconds": 0.1, "error": 1e-9}],
                            "mitsuba": [{"spp": 16, "seconds": 0.2, "error": 1e-2, "seeds": 2}]}
    doc["scenes"][0] |= {"spectral": True, "spectral_info": {"nodes": 3}, "error_vs_time": {"free": "form"}}
    assert read_results(write_results(tmp_path / "results.json", doc))["white_furnace"][0]["spp"] == 4096


@pytest.mark.parametrize("change, fragments", [
    (lambda d: d.update(surprise=1), ("surprise: unknown key",)),
    (lambda d: d.pop("energy"), ("(top level): missing required key 'energy'",)),
    (lambda d: d["scenes"][0]["checks"][0].pop("truth"), ("scenes[0].checks[0]: missing required key 'truth'",)),
    (lambda d: d["scenes"][0]["checks"][0].update(extra=1), ("scenes[0].checks[0].extra: unknown key",)),
    (lambda d: d["scenes"][0]["checks"][0].update(status="maybe"),
     ("scenes[0].checks[0].status", '"maybe" is not one of "pass", "fail", "not_evaluated", "error"')),
    (lambda d: d["scenes"][0]["checks"][0].update(status="fail"),
     ("scenes[0].checks[0].passed", 'passed is exactly status == "pass"')),
    (lambda d: d["colour"]["checks"][0].update(value="inf"), ("colour.checks[0].value", "'inf'", "non-finite")),
    (lambda d: d["stability"]["cases"][0].update(truth="1e-400"), ("stability.cases[0].truth", "'1e-400'")),
    (lambda d: d["scenes"][0]["checks"][0]["data"].update(z="-Infinity"), ("scenes[0].checks[0].data.z",)),
    (lambda d: d["summary"].update(verdict="ok"), ("summary.verdict",)),
    (lambda d: d["scenes"][0]["probes"][0].update(ratio="1.5"), ("scenes[0].probes[0].ratio", "is a string")),
    (lambda d: d.update(version=3), ("results schema version 3",)),
])
def test_a_bad_document_is_refused_in_one_line_with_the_path(tmp_path, change, fragments):
    doc = minimal()
    change(doc)
    msg = refused(tmp_path, doc, *fragments)
    assert "Traceback" not in msg


@pytest.mark.parametrize("token, path", [("NaN", "scenes[0].checks[0].value"),
                                         ("Infinity", "scenes[0].checks[0].value"),
                                         ("1e400", "scenes[0].checks[0].value")])
def test_non_finite_json_tokens_are_refused_with_the_path(tmp_path, token, path):
    text = json.dumps(minimal()).replace("1.7976931348623157e+308", token, 1)
    assert token in text
    refused(tmp_path, text, path, "not a finite number")


def test_version_1_is_refused_with_the_way_out(tmp_path):
    refused(tmp_path, {"version": 1, "scenes": []}, "results schema version 1: re-run lightlab report to get version 2")


def test_not_json_and_not_an_object(tmp_path):
    refused(tmp_path, "{nope", "not JSON")
    refused(tmp_path, "[1, 2]", "top level is not an object")


def test_report_from_a_bad_document_exits_2_with_one_line(tmp_path, capsys):
    from lightlab.cli import main

    doc = minimal()
    doc["scenes"][0]["checks"][0]["status"] = "maybe"
    p = write(tmp_path, doc)
    status = main(["report", "--from", str(p), "--out", str(tmp_path / "latest")])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "scenes[0].checks[0].status" in err and str(p) in err
    assert not (tmp_path / "latest").exists()


# --- writing: the encoder's one rule --------------------------------------------------------------

@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -np.inf, np.float32("nan")])
def test_encoder_refuses_nan_and_inf_with_the_path(bad):
    with pytest.raises(ValueError, match=r"^scenes\[0\]\.checks\[1\]\.data\.z: "):
        jsonable({"scenes": [{"checks": [{}, {"data": {"z": bad}}]}]})


def test_encoder_keeps_capped_values_and_plain_types():
    out = jsonable({"a": np.float32(F32), "b": (F64, -F64), "c": np.array([[1, 2]]), "d": np.bool_(True),
                    "e": Path("x/y")})
    assert out == {"a": F32, "b": [F64, -F64], "c": [[1, 2]], "d": True, "e": "x/y"}
    assert json.dumps(out, allow_nan=False)


def test_encoder_refuses_what_json_cannot_hold():
    with pytest.raises(ValueError, match=r"^x\[0\]: a object is not JSON data"):
        jsonable({"x": [object()]})


@pytest.mark.parametrize("change, path", [
    (lambda d: d["scenes"][0]["checks"][0].update(value=float("inf")), "scenes[0].checks[0].value"),
    (lambda d: d["stability"]["cases"][0].update(tolerance=np.nan), "stability.cases[0].tolerance"),
    (lambda d: d["scenes"][0]["checks"][0].update(status="maybe"), "scenes[0].checks[0].status"),
    (lambda d: d["stability"]["cases"][0].update(truth="1.0e+316"), "stability.cases[0].truth"),
])
def test_write_refuses_a_bad_document_and_writes_nothing(tmp_path, change, path):
    doc = minimal()
    change(doc)
    target = tmp_path / "results.json"
    with pytest.raises(ValueError) as info:
        write_results(target, doc)
    msg = str(info.value)
    assert msg.startswith(path + ": ") and str(target) in msg and "\n" not in msg
    assert not target.exists() and list(tmp_path.iterdir()) == []


def test_validate_document_is_the_one_check():
    doc = jsonable(minimal())
    rs.validate_document(doc)
    bad = copy.deepcopy(doc)
    bad["scenes"][0]["checks"][0]["status"] = "maybe"
    with pytest.raises(rs.ResultsSchemaError) as info:
        rs.validate_document(bad)
    assert info.value.path == "scenes[0].checks[0].status"


# --- the summary ------------------------------------------------------------------------------------

def test_summary_passes_only_when_every_declared_check_passed():
    doc = minimal()
    s = doc["scenes"][0]
    assert summarise([s])["verdict"] == "pass"
    for status in ("fail", "not_evaluated", "error"):
        t = copy.deepcopy(s)
        t["checks"][0] |= {"status": status, "passed": False}
        got = summarise([t])
        assert got["verdict"] == "fail" and got[status if status != "fail" else "failed"] == 1
    t = copy.deepcopy(s)
    t["declared_checks"].append("cosine_law")  # declared, no record: not evaluated
    got = summarise([t])
    assert got["verdict"] == "fail" and got["not_evaluated"] == 1 and got["checks"] == 2


# --- the page ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("value, text", [
    (F64, "> 1.8e308 (capped)"), (-F64, "< −1.8e308 (capped)"), (F64 * (1 - 5e-8), "> 1.8e308 (capped)"),
    (F32, "> 3.4e38 (capped at float32 max)"), (float(np.float32(F32)) * (1 + 5e-8), "> 3.4e38 (capped at float32 max)"),
    (-F32, "< −3.4e38 (capped at float32 max)"), (1e308, "1.00e308"), (3.0e38, "3.00e38"), (0.5, "0.500"),
])
def test_capped_values_print_as_capped(value, text):
    assert sections.fmt(value) == text
    assert "inf" not in text and "∞" not in text


def test_the_page_number_filter_prints_capped_values_as_capped():
    from lightlab.report.page import _environment

    num = _environment().filters["num"]
    assert num(F64) == "> 1.8e308 (capped)" and num(F32) == "> 3.4e38 (capped at float32 max)"


def test_nothing_evaluated_is_no_pass():
    assert summarise([{"declared_checks": [], "checks": [], "analytic_only": None}])["verdict"] == "fail"
