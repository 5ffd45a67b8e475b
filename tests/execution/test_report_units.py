"""``lightlab report`` and ``lightlab reference`` on the execution layer: the same checks and
verdicts on a Dask LocalCluster of 2 workers as in one process, and Mitsuba references rendered on
a worker written only by the client, into its own cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from lightlab.mitsuba_bridge.references import load_reference
from lightlab.results.work import reference_unit, store_references
from lightlab.scene import load_scene

LIGHTLAB = [sys.executable, "-c", "import sys; from lightlab.cli import main; sys.exit(main())"]
SCENES = "cosine_law,spotlight,area_light"


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("PYTEST_CURRENT_TEST", None)
    return subprocess.run([*LIGHTLAB, *args], cwd=cwd, capture_output=True, text=True, timeout=400, env=env)


def verdicts(doc: dict) -> list:
    """Every check record's name, status, renderer, metric and value, scene by scene."""
    return [(s["name"], c["name"], c["status"], c.get("renderer"), c.get("metric"), c.get("value"))
            for s in doc["scenes"] for c in s["checks"]]


def test_report_on_a_localcluster_gives_the_checks_and_verdicts_of_a_serial_report(tmp_path):
    serial = cli("report", "--quick", "--scenes", SCENES, "--workers", "1", "--out", str(tmp_path / "a"), cwd=tmp_path)
    dask = cli("report", "--quick", "--scenes", SCENES, "--scheduler", "local:2", "--out", str(tmp_path / "b"),
               cwd=tmp_path)
    assert serial.returncode == dask.returncode == 0, serial.stderr[-2000:] + dask.stderr[-2000:]
    a = json.loads((tmp_path / "a" / "results.json").read_text())
    b = json.loads((tmp_path / "b" / "results.json").read_text())
    assert verdicts(a) and verdicts(a) == verdicts(b)
    assert a["summary"] == b["summary"]
    assert [c["verdict"] for c in a["stability"]["cases"]] == [c["verdict"] for c in b["stability"]["cases"]]
    assert b["execution"]["backend"] == {"kind": "dask", "workers": 2, "address": None, "batch": 1}
    assert {p["phase"]: p["worker_processes"] for p in b["execution"]["phases"]}["scenes"] == 2
    # the artefacts were written by the client from the arrays the workers returned
    for s in b["scenes"]:
        for img in s["images"]:
            assert (tmp_path / "b" / img["lightlab"]).is_file()


def test_a_reference_rendered_by_a_unit_is_written_only_by_the_client(tmp_path):
    refs = tmp_path / "refs"
    out = reference_unit("spotlight", "camera", 16, str(refs), None)
    assert not refs.exists(), "the unit wrote into the reference cache"
    (item,) = out["references"]
    assert item["kind"] == "image" and item["meta"]["spp"] == 16
    (path,) = store_references("spotlight", out["references"], str(refs))
    assert path.is_file() and path.parent == refs / "spotlight"
    scene = load_scene("spotlight")
    image, meta = load_reference(scene, scene.cameras[0], refs)
    # EXR stores float32: the mean read back is the unit's array rounded to float32
    assert np.array_equal(image.mean, item["mean"].astype(np.float32).astype(np.float64))
    assert int(meta["spp"]) == 16
