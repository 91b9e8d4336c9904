"""The compositor tree an image morph builds, as a user meets it: a clean console on every version, nodes that
do not cover each other, distinct short labels, a second morph beside the first, the panel on the newest."""
from __future__ import annotations

import ctypes
from types import SimpleNamespace

import bpy
import pytest

from .conftest import module
from .layout_stub import Layout
from .test_morph import _leave_scene_as_found, add_morph, morph_files, nodes  # noqa: F401 (fixtures)


def _flush_c_stdio() -> None:
    """Blender prints its node errors with C stdio: flush it so that the fd capture sees them now."""
    ctypes.CDLL(None).fflush(None)


def test_a_morph_build_prints_no_node_type_errors(morph_files, capfd):
    """Blender 4.3 printed "Cannot add node of type ShaderNodeMath ... Not a shader or geometry node tree" dozens
    of times per build (the 5.x node type was tried first); every method and border now builds silently."""
    tmp_path, *_ = morph_files
    if bpy.app.binary_path and bpy.app.version < (5, 0):
        # the capture does see Blender's message (not the wheel's; 5.x puts it in the exception only)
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


IMAGE_ROOM = 300.0
"""An upper bound of an Image node's height with a sequence's fields (picker, frames, start, offset, cyclic,
auto refresh: about 10 rows of 20-26 units at UI scale 1; headless Blender draws nothing, so no size is known)."""


def _room(node: bpy.types.Node) -> tuple[float, float, float, float]:
    """The rectangle (left, top, right, bottom) a node takes in the editor, estimated from its rows when headless."""
    x, y = node.location
    if node.bl_idname == "CompositorNodeImage":
        height = IMAGE_ROOM
    else:
        rows = len([s for s in node.inputs if s.enabled and not s.hide]) + len([s for s in node.outputs if s.enabled])
        height = 40.0 + 22.0 * rows
    return x, y, x + node.width, y - height


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[3] < b[1] and b[3] < a[1]


def test_a_second_morph_goes_below_the_first_and_the_panel_follows_it(morph_files):
    """A second Add Image Morph used to put its nodes exactly on the first morph's and leave the old node active
    (the sidebar keyed it); the scene's end frame changed without a word. Now: no two nodes overlap, the new group
    node is active and the panel shows it, both feed nothing but their own outputs, the range change is reported."""
    tmp_path, *_ = morph_files
    scene = bpy.context.scene
    tree = module("keyanim_addon.blender.compat").compositor_tree(scene, create=False)
    if tree is not None:  # 4.x keeps the scene's tree between tests: an earlier file's morph would be a third
        tree.nodes.clear()
    scene.frame_start, scene.frame_end = 1, 25
    assert add_morph(tmp_path, "DISSOLVE") == {"FINISHED"}
    assert "scene frames 1-25 → 1-5" in scene.keyanim.last_report
    assert add_morph(tmp_path, "MESH", warp_mode="BAKED") == {"FINISHED"}
    assert "scene frames" not in scene.keyanim.last_report          # the same range: nothing to say
    tree = module("keyanim_addon.blender.compat").compositor_tree(scene)
    first, second = tree.nodes["KeyAnim Cross Dissolve"], tree.nodes["KeyAnim Mesh Morph"]
    assert tree.nodes.active == second and second.select and not first.select
    rooms = {n.name: _room(n) for n in tree.nodes}
    clashes = [(a, b) for i, a in enumerate(rooms) for b in list(rooms)[i + 1:] if _overlap(rooms[a], rooms[b])]
    assert not clashes, clashes
    assert len(rooms) >= 9          # 2 group nodes, 2 + 4 image nodes, the output, the viewer
    # the output and the Viewer show the newest morph
    viewer = next(n for n in tree.nodes if n.bl_idname == "CompositorNodeViewer")
    fed = {link.to_node.name: link.from_node for link in tree.links if link.from_node in (first, second)}
    assert fed[viewer.name] == second and list(fed.values()).count(second) == 2 and first.name not in fed.values()
    # the panel follows the newest morph without the user clicking it
    panel = module("keyanim_addon.ui.morph").KEYANIM_PT_morph
    layout = Layout()
    panel.draw(SimpleNamespace(layout=layout),
               SimpleNamespace(space_data=SimpleNamespace(edit_tree=tree, tree_type="CompositorNodeTree")))
    assert "KeyAnim Mesh Morph" in layout.labels()


@pytest.mark.parametrize("warp_mode, least", [("BAKED", 3), ("AUTO", 2)])
def test_node_titles_are_short_and_distinct(morph_files, warp_mode, least):
    """Every node was titled "KeyAnim Featur…" at the default width: each morph's nodes now have distinct
    labels that fit their width (about 7 units a character at UI scale 1, 30 units kept for the collapse arrow).
    Baked maps: images, maps and the group; Baked Warps (Auto): the one sequence's Image node and the group."""
    tmp_path, *_ = morph_files
    for method in ("MESH", "FEATURE"):
        assert add_morph(tmp_path, method, warp_mode=warp_mode) == {"FINISHED"}
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene)
    for name in ("KeyAnim Mesh Morph", "KeyAnim Feature Morph"):
        own = [n for n in tree.nodes if n.name.startswith(name)]
        labels = [n.label for n in own]
        assert len(own) >= least and all(labels) and len(set(labels)) == len(labels), labels
        for node in own:
            assert 7.0 * len(node.label) + 30.0 <= node.width, (node.label, node.width)


