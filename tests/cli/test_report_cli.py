"""``lightlab report`` as a user runs it: measure then publish, atomic replacement, --from."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

if not usable_variants(probe_mitsuba(), probe_llvm()):
    pytest.skip("no usable Mitsuba variant on this machine (see 'lightlab doctor')", allow_module_level=True)

SCENES = "cosine_law,inverse_square"  # probes only: the fastest scenes with Mitsuba comparisons


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lightlab", "report", *args], capture_output=True, text=True,
                          timeout=600, env=dict(os.environ))


@pytest.fixture(scope="module")
def first(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reports") / "latest"
    res = run("--quick", "--scenes", SCENES, "--sections", "stability", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "checks passed, 0 failed" in res.stdout and str(out / "index.html") in res.stdout
    return out


def test_report_writes_page_and_results(first):
    doc = json.loads((first / "results.json").read_text())
    assert doc["version"] == 2 and {s["name"] for s in doc["scenes"]} == set(SCENES.split(","))
    assert doc["summary"]["failed"] == 0 and doc["summary"]["passed"] > 5 and doc["summary"]["verdict"] == "pass"
    from lightlab.results import validate_document

    validate_document(doc)  # what lightlab writes is a valid version-2 document
    page = (first / "index.html").read_text()
    assert "inverse_square" in page and "<svg" in page
    # the stability suite, named with --sections: lightlab's cases within tolerance, shown on the page
    assert doc["stability"]["summary"]["failed"] == 0 and doc["stability"]["summary"]["ok"] > 100
    assert 'id="stability"' in page and "Numerical stability" in page
    assert not list(first.parent.glob(".latest.*.tmp"))  # no leftovers of the atomic write


def test_from_publishes_the_documents_verdict(first, tmp_path):
    from lightlab.checks.summary import exit_status, summarise

    doc = json.loads((first / "results.json").read_text())
    record = doc["scenes"][0]["checks"][0]
    record["status"], record["passed"] = "fail", False  # a record of version 2: passed == (status == "pass")
    doc["summary"] = summarise(doc["scenes"], doc["colour"]["checks"])  # --from reads the summary, never recounts
    assert doc["summary"]["failed"] == 1 and doc["summary"]["verdict"] == "fail"
    tampered = tmp_path / "results.json"
    tampered.write_text(json.dumps(doc))
    (tmp_path / "artefacts").mkdir()
    res = run("--from", str(tampered), "--out", str(tmp_path / "again"))
    assert res.returncode == exit_status(doc["summary"]) == 1, res.stderr
    assert ", 1 failed" in res.stdout and "FAIL" in res.stdout
    assert json.loads((tmp_path / "again" / "results.json").read_text())["summary"] == doc["summary"]


def test_failed_publish_keeps_the_last_good_report(first, tmp_path):
    before = {p.name: p.read_bytes() for p in first.iterdir() if p.is_file()}
    res = run("--from", str(tmp_path / "missing.json"), "--out", str(first))
    assert res.returncode == 2 and "Traceback" not in res.stderr and res.stderr.count("\n") == 1
    assert {p.name: p.read_bytes() for p in first.iterdir() if p.is_file()} == before


def test_republishing_keeps_the_previous_beside_it(first):
    res = run("--from", str(first / "results.json"), "--out", str(first))
    assert res.returncode == 0, res.stderr
    assert (first.parent / "previous" / "index.html").exists()
    assert (first / "index.html").exists()


@pytest.mark.parametrize("make", ["file", "foreign"])
def test_out_must_be_a_report_folder(tmp_path, first, make):
    target = tmp_path / "x"
    if make == "file":
        target.write_text("not a folder")
    else:
        target.mkdir()
        (target / "notes.txt").write_text("mine")
    res = run("--from", str(first / "results.json"), "--out", str(target))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert (target.read_text() == "not a folder") if make == "file" else (target / "notes.txt").exists()


def run_in(cwd: Path, *args: str, umask: int = -1) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lightlab", "report", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600, env=dict(os.environ), umask=umask)


def test_default_out_creates_its_reports_folder(first, tmp_path):
    """``lightlab report`` from a folder without reports/: the default reports/latest is made."""
    res = run_in(tmp_path, "--from", str(first / "results.json"))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "reports" / "latest" / "index.html").is_file()
    assert sorted(p.name for p in (tmp_path / "reports").iterdir()) == ["latest"]  # no temporary folder left
    res = run_in(tmp_path, "--from", str(first / "results.json"))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "reports" / "previous" / "index.html").is_file()


def test_refused_report_makes_no_reports_folder(tmp_path):
    res = run_in(tmp_path, "--from", str(tmp_path / "missing.json"))
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1 and "Traceback" not in res.stderr, res.stderr
    assert list(tmp_path.iterdir()) == []


def modes(folder: Path) -> set[tuple[str, int]]:
    """("dir" or "file", permission bits) of the folder and everything in it."""
    return {("dir" if p.is_dir() else "file", p.stat().st_mode & 0o777) for p in [folder, *folder.rglob("*")]}


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_report_folders_have_ordinary_permissions(first, tmp_path, umask):
    """Folders 0777 and files 0666 less the umask (0755 / 0644 with 022), not a temporary folder's 0700."""
    out = tmp_path / "perm"
    res = run_in(tmp_path, "--from", str(first / "results.json"), "--out", str(out), umask=umask)
    assert res.returncode == 0, res.stderr
    assert modes(out) == {("dir", 0o777 & ~umask), ("file", 0o666 & ~umask)}
    res = run_in(tmp_path, "--from", str(out / "results.json"), "--out", str(out), umask=umask)  # republished
    assert res.returncode == 0, res.stderr
    assert modes(out) == {("dir", 0o777 & ~umask), ("file", 0o666 & ~umask)}


