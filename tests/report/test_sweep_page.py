"""The page of ``lightlab sweep`` (:mod:`lightlab.report.sweep_page`), built from documents of real
sweeps (:func:`lightlab.checks.energy.sweep.sweep_units` run serially, then
:func:`~lightlab.checks.energy.sweep.sweep_document`) and from hand-made ones for the shapes a small
real sweep does not have (1000 points, three axes).

The expected verdicts come from the physics, computed here without lightlab: the seed's normalised
Blinn-Phong ``(m+8)/(8 pi) (n.h)^m`` reflects more than it receives at normal incidence for every
m > 0 (its normal-incidence albedo, integrated here over the hemisphere with numpy, is above 1),
while Giesen's exact normalisation reflects exactly 1 there and less elsewhere.

The browser checks open the pages in headless Chromium at 1280 x 800 (as
``tests/report/test_report_browser.py`` does) and keep a screenshot in the test's folder and in
``$LIGHTLAB_ARTEFACTS`` when that is set.
"""

from __future__ import annotations

import html.parser
import itertools
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from lightlab.checks.energy.sweep import parse_axis, sweep_document, sweep_units
from lightlab.execution import Backend, run_units
from lightlab.report import plots
from lightlab.report.sections import fmt
from lightlab.report.sweep_page import SHOWN_ROWS, build_sweep_page, render_sweep_page

EXPONENTS = "exponent=0.1:1e6:log:12"


def run_sweep(spec: str, grids: list[str], fixed: dict | None = None) -> dict:
    """A real sweep's document, every point run in this process."""
    axes = [parse_axis(g) for g in grids]
    units = sweep_units(spec, axes, fixed or {}, None)
    outcome = run_units([u for u, _, _ in units], Backend("serial"), progress=False, summary=False)
    return sweep_document(spec, axes, fixed or {}, None, outcome.by_id(), units,
                          {"backend": {"kind": "serial"}, "where": outcome.where, "worker_processes": len(outcome.workers),
                           "resumed": outcome.resumed, "seconds": outcome.seconds})


@pytest.fixture(scope="module")
def seed_doc() -> dict:
    return run_sweep("normalized-blinn-phong", [EXPONENTS])


@pytest.fixture(scope="module")
def exact_doc() -> dict:
    return run_sweep("blinn-phong-exact", [EXPONENTS])


@pytest.fixture(scope="module")
def plane_doc() -> dict:
    """Unnormalised Blinn-Phong, ks = 0.5, over exponent x kd: gains at small m (and more with kd),
    conserves at large m: a boundary across the plane."""
    return run_sweep("blinn-phong", ["exponent=1:1e3:log:4", "kd=0,0.5"], {"ks": 0.5})


@pytest.fixture(scope="module")
def failing_doc() -> dict:
    """Two points that fail (a negative exponent), one that gains, one that conserves."""
    return run_sweep("normalized-blinn-phong", ["exponent=-1,8", "ks=0.5,1"])


# --- independent physics --------------------------------------------------------------------------

def normal_incidence_albedo(normalisation: float, m: float, n_theta: int = 400, n_phi: int = 8) -> float:
    """Directional albedo at normal incidence of ``C (n.h)^m``: the hemisphere integral of
    f cos(theta_o) by Gauss-Legendre in theta_o (and phi_o, which it does not depend on), the half
    vector built from the two directions."""
    t, wt = np.polynomial.legendre.leggauss(n_theta)
    theta = (t + 1) * (math.pi / 4)  # [0, pi/2]
    wt = wt * (math.pi / 4)
    p, wp = np.polynomial.legendre.leggauss(n_phi)
    phi, wp = (p + 1) * math.pi, wp * math.pi  # [0, 2 pi]
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    wo = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)
    h = wo + np.array([0.0, 0.0, 1.0])
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    f = normalisation * h[..., 2] ** m
    return float(np.sum(f * np.cos(th) * np.sin(th) * wt[:, None] * wp[None, :]))


def seed_normalisation(m: float) -> float:
    return (m + 8) / (8 * math.pi)


