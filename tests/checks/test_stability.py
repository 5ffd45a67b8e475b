"""Tests of lightlab.checks.stability: every lightlab case against its mpmath truth, independent truths for
a few, and the shape of the Mitsuba findings (data, not pass/fail)."""

import json
import math

import mpmath
import numpy as np
import pytest

from lightlab.checks import stability
from lightlab.physics.brdfs import make_brdf
from lightlab.physics.brdfs.base import pow_cosine
from lightlab.physics.brdfs.blinn_phong import normalisation_exact
from lightlab.physics.lights import PointLight

CASES = stability.lightlab_cases()
KEYS = {"group", "name", "quantity", "lightlab", "truth", "mitsuba", "lightlab_rel_error", "mitsuba_rel_error",
        "tolerance", "verdict", "overflow", "finding", "extra"}


def _id(c):
    return f"{c['group']}/{c['name']}"


def _marks(c):
    return []


@pytest.mark.parametrize("case", [pytest.param(c, id=_id(c), marks=_marks(c)) for c in CASES])
def test_lightlab_case(case):
    assert set(case) == KEYS
    v = case["lightlab"]
    assert isinstance(v, float) and math.isfinite(v), "lightlab must never return NaN or Inf"
    tol = case["tolerance"]
    tol = math.inf if tol is None else tol  # null: no bound (an exact comparison decides the verdict)
    assert case["lightlab_rel_error"] <= tol
    assert case["verdict"] == "ok"
    if case["overflow"]:
        assert v == float(np.finfo(float).max)  # capped, never inf or a silent 0


def test_cases_cover_the_issue():
    names = {c["name"] for c in CASES}
    for m in stability.EXPONENTS:
        assert f"pow_cosine m={m:g} 1-cos=1e-12" in names
    assert "normalisation_exact m=1e+300" in names
    assert any(c["overflow"] for c in CASES)
    assert len({c["name"] for c in CASES}) == len(CASES)


# -- independent truths, computed here -------------------------------------------------------------
@pytest.mark.parametrize("m", [1e5, 1e8])
def test_pow_cosine_independent(m):
    with mpmath.workdps(50):
        truth = mpmath.exp(mpmath.mpf(m) * mpmath.log(1 - mpmath.mpf(1e-12)))
    v = float(pow_cosine(np.array(1e-12), m))
    assert abs(v - float(truth)) <= 1e-14 * float(truth)


def test_normalisation_exact_huge_independent():
    # for m = 1e300, 2^(-m/2) = 0 and (m+2)(m+4)/(8 pi m) = (m + 6 + 8/m)/(8 pi) ~ m / (8 pi)
    v = normalisation_exact(1e300)
    assert math.isfinite(v) and abs(v / (1e300 / (8 * math.pi)) - 1) < 1e-15


def test_inverse_square_span_independent():
    for d, want in ((1e-8, 1e16), (1e8, 1e-16)):
        e = float(PointLight((0.0, 0.0, d), intensity=1.0).illuminate([0.0, 0.0, 0.0]).E_perp[0])
        assert abs(e / want - 1) < 1e-15


def test_modified_phong_l_equals_v_independent():
    brdf = make_brdf("modified-phong", kd=0.2, ks=0.5, exponent=100.0)
    # wi = wo = (0.6, 0, 0.8): r.wo = 0.8^2 - 0.6^2 = 0.28
    with mpmath.workdps(50):
        truth = mpmath.mpf("0.2") / mpmath.pi + mpmath.mpf("0.5") * 102 / (2 * mpmath.pi) * mpmath.mpf("0.28") ** 100
    v = float(brdf.eval_grey([0.6, 0.0, 0.8], [0.6, 0.0, 0.8]))
    assert abs(v - float(truth)) <= 1e-12 * float(truth)


@pytest.fixture(scope="module")
def lightlab_result():
    """run_stability without Mitsuba (lightlab's float64 and float32 groups), once per module."""
    return stability.run_stability(with_mitsuba=False)


