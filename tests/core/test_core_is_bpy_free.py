"""The core must run without Blender: no module under keyanim_addon/core imports bpy, mathutils or
anything from the Blender side, and each imports in a plain Python."""

from __future__ import annotations

import ast
import importlib.util
import sys
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[2] / "keyanim_addon" / "core"
BLENDER_ONLY = {"bpy", "bpy_extras", "mathutils", "addon_utils", "bmesh", "gpu", "blf", "bl_math"}
MODULES = sorted(p for p in CORE.glob("*.py"))


def _imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                roots.add(node.module.split(".")[0])
            elif node.level > 1 or (node.module or "").split(".")[0] in {"blender", "props", "ui", "api"}:
                roots.add(f"{'.' * node.level}{node.module}")
    return roots


def test_there_is_a_core():
    assert (CORE / "__init__.py").exists()


@pytest.mark.parametrize("path", MODULES, ids=[p.stem for p in MODULES])
def test_core_module_imports_no_blender(path):
    bad = {r for r in _imported_roots(path) if r in BLENDER_ONLY or r.startswith("..")}
    assert not bad, f"{path.name} imports {sorted(bad)}"


@pytest.mark.parametrize("path", MODULES, ids=[p.stem for p in MODULES])
def test_core_module_imports_without_bpy(path, monkeypatch):
    monkeypatch.setitem(sys.modules, "bpy", None)
    name = f"keyanim_core_probe.{path.stem}"
    package = importlib.util.module_from_spec(importlib.util.spec_from_loader("keyanim_core_probe", loader=None))
    package.__path__ = [str(CORE)]
    monkeypatch.setitem(sys.modules, "keyanim_core_probe", package)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, module)
    spec.loader.exec_module(module)