def exact_normalisation(m: float) -> float:
    return (m + 2) * (m + 4) / (8 * math.pi * (2 ** (-m / 2) + m))


def test_the_independent_integral_knows_its_closed_forms():
    """The reference is right before it judges the page: Lambert (m = 0, C = 1/pi) reflects 1;
    the seed's normalisation at m = 8 reflects 16 x 8.0625 / 120 = 1.075."""
    assert normal_incidence_albedo(1 / math.pi, 0.0) == pytest.approx(1.0, abs=1e-12)
    assert normal_incidence_albedo(seed_normalisation(8.0), 8.0) == pytest.approx(1.075, abs=1e-10)
    assert normal_incidence_albedo(exact_normalisation(30.0), 30.0) == pytest.approx(1.0, abs=1e-10)


# --- text of the page -----------------------------------------------------------------------------

class _Text(html.parser.HTMLParser):
    """The page's text as a reader sees it: every text node (SVG labels too), no style or script."""

    def __init__(self):
        super().__init__()
        self.parts: list[str] = []
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        self._skip += tag in ("style", "script")

    def handle_endtag(self, tag):
        self._skip -= tag in ("style", "script")

    def handle_data(self, data):
        if not self._skip:
            self.parts.append(data)


def text_of(page: str) -> str:
    parser = _Text()
    parser.feed(page)
    return " ".join(" ".join(parser.parts).split())


def verdict_of(page: str) -> str:
    return text_of(re.search(r'<p class="verdict-line[^"]*" id="verdict">(.*?)</p>', page, re.S).group(1))


def row_badges(page: str, table_id: str) -> list[str]:
    table = re.search(rf"<table class='fit' id='{table_id}'>(.*?)</table>", page, re.S).group(1)
    return re.findall(r"<span class='badge \w+'>(GAINS|OK|FAILED)</span>", table)


def test_the_seed_normalisation_gains_energy_at_every_point(seed_doc):
    values = parse_axis(EXPONENTS).values
    closed = [(m + 8) * (2 ** (-m / 2) + m) / ((m + 2) * (m + 4)) for m in values]  # Giesen's closed form
    expected = sum(a > 1 + 1e-7 for a in closed)
    assert expected == 12  # the physics says: every m > 0 gains
    # two points integrated here: the document's maximum over incidence is at least the normal-incidence albedo
    for k in (3, 4):  # m = 8.11, 35.1
        m = values[k]
        mine = normal_incidence_albedo(seed_normalisation(m), m)
        assert mine > 1.0 + 1e-3 and mine == pytest.approx(closed[k], abs=1e-10)
        point = seed_doc["points"][k]
        assert point["params"]["exponent"] == m
        assert point["max_albedo"] >= mine - 1e-9
        assert point["max_albedo"] == pytest.approx(mine, abs=1e-6) and point["argmax_deg"] == 0.0
    page = render_sweep_page(seed_doc)
    worst = max(seed_doc["points"], key=lambda p: p["excess"])
    sentence = verdict_of(page)
    assert sentence.startswith(f"GAINS Gains energy at {expected} of 12 points: the largest directional albedo is "
                               f"{fmt(worst['max_albedo'])} (max albedo − 1 = {fmt(worst['excess'])}) at exponent = "
                               f"{fmt(worst['params']['exponent'])}, θi = 0°"), sentence
    assert worst["params"]["exponent"] == values[3]  # nearest the seed's largest gain, m = 8 (1.075)
    badges = row_badges(page, "points-table")
    assert badges == ["GAINS"] * 12
    # largest excess first
    shown = [float(v) for v in re.findall(r"<tr class='gain'><td>.*?</td><td class='n'>[^<]*</td><td class='n'>[^<]*</td>"
                                         r"<td class='n'>([^<]*)</td>", page)]
    assert shown == sorted(shown, reverse=True) and len(shown) == 12
    assert "sweep-curve" in page and "energy-conserving boundary (max albedo = 1)" in page


