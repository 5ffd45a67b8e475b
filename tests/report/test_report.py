"""``lightlab.report``: the page built from a small hand-made results document.

The fixture ``tests/data/results_small.json`` has seven scenes (inverse square, cosine law,
radiance invariance with images, shading models with a failing image, and three analytic-only
scenes: linear fog with a lightlab image, attenuation with a failing closed-form check, ambient) and
a small energy table. The tests write tiny EXR artefacts (8x8, one 12x8) for its images.

:func:`with_colour` adds the colour part of the document (``doc["colour"]``, see
:func:`lightlab.report.sections.colour`), computed here from published CIE and IEC values: a white
RGB light, a reddish RGB surface, a 700 nm line light (outside sRGB) and a black surface, their
photometry, the table of quantities and three published-value checks (one failing); and it marks
``radiance_invariance`` as a spectral scene.
"""

from __future__ import annotations

import json
import math
import re
import zlib
from pathlib import Path

import numpy as np
import pytest

from lightlab.errors import LightlabError
from lightlab.io.exr import write_exr

pytest.importorskip("OpenEXR")

from lightlab.report import build_page  # noqa: E402
from lightlab.report import images as previews  # noqa: E402
from lightlab.report import plots  # noqa: E402
from lightlab.report import sections  # noqa: E402

FIXTURE = Path(__file__).resolve().parents[1] / "data" / "results_small.json"
SHAPES = {("shading_models", "main"): (8, 12)}
"""(height, width) of each fixture image; 8x8 where not listed."""
SECTIONS = ("summary", "laws", "energy", "images", "shading", "environment")
COLOUR_SECTIONS = ("summary", "laws", "energy", "images", "colour", "shading", "environment")
"""The sections of the page of :func:`with_colour`'s document, in page order."""

# Published values the colour part is computed from (not from lightlab):
CMF_700 = (0.01135916, 0.004102, 0.0)
"""CIE 1931 2 degree colour-matching functions xbar, ybar, zbar at 700 nm (CIE 015:2018, table)."""
Y_NORMALISATION = 106.857
"""Integral of ybar over 360..830 nm (nm, rounded): the relative convention's divisor."""
LOCUS_CIE = {380: (0.1741, 0.0050), 460: (0.1440, 0.0297), 480: (0.0913, 0.1327), 500: (0.0082, 0.5384),
             520: (0.0743, 0.8338), 540: (0.2296, 0.7543), 560: (0.3731, 0.6245), 580: (0.5125, 0.4866),
             600: (0.6270, 0.3725), 620: (0.6915, 0.3083), 700: (0.7347, 0.2653), 780: (0.7347, 0.2653)}
"""Chromaticities of monochromatic light, CIE 1931 2 degree (published tables, 4 decimals)."""
SRGB_PRIMARIES = ((0.64, 0.33), (0.30, 0.60), (0.15, 0.06))
"""sRGB primaries R, G, B in CIE xy (IEC 61966-2-1)."""
D65 = (0.3127, 0.3290)
SRGB_TO_XYZ = ((0.4124, 0.3576, 0.1805), (0.2126, 0.7152, 0.0722), (0.0193, 0.1192, 0.9505))
"""Linear sRGB to CIE XYZ (IEC 61966-2-1)."""
XYZ_TO_SRGB = ((3.2406, -1.5372, -0.4986), (-0.9689, 1.8758, 0.0415), (0.0557, -0.2040, 1.0570))
K_M = 683.0
"""lm/W: maximum luminous efficacy (CIE; the candela's definition)."""
SPECTRAL_INFO = {"nodes": 95, "step_nm": 5.0, "mitsuba_variant": "llvm_ad_spectral",
                 "note": "RGB inputs are sent to Mitsuba as spectra (no upsampling)"}


def _mat(m, v) -> list[float]:
    return [sum(a * b for a, b in zip(row, v)) for row in m]


def _xy(XYZ) -> list[float] | None:
    total = sum(XYZ)
    return None if total == 0 else [XYZ[0] / total, XYZ[1] / total]


def _segment_distance(p, a, b) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    t = max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / (ax * ax + ay * ay)))
    return math.hypot(p[0] - a[0] - t * ax, p[1] - a[1] - t * ay)


def _colour_item(scene, element, kind, label, source, XYZ) -> dict:
    """One entry of ``colour.items``: the gamut check done here, by the inverse IEC matrix and the
    distance to the nearest edge of the sRGB triangle."""
    rgb = _mat(XYZ_TO_SRGB, XYZ)
    xy = _xy(XYZ)
    inside = all(c >= -1e-12 * max(XYZ[1], 0.0) for c in rgb)
    distance = 0.0 if inside or xy is None else min(
        _segment_distance(xy, SRGB_PRIMARIES[k], SRGB_PRIMARIES[(k + 1) % 3]) for k in range(3))
    min_rgb = 0.0 if inside else min(rgb) / XYZ[1]
    return {"scene": scene, "element": element, "kind": kind, "label": label, "source": source, "XYZ": list(XYZ),
            "xy": xy, "inside_srgb": inside, "distance_xy": distance, "min_rgb": min_rgb, "rgb": rgb}


def line_700_XYZ() -> list[float]:
    """XYZ of a 1 W/nm-integral line at 700 nm in the relative convention."""
    return [c / Y_NORMALISATION for c in CMF_700]