def _in_closed_panel(item) -> bool:
    """Whether a group interface item sits in a panel that starts closed (at any depth)."""
    parent = item.parent
    while parent is not None and parent.name:
        if parent.default_closed:
            return True
        parent = parent.parent
    return False


def test_a_feature_morph_node_shows_its_settings_and_keeps_its_lines_in_a_closed_panel(morph_files):
    """On 5.x the node-computed feature group put the four vector inputs of every line pair straight on the group
    node (the demo's 7 pairs: 28 inputs, 112 rows), so in Blender 5.2.2's window the node ran off the view of the
    morph and its Image output hid under the sidebar. Its line inputs are now in a Lines panel that starts closed:
    on every version the node shows at most 9 inputs (4.x's map group 7, 5.x's field group 9), and on 5.x every
    line input is in the closed panel and still set from the spec (line 1's ends read back from the node)."""
    tmp_path, *_ = morph_files
    in_nodes = module("keyanim_addon.blender.morph.field").available()
    assert add_morph(tmp_path, "FEATURE", warp_mode="NODES" if in_nodes else "BAKED") == {"FINISHED"}
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene)
    node = tree.nodes["KeyAnim Feature Morph"]
    items = [i for i in node.node_tree.interface.items_tree if i.item_type == "SOCKET" and i.in_out == "INPUT"]
    shown = [i.name for i in items if not _in_closed_panel(i)]
    assert 3 <= len(shown) <= 9, shown
    lines = [i for i in items if i.name.startswith("Line ")]
    assert all(_in_closed_panel(i) for i in lines), [i.name for i in lines if not _in_closed_panel(i)]
    if in_nodes:
        assert len(lines) % 4 == 0 and lines
        ends = [tuple(node.inputs[f"Line 1 Source {e}"].default_value) for e in "PQ"]
        assert ends[0] != ends[1] and all(any(v != 0.0 for v in end) for end in ends), ends


def _dialog(**props) -> Layout:
    """The Add Image Morph dialog drawn for these operator properties (the rest at their defaults)."""
    cls = bpy.types.KEYANIM_OT_add_image_morph
    rna = bpy.ops.keyanim.add_image_morph.get_rna_type()
    values = {p.identifier: p.default for p in rna.properties if p.identifier != "rna_type" and hasattr(p, "default")}
    op = SimpleNamespace(**{**values, **props}, layout=Layout(), bl_rna=rna)
    op.draw_images = lambda: cls.draw_images(op)
    op.bakes_maps = lambda: cls.bakes_maps(op)
    cls.draw(op, bpy.context)
    return op.layout


def test_cross_dissolve_dialog_draws_only_what_applies_and_flags_missing_images(morph_files):
    """The Cross Dissolve dialog showed Map Folder and Border ("From Rig") though neither applies, and OK without
    images only failed afterwards: now it shows what a dissolve uses, and flags the missing images in red."""
    tmp_path, *_ = morph_files
    empty = _dialog(method="DISSOLVE")
    drawn = empty.names("prop", "prop_search")
    assert {"map_directory", "border", "rig", "spec_path", "warp_kind", "warp_mode"}.isdisjoint(drawn)
    assert {"source_image", "target_image", "dissolve_kind", "frames", "frame_start"} <= set(drawn)
    flagged = [item for item in empty.of("label") if item.text == "Pick a Source and a Target image"]
    assert len(flagged) == 1 and flagged[0].alert
    picked = _dialog(method="DISSOLVE", source_image="a", target_image="b")
    assert "Pick a Source and a Target image" not in picked.labels()
    mesh = _dialog(method="MESH").names("prop", "prop_search")
    assert {"map_directory", "border", "rig"} <= set(mesh)
    assert "map_directory" in _dialog(method="FEATURE", warp_mode="BAKED").names("prop")
    assert "map_directory" not in _dialog(method="FEATURE", warp_mode="NODES").names("prop")
    with pytest.raises(RuntimeError, match="no source image given"):
        bpy.ops.keyanim.add_image_morph(method="DISSOLVE", frames=5)


def test_inside_every_morph_group_no_node_covers_another_and_titles_are_short(morph_files):
    """The groups KeyAnim generates (map-reading, with 4.x's bilinear taps where it builds them, the dissolve,
    Baked Warps' mix and 5.x's node-computed field) are laid out in columns by link depth: no two node boxes
    overlap (sizes as drawn, or estimated from their rows headless) and every node's title fits 24 characters."""
    tmp_path, *_ = morph_files
    for method in ("MESH", "FEATURE", "DISSOLVE"):
        assert add_morph(tmp_path, method, warp_mode="BAKED") == {"FINISHED"}
    layout = module("keyanim_addon.blender.morph.layout")
    field = module("keyanim_addon.blender.morph.field")
    groups = [g for g in bpy.data.node_groups if g.name.startswith("KeyAnim ")]
    if field.buildable():
        groups.append(field.build_group(2))
    groups.append(module("keyanim_addon.blender.morph.warps").build_group())     # Baked Warps' mix
    assert {g.get("keyanim_morph_method") for g in groups} >= {"MESH", "FEATURE", "DISSOLVE"}
    for group in groups:
        assert len(group.nodes) >= 3
        assert layout.overlaps(group) == [], group.name
        for node in group.nodes:
            title = node.label or node.bl_label
            assert len(title) <= 24, (group.name, title)
    for group in [g for g in groups if g.users == 0]:
        bpy.data.node_groups.remove(group)