def test_a_measured_report_has_ordinary_permissions(first):
    mask = os.umask(0)
    os.umask(mask)
    assert modes(first) <= {("dir", 0o777 & ~mask), ("file", 0o666 & ~mask)}
    assert ("dir", 0o777 & ~mask) in modes(first)


def test_a_report_of_given_scenes_runs_only_what_they_need(tmp_path):
    """No global section unless named: the energy of the scene's own BRDF (cosine_law: Lambert kd 0.8 on
    its ten disks) instead of the table, the stability cases of its features (a directional light,
    Lambert surfaces) instead of the suite, no published colour values among the checks; the document
    and the page say what was left out and how to add it."""
    out = tmp_path / "one"
    res = run("--scenes", "cosine_law", "--out", str(out))
    assert res.returncode == 0, res.stderr
    doc = json.loads((out / "results.json").read_text())
    assert [(r["brdf"], r["params"]["kd"], len(r["used_by"])) for r in doc["energy"]] == [("lambert", 0.8, 10)]
    assert [f["feature"] for f in doc["stability"]["selection"]["features"]] == ["lambert BRDF", "directional light"]
    assert not [c for c in doc["stability"]["cases"] if "point light" in c["name"] or "beckmann" in c["name"]]
    assert doc["colour"]["checks"] == []
    assert doc["options"]["sections"] == [] and doc["summary"]["checks"] == 3  # cosine_law's own records
    left = {r["scene"]: r["why"] for r in doc["options"]["left_out"]}
    assert "--sections stability for all" in left["the full numerical-stability suite"]
    assert "--sections energy" in left["the energy table of the built-in BRDFs"]
    page = (out / "index.html").read_text()
    assert "the full numerical-stability suite" in page
    # progress off a terminal: one plain line as each phase ends, numbered among this run's phases
    ends = [line for line in res.stderr.splitlines() if line.startswith("lightlab: phase ")]
    names = ["scenes", "energy of the scenes' BRDFs", "stability", "colour", "self-test"]
    finals = {}
    for line in ends:
        head, _, rest = line.removeprefix("lightlab: ").partition(": ")
        finals[head] = rest
    assert list(finals) == [f"phase {k}/5 {n}" for k, n in enumerate(names, 1)], ends