def colour_part() -> dict:
    """``doc["colour"]`` as :mod:`lightlab.results.measure` writes it (schema: ``lightlab.report.sections.colour``)."""
    K_D65 = 203.1  # stands for the D65 efficacy assumption; any number does for the page
    items = [
        _colour_item("inverse_square", "lights[0].intensity", "light", "RGB [1, 1, 1]", "rgb",
                     _mat(SRGB_TO_XYZ, [1.0, 1.0, 1.0])),
        _colour_item("shading_models", "shapes[0].brdf.kd", "surface", "RGB [0.8, 0.2, 0.1]", "rgb",
                     _mat(SRGB_TO_XYZ, [0.8, 0.2, 0.1])),
        _colour_item("radiance_invariance", "lights[0].intensity", "light", "700 nm line", "spectrum", line_700_XYZ()),
        _colour_item("ambient_phong", "shapes[1].brdf.kd", "surface", "RGB [0, 0, 0]", "rgb", [0.0, 0.0, 0.0]),
    ]
    return {
        "observer": "CIE 1931 2 degree",
        "white_point_xy": list(D65),
        "items": items,
        "photometry": [
            {"scene": "inverse_square", "light": "lights[0] point", "rows": [
                {"quantity": "radiant intensity", "radiometric": 1.0, "radiometric_unit": "W/sr",
                 "photometric": K_D65, "photometric_unit": "cd", "basis": "RGB, assumed D65 white"},
                {"quantity": "radiant flux", "radiometric": 4 * math.pi, "radiometric_unit": "W",
                 "photometric": 4 * math.pi * K_D65, "photometric_unit": "lm", "basis": "RGB, assumed D65 white"}]},
            {"scene": "radiance_invariance", "light": "lights[0] point", "rows": [
                {"quantity": "radiant intensity", "radiometric": 1.0, "radiometric_unit": "W/sr",
                 "photometric": K_M * CMF_700[1], "photometric_unit": "cd", "basis": "spectrum 700 nm line"}]},
        ],
        "quantities": [
            {"radiometric": "radiant flux", "symbol": "Phi", "unit": "W", "photometric": "luminous flux",
             "photometric_symbol": "Phi_v", "photometric_unit": "lm"},
            {"radiometric": "radiant intensity", "symbol": "I", "unit": "W/sr", "photometric": "luminous intensity",
             "photometric_symbol": "I_v", "photometric_unit": "cd"},
            {"radiometric": "irradiance", "symbol": "E", "unit": "W/m^2", "photometric": "illuminance",
             "photometric_symbol": "E_v", "photometric_unit": "lx"},
        ],
        "checks": [_colour_check(*c) for c in (
            ("1 W at 555 nm", "luminous flux (lm)", 683.0, 683.0, 0.0, 1e-12, "CIE: K_m = 683 lm/W, V(555) = 1"),
            ("D65 chromaticity", "x", 0.31271, 0.3127, 1e-5 / 0.3127, 1e-4, "CIE 015:2018, D65"),
            ("V(700 nm)", "ybar", 0.0041, 0.004102, 2e-6 / 0.004102, 1e-6, "CIE 015:2018, table"))],
    }


def _colour_check(label: str, quantity: str, value: float, expected: float, rel_error: float, tolerance: float,
                  source: str) -> dict:
    """A published-value check as a version-2 check record (the figures under ``data``)."""
    status = "pass" if rel_error <= tolerance else "fail"
    return {"name": "published_value", "status": status, "passed": status == "pass",
            "metric": f"relative error of {quantity}", "value": rel_error, "tolerance": tolerance, "unit": "relative",
            "renderer": "lightlab", "detail": f"{value:g} vs {expected:g}", "truth": source, "reason": None,
            "data": {"label": label, "quantity": quantity, "value": value, "expected": expected}}


def _v2_record(c: dict) -> dict:
    """A check record of the hand-made (version 1) fixture in version 2's shape: ``status`` (a
    record whose metric reads "not evaluated" is not evaluated), ``passed`` = status == "pass",
    ``truth`` and ``reason``."""
    not_evaluated = c.get("metric") == "not evaluated" and c.get("value") is None
    status = "not_evaluated" if not_evaluated else ("pass" if c.get("passed") else "fail")
    keys = ("name", "metric", "value", "tolerance", "unit", "renderer", "detail")
    return {**{k: c.get(k) for k in keys}, "status": status, "passed": status == "pass",
            "truth": c.get("truth", ""), "reason": c.get("detail") if not_evaluated else None,
            "data": dict(c.get("data") or {})}


def with_summary(doc: dict) -> dict:
    """``doc`` with its version-2 ``summary`` recomputed from its records (the page's counts come from it)."""
    from lightlab.checks.summary import summarise

    doc["summary"] = summarise(doc["scenes"], (doc.get("colour") or {}).get("checks"))
    return doc


def with_colour(doc: dict) -> dict:
    """``doc`` with :func:`colour_part` and ``radiance_invariance`` made a spectral scene."""
    doc["colour"] = colour_part()
    for s in doc["scenes"]:
        if s["name"] == "radiance_invariance":
            s["spectral"] = True
            s["spectral_info"] = dict(SPECTRAL_INFO)
    return with_summary(doc)


def load_fixture() -> dict:
    """A fresh copy of the hand-made results document, its check records and summary in version 2's
    shape (the file keeps the older records: converted here)."""
    doc = json.loads(FIXTURE.read_text())
    for s in doc["scenes"]:
        s["checks"] = [_v2_record(c) for c in s.get("checks", [])]
    return with_summary(doc)


def write_artefacts(doc: dict, folder: Path) -> list[Path]:
    """Tiny EXR artefacts for every image of ``doc`` under ``folder``: a smooth lightlab image, a
    noisy Mitsuba one (1 % per pixel), their difference and a z map with one hot pixel."""
    written = []
    for s in doc["scenes"]:
        for e in s.get("images", []):
            H, W = SHAPES.get((s["name"], e["camera"]), (8, 8))
            rng = np.random.default_rng(zlib.crc32(f"{s['name']}/{e['camera']}".encode()))
            y, x = np.mgrid[0:H, 0:W]
            ll = 0.2 * np.stack([(x + 1) / W, (y + 1) / H, np.full((H, W), 0.3)], axis=-1)
            mi = ll * (1 + 0.01 * rng.standard_normal((H, W, 1)))
            z = rng.standard_normal((H, W, 3))
            z[0, 0] = [9.0, -1.0, 0.0]
            for kind, img in (("lightlab", ll), ("mitsuba", mi), ("diff", ll - mi), ("z", z)):
                if e.get(kind):
                    path = folder / e[kind]
                    path.parent.mkdir(parents=True, exist_ok=True)
                    write_exr(path, img, {"lightlab_content": kind})
                    written.append(path)
    return written


