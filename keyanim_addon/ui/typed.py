"""The Colour panel (KeyAnim tab of the 3D View): the keyed colours of the active object (its own colour, its
light's, its active material's and node tree's) and of the scene's world, each with buttons to re-key it in a
colour model and to restore its keys."""

from __future__ import annotations

import bpy

from . import base as ui
from ..blender import compat
from ..blender import typed as btyped
from ...operators import typed as ops


def _owners(context: bpy.types.Context) -> list[tuple[str, str, bpy.types.ID]]:
    """(name the operators take, data path prefix, ID holding the F-curves) of everything the panel looks at."""
    found = []
    obj = context.active_object
    if obj is not None:
        found.append((obj.name, "", obj))
        if obj.type == "LIGHT" and obj.data is not None:
            found.append((obj.data.name, "", obj.data))
        mat = obj.active_material
        if mat is not None:
            found.append((mat.name, "", mat))
            if mat.node_tree is not None:
                found.append((mat.name, "node_tree.", mat.node_tree))
    world = context.scene.world
    if world is not None:
        found.append((world.name, "", world))
        if world.node_tree is not None:
            found.append((world.name, "node_tree.", world.node_tree))
    return found


def keyed_colours(context: bpy.types.Context) -> list[tuple[str, str]]:
    """(ID name, data path) of every keyed colour property the panel offers."""
    out = []
    for name, prefix, id_data in _owners(context):
        paths = sorted({fc.data_path for fc in compat.fcurves(id_data) if fc.array_index < 3})
        for path in paths:
            try:
                prop = btyped.rna_property(id_data, path)
            except ValueError:
                continue
            if prop.type == "FLOAT" and prop.subtype == "COLOR" and prop.array_length in (3, 4):
                out.append((name, prefix + path))
    return out


class KEYANIM_PT_colour(ui.View3DPanel, bpy.types.Panel):
    """Keyed colours interpolated in a colour model for the active object, its material and light, the world"""

    bl_label = "Colour"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        found = keyed_colours(context)
        if not found:
            layout.label(text="No keyed colours on the active object,", icon="INFO")
            layout.label(text="its material or light, or the world")
            return
        for name, path in found:
            box = layout.box()
            box.label(text=f"{name}: {path}", icon="COLOR")
            row = box.row(align=True)
            for space, text in (("OKLAB", "Oklab"), ("OKLCH", "OkLCh"), ("HSV", "HSV")):
                op = row.operator(ops.KEYANIM_OT_interpolate_colour.bl_idname, text=text)
                op.object, op.data_path, op.space = name, path, space
            op = row.operator(ops.KEYANIM_OT_restore_colour.bl_idname, text="", icon="LOOP_BACK")
            op.object, op.data_path = name, path


register, unregister = ui.registrar((KEYANIM_PT_colour,))
