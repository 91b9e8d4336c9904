"""The Python API examples in the README run as written, on a scene that has what they name."""

from __future__ import annotations

import os
import re

import bpy
import numpy as np
import pytest

from .conftest import ROOT, module


def _readme_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "import keyanim" in b or "keyanim." in b]


def _mesh_object(name: str) -> bpy.types.Object:
    mesh = bpy.data.meshes.new(name)
    grid = np.stack(np.meshgrid(np.linspace(-0.5, 0.5, 5), np.linspace(-0.5, 0.5, 5), np.linspace(0, 2, 9)), -1)
    mesh.from_pydata(grid.reshape(-1, 3).tolist(), [], [])
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _scene_for_readme(folder) -> None:
    cube = _mesh_object("Cube")
    for frame, loc, rot in ((1, (0, 0, 0), (0, 0, 0)), (25, (3, 1, 0), (0.5, 0.2, 1.0)),
                            (50, (4, 4, 1), (1.0, 0.1, 2.0)), (75, (1, 5, 0), (1.2, 0.4, 2.5))):
        cube.location, cube.rotation_euler = loc, rot
        cube.keyframe_insert("location", frame=frame)
        cube.keyframe_insert("rotation_euler", frame=frame)
    _mesh_object("Spoon")
    _mesh_object("Kettle")
    target = bpy.data.objects.new("Target", None)
    bpy.context.scene.collection.objects.link(target)
    for frame, loc in ((1, (1.5, 0.5, 0)), (120, (0.5, 1.5, 0))):
        target.location = loc
        target.keyframe_insert("location", frame=frame)
    for name, value in (("source.png", 0.2), ("target.png", 0.8)):
        image = bpy.data.images.new(name, 32, 32)
        image.pixels.foreach_set(np.full(32 * 32 * 4, value, np.float32))
        image.filepath_raw = str(folder / name)
        image.file_format = "PNG"
        image.save()
        bpy.data.images.remove(image)


def test_readme_has_api_examples():
    assert len(_readme_blocks()) >= 2


@pytest.mark.parametrize("index", range(2))
def test_readme_api_example_runs(clean_scene, keyanim, tmp_path, monkeypatch, index):
    _scene_for_readme(tmp_path)
    monkeypatch.chdir(tmp_path)
    blocks = _readme_blocks()
    code = "\n".join(blocks[: index + 1]) if index else blocks[0]
    namespace = {"__name__": "readme"}
    exec(compile(code, "README.md", "exec"), namespace)
    cube = bpy.data.objects["Cube"]
    if index == 0:
        assert namespace["keys"].frames.tolist() == [1.0, 25.0, 50.0, 75.0]
        assert np.allclose(namespace["keyanim"].evaluate(namespace["fc"], [1, 25]), [0.0, 3.0], atol=1e-6)
        return
    assert cube.rotation_mode == "QUATERNION"
    assert any(m.type == "NODES" and "Bend" in m.node_group.name for m in bpy.data.objects["Spoon"].modifiers)
    assert any(m.type == "NODES" and "FFD" in m.node_group.name for m in bpy.data.objects["Kettle"].modifiers)
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene, create=False)
    assert "KeyAnim Cross Dissolve" in tree.nodes
    chain = bpy.data.objects["DH Chain"]
    assert chain.type == "ARMATURE" and chain.animation_data is not None
    squash = cube.modifiers.get("KeyAnim Squash")
    assert squash is not None and squash.node_group.name.startswith("KeyAnim Squash")
    assert sum(fc.data_path.startswith('modifiers["KeyAnim Squash"]') for fc in keyanim.fcurves(cube)) == 4
