"""The extension's layers, read from its source: operators and ui above the Blender writers, the writers above
the bpy-free core, no import pointing up a layer, no circle of imports, and a core that runs without Blender."""

from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BLENDER_ONLY = {"bpy", "bpy_extras", "mathutils", "addon_utils", "bmesh", "gpu", "gpu_extras", "blf", "bl_math",
                "bl_ui", "idprop", "aud", "freestyle"}
LAYERS = (
    ("keyanim_addon.core", 0),
    ("keyanim_addon.blender", 1),
    ("operators", 2),
    ("keyanim_addon.ui", 3),
    ("keyanim_addon.api", 3),
    ("keyanim_addon", 1),        # the library package itself: its __init__ only
    ("", 4),                     # the extension's __init__: wires everything
)
"""Module-name prefixes, most specific first, and their layer: a module may import its own layer or lower."""


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _sources() -> dict[str, Path]:
    files = [ROOT / "__init__.py"] + sorted((ROOT / "keyanim_addon").rglob("*.py")) + sorted((ROOT / "operators").rglob("*.py"))
    return {_module_name(p): p for p in files}


SOURCES = _sources()


def layer(name: str) -> int:
    for prefix, level in LAYERS:
        if name == prefix or name.startswith(prefix + ".") or prefix == "":
            return level
    raise AssertionError(name)


def imports(name: str) -> set[str]:
    """The extension modules `name` imports, anywhere in its body (function-level imports count too); external
    roots come back as `external:<root>`."""
    path = SOURCES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(f"external:{alias.name.split('.')[0]}" for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            found.add(f"external:{node.module.split('.')[0]}")
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".") if package else []
            base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
            target = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                full = f"{target}.{alias.name}" if target else alias.name
                found.add(full if full in SOURCES else target)
    return found


def test_the_layers_cover_every_module():
    assert {"keyanim_addon.core", "keyanim_addon.blender.compat", "operators.base", "keyanim_addon.ui.base",
            "keyanim_addon.api", ""} <= set(SOURCES)


@pytest.mark.parametrize("name", [n for n in SOURCES if n.startswith("keyanim_addon.core")])
def test_core_module_imports_no_blender(name):
    bad = {i for i in imports(name) if i.removeprefix("external:") in BLENDER_ONLY}
    bad |= {i for i in imports(name) if not i.startswith(("external:", "keyanim_addon.core"))}
    assert not bad, f"{name} imports {sorted(bad)}"


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_no_import_points_up_a_layer(name):
    up = {i for i in imports(name) if not i.startswith("external:") and layer(i) > layer(name)}
    assert not up, f"{name} (layer {layer(name)}) imports {sorted(up)} from a higher layer"


def test_no_circle_of_imports():
    graph = {n: {i for i in imports(n) if i in SOURCES and i != n} for n in SOURCES}
    state: dict[str, int] = {}
    circles: list[list[str]] = []

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                circles.append(trail[trail.index(nxt):] + [nxt] if nxt in trail else [node, nxt])
            elif nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = 2

    for start in sorted(graph):
        if start not in state:
            visit(start, [start])
    assert not circles, f"import circles: {circles}"


def test_the_checks_see_a_bad_import(tmp_path, monkeypatch):
    """The checks are not vacuous: a core module importing bpy and the Blender side, and a circle, are found."""
    bad = tmp_path / "keyanim_addon" / "core"
    bad.mkdir(parents=True)
    (bad / "__init__.py").write_text("")
    (bad / "a.py").write_text("import bpy\nfrom ..blender import keys\nfrom . import b\n")
    (bad / "b.py").write_text("from . import a\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "SOURCES",
                        {_module_name(p): p for p in sorted((tmp_path / "keyanim_addon").rglob("*.py"))})
    assert imports("keyanim_addon.core.a") == {"external:bpy", "keyanim_addon.blender", "keyanim_addon.core.b"}
    with pytest.raises(AssertionError, match="imports"):
        test_core_module_imports_no_blender("keyanim_addon.core.a")
    with pytest.raises(AssertionError, match="higher layer"):
        test_no_import_points_up_a_layer("keyanim_addon.core.a")
    with pytest.raises(AssertionError, match="circles"):
        test_no_circle_of_imports()


@pytest.mark.parametrize("name", [n for n in SOURCES if n.startswith("keyanim_addon.core")])
def test_core_module_imports_without_bpy(name, monkeypatch):
    """Each core module imports in a plain Python with bpy made unimportable."""
    for blocked in BLENDER_ONLY:
        monkeypatch.setitem(sys.modules, blocked, None)
    monkeypatch.syspath_prepend(str(ROOT))
    for loaded in [m for m in sys.modules if m == "keyanim_addon" or m.startswith("keyanim_addon.")]:
        monkeypatch.delitem(sys.modules, loaded)
    importlib.import_module(name)
