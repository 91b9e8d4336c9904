"""The Path panel (KeyAnim tab of the 3D View): interpolate and retime a keyed path, see its speed over time.

The speed picture is a Float Curve widget (a node in the hidden ".KeyAnim Path Speed" group) holding the
object's speed normalized to its peak; a flat line at the top means constant speed. Blender's native
motion path shows the spatial path.
"""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty, FloatProperty
from bpy.types import Panel, PropertyGroup

from . import props, base as ui
from ...operators import path as op_path


class KeyAnimPathSettings(PropertyGroup):
    """What the Path panel passes to its operators."""

    mode: EnumProperty(name="Mode", items=op_path.MODE_ITEMS, default="CATMULL_ROM")
    tension: FloatProperty(name="Tension", default=0.0, soft_min=-1.0, soft_max=1.0)
    parametrization: EnumProperty(name="Parametrization", items=op_path.PARAM_ITEMS, default="CENTRIPETAL")
    speed: EnumProperty(name="Speed", items=op_path.SPEED_ITEMS, default="CONSTANT")
    ease_in_frames: FloatProperty(name="Ease In", default=10.0, min=0.0)
    ease_out_frames: FloatProperty(name="Ease Out", default=10.0, min=0.0)
    kinegraph: EnumProperty(name="Kinegraph", items=op_path.KINEGRAPH_ITEMS, default="EASE_IN_OUT")
    shape: EnumProperty(name="Ease Shape", items=op_path.SHAPE_ITEMS, default="SINE")
    method: EnumProperty(name="Method", items=op_path.METHOD_ITEMS, default="GAUSS")
    speed_tolerance: FloatProperty(name="Speed Tolerance", default=0.005, min=1e-5, max=0.5, precision=4)


class KEYANIM_PT_path(ui.View3DPanel, Panel):
    """Interpolation modes, arc-length retiming and the speed picture for the active object's location."""

    bl_label = "Path"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return hasattr(context.scene, "keyanim")

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.keyanim.path
        obj = context.active_object
        if obj is None:
            layout.label(text="Select an object with", icon="INFO")
            layout.label(text="location keys", icon="BLANK1")
            return

        box = layout.box()
        box.prop(settings, "mode")
        if settings.mode == "HERMITE":
            box.prop(settings, "tension")
        if settings.mode == "CATMULL_ROM":
            box.prop(settings, "parametrization", text="Spacing")
        op = box.operator(op_path.KEYANIM_OT_interpolate_path.bl_idname)
        op.object, op.mode, op.tension, op.parametrization = obj.name, settings.mode, settings.tension, settings.parametrization

        box = layout.box()
        box.prop(settings, "speed")
        if settings.speed == "EASE":
            row = box.row(align=True)
            row.prop(settings, "ease_in_frames", text="In")
            row.prop(settings, "ease_out_frames", text="Out")
        if settings.speed == "KINEGRAPH":
            row = box.row(align=True)
            row.prop(settings, "kinegraph", text="")
            row.prop(settings, "shape", text="")
        box.prop(settings, "method")
        box.prop(settings, "speed_tolerance", text="Tolerance")
        op = box.operator("keyanim.retime_by_arclength")
        op.object, op.speed, op.method = obj.name, settings.speed, settings.method
        op.ease_in_frames, op.ease_out_frames = settings.ease_in_frames, settings.ease_out_frames
        op.kinegraph, op.shape = settings.kinegraph, settings.shape
        op.speed_tolerance = settings.speed_tolerance
        if any(c.type == "FOLLOW_PATH" and not c.use_fixed_location for c in obj.constraints):
            curve_op = box.operator("keyanim.retime_by_arclength", text="Retime on Curve (All Riders)")
            for name in ("object", "speed", "method", "ease_in_frames", "ease_out_frames", "kinegraph", "shape",
                         "speed_tolerance"):
                setattr(curve_op, name, getattr(op, name))
            curve_op.follow_target = "CURVE"
        layout.operator("keyanim.path_restore").object = obj.name

        box = layout.box()
        row = box.row(align=True)
        row.label(text="Speed over time")
        row.operator("keyanim.path_speed_graph", text="", icon="FILE_REFRESH").object = obj.name
        group = bpy.data.node_groups.get(".KeyAnim Path Speed")
        node = group.nodes.get(obj.name) if group is not None else None
        if node is not None:
            box.template_curve_mapping(node, "mapping")
            info = obj.get("keyanim_speed")
            if info is not None:
                box.label(text=f"peak {info['peak']:.4g}/frame, spread {info['spread']:.2%}")

        box = layout.box()
        box.label(text="Motion path (native)")
        viz = obj.animation_visualization.motion_path
        row = box.row(align=True)
        row.operator("object.paths_calculate", text="Calculate" if not viz.has_motion_paths else "Recalculate")
        if viz.has_motion_paths:
            row.operator("object.paths_clear", text="", icon="X")


def draw_animation_menu(self, context: bpy.types.Context) -> None:
    """Object > Animation: the path tools."""
    layout = self.layout
    layout.separator()
    layout.operator_menu_enum(op_path.KEYANIM_OT_interpolate_path.bl_idname, "mode", text="KeyAnim Interpolate Path")
    layout.operator_menu_enum(op_path.KEYANIM_OT_retime_by_arclength.bl_idname, "speed", text="KeyAnim Retime by Arc Length")
    layout.operator(op_path.KEYANIM_OT_path_restore.bl_idname, text="KeyAnim Restore Path Keys")


_register_panel, _unregister_panel = ui.registrar((KEYANIM_PT_path,), (("VIEW3D_MT_object_animation", draw_animation_menu),))


def register() -> None:
    bpy.utils.register_class(KeyAnimPathSettings)
    props.attach("path", KeyAnimPathSettings)
    _register_panel()


def unregister() -> None:
    _unregister_panel()
    props.detach("path")
    bpy.utils.unregister_class(KeyAnimPathSettings)
