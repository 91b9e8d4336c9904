"""The KeyAnim tab in the sidebars of the 3D View, Graph Editor, Dope Sheet and node editors.

Each editor gets one root panel `KEYANIM_PT_<editor>`; features add their panels to the same tab
(mixin `SidebarPanel`), or as sub-panels of a root panel (mixins `View3DPanel`, `NodePanel`).
"""

from __future__ import annotations

import bpy
from bpy.types import Panel

CATEGORY = "KeyAnim"


def _draw_root(panel: Panel, context: bpy.types.Context) -> None:
    """What every root panel shows: which KeyAnim tools live in this editor."""
    layout = panel.layout
    col = layout.column(align=True)
    for line in panel.keyanim_hint.split("\n"):
        col.label(text=line)
    report = context.scene.keyanim.last_report if hasattr(context.scene, "keyanim") else ""
    if report:
        layout.label(text=report, icon="INFO")


class SidebarPanel:
    """Mixin of a panel in the KeyAnim tab of an editor's sidebar (the class sets bl_space_type and bl_label)."""

    bl_region_type = "UI"
    bl_category = CATEGORY


class _RootPanel(SidebarPanel):
    bl_label = "KeyAnim"
    keyanim_hint = ""

    def draw(self, context: bpy.types.Context) -> None:
        _draw_root(self, context)


class KEYANIM_PT_view3d(_RootPanel, Panel):
    bl_space_type = "VIEW_3D"
    keyanim_hint = "Paths, rotations and deformers\nfor the active object"


class KEYANIM_PT_graph(_RootPanel, Panel):
    bl_space_type = "GRAPH_EDITOR"
    keyanim_hint = "Kinegraphs for the selected keys\n(also in Key > KeyAnim)"


class KEYANIM_PT_dopesheet(_RootPanel, Panel):
    bl_space_type = "DOPESHEET_EDITOR"
    keyanim_hint = "Kinegraphs for the selected keys"


class KEYANIM_PT_node(_RootPanel, Panel):
    bl_space_type = "NODE_EDITOR"
    keyanim_hint = "Image morphs (compositor)\nand deformers (geometry nodes)"


ROOT_PANELS = {
    "VIEW_3D": KEYANIM_PT_view3d.__name__,
    "GRAPH_EDITOR": KEYANIM_PT_graph.__name__,
    "DOPESHEET_EDITOR": KEYANIM_PT_dopesheet.__name__,
    "NODE_EDITOR": KEYANIM_PT_node.__name__,
}


class View3DPanel(SidebarPanel):
    """Mixin of a sub-panel of the 3D View's KeyAnim panel."""

    bl_space_type = "VIEW_3D"
    bl_parent_id = ROOT_PANELS["VIEW_3D"]


class NodePanel(SidebarPanel):
    """Mixin of a sub-panel of the node editors' KeyAnim panel."""

    bl_space_type = "NODE_EDITOR"
    bl_parent_id = ROOT_PANELS["NODE_EDITOR"]


register, unregister = bpy.utils.register_classes_factory(
    (KEYANIM_PT_view3d, KEYANIM_PT_graph, KEYANIM_PT_dopesheet, KEYANIM_PT_node)
)
