"""Graph Editor sidebar panel for kinegraphs: settings with a live preview picture, presets, the sketch
curve widget, and the KeyAnim kinegraph stack of the active F-curve (edits regenerate its keys)."""

from __future__ import annotations

from typing import Any

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty
from bpy.types import Operator, Panel, PropertyGroup, UIList

from . import props, base as ui
from ..blender import compat
from ..blender import kinegraph as kstack
from ..blender.kinegraph import SKETCH_GROUP, SKETCH_SAMPLES, ensure_sketch_node, sketch_samples
from ..core.kinegraph import graphs as kinegraph
from ...operators import kinegraph as ops
from ...operators.kinegraph import draw_kind_fields

PREVIEW_IMAGE = ".KeyAnim Kinegraph Preview"
"""The preview picture (the leading dot keeps it out of the user's image pickers)."""
LEGACY_PREVIEW_IMAGE = "KeyAnim Kinegraph Preview"
"""Its name in files saved before it was hidden (renamed on the next redraw)."""
PREVIEW_SIZE = (128, 80)
PREVIEW_RANGE = (-0.25, 1.25)

PRESETS = {
    "SLOW_IN_OUT": ("Slow In/Out", dict(kind="EASE_IN_OUT", shape="SINE")),
    "SMOOTH": ("Smooth Cubic", dict(kind="EASE_IN_OUT", shape="CUBIC")),
    "CRUISE": ("Accelerate, Cruise, Brake", dict(kind="EASE_IN_OUT", shape="DURATION", ease_in_frames=6.0,
                                                  ease_out_frames=6.0)),
    "ANTICIPATE": ("Anticipate", dict(kind="SPLINE", slopes="EXPLICIT", slope_start=-1.0, slope_end=0.0)),
    "OVERSHOOT": ("Overshoot", dict(kind="SPLINE", slopes="EXPLICIT", slope_start=0.0, slope_end=-1.0)),
    "CARDINAL": ("Through Neighbours", dict(kind="SPLINE", slopes="AUTO", tension=0.0)),
    "SNAP": ("Snap Halfway", dict(kind="JUMP", jump_at=0.5)),
    "HOLD": ("Hold", dict(kind="HOLD")),
}


def _settings_changed(settings: "KeyAnimKinegraphSettings", context: bpy.types.Context) -> None:
    """Keep the preview picture in step with the settings."""
    if settings.kind == "SKETCHED":
        ensure_sketch_node()
    update_preview(settings, context.scene)


class KeyAnimKinegraphSettings(PropertyGroup):
    """The kinegraph the panel applies next (Scene.keyanim.kinegraph)."""

    kind: EnumProperty(name="Kind", items=kstack.KIND_ITEMS, default="EASE_IN_OUT", update=_settings_changed)
    shape: EnumProperty(name="Shape", items=kstack.SHAPE_ITEMS, default="QUADRATIC", update=_settings_changed)
    slopes: EnumProperty(name="Slopes", items=kstack.SLOPE_ITEMS, default="EXPLICIT", update=_settings_changed)
    slope_start: FloatProperty(name="Start Slope", default=0.0, update=_settings_changed)
    slope_end: FloatProperty(name="End Slope", default=0.0, update=_settings_changed)
    tension: FloatProperty(name="Tension", default=0.0, soft_min=-1.0, soft_max=1.0, update=_settings_changed)
    ease_in_frames: FloatProperty(name="Ease In Frames", default=6.0, soft_min=0.0, update=_settings_changed)
    ease_out_frames: FloatProperty(name="Ease Out Frames", default=6.0, soft_min=0.0, update=_settings_changed)
    preview_frames: FloatProperty(name="Preview Frames", description="Segment length the preview assumes",
                                  default=24.0, min=1.0, update=_settings_changed)
    jump_at: FloatProperty(name="Jump At", default=0.5, soft_min=0.0, soft_max=1.0, update=_settings_changed)
    tolerance: FloatProperty(name="Tolerance", default=kinegraph.DEFAULT_TOL, min=1e-7, max=0.1, precision=6)


OP_FIELDS = ("kind", "shape", "slopes", "slope_start", "slope_end", "tension", "ease_in_frames", "ease_out_frames",
             "jump_at", "tolerance")


def preview_alpha(settings: Any, scene: bpy.types.Scene, T: np.ndarray) -> np.ndarray:
    """α of the panel's kinegraph at T (AUTO slopes are previewed as their flat-neighbour case m = n = 1-tension)."""
    sketch = sketch_samples(scene) if settings.kind == "SKETCHED" else []
    samples = (np.array([s[0] for s in sketch]), np.array([s[1] for s in sketch])) if sketch else None
    m, n = settings.slope_start, settings.slope_end
    if settings.kind == "SPLINE" and settings.slopes == "AUTO":
        m = n = 1.0 - settings.tension
    return kinegraph.alpha(settings.kind, T, shape=settings.shape, m=m, n=n, jump_at=settings.jump_at,
                           samples=samples, ease_in_frames=settings.ease_in_frames,
                           ease_out_frames=settings.ease_out_frames, length=settings.preview_frames)


