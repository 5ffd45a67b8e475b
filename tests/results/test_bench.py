"""Tests of the error-against-time benchmark (:mod:`lightlab.results.bench`).

What is checked, and where the expected values come from:

- :func:`~lightlab.checks.statistics.fit_slope` (the bench's slope fit) on synthetic curves ``e = 3 t^-0.5 (1 + sigma eps)``: the slope
  is -0.5 within a tolerance derived from the noise (the least-squares standard error
  ``sigma / sqrt(Sxx)`` in log space, times 5), and the reported standard error matches that
  prediction; exact power laws give their exponent to rounding.
- :func:`~lightlab.results.bench.time_to_threshold`: log-log interpolation is exact on a pure power law, so
  ``3 t^-0.5 = thr`` gives ``t = (3 / thr)^2`` in closed form; first-point and never-reached cases;
  :func:`~lightlab.results.bench.extrapolate_time` on the same law.
- :func:`~lightlab.results.bench.closed_form_image` (the radiance-invariance truth, the solid angle of each
  pixel's patch) against lightlab's converged render, an independent quadrature, to 1e-12.
- :func:`~lightlab.results.bench.run_bench` on a tiny budget: the output is well formed (keys, types,
  monotone spp, finite positive times, JSON round trip) and :func:`~lightlab.results.bench.main_lines` gives
  one line per image. Timing values are never asserted (speed is measured by the benchmark itself).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lightlab.results.bench import (
    closed_form_image,
    extrapolate_time,
    main_lines,
    time_to_threshold,
)
from lightlab.checks.statistics import fit_slope as slope_fit


# ---------------------------------------------------------------------------------------------
# Curve analysis on synthetic data
# ---------------------------------------------------------------------------------------------
def test_slope_fit_exact_power_law():
    t = np.geomspace(1e-3, 1e3, 9)
    for p in (-0.5, -1.0, -2.0):
        s, se = slope_fit(t, 3.0 * t**p)
        assert s == pytest.approx(p, abs=1e-12)
        assert se == pytest.approx(0.0, abs=1e-10)


@pytest.mark.parametrize("sigma", [0.01, 0.05])
def test_slope_fit_noisy_monte_carlo_curve(sigma):
    rng = np.random.default_rng(1234)
    t = np.geomspace(1e-2, 1e2, 25)
    e = 3.0 * t**-0.5 * (1.0 + sigma * rng.standard_normal(t.size))
    s, se = slope_fit(t, e)
    x = np.log(t)
    predicted_se = sigma / math.sqrt(float(np.sum((x - x.mean()) ** 2)))  # log(1 + sigma eps) ~ sigma eps
    assert abs(s + 0.5) < 5 * predicted_se
    assert 0.5 * predicted_se < se < 2.0 * predicted_se


def test_slope_fit_skips_unusable_points_and_refuses_too_few():
    s, _ = slope_fit([1.0, 4.0, 0.0, 16.0, 64.0], [1.0, 0.5, 0.3, 0.0, 0.125])  # t = 0 and e = 0 dropped
    assert s == pytest.approx(-0.5, abs=1e-12)
    s, se = slope_fit([1.0, 4.0], [1.0, 0.5])
    assert s == pytest.approx(-0.5) and math.isnan(se)
    with pytest.raises(ValueError):
        slope_fit([1.0], [1.0])
    with pytest.raises(ValueError):
        slope_fit([2.0, 2.0], [1.0, 0.5])


def test_time_to_threshold_closed_form():
    t = np.geomspace(1e-3, 10.0, 7)
    e = 3.0 * t**-0.5
    for thr in (30.0, 5.0, 1.0):
        got, how = time_to_threshold(t, e, thr)
        assert how == "interpolated"
        assert got == pytest.approx((3.0 / thr) ** 2, rel=1e-12)
    # already below at the first point; never reached; order of the input does not matter
    assert time_to_threshold(t, e, 1e3) == (pytest.approx(t[0]), "first point")
    assert time_to_threshold(t, e, 0.1) == (None, None)
    got, _ = time_to_threshold(t[::-1], e[::-1], 5.0)
    assert got == pytest.approx(0.36, rel=1e-12)


def test_time_to_threshold_takes_the_first_crossing():
    # a noisy curve that dips below, rises, then falls again: the first crossing counts
    got, how = time_to_threshold([1.0, 2.0, 3.0, 4.0], [1.0, 0.1, 0.3, 0.01], 0.2)
    assert how == "interpolated" and 1.0 < got < 2.0
    got, _ = time_to_threshold([1.0, 2.0], [1.0, 0.0], 1e-6)  # an exact zero: that point's time
    assert got == 2.0


def test_extrapolate_time_follows_the_fitted_line():
    t = np.array([1.0, 4.0, 16.0])
    assert extrapolate_time(t, 3.0 * t**-0.5, 3e-3) == pytest.approx(1e6, rel=1e-9)
    assert extrapolate_time(t, 3.0 * t**0.5, 1e-3) is None  # a rising curve never gets there


def test_unbounded_figures_are_capped_or_null():
    """The results document's one rule for numbers: finite floats; an unbounded value capped at the
    largest float, a figure that cannot be formed null with a note."""
    from lightlab.results.bench import _clean, _slope
    from lightlab.results import FLOAT64_MAX, jsonable

    t = np.array([1.0, 4.0, 16.0])
    # a nearly flat fit: the time to reach a low error overflows exp: capped, not an OverflowError
    assert extrapolate_time(t, 3.0 * t**-1e-6, 1e-300) == FLOAT64_MAX
    # two points: no standard error of the slope (fit_slope's NaN): null, and why
    two = _slope([1.0, 4.0], [1.0, 0.5])
    assert two["standard_error"] is None and "two points" in two["standard_error_note"]
    assert _number(two["slope"])
    cleaned = _clean({"speedup": np.float64(np.inf), "low": [-math.inf], "n": np.int64(3), "x": math.nan})
    assert cleaned == {"speedup": FLOAT64_MAX, "low": [-FLOAT64_MAX], "n": 3, "x": None}
    assert jsonable(cleaned) == cleaned


# ---------------------------------------------------------------------------------------------
# The closed-form truth
# ---------------------------------------------------------------------------------------------
def test_closed_form_image_matches_lightlab_quadrature():
    from lightlab.render.renderer import Renderer
    from lightlab.scene import load_scene

    scene = load_scene("radiance_invariance")
    renderer = Renderer(scene)
    for camera in scene.cameras:
        img, formula = closed_form_image(scene, camera)
        assert formula == "kd I Omega / (pi A)"
        ours = renderer.render(camera, 64).radiance
        assert np.max(np.abs(ours - img)) < 1e-12 * np.max(img)


def test_closed_form_image_only_where_it_applies():
    from lightlab.scene import load_scene

    for name in ("lambert_sphere", "spotlight", "area_light"):
        scene = load_scene(name)
        assert closed_form_image(scene, scene.cameras[0]) is None


# ---------------------------------------------------------------------------------------------
# The benchmark on a tiny budget (needs Mitsuba)
# ---------------------------------------------------------------------------------------------
def _usable() -> str | None:
    from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

    mitsuba = probe_mitsuba()
    if mitsuba.version is None:
        return mitsuba.message
    llvm = probe_llvm()
    variants = usable_variants(mitsuba, llvm)
    if not any(v.startswith("llvm_") and v.endswith("_rgb") for v in variants):
        return f"the energy part needs an llvm_*_rgb variant (usable: {variants}; {llvm.message})"
    return None


@pytest.fixture(scope="module")
def tiny_result():
    why = _usable()
    if why:
        pytest.skip(f"no usable Mitsuba JIT variant: {why}")
    from lightlab.results.bench import run_bench

    calls = []
    result = run_bench(tiny=True, progress=lambda done, total: calls.append((done, total)))
    return result, calls


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@pytest.mark.mitsuba
def test_tiny_bench_is_well_formed(tiny_result):
    result, calls = tiny_result
    assert json.loads(json.dumps(result, allow_nan=False)) == result
    from lightlab.results import jsonable

    jsonable(result)  # the results document's encoder: no NaN, no inf, nothing JSON cannot hold
    for key in ("machine", "mitsuba", "parameters", "scenes", "skipped", "energy", "targets", "seconds"):
        assert key in result
    assert calls and calls[-1][0] == calls[-1][1]
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
    assert 1 <= len(result["scenes"]) <= 2
    kinds = set()
    for label, entry in result["scenes"].items():
        evt = entry["error_vs_time"]
        assert evt["metric"] == "rel_l2"
        assert _number(evt["compile_seconds"]) and evt["compile_seconds"] >= 0
        assert isinstance(evt["threads"], int) and evt["threads"] >= 1
        assert isinstance(evt["variant"], str) and evt["variant"]
        assert evt["relmse_epsilon"] == pytest.approx(1e-2)
        truth = evt["truth"]
        kinds.add(truth["kind"])
        assert truth["kind"] in ("closed form", "mitsuba")
        assert _number(truth["standard_error"]) and truth["standard_error"] >= 0
        if truth["kind"] == "mitsuba":
            assert isinstance(truth["spp"], int) and truth["spp"] >= 1024
        spp = [row["spp"] for row in evt["mitsuba"]]
        assert spp == sorted(set(spp)) and spp[0] == 1 and spp[-1] <= 16
        for row in evt["mitsuba"]:
            for key in ("seconds", "error", "relmse"):
                assert _number(row[key]) and row[key] >= 0, (label, key, row)
            assert row["seconds"] > 0 and row["seeds"] == 1
            assert row["efficiency"] is None or _number(row["efficiency"])
        # lightlab renders to the tiny ladder's tolerances, each with its own estimate beside the
        # true error (against the closed form, or against its converged image for a Monte Carlo truth)
        assert [row["tolerance"] for row in evt["lightlab"]] == [1e-2, 1e-3]
        for row in evt["lightlab"]:
            for key in ("seconds", "error", "relmse", "estimated_error", "nodes_per_pixel"):
                assert _number(row[key]) and row[key] >= 0, (label, key, row)
            assert row["met"] is True and row["estimated_error"] <= row["tolerance"]
            assert (row["self_error"] is None) == (truth["kind"] == "closed form")
        assert _number(evt["lightlab_fixed_cost"]["seconds"]) and evt["lightlab_fixed_cost"]["seconds"] > 0
        d = entry["derived"]
        assert d["thresholds"] == [1e-2, 1e-3, 1e-4, 1e-5, 1e-6]
        est = d["lightlab"]["estimate"]
        assert est["of"] == 2 and 0 <= est["bounded"] <= 2
        assert entry["deep_target"]["met"] in (True, False, None) and isinstance(entry["deep_target"]["verdict"], str)
        levels = {"0.01", "0.001", "0.0001", "1e-05", "1e-06"}
        for side in ("mitsuba", "lightlab"):
            assert set(d[side]["time_to"]) == levels
            for v in d[side]["time_to"].values():
                assert v["seconds"] is None or (_number(v["seconds"]) and v["seconds"] > 0)
                assert v["how"] in (None, "interpolated", "first point", "extrapolated")
            assert d[side]["slope"] is None or _number(d[side]["slope"])
        assert d["lightlab"]["time_to"]["0.01"]["how"] != "extrapolated"  # lightlab is never extrapolated
        assert set(d["speedup"]) == levels
        target = entry["target"]
        assert target["met"] in (True, False, None) and isinstance(target["verdict"], str)
    assert "closed form" in kinds  # radiance_invariance


@pytest.mark.mitsuba
def test_tiny_bench_energy_is_well_formed(tiny_result):
    result, _ = tiny_result
    energy = result["energy"]
    assert energy["threshold"] == pytest.approx(1e-6)
    assert energy["cases"]
    for case in energy["cases"]:
        assert _number(case["closed_form"])
        samples = [row["samples"] for row in case["mitsuba"]]
        assert samples == sorted(samples) and samples[-1] <= 10**4
        for row in case["mitsuba"] + case["lightlab"]:
            assert _number(row["seconds"]) and row["seconds"] > 0
            assert _number(row["error"]) and row["error"] >= 0
        assert case["lightlab_production"]["error"] < 1e-9  # the production quadrature is exact here
    target = energy["target"]
    assert target["met"] in (True, False, None) and isinstance(target["verdict"], str)


@pytest.mark.mitsuba
def test_main_lines(tiny_result):
    result, _ = tiny_result
    lines = main_lines(result)
    assert all(isinstance(line, str) and line for line in lines)
    for label in result["scenes"]:
        assert sum(line.startswith(f"{label}: lightlab") for line in lines) == 1
    assert any(line.startswith("energy table:") for line in lines)


def test_run_bench_measures_the_scene_objects_it_is_given(monkeypatch):
    """A Scene passed to run_bench is measured as it is, never reloaded by its name (a user scene
    named like a shipped one keeps its own content); names are loaded once, at the top."""
    import dataclasses

    import lightlab.scene as scene_pkg
    from lightlab.results import bench
    from lightlab.scene import load_scene

    shipped = load_scene("radiance_invariance")
    mine = dataclasses.replace(shipped, description="a user's scene with a shipped name")
    assert bench._scenes([mine], tiny=False) == [mine]
    assert bench._scenes([mine], tiny=False)[0] is mine
    calls = []
    real = scene_pkg.load_scene
    monkeypatch.setattr(scene_pkg, "load_scene", lambda p: calls.append(p) or real(p))
    got = bench._scenes(["radiance_invariance", mine], tiny=False)
    assert calls == ["radiance_invariance"] and got[0] == shipped and got[1] is mine


def test_energy_sweep_passes_its_rules_and_patches_nothing():
    from lightlab.checks.energy import engine
    from lightlab.physics.brdfs import make_brdf
    from lightlab.results.bench import _energy_rules

    before = (engine.RULE_HIGH, engine.RULE_LOW)
    rules = _energy_rules(4)
    assert rules == ((4, 4, 4), (3, 3, 3))
    brdf = make_brdf("modified-phong", kd=0.0, ks=1.0, exponent=100.0)
    low, _ = engine.directional_albedo(brdf, 0.3, rules=rules)
    prod, _ = engine.directional_albedo(brdf, 0.3)
    assert (engine.RULE_HIGH, engine.RULE_LOW) == before
    assert prod == engine.directional_albedo(brdf, 0.3, rules=before)[0]
    assert low != prod  # a coarser rule gives another value
    with pytest.raises(ValueError):
        engine.directional_albedo(brdf, 0.3, rules=((4, 4), (3, 3)))