def test_rel_error_and_json(lightlab_result):
    assert stability.rel_error(0.0, mpmath.mpf("1e-500")) == 0.0
    assert stability.rel_error(float("inf"), 1.0) == math.inf
    r = lightlab_result
    json.dumps(r, allow_nan=False)
    assert r["summary"]["mitsuba"] == "skipped"
    lines = stability.summary_lines(r)
    assert len(lines) == len(r["cases"]) + 1 and all(isinstance(s, str) for s in lines)


def test_numbers_follow_the_results_rule(lightlab_result):
    """Finite JSON numbers or null only (no "inf"/"nan"/"1e-400" strings): what results.json accepts."""
    from lightlab.results import FLOAT64_MAX, jsonable
    from lightlab.results.schema import _numbers

    _numbers(jsonable(lightlab_result), [])  # raises on NaN, inf or a string standing in for a number
    by = {(c["group"], c["name"]): c for c in lightlab_result["cases"]}
    # a truth beyond float64: its nearest float64 (capped, flagged) and its decimal exponent from mpmath
    big = by[("magnitudes", "point light I=1e+300 d=1e-08")]
    assert big["truth"] == FLOAT64_MAX and big["overflow"] and big["extra"]["truth_overflow"]
    assert big["extra"]["truth_log10"] == 316.0 and big["extra"]["truth_exponent"] == 316
    assert big["tolerance"] is None and big["verdict"] == "ok"  # no bound: the cap itself is the verdict
    tiny = by[("magnitudes", "point light I=1e-310 d=1e+08")]
    assert tiny["truth"] == 0.0 and tiny["extra"]["truth_underflow"] and not tiny["overflow"]
    assert round(tiny["extra"]["truth_log10"]) == -326
    deep = by[("exponents", "beckmann D alpha=1 cos(h)=1e-8")]
    assert deep["truth"] == 0.0 and deep["extra"]["truth_exponent"] == -4342944819032486
    assert 1.0 <= deep["extra"]["truth_mantissa"] < 10.0
    assert abs(deep["extra"]["truth_log10"] + 4342944819032485.9) < 1.0
    # every case whose truth float64 holds carries no such entries
    assert all("truth_log10" not in c["extra"] for c in lightlab_result["cases"]
               if c["truth"] not in (0.0, FLOAT64_MAX) and c["truth"] is not None)


# -- Mitsuba findings: shape only --------------------------------------------------------------
@pytest.fixture(scope="module")
def mitsuba_result():
    pytest.importorskip("mitsuba")
    try:
        cases = stability.mitsuba_cases(spp_list=(65536,), grazing=(1e-2,))
    except Exception as exc:  # no usable variant here
        pytest.skip(f"mitsuba unusable: {exc}")
    return cases


def test_mitsuba_findings_reported(mitsuba_result):
    json.dumps(mitsuba_result, allow_nan=False)
    groups = {c["group"] for c in mitsuba_result}
    assert {"magnitudes", "accumulation", "huge_planes"} <= groups
    for c in mitsuba_result:
        assert set(c) == KEYS
        assert c["finding"]
        if c["lightlab"] is not None:
            assert math.isfinite(c["lightlab"])
        if c["verdict"] != "data":
            # Mitsuba's value, or null where it overflowed (flagged, and said in the finding)
            assert c["mitsuba"] is not None or (c["extra"].get("mitsuba_overflow") and "null" in c["finding"])
        for key in ("lightlab", "truth", "mitsuba", "lightlab_rel_error", "mitsuba_rel_error", "tolerance"):
            assert c[key] is None or (isinstance(c[key], float) and math.isfinite(c[key])), (c["name"], key)
    names = {c["name"]: c for c in mitsuba_result}
    assert "overflows to inf" in names["mitsuba overflow threshold"]["finding"]
    over = names["mitsuba point light I=1e+39 d=1"]  # float32 overflow: null, flagged, stated
    assert over["mitsuba"] is None and over["mitsuba_rel_error"] is None and over["extra"]["mitsuba_overflow"]
    assert "overflows to inf" in over["finding"] and over["verdict"] == "ok"
    assert stability._mitsuba_measured(over)  # so run_stability keeps it among the summary's findings
    assert "flushes to 0" in names["mitsuba underflow threshold"]["finding"]
    acc = [c for c in mitsuba_result if c["group"] == "accumulation"]
    assert all("mitsuba_passes" in c["extra"] for c in acc)