def build(folder: Path, doc: dict | None = None) -> str:
    """Write the artefacts and build the page; its HTML."""
    doc = load_fixture() if doc is None else doc
    folder.mkdir(parents=True, exist_ok=True)
    write_artefacts(doc, folder)
    return build_page(doc, folder).read_text()


def only(doc: dict, *names: str) -> dict:
    """``doc`` with only the named scenes (smaller pages build faster)."""
    doc["scenes"] = [s for s in doc["scenes"] if s["name"] in names]
    return doc


def section_ids(html: str) -> set[str]:
    return set(re.findall(r'<section id="([^"]+)"', html))


def part(html: str, section: str) -> str:
    """The HTML of one section of the page."""
    return html.split(f'<section id="{section}">')[1].split("</section>")[0]


def table(html: str, table_id: str) -> str:
    return html.split(f'id="{table_id}"')[1].split("</table>")[0]


def body_rows(table_html: str) -> list[str]:
    """The rows of a table's body."""
    return re.findall(r"<tr\b.*?</tr>", table_html.split("<tbody>")[1], re.S)


def assert_offline(html: str) -> None:
    """Nothing on the page asks the network for anything."""
    assert not re.search(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", html, re.I)
    assert "@import" not in html
    assert not re.search(r"""url\(\s*["']?\s*(?:https?:)?//""", html, re.I)
    assert not re.search(r"<script[^>]+src", html, re.I)
    assert not re.search(r"<link[^>]+stylesheet", html, re.I)
    # the only absolute URLs are SVG's XML namespace names, which are never fetched
    others = {u for u in re.findall(r"https?://[^\s\"'<>)]+", html) if not u.startswith("http://www.w3.org/")}
    assert others == set()


@pytest.fixture(scope="module")
def page(tmp_path_factory) -> tuple[str, Path]:
    folder = tmp_path_factory.mktemp("report")
    return build(folder), folder


@pytest.fixture(scope="module")
def colour_page(tmp_path_factory) -> tuple[str, Path]:
    """The page of the fixture with :func:`with_colour`'s colour part and spectral scene."""
    folder = tmp_path_factory.mktemp("report_colour")
    return build(folder, with_colour(load_fixture())), folder


class TestSections:
    def test_every_section_with_data_is_present(self, page):
        html, _ = page
        assert section_ids(html) == set(SECTIONS)

    def test_table_of_contents_links_the_sections(self, page):
        html, _ = page
        nav = re.search(r"<nav>(.*?)</nav>", html, re.S).group(1)
        assert re.findall(r'href="#([^"]+)"', nav) == list(SECTIONS)

    def test_no_error_against_time_section_without_its_data(self, page):
        html, _ = page
        assert "error-vs-time" not in html
        assert "Error against run time" not in html

    def test_no_energy_section_without_energy_data(self, tmp_path):
        doc = only(load_fixture(), "cosine_law")
        doc["energy"] = []
        html = build(tmp_path, doc)
        assert section_ids(html) == {"summary", "laws", "environment"}
        assert 'href="#energy"' not in html and "albedo" not in html

    def test_an_analytic_only_scene_alone_has_only_its_sections(self, tmp_path):
        doc = only(load_fixture(), "fog_linear")
        doc["energy"] = []
        html = build(tmp_path, doc)
        assert section_ids(html) == {"summary", "images", "environment"}
        assert "linear fog has no Mitsuba counterpart" in html
        assert "lightlab renders without a Mitsuba comparison" in html
        assert 'class="cmp"' not in html and 'class="cmp failed"' not in html
        assert html.count('class="cmp render"') == 1

    def test_no_image_section_and_no_artefact_needed_without_images(self, tmp_path):
        doc = only(load_fixture(), "radiance_invariance", "shading_models", "fog_linear")
        doc["energy"] = []
        for s in doc["scenes"]:
            s["images"] = []
        html = build_page(doc, tmp_path).read_text()
        assert section_ids(html) == {"summary", "laws", "shading", "environment"}
        assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html"]

    def test_error_against_time_is_drawn_when_a_scene_has_it(self, tmp_path):
        doc = only(load_fixture(), "radiance_invariance")
        doc["energy"] = []
        doc["scenes"][0]["error_vs_time"] = {
            "metric": "rel_l2",
            "mitsuba": [{"spp": 4 ** k, "seconds": 0.01 * 4 ** k, "error": 0.1 / 2 ** k, "seeds": 4} for k in range(7)],
            "lightlab": [{"samples": 4 ** k, "seconds": 0.001 * 2 ** k, "error": 0.01 / 10 ** k} for k in range(4)],
        }
        html = build(tmp_path, doc)
        assert "error-vs-time" in section_ids(html)
        evt = html.split('id="error-vs-time"')[1].split("</section>")[0]
        assert evt.count("<svg") == 1
        # lightlab reaches 1e-3 at 2 ms; Mitsuba's error halves per 4x time and stops at 1.6e-3
        assert "2.00 ms" in evt and "not reached" in evt
        assert "relative L2 error" in evt and "rel_l2" not in evt  # a label, not the document's key


    def test_white_furnace_results_are_tabled_when_present(self, tmp_path):
        doc = only(load_fixture(), "ambient_phong")
        doc["energy"] = doc["energy"][:1]
        doc["white_furnace"] = [  # the rows of lightlab.results.measure: FurnaceRow.to_dict() with brdf and params
            {"brdf": "lambert", "params": {"kd": 1.0}, "theta_deg": 30.0, "mitsuba": 0.99987, "standard_error": 4e-4,
             "lightlab": 1.0, "z": -0.325, "passed": True, "spp": 4096},
            {"brdf": "beckmann", "params": {"alpha": 0.5}, "theta_deg": 80.0, "mitsuba": 0.9, "standard_error": 1e-3,
             "lightlab": 0.95, "z": -50.0, "passed": False, "spp": 4096}]
        html = build(tmp_path, doc)
        table = html.split('id="furnace-table"')[1].split("</table>")[0]
        header, *rows = table.split("<tr")[1:]
        for label in ("Mitsuba albedo", "standard error", "lightlab albedo", "θi (°)", "samples"):
            assert label in header, label
        assert "mitsuba_radiance" not in table and "theta_deg" not in table and "standard_error" not in table
        assert "beckmann" in rows[0] and "badge fail" in rows[0] and "α = 0.5" in rows[0]  # the failure first
        assert "lambert" in rows[1] and "kd = 1" in rows[1] and "-0.325" in rows[1] and "4.00e-4" in rows[1]


class TestSummary:
    def test_failures_come_first(self, page):
        html, _ = page
        table = html.split('id="check-table"')[1].split("</table>")[0]
        statuses = re.findall(r'data-status="([^"]+)"', table)
        assert statuses[:2] == ["fail", "fail"]
        assert "fail" not in statuses[2:]
        first_rows = table.split("<tr")[2:4]
        assert "shading_models" in first_rows[0] and "rejected pixel-channels" in first_rows[0]
        assert "attenuation" in first_rows[1]

    def test_failing_scenes_come_first(self, page):
        html, _ = page
        table = html.split('id="scene-table"')[1].split("</table>")[0]
        names = re.findall(r"<td><b>([^<]+)</b></td>", table)
        assert names[:2] == ["shading_models", "attenuation"]
        assert len(names) == 7

    def test_counts_and_headline_numbers(self, page):
        html, _ = page
        assert "2 of 17 checks fail in 2 scenes" in html
        assert "9 &gt; 0" in html  # rejected pixel-channels against the allowed count
        assert "3.10e-12 &gt; 1.00e-12" in html  # the failing attenuation check (3 significant digits)
        assert "0.0290 ≤ 1" in html  # Mitsuba's probes: error over the allowed error
        # the fitted slope's record is judged as |slope + 2| <= tolerance (lightlab.checks.probes): no
        # special "within -2" form any more; the slope itself is shown in the laws section (below)
        assert "lightlab vs mitsuba" in html

    def test_analytic_only_scenes_with_their_reasons_and_the_caveats(self, page):
        html, _ = page
        table = html.split('id="analytic-only"')[1].split("</table>")[0]
        for name in ("fog_linear", "attenuation", "ambient_phong"):
            assert name in table
        assert "linear fog has no Mitsuba counterpart" in table
        assert "ambient light is the seed&#39;s kd E_amb / pi term" in html
        assert "the lecture&#39;s attenuation is not physical" in html
        laws = html.split('id="laws"')[1].split("</section>")[0]
        assert "attenuation: analytic only</b>" in laws

    def test_scenes_left_out_of_the_run_are_said(self, page):
        html, _ = page
        left = html.split('id="left-out"')[1].split("</ul>")[0]
        assert "<b>blinn_phong_exponents</b>: --quick leaves out the slowest scenes" in left
        env = html.split('id="options-table"')[1].split("</table>")[0]
        assert "left_out" not in env and "{" not in env  # said once, in the summary's list, not as a raw option

    def test_text_from_the_document_is_escaped(self, tmp_path):
        doc = only(load_fixture(), "ambient_phong")
        doc["energy"] = []
        doc["scenes"][0]["description"] = "<script>alert(1)</script>"
        html = build(tmp_path, doc)
        assert "<script>alert(1)" not in html
        assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html


class TestFigures:
    def test_plots_are_inline_svg(self, page):
        html, _ = page
        laws = html.split('id="laws"')[1].split("</section>")[0]
        assert laws.count("<svg") == 7  # E(d) + residuals, 2 cosine (one generic), radiance, attenuation
        energy = html.split('id="energy"')[1].split("</section>")[0]
        assert energy.count("<svg") == 5 + 2  # one per family, normalisations, max albedo
        shading = html.split('id="shading"')[1].split("</section>")[0]
        assert shading.count("<svg") == 1
        assert "<?xml" not in html and "<!DOCTYPE svg" not in html

    def test_inverse_square_caption_states_the_slopes(self, page):
        html, _ = page
        laws = html.split('id="laws"')[1].split("</section>")[0]
        assert "(expected <b>−2</b>)" in laws
        # the slope at 3 significant digits and its distance from -2, which carries the precision
        assert "Mitsuba <b>-2.00</b>, |slope + 2| = <b>2.00e-8</b>" in laws
        assert "I = 1 W/sr" in laws

    def test_energy_table_highlights_the_gaining_rows(self, page):
        html, _ = page
        table = html.split('id="energy-table"')[1].split("</table>")[0]
        gaining = [r for r in table.split("<tr")[1:] if 'class="gain"' in r]
        assert len(gaining) == 3
        assert all("normalized-blinn-phong" in r for r in gaining)
        assert any("m = 8" in r and "0.0750" in r for r in gaining)  # albedo excess 1.075 - 1 at m = 8
        norm = html.split('id="normalisation-table"')[1].split("</table>")[0]
        assert "0.0243" in norm  # (m+8)(2^(-m/2)+m)/((m+2)(m+4)) - 1 at m = 1: 1.0242640687 - 1

    def test_shading_table_lists_every_mesh(self, page):
        html, _ = page
        shading = html.split('id="shading"')[1].split("</section>")[0]
        for mode in ("flat", "gouraud", "phong"):
            assert shading.count(f"<td>{mode}</td>") == 3

    def test_environment_lists_versions_variant_llvm_threads_and_phases(self, page):
        html, _ = page
        env = html.split('id="environment"')[1].split("</section>")[0]
        for text in ("3.9.1", "llvm_ad_rgb (default)", "19.1.7", "Example CPU @ 2.00GHz × 2", "Dr.Jit default",
                     "5.31 s", "840 ms", "quick"):
            assert text in env, text


class TestImages:
    def test_pngs_are_written_next_to_the_exrs_and_linked_relatively(self, page):
        html, folder = page
        srcs = re.findall(r'<img [^>]*src="([^"]+)"', html)
        # three comparisons (swipe pair + 3 panels, and the folded row's 3 thumbnails), one lightlab-only render
        assert len(srcs) == 3 * (5 + 3) + 1
        for src in srcs:
            assert not src.startswith(("/", "http", "file:")), src
            path = folder / src.replace("%3D", "=")
            assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", src
        assert (folder / "artefacts/radiance_invariance/d=1.lightlab.png").is_file()
        assert (folder / "artefacts/shading_models/main.z.png").is_file()

    def test_failing_comparison_first_with_its_figures(self, page):
        html, _ = page
        figures = re.findall(r'<figure class="cmp( failed)?"[^>]*data-scene="([^"]+)" data-camera="([^"]+)"', html)
        assert figures[0] == (" failed", "shading_models", "main")
        assert [f[1:] for f in figures[1:]] == [("radiance_invariance", "d=1"), ("radiance_invariance", "d=10")]
        first = html.split('<figure class="cmp failed"')[1].split("</figure>")[0]
        for text in ("FAILED: 9 of 288 pixel-channels rejected (allowed 0)", "0.023", "0.41", "4096 spp",
                     "clipped at ±5", "symmetric scale ±", "Exposure"):
            assert text in first, text

    def test_previews_share_one_exposure_and_maps_are_symmetric(self, tmp_path):
        ll = np.full((4, 4, 3), 0.1)
        ll[0, 0] = 0.4
        mi = 2.0 * ll
        for name, img in (("a.lightlab.exr", ll), ("a.mitsuba.exr", mi), ("a.diff.exr", ll - mi),
                          ("a.z.exr", np.full((4, 4, 3), -20.0))):
            write_exr(tmp_path / name, img)
        plan = previews.plan_comparison(tmp_path, {"lightlab": "a.lightlab.exr", "mitsuba": "a.mitsuba.exr",
                                                   "diff": "a.diff.exr", "z": "a.z.exr", "alpha": 0.05})
        exposure = plan["exposure"]
        assert np.array_equal(plan["lightlab"].pixels, previews.tone_map(ll, exposure))
        assert np.array_equal(plan["mitsuba"].pixels, previews.tone_map(mi, exposure))  # not its own exposure
        assert plan["mitsuba"].pixels.mean() > plan["lightlab"].pixels.mean()
        assert plan["diff_scale"] == pytest.approx(float(np.percentile(np.abs((ll - mi) @ [0.2126, 0.7152, 0.0722]),
                                                                       previews.DIFF_PERCENTILE)))
        # z = -20 everywhere saturates at the blue end; the threshold is stated for alpha
        assert np.array_equal(plan["z"].pixels[0, 0], previews.diverging(np.array([[-1.0]]), 1.0)[0, 0])
        assert plan["z_threshold"] == pytest.approx(1.959964, abs=1e-5)
        assert plan["lightlab"].rel == "a.lightlab.png"

    def test_diverging_map_is_white_at_zero_and_antisymmetric_in_hue(self):
        rgb = previews.diverging(np.array([[-2.0, -1.0, 0.0, 1.0, 2.0]]), 1.0)[0]
        assert rgb[2].tolist() == [247, 247, 247]
        assert rgb[0].tolist() == rgb[1].tolist()  # saturates beyond the scale
        assert rgb[1][2] > rgb[1][0] and rgb[3][0] > rgb[3][2]  # negative blue, positive red


class TestSelfContained:
    def test_no_external_urls(self, page):
        html, _ = page
        assert_offline(html)

    def test_no_external_urls_with_the_colour_section(self, colour_page):
        html, _ = colour_page
        assert "<svg" in part(html, "colour")
        assert_offline(html)

    def test_the_offline_check_catches_a_remote_resource(self):
        with pytest.raises(AssertionError):
            assert_offline('<img src="https://example.org/x.png">')

    def test_the_same_document_gives_the_same_page(self, page, tmp_path):
        html, _ = page
        assert build(tmp_path) == html

    def test_plots_do_not_depend_on_numpys_print_options(self):
        """colour-science (under lightlab.physics.colour) switches numpy to its 1.13 repr for the whole
        process; matplotlib's clip-path ids hash a repr: the page must not change with it."""
        def draw():
            return plots.cosine_law([0.0, 30.0, 60.0], [1.0, 0.866, 0.5], None, "t")

        before = draw()
        with np.printoptions(legacy="1.13"):
            assert draw() == before


class TestFailures:
    def test_a_missing_artefact_names_the_file_and_changes_nothing(self, tmp_path):
        doc = load_fixture()
        write_artefacts(doc, tmp_path)
        (tmp_path / "index.html").write_text("the previous page")
        missing = tmp_path / "artefacts/radiance_invariance/d=10.mitsuba.exr"
        missing.unlink()
        before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
        with pytest.raises(LightlabError) as exc:
            build_page(doc, tmp_path)
        assert str(missing) in str(exc.value) and "missing" in str(exc.value)
        assert "\n" not in str(exc.value)
        assert (tmp_path / "index.html").read_text() == "the previous page"
        assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # no PNG, no temporary

    def test_a_corrupted_artefact_is_a_lightlab_error(self, tmp_path):
        doc = load_fixture()
        write_artefacts(doc, tmp_path)
        bad = tmp_path / "artefacts/fog_linear/main.lightlab.exr"
        bad.write_bytes(b"not an exr")
        with pytest.raises(LightlabError, match=re.escape(str(bad))):
            build_page(doc, tmp_path)
        assert not (tmp_path / "index.html").exists()

    def test_an_artefact_path_outside_the_folder_is_refused(self, tmp_path):
        doc = only(load_fixture(), "fog_linear")
        doc["scenes"][0]["images"][0]["lightlab"] = "../elsewhere.exr"
        with pytest.raises(LightlabError, match="must be relative to the report folder"):
            build_page(doc, tmp_path)

    def test_a_missing_folder_is_a_lightlab_error(self, tmp_path):
        with pytest.raises(LightlabError, match="does not exist"):
            build_page(load_fixture(), tmp_path / "nowhere")


class TestNumberFormat:
    # the page's one rule (issue 15): 3 significant digits, trailing zeros kept, scientific below 1e-3 and
    # from 1e5 up with a bare exponent; integers as they are
    @pytest.mark.parametrize("value, text", [(None, "—"), (0.0, "0"), (12, "12"), (0.5, "0.500"), (1e-12, "1.00e-12"),
                                             (1e308, "1.00e308"), (1.7976931348623157e308, "> 1.8e308 (capped)"),
                                             (-1.7976931348623157e308, "< −1.8e308 (capped)"),
                                             (3.4028234663852886e38, "> 3.4e38 (capped at float32 max)"),
                                             ("inf", "∞"), ("nan", "NaN"), (123456.0, "1.23e5"), (0.00123, "0.00123"),
                                             (0.000999, "9.99e-4"), (4938.1, "4940"), (-2.0, "-2"), (-2.0000000000000004, "-2.00"),
                                             (12.0, "12"), (12.5, "12.5"), (9.0, "9")])
    def test_fmt(self, value, text):
        assert sections.fmt(value) == text

    def test_time_to_reach_interpolates_log_log(self):
        assert sections.time_to_reach(([1.0, 100.0], [1e-1, 1e-3]), 1e-2) == pytest.approx(10.0)
        assert sections.time_to_reach(([1.0], [1e-1]), 1e-2) is None


# --- colour and photometry ---------------------------------------------------------------------------

_PATH = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def svg_group(svg: str, gid: str) -> str:
    """The ``<g id=gid>`` element of a matplotlib SVG (up to the next group of the same depth)."""
    start = svg.index(f'<g id="{gid}">')
    depth, k = 0, start
    for m in re.finditer(r"<g\b|</g>", svg[start:]):
        depth += 1 if m.group() != "</g>" else -1
        if depth == 0:
            k = start + m.end()
            break
    return svg[start:k]


def path_points(group: str) -> list[tuple[float, float]]:
    """The vertices of the first ``<path d=...>`` drawn in a group (not a marker definition)."""
    body = re.sub(r"<defs>.*?</defs>", "", group, flags=re.S)
    d = re.search(r'<path d="([^"]+)"', body).group(1)
    nums = [float(v) for v in _PATH.findall(d)]
    return list(zip(nums[0::2], nums[1::2]))


def marker_position(group: str) -> tuple[float, float]:
    m = re.search(r'<use [^>]*x="([^"]+)" y="([^"]+)"', group)
    return float(m.group(1)), float(m.group(2))


def to_data(svg: str):
    """The map from SVG coordinates to data coordinates, from the axes' background rectangle,
    which spans x 0..0.8 and y 0..0.9 when the plot's limits are as promised; and the scales."""
    corners = path_points(svg_group(svg, "chromaticity-axes"))
    xs, ys = [p[0] for p in corners], [p[1] for p in corners]
    x0, x1, top, bottom = min(xs), max(xs), min(ys), max(ys)
    sx, sy = (x1 - x0) / 0.8, (bottom - top) / 0.9
    return (lambda p: ((p[0] - x0) / sx, (bottom - p[1]) / sy)), sx, sy


def chromaticity_items() -> list[dict]:
    return [{"xy": (0.7347, 0.2653), "kind": "light", "flagged": True, "label": "700 nm line", "fill": "#ff0000"},
            {"xy": D65, "kind": "light", "flagged": False, "label": "RGB [1, 1, 1]", "fill": "#ffffff"},
            {"xy": None, "kind": "surface", "flagged": False, "label": "black"},
            {"xy": (0.40, 0.45), "kind": "surface", "flagged": False, "label": "RGB [1, 0.8, 0.2]"}]


class TestChromaticityPlot:
    """:func:`lightlab.report.plots.chromaticity` on a locus typed from the published CIE table."""

    @pytest.fixture(scope="class")
    @classmethod
    def svg(cls) -> str:
        nm = sorted(LOCUS_CIE)
        return plots.chromaticity(chromaticity_items(), [LOCUS_CIE[w] for w in nm], nm, SRGB_PRIMARIES, D65, "test")

    def test_axes_are_0_to_0_8_by_0_to_0_9_at_equal_aspect(self, svg):
        _, sx, sy = to_data(svg)
        assert sx == pytest.approx(sy, rel=1e-3)  # one unit of x as long as one unit of y
        assert sx * 0.8 > 250  # points: the plot is large enough to read

    def test_triangle_white_point_and_points_sit_at_their_chromaticities(self, svg):
        data, _, _ = to_data(svg)
        triangle = [data(p) for p in path_points(svg_group(svg, "chromaticity-srgb"))]
        for got, want in zip(triangle[:3], SRGB_PRIMARIES):
            assert got == pytest.approx(want, abs=2e-4)
        assert data(marker_position(svg_group(svg, "chromaticity-white"))) == pytest.approx(D65, abs=2e-4)
        for k, xy in ((0, (0.7347, 0.2653)), (3, (0.40, 0.45))):
            assert data(marker_position(svg_group(svg, f"chromaticity-point-{k}"))) == pytest.approx(xy, abs=2e-4)

    def test_the_locus_is_closed_by_the_line_of_purples(self, svg):
        data, _, _ = to_data(svg)
        locus = [c for p in path_points(svg_group(svg, "chromaticity-locus")) for c in data(p)]
        assert locus == pytest.approx([c for w in sorted(LOCUS_CIE) for c in LOCUS_CIE[w]], abs=2e-4)
        purples = [c for p in path_points(svg_group(svg, "chromaticity-purples")) for c in data(p)]
        assert purples == pytest.approx([*LOCUS_CIE[780], *LOCUS_CIE[380]], abs=2e-4)

    def test_wavelengths_are_labelled_along_the_locus(self, svg):
        labels = set(re.findall(r">\s*(\d{3})\s*</text>", svg))
        assert {"460", "480", "500", "520", "540", "560", "580", "600", "620", "700"} <= labels

    def test_only_the_flagged_colour_is_ringed_and_labelled_and_black_is_not_drawn(self, svg):
        assert re.findall(r'<g id="chromaticity-flag-(\d+)">', svg) == ["0"]
        assert sorted(re.findall(r'<g id="chromaticity-point-(\d+)">', svg)) == ["0", "1", "3"]
        assert "#1 700 nm line" in svg
        assert "RGB [1, 1, 1]" not in svg and "RGB [1, 0.8, 0.2]" not in svg
        ring = svg_group(svg, "chromaticity-flag-0")
        assert "#c00000" in ring.lower()  # red outline
        # lights and surfaces use different markers
        star = re.search(r'<path id="[^"]+" d="([^"]+)"', svg_group(svg, "chromaticity-point-0")).group(1)
        circle = re.search(r'<path id="[^"]+" d="([^"]+)"', svg_group(svg, "chromaticity-point-3")).group(1)
        assert star.count("L") >= 9 and not re.search(r"\bC\b", star) and re.search(r"\bC\b", circle)

    def test_ticks_outside_the_table_are_left_out(self):
        nm = [480, 500, 520, 540, 560, 580, 600, 620]
        svg = plots.chromaticity([], [LOCUS_CIE[w] for w in nm], nm, SRGB_PRIMARIES, D65, "part of the locus")
        labels = set(re.findall(r">\s*(\d{3})\s*</text>", svg))
        assert {"480", "520", "620"} <= labels and not {"460", "700"} & labels


class TestColour:
    def test_the_section_and_its_nav_entry(self, colour_page):
        html, _ = colour_page
        assert section_ids(html) == set(COLOUR_SECTIONS)
        nav = re.search(r"<nav>(.*?)</nav>", html, re.S).group(1)
        assert re.findall(r'href="#([^"]+)"', nav) == list(COLOUR_SECTIONS)
        assert "Colour &amp; photometry" in nav

    def test_left_out_without_colour_in_the_document(self, page):
        html, _ = page
        assert 'id="colour"' not in html and 'href="#colour"' not in html
        assert 'class="plot chromaticity"' not in html and 'id="chromaticity-' not in html
        assert "out of gamut" not in html and "Photometry" not in html and 'id="colour-table"' not in html
        assert sections.colour(load_fixture()) is None
        assert sections.colour(dict(load_fixture(), colour=None)) is None

    def test_the_colour_table_flags_the_colour_outside_srgb(self, colour_page):
        html, _ = colour_page
        rows = body_rows(table(html, "colour-table"))
        assert len(rows) == 4
        assert [re.search(r'data-gamut="(\w+)"', r).group(1) for r in rows] == ["in", "in", "out", "in"]
        flagged = [r for r in rows if "out of gamut" in r]
        assert flagged == [rows[2]] and 'class="out-of-gamut"' in rows[2]
        assert "not clipped" in rows[2] and "700 nm line" in rows[2] and "radiance_invariance" in rows[2]
        X, Y, Z = line_700_XYZ()
        x, y = X / (X + Y + Z), Y / (X + Y + Z)
        assert (round(x, 4), round(y, 4)) == (0.7347, 0.2653)  # the published chromaticity of 700 nm
        assert "[0.735, 0.265]" in rows[2]  # 3 significant digits
        item = colour_part()["items"][2]
        assert 0.05 < item["distance_xy"] < 0.2 and item["min_rgb"] < 0  # outside: beyond the red corner
        assert f"{item['distance_xy']:.3g}" in rows[2] and f"{item['min_rgb']:.3g}" in rows[2]
        rgb_cell = re.findall(r'<td class="n">([^<]*)</td>', rows[2])[-1]
        shown = [float(v) for v in rgb_cell.strip("[]").split(",")]
        assert shown == pytest.approx(item["rgb"], rel=5e-3) and shown[1] < 0  # green negative: not clipped
        assert "black (not drawn)" in rows[3]
        for r in (rows[0], rows[1], rows[3]):
            assert "gamut-out" not in r and "not clipped" not in r

    def test_swatches_are_the_colours_clipped_for_display(self, colour_page):
        html, _ = colour_page
        rows = body_rows(table(html, "colour-table"))
        swatch = [re.search(r'class="swatch" style="background: (#[0-9a-f]{6})"', r).group(1) for r in rows]
        assert swatch[0] == "#ffffff"  # RGB [1, 1, 1]
        assert swatch[2] == "#ff0000"  # 700 nm: red, green and blue negative or 0, clipped for display
        assert swatch[3] == "#000000"

    def test_the_gamut_table_lists_what_lies_outside(self, colour_page):
        html, _ = colour_page
        rows = body_rows(table(html, "gamut-table"))
        assert len(rows) == 1 and ">3<" in rows[0] and "700 nm line" in rows[0]
        cards = part(html, "colour").split('<div class="plots">')[0]
        assert re.search(r"<b>1</b>outside sRGB", cards) and re.search(r"<b>4</b>colours", cards)

    def test_the_chromaticity_diagram_is_in_the_section(self, colour_page):
        html, _ = colour_page
        colour = part(html, "colour")
        assert colour.count("<svg") == 1
        figure = colour.split('<figure class="plot chromaticity">')[1].split("</figure>")[0]
        for gid in ("chromaticity-locus", "chromaticity-purples", "chromaticity-srgb", "chromaticity-white",
                    "chromaticity-point-0", "chromaticity-point-1", "chromaticity-point-2", "chromaticity-flag-2"):
            assert f'id="{gid}"' in figure, gid
        assert 'id="chromaticity-point-3"' not in figure  # black: no chromaticity
        assert re.findall(r'id="chromaticity-flag-(\d+)"', figure) == ["2"]
        assert "#3 700 nm line" in figure

    def test_the_diagram_uses_lightlab_colours_locus(self, colour_page):
        """The locus drawn is the CIE one: its corners at 520 nm and 700 nm where the table says."""
        html, _ = colour_page
        svg = "<svg" + part(html, "colour").split("<svg")[1].split("</svg>")[0]
        data, _, _ = to_data(svg)
        locus = [data(p) for p in path_points(svg_group(svg, "chromaticity-locus"))]
        assert len(locus) > 50  # a smooth curve (matplotlib drops points a fraction of a pixel off a line)
        for nm, xy in LOCUS_CIE.items():  # every published point lies on the curve drawn
            assert min(_segment_distance(xy, a, b) for a, b in zip(locus, locus[1:])) < 3e-4, nm
        triangle = [c for p in path_points(svg_group(svg, "chromaticity-srgb"))[:3] for c in data(p)]
        assert triangle == pytest.approx([c for p in SRGB_PRIMARIES for c in p], abs=2e-4)

    def test_photometry_of_each_light(self, colour_page):
        html, _ = colour_page
        rows = body_rows(table(html, "photometry-table"))
        assert len(rows) == 3
        assert "inverse_square" in rows[0] and "inverse_square" not in rows[1] and "radiance_invariance" in rows[2]
        assert "1 W/sr" in rows[0] and "203 cd" in rows[0]  # 3 significant digits (203.1 cd)
        assert f"{4 * math.pi:#.3g} W" in rows[1] and f"{4 * math.pi * 203.1:.0f}"[:3] + "0 lm" in rows[1]
        assert f"{K_M * CMF_700[1]:#.3g} cd" in rows[2]  # 683 lm/W x V(700 nm)
        assert [("badge assumed" in r) for r in rows] == [True, True, False]
        assert "RGB, assumed D65 white" in rows[0] and "spectrum 700 nm line" in rows[2]

    def test_the_seeds_table_of_quantities(self, colour_page):
        html, _ = colour_page
        rows = body_rows(table(html, "quantities-table"))
        assert len(rows) == 3
        assert re.sub(r"<[^>]+>", "|", rows[1]).strip("|").split("||") == [
            "radiant intensity", "I", "W/sr", "luminous intensity", "I_v", "cd"]

    def test_published_value_checks_with_their_verdicts(self, colour_page):
        html, _ = colour_page
        rows = body_rows(table(html, "colour-checks-table"))
        assert len(rows) == 3
        # failures first
        assert [("badge pass" in r, "badge fail" in r) for r in rows] == [(False, True), (True, False), (True, False)]
        assert 'class="fail"' in rows[0] and "V(700 nm)" in rows[0] and "0.00410" in rows[0]
        assert "683" in rows[1] and "CIE: K_m = 683 lm/W" in rows[1]
        summary = part(html, "summary")
        attention = table(summary, "attention-table")
        assert "(colour)" in attention and "published value" in attention  # the miss is on the first screen
        verdicts = table(summary, "section-table")
        assert "4 colours, 1 outside sRGB" in verdicts and "2 of 3 published values reproduced" in verdicts

    def test_spectral_scenes_carry_a_badge_beside_the_rgb_ones(self, colour_page):
        html, _ = colour_page
        rows = body_rows(table(html, "scene-table"))
        spectral = [r for r in rows if "badge spectral" in r]
        assert len(spectral) == 1 and "radiance_invariance" in spectral[0]
        assert "95 wavelength nodes, 5 nm step, Mitsuba llvm_ad_spectral" in spectral[0]
        assert "RGB inputs are sent to Mitsuba as spectra (no upsampling)" in spectral[0]
        images = part(html, "images")
        headings = re.findall(r'<span class="cmp-title">.*?</span>\n', images.split("lightlab renders without a Mitsuba comparison")[0])
        assert len(headings) == 3  # the failing RGB comparison, then the two spectral cameras
        assert ["badge spectral" in h for h in headings] == [False, True, True]
        assert "shading_models" in headings[0]
        rows = body_rows(table(html, "spectral-table"))
        assert len(rows) == 1 and "radiance_invariance" in rows[0] and "95 nodes, 5 nm" in rows[0]
        assert "llvm_ad_spectral" in rows[0]

    def test_a_spectral_scene_without_a_colour_part(self, tmp_path):
        doc = with_colour(only(load_fixture(), "radiance_invariance"))
        del doc["colour"]
        doc["energy"] = []
        html = build(tmp_path, doc)
        assert "colour" not in section_ids(html)
        assert "badge spectral" in table(html, "scene-table")
        assert sections.spectral_info(doc["scenes"][0])["nodes"] == 95

    def test_rgb_scenes_have_no_badge(self, page):
        html, _ = page
        assert "badge spectral" not in html

    def test_text_from_the_colour_part_is_escaped(self, tmp_path):
        doc = with_colour(only(load_fixture(), "ambient_phong"))
        doc["energy"] = []
        doc["colour"]["items"][2]["label"] = "<i>700 nm</i>"
        html = build(tmp_path, doc)
        assert "<i>700 nm</i>" not in html and "&lt;i&gt;700 nm&lt;/i&gt;" in html


def test_the_stability_section_says_which_features_chose_its_cases(tmp_path):
    """A report of given scenes runs the stability cases of its features (issue 15); the page says which."""
    doc = only(load_fixture(), "ambient_phong")
    doc["energy"] = []
    doc["stability"] = {"cases": [{"group": "geometry", "name": "inverse square d=1e-3", "quantity": "E", "lightlab": 1.0,
                                   "truth": 1.0, "lightlab_rel_error": 0.0, "tolerance": 1e-15, "verdict": "ok"}],
                        "summary": {}, "selection": {"features": [
                            {"feature": "point light", "scenes": ["my_lamp"], "case_sets": ["point_light"]},
                            {"feature": "fog", "scenes": ["my_lamp"], "case_sets": []}]}}
    html = build(tmp_path, doc)
    line = html.split('id="stability-selection"')[1].split("</p>")[0]
    assert "<b>point light</b> (my_lamp): point light" in line and "<b>fog</b> (my_lamp): no stability cases of its own" in line
    assert "--sections stability" in line
    del doc["stability"]["selection"]  # the full suite: no such line
    (tmp_path / "full").mkdir()
    assert 'id="stability-selection"' not in build(tmp_path / "full", doc)