def test_the_exact_normalisation_conserves_everywhere(exact_doc):
    for k in (3, 4):
        m = exact_doc["points"][k]["params"]["exponent"]
        mine = normal_incidence_albedo(exact_normalisation(m), m)
        assert mine == pytest.approx(1.0, abs=1e-10)
        assert exact_doc["points"][k]["max_albedo"] == pytest.approx(mine, abs=1e-6)
    page = render_sweep_page(exact_doc)
    sentence = verdict_of(page)
    assert sentence.startswith("CONSERVES Conserves energy at all 12 points (largest max albedo − 1: "), sentence
    assert "Gains energy" not in page and "GAINS" not in text_of(page)
    assert row_badges(page, "points-table") == ["OK"] * 12


def test_gaining_rows_come_first_then_failed_then_conserving(failing_doc):
    assert failing_doc["summary"]["errors"] == 2
    page = render_sweep_page(failing_doc)
    assert row_badges(page, "points-table") == ["GAINS", "FAILED", "FAILED", "OK"]
    assert "exponent must be a finite number &gt;= 0, got -1.0" in page  # the error message, escaped
    sentence = verdict_of(page)
    assert "Gains energy at 1 of 4 points" in sentence and "2 of 4 points failed" in sentence
    # on the plane: both failed cells crossed, a legend that says what the crosses are
    assert "failed point (grey: see the table)" in page


def test_the_page_has_no_raw_keys_or_reprs(seed_doc, plane_doc, failing_doc, exact_doc):
    raw = ("{'", "'}", "[", "None", "nan", "NaN", "True", "False", "inf")
    for doc in (seed_doc, plane_doc, failing_doc, exact_doc):
        keys = {k for p in doc["points"] for k in p} | set(doc["summary"]) | set(doc["execution"]) | set(doc)
        keys = {k for k in keys if "_" in k} | {"excess", "argmax"}
        text = text_of(render_sweep_page(doc))
        found = [k for k in (*raw, *sorted(keys)) if k in text]
        assert found == [], (doc["brdf"], found)


def test_the_figures_are_labelled(plane_doc):
    text = text_of(render_sweep_page(plane_doc))
    for label in ("points 8", "gaining energy", "conserving", "failed 0", "largest max albedo − 1",
                  "fixed parameters (--param) ks = 0.5", "incidence angles", "where it ran this process",
                  "worker processes 1", "run time (s)"):
        assert label in text, label


# --- the heat map -------------------------------------------------------------------------------

def svg_of(page: str, figure_id: str) -> str:
    return re.search(rf'<div class="plot[^"]*" id="{figure_id}">(<svg.*?</svg>)</div>', page, re.S).group(1)


def test_two_axes_draw_a_heat_map_with_its_boundary(plane_doc):
    s = plane_doc["summary"]
    assert 0 < s["gains"] < s["points"] == 8  # both sides of the boundary on the plane
    page = render_sweep_page(plane_doc)
    heat = svg_of(page, "heat-map")
    assert 'id="sweep-heat-map"' in heat and "<image" in heat  # the cells, as one image
    assert 'id="sweep-boundary"' in heat  # the contour max albedo − 1 = 0
    assert heat.count("<path") > 10
    labels = set(re.findall(r"<text[^>]*>([^<]+)</text>", heat))
    assert {"exponent", "kd", "max albedo − 1", "energy-conserving boundary (max albedo = 1)"} <= labels
    assert {"0", "10⁻²", "−10⁻²"} <= labels  # the diverging scale's ticks either side of 1
    worst = svg_of(page, "argmax-map")
    assert 'id="sweep-argmax-map"' in worst and "θi of the maximum (°)" in worst
    assert "Every maximum is at θi = 0°" in page  # what the flat θi map means, said
    # the gaining cells are the small exponents, and more of them with kd
    gains = {(p["params"]["exponent"], p["params"]["kd"]) for p in plane_doc["points"] if p["verdict"] != "conserving"}
    assert (1.0, 0.0) in gains and (1000.0, 0.5) not in gains


