"""``lightlab audit`` and ``lightlab audit-mitsuba`` as a user runs them: the table, the verdict
line, --json, exit status 0 / 1 / 2 (bad input is one line on stderr, no traceback)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lightlab.cli import main

HERE = Path(__file__).resolve().parents[1]
SAMPLING = HERE / "user_brdfs" / "brdf_sampling.py"


def audit(capsys, *args: str) -> tuple[int, list[str], str]:
    code = main(["audit", *args])
    out, err = capsys.readouterr()
    return code, out.splitlines(), err


def test_a_correct_brdf_passes_exit_0(capsys):
    code, lines, err = audit(capsys, f"{SAMPLING}:GGXVisible", "--param", "alpha=0.3", "--samples", "2e5")
    assert code == 0, "\n".join(lines) + err
    assert lines[0].startswith(f"{SAMPLING}:GGXVisible (alpha=0.3): 200,000 samples per incidence (seed 0), grid 50 x 100")
    assert lines[1].split()[:4] == ["theta_i", "failed", "chi2/dof", "p"] and lines[2].split() == ["(deg)", "(frac.)"]
    rows = lines[3:-1]
    assert [r.split()[0] for r in rows] == ["0", "30", "60", "80"] and all(r.endswith("  pass") for r in rows)
    assert lines[-1] == ("audit: PASS: 16 of 16 tests at 0, 30, 60, 80 deg (200,000 samples each; the 12 statistical "
                         "ones at family-wise significance 0.01)")


def test_numbers_have_three_significant_digits(capsys):
    _, lines, _ = audit(capsys, f"{SAMPLING}:GGXVisible", "--samples", "1e5", "--angles", "30")
    fields = lines[3].split()[1:10]
    for f in fields:
        digits = re.sub(r"e-?\d+$", "", f).lstrip("-").replace(".", "").lstrip("0")
        assert len(digits) <= 3, (f, lines[3])


@pytest.mark.parametrize("name,label", [("GGXMissingJacobian", "chi-square"), ("GGXSwappedPdf", "chi-square"),
                                        ("GGXScaledPdf", "pdf integral"), ("PhongWrongNormalisation", "pdf integral")])
def test_planted_faults_exit_1_naming_the_test_and_direction(capsys, name, label):
    code, lines, _ = audit(capsys, f"{SAMPLING}:{name}", "--samples", "2e5")
    assert code == 1
    last = lines[-1]
    assert last.startswith("audit: FAIL: ") and f"{label} failed 4 of 4 (worst: theta_i " in last
    if label == "chi-square":
        assert re.search(r"worst cell theta_o [\d.]+ deg, phi_o [\d.]+ deg", last)


def test_json(capsys):
    code, lines, _ = audit(capsys, f"{SAMPLING}:PhongLobe", "--samples", "50000", "--angles", "0,60", "--seed", "3",
                           "--resolution", "20", "--json")
    doc = json.loads("\n".join(lines))
    assert code == 0 and doc["command"] == "audit" and doc["passed"] is True and doc["verdict"].startswith("audit: PASS")
    [a] = doc["audits"]
    assert {"brdf", "params", "samples", "seed", "grid", "significance", "family", "alpha", "z_limit", "passed",
            "incidences", "returns_weights", "seconds"} <= set(a)
    assert a["seed"] == 3 and a["grid"] == {"rows": 20, "columns": 40} and a["family"] == 6
    inc = a["incidences"][1]
    assert inc["theta_deg"] == 60 and inc["samples"] == 50000
    assert {t["test"] for t in inc["tests"]} == {"chi2", "pdf_integral", "pdf_support", "mean_weight"}
    assert {"statistic", "dof", "p_value", "worst_cell"} <= set(inc["chi2"])
    json.dumps(doc, allow_nan=False)  # finite numbers only


@pytest.mark.parametrize("args,message", [
    (["lambert"], "lambert: lightlab's built-in BRDFs have no sample/pdf"),
    ([f"{SAMPLING}:NoPdf"], "NoPdf: no pdf method"),
    ([f"{SAMPLING}:Missing"], "no class 'Missing'"),
    (["no/such.py:X"], "no such file"),
    ([f"{SAMPLING}:PhongLobe", "--angles", "0,90"], "the sampling audit needs incidences below 90 degrees"),
    ([f"{SAMPLING}:PhongLobe", "--angles", "a,b"], "--angles 'a,b'"),
    ([f"{SAMPLING}:PhongLobe", "--samples", "0"], "--samples: must be a positive integer"),
    ([f"{SAMPLING}:PhongLobe", "--seed", "-1"], "--seed: must be an integer >= 0"),
    ([f"{SAMPLING}:PhongLobe", "--param", "exponent"], "--param 'exponent': expected name=value"),
])
def test_bad_input_is_one_line_exit_2(capsys, args, message):
    code, lines, err = audit(capsys, *args)
    assert code == 2 and lines == []
    assert err.count("\n") == 1 and err.startswith("lightlab: error: ") and message in err, err
    assert "Traceback" not in err


def test_as_a_subprocess():
    res = subprocess.run([sys.executable, "-m", "lightlab", "audit", f"{SAMPLING}:GGXScaledPdf", "--samples", "1e5",
                          "--angles", "45"], capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert res.returncode == 1 and res.stderr == ""
    assert res.stdout.splitlines()[-1].startswith("audit: FAIL: 2 of 4 tests: pdf integral failed 1 of 1 (worst: "
                                                  "theta_i 45 deg: integral 0.")


def test_help_describes_the_tests(capsys):
    with pytest.raises(SystemExit):
        main(["audit", "--help"])
    out = capsys.readouterr().out
    for words in ("chi-square", "pdf integral", "pdf support", "mean weight", "Sidak", "exit 0", "PCG64"):
        assert words in out


# ---------------------------------------------------------------------------------------------
# audit-mitsuba
# ---------------------------------------------------------------------------------------------
def _jit_usable() -> bool:
    from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

    m = probe_mitsuba()
    if not m.version:
        return False
    return any(v.startswith("llvm_") and v.endswith("_rgb") for v in usable_variants(m, probe_llvm()))


needs_jit = pytest.mark.skipif(not _jit_usable(), reason="audit-mitsuba needs an llvm_*_rgb Mitsuba variant")


@pytest.mark.mitsuba
@needs_jit
def test_audit_mitsuba_table_and_verdict_line():
    res = subprocess.run([sys.executable, "-m", "lightlab", "audit-mitsuba", "--samples", "1e5", "--angles", "0,80"],
                         capture_output=True, text=True, timeout=600, env=dict(os.environ))
    lines = res.stdout.splitlines()
    assert res.returncode in (0, 1), res.stderr
    assert lines[0].startswith("13 BSDFs: 100,000 samples per incidence (seed 0)")
    assert lines[1].split()[:2] == ["BRDF", "theta_i"] and len(lines) == 3 + 26 + 1
    assert any(r.startswith("diffuse ") and r.endswith("  pass") for r in lines[3:-1])
    last = lines[-1]
    assert re.match(r"audit-mitsuba: (PASS: 130 of 130 tests|FAIL: \d+ of 130 tests: )", last), last
    assert (res.returncode == 0) == last.startswith("audit-mitsuba: PASS")


@pytest.mark.mitsuba
@needs_jit
def test_audit_mitsuba_json_and_bad_angles(capsys):
    code = main(["audit-mitsuba", "--angles", "95"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("lightlab: error: --angles '95'") and err.count("\n") == 1
    code = main(["audit-mitsuba", "--samples", "20000", "--angles", "30", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert doc["command"] == "audit-mitsuba" and len(doc["audits"]) == 13
    assert all(a["returns_weights"] for a in doc["audits"])
    assert (code == 0) == doc["passed"]
    assert {t["test"] for t in doc["audits"][0]["incidences"][0]["tests"]} == {
        "chi2", "pdf_integral", "pdf_support", "mean_weight", "sample_weight"}


@pytest.mark.mitsuba
@needs_jit
def test_audit_mitsuba_refuses_a_scalar_variant():
    res = subprocess.run([sys.executable, "-m", "lightlab", "audit-mitsuba", "--variant", "scalar_rgb", "--samples", "10"],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr == ("lightlab: error: audit-mitsuba queries Mitsuba's BSDFs on millions of directions at once: it "
                          "needs a vectorised variant (llvm_ad_rgb), not scalar_rgb\n")