# -- the float32 group --------------------------------------------------------------------------------
F32_CASES = stability.float32_cases(images=False)
F32_MAX = (2.0 - 2.0**-23) * 2.0**127
"""float32's largest finite number (IEEE 754 binary32), written out here."""
EPS32 = 2.0**-23


@pytest.mark.parametrize("case", [pytest.param(c, id=_id(c)) for c in F32_CASES])
def test_float32_case(case):
    assert set(case) == KEYS and case["group"] == "float32"
    assert case["verdict"] in ("ok", "data"), case["finding"]
    assert case["finding"]
    v = case["lightlab"]
    if v is not None:
        assert isinstance(v, float) and math.isfinite(v), "no NaN or Inf leaves lightlab in float32 either"
    tol = case["tolerance"]
    tol = math.inf if tol is None else tol  # null: no bound (an exact comparison decides the verdict)
    if case["verdict"] == "ok":
        assert case["lightlab_rel_error"] <= tol
        # float64 is at least as accurate as float32's stated tolerance on every ok case
        assert case["extra"]["float64_rel_error"] <= tol
    if case["overflow"]:
        # outside float32's range: above -> its largest float, below its smallest subnormal -> 0
        assert case["extra"]["range"] in ("above", "below")
        assert v == (F32_MAX if case["extra"]["range"] == "above" else 0.0)


def test_float32_cases_cover_the_brief():
    names = {c["name"] for c in F32_CASES}
    assert len(names) == len(F32_CASES)
    for t in ("1e-06", "1e-09"):
        assert f"pow_cosine m=1e+06 1-cos={t}" in names and f"naive c**m m=1e+06 1-cos={t}" in names
    for m in stability.FLOAT32_EXPONENTS:
        assert f"blinn-phong m={m:g} 1-cos(h)=1/m" in names
    assert any("cos=1e-8" in n for n in names) and "cosine law threshold, tilted plane" in names
    for I, d in (("1e+30", "1e-08"), ("1e-30", "1e+08"), ("1", "1e-08"), ("1", "1e+08")):
        assert f"point light I={I} d={d}" in names
    ranges = {c["extra"].get("range") for c in F32_CASES if c["overflow"]}
    assert ranges == {"above", "below"}
    assert len({c["name"].split(" at ")[0] for c in F32_CASES if c["name"].startswith("albedo ")}) >= 6


def test_float32_independent_truths():
    by = {c["name"]: c for c in F32_CASES}
    # pow of a cosine 1e-6 from 1 at m = 1e6: exp(1e6 log(1 - 1e-6)), 8 (1 + m t) ulps of float32
    with mpmath.workdps(50):
        truth = mpmath.exp(mpmath.mpf(1e6) * mpmath.log(1 - mpmath.mpf(1e-6)))
        exact = mpmath.exp(mpmath.mpf(1e6) * mpmath.log(1 - mpmath.mpf(1e-9)))
        collapse = (1 - exact) / exact  # the relative error of 1 against the exact power
    assert abs(by["pow_cosine m=1e+06 1-cos=1e-06"]["lightlab"] / float(truth) - 1) <= 16 * EPS32
    # 1 - 1e-9 rounds to 1 in float32 (ulp of 1 below is 2^-24 = 6e-8): the naive power is 1
    assert np.float32(1.0) - np.float32(1e-9) == np.float32(1.0)
    c = by["naive c**m m=1e+06 1-cos=1e-09"]
    assert c["lightlab"] == 1.0 and abs(c["lightlab_rel_error"] / float(collapse) - 1) < 1e-6
    # E = 1e30 / (1e-8)^2 = 1e46 > 3.4e38 and 1e-30 / (1e8)^2 = 1e-46 < 1.4e-45
    assert by["point light I=1e+30 d=1e-08"]["lightlab"] == F32_MAX and by["point light I=1e+30 d=1e-08"]["overflow"]
    assert by["point light I=1e-30 d=1e+08"]["lightlab"] == 0.0 and by["point light I=1e-30 d=1e+08"]["overflow"]
    # the seed's (m+8)/(8 pi) at m = 8, normal incidence: (m+8)(2^(-m/2)+m)/((m+2)(m+4)) = 1.075
    a = by["albedo normalized-blinn-phong exponent=8 at 0 deg"]
    assert abs(a["lightlab"] / 1.075 - 1) <= 64 * EPS32 and abs(a["extra"]["float64"] / 1.075 - 1) <= 1e-13
    # a disk of radius 1e-20 m seen 1 m away: pi Le R^2 / (h^2 + R^2) = 2 pi 1e-40, a float32 subnormal
    d = by["disk light R=1e-20 on axis"]
    assert abs(d["lightlab"] / (2 * math.pi * 1e-40) - 1) <= 2.0**-149 / (2 * math.pi * 1e-40) + 64 * EPS32


