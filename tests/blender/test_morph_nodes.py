"""The compositor tree an image morph builds, as a user meets it: a clean console on every version, nodes that
do not cover each other, distinct short labels, a second morph beside the first, the panel on the newest."""
from __future__ import annotations

import ctypes

import bpy

from .test_morph import _leave_scene_as_found, add_morph, morph_files, nodes  # noqa: F401 (fixtures)


def _flush_c_stdio() -> None:
    """Blender prints its node errors with C stdio: flush it so that the fd capture sees them now."""
    ctypes.CDLL(None).fflush(None)


def test_a_morph_build_prints_no_node_type_errors(morph_files, capfd):
    """Blender 4.3 printed "Cannot add node of type ShaderNodeMath ... Not a shader or geometry node tree" dozens
    of times per build (the 5.x node type was tried first); every method and border now builds silently."""
    tmp_path, *_ = morph_files
    if bpy.app.binary_path:                       # the capture does see Blender's message (not the wheel's)
        probe = bpy.data.node_groups.new("probe", "CompositorNodeTree")
        try:
            probe.nodes.new("GeometryNodeMeshCube")
        except RuntimeError:
            pass
        bpy.data.node_groups.remove(probe)
        _flush_c_stdio()
        seen = capfd.readouterr()
        assert "Cannot add node" in seen.out + seen.err
    for method in ("FEATURE", "MESH", "DISSOLVE"):
        assert add_morph(tmp_path, method) == {"FINISHED"}
    for method in ("FEATURE", "MESH"):
        nodes().build_group(method, "TRANSPARENT")
    _flush_c_stdio()
    seen = capfd.readouterr()
    assert "Cannot add node" not in seen.out + seen.err, (seen.out + seen.err)[-2000:]
