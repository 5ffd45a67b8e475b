"""Every check can fail: each planted fault of the matrix flips its check's verdict, and the
unperturbed shipped scene passes. Real renders and the committed Mitsuba references."""

from __future__ import annotations

import pytest

from lightlab.checks.faults import FAULTS, SCALE_FAULTS
from lightlab.checks.registry import REGISTRY
from lightlab.checks.selftest import E_FACTOR, run_matrix, sensitivity
from lightlab.checks.probes import PROBE_RTOL
from lightlab.results.environment import inspect_environment
from lightlab.scene import load_scene

WITH_MITSUBA = inspect_environment().ok


def test_every_check_has_a_planted_fault():
    assert {f.check for f in FAULTS} == set(REGISTRY)


@pytest.mark.parametrize("fault", FAULTS, ids=lambda f: f"{f.scene}-{f.check}-{f.renderer}-{f.name}")
def test_a_planted_fault_flips_the_verdict(fault):
    if fault.mitsuba and not WITH_MITSUBA:
        pytest.skip("needs a usable Mitsuba variant for the committed references ('lightlab doctor' says why)")
    (row,) = run_matrix((fault,), with_mitsuba=WITH_MITSUBA)
    assert row["clean"] == "pass", row
    assert row["planted"] == "fail", row


def test_the_probe_checks_detect_what_their_tolerance_allows():
    """lightlab's probes are judged to PROBE_RTOL: the smallest brightness error detected is that
    tolerance (to the search's bracket)."""
    rows = {r["check"]: r for r in sensitivity([load_scene("inverse_square")], with_mitsuba=WITH_MITSUBA)}
    for check in ("inverse_square", "cosine_law"):
        e = rows[check]["smallest_error"]
        assert PROBE_RTOL / E_FACTOR <= e <= PROBE_RTOL * E_FACTOR ** 2, rows[check]


@pytest.mark.skipif(not WITH_MITSUBA, reason="needs a usable Mitsuba variant for the committed references")
@pytest.mark.parametrize("name", ["lambert_sphere", "spotlight", "fog_exponential", "radiance_invariance",
                                  "phong_vs_blinn", "area_light", "photometric_point"])
def test_the_image_tests_detect_a_one_percent_brightness_error(name):
    (row,) = [r for r in sensitivity([load_scene(name)]) if r["check"] == "images"]
    assert row["smallest_error"] is not None and row["smallest_error"] < 0.01, row


def test_scale_faults_name_registered_checks():
    assert set(SCALE_FAULTS) <= set(REGISTRY)
