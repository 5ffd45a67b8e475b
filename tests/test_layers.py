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
    "lightlab": 0, "lightlab.errors": 0, "lightlab.progress": 0, "lightlab.numbers": 0, "lightlab.interrupt": 0,
    "lightlab.io": 1, "lightlab.execution": 1,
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


# --- function-local imports ------------------------------------------------------------------
# The rule: an import inside a function only where it defers a heavy dependency (a module that
# costs import time or may be absent), and each heavy dependency imported in one place. Import times
# are cumulative `python -X importtime` figures on top of the interpreter's start, measured when the
# rule was written (numpy alone is ~60 ms; lightlab.physics.radiometry ~70 ms, lightlab.scene
# ~120 ms, lightlab.mitsuba_bridge.translate ~140 ms: numpy plus lightlab, nothing deferred).

HEAVY: dict[str, str] = {
    "mitsuba": "Mitsuba 3 (~100 ms, then a variant to set); imported on use by mitsuba_bridge.runtime.mitsuba()",
    "drjit": "Dr.Jit (~75 ms); used by the bridge once Mitsuba's variant is set",
    "matplotlib": "matplotlib (~155 ms, pyplot ~400 ms); the report's plots only",
    "jinja2": "Jinja (~35 ms); the report page's template only",
    "markupsafe": "MarkupSafe, Jinja's escaping; the report page only",
    "colour": "colour-science (~640 ms: it pulls matplotlib, PIL and tqdm); the CIE tables",
    "OpenEXR": "OpenEXR (~120 ms with numpy); read and written by lightlab.io.exr on use",
    "PIL": "Pillow (~10 ms; a preview-only need); written by lightlab.io.png on use",
    "tqdm": "tqdm (~40 ms); progress bars on a terminal only",
    "selenium": "the browser test's driver; a test extra, absent from a plain install",
    "jsonschema": "jsonschema (~60 ms, as much as the rest of lightlab.results); documents are checked on write/read",
    "lightlab.physics.colour": "imports colour-science at module level (~700 ms): its one home",
    "lightlab.render.spectral": "imports lightlab.physics.colour at module level (~750 ms): spectral scenes only",
    "lightlab.report": "every module of the report imports report.plots, hence matplotlib (~450 ms)",
    "distributed": "Dask's distributed scheduler (~560 ms), an optional extra; only --scheduler runs need it",
    "lightlab.execution.dask_cluster": "imports distributed at module level: its one home, opened by --scheduler",
}
"""Modules a function may import locally (a name here covers its submodules)."""

CLI = "lightlab.cli"
"""The CLI's rule: its modules import only argparse and the standard library at module level, and
everything below them inside the command that runs, so ``lightlab --help`` and a bad argument answer
without loading numpy (~40 ms against ~800 ms for a command that measures)."""

LOCAL_IMPORTS_ALLOWED: dict[tuple[str, str], str] = {
    ("lightlab.report.images", "lightlab.checks.compare"):
        "defers colour-science: checks.compare imports lightlab.physics.colour, the report needs one z quantile",
    ("lightlab.testing", "lightlab.checks.audit"):
        "defers colour-science (checks.audit -> checks.compare -> physics.colour) to the tests that audit sampling",
    ("lightlab.testing", "lightlab.checks.validation"):
        "defers colour-science (checks.validation -> checks.compare -> physics.colour): a user's BRDF tests "
        "that never call assert_matches_mitsuba do not pay ~700 ms per pytest run",
    ("lightlab.scene.loader", "lightlab.physics.photometry"):
        "defers colour-science: photometry imports lightlab.physics.colour; only scenes with photometric units need it",
}
"""(module, imported module) pairs kept function-local for another reason, each with it."""


def is_heavy(target: str) -> bool:
    return any(target == h or target.startswith(h + ".") for h in HEAVY)


