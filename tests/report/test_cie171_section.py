"""The page's CIE 171 section, built from real check records of shipped cases (lightlab's renders,
the committed Mitsuba probe references copied into a temporary folder) added to the hand-made
results document, and looked at in headless Chromium at 1280 x 800: the section and its contents
link are there, each case folds into one line with its verdict, an opened case shows one row per
standard point, the BEYOND PRINT badge on exactly the rows whose printed value lies further from the
exact value than half a unit of its last printed digit (decided here from the numbers, not from the
check's flag), no raw key or Python repr, and the page is no wider than the window. A failing case
opens itself and turns the section's verdict to FAIL."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import pytest

webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is in the test extra: pip install -e '.[test]'")
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

from lightlab.checks.cie171.check import check_cie171  # noqa: E402
from lightlab.checks.context import SceneRun  # noqa: E402
from lightlab.checks.faults import brighter  # noqa: E402
from lightlab.report.cie171 import cie171  # noqa: E402
from lightlab.results.environment import inspect_environment  # noqa: E402
from lightlab.scene import load_scene  # noqa: E402
from test_report import build, load_fixture, with_summary  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium")) if p and os.access(p, os.X_OK)), None)
CHROMEDRIVER = next((p for p in ("/usr/bin/chromedriver", shutil.which("chromedriver")) if p and os.access(p, os.X_OK)),
                    None)
WITH_MITSUBA = inspect_environment().ok
SCENES = ("cie171_5_3_area", "cie171_5_2_lambertian")


def _scene_entry(name: str, refs: Path, lightlab_scene=None) -> dict:
    scene = load_scene(name)
    run = SceneRun(scene, with_mitsuba=WITH_MITSUBA, mitsuba_reason="Mitsuba is not usable here", refs=refs,
                   lightlab_scene=lightlab_scene)
    records = [r.to_dict() for r in check_cie171(run)]
    return {"name": name, "description": scene.description, "declared_checks": ["cie171"], "images": [],
            "probes": [], "analytic_only": None, "notes": [], "checks": json.loads(json.dumps(records)),
            "timings": {"lightlab_s": 0.0, "mitsuba_s": 0.0}}


@pytest.fixture(scope="module")
def refs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("refs")
    for name in SCENES:
        shutil.copytree(ROOT / "reference_scenes" / "refs" / name, folder / name)
    return folder


def _doc(refs: Path, failing: bool = False) -> dict:
    doc = load_fixture()
    doc["scenes"] = [s for s in doc["scenes"] if s["name"] == "lambert_sphere"]
    faulty = brighter(load_scene(SCENES[0]), 1.001) if failing else None
    doc["scenes"] += [_scene_entry(SCENES[0], refs, faulty), _scene_entry(SCENES[1], refs)]
    return with_summary(doc)


def _beyond_print(printed: float, exact: float, places: int) -> bool:
    return abs(printed - exact) > 0.5 * 10.0 ** -places * (1 + 1e-9)


def _places(x: float) -> int:
    """Decimal places of a printed value as the check's table holds it (repr of the typed-in float)."""
    text = repr(float(x))
    return len(text.split(".")[1].rstrip("0")) if "." in text else 0


def test_the_section_from_the_document(refs):
    doc = _doc(refs)
    section = cie171(doc)
    assert [c["case"] for c in section["cases"]] == ["5.2-lambertian", "5.3"]  # the standard's order
    for c in section["cases"]:
        assert c["status"] == ("pass" if WITH_MITSUBA else "n/e")
        rows = next(x for x in next(s for s in doc["scenes"] if s["name"] == c["scene"]["name"])["checks"]
                    if x["data"].get("rows"))["data"]["rows"]
        assert len(c["rows"]) == len(rows) and c["unit"] == "lx"
        for shown, row in zip(c["rows"], rows):
            # 5.2 and 5.3 print two decimals; a printed 39.90 is held as 39.9, so at least two places
            assert shown["flagged"] == _beyond_print(row["published"], row["exact"], max(2, _places(row["published"])))
    assert section["flagged"] == sum(r["flagged"] for c in section["cases"] for r in c["rows"])