def preview_pixels(alpha: np.ndarray, height: int) -> np.ndarray:
    """RGBA picture (height, width, 4) of the curve α over columns, with the 0 and 1 levels marked."""
    width = len(alpha)
    lo, hi = PREVIEW_RANGE
    rows = np.clip(np.round((alpha - lo) / (hi - lo) * (height - 1)), 0, height - 1).astype(int)
    img = np.zeros((height, width, 4), dtype=np.float32)
    img[..., 3] = 1.0
    img[..., :3] = 0.12
    for level in (0.0, 1.0):
        img[int(round((level - lo) / (hi - lo) * (height - 1))), :, :3] = 0.35
    prev = np.concatenate([[rows[0]], rows[:-1]])
    top, bottom = np.maximum(rows, prev), np.minimum(rows, prev)
    yy = np.arange(height)[:, None]
    on = (yy >= bottom[None, :]) & (yy <= top[None, :])
    img[on] = (1.0, 0.62, 0.15, 1.0)
    return img


def preview_image() -> "bpy.types.Image | None":
    """The preview picture (under its old name in files saved before it was hidden), or None."""
    return bpy.data.images.get(PREVIEW_IMAGE) or bpy.data.images.get(LEGACY_PREVIEW_IMAGE)


def draw_missing_preview() -> None:
    """Timer callback: draw the preview of the current scene's settings (a panel cannot add images while it
    draws, so its first draw schedules this); runs once."""
    scene = getattr(bpy.context, "scene", None)
    if scene is not None and hasattr(scene, "keyanim"):
        update_preview(scene.keyanim.kinegraph, scene)


def update_preview(settings: Any, scene: bpy.types.Scene) -> bpy.types.Image | None:
    """Redraw the preview image from the core's α (None and no change if the settings are invalid)."""
    width, height = PREVIEW_SIZE
    try:
        alpha = preview_alpha(settings, scene, np.linspace(0.0, 1.0, width))
    except ValueError:
        return None
    image = preview_image()
    if image is not None and image.name != PREVIEW_IMAGE:
        image.name = PREVIEW_IMAGE
    if image is None:
        image = bpy.data.images.new(PREVIEW_IMAGE, width, height, alpha=True)
    image.pixels.foreach_set(preview_pixels(alpha, height).ravel())
    image.update()
    preview = image.preview_ensure() if hasattr(image, "preview_ensure") else None
    if preview is not None:
        preview.reload()
    return image


class KEYANIM_OT_kinegraph_preset(Operator):
    """Set the kinegraph panel to a preset"""

    bl_idname = "keyanim.kinegraph_preset"
    bl_label = "Kinegraph Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(name="Preset", items=[(k, v[0], "") for k, v in PRESETS.items()])

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = context.scene.keyanim.kinegraph
        for name, value in PRESETS[self.preset][1].items():
            setattr(settings, name, value)
        return {"FINISHED"}


class KEYANIM_OT_kinegraph_preview(Operator):
    """Draw the preview picture of the panel's kinegraph (again, e.g. after opening a file)"""

    bl_idname = "keyanim.kinegraph_preview"
    bl_label = "Refresh Kinegraph Preview"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            preview_alpha(context.scene.keyanim.kinegraph, context.scene, np.linspace(0.0, 1.0, 3))
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        update_preview(context.scene.keyanim.kinegraph, context.scene)
        return {"FINISHED"}


class KEYANIM_MT_kinegraph_presets(bpy.types.Menu):
    bl_idname = "KEYANIM_MT_kinegraph_presets"
    bl_label = "Kinegraph Presets"

    def draw(self, context: bpy.types.Context) -> None:
        for key, (label, _) in PRESETS.items():
            self.layout.operator(KEYANIM_OT_kinegraph_preset.bl_idname, text=label).preset = key


class KEYANIM_UL_kinegraphs(UIList):
    """The recipes of one F-curve's kinegraph stack."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.prop(item, "mute", text="", emboss=False, icon="HIDE_ON" if item.mute else "HIDE_OFF")
        row.label(text=f"{item.kind.replace('_', ' ').title()}  {range_label(item.frame_start, item.frame_end)}")


def range_label(frame_start: float, frame_end: float) -> str:
    """A recipe's frame range as the stack lists it: "1–120", or "all keys" for the unbounded default."""
    if frame_start <= -kstack.WHOLE_RANGE and frame_end >= kstack.WHOLE_RANGE:
        return "all keys"
    return f"{frame_start:g}–{frame_end:g}"


