"""The execution layer (lightlab.execution) on its three real backends: this process, local worker
processes, and a real Dask LocalCluster of 2 worker processes on the loopback interface (these
machines have 2 cores: scale.md's rule). Every test that waits on workers is bounded by a
subprocess timeout or by the size of its work.

The units are real ones (sweep points of the energy engine); faults are planted in a user BRDF
(tests/user_brdfs/faulty_lobe.py) that raises at one parameter value, or kills the worker process
it runs in, once."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lightlab.checks.energy.sweep import parse_axis, sweep_document, sweep_units
from lightlab.errors import LightlabError
from lightlab.execution import Backend, Unit, UnitStore, backend_from_options, run_units, unit_seed

REPO = Path(__file__).resolve().parents[2]
FAULTY = str(REPO / "tests" / "user_brdfs" / "faulty_lobe.py") + ":FaultyLambert"
LIGHTLAB = [sys.executable, "-c", "import sys; from lightlab.cli import main; sys.exit(main())"]
CLUSTER_TIMEOUT_S = 240
"""Bound of a command that starts a LocalCluster (about 2 s here) and runs a few dozen units."""


def cli(*args: str, cwd: Path, timeout: float = CLUSTER_TIMEOUT_S, **kw) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("PYTEST_CURRENT_TEST", None)  # the command as a user runs it: its own default backend
    return subprocess.run([*LIGHTLAB, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env, **kw)


def without_run(doc: dict) -> dict:
    """A sweep document without its run-dependent part (where and how long it ran)."""
    return {k: v for k, v in doc.items() if k != "execution"}


def points(spec: str, grid: list[str], fixed: dict | None = None):
    axes = [parse_axis(g) for g in grid]
    return axes, sweep_units(spec, axes, fixed or {}, None)


def document(spec: str, grid: list[str], backend: Backend, fixed: dict | None = None) -> dict:
    axes, units = points(spec, grid, fixed)
    outcome = run_units([u for u, _, _ in units], backend, progress=False, summary=False)
    return sweep_document(spec, axes, fixed or {}, None, outcome.by_id(), units, {})


# ---- seeds, options, the store --------------------------------------------------------------
def test_a_units_seed_is_the_sha256_of_its_id_whatever_runs_it():
    expected = int.from_bytes(hashlib.sha256(b"scenes/003 spotlight").digest()[:4], "little")
    assert unit_seed("scenes/003 spotlight") == expected
    assert unit_seed("scenes/003 spotlight") != unit_seed("scenes/004 spotlight")


@pytest.mark.parametrize("workers,scheduler,message", [
    (2, "local:2", "give one"),
    (None, "local:0", "positive number"),
    (None, "local:x", "positive number"),
    (None, "tcp://a b:1", "expected a Dask scheduler address"),
])
def test_bad_backend_options_are_one_line(workers, scheduler, message):
    with pytest.raises(LightlabError, match=message):
        backend_from_options(workers, scheduler)


def test_the_store_round_trips_arrays_and_refuses_another_runs_folder(tmp_path):
    store = UnitStore(tmp_path / "s", {"command": "sweep", "grid": ["kd=0,1"]})
    image = np.arange(12.0).reshape(2, 2, 3) / 7.0
    store.put({"id": "u/1", "result": {"image": image, "n": np.int64(3), "nested": [{"x": image[0]}]}})
    back = UnitStore(tmp_path / "s", {"command": "sweep", "grid": ["kd=0,1"]}).load("u/1")
    assert np.array_equal(back["result"]["image"], image) and back["result"]["image"].dtype == np.float64
    assert back["result"]["n"] == 3 and np.array_equal(back["result"]["nested"][0]["x"], image[0])
    assert UnitStore(tmp_path / "s", {"command": "sweep", "grid": ["kd=0,1"]}).load("u/2") is None
    # only whole files: nothing temporary is left beside them
    assert not [p for p in (tmp_path / "s" / "units").iterdir() if ".tmp" in p.name]
    with pytest.raises(LightlabError, match=r"--resume .*holds the units of another run \(it differs in grid\)"):
        UnitStore(tmp_path / "s", {"command": "sweep", "grid": ["kd=0,2"]})


def test_a_unit_that_raises_is_an_error_record_and_the_rest_run():
    axes, units = points(FAULTY, ["kd=0.1,0.2,0.3,0.4"], {"raise_at": 0.2})
    outcome = run_units([u for u, _, _ in units], Backend("serial"), progress=False, summary=False)
    assert [("error" in r) for r in outcome.records] == [False, True, False, False]
    assert "planted failure at kd = 0.2" in outcome.errors[0]["error"]
    doc = sweep_document(FAULTY, axes, {"raise_at": 0.2}, None, outcome.by_id(), units, {})
    assert doc["summary"]["errors"] == 1 and doc["summary"]["verdict"] == "incomplete"
    # a Lambert lobe's albedo is kd exactly (the energy engine's quadrature of kd / pi cos)
    assert [p["max_albedo"] for p in doc["points"]] == pytest.approx([0.1, 0.3, 0.4], abs=1e-12)


def test_records_come_back_sorted_by_id_whatever_the_order_of_submission():
    units = [Unit(f"u/{k}", unit_seed_as_dict, (f"u/{k}",)) for k in (3, 1, 2, 0)]
    outcome = run_units(units, Backend("serial"), progress=False, summary=False)
    assert [r["id"] for r in outcome.records] == ["u/0", "u/1", "u/2", "u/3"]
    assert [r["result"]["seed"] for r in outcome.records] == [unit_seed(f"u/{k}") for k in range(4)]


def unit_seed_as_dict(unit_id: str) -> dict:
    return {"seed": unit_seed(unit_id)}


# ---- local processes ------------------------------------------------------------------------
GRID = ["exponent=0.1:1e6:log:8"]


def test_local_processes_give_the_serial_document():
    serial = document("normalized-blinn-phong", GRID, Backend("serial"))
    parallel = document("normalized-blinn-phong", GRID, Backend("processes", 2))
    assert without_run(parallel) == without_run(serial)
    # the seed's (m+8)/(8 pi) gains energy at normal incidence for every m of this grid (its closed
    # form there exceeds 1), and the engine's maximum over incidence is at least that, to within its
    # quadrature error (1e-12 here; 1e-10 leaves margin)
    for p in serial["points"]:
        normal = normal_incidence_albedo(p["params"]["exponent"])
        assert normal > 1 and p["max_albedo"] >= normal - 1e-10
    assert serial["summary"]["gains"] == 8


def normal_incidence_albedo(m: float) -> float:
    """The albedo at normal incidence of (m+8)/(8 pi) cos^m(theta_h), in closed form: there
    theta_h = theta_o / 2, and with c = cos(theta_o / 2) the integral 2 pi int f cos sin dtheta_o is
    (m+8)/4 * 4 [2 c^(m+4)/(m+4) - c^(m+2)/(m+2)] from c = 1/sqrt(2) to 1."""
    def primitive(c: float) -> float:
        return 2 * c ** (m + 4) / (m + 4) - c ** (m + 2) / (m + 2)

    return (m + 8) / 4 * 4 * (primitive(1.0) - primitive(2 ** -0.5))


def test_a_killed_local_worker_has_its_unit_retried_and_the_document_is_complete(tmp_path):
    marker = tmp_path / "crashed"
    fixed = {"crash_at": 0.3, "crash_marker": str(marker)}
    axes, units = points(FAULTY, ["kd=0.1,0.2,0.3,0.4,0.5,0.6"], fixed)
    outcome = run_units([u for u, _, _ in units], Backend("processes", 2), progress=False, summary=False)
    assert marker.exists(), "the planted crash did not happen"
    assert not outcome.errors and len(outcome.records) == 6
    crashed = outcome.by_id()[units[2][0].id]
    assert crashed["attempts"] == 2
    assert [r["result"]["max_albedo"] for r in outcome.records] == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
                                                                                 abs=1e-12)


# ---- Dask: a real LocalCluster of 2 worker processes -----------------------------------------
def test_a_dask_localcluster_gives_the_serial_document():
    serial = document("normalized-blinn-phong", GRID, Backend("serial"))
    dask = document("normalized-blinn-phong", GRID, Backend("dask", 2))
    assert without_run(dask) == without_run(serial)


def test_a_killed_dask_worker_has_its_unit_retried(tmp_path):
    marker = tmp_path / "crashed"
    fixed = {"crash_at": 0.3, "crash_marker": str(marker)}
    axes, units = points(FAULTY, ["kd=0.1,0.2,0.3,0.4,0.5,0.6"], fixed)
    outcome = run_units([u for u, _, _ in units], Backend("dask", 2), progress=False, summary=False)
    assert marker.exists(), "the planted crash did not happen"
    assert not outcome.errors
    assert [r["result"]["max_albedo"] for r in outcome.records] == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
                                                                                 abs=1e-12)


def test_an_unreachable_scheduler_is_one_line_and_exit_2_within_the_timeout(tmp_path):
    from lightlab.execution.backends import SCHEDULER_TIMEOUT_S

    t0 = time.monotonic()
    r = cli("sweep", "lambert", "--grid", "kd=0.1,0.2", "--scheduler", "tcp://127.0.0.1:9", "--out",
            str(tmp_path / "out"), cwd=tmp_path, timeout=SCHEDULER_TIMEOUT_S + 60)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines[-1] == (f"lightlab: error: --scheduler tcp://127.0.0.1:9: no Dask scheduler answered within "
                         f"{SCHEDULER_TIMEOUT_S:g} s"), r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()
    assert time.monotonic() - t0 < SCHEDULER_TIMEOUT_S + 30


def test_sweep_on_a_localcluster_writes_the_serial_document_and_its_page(tmp_path):
    grid = ["--grid", "exponent=0.1:1e6:log:6", "--grid", "kd=0,0.5"]
    r1 = cli("sweep", "normalized-blinn-phong", *grid, "--workers", "1", "--out", str(tmp_path / "a"), cwd=tmp_path)
    r2 = cli("sweep", "normalized-blinn-phong", *grid, "--scheduler", "local:2", "--out", str(tmp_path / "b"),
             cwd=tmp_path)
    assert r1.returncode == r2.returncode == 1, r1.stderr + r2.stderr  # the seed's normalisation gains energy
    a = json.loads((tmp_path / "a" / "sweep.json").read_text())
    b = json.loads((tmp_path / "b" / "sweep.json").read_text())
    assert without_run(a) == without_run(b)
    assert a["execution"]["backend"]["kind"] == "serial" and b["execution"]["backend"]["kind"] == "dask"
    assert b["execution"]["worker_processes"] == 2
    assert "12 units: 12 ran on a Dask LocalCluster of 2 worker processes" in r2.stderr
    assert (tmp_path / "b" / "index.html").is_file()


def test_a_failing_point_makes_the_sweep_exit_1_with_its_message(tmp_path):
    r = cli("sweep", FAULTY, "--grid", "kd=0.1,0.2,0.3", "--param", "raise_at=0.2", "--workers", "2",
            "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert r.returncode == 1, r.stderr
    assert "failed: kd=0.2: " in r.stdout and "eval raised ValueError: planted failure at kd = 0.2" in r.stdout
    doc = json.loads((tmp_path / "o" / "sweep.json").read_text())
    assert doc["summary"]["errors"] == 1 and len(doc["points"]) == 2


# ---- resume ---------------------------------------------------------------------------------
def test_a_sweep_interrupted_and_resumed_gives_the_same_document(tmp_path):
    args = ["sweep", FAULTY, "--grid", "kd=0:0.9:lin:10", "--param", "delay_s=0.002", "--workers", "1"]
    fresh = cli(*args, "--out", str(tmp_path / "fresh"), cwd=tmp_path)
    assert fresh.returncode == 0, fresh.stderr
    store = tmp_path / "store"
    env = dict(os.environ)
    env.pop("PYTEST_CURRENT_TEST", None)
    p = subprocess.Popen([*LIGHTLAB, *args, "--resume", str(store), "--out", str(tmp_path / "resumed")], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((store / "units").glob("*.json"))) < 3:
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    done = len(list((store / "units").glob("*.json")))
    assert p.returncode == 130 and 3 <= done < 10, (p.returncode, done, err)
    assert not (tmp_path / "resumed").exists(), "an interrupted sweep wrote its page"
    again = cli(*args, "--resume", str(store), "--out", str(tmp_path / "resumed"), cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    a = json.loads((tmp_path / "fresh" / "sweep.json").read_text())
    b = json.loads((tmp_path / "resumed" / "sweep.json").read_text())
    assert without_run(a) == without_run(b)
    assert b["execution"]["resumed"] == done


# ---- batches: several units per task --------------------------------------------------------
@pytest.mark.parametrize("backend", [Backend("processes", 2, batch=3), Backend("dask", 2, batch=4)],
                         ids=["processes", "dask"])
def test_batched_units_give_the_serial_records_and_survive_a_killed_worker(backend, tmp_path):
    marker = tmp_path / "crashed"
    fixed = {"crash_at": 0.5, "crash_marker": str(marker), "raise_at": 0.2}
    axes, units = points(FAULTY, ["kd=0.1:0.9:lin:9"], fixed)
    marker.touch()  # disarmed for the serial run: it would end this test's own process
    serial = run_units([u for u, _, _ in units], Backend("serial"), progress=False, summary=False)
    marker.unlink()  # armed: the batched run's worker dies at kd = 0.5, once
    batched = run_units([u for u, _, _ in units], backend, progress=False, summary=False)
    assert marker.exists(), "the planted crash did not happen"

    def strip(records):
        return [{k: v for k, v in r.items() if k in ("id", "result", "error")} for r in records]

    assert strip(batched.records) == strip(serial.records)
    assert len(batched.errors) == 1 and "planted failure at kd = 0.2" in batched.errors[0]["error"]


def test_scheduler_without_dask_says_how_to_install_it(tmp_path):
    """Dask is an optional extra: hidden from the command (a None entry in sys.modules makes its import
    fail, as when it is not installed), --scheduler is one line naming the extra, exit 2."""
    hide = "import sys; sys.modules['distributed'] = None; from lightlab.cli import main; sys.exit(main())"
    r = subprocess.run([sys.executable, "-c", hide, "sweep", "lambert", "--grid", "kd=0.1,0.2", "--scheduler",
                        "local:2", "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        "lightlab: error: --scheduler: Dask is not installed; pip install 'lightlab[distributed]' (the README's "
        "set-up, make setup, installs it)"], r.stderr
    assert not (tmp_path / "o").exists()


def test_the_self_tests_units_plant_each_fault_of_its_scenes_once():
    """Faults hold functions (they do not travel to a worker) and several share a name ("a light 1 %
    brighter" is planted in five scenes): each unit must plant its own fault, found by position."""
    from lightlab.checks.faults import FAULTS
    from lightlab.checks.selftest import selftest
    from lightlab.scene import load_scene

    scenes = [load_scene("inverse_square"), load_scene("fog_linear")]
    doc = selftest(with_mitsuba=False, scenes=scenes, matrix=True)
    expected = [(f.scene, f.check, f.name) for f in FAULTS if f.scene in ("inverse_square", "fog_linear")]
    assert [(r["scene"], r["check"], r["fault"]) for r in doc["faults"]] == expected
    assert len({f.name for f in FAULTS}) < len(FAULTS)  # names repeat: a lookup by name would plant the wrong one
    assert all(r["detected"] for r in doc["faults"] if r["clean"] != "not_evaluated")
