"""The report page as a user sees it: headless Chromium opens the page built from the hand-made
results document (``tests/data/results_small.json`` with the colour part and spectral scene of
``test_report.with_colour``).

Checks: the sections render, every image loads, the console stays free of errors, no request
leaves the machine (every URL the page asks for is ``file:`` or ``data:``), the in-place swap and
the zoom work, the chromaticity diagram is drawn where its chromaticities say and the out-of-gamut
and spectral badges show; a full-page screenshot is kept as a test artefact (in the test's temporary folder,
and in ``$LIGHTLAB_ARTEFACTS`` when that is set).

Debian's ``chromium`` and ``chromium-driver`` are installed by ``scripts/setup.sh`` (test extra);
the tests skip, saying so, only where they are missing.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import pytest

webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is in the test extra: pip install -e '.[test]'")
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

from test_report import COLOUR_SECTIONS, SRGB_PRIMARIES, build, load_fixture, with_colour  # noqa: E402
#   (the same fixture and artefacts)

CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser"))
                 if p and os.access(p, os.X_OK)), None)
CHROMEDRIVER = next((p for p in ("/usr/bin/chromedriver", shutil.which("chromedriver")) if p and os.access(p, os.X_OK)),
                    None)

pytestmark = pytest.mark.skipif(
    CHROMIUM is None or CHROMEDRIVER is None,
    reason=f"headless Chromium not found (chromium: {CHROMIUM or 'missing'}, chromedriver: {CHROMEDRIVER or 'missing'}); "
           "scripts/setup.sh installs Debian's chromium and chromium-driver with the test extra but could not here: "
           "'sudo apt-get install chromium chromium-driver'")

ARGUMENTS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
             "--disable-default-apps", "--window-size=1400,1000")
MAX_SCREENSHOT_HEIGHT = 16000


class Session:
    """What the page did while it loaded: the driver, the page's folder, the logs, the screenshot."""

    def __init__(self, driver, folder: Path, console: list[dict], requests: list[str], screenshot: Path):
        self.driver = driver
        self.folder = folder
        self.console = console
        self.requests = requests
        self.screenshot = screenshot


BROWSER_PAGES = ("chrome:", "chrome-untrusted:", "devtools:")
"""Documents of the browser's own user interface (its start page), whose requests are not the report's."""


