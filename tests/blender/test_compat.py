"""The compat layer on this Blender version: F-curves in legacy actions (4.3) or in channelbags
(4.4+), the compositor tree (scene.node_tree + Composite up to 4.5, compositing_node_group in 5.x),
node sockets by name (5.2 changed Compare's), NODES modifier inputs (ID properties up to 5.0, RNA on 5.2),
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
    assert compat.MODIFIER_INPUT_STRUCTS == (bpy.app.version >= (5, 2, 0))


def test_socket_finds_the_available_socket_by_name_or_identifier(clean_scene, compat):
    """Compare's "A" is the vector input for vectors on every version (A_VEC3 up to 5.0, A on 5.2)."""
    tree = bpy.data.node_groups.new("Sockets", "GeometryNodeTree")
    cmp = tree.nodes.new("FunctionNodeCompare")
    cmp.data_type = "VECTOR"
    a, b = compat.socket(cmp, "A"), compat.socket(cmp, "B")
    assert (a.type, b.type, a.name, b.name) == ("VECTOR", "VECTOR", "A", "B") and a != b
    cmp.data_type = "INT"
    assert compat.socket(cmp, "A").type == "INT"
    with pytest.raises(KeyError, match="Epsilon"):  # integers compare exactly: no Epsilon shown
        compat.socket(cmp, "Epsilon")
    math = tree.nodes.new("ShaderNodeMath")
    math.operation = "MULTIPLY_ADD"
    third = compat.socket(math, "Value_002")
    assert third.identifier == "Value_002" and third.name == "Value"
    assert compat.socket(math, "Value") == math.inputs[0]  # an identifier wins over the names
    assert compat.socket(math, "Value", out=True).is_output
    inner = bpy.data.node_groups.new("Twice", "GeometryNodeTree")
    ids = [inner.interface.new_socket("X", in_out="INPUT", socket_type="NodeSocketFloat").identifier for _ in "ab"]
    group = tree.nodes.new("GeometryNodeGroup")
    group.node_tree = inner
    with pytest.raises(KeyError, match=ids[1]):  # two inputs named X: the error lists their identifiers
        compat.socket(group, "X")
    assert compat.socket(group, ids[1]).identifier == ids[1]
    with pytest.raises(TypeError):
        compat.socket(math, 0)
    with pytest.raises(KeyError, match=r"ShaderNodeMath.*no available input 'Angle'"):
        compat.socket(math, "Angle")


def test_socket_aliases_find_a_renamed_socket(clean_scene, compat, monkeypatch):
    """A name a later Blender changes goes into SOCKET_ALIASES, and the builders keep their name."""
    node = bpy.data.node_groups.new("Aliases", "GeometryNodeTree").nodes.new("ShaderNodeClamp")
    with pytest.raises(KeyError):
        compat.socket(node, "Low")
    monkeypatch.setitem(compat.SOCKET_ALIASES, ("ShaderNodeClamp", "INPUT", "Low"), ("Minimum", "Min"))
    assert compat.socket(node, "Low").identifier == "Min"


def _modifier_with_inputs(compat):
    """A NODES modifier on a new mesh object whose group has Float, Menu and Object inputs."""
    obj = _cube("Holder")
    tree = bpy.data.node_groups.new("Inputs", "GeometryNodeTree")
    tree.is_modifier = True
    face = tree.interface.new_socket
    face("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ids = {name: face(name, in_out="INPUT", socket_type=kind).identifier
           for name, kind in (("Amount", "NodeSocketFloat"), ("Mode", "NodeSocketMenu"), ("Target", "NodeSocketObject"))}
    face("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    menu = tree.nodes.new("GeometryNodeMenuSwitch")
    menu.enum_items[0].name, menu.enum_items[1].name = "Near", "Far"
    tree.links.new(tree.nodes.new("NodeGroupInput").outputs["Mode"], compat.socket(menu, "Menu"))
    mod = obj.modifiers.new("Inputs", "NODES")
    mod.node_group = tree
    return obj, mod, ids


def test_modifier_inputs_are_read_written_and_keyed(clean_scene, compat):
    """ID properties up to 5.0, `modifier.properties.inputs` on 5.2: the same calls on both."""
    obj, mod, ids = _modifier_with_inputs(compat)
    compat.set_modifier_input(mod, ids["Amount"], 0.25)
    compat.set_modifier_input(mod, ids["Target"], obj)
    assert compat.modifier_input(mod, ids["Amount"]) == pytest.approx(0.25)
    assert compat.modifier_input(mod, ids["Target"]) == obj
    compat.set_modifier_menu(mod, ids["Mode"], "Far", 1)
    menu_value = compat.modifier_input(mod, ids["Mode"])
    assert menu_value == ("Far" if compat.MODIFIER_INPUT_STRUCTS else 1)
    path = compat.modifier_input_path(mod, ids["Amount"])
    assert obj.path_resolve(path) == pytest.approx(0.25)
    for frame, value in ((1, 0.0), (11, 1.0)):
        compat.set_modifier_input(mod, ids["Amount"], value)
        obj.keyframe_insert(path, frame=frame)
    bpy.context.scene.frame_set(6)
    assert 0.05 < compat.modifier_input(mod, ids["Amount"]) < 0.95
    assert [fc.data_path for fc in compat.fcurves(obj)] == [path]
    data, prop = compat.modifier_input_prop(mod, ids["Amount"])
    assert getattr(data, prop) if prop != f'["{ids["Amount"]}"]' else data[ids["Amount"]]
    with pytest.raises(KeyError):
        compat.modifier_input(mod, "Socket_99")


def test_modifier_attribute_toggle(clean_scene, compat):
    obj, mod, ids = _modifier_with_inputs(compat)
    compat.use_modifier_attribute(mod, ids["Amount"], "weights")
    if compat.MODIFIER_INPUT_STRUCTS:
        item = getattr(mod.properties.inputs, ids["Amount"])
        assert (item.type, item.attribute_name) == ("ATTRIBUTE", "weights")
    else:
        assert mod[ids["Amount"] + "_use_attribute"] and mod[ids["Amount"] + "_attribute_name"] == "weights"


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
