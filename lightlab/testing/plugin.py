"""
The pytest plugin
=================

Registered by lightlab's ``pytest11`` entry point, so a user's pytest run has it without a
``conftest.py``: ``pytest --lightlab-report DIR`` writes, after the session, the energy page of every
BRDF that :func:`lightlab.testing.assert_energy_conserving` checked (one page each, as ``lightlab
energy --html`` writes it, and ``DIR/index.html`` listing them with their verdicts). Without the
option the plugin does nothing. pytest is imported here and nowhere else in lightlab.

- :func:`pytest_addoption`, :func:`pytest_sessionfinish`, :func:`write_brdf_report`.
"""

from __future__ import annotations

import html
import re
from pathlib import Path

import pytest

from lightlab import testing
from lightlab.checks.energy.engine import analyse_brdf
from lightlab.errors import LightlabError

__all__ = ["pytest_addoption", "pytest_sessionfinish", "write_brdf_report"]


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("lightlab")
    group.addoption("--lightlab-report", metavar="DIR", default=None,
                    help="write the energy pages of the BRDFs this session's lightlab assertions checked into DIR")


def _slug(text: str) -> str:
    """A file name for a BRDF's page.

    >>> _slug("GGX(alpha=0.3) from brdfs/ggx.py:GGX")
    'GGX_alpha_0.3_from_brdfs_ggx.py_GGX'
    """
    return re.sub(r"[^A-Za-z0-9.]+", "_", text).strip("_")[:120]


def write_brdf_report(brdfs: list, folder: Path) -> Path:
    """The energy page of each distinct BRDF in ``brdfs`` (by :func:`lightlab.testing.describe`) and
    ``folder/index.html`` listing them; returns the index."""
    from lightlab.report.energy_page import STYLESHEET, build_energy_page  # matplotlib: only when asked for
    from lightlab.report.sections import fmt

    folder.mkdir(parents=True, exist_ok=True)
    seen: dict[str, object] = {}
    for b in brdfs:
        seen.setdefault(testing.describe(b), b)
    rows = []
    for label, b in seen.items():
        doc = analyse_brdf(b).to_dict()
        page = folder / f"{_slug(label)}.html"
        build_energy_page(doc, page)
        conserving = doc["verdict"] == "conserving"
        excess = max(doc["excess"]) if isinstance(doc["excess"], list) else doc["excess"]
        rows.append(f"<tr class='{'' if conserving else 'gain'}'><td><span class='badge {'pass' if conserving else 'gain'}'>"
                    f"{'CONSERVES' if conserving else 'GAINS'}</span></td><td><a href='{html.escape(page.name)}'>"
                    f"{html.escape(label)}</a></td><td class='n'>{html.escape(fmt(excess))}</td></tr>")
    index = folder / "index.html"
    css = STYLESHEET.read_text()
    index.write_text(
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>lightlab: BRDFs checked by the tests</title>"
        f"<link rel='icon' href='data:,'><style>{css}</style></head><body><main><h1>BRDFs checked by the tests</h1>"
        f"<p class='lead'>Every distinct BRDF that lightlab.testing.assert_energy_conserving checked in this session, "
        f"with its energy verdict (max directional albedo − 1 &le; max(quadrature error, {fmt(testing.ENERGY_TOLERANCE)}) "
        "conserves); each name opens its energy page.</p><table class='fit'><thead><tr><th>verdict</th><th>BRDF</th>"
        f"<th class='n'>max albedo − 1</th></tr></thead><tbody>{''.join(rows)}</tbody></table></main></body></html>\n",
        encoding="utf-8")
    return index


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    folder = session.config.getoption("--lightlab-report")
    if not folder or not testing.CHECKED:
        return
    try:
        index = write_brdf_report(list(testing.CHECKED), Path(folder))
    except LightlabError as exc:
        session.config.get_terminal_writer().line(f"lightlab: error: --lightlab-report {folder}: {exc}", red=True)
        return
    session.config.get_terminal_writer().line(f"lightlab: energy pages of {len(testing.CHECKED)} checks in {index}")
