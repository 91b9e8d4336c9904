"""Live Edit of a morph: while it is on, moving a rig's point redraws the preview image as the core's morph frame of
the moved rig (the compositor untouched during the drag), and ending it brings the compositor up to date, which
then renders that frame too. Its handlers exist only while it is on: none before, none after it ends, none once
a render or a save has ended it; headless (no window, no editing) the handler does nothing."""

from __future__ import annotations

import copy

import bpy
import numpy as np
import pytest

from .conftest import module
from .test_morph import (FRAMES, H, W, _leave_scene_as_found, add_morph, core, morph_files, nodes_or_maps,  # noqa: F401
                         render)

FRAME = 3
MOVE = (3.0, -2.0)  # px (x right, y down) the moved rig point goes
POINT = {"FEATURE": 2, "MESH": 5}
"""The rig vertex moved: line 2's target P; the 4x4 grid's interior point (1, 1)."""
PREVIEW_ERROR = 1e-6
"""The preview against the core's morph_frame at the frame's weights from sequence_weights: the same float32
computation written into a float image, the weights read from the node's float32 Dissolve input (measured
1.5e-7 on 5.0.1)."""


def live():
    return module("keyanim_addon.blender.morph.live")


@pytest.fixture(autouse=True)
def _live_off():
    """No test leaves Live Edit on for the next."""
    yield
    live().stop(sync=False)


def _rig_and_morph(tmp_path, warp_mode: str, method: str = "FEATURE"):
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene, create=False)
    if tree is not None:  # 4.x keeps the scene's tree between tests: an earlier test's morph would follow this rig
        tree.nodes.clear()
    assert bpy.ops.keyanim.add_morph_rig(method=method, source_image=str(tmp_path / "source.exr"),
                                         target_image=str(tmp_path / "target.exr"),
                                         spec_path=str(tmp_path / f"{method}.json"), name="Live Rig") == {"FINISHED"}
    rig = bpy.data.objects["Live Rig"]
    assert add_morph(tmp_path, method, warp_mode=warp_mode, spec_path="", rig=rig.name) == {"FINISHED"}
    (node, linked), = live().linked(bpy.context.scene)
    assert linked == rig
    return rig, node


def _move_point(rig, method: str = "FEATURE") -> None:
    """One rig point moved in the Target shape key as a drag in the 3D View would (one unit: image height)."""
    point = rig.data.shape_keys.key_blocks["Target"].data[POINT[method]]
    point.co.x += MOVE[0] / H
    point.co.y -= MOVE[1] / H
    rig.data.update()


def _moved_spec(specs: dict, method: str) -> dict:
    moved = copy.deepcopy(specs[method])
    if method == "FEATURE":
        moved["target_lines"][1][0] += MOVE[0]
        moved["target_lines"][1][1] += MOVE[1]
    else:
        moved["target_mesh"][1][1][0] += MOVE[0]
        moved["target_mesh"][1][1][1] += MOVE[1]
    return moved


def _preview_pixels() -> np.ndarray:
    return module("keyanim_addon.blender.morph.nodes").image_pixels(bpy.data.images[live().PREVIEW_IMAGE])


def _core_frame(s, t, spec_data: dict, in_nodes: bool = False) -> np.ndarray:
    spec = core().parse_spec(dict(spec_data, tolerance=0.0) if in_nodes else spec_data)
    _, warps, dissolves = core().sequence_weights(spec, FRAMES)
    return core().morph_frame(s, t, spec, float(warps[FRAME - 1]), float(dissolves[FRAME - 1]))


@pytest.mark.parametrize("method, warp_mode", [("FEATURE", "AUTO"), ("FEATURE", "NODES"), ("FEATURE", "BAKED"),
                                               ("MESH", "AUTO"), ("MESH", "BAKED")])
def test_a_drag_redraws_the_preview_as_the_cores_frame_and_the_end_updates_the_compositor(morph_files, method,
                                                                                         warp_mode):
    """Auto (Baked Warps), the field in nodes (5.0, 5.2), the baked maps."""
    tmp_path, s, t, specs = morph_files
    warp_mode = nodes_or_maps(warp_mode)
    rig, node = _rig_and_morph(tmp_path, warp_mode, method)
    scene = bpy.context.scene
    scene.frame_set(FRAME)
    tree = node.id_data
    before_tree = {n.name: [tuple(i.default_value) if hasattr(i.default_value, "__len__") else i.default_value
                            for i in n.inputs if hasattr(i, "default_value")] for n in tree.nodes}
    image = live().start(scene, node)
    assert image.name.startswith(".") and image.is_float and tuple(image.size) == (W, H)
    err0 = np.abs(_preview_pixels() - _core_frame(s, t, specs[method])).max()
    assert err0 <= PREVIEW_ERROR, err0
    assert not live().refresh(), "nothing moved: nothing to compute"
    _move_point(rig, method)
    assert live().refresh()
    assert not live().refresh(), "computed once per change"
    want = _core_frame(s, t, _moved_spec(specs, method))
    err = np.abs(_preview_pixels() - want).max()
    assert err <= PREVIEW_ERROR, err
    assert np.abs(want - _core_frame(s, t, specs[method])).max() > 1e-3, "the move must change the frame"
    assert bpy.data.images[live().PREVIEW_IMAGE] == image, "one image, reused"
    after_tree = {n.name: [tuple(i.default_value) if hasattr(i.default_value, "__len__") else i.default_value
                           for i in n.inputs if hasattr(i, "default_value")] for n in tree.nodes}
    assert after_tree == before_tree, "the compositor is not touched during the drag"
    assert live().stop() == [node.name], "the end of Live Edit writes the rig into the compositor"
    assert live().PREVIEW_IMAGE not in bpy.data.images
    in_nodes = node.node_tree.get(module("keyanim_addon.blender.morph.field").LINES_PROPERTY) is not None
    got = render(scene, FRAME, str(tmp_path / f"live_{method}_{warp_mode}.exr"))
    err = np.abs(got - _core_frame(s, t, _moved_spec(specs, method), in_nodes))[..., :3].max()
    assert err <= 1 / 255, err  # as test_morph's compositor-equals-core bound (measured there <= 1.5e-7)