def test_no_boundary_where_every_point_is_on_one_side():
    x = {"name": "exponent", "values": [1.0, 10.0, 100.0], "scale": "log"}
    y = {"name": "kd", "values": [0.0, 0.5], "scale": "list"}
    conserving = np.full((2, 3), -0.25)
    svg = plots.sweep_maps(x, y, [{"title": "t", "excess": conserving, "margin": conserving - 1e-7}], 1e-7)
    assert 'id="sweep-heat-map"' in svg and "sweep-boundary" not in svg and "energy-conserving" not in svg
    mixed = np.array([[0.1, 2e-6, -0.2], [0.2, 0.01, -0.1]])
    svg = plots.sweep_maps(x, y, [{"title": "t", "excess": mixed, "margin": mixed - 1e-7}], 1e-7)
    assert 'id="sweep-boundary"' in svg


def fake_doc(grid: list[dict], excess_of, brdf: str = "my_brdfs.py:Toy") -> dict:
    """A sweep document of made-up figures (``excess_of(params) -> max albedo − 1``)."""
    points = []
    for index in itertools.product(*(range(len(a["values"])) for a in grid)):
        params = {a["name"]: a["values"][i] for a, i in zip(grid, index)}
        e = excess_of(params)
        points.append({"id": "sweep/" + ".".join(map(str, index)), "index": list(index), "params": params,
                       "max_albedo": 1 + e, "excess": e, "argmax_deg": 0.0 if e > 0 else 60.0, "error_estimate": 1e-12,
                       "tolerance": 1e-7, "verdict": "gains energy" if e > 1e-7 else "conserving",
                       "hemispherical_albedo": 0.5, "reciprocity_error": 0.0, "min_value": 0.0})
    gains = sum(p["verdict"] != "conserving" for p in points)
    worst = max(points, key=lambda p: p["excess"])
    return {"kind": "lightlab sweep", "version": 1, "brdf": brdf, "fixed": {}, "grid": grid, "angles_deg": None,
            "summary": {"points": len(points), "evaluated": len(points), "gains": gains, "conserving": len(points) - gains,
                        "errors": 0, "max_excess": worst["excess"], "worst": worst["id"],
                        "verdict": "gains energy" if gains else "conserving"},
            "points": points, "errors": [], "execution": {"where": "4 local processes", "worker_processes": 4,
                                                          "resumed": 0, "seconds": 12.5}}


def test_more_than_two_axes_give_small_multiples_and_say_when_cut():
    grid = [{"name": "alpha", "values": [0.01, 0.1, 1.0], "scale": "log"},
            {"name": "kd", "values": [0.0, 0.5], "scale": "list"},
            {"name": "ks", "values": [round(0.1 * k, 1) for k in range(1, 15)], "scale": "list"}]
    doc = fake_doc(grid, lambda p: p["ks"] + p["kd"] - 0.9)
    page = render_sweep_page(doc)
    heat = svg_of(page, "heat-map")
    assert [f'id="sweep-heat-map-{k}"' in heat for k in range(13)] == [True] * 12 + [False]
    assert "the first 12 of 14 combinations of ks" in text_of(page)
    assert "ks = 0.1" in heat and "ks = 1.2" in heat and "ks = 1.3" not in heat


def test_a_thousand_points_stay_readable():
    grid = [{"name": "exponent", "values": list(np.geomspace(0.1, 1e6, 1000)), "scale": "log"}]
    doc = fake_doc(grid, lambda p: 2.0 / (p["exponent"] + 8) if p["exponent"] < 9.7e5 else -1e-3)
    assert 990 < doc["summary"]["gains"] < 1000
    page = render_sweep_page(doc)
    assert row_badges(page, "points-table") == ["GAINS"] * SHOWN_ROWS
    folded = re.search(r"<details class='long-table' id='all-points'><summary>(.*?)</summary>", page).group(1)
    assert folded.startswith("All 1000 points: the ")
    assert row_badges(page, "all-points-table") == (["GAINS"] * doc["summary"]["gains"]
                                                    + ["OK"] * doc["summary"]["conserving"])
    assert len(page) < 2_000_000


def test_build_sweep_page_writes_the_page(tmp_path, plane_doc):
    out = build_sweep_page(plane_doc, tmp_path / "index.html")
    assert out.read_text().startswith("<!DOCTYPE html>")
    with pytest.raises(Exception, match="does not exist"):
        build_sweep_page(plane_doc, tmp_path / "missing" / "index.html")


