"""
Shared set-up of the test session.

colour-science, which some tests import directly as an independent reference, changes numpy's print
options for the whole process on import (``np.set_printoptions(legacy="1.13")``), which would change the
output of doctests elsewhere depending on test order. It is imported once here, before any test module,
and the options are restored; later imports of it are cached and change nothing.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

_options = np.get_printoptions()
with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # its note that SciPy is absent
    import colour  # noqa: F401
np.set_printoptions(**_options)

# tests/ mirrors the package (tests/physics, tests/checks, ...); the helpers shared by several of them
# (cie_d65.py, user_brdfs/, scenes/, data/) stay here, importable from every subfolder
sys.path.insert(0, str(Path(__file__).resolve().parent))


TESTS = Path(__file__).resolve().parent

MITSUBA_TIER: dict[str, str] = {
    "mitsuba_bridge/test_mitsuba_bridge.py": "Mitsuba renders and BSDF queries",
    "mitsuba_bridge/test_user_brdf_mitsuba.py": "a user BRDF in Mitsuba: compare, the white furnace",
    "checks/test_faults.py": "the planted-fault matrix against the committed Mitsuba references",
    "checks/test_furnace.py": "Mitsuba's white furnace",
    "checks/test_highlights.py": "the highlights' Mitsuba records on the committed references",
    "checks/test_stability.py": "the stability suite's Mitsuba cases",
    "cli/test_report_cli.py": "whole reports (Mitsuba references, the white furnace)",
    "cli/test_validation_cli.py": "lightlab render/probe/compare/reference with Mitsuba",
    "cli/test_interrupt.py": "interrupted reports and references",
    "execution/test_report_units.py": "reports and references on a Dask LocalCluster",
    "results/test_bench.py": "the benchmark's Mitsuba sweeps",
    "report/test_report_browser.py": "a real headless Chromium",
    "test_install.py": "a wheel built and run from a fresh virtual environment",
}
"""Test files of the full tier only: ``make test-fast`` (``pytest -m "not mitsuba and not slow"``) leaves
them out, each for the reason given; ``make test`` (CI) runs everything."""


FULL_TIER_TESTS: dict[str, str] = {
    "report/test_sweep_page.py::test_the_page_fits_the_window_and_shows_its_heat_map": "a real headless Chromium",
}
"""Single tests of the full tier only (file::name), in files whose other tests are fast, each with its reason."""


def pytest_collection_modifyitems(config, items):
    """Mark the tests of :data:`MITSUBA_TIER` files and of :data:`FULL_TIER_TESTS` ``mitsuba``."""
    for item in items:
        try:
            rel = Path(str(item.fspath)).resolve().relative_to(TESTS).as_posix()
        except ValueError:
            continue
        if rel in MITSUBA_TIER or f"{rel}::{getattr(item, 'originalname', item.name)}" in FULL_TIER_TESTS:
            item.add_marker(pytest.mark.mitsuba)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def scene_toml(scene: dict) -> str:
    """A scene file's text from a dict: top-level values first, then tables (``camera``, ``fog``) and
    arrays of tables (``lights``, ``shapes``, ``probes``, several ``camera``).

    >>> print(scene_toml({"name": "s", "lights": [{"type": "ambient", "irradiance": 1.0}]}))
    name = "s"
    <BLANKLINE>
    [[lights]]
    type = "ambient"
    irradiance = 1.0
    <BLANKLINE>
    """
    head, tables = [], []
    for key, value in scene.items():
        if isinstance(value, dict):
            tables.append(f"[{key}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in value.items()))
        elif isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
            for item in value:
                tables.append(f"[[{key}]]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in item.items()))
        else:
            head.append(f"{key} = {_toml_value(value)}\n")
    return "".join(head) + "".join("\n" + t for t in tables)


@pytest.fixture
def scene_file(tmp_path):
    """Build a scene file from a dict (``scene_file({...})`` -> its path), instead of a TOML literal
    in the test; the dict is the scene file's structure, so a test states only what it needs."""
    counter = iter(range(10**6))

    def build(scene: dict, name: str | None = None) -> Path:
        path = tmp_path / f"{name or scene.get('name', 'scene')}_{next(counter)}.toml"
        path.write_text(scene_toml(scene))
        return path

    return build
