"""Squash and stretch along the motion (keyanim.squash_stretch axis="MOTION"): the evaluated "KeyAnim Squash"
modifier against the core formula with the velocity read independently from the location F-curves, the
volume at every sample, restore, re-bake, and bad input."""

from __future__ import annotations

import bmesh
import bpy
import numpy as np
import pytest
from mathutils import Euler

from .conftest import module
from .layout_stub import Layout

GAIN = 0.08
BOUNCE = 11.0


def ball(keyanim, name: str = "Ball") -> bpy.types.Object:
    """A unit cube (closed, 8 vertices) turned and scaled, flying along +x while bouncing in z at frame 11."""
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    obj.rotation_euler = (0.3, 0.2, 0.5)
    obj.scale = (1.2, 1.2, 1.2)
    keyanim.write_hermite_keys(obj, "location", 0, [1, 21], [0.0, 4.0], [0.0, 0.0])
    keyanim.write_hermite_keys(obj, "location", 2, [1, BOUNCE, 21], [2.0, 0.0, 2.0], [0.0, -0.4, 0.0],
                               [0.0, 0.4, 0.0])
    return obj


def evaluated_points(obj: bpy.types.Object) -> np.ndarray:
    """The modifier stack's vertex positions (object space) at the scene's current (sub)frame."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    co = np.empty(3 * len(mesh.vertices))
    mesh.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    return co.reshape(-1, 3)


def volume(points: np.ndarray, faces: list) -> float:
    """The enclosed volume of a closed mesh with these vertex positions (divergence theorem)."""
    total = 0.0
    for face in faces:
        a = points[face[0]]
        for b, c in zip(points[face[1:-1]], points[face[2:]]):
            total += np.dot(a, np.cross(b, c)) / 6.0
    return total


def location(frame: float) -> np.ndarray:
    """The keyed location of ball() in float64, from its Hermite keys (core.hermite_fit.hermite_eval)."""
    hermite_eval = module("keyanim_addon.core.common.hermite_fit").hermite_eval
    t = np.array([frame])
    x = hermite_eval(t, np.array([1.0, 21.0]), np.array([[0.0], [4.0]]), np.array([[0.0], [0.0]]))[0, 0]
    if frame < BOUNCE:
        z = hermite_eval(t, np.array([1.0, BOUNCE]), np.array([[2.0], [0.0]]), np.array([[0.0], [-0.4]]))
    else:
        z = hermite_eval(t, np.array([BOUNCE, 21.0]), np.array([[0.0], [2.0]]), np.array([[0.4], [0.0]]))
    return np.array([x, 0.0, z[0, 0]])


def expected(obj: bpy.types.Object, rest: np.ndarray, frame: float) -> np.ndarray:
    """core.squash_along with s = 1 + GAIN · |v| and d the object-space velocity direction, v differenced
    from the keyed curves in float64 (the operator reads Blender's key slopes instead)."""
    sq = module("keyanim_addon.core.dynamics.squash")
    h = 1e-5
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    v = (location(frame + h) - location(frame - h)) / (2 * h) * fps
    if not np.linalg.norm(v):
        return rest                                    # at rest s = 1: no squash, whatever the direction
    basis = np.array(Euler(obj.rotation_euler).to_matrix()) * np.array(obj.scale)
    local = np.linalg.solve(basis, v)
    return sq.squash_along(rest, min(1.0 + GAIN * np.linalg.norm(v), 2.0), local)


def test_squash_along_the_motion_matches_the_core_and_keeps_the_volume(clean_scene, keyanim):
    obj = ball(keyanim)
    rest = np.array([v.co[:] for v in obj.data.vertices])
    faces = [list(p.vertices) for p in obj.data.polygons]
    scale_before = tuple(obj.scale)
    assert bpy.ops.keyanim.squash_stretch(object="Ball", frame_start=1, frame_end=21, axis="MOTION",
                                          gain=GAIN, tolerance=1e-5) == {"FINISHED"}
    assert obj.modifiers[-1].name == "KeyAnim Squash" and obj.modifiers[-1].node_group.name == "KeyAnim Squash"
    assert tuple(obj.scale) == scale_before
    assert not any(fc.data_path == "scale" for fc in module("keyanim_addon.blender.compat").fcurves(obj))
    rest_volume = volume(rest, faces)
    worst, worst_volume, stretched = 0.0, 0.0, []
    scene = bpy.context.scene
    for frame in np.linspace(1.0, 21.0, 81):
        scene.frame_set(int(frame), subframe=float(frame - int(frame)))
        got = evaluated_points(obj)
        worst_volume = max(worst_volume, abs(volume(got, faces) / rest_volume - 1.0))
        if abs(frame - BOUNCE) > 0.6:
            worst = max(worst, np.abs(got - expected(obj, rest, frame)).max())
        stretched.append(np.linalg.norm(got, axis=1).max() / np.linalg.norm(rest, axis=1).max())
    scene.frame_set(1)
    print(f"squash along the motion: vertices within {worst:.1e} of the core (unit cube), volume within "
          f"{worst_volume:.1e}, stretch up to {max(stretched):.3f}")
    assert worst < 2e-4                   # measured 1.2e-7 (5.0.1), 1.3e-7 (4.5, 4.3)
    assert worst_volume < 1e-5            # measured 1.6e-7: the map has determinant 1 for any s and d
    assert max(stretched) > 1.1           # it does stretch


def test_restore_removes_the_modifier_and_a_rebake_gives_the_same_keys(clean_scene, keyanim):
    compat = module("keyanim_addon.blender.compat")
    read_keys = module("keyanim_addon.blender.keys").read_keys
    obj = ball(keyanim)
    options = dict(object="Ball", frame_start=1, frame_end=21, axis="MOTION", gain=GAIN, tolerance=1e-5)
    assert bpy.ops.keyanim.squash_stretch(**options) == {"FINISHED"}

    def squash_keys():
        return {(fc.data_path, fc.array_index): read_keys(fc).co.copy() for fc in compat.fcurves(obj)
                if fc.data_path.startswith("modifiers[")}

    first = squash_keys()
    assert len(first) == 4 and all(len(co) >= 2 for co in first.values())
    bpy.context.scene.frame_set(7)
    assert bpy.ops.keyanim.squash_stretch(**options) == {"FINISHED"}
    again = squash_keys()
    assert first.keys() == again.keys() and all(np.array_equal(first[k], again[k]) for k in first)
    assert len([m for m in obj.modifiers if m.type == "NODES"]) == 1
    assert bpy.ops.keyanim.restore_motion(object="Ball") == {"FINISHED"}
    assert not len(obj.modifiers) and not squash_keys() and "keyanim_squash" not in obj
    assert sorted(fc.array_index for fc in compat.fcurves(obj) if fc.data_path == "location") == [0, 2]


def test_squash_along_the_motion_refuses_what_does_not_move(clean_scene, keyanim):
    obj = bpy.data.objects.new("Still", bpy.data.meshes.new("Still"))
    bpy.context.scene.collection.objects.link(obj)
    with pytest.raises(RuntimeError, match="no keyed location"):
        bpy.ops.keyanim.squash_stretch(object="Still", axis="MOTION")
    keyanim.write_hermite_keys(obj, "location", 0, [1, 20], [1.0, 1.0], [0.0, 0.0])
    with pytest.raises(RuntimeError, match="does not move"):
        bpy.ops.keyanim.squash_stretch(object="Still", axis="MOTION", frame_start=1, frame_end=20)
    assert not len(obj.modifiers) and "keyanim_squash" not in obj
    assert not any(fc.data_path.startswith("modifiers[") for fc in module("keyanim_addon.blender.compat").fcurves(obj))


def test_add_modifier_menu_offers_the_squash_along_the_motion(clean_scene, keyanim):
    """Add Modifier > Deform lists "KeyAnim Squash along Motion" for a mesh, set up for the scene's frames; the
    entry's settings bake the modifier."""
    from types import SimpleNamespace

    rig = module("keyanim_addon.ui.kinematics")
    funcs = getattr(bpy.types.OBJECT_MT_modifier_add_deform.draw, "_draw_funcs", [])
    assert rig.draw_modifier_menu in funcs
    obj = ball(keyanim)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 21
    layout = Layout()
    rig.draw_modifier_menu(SimpleNamespace(layout=layout), SimpleNamespace(object=obj, scene=scene))
    (entry,) = layout.buttons()
    assert entry.name == "keyanim.squash_stretch" and entry.text == "KeyAnim Squash along Motion"
    assert entry.props == {"object": obj.name, "axis": "MOTION", "frame_start": 1, "frame_end": 21}
    assert set(entry.props) <= set(bpy.ops.keyanim.squash_stretch.get_rna_type().properties.keys())
    assert bpy.ops.keyanim.squash_stretch(**entry.props, gain=GAIN) == {"FINISHED"}
    assert any(m.type == "NODES" and m.node_group and m.node_group.name.startswith("KeyAnim Squash")
               for m in obj.modifiers)
    layout = Layout()
    rig.draw_modifier_menu(SimpleNamespace(layout=layout), SimpleNamespace(object=None, scene=scene))
    empty = bpy.data.objects.new("Empty", None)
    rig.draw_modifier_menu(SimpleNamespace(layout=layout), SimpleNamespace(object=empty, scene=scene))
    assert layout.drawn == []
