"""The Image Morph panel (KeyAnim tab of the compositor): add morphs and rigs, key the active morph.

The operators need explicit images and a rig, so the buttons open their dialogs; the panel shows
the active KeyAnim morph node's Warp and Dissolve (keyable: hover and press I) and the rig's export.
"""

from __future__ import annotations

import bpy
from bpy.types import Panel

from . import base as ui
from ..blender.morph import timing as morph_timing, nodes as nodes_morph
from ...operators import morph as ops


def active_morph_node(context: bpy.types.Context):
    """The compositor's active node if it is a KeyAnim morph group node, else None."""
    tree = getattr(context.space_data, "edit_tree", None)
    node = tree.nodes.active if tree is not None else None
    group = getattr(node, "node_tree", None)
    if group is None or nodes_morph.METHOD_PROPERTY not in group:
        return None
    return node


def restorable_node(context: bpy.types.Context):
    """The active KeyAnim morph node if a re-run backed up its Warp or Dissolve keys, else None."""
    node = active_morph_node(context)
    tree = getattr(context.space_data, "edit_tree", None)
    if node is None or not any(morph_timing.has_backup(tree, node, n) for n in morph_timing.INPUTS):
        return None
    return node


def draw_restore_timing(layout: bpy.types.UILayout, context: bpy.types.Context,
                        separated: bool = False) -> None:
    """The Restore Morph Timing button for the active morph node, while it has a backup (after a
    separator if `separated`, as in a menu)."""
    node = restorable_node(context)
    if node is not None:
        if separated:
            layout.separator()
        layout.operator("keyanim.restore_morph_timing", icon="LOOP_BACK").node = node.name


class KEYANIM_PT_morph(ui.NodePanel, Panel):
    """Image morphs: cross-dissolve, feature lines, mesh warp."""

    bl_label = "Image Morph"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return getattr(context.space_data, "tree_type", "") == "CompositorNodeTree"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        col = layout.column(align=True)
        col.operator_menu_enum("keyanim.add_image_morph", "method", text="Add Image Morph")
        col.operator_menu_enum("keyanim.add_morph_rig", "method", text="Add Morph Rig")
        col.operator("keyanim.export_morph_rig", text="Export Rig as JSON")
        node = active_morph_node(context)
        if node is None:
            layout.label(text="Select a KeyAnim morph node to key it")
            return
        box = layout.box()
        box.label(text=node.node_tree.name, icon="NODETREE")
        for name in ("Warp", "Dissolve", "a", "b", "p"):
            if name in node.inputs and not node.inputs[name].is_linked:
                box.prop(node.inputs[name], "default_value", text=name)
        draw_restore_timing(box, context)


def draw_node_add_menu(self, context: bpy.types.Context) -> None:
    """Compositor Add ▸ Transform: the three morph groups."""
    if getattr(context.space_data, "tree_type", "") != "CompositorNodeTree":
        return
    self.layout.separator()
    self.layout.operator_menu_enum(ops.KEYANIM_OT_add_image_morph.bl_idname, "method", text="KeyAnim Image Morph")

def draw_node_menu(self, context: bpy.types.Context) -> None:
    """Compositor Node menu and right-click menu: Restore Morph Timing for the active morph node
    while a re-run has backed up its keys."""
    draw_restore_timing(self.layout, context, separated=True)

def draw_mesh_add_menu(self, context: bpy.types.Context) -> None:
    """3D View Add ▸ Mesh: morph rigs."""
    self.layout.operator_menu_enum(ops.KEYANIM_OT_add_morph_rig.bl_idname, "method", text="KeyAnim Morph Rig")

def draw_export_menu(self, context: bpy.types.Context) -> None:
    """File ▸ Export: the morph JSON."""
    self.layout.operator(ops.KEYANIM_OT_export_morph_rig.bl_idname)


MENUS = (("NODE_MT_category_compositor_transform", draw_node_add_menu), ("NODE_MT_node", draw_node_menu),
         ("NODE_MT_context_menu", draw_node_menu), ("VIEW3D_MT_mesh_add", draw_mesh_add_menu),
         ("TOPBAR_MT_file_export", draw_export_menu))
"""Blender's menus and the entry each gets."""

register, unregister = ui.registrar((KEYANIM_PT_morph,), MENUS)
