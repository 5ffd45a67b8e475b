"""The house: data flows one way. Each module of lightlab belongs to a layer, and imports only from
its own layer or the ones below; only lightlab.mitsuba_bridge imports mitsuba and drjit. The imports
are read from the source (every ``import`` and ``from ... import``, function-local ones included),
so a lazy import cannot hide an arrow that runs back up."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "lightlab"

LAYERS: dict[str, int] = {
    "lightlab": 0, "lightlab.errors": 0, "lightlab.progress": 0,
    "lightlab.io": 1,
    "lightlab.physics": 1,
    "lightlab.scene": 2,
    "lightlab.render": 3,
    "lightlab.mitsuba_bridge": 4,
    "lightlab.checks": 5,
    "lightlab.results": 6,
    "lightlab.report": 7,
    "lightlab.cli": 8, "lightlab.testing": 8, "lightlab.__main__": 8,
}
"""Lowest first: the package root (its version) and errors/progress < physics and io < scene < render < mitsuba_bridge < checks < results <
report < cli (and the user-facing lightlab.testing)."""

KNOWN_UPWARD: dict[tuple[str, str], str] = {}
"""Arrows that still run up, each with the reason it has not been moved yet (empty: none)."""


def layer_of(module: str) -> tuple[str, int]:
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        prefix = ".".join(parts[:n])
        if prefix in LAYERS:
            return prefix, LAYERS[prefix]
    raise KeyError(module)


def modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts)
        out.append((name[: -len(".__init__")] if name.endswith(".__init__") else name, path))
    return out


def imports(module: str, path: Path) -> list[tuple[str, int]]:
    """(imported module, line) for every import of the file, relative ones resolved."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((mod, node.lineno))
            out += [(f"{mod}.{a.name}", node.lineno) for a in node.names]  # "from lightlab import x"
    return out


ALL = modules()


def test_every_module_has_a_layer():
    for name, _ in ALL:
        layer_of(name)


@pytest.mark.parametrize("name,path", ALL, ids=[n for n, _ in ALL])
def test_no_import_runs_up_a_layer(name, path):
    home, mine = layer_of(name)
    bad = []
    for target, line in imports(name, path):
        if not target.startswith("lightlab.") or target == "lightlab":
            continue
        try:
            there, theirs = layer_of(target)
        except KeyError:
            continue  # "from lightlab.x import Name": the module itself was checked
        if theirs > mine and (home, there) not in KNOWN_UPWARD:
            bad.append(f"line {line}: {target} ({there}, layer {theirs})")
    assert not bad, f"{name} (layer {mine}) imports upwards: " + "; ".join(bad)


@pytest.mark.parametrize("name,path", ALL, ids=[n for n, _ in ALL])
def test_only_the_bridge_imports_mitsuba(name, path):
    if name.startswith("lightlab.mitsuba_bridge"):
        return
    bad = [f"line {line}: {t}" for t, line in imports(name, path) if t.split(".")[0] in ("mitsuba", "drjit")]
    assert not bad, f"{name} imports Mitsuba/Dr.Jit outside lightlab.mitsuba_bridge: " + "; ".join(bad)


def test_the_layer_test_sees_function_local_and_relative_imports(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    import mitsuba\n    from . import sibling\n    from ..render import camera\n")
    found = {t for t, _ in imports("lightlab.checks.sub.m", f)}
    assert {"mitsuba", "lightlab.checks.sub.sibling", "lightlab.checks.render.camera"} <= found


@pytest.mark.parametrize("name,path", ALL, ids=[n for n, _ in ALL])
def test_no_private_name_is_imported_from_another_module(name, path):
    tree = ast.parse(path.read_text(), str(path))
    bad = [f"line {node.lineno}: {node.module}.{a.name}" for node in ast.walk(tree)
           if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("lightlab")
           for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, f"{name} imports private names: " + "; ".join(bad)