def active_stack(context: bpy.types.Context):
    """(action, stack) of the active F-curve, or (None, None)."""
    fcurve = getattr(context, "active_editable_fcurve", None)
    if fcurve is None:
        return None, None
    action = fcurve.id_data
    slot = compat.fcurve_slot_identifiers(action).get(fcurve.as_pointer(), "")
    return action, kstack.find_stack(action, slot, fcurve.data_path, fcurve.array_index)


class KEYANIM_PT_kinegraph(ui.GraphPanel, Panel):
    bl_label = "Kinegraph"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.keyanim.kinegraph
        row = layout.row(align=True)
        row.menu(KEYANIM_MT_kinegraph_presets.bl_idname, text="Presets", icon="PRESET")
        row.operator(KEYANIM_OT_kinegraph_preview.bl_idname, text="", icon="FILE_REFRESH")
        image = preview_image()
        if image is not None and image.preview is not None:
            layout.template_icon(icon_value=image.preview.icon_id, scale=6.0)
        elif not bpy.app.timers.is_registered(draw_missing_preview):      # first draw, or after opening a file
            bpy.app.timers.register(draw_missing_preview, first_interval=0.0)
        col = layout.column()
        col.use_property_split = True
        col.prop(settings, "kind")
        draw_kind_fields(col, settings, panel=True)
        if settings.kind == "SKETCHED":
            group = bpy.data.node_groups.get(SKETCH_GROUP)
            node = next((n for n in group.nodes if n.bl_idname == "ShaderNodeFloatCurve"), None) if group else None
            if node is not None:
                layout.template_curve_mapping(node, "mapping")
            col.prop(settings, "tolerance")
        op = layout.operator("keyanim.apply_kinegraph", icon="IPO_EASE_IN_OUT")
        for name in OP_FIELDS:
            if settings.shape == "DURATION" or not name.startswith("ease_"):    # frames only where they apply
                setattr(op, name, getattr(settings, name))
        layout.operator("keyanim.remove_kinegraph", icon="LOOP_BACK")
        draw_stack(layout, context)


def draw_stack(layout: bpy.types.UILayout, context: bpy.types.Context) -> None:
    """The KeyAnim stack of the active F-curve: recipes, the active recipe's parameters, the last error."""
    action, stack = active_stack(context)
    if stack is None:
        layout.label(text="No KeyAnim kinegraph on the active F-curve")
        return
    box = layout.box()
    box.label(text="KeyAnim Kinegraphs", icon="MODIFIER")
    box.template_list(KEYANIM_UL_kinegraphs.__name__, "", stack, "layers", stack, "active", rows=2)
    if stack.error:
        box.label(text=stack.error, icon="ERROR")
    if 0 <= stack.active < len(stack.layers):
        layer = stack.layers[stack.active]
        col = box.column()
        col.use_property_split = True
        col.prop(layer, "kind")
        draw_kind_fields(col, layer)
        if layer.kind == "SKETCHED":
            col.prop(layer, "tolerance")
        col.prop(layer, "frame_start")
        col.prop(layer, "frame_end")


class KEYANIM_PT_kinegraph_stack(ui.GraphModifiersPanel, Panel):
    """The KeyAnim stack in the Graph Editor's Modifiers tab, next to Blender's own F-curve modifiers."""

    bl_label = "KeyAnim Kinegraphs"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return getattr(context, "active_editable_fcurve", None) is not None

    def draw(self, context: bpy.types.Context) -> None:
        draw_stack(self.layout, context)


def menu_draw(menu: bpy.types.Menu, context: bpy.types.Context) -> None:
    """Key menu entries (Graph Editor and Dope Sheet)."""
    layout = menu.layout
    layout.separator()
    layout.operator_menu_enum(ops.KEYANIM_OT_apply_kinegraph.bl_idname, "kind", text="KeyAnim Kinegraph")
    layout.operator(ops.KEYANIM_OT_remove_kinegraph.bl_idname, text="Remove KeyAnim Kinegraph")


_CLASSES = (KeyAnimKinegraphSettings, KEYANIM_OT_kinegraph_preset, KEYANIM_OT_kinegraph_preview,
            KEYANIM_MT_kinegraph_presets,
            KEYANIM_UL_kinegraphs, KEYANIM_PT_kinegraph, KEYANIM_PT_kinegraph_stack)


_register, _unregister = ui.registrar(_CLASSES, (("GRAPH_MT_key", menu_draw), ("DOPESHEET_MT_key", menu_draw)))


def register() -> None:
    _register()
    props.attach("kinegraph", KeyAnimKinegraphSettings)


def unregister() -> None:
    props.detach("kinegraph")
    _unregister()