def test_float32_images(lightlab_result):
    images = [c for c in lightlab_result["cases"] if c["group"] == "float32" and c["name"].startswith("image ")]
    assert len(images) == len(stability._F32_SCENES)
    for c in images:
        assert c["verdict"] == "ok" and c["lightlab"] <= stability.TOL32_IMAGE, c["finding"]
        assert c["extra"]["dtype"] == "float32" and not c["extra"]["overflow"]
        # a float32 rounding of float64 pixels would differ by at most half an ulp: these were computed
        assert c["extra"]["fraction_beyond_cast"] > 0.01


def test_run_stability_float32_group(lightlab_result):
    r = lightlab_result
    assert r["summary"]["groups"]["float32"] == len(F32_CASES) + len(stability._F32_SCENES)
    assert r["summary"]["failed"] == 0
    json.dumps(r, allow_nan=False)
    lines = [s for s in stability.summary_lines(r) if "/pow_cosine m=1e+06 1-cos=1e-09" in s]
    assert len(lines) == 1 and "float64 " in lines[0]
    assert "float32" not in stability.run_stability(with_mitsuba=False, with_float32=False)["summary"]["groups"]


def test_stability_cli_exit_0_with_data_cases(capsys, monkeypatch):
    from lightlab.cli import main

    monkeypatch.setattr(stability, "float32_cases", lambda: F32_CASES)  # the image renders are tested above
    assert main(["stability", "--no-mitsuba", "--json"]) == 0  # "data" findings are not failures
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"]["data"] > 0 and doc["summary"]["failed"] == 0


# -- the new Mitsuba cases: lightlab within tolerance, Mitsuba's findings as data --------------------------
NEW_MITSUBA = ("mitsuba vertex normals", "mitsuba normal length threshold", "mitsuba spot", "mitsuba disk light",
               "mitsuba directional light", "mitsuba grazing threshold")


def test_new_mitsuba_cases(mitsuba_result):
    new = [c for c in mitsuba_result if c["name"].startswith(NEW_MITSUBA)]
    names = {c["name"] for c in new}
    for length in (1.0, 1e-30, 0.0):
        assert f"mitsuba vertex normals of length {length:g}" in names
    assert {"mitsuba spot at its cutoff", "mitsuba spot 1e-06 rad inside its cutoff"} <= names
    assert {f"mitsuba disk light R={R:g}" for R in (1e-20, 1e-8, 1e3, 1e20)} <= names
    assert "mitsuba directional light at cos=1e-08, plane tilted 0 deg" in names
    for c in new:
        assert c["finding"]
        if c["verdict"] == "data":
            continue
        assert c["verdict"] == "ok" and c["lightlab_rel_error"] <= c["tolerance"], c["name"]
        assert isinstance(c["mitsuba"], float) and math.isfinite(c["mitsuba"]), "Mitsuba's value is a number"
    by = {c["name"]: c for c in new}
    # a zero normal reads 0 in Mitsuba (no NaN reaches the image); lightlab's documented limit is 0 too
    assert by["mitsuba vertex normals of length 0"]["mitsuba"] == 0.0
    assert by["mitsuba vertex normals of length 1"]["mitsuba_rel_error"] < 1e-6  # float32 rounding only


