"""The compat layer on this Blender version: F-curves in legacy actions (4.3) or in channelbags
(4.4+), the compositor tree (scene.node_tree + Composite up to 4.5, compositing_node_group in 5.x),
and the exact Bézier writer that every feature uses."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import bpy
import numpy as np
import pytest

from .conftest import MODULE


@pytest.fixture
def compat(keyanim):
    return sys.modules[MODULE + ".keyanim_addon.blender.compat"]


@pytest.fixture
def keys(keyanim):
    return sys.modules[MODULE + ".keyanim_addon.blender.keys"]


def _cube(name="Cube"):
    mesh = bpy.data.meshes.new(name)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_version_flags(compat):
    assert compat.LAYERED_ACTIONS == (bpy.app.version >= (4, 4, 0))
    assert compat.COMPOSITOR_NODE_GROUP == (bpy.app.version >= (5, 0, 0))


def test_fcurves_created_where_this_version_keeps_them(clean_scene, compat):
    obj = _cube()
    fcurve = compat.ensure_fcurve(obj, "location", 2, group="Object Transforms")
    action = obj.animation_data.action
    if compat.LAYERED_ACTIONS:
        from bpy_extras import anim_utils

        slot = obj.animation_data.action_slot
        assert slot is not None and slot.target_id_type == "OBJECT"
        bag = anim_utils.action_get_channelbag_for_slot(action, slot)
        assert list(bag.fcurves) == [fcurve]
        assert bag.groups["Object Transforms"] == fcurve.group
    else:
        assert list(action.fcurves) == [fcurve]
        assert action.groups["Object Transforms"] == fcurve.group
    assert compat.ensure_fcurve(obj, "location", 2) == fcurve
    assert compat.find_fcurve(obj, "location", 2) == fcurve
    assert compat.find_fcurve(obj, "location", 0) is None
    assert list(compat.fcurves(obj)) == [fcurve]


def test_fcurves_of_keys_inserted_by_blender(clean_scene, compat):
    obj = _cube()
    for frame in (1, 11):
        obj.location = (frame, 0, 0)
        obj.keyframe_insert("location", frame=frame)
    curves = compat.fcurves(obj)
    assert sorted((fc.data_path, fc.array_index) for fc in curves) == [("location", i) for i in range(3)]
    assert compat.find_fcurve(obj, "location", 0).evaluate(6) == pytest.approx(6.0, abs=1e-5)
    assert compat.fcurves(_cube("Unkeyed")) == ()


def test_hermite_keys_are_exact_cubics(clean_scene, compat, keys):
    obj = _cube()
    frames = np.array([1.0, 7.0, 20.0, 23.5])
    values = np.array([0.0, 2.0, -1.0, 0.5])
    slopes = np.array([0.3, -0.2, 0.0, 1.5])
    fcurve = compat.ensure_fcurve(obj, "location", 0)
    keys.write_keys(fcurve, keys.hermite_keys(frames, values, slopes))
    worst = 0.0
    for (f0, f1), (v0, v1), (d0, d1) in zip(zip(frames, frames[1:]), zip(values, values[1:]), zip(slopes, slopes[1:])):
        h = f1 - f0
        t = np.linspace(0.0, 1.0, 201)
        h00, h10, h01, h11 = 2*t**3 - 3*t**2 + 1, t**3 - 2*t**2 + t, -2*t**3 + 3*t**2, t**3 - t**2
        exact = h00 * v0 + h10 * h * d0 + h01 * v1 + h11 * h * d1
        got = keys.evaluate(fcurve, f0 + t * h)
        worst = max(worst, float(np.max(np.abs(got - exact))))
    value_range = values.max() - values.min()
    assert worst <= 1e-5 * value_range, f"max error {worst:.3g} of range {value_range}"


def test_backup_restore_round_trip_through_a_saved_blend(clean_scene, compat, keys):
    obj = _cube()
    for frame, value in ((1, 0.0), (5, 3.0), (17, -2.0)):
        obj.location.x = value
        obj.keyframe_insert("location", index=0, frame=frame)
    fcurve = compat.find_fcurve(obj, "location", 0)
    fcurve.keyframe_points[1].interpolation = "QUAD"
    fcurve.keyframe_points[1].easing = "EASE_OUT"
    before = keys.read_keys(fcurve)
    action = obj.animation_data.action
    name = keys.fcurve_key(obj, fcurve)
    keys.backup_keys(fcurve, action, name)
    keys.write_keys(fcurve, keys.hermite_keys([1, 30], [5.0, 6.0], [0.0, 0.0]))
    keys.backup_keys(fcurve, action, name)
    path = Path(tempfile.mkdtemp()) / "backup.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.data.objects.remove(obj)
    bpy.data.actions.remove(action)
    with bpy.data.libraries.load(str(path), link=False) as (source, target):
        target.objects = ["Cube"]
    obj = target.objects[0]
    bpy.context.scene.collection.objects.link(obj)
    fcurve = compat.find_fcurve(obj, "location", 0)
    assert len(fcurve.keyframe_points) == 2
    assert keys.restore_keys(fcurve, obj.animation_data.action, name)
    after = keys.read_keys(fcurve)
    np.testing.assert_array_equal(after.co, before.co)
    np.testing.assert_array_equal(after.handle_left, before.handle_left)
    np.testing.assert_array_equal(after.handle_right, before.handle_right)
    assert after.enums == before.enums
    assert not keys.restore_keys(fcurve, obj.animation_data.action, name)


def test_hermite_keys_reject_bad_input(keys):
    with pytest.raises(ValueError, match="increasing"):
        keys.hermite_keys([1, 1], [0, 1], [0, 0])
    with pytest.raises(ValueError, match="finite"):
        keys.hermite_keys([1, 2], [0, float("nan")], [0, 0])
    with pytest.raises(ValueError, match="same length"):
        keys.hermite_keys([1, 2], [0], [0, 0])


def test_compositor_output_renders(clean_scene, compat, tmp_path):
    scene = bpy.context.scene
    tree = compat.compositor_tree(scene)
    if compat.COMPOSITOR_NODE_GROUP:
        assert scene.compositing_node_group == tree and tree.bl_idname == "CompositorNodeTree"
    else:
        assert scene.use_nodes and scene.node_tree == tree
    for node in list(tree.nodes):
        tree.nodes.remove(node)
    rgb = tree.nodes.new("CompositorNodeRGB")
    rgb.outputs[0].default_value = (0.25, 0.5, 0.75, 1.0)
    out = compat.compositor_output_socket(tree)
    tree.links.new(rgb.outputs[0], out)
    assert compat.compositor_output_socket(tree) == out
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 16, 8, 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = str(tmp_path / "rgb.exr")
    if scene.camera is None:
        cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
        scene.collection.objects.link(cam)
        scene.camera = cam
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(tmp_path / "rgb.exr"))
    pixels = np.array(image.pixels[:]).reshape(8, 16, 4)
    np.testing.assert_allclose(pixels[..., :3], np.broadcast_to([0.25, 0.5, 0.75], (8, 16, 3)), atol=1e-6)