def test_a_failing_case_fails_the_section(refs):
    section = cie171(_doc(refs, failing=True))
    assert [c["status"] for c in section["cases"]] == ["pass" if WITH_MITSUBA else "n/e", "fail"]


@pytest.fixture(scope="module")
def page(refs, tmp_path_factory):
    if CHROMIUM is None or CHROMEDRIVER is None:
        pytest.skip("headless Chromium not found; scripts/setup.sh installs Debian's chromium and chromium-driver")
    folder = tmp_path_factory.mktemp("cie171_page")
    build(folder, _doc(refs, failing=True))
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1280,800",
              f"--user-data-dir={tempfile.mkdtemp(prefix='lightlab-chromium-', dir=folder)}"):
        options.add_argument(a)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        driver.get((folder / "index.html").as_uri())
        yield driver, folder
    finally:
        driver.quit()


def test_the_section_on_the_page(page):
    d, folder = page
    links = [a.get_attribute("href").split("#")[1] for a in d.find_elements(By.CSS_SELECTOR, "header.top nav a")]
    assert "cie171" in links
    section = d.find_element(By.ID, "cie171")
    cases = section.find_elements(By.CSS_SELECTOR, "details.cie171-case")
    assert [c.get_attribute("id") for c in cases] == ["cie171-5-2-lambertian", "cie171-5-3"]
    # the failing 5.3 (lightlab's panel 0.1 % too bright) is open, the passing one folded
    assert cases[1].get_attribute("open") is not None and cases[0].get_attribute("open") is None
    assert "FAIL" in cases[1].find_element(By.TAG_NAME, "summary").text
    d.execute_script("document.querySelectorAll('details').forEach(x => { x.open = true; })")
    rows = cases[1].find_elements(By.CSS_SELECTOR, "table.cie171-points tbody tr")
    assert [r.find_element(By.TAG_NAME, "td").text for r in rows] == list("ABCDEFGHIJKLMN")
    # the badge exactly where the printed value is beyond print, decided from the page's own numbers
    for r in rows:
        cells = [c.text for c in r.find_elements(By.TAG_NAME, "td")]
        exact, printed = float(cells[2]), float(cells[3])
        # the page shows the exact value to 6 significant digits: a decision within that rounding of the
        # threshold cannot be made from the page (none of 5.3's points lies so close)
        margin = 0.5 * 10 ** (math.floor(math.log10(abs(exact))) - 5)
        distance = abs(printed - exact)
        if abs(distance - 0.005) > margin:
            assert ("BEYOND PRINT" in cells[4]) == (distance > 0.005), cells
    text = section.text
    for raw in ("dev_published", "dev_lightlab", "mitsuba_sd", "None", "nan", "{'", "_lambertian'"):
        assert raw not in text, raw
    width = d.execute_script("return [document.documentElement.scrollWidth, document.documentElement.clientWidth]")
    assert width[0] <= width[1], width
    d.save_screenshot(str(folder / "cie171_1280.png"))


def test_a_scene_that_does_not_state_its_case_is_shown_as_an_error(refs, tmp_path):
    # the 5.3 scene with its panel 1 cd/m^2 too bright: the check's one error record, and a page that shows it
    text = (ROOT / "reference_scenes" / "cie171_5_3_area.toml").read_text().replace(
        "luminance = 1000.0", "luminance = 1001.0")
    path = tmp_path / "cie171_5_3_area.toml"
    path.write_text(text)
    doc = _doc(refs)
    entry = _scene_entry(SCENES[1], refs)
    records = [r.to_dict() for r in check_cie171(SceneRun(load_scene(path), with_mitsuba=False))]
    assert [r["status"] for r in records] == ["error"] and "luminance" in records[0]["reason"]
    entry = dict(entry, name="cie171_5_3_wrong", checks=json.loads(json.dumps(records)))
    doc["scenes"].append(entry)
    doc = with_summary(doc)
    section = cie171(doc)
    wrong = next(c for c in section["cases"] if c["scene"]["name"] == "cie171_5_3_wrong")
    assert wrong["status"] == "fail" and "luminance" in wrong["published_missing"]
    html = build(tmp_path / "page", doc)  # the page builds (the template's strict undefined keys included)
    assert "the check could not judge this scene" in html and "1001" in html