def test_new_mitsuba_thresholds(mitsuba_result):
    by = {c["name"]: c for c in mitsuba_result}
    # Mitsuba's thresholds are data of the machine (Dr.Jit compiles for the host CPU): each record
    # says which CPU it was measured on; the bounds below hold on any x86-64 CPU
    for c in mitsuba_result:
        assert set(c["extra"]["cpu"]["features"]) == {"avx2", "avx512f", "fma"}, c["name"]
    # normals: float32's squared length leaves its normal range below sqrt(1.2e-38) = 1.1e-19 and
    # rounds to 0 below sqrt(1.4e-45 / 2) = 2.6e-23. Where the threshold falls between those depends
    # on the CPU (denormals kept or flushed: below 1e-21 measured on an AVX-512 machine, 1.08e-19 on an
    # AVX2 one), so only what holds everywhere is asserted: both thresholds exist (a unit normal is
    # exact, one of length 1e-30 is lost), are far below any normal a user would write (1e-10), and
    # Mitsuba reads 0 no higher than where it starts to err (1 % slack: two separate bisections)
    c = by["mitsuba normal length threshold"]
    assert c["verdict"] == "data" and 0.0 < c["truth"] < 1e-10
    assert 0.0 < c["extra"]["zero_below"] < 1e-10 and c["extra"]["zero_below"] <= 1.01 * c["truth"]
    assert "reads 0 below" in c["finding"] and f"{c['extra']['zero_below']:.3g}" in c["finding"]
    # spot: float32 acos near 20 deg resolves ~eps32 / sin(20 deg) = 3.5e-7 rad; a 1 % error of the
    # ramp (c - theta) / (c - b) needs c - theta within ~100 times that: between 1e-6 and 1e-3 rad
    c = by["mitsuba spot cutoff threshold"]
    assert c["verdict"] == "data" and 1e-6 <= c["truth"] <= 1e-3
    assert c["extra"]["lit_beyond_cutoff_rad"] is None or c["extra"]["lit_beyond_cutoff_rad"] <= 1e-5
    # disks: lit between the two radii, 0 beyond them (both measured, see the finding). Decades wide,
    # and far from float32's subnormal range (R^2 ~ 1e-21 at the lower one), so flushing denormals or
    # not (the CPU-dependent part) cannot move them; FMA or not changes them by rounding only
    c = by["mitsuba disk light radius thresholds"]
    assert c["verdict"] == "data" and 1e-15 <= c["truth"] <= 1e-8 and 1e15 <= c["extra"]["zero_above_m"] <= 1e20
    # grazing: a tilted plane's float32 cosine is a dot product (absolute error ~1e-7): 1 % below ~1e-5
    c = by["mitsuba grazing threshold"]
    assert c["verdict"] == "data" and 1e-8 <= c["truth"] <= 1e-4
    assert c["extra"]["axis_aligned_threshold"] is None  # the cosine is a float32 coordinate: exact to 1e-12


def test_stability_builds_no_mitsuba_scene():
    """The Mitsuba scenes are the bridge's (lightlab.mitsuba_bridge.meters, render_image): the stability
    suite passes plain numbers and judges what comes back."""
    import ast
    import inspect

    source = inspect.getsource(stability)
    tree = ast.parse(source)
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    assert "mi" not in names
    for word in ("load_dict", "radiancemeter\"", "ScalarTransform4f", "mitsuba_bridge.runtime"):
        assert word not in source, word


def test_bridge_meters_measure_plain_configurations(mitsuba_result):
    """A point light of 1 W/sr 1 m above a white plane: E = 1 W/m^2; every meter builds its sensor with
    the bridge's one radiancemeter helper."""
    from lightlab.mitsuba_bridge import meters
    from lightlab.mitsuba_bridge.translate import radiancemeter

    assert meters.point_light_irradiance((0.0, 0.0, 1.0), 1.0) == pytest.approx(1.0, rel=1e-5)
    assert meters.directional_irradiance((0.0, 0.0, -1.0), 1.0, 0.0, (0.0, 0.0, 0.5), (0.0, 0.0, -1.0)) == \
        pytest.approx(1.0, rel=1e-5)
    m = radiancemeter((0.0, 0.0, 0.5), (0.0, 0.0, -1.0), 4)
    assert m["type"] == "radiancemeter" and m["film"]["width"] == m["film"]["height"] == 1


