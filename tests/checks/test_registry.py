"""The checks registry: every name the loader accepts has a function, every declared check gives a
record, a check that cannot run says so and never passes, a check that raises gives an error record."""

from __future__ import annotations

import pytest

from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord, Status
from lightlab.checks.registry import REGISTRY, evaluate
from lightlab.checks.summary import exit_status, summarise
from lightlab.errors import LightlabError
from lightlab.scene import load_scene, reference_scene_paths
from lightlab.scene.checks import CHECKS

SHIPPED = [p.stem for p in reference_scene_paths()]
SLOW = ("shading_models", "blinn_phong_exponents")  # tens of seconds of renders; their checks run in test_faults


def test_every_accepted_check_name_has_a_function_and_a_truth():
    assert set(REGISTRY) == set(CHECKS)
    for name, spec in REGISTRY.items():
        assert callable(spec.evaluate) and spec.truth and spec.truth != "not yet written", name


@pytest.mark.parametrize("name", [n for n in SHIPPED if n not in SLOW])
def test_every_declared_check_gives_a_record_without_mitsuba(name):
    """Without Mitsuba, each declared check still gives records: the Mitsuba ones not evaluated,
    with the reason; none disappears, none passes by default."""
    scene = load_scene(name)
    records = evaluate(SceneRun(scene, with_mitsuba=False, mitsuba_reason="no Mitsuba in this test"))
    for check in scene.checks:
        mine = [r for r in records if r.name == check]
        assert mine, f"{name}: declared check {check!r} gave no record"
    for r in records:
        if r.renderer == "lightlab":  # lightlab's own records are evaluated and pass on the shipped scenes
            assert r.status is Status.PASS, (name, r)
        else:  # Mitsuba's say why they were not evaluated
            assert r.status is Status.NOT_EVALUATED and r.reason == "no Mitsuba in this test" and not r.passed, (name, r)


def test_not_evaluated_fails_the_summary_and_the_exit_status():
    ok = CheckRecord.judge("fog", 0.0, 1e-9).to_dict()
    ne = CheckRecord.not_evaluated("images", "Mitsuba is not usable here").to_dict()
    assert ne["status"] == "not_evaluated" and ne["passed"] is False
    s = summarise([{"name": "x", "declared_checks": ["fog", "images"], "checks": [ok, ne], "analytic_only": None}])
    assert (s["passed"], s["not_evaluated"], s["verdict"]) == (1, 1, "fail")
    assert exit_status(s) == 1
    s = summarise([{"name": "x", "declared_checks": ["fog"], "checks": [ok], "analytic_only": None}])
    assert s["verdict"] == "pass" and exit_status(s) == 0


def test_a_declared_check_without_a_record_counts_as_not_evaluated():
    ok = CheckRecord.judge("fog", 0.0, 1e-9).to_dict()
    s = summarise([{"name": "x", "declared_checks": ["fog", "images"], "checks": [ok], "analytic_only": None}])
    assert s["not_evaluated"] == 1 and s["verdict"] == "fail"


def test_a_nan_figure_fails():
    assert CheckRecord.judge("fog", float("nan"), 1e-9).status is Status.FAIL


def test_a_check_that_raises_gives_an_error_record():
    def broken(probes):
        raise ValueError("planted: the renderer returned garbage")

    records = evaluate(SceneRun(load_scene("inverse_square"), with_mitsuba=False, probe_fault=broken),
                       ("inverse_square",))
    assert [r.status for r in records] == [Status.ERROR]
    assert "planted: the renderer returned garbage" in records[0].reason
    assert summarise([{"checks": [records[0].to_dict()], "declared_checks": ["inverse_square"]}])["verdict"] == "fail"


def _scene(checks: list[str], fog: dict) -> dict:
    """A Lambertian floor under a directional light, seen by a small camera, with ``fog``."""
    return {"name": "s", "checks": checks, "fog": fog,
            "lights": [{"type": "directional", "direction": [0.0, 0.0, -1.0], "irradiance": 1.0}],
            "shapes": [{"name": "floor", "type": "rectangle", "size": [4.0, 4.0],
                        "bsdf": {"type": "lambert", "kd": 0.5}}],
            "camera": {"origin": [0.0, -3.0, 1.0], "target": [0.0, 0.0, 0.0], "width": 8, "height": 8}}


LINEAR = {"mode": "linear", "start": 1.0, "end": 5.0}
EXPONENTIAL = {"mode": "exponential", "density": 0.1}


def test_the_loader_refuses_a_mitsuba_check_on_a_scene_mitsuba_cannot_render(scene_file):
    with pytest.raises(LightlabError) as err:
        load_scene(scene_file(_scene(["fog", "images"], LINEAR)))
    msg = str(err.value)
    assert "\n" not in msg and "'images'" in msg and "linear fog has no Mitsuba counterpart" in msg
    assert load_scene(scene_file(_scene(["fog"], LINEAR))).checks == ("fog",)


def test_the_loader_refuses_an_unknown_check(scene_file):
    with pytest.raises(LightlabError, match="unknown check 'highlight'"):
        load_scene(scene_file(_scene(["highlight"], EXPONENTIAL)))


def test_the_content_hash_ignores_checks_and_description(scene_file):
    a = load_scene(scene_file(_scene(["fog"], EXPONENTIAL), "s"))
    b = load_scene(scene_file(_scene(["fog", "images"], EXPONENTIAL) | {"description": "another"}, "s"))
    c = load_scene(scene_file(_scene(["fog"], EXPONENTIAL | {"density": 0.2}), "s"))
    assert a.content_hash == b.content_hash != c.content_hash