def function_local_imports(module: str, path: Path) -> list[tuple[int, list[str]]]:
    """(line, imported modules) of every import inside a function body, ``if TYPE_CHECKING:`` ones
    left out; a ``from X import y`` names both X and X.y (y may be a module)."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: list[tuple[int, list[str]]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, True)
            elif in_function and isinstance(child, ast.Import):
                out.append((child.lineno, [a.name for a in child.names]))
            elif in_function and isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")[: len(package.split(".")) - child.level + 1]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                out.append((child.lineno, [mod] + [f"{mod}.{a.name}" for a in child.names]))
            else:
                visit(child, in_function)

    visit(tree, False)
    return out


@pytest.mark.parametrize("name,path", ALL, ids=[n for n, _ in ALL])
def test_function_local_imports_only_defer_heavy_dependencies(name, path):
    if name == CLI or name.startswith(CLI + "."):
        return  # the CLI's rule (CLI above)
    bad = [f"line {line}: {targets[0]}" for line, targets in function_local_imports(name, path)
           if not any(is_heavy(t) or (name, t) in LOCAL_IMPORTS_ALLOWED for t in targets)]
    assert not bad, (f"{name} imports inside a function what defers no heavy dependency (move it to the top, "
                     "or list it in HEAVY or LOCAL_IMPORTS_ALLOWED with the reason): " + "; ".join(bad))


def test_the_allow_list_names_imports_that_exist():
    found = {(name, t) for name, path in ALL for _, targets in function_local_imports(name, path) for t in targets}
    assert not set(LOCAL_IMPORTS_ALLOWED) - found, "stale LOCAL_IMPORTS_ALLOWED entries"


def test_the_local_import_walk_sees_nested_and_skips_type_checking(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("from typing import TYPE_CHECKING\nimport os\nif TYPE_CHECKING:\n    import json\n"
                 "def f():\n    if True:\n        import math\n    def g():\n        from . import sibling\n")
    got = function_local_imports("lightlab.checks.m", f)
    assert got == [(7, ["math"]), (9, ["lightlab.checks", "lightlab.checks.sibling"])]


HOMES: dict[str, tuple[str, ...]] = {
    "mitsuba": ("lightlab.mitsuba_bridge.runtime",),
    "drjit": ("lightlab.mitsuba_bridge",),  # the bridge's plugin, sampler and translation call Dr.Jit ops
    "matplotlib": ("lightlab.report.plots",),
    "jinja2": ("lightlab.report.page",),
    "markupsafe": ("lightlab.report.page",),
    "colour": ("lightlab.physics.colour",),
    "OpenEXR": ("lightlab.io.exr",),
    "PIL": ("lightlab.io.png",),
    "tqdm": ("lightlab.progress",),
    "distributed": ("lightlab.execution.dask_cluster",),
    "dask": ("lightlab.execution.dask_cluster",),
    "jsonschema": ("lightlab.results.schema",),
    "mpmath": ("lightlab.checks.stability",),  # ~30 ms, imported at its home's top, deferred nowhere
    "selenium": (),  # the tests' browser driver only
    "pytest": ("lightlab.testing.plugin",),  # the plugin users' pytest loads (entry point pytest11)
}
"""The one home (a module, or for Dr.Jit the bridge package) of each heavy third-party dependency."""


def test_heavy_third_party_dependencies_are_all_homed():
    assert {h for h in HEAVY if not h.startswith("lightlab")} <= set(HOMES)


@pytest.mark.parametrize("name,path", ALL, ids=[n for n, _ in ALL])
def test_one_place_per_heavy_dependency(name, path):
    bad = sorted({f"line {line}: {target}" for target, line in imports(name, path)
                  if target.split(".")[0] in HOMES
                  and not any(name == h or name.startswith(h + ".") for h in HOMES[target.split(".")[0]])})
    assert not bad, f"{name} imports a heavy dependency outside its home (HOMES): " + "; ".join(bad)