def _requested_urls(performance_log: list[dict]) -> list[str]:
    """Every URL requested by a document other than the browser's own pages."""
    urls = []
    for entry in performance_log:
        message = json.loads(entry["message"])["message"]
        if message.get("method") == "Network.requestWillBeSent":
            params = message["params"]
            if not str(params.get("documentURL", "")).startswith(BROWSER_PAGES):
                urls.append(params["request"]["url"])
    return urls


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report_browser")
    build(folder, with_colour(load_fixture()))
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for a in ARGUMENTS:
        options.add_argument(a)
    profile = tempfile.mkdtemp(prefix="lightlab-chromium-", dir=folder)
    options.add_argument(f"--user-data-dir={profile}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        driver.set_page_load_timeout(30)
        driver.get("about:blank")
        driver.get_log("performance")  # drop what the browser's own start-up page asked for
        driver.get_log("browser")
        driver.get((folder / "index.html").as_uri())
        driver.execute_script("return document.fonts ? document.fonts.ready : null")
        height = int(driver.execute_script("return document.documentElement.scrollHeight"))
        driver.set_window_size(1400, min(height, MAX_SCREENSHOT_HEIGHT))
        screenshot = folder / "report.png"
        driver.save_screenshot(str(screenshot))
        if os.environ.get("LIGHTLAB_ARTEFACTS"):
            target = Path(os.environ["LIGHTLAB_ARTEFACTS"])
            target.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(screenshot, target / "report_browser.png")
        console = driver.get_log("browser")
        requests = _requested_urls(driver.get_log("performance"))
        yield Session(driver, folder, console, requests, screenshot)
    finally:
        driver.quit()


def test_every_section_renders(session):
    d = session.driver
    for sid in COLOUR_SECTIONS:
        el = d.find_element(By.ID, sid)
        assert el.is_displayed() and el.size["height"] > 50, sid
    assert not d.find_elements(By.ID, "error-vs-time")
    heights = d.execute_script("return Array.from(document.querySelectorAll('figure.plot svg'))"
                               ".map(s => s.getBoundingClientRect().height)")
    assert len(heights) == 16 and min(heights) > 100  # 15 and the chromaticity diagram


def test_every_image_loads(session):
    states = session.driver.execute_script(
        "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth])")
    assert len(states) == 25  # 3 comparisons x (swipe pair, 3 panels, 3 thumbnails of the folded row) + 1 render
    assert [s for s in states if not (s[1] and s[2] > 0)] == []


def test_no_console_errors(session):
    assert [e for e in session.console if e["level"] == "SEVERE"] == []


def test_no_request_leaves_the_machine(session):
    assert any(u.startswith("file://") and u.endswith("index.html") for u in session.requests)
    assert [u for u in session.requests if not u.startswith(("file://", "data:"))] == []


def test_the_slider_swaps_lightlab_and_mitsuba_in_place(session):
    d = session.driver
    figure = d.find_element(By.CSS_SELECTOR, "figure.cmp")
    over = figure.find_element(By.CSS_SELECTOR, "img.over")
    clip = "return arguments[0].style.clipPath"
    assert d.execute_script(clip, over) == "inset(0px 0px 0px 100%)"  # lightlab shown
    d.execute_script("arguments[0].value = 30; arguments[0].dispatchEvent(new Event('input'))",
                     figure.find_element(By.CSS_SELECTOR, "input.swipe-slider"))
    assert d.execute_script(clip, over) == "inset(0px 0px 0px 30%)"  # Mitsuba right of the handle
    figure.find_element(By.CSS_SELECTOR, "button.swap").click()
    assert d.execute_script(clip, over) == "inset(0px 0px 0px 100%)"
    figure.find_element(By.CSS_SELECTOR, "button.swap").click()
    assert d.execute_script(clip, over) in ("inset(0px)", "inset(0px 0px 0px 0%)")  # all Mitsuba


def test_pixelated_zoom(session):
    d = session.driver
    img = d.find_element(By.CSS_SELECTOR, "figure.cmp img.base")
    natural = d.execute_script("return arguments[0].naturalWidth", img)
    assert d.execute_script("return getComputedStyle(arguments[0]).imageRendering", img) == "pixelated"
    assert img.size["width"] == 16 * natural  # the default: the largest zoom within 256 pixels
    d.find_element(By.CSS_SELECTOR, "#images .zoom button[data-zoom='4']").click()
    assert img.size["width"] == 4 * natural
    d.find_element(By.CSS_SELECTOR, "#images .zoom button[data-zoom='auto']").click()
    assert img.size["width"] == 16 * natural


RECT = "var r = arguments[0].getBoundingClientRect(); return [r.left, r.top, r.width, r.height];"


def _rect(driver, css: str) -> list[float]:
    return driver.execute_script(RECT, driver.find_element(By.CSS_SELECTOR, css))


def test_the_colour_section_and_its_chromaticity_diagram(session):
    d = session.driver
    section = d.find_element(By.ID, "colour")
    assert section.is_displayed()
    assert d.find_element(By.CSS_SELECTOR, "header nav a[href='#colour']").text == "Colour & photometry"
    svgs = section.find_elements(By.CSS_SELECTOR, "figure.plot.chromaticity svg")
    assert len(svgs) == 1
    _, _, width, height = d.execute_script(RECT, svgs[0])
    assert width > 300 and height > 300  # legible at the page's width
    for gid in ("chromaticity-locus", "chromaticity-purples", "chromaticity-srgb", "chromaticity-white",
                "chromaticity-flag-2"):
        w, h = _rect(d, f"#{gid}")[2:]
        assert w > 0 and h > 0, gid


def test_the_diagram_is_drawn_where_the_chromaticities_are(session):
    """Screen geometry: equal aspect (the triangle's box as tall against wide as in xy), the
    700 nm light right of the triangle's red corner, the triangle inside the horseshoe."""
    d = session.driver
    tri = _rect(d, "#chromaticity-srgb")
    locus = _rect(d, "#chromaticity-locus")
    ring = _rect(d, "#chromaticity-flag-2")
    xs, ys = [p[0] for p in SRGB_PRIMARIES], [p[1] for p in SRGB_PRIMARIES]
    assert tri[3] / tri[2] == pytest.approx((max(ys) - min(ys)) / (max(xs) - min(xs)), rel=0.03)
    px_per_unit = tri[2] / (max(xs) - min(xs))
    centre = ring[0] + ring[2] / 2
    assert centre - (tri[0] + tri[2]) == pytest.approx((0.7347 - 0.64) * px_per_unit, abs=4)
    assert locus[0] < tri[0] and locus[1] < tri[1]
    assert locus[0] + locus[2] > tri[0] + tri[2] and locus[1] + locus[3] > tri[1] + tri[3]


def test_the_out_of_gamut_badge_is_visible(session):
    d = session.driver
    rows = d.find_elements(By.CSS_SELECTOR, "#colour-table tbody tr")
    flagged = d.find_elements(By.CSS_SELECTOR, "#colour-table tbody tr.out-of-gamut")
    assert len(rows) == 4 and len(flagged) == 1
    d.execute_script("arguments[0].scrollIntoView({block: 'center'})", flagged[0])
    badge = flagged[0].find_element(By.CSS_SELECTOR, ".badge.gamut-out")
    assert badge.is_displayed() and badge.text == "out of gamut"
    assert badge.size["width"] > 30 and badge.size["height"] > 8
    colour = d.execute_script("return getComputedStyle(arguments[0]).color", badge)
    assert colour == "rgb(192, 0, 0)"
    assert "not clipped" in flagged[0].text and "700 nm line" in flagged[0].text
    assert all(not r.find_elements(By.CSS_SELECTOR, ".badge.gamut-out") for r in rows if r != flagged[0])


def test_the_spectral_scene_carries_its_badge(session):
    d = session.driver
    badges = d.find_elements(By.CSS_SELECTOR, "#scene-table .badge.spectral")
    assert len(badges) == 1 and badges[0].is_displayed() and badges[0].text == "spectral"
    row = badges[0].find_element(By.XPATH, "./ancestor::tr")
    assert "radiance_invariance" in row.text and "95 wavelength nodes, 5 nm step" in row.text
    assert len(d.find_elements(By.CSS_SELECTOR, "#images details.cmp-row > summary .badge.spectral")) == 2


def test_a_screenshot_is_kept(session):
    data = session.screenshot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width >= 1000 and height > 3000


def test_the_request_check_sees_a_leaking_page(session):
    """The network check is not vacuous: a page with a remote image is caught (run last: it
    navigates away from the report)."""
    leak = session.folder / "leak.html"
    leak.write_text('<!DOCTYPE html><title>leak</title><img src="http://127.0.0.1:9/leak.png">')
    d = session.driver
    d.get_log("performance")
    d.get(leak.as_uri())
    urls = _requested_urls(d.get_log("performance"))
    assert "http://127.0.0.1:9/leak.png" in urls


# --- the page at 1280 x 800, as a reviewer opens it (issue 15) ---------------------------------------

VIEWPORT = (1280, 800)
FOLDED_HEIGHT_LIMIT = 15_000
"""CSS pixels: the folded page of a run three times the fixture's size (21 scenes; the full report of
the 16 reference scenes measured 13,700 px) stays under this, so the whole page scrolls in a few
screens; the long tables open on demand."""


def _bigger(doc: dict, copies: int = 3) -> dict:
    """The fixture's scenes ``copies`` times (renamed; the same artefacts), for the page's height."""
    out = json.loads(json.dumps(doc))
    out["scenes"] = [dict(json.loads(json.dumps(s)), name=f"{s['name']}_{k}") for k in range(copies) for s in doc["scenes"]]
    return out


REPORT_PAGE = os.environ.get("LIGHTLAB_REPORT_PAGE")
"""A real report's ``index.html`` to check as well (e.g. ``reports/latest/index.html`` after ``make
report``): the checks below that hold for every page run on it too."""


@pytest.fixture(scope="module", params=["fixture", "given page"])
def reviewer(request, tmp_path_factory):
    """A page in a 1280 x 800 window (no resizing): the page of :func:`_bigger`, and the page named
    by ``$LIGHTLAB_REPORT_PAGE`` where that is set."""
    folder = tmp_path_factory.mktemp("report_1280")
    if request.param == "fixture":
        build(folder, _bigger(with_colour(load_fixture())))
        page = folder / "index.html"
    elif REPORT_PAGE:
        page = Path(REPORT_PAGE).resolve()
    else:
        pytest.skip("no real report to check: set LIGHTLAB_REPORT_PAGE=reports/latest/index.html after 'make report'")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for a in ARGUMENTS[:-1] + (f"--window-size={VIEWPORT[0]},{VIEWPORT[1]}",):
        options.add_argument(a)
    options.add_argument(f"--user-data-dir={tempfile.mkdtemp(prefix='lightlab-chromium-', dir=folder)}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        driver.set_page_load_timeout(30)
        driver.get(page.as_uri())
        first = folder / f"first_screen_1280_{request.param.replace(' ', '_')}.png"
        driver.save_screenshot(str(first))
        if os.environ.get("LIGHTLAB_ARTEFACTS"):
            target = Path(os.environ["LIGHTLAB_ARTEFACTS"])
            target.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(first, target / first.name)
        yield driver, request.param
    finally:
        driver.quit()


def test_the_page_is_no_wider_than_the_window(reviewer):
    d, _ = reviewer
    for opened in (False, True):  # folded, and with every fold open
        if opened:
            d.execute_script("document.querySelectorAll('details').forEach(x => { x.open = true; })")
        widths = d.execute_script("""var vw = document.documentElement.clientWidth;
            return [document.documentElement.scrollWidth, vw, Array.from(document.querySelectorAll('main table, main figure, main svg'))
              .filter(e => e.getBoundingClientRect().right > vw + 0.5 || e.scrollWidth > e.clientWidth + 1)
              .map(e => e.tagName + '#' + e.id)]""")
        assert widths[0] <= widths[1] and widths[2] == [], (opened, widths)
    d.execute_script("document.querySelectorAll('details').forEach(x => { x.open = false; })")


def test_the_folded_page_is_under_its_height_limit(reviewer):
    d, _ = reviewer
    d.execute_script("document.querySelectorAll('details:not(.cmp-row.failed)').forEach(x => { x.open = false; })")
    height = d.execute_script("return document.documentElement.scrollHeight")
    assert height <= FOLDED_HEIGHT_LIMIT, height


def test_every_navigation_link_lands_with_its_heading_in_view(reviewer):
    d, _ = reviewer
    links = d.find_elements(By.CSS_SELECTOR, "header.top nav a")
    assert len(links) >= 6  # the fixture's sections (a full report has 10)
    for link in links:
        sid = link.get_attribute("href").split("#")[1]
        d.execute_script("window.scrollTo(0, document.documentElement.scrollHeight)")  # come from below too
        link.click()
        d.execute_script("return new Promise(r => setTimeout(r, 700))")  # smooth scrolling
        top, bottom, header = d.execute_script(
            f"var h = document.getElementById('{sid}').querySelector('h2').getBoundingClientRect();"
            "return [h.top, h.bottom, document.querySelector('header.top').getBoundingClientRect().bottom]")
        assert header <= top and bottom <= VIEWPORT[1] * 0.5, (sid, top, header)


def test_the_first_screen_answers_what_failed(reviewer):
    d, which = reviewer
    if which != "fixture":
        pytest.skip("the expected failures are the fixture's")
    d.execute_script("window.scrollTo(0, 0)")
    box = d.find_element(By.ID, "attention")
    assert box.is_displayed() and box.rect["y"] < VIEWPORT[1]
    rows = d.find_elements(By.CSS_SELECTOR, "#attention-table tbody tr")
    doc = _bigger(with_colour(load_fixture()))
    bad = [c["status"] for s in doc["scenes"] for c in s["checks"] if c["status"] != "pass"] + \
        [c["status"] for c in doc["colour"]["checks"] if c["status"] != "pass"]
    assert len(bad) == 10 and bad.count("fail") == 7  # what the document holds: 7 failures, 3 not evaluated
    shown = [r.find_element(By.CSS_SELECTOR, ".badge").text for r in rows]
    assert shown == ["FAIL"] * 7 + ["N/E"] * 3  # every one of them, failures first
    cards = d.find_elements(By.CSS_SELECTOR, ".cards.headlines .card")
    labels = [c.find_element(By.CSS_SELECTOR, ".label").text for c in cards]
    assert "checks" in labels and "inverse-square slope, lightlab" in labels and "worst albedo excess" in labels
    assert all(c.rect["y"] + c.rect["height"] <= VIEWPORT[1] for c in cards[:4])  # the first row of figures in view
    text = d.find_element(By.TAG_NAME, "body").text
    for raw in ("_s\n", "{'", "None", "rel_l2", "theta_deg", "standard_error"):
        assert raw not in text, raw


def test_no_console_errors_at_1280(reviewer):
    d, _ = reviewer
    assert [e for e in d.get_log("browser") if e["level"] == "SEVERE"] == []
