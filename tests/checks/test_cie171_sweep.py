"""CIE 171 case 5.8 (the internally reflected component in a closed cube): the closed form against
the geometric series of bounces summed here, the printed Table 20 against it, the check on the
shipped scene (Mitsuba's interreflection sweep, measured live; lightlab's and Mitsuba's direct flux
balance), and Mitsuba's measurement shown able to fail: a cube with its ceiling missing leaks light,
and the measurement must say so by many standard errors."""

from __future__ import annotations

import dataclasses
import math

import pytest

from lightlab.checks.cie171.cases import CASES, STANDARD_TOLERANCE, SWEEP_58, interreflected_average
from lightlab.checks.cie171.check import check_cie171
from lightlab.checks.context import SceneRun
from lightlab.physics.photometry import luminous_from_rgb
from lightlab.results.environment import inspect_environment
from lightlab.scene import load_scene

WITH_MITSUBA = inspect_environment().ok
needs_mitsuba = pytest.mark.skipif(not WITH_MITSUBA, reason="needs a usable Mitsuba 3 variant ('lightlab doctor' "
                                   "says why)")
SCENE = "cie171_5_8_interreflection"
PHI, AREA = 10000.0, 6 * 4.0 * 4.0
"""The standard's source flux (lm) and the cube's surface S_T (m^2)."""


def bounces(rho: float, n: int = 20000) -> float:
    """The average interreflected illuminance summed bounce by bounce: after the direct light, the
    k-th reflection sends rho^k Phi back onto the faces (a closed room: nothing escapes), spread over
    S_T. Summed until the terms fall below 1e-17 of the first."""
    total, term = 0.0, rho * PHI / AREA
    for _ in range(n):
        if term < 1e-17 * PHI / AREA:
            break
        total += term
        term *= rho
    return total


@pytest.mark.parametrize("rho", SWEEP_58.values)
def test_closed_form_is_the_sum_of_the_bounces(rho):
    # rounding only: the series' partial sums carry about n ulps (n up to ~780 terms at rho = 0.95)
    assert math.isclose(interreflected_average(rho), bounces(rho), rel_tol=1e-12, abs_tol=1e-12)


def test_printed_table_within_tolerance_and_precision():
    # Table 20 prints three significant digits (four for 1979): every printed value must be the exact value
    # rounded to its printed digits (half a unit of the last digit), and so far within the standard's 5 %
    for rho, printed in zip(SWEEP_58.values, SWEEP_58.printed):
        exact = bounces(rho)
        places = len(printed.split(".")[1]) if "." in printed else 0
        assert abs(float(printed) - exact) <= 0.5 * 10.0 ** -places + 1e-12, (rho, printed, exact)
        if exact:
            assert abs(float(printed) / exact - 1) <= STANDARD_TOLERANCE


def test_without_mitsuba_the_sweep_is_not_evaluated_and_lightlab_passes():
    records = check_cie171(SceneRun(load_scene(SCENE), with_mitsuba=False, mitsuba_reason="no Mitsuba here"))
    lightlab = [r for r in records if r.renderer == "lightlab"]
    assert lightlab and all(r.passed for r in lightlab)
    flux = [r for r in lightlab if r.data.get("kind") == "flux"]
    assert len(flux) == 1 and flux[0].value <= 1e-9  # the bound on the balance
    mitsuba = [r for r in records if r.renderer == "mitsuba"]
    assert mitsuba and all(r.status.value == "not_evaluated" and r.reason == "no Mitsuba here" for r in mitsuba)


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    refs = tmp_path_factory.mktemp("refs")  # a fresh probe reference here, never in reference_scenes/refs
    return check_cie171(SceneRun(load_scene(SCENE), refs=refs))


@needs_mitsuba
def test_the_shipped_case_passes(records):
    assert all(r.passed for r in records), [(r.renderer, r.metric, r.value, r.detail) for r in records if not r.passed]
    kinds = {(r.renderer, r.data.get("kind")) for r in records}
    assert {("mitsuba", "sweep"), ("mitsuba", "published"), ("lightlab", "flux"), ("mitsuba", "flux")} <= kinds
    rows = records[0].data["sweep"]["rows"]
    assert [r["reflectance"] for r in rows] == list(SWEEP_58.values)
    for r in rows:
        assert math.isclose(r["exact"], bounces(r["reflectance"]), rel_tol=1e-12, abs_tol=1e-12)
        # Mitsuba within 5 of its own standard errors of the exact value (the record's Sidak bound is 3.34)
        assert abs(r["mitsuba"] - r["exact"]) <= 5 * r["mitsuba_sd"] + 1e-12, r


@needs_mitsuba
def test_mitsubas_measurement_sees_a_leaking_cube():
    from lightlab.mitsuba_bridge.render import render_interreflection

    scene = load_scene(SCENE)
    k = luminous_from_rgb((1.0, 1.0, 1.0))

    def average(s):
        faces = render_interreflection(s, 0.5, batches=8, spp=2048)
        mean = k * sum(m for m, _ in faces.values()) / 6  # over the six faces' area, a missing one counting 0
        sd = k * math.sqrt(sum(e * e for _, e in faces.values())) / 6
        return mean, sd

    exact = bounces(0.5)
    mean, sd = average(scene)
    assert abs(mean - exact) <= 5 * sd, (mean, sd, exact)
    open_top = dataclasses.replace(scene, shapes=tuple(s for s in scene.shapes if s.name != "ceiling"))
    mean_open, sd_open = average(open_top)
    # without its ceiling a sixth of the first bounce's light, and more of the later ones, leaves the room: the
    # average falls by far more than 10 standard errors
    assert (exact - mean_open) / sd_open > 10, (mean_open, sd_open, exact)
    assert CASES["5.8"].sweep is SWEEP_58


def test_a_cube_with_anything_else_inside_is_not_the_case(tmp_path):
    # the interreflection's room must be the six faces alone: a shelf inside changes every bounce
    from lightlab.scene.loader import REFERENCE_SCENES_DIR

    text = (REFERENCE_SCENES_DIR / f"{SCENE}.toml").read_text() + (
        '\n[[shapes]]\nname = "shelf"\ntype = "rectangle"\ncenter = [2.0, 2.0, 1.0]\nnormal = [0.0, 0.0, 1.0]\n'
        'size = [1.0, 1.0]\n')
    path = tmp_path / "cube_with_shelf.toml"
    path.write_text(text)
    records = check_cie171(SceneRun(load_scene(path), with_mitsuba=False))
    assert [r.status.value for r in records] == ["error"] and "shelf" in records[0].reason


def test_a_coloured_source_is_not_the_case(tmp_path):
    from lightlab.scene.loader import REFERENCE_SCENES_DIR

    text = (REFERENCE_SCENES_DIR / f"{SCENE}.toml").read_text()
    line = next(x for x in text.splitlines() if x.startswith("luminous_intensity"))
    text = text.replace(line, "intensity = [4.0, 4.5, 4.0]")
    path = tmp_path / "cube_green.toml"
    path.write_text(text)
    records = check_cie171(SceneRun(load_scene(path), with_mitsuba=False))
    assert [r.status.value for r in records] == ["error"] and "white" in records[0].reason


@needs_mitsuba
def test_the_records_fit_the_results_document(records):
    # what the report writes: every figure finite (rho = 0 has a zero standard error: no inf may reach the file)
    from lightlab.results import jsonable

    for r in records:
        jsonable(r.to_dict())