# --- in a browser, at 1280 x 800 --------------------------------------------------------------------

CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser"))
                 if p and os.access(p, os.X_OK)), None)
CHROMEDRIVER = next((p for p in ("/usr/bin/chromedriver", shutil.which("chromedriver")) if p and os.access(p, os.X_OK)),
                    None)
VIEWPORT = (1280, 800)
ARGUMENTS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
             "--disable-default-apps", f"--window-size={VIEWPORT[0]},{VIEWPORT[1]}")


@pytest.fixture(scope="module", params=["one axis", "two axes"])
def browser(request, tmp_path_factory, seed_doc, plane_doc):
    """A sweep page in a 1280 x 800 headless Chromium window, and a full-page screenshot of it."""
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is in the test extra: pip install -e '.[test]'")
    from selenium.webdriver.chrome.service import Service

    if CHROMIUM is None or CHROMEDRIVER is None:
        pytest.skip(f"headless Chromium not found (chromium: {CHROMIUM or 'missing'}, chromedriver: "
                    f"{CHROMEDRIVER or 'missing'}): 'sudo apt-get install chromium chromium-driver'")
    folder = tmp_path_factory.mktemp("sweep_page")
    doc = seed_doc if request.param == "one axis" else plane_doc
    page = build_sweep_page(doc, folder / "index.html")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for a in ARGUMENTS:
        options.add_argument(a)
    options.add_argument(f"--user-data-dir={tempfile.mkdtemp(prefix='lightlab-chromium-', dir=folder)}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        driver.set_page_load_timeout(30)
        driver.get(page.as_uri())
        yield driver, request.param, folder
    finally:
        driver.quit()


def test_the_page_fits_the_window_and_shows_its_heat_map(browser):
    d, which, folder = browser
    for opened in (False, True):  # folded, and with every fold open
        if opened:
            d.execute_script("document.querySelectorAll('details').forEach(x => { x.open = true; })")
        widths = d.execute_script("""var vw = document.documentElement.clientWidth;
            return [document.documentElement.scrollWidth, vw, Array.from(document.querySelectorAll('main table, main figure, main svg'))
              .filter(e => e.getBoundingClientRect().right > vw + 0.5 || e.scrollWidth > e.clientWidth + 1)
              .map(e => e.tagName + '#' + e.id)]""")
        assert widths[0] <= widths[1] and widths[2] == [], (which, opened, widths)
    d.execute_script("document.querySelectorAll('details').forEach(x => { x.open = false; })")
    d.execute_script("window.scrollTo(0, 0)")
    box = d.execute_script("var r = document.querySelector('#heat-map svg').getBoundingClientRect();"
                           "return [r.left, r.top, r.width, r.height]")
    assert box[2] > 450 and box[3] > 300, box  # legible
    assert box[1] + box[3] <= VIEWPORT[1], box  # the whole plot in the first screen
    gid = "sweep-strip" if which == "one axis" else "sweep-heat-map"
    cells = d.execute_script(f"var r = document.getElementById('{gid}').getBoundingClientRect(); return [r.width, r.height]")
    assert cells[0] > 300 and cells[1] > (10 if which == "one axis" else 150), cells
    verdict = d.find_element("id", "verdict")
    assert verdict.is_displayed() and verdict.text.startswith("GAINS")
    assert [e for e in d.get_log("browser") if e["level"] == "SEVERE"] == []
    height = int(d.execute_script("return document.documentElement.scrollHeight"))
    d.set_window_size(VIEWPORT[0], min(height + 140, 16000))  # the window's frame: the whole page in view
    shot = folder / f"sweep_page_1280_{which.replace(' ', '_')}.png"
    d.save_screenshot(str(shot))
    d.set_window_size(*VIEWPORT)
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(data[16:20], "big") == VIEWPORT[0]
    if os.environ.get("LIGHTLAB_ARTEFACTS"):
        target = Path(os.environ["LIGHTLAB_ARTEFACTS"])
        target.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(shot, target / shot.name)