# -- the selection by scene features (a report of given scenes) ----------------------------------------
LAMP_TOML = """# A user's scene: a {light} over two surfaces.
name = "{name}"
description = "a user's lamp"
checks = []

{light_table}

[[shapes]]
name = "floor"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [{size}, {size}]
bsdf = {{ type = "lambert", kd = 0.5 }}

[[shapes]]
name = "vase"
type = "sphere"
center = [0.0, 0.0, 0.5]
radius = 0.5
bsdf = {bsdf}
"""
POINT = '[[lights]]\ntype = "point"\nposition = [0.0, 0.0, 3.0]\nintensity = 10.0'
DISK = ('[[shapes]]\nname = "lamp"\ntype = "disk"\ncenter = [0.0, 0.0, 3.0]\nnormal = [0.0, 0.0, -1.0]\n'
        'radius = 0.2\nbsdf = { type = "lambert", kd = 0.0 }\n\n[[lights]]\ntype = "area"\nshape = "lamp"\n'
        'radiance = 5.0')


def lamp(tmp_path, name="lamp", light=POINT, bsdf='{ type = "lambert", kd = 0.8 }', size=4.0):
    from lightlab.scene import load_scene

    path = tmp_path / f"{name}.toml"
    path.write_text(LAMP_TOML.format(name=name, light="lamp", light_table=light, bsdf=bsdf, size=size))
    return load_scene(str(path))


def test_case_sets_hold_the_full_suite():
    """The sets a feature can select are the full suite's cases, each once, in its order (no drift)."""
    full = stability.lightlab_cases() + F32_CASES
    parts = [c for name, cs in stability.CASE_SETS.items() if cs.kind != "mitsuba" and name != "float32 images"
             for c in cs.build(tuple(stability.BRDFS), stability.ACCUMULATION_SPP)]
    assert [(c["group"], c["name"]) for c in parts] == [(c["group"], c["name"]) for c in full]
    assert {n for sets in stability.FEATURE_CASES.values() for n in sets} <= set(stability.CASE_SETS)


def test_scene_features_follow_the_file(tmp_path):
    assert stability.scene_features([lamp(tmp_path)]) == {"lambert BRDF": ["lamp"], "point light": ["lamp"]}
    far = lamp(tmp_path, "far", light=DISK, bsdf='{ type = "beckmann", kd = 0.1, ks = 0.5, alpha = 0.2 }',
               size=1e4)  # a floor 10 km wide: float32 hit points far out
    assert stability.scene_features([far]) == {"lambert BRDF": ["far"], "beckmann BRDF": ["far"],
                                               "disk area light": ["far"], "far geometry": ["far"]}


def test_a_lambert_point_scene_runs_no_beckmann_case(tmp_path):
    r = stability.run_stability(with_mitsuba=False, features=stability.scene_features([lamp(tmp_path)]))
    names = [c["name"] for c in r["cases"]]
    assert not [n for n in names if "beckmann" in n.lower() or "smith G1" in n]
    assert not [n for n in names if n.startswith(("phong", "blinn", "pow_cosine", "disk light", "spot"))]
    # the point light's and Lambert's own cases
    assert {"point light at d=1e-08", "point light I=1e+30 d=1", "lambert l=v at cos=1e-8"} <= set(names)
    sets = {s["name"]: s for s in r["selection"]["case_sets"]}
    assert sets["point light magnitudes"]["selected_by"] == ["point light"]
    assert sets["grazing BRDFs"]["selected_by"] == ["lambert BRDF"]
    assert "Beckmann D and G1" not in sets and "Mitsuba point lights" in sets
    assert sets["Mitsuba point lights"]["cases"] == 0 and r["summary"]["mitsuba"] == "skipped"
    assert all(c["extra"]["case_set"] in sets for c in r["cases"])
    assert sum(s["cases"] for s in sets.values()) == len(r["cases"]) == r["summary"]["cases"]
    assert r["summary"]["failed"] == 0