def test_an_unknown_section_is_one_line_and_writes_nothing(tmp_path):
    res = run("--scenes", "cosine_law", "--sections", "stabilty", "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1 and "Traceback" not in res.stderr, res.stderr
    assert "--sections: unknown section 'stabilty'" in res.stderr and not (tmp_path / "x").exists()


def test_sections_without_scenes_is_one_line(tmp_path):
    res = run("--sections", "energy", "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1 and "--scenes" in res.stderr, res.stderr
    assert not (tmp_path / "x").exists()


def test_selftest_last_line_and_exit_status_agree():
    """Without Mitsuba its faults are not evaluated, so not detected: the last line says FAIL and the
    exit status is 1; with it every fault of the scene is detected: PASS and 0."""
    for extra, head, code in ((["--no-mitsuba"], "FAIL", 1), ([], "PASS", 0)):
        res = subprocess.run([sys.executable, "-m", "lightlab", "selftest", "--scenes", "inverse_square", *extra],
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == code and res.stdout.splitlines()[-1].startswith(head + ":"), res.stdout[-400:]


USER_BRDFS = Path(__file__).resolve().parents[1] / "user_brdfs"


def test_named_brdfs_join_the_energy_section(tmp_path):
    """``--brdf SPEC --param k=v`` (issue 16): each named BRDF's albedo row (marked as named), the
    white furnace of the one Mitsuba can run, and the numpy-only one's furnace left out with the
    reason. The scaled modified Phong at m = 0 is the constant scale / pi, so its albedo is scale at
    every incidence (a closed form): 1.25, gaining energy."""
    out = tmp_path / "named"
    lobes = f"{USER_BRDFS / 'brdf_lobes.py'}:ScaledModifiedPhong"
    res = run("--quick", "--scenes", "cosine_law", "--brdf", "ggx", "--param", "alpha=0.2",
              "--brdf", lobes, "--param", "scale=1.25", "--param", "exponent=0", "--out", str(out))
    assert res.returncode == 1, res.stderr  # the named BRDF that gains energy fails the run, as 'lightlab energy' does
    doc = json.loads((out / "results.json").read_text())
    named = [r for r in doc["energy"] if r.get("used_by") == [{"scene": "command line", "surface": "--brdf"}]]
    assert [(r["brdf"], r["params"]) for r in named] == [("ggx", {"alpha": 0.2}),
                                                          (lobes, {"scale": 1.25, "exponent": 0.0})]
    assert named[1]["max_albedo"] == pytest.approx(1.25, abs=1e-9) and named[1]["verdict"] == "gains energy"
    assert [(c["name"], c["status"]) for c in doc["brdf_checks"]] == [("energy", "pass"), ("energy", "fail"),
                                                                      ("furnace", "pass")]
    assert {r["brdf"] for r in doc["white_furnace"]} == {"ggx"} and all(r["passed"] for r in doc["white_furnace"])
    left = {r["scene"]: r["why"] for r in doc["options"]["left_out"]}
    assert "numpy-only" in left[f"white furnace of {lobes}"]
    page = (out / "index.html").read_text()
    assert "used by --brdf (command line)" in page and "ScaledModifiedPhong" in page


@pytest.mark.parametrize("args, message", [
    (["--param", "alpha=0.2"], "--param alpha=0.2: names a parameter of a --brdf; give --brdf SPEC first"),
    (["--brdf", "nosuch.py:X"], "nosuch.py:X: no such file nosuch.py"),
    (["--brdf", "ggx", "--param", "alpha"], "--param alpha: expected name=value"),
])
def test_a_bad_named_brdf_is_one_line_and_writes_nothing(tmp_path, args, message):
    res = run("--quick", "--scenes", "cosine_law", *args, "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and res.stderr.strip() == f"lightlab: error: {message}", res.stderr
    assert not (tmp_path / "x").exists()


def test_named_brdfs_are_audited_and_their_verdicts_count(tmp_path):
    """A named BRDF with sample and pdf gets the sampling audit; the one whose pdf swaps wi and wo
    (tests/user_brdfs/brdf_sampling.py) fails it, and the run fails with it: the named BRDFs'
    verdicts (energy per BRDF, audit per sampled BRDF) are checks of the run, as 'lightlab energy'
    and 'lightlab audit' exit 1 on them."""
    out = tmp_path / "audited"
    sampling = USER_BRDFS / "brdf_sampling.py"
    res = run("--quick", "--scenes", "cosine_law", "--brdf", f"{sampling}:GGXVisible", "--param", "alpha=0.3",
              "--brdf", f"{sampling}:GGXSwappedPdf", "--param", "alpha=0.3", "--out", str(out))
    assert res.returncode == 1, res.stderr
    doc = json.loads((out / "results.json").read_text())
    assert [(a["brdf"].rsplit(":", 1)[1], a["passed"]) for a in doc["audit"]] == [("GGXVisible", True),
                                                                                 ("GGXSwappedPdf", False)]
    def which(c):
        return "GGXSwappedPdf" if "GGXSwappedPdf" in c["metric"] else "GGXVisible"

    assert [(c["name"], which(c), c["status"]) for c in doc["brdf_checks"]] == [
        ("energy", "GGXVisible", "pass"), ("energy", "GGXSwappedPdf", "pass"),
        ("audit", "GGXVisible", "pass"), ("audit", "GGXSwappedPdf", "fail")]
    assert doc["summary"]["failed"] == 1 and doc["summary"]["checks"] == 3 + 4  # cosine_law's 3 records + 4
    page = (out / "index.html").read_text()
    attention = page.split('id="attention-table"')[1].split("</table>")[0]
    assert "GGXSwappedPdf: failed tests of the sampling audit" in attention