def test_handlers_exist_only_while_live_edit_is_on(morph_files):
    tmp_path, *_ = morph_files
    rig, node = _rig_and_morph(tmp_path, "BAKED")
    assert live().handlers() == []
    live().start(bpy.context.scene, node)
    assert live().handlers() == ["depsgraph_update_post", "render_init", "save_pre", "timer"]
    assert live().running()
    live().stop()
    assert live().handlers() == [] and not live().running()


def test_headless_the_handler_does_nothing(morph_files):
    """Without a window there is no editing: the handler leaves the preview alone (refresh() or the end does it)."""
    tmp_path, s, t, specs = morph_files
    rig, node = _rig_and_morph(tmp_path, "BAKED")
    bpy.context.scene.frame_set(FRAME)
    live().start(bpy.context.scene, node)
    assert not live().editing()
    before = _preview_pixels()
    _move_point(rig)
    live()._on_depsgraph(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    assert np.array_equal(_preview_pixels(), before)
    assert live().refresh()


def test_a_render_ends_live_edit_and_renders_the_moved_rig(morph_files):
    tmp_path, s, t, specs = morph_files
    rig, node = _rig_and_morph(tmp_path, "BAKED")
    scene = bpy.context.scene
    scene.frame_set(FRAME)
    live().start(scene, node)
    _move_point(rig)
    assert live().refresh()
    got = render(scene, FRAME, str(tmp_path / "live_render.exr"))
    assert live().handlers() == [], "render_init ended Live Edit"
    assert live().PREVIEW_IMAGE not in bpy.data.images
    err = np.abs(got - _core_frame(s, t, _moved_spec(specs, "FEATURE")))[..., :3].max()
    assert err <= 1 / 255, err


def test_a_save_ends_live_edit_and_the_file_has_no_preview(morph_files):
    tmp_path, *_ = morph_files
    rig, node = _rig_and_morph(tmp_path, "BAKED")
    live().start(bpy.context.scene, node)
    path = str(tmp_path / "saved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    assert live().handlers() == []
    with bpy.data.libraries.load(path) as (data_from, _):
        images = list(data_from.images)
    assert live().PREVIEW_IMAGE not in images, images


def test_the_operator_turns_it_on_and_off(morph_files, keyanim):
    tmp_path, *_ = morph_files
    rig, node = _rig_and_morph(tmp_path, "BAKED")
    image = keyanim.morph_live_edit(node=node.name)
    assert image is not None and image.name == live().PREVIEW_IMAGE and live().running()
    assert keyanim.morph_live_edit(stop=True) is None
    assert live().handlers() == []
    with bpy.context.temp_override(active_object=rig, object=rig):
        keyanim.morph_live_edit()  # no node named: the active rig's morph
    assert live().live_node() == node


def test_edit_mode_moves_are_read_before_edit_mode_ends(morph_files):
    tmp_path, *_ = morph_files
    rig, node = _rig_and_morph(tmp_path, "BAKED")
    rig_module = module("keyanim_addon.blender.morph.rig")
    before = rig_module.spec_json(rig)["target_lines"][1]
    with bpy.context.temp_override(active_object=rig, object=rig, selected_objects=[rig]):
        rig.active_shape_key_index = list(rig.data.shape_keys.key_blocks).index(
            rig.data.shape_keys.key_blocks["Target"])
        bpy.ops.object.mode_set(mode="EDIT")
        try:
            import bmesh

            edit = bmesh.from_edit_mesh(rig.data)
            edit.verts.ensure_lookup_table()
            edit.verts[2].co.x += MOVE[0] / H
            bmesh.update_edit_mesh(rig.data)
            during = rig_module.spec_json(rig)["target_lines"][1]
            source_during = rig_module.spec_json(rig)["source_lines"]
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")
    assert during[0] == pytest.approx(before[0] + MOVE[0], abs=1e-4) and during[1:] == pytest.approx(before[1:])
    assert np.allclose(source_during, rig_module.spec_json(rig)["source_lines"], atol=1e-4)


def test_a_morph_from_a_spec_file_follows_no_rig(morph_files, keyanim):
    tmp_path, *_ = morph_files
    assert add_morph(tmp_path, "FEATURE") == {"FINISHED"}
    assert live().linked(bpy.context.scene) == []
    with pytest.raises(RuntimeError, match="no morph made from a rig"):
        keyanim.morph_live_edit()
    assert live().handlers() == []