def test_a_beckmann_scene_runs_the_beckmann_cases(tmp_path):
    scene = lamp(tmp_path, bsdf='{ type = "beckmann", kd = 0.1, ks = 0.5, alpha = 0.2 }')
    r = stability.run_stability(with_mitsuba=False, features=stability.scene_features([scene]))
    names = {c["name"] for c in r["cases"]}
    assert "beckmann D alpha=0.001 near peak tan=alpha/2" in names and "smith G1 alpha=1 cos=1e-08" in names
    assert "beckmann l=v at cos=1e-8" in names and "albedo beckmann alpha=0.05 at 0 deg" in names
    # the grazing rows are those of the scene's two families only
    grazing = {c["name"].split(" ")[0] for c in r["cases"] if c["extra"]["case_set"] == "grazing BRDFs"}
    assert grazing == {"lambert", "beckmann"}
    assert {f["feature"] for f in r["selection"]["features"]} == {"lambert BRDF", "beckmann BRDF", "point light"}


def test_a_ggx_scene_runs_the_ggx_and_fresnel_cases(tmp_path):
    scene = lamp(tmp_path, bsdf='{ type = "ggx", ks = 0.5, alpha = 0.2, fresnel = "conductor", eta = 0.2, k = 3.0 }')
    r = stability.run_stability(with_mitsuba=False, features=stability.scene_features([scene]))
    names = {c["name"] for c in r["cases"]}
    assert {"ggx D alpha=0.0001 peak", "ggx Lambda alpha=0.001 cos=1e-08", "fresnel conductor gold-like cos=1e-08",
            "ggx l=v at cos=1e-8", "albedo ggx alpha=1 at 0 deg"} <= names
    assert not [n for n in names if n.startswith("beckmann")]
    sets = {s["name"]: s for s in r["selection"]["case_sets"]}
    assert sets["GGX D and Lambda"]["selected_by"] == ["ggx BRDF"] and "Beckmann D and G1" not in sets
    assert r["summary"]["failed"] == 0


def test_ggx_lambda_case_shows_the_cancellation_it_avoids():
    """At alpha = 1e-4, cos = 0.5 (alpha^2 tan^2 = 3e-8) the textbook Lambda loses ~8 digits: the case
    says so, and lightlab's value is within 16 ulp of the 50-digit truth."""
    (case,) = [c for c in stability._ggx_cases() if c["name"] == "ggx Lambda alpha=0.0001 cos=0.5"]
    assert case["verdict"] == "ok" and case["lightlab_rel_error"] <= stability.TOL_ULP
    assert "textbook" in case["finding"]


def test_an_unknown_feature_is_refused():
    with pytest.raises(ValueError, match="unknown scene feature 'laser'"):
        stability.run_stability(with_mitsuba=False, features={"laser": ["x"]})


def test_mitsuba_unusable_is_reported_and_ctrl_c_stops_the_run(monkeypatch):
    """A Mitsuba set that raises reads as "unavailable" (lightlab's cases kept); Ctrl-C while Mitsuba
    is imported (a SystemError caused by the KeyboardInterrupt) stops the run instead."""
    import dataclasses

    def broken(fam, spp):
        raise RuntimeError("no variant")

    def interrupted(fam, spp):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("<built-in function __import__> returned a result with an exception set") from exc

    cs = stability.CASE_SETS["Mitsuba point lights"]
    monkeypatch.setitem(stability.CASE_SETS, "Mitsuba point lights", dataclasses.replace(cs, build=broken))
    r = stability.run_stability(features={"point light": ["lamp"]})
    assert r["summary"]["mitsuba"] == "unavailable: RuntimeError: no variant" and r["summary"]["cases"] > 0
    monkeypatch.setitem(stability.CASE_SETS, "Mitsuba point lights", dataclasses.replace(cs, build=interrupted))
    with pytest.raises(KeyboardInterrupt):
        stability.run_stability(features={"point light": ["lamp"]})
