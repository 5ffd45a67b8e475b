"""lightlab.results.measure: a report of given scenes runs what those scenes need (the energy of their
own BRDFs, the stability cases of their features), the global sections only when named."""

from __future__ import annotations

import dataclasses

import pytest

from lightlab.results import measure, read_results, write_results

# A user's scene, in the style of the reference scenes: a point light over three surfaces, two of them
# with the same BRDF; checks are analytic only (no Mitsuba render).
USER_SCENE = """# A desk lamp (point light, 2 W/sr) 1 m above a matte desk and a matte book on it, and a
# glossy mug. Expected at the probe: E = I / d^2 = 2 W/m^2.
name = "desk"
description = "a point light over a desk, a book and a mug"
checks = ["inverse_square"]

[[lights]]
type = "point"
position = [0.0, 0.0, 1.0]
intensity = 2.0

[[shapes]]
name = "desk"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [2.0, 1.0]
bsdf = { type = "lambert", kd = 0.5 }

[[shapes]]
name = "book"
type = "disk"
center = [0.6, 0.2, 0.01]
normal = [0.0, 0.0, 1.0]
radius = 0.1
bsdf = { type = "lambert", kd = 0.5 }

[[shapes]]
name = "mug"
type = "sphere"
center = [-0.6, 0.0, 0.1]
radius = 0.08
bsdf = MUG

[[probes]]
name = "desk under the lamp"
shape = "desk"
position = [0.0, 0.0, 0.0]
view = [0.0, 0.0, 1.0]
"""
PHONG_MUG = '{ type = "modified-phong", kd = 0.2, ks = 0.4, exponent = 50.0 }'
BECKMANN_MUG = '{ type = "beckmann", kd = 0.2, ks = 0.4, alpha = 0.3 }'

# what the file states, written out here: family, parameters, surfaces
STATED = {("lambert", (("kd", 0.5),)): ["desk", "book"],
          ("modified-phong", (("exponent", 50.0), ("kd", 0.2), ("ks", 0.4))): ["mug"]}


def no_mitsuba(monkeypatch):
    """The run as on a machine without Mitsuba: what it selects does not depend on this one."""
    real = measure.inspect_environment

    def env():
        return dataclasses.replace(real(), ok=False, fix="Mitsuba is switched off in this test")

    monkeypatch.setattr(measure, "inspect_environment", env)


def report(tmp_path, monkeypatch, mug=PHONG_MUG, **kw) -> dict:
    no_mitsuba(monkeypatch)
    path = tmp_path / "desk.toml"
    path.write_text(USER_SCENE.replace("MUG", mug))
    doc = measure.run_suite(tmp_path / "out", scenes=[str(path)], quick=True, progress=False, **kw)
    write_results(tmp_path / "results.json", doc)  # a valid document
    return read_results(tmp_path / "results.json")


