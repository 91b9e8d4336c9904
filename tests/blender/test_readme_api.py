"""The Python API examples in the README run as written on an empty scene: they create what they use."""

from __future__ import annotations

import re

import bpy
import numpy as np
import pytest

from .conftest import ROOT, module


def _readme_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "import keyanim" in b or "keyanim." in b]


def test_readme_has_api_examples():
    assert len(_readme_blocks()) >= 2


@pytest.mark.parametrize("index", range(2))
def test_readme_api_example_runs(clean_scene, keyanim, tmp_path, monkeypatch, index):
    assert not bpy.data.objects and not bpy.data.images
    monkeypatch.chdir(tmp_path)
    code = "\n".join(_readme_blocks()[: index + 1])
    namespace = {"__name__": "readme"}
    exec(compile(code, "README.md", "exec"), namespace)
    cube = namespace["cube"]
    if index == 0:
        assert namespace["keys"].frames.tolist() == [1.0, 25.0, 50.0, 75.0]
        assert np.allclose(namespace["keyanim"].evaluate(namespace["fc"], [1, 25]), [0.0, 3.0], atol=1e-6)
        return
    assert cube.rotation_mode == "QUATERNION"
    bend, cage, node, arm = (namespace[k] for k in ("bend", "cage", "node", "arm"))
    assert bend.type == "NODES" and "Bend" in bend.node_group.name and bend.id_data == namespace["spoon"]
    kettle_ffd = [m for m in namespace["kettle"].modifiers if m.type == "NODES" and "FFD" in m.node_group.name]
    assert len(kettle_ffd) == 1 and isinstance(cage, bpy.types.Object) and "keyanim_ffd" in cage
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene, create=False)
    assert tree.nodes.get(node.name) == node and node.name == "KeyAnim Cross Dissolve"
    assert arm.type == "ARMATURE" and arm.animation_data is not None and arm.animation_data.action is not None
    squash = cube.modifiers.get("KeyAnim Squash")
    assert squash is not None and squash.node_group.name.startswith("KeyAnim Squash")
    assert sum(fc.data_path.startswith('modifiers["KeyAnim Squash"]') for fc in keyanim.fcurves(cube)) == 4