@pytest.fixture(scope="module")
def desk(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    try:
        yield report(tmp_path_factory.mktemp("desk"), mp)
    finally:
        mp.undo()


def stated_params(row: dict, keys) -> tuple:
    return tuple(sorted((k, row["params"][k]) for k in keys))


def test_energy_of_exactly_the_scenes_brdfs(desk):
    rows = desk["energy"]
    got = {(r["brdf"], stated_params(r, dict(key[1]))): [u["surface"] for u in r["used_by"]]
           for r in rows for key in STATED if key[0] == r["brdf"]}
    assert got == STATED and len(rows) == len(STATED)  # each distinct BRDF once, no built-in table
    assert all(u["scene"] == "desk" for r in rows for u in r["used_by"])
    assert all(r["verdict"] == "conserving" for r in rows)
    left = {e["scene"]: e["why"] for e in desk["options"]["left_out"]}
    why = left["the energy table of the built-in BRDFs"]
    assert "own BRDFs (2: lambert (kd 0.5, ks 0); modified-phong (kd 0.2, ks 0.4, exponent 50))" in why
    assert "--sections energy" in why


def test_stability_of_its_features_only(desk):
    st = desk["stability"]
    assert [f["feature"] for f in st["selection"]["features"]] == ["lambert BRDF", "modified-phong BRDF",
                                                                  "point light"]
    names = [c["name"] for c in st["cases"]]
    assert not [n for n in names if "beckmann" in n.lower()]  # no Beckmann surface
    assert not [n for n in names if n.startswith(("disk light", "spot", "mitsuba"))]  # no such light, no Mitsuba
    assert "point light at d=1e-08" in names and "modified-phong l=v" in names
    why = {e["scene"]: e["why"] for e in desk["options"]["left_out"]}["the full numerical-stability suite"]
    assert "(lambert BRDF, modified-phong BRDF, point light)" in why and "--sections stability for all" in why


def test_no_published_colour_values(desk):
    assert desk["colour"]["checks"] == [] and desk["options"]["sections"] == []
    assert "the published colour and photometric values" in {e["scene"] for e in desk["options"]["left_out"]}
    assert {c["name"] for c in desk["scenes"][0]["checks"]} == {"inverse_square"}  # the scene's own check


def test_a_beckmann_surface_brings_its_cases(tmp_path, monkeypatch):
    doc = report(tmp_path, monkeypatch, mug=BECKMANN_MUG)
    names = {c["name"] for c in doc["stability"]["cases"]}
    assert "beckmann D alpha=0.001 near peak tan=alpha/2" in names and "beckmann l=v at cos=1e-8" in names
    beckmann = [stated_params(r, ("alpha", "kd", "ks")) for r in doc["energy"] if r["brdf"] == "beckmann"]
    assert beckmann == [(("alpha", 0.3), ("kd", 0.2), ("ks", 0.4))] and len(doc["energy"]) == 2


def test_sections_stability_runs_the_full_suite(tmp_path, monkeypatch):
    from lightlab.checks.stability import float32_cases, lightlab_cases

    doc = report(tmp_path, monkeypatch, sections=["stability"])
    st = doc["stability"]
    assert "selection" not in st  # the full suite, not the scene's features
    full = {c["name"] for c in lightlab_cases() + float32_cases(images=False)}
    assert full <= {c["name"] for c in st["cases"]}  # Beckmann's and the disk lights' cases too
    assert "the full numerical-stability suite" not in {e["scene"] for e in doc["options"]["left_out"]}


def test_sections_energy_keeps_the_table_and_names_its_users(tmp_path, monkeypatch):
    doc = report(tmp_path, monkeypatch, mug='{ type = "lambert", kd = 1.0 }', sections=["energy"])
    table = measure.QUICK_ENERGY_CASES
    assert [(r["brdf"], {k: r["params"][k] for k in params}) for r, (_, params) in zip(doc["energy"], table)] == table
    # the mug's lambert kd 1 is a row of the table: named there; the desk's kd 0.5 follows it
    users = {(r["brdf"], r["params"]["kd"]): [u["surface"] for u in r.get("used_by", [])] for r in doc["energy"]}
    assert users[("lambert", 1.0)] == ["mug"] and users[("lambert", 0.5)] == ["desk", "book"]
    assert len(doc["energy"]) == len(table) + 1


SPECTRAL_SCENE = """# A white point light over a floor whose reflectance is a spectrum (peak 0.6 at 550 nm).
name = "green_floor"
checks = []

[[lights]]
type = "point"
position = [0.0, 0.0, 1.0]
intensity = 1.0

[[shapes]]
name = "floor"
type = "rectangle"
center = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
size = [1.0, 1.0]
bsdf = { type = "lambert", kd = { type = "samples", wavelengths = [400.0, 550.0, 700.0], values = [0.2, 0.6, 0.4] } }
"""


def test_a_spectral_reflectance_is_analysed_at_its_peak(tmp_path):
    from lightlab.scene import load_scene

    path = tmp_path / "green_floor.toml"
    path.write_text(SPECTRAL_SCENE)
    rows, left_out = measure.scene_energy([load_scene(str(path))], angles=[0.0])
    assert left_out == [] and len(rows) == 1
    assert rows[0]["params"]["kd"] == 0.6 and rows[0]["albedo"] == [0.6]  # the file's largest value
    assert "0.6 at 550 nm" in rows[0]["note"] and "upper bound" in rows[0]["note"]


def test_a_brdf_the_engine_cannot_analyse_is_left_out_with_its_reason(tmp_path, monkeypatch):
    from lightlab.errors import LightlabError
    from lightlab.scene import load_scene

    def refuse(brdf, angles_deg=None):
        if brdf.name == "modified-phong":
            raise LightlabError("no quadrature for this lobe")
        return real(brdf, angles_deg=angles_deg)

    real = measure.analyse_brdf
    monkeypatch.setattr(measure, "analyse_brdf", refuse)
    path = tmp_path / "desk.toml"
    path.write_text(USER_SCENE.replace("MUG", PHONG_MUG))
    rows, left_out = measure.scene_energy([load_scene(str(path))], angles=[0.0])
    assert [r["brdf"] for r in rows] == ["lambert"]
    assert left_out == [{"scene": "the energy of modified-phong (kd 0.2, ks 0.4, exponent 50)",
                         "why": "the energy engine cannot analyse it: no quadrature for this lobe (used by desk/mug)"}]
