"""The Rotation panel (KeyAnim tab of the 3D View): the rotation tools and a picture of the angular speed.

The picture is an Image datablock (".KeyAnim Angular Speed": the leading dot keeps it out of the user's image
pickers) drawn with numpy: Blender's own evaluation
of the target's rotation (white) against what each interpolation mode makes of the same keys, so the
animator sees how Euler, nlerp, slerp and squad differ in speed.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import base as ui
from ..blender import compat, keys
from ..blender.rotation import RECIPE_PROP, Target, keys_for_mode, read_rotation_keys, resolve_target
from ..core import rotation as rot
from ..core.rotation.timing import Timing
from ...operators import base as ops_base, rotation as ops

IMAGE_NAME = ".KeyAnim Angular Speed"
LEGACY_IMAGE_NAME = "KeyAnim Angular Speed"
"""The name files saved before the plot was hidden from the image pickers hold (renamed on the next plot)."""
TARGET_PROP = "keyanim_target"
"""The plot image's record of whom it was drawn for (Target.label): the panel shows it for that target only."""
SIZE = (240, 240)
"""The plot's pixels: square, because the panel draws it as an icon, which is square."""
COLOUR_TAGS = {"EULER": 1, "NLERP": 5, "SLERP": 2, "SQUAD": 4}
"""Each mode's Blender colour tag: the legend shows the tag's icon as its swatch."""
TAGS = {1: ("red", (0.8, 0.353, 0.322)), 2: ("orange", (0.8, 0.541, 0.282)), 4: ("green", (0.361, 0.6, 0.361)),
        5: ("blue", (0.318, 0.624, 0.8))}
"""Name and default theme colour (the same in 4.3 and 5.0) of those tags."""
COLOURS = {"CURRENT": (1.0, 1.0, 1.0), **{mode: TAGS[tag][1] for mode, tag in COLOUR_TAGS.items()}}
COLOUR_NAMES = {"CURRENT": "white", **{mode: TAGS[tag][0] for mode, tag in COLOUR_TAGS.items()}}
PER_FRAME = 8


def _target(context: bpy.types.Context, object_name: str = "", bone_name: str = "") -> Target:
    """The panel's target: the named object/bone, else the active pose bone in Pose Mode or the active object."""
    if not object_name and context.mode == "POSE" and context.active_pose_bone is not None:
        bone_name = context.active_pose_bone.name
    return resolve_target(context, object_name, bone_name)


def speed_curves(target: Target) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Frames and angular speeds (degrees per frame): Blender's evaluation now, and each mode through the keys.

    The modes use the timing of the last KeyAnim rotation recipe on the target (linear without one).
    """
    mode_now = target.owner.rotation_mode
    frames_k, values = read_rotation_keys(target)
    t = np.linspace(frames_k[0], frames_k[-1], int((frames_k[-1] - frames_k[0]) * PER_FRAME) + 1)
    path = target.path(mode_now)
    current = np.array(getattr(target.owner, path.rsplit(".", 1)[-1]), dtype=np.float64)
    ch = []
    for c in range(rot.channel_count(mode_now)):
        fcurve = compat.find_fcurve(target.obj, path, c)
        ch.append(np.full(len(t), current[c]) if fcurve is None else keys.evaluate(fcurve, t))
    curves = {"CURRENT": rot.angular_speed(t, rot.from_mode(np.stack(ch, axis=1), mode_now))}
    order = mode_now if mode_now in rot.EULER_ORDERS else "XYZ"
    recipe = target.owner.get(RECIPE_PROP)
    alpha = None if recipe is None else Timing.from_recipe(recipe)
    for mode in ("EULER", "NLERP", "SLERP", "SQUAD"):
        src = keys_for_mode(values, mode_now, mode, order)
        curves[mode] = rot.angular_speed(t, rot.interpolate(mode, frames_k, src, t, alpha=alpha, order=order))
    return t, {name: np.degrees(v) for name, v in curves.items()}


def rasterize(t: np.ndarray, curves: dict[str, np.ndarray], size: tuple[int, int] = SIZE) -> tuple[np.ndarray, float]:
    """RGBA pixels (h, w, 4) of the curves over a dark background with a zero line; returns the y scale top."""
    w, h = size
    img = np.zeros((h, w, 4), dtype=np.float32)
    img[..., :3] = 0.08
    img[..., 3] = 1.0
    top = max(1e-9, max(float(np.max(v)) for v in curves.values()) * 1.1)
    margin = 4
    img[margin, :, :3] = 0.35
    xs = np.arange(w)
    tx = np.interp(xs, [0, w - 1], [t[0], t[-1]])
    for name, v in curves.items():
        y = margin + np.interp(tx, t, v) / top * (h - 2 * margin - 1)
        yi = np.clip(np.round(y).astype(int), 0, h - 1)
        lo = np.minimum(yi, np.roll(yi, 1))
        hi = np.maximum(yi, np.roll(yi, 1))
        lo[0] = hi[0] = yi[0]
        thick = 2 if name == "CURRENT" else 1
        for x in xs:
            img[max(0, lo[x] - thick + 1):hi[x] + thick, x, :3] = COLOURS[name]
    return img, top


def plot_image() -> "bpy.types.Image | None":
    """The angular-speed plot image (under its old name in files saved before it was hidden), or None."""
    return bpy.data.images.get(IMAGE_NAME) or bpy.data.images.get(LEGACY_IMAGE_NAME)


def update_image(t: np.ndarray, curves: dict[str, np.ndarray], target: "str | None" = None) -> bpy.types.Image:
    """Write the plot into the hidden .KeyAnim Angular Speed image (created if needed, an old-named one renamed)
    and refresh its preview; `target` (a Target.label) is whom the panel shows it for (None: anyone)."""
    pixels, top = rasterize(t, curves)
    image = plot_image()
    if image is not None and image.name != IMAGE_NAME:
        image.name = IMAGE_NAME
    if image is None or tuple(image.size) != SIZE:
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(IMAGE_NAME, SIZE[0], SIZE[1], alpha=True)
    image.pixels.foreach_set(pixels.ravel())
    image.update()
    image["keyanim_speed_top"] = top
    image["keyanim_frames"] = (float(t[0]), float(t[-1]))
    if target is None:
        image.pop(TARGET_PROP, None)
    else:
        image[TARGET_PROP] = target
    # the picture as its own full-size preview: the panel's icon would otherwise show a 128 px thumbnail
    image.preview_ensure()
    image.preview.image_size = SIZE
    image.preview.image_pixels_float.foreach_set(pixels.ravel())
    return image


def plot_scale(context: bpy.types.Context) -> float:
    """The icon scale (in UI units of 20 px) at which the plot fills the sidebar's width."""
    return max(6.0, (ui.region_px(context) - ui.REPORT_MARGIN_PX + 20) / 20)


class KEYANIM_OT_rotation_speed_plot(ops_base.RotationTarget, bpy.types.Operator):
    """Draw the angular speed of the rotation animation (and of each interpolation mode) into the panel picture"""

    bl_idname = "keyanim.rotation_speed_plot"
    bl_label = "Plot Angular Speed"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            target = _target(context, self.object, self.bone)
            t, curves = speed_curves(target)
        except ValueError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        update_image(t, curves, target.label)
        peak = {k: float(np.max(v)) for k, v in curves.items()}
        text = ", ".join(f"{k.lower()} {v:.2f}" for k, v in peak.items())
        ops_base.report(self, context, f"peak angular speed (°/frame): {text}")
        return {"FINISHED"}


class KEYANIM_PT_rotation(ui.View3DPanel, bpy.types.Panel):
    """Rotation interpolation and mode conversion for the active object or pose bone"""

    bl_label = "Rotation"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        try:
            target = _target(context)
        except ValueError as err:
            layout.label(text=str(err), icon="INFO")
            return
        mode = ops_base.item_name(ops.ROTATION_MODE_ITEMS, target.owner.rotation_mode)
        layout.label(text=f"{target.label}: {mode}", icon="ORIENTATION_GIMBAL")
        recipe = target.owner.get(RECIPE_PROP)
        if recipe is not None:
            layout.label(text=f"Keys from {ops_base.item_name(ops.MODE_ITEMS, recipe['mode'])} "
                              f"({ops_base.item_name(ops.TIMING_ITEMS, recipe['kinegraph']).lower()})")
        col = layout.column(align=True)
        col.operator_menu_enum("keyanim.rotation_interpolation", "mode", text="Interpolate")
        col.operator_menu_enum("keyanim.convert_rotation_mode", "rotation_mode", text="Convert Mode")
        col.operator("keyanim.rotation_restore", text="Restore Keys")
        layout.operator(KEYANIM_OT_rotation_speed_plot.bl_idname, icon="GRAPH")
        image = plot_image()
        drawn_for = image.get(TARGET_PROP) if image is not None else None
        if drawn_for is not None and drawn_for != target.label:
            layout.label(text=f"The plot shows {drawn_for}", icon="INFO")
        elif image is not None and image.preview is not None:
            layout.template_icon(icon_value=image.preview.icon_id, scale=plot_scale(context))
            top = image.get("keyanim_speed_top", 0.0)
            span = image.get("keyanim_frames", (0.0, 0.0))
            layout.label(text=f"0-{top:.2f}°/frame over frames {span[0]:g}-{span[1]:g}")
            legend = layout.column(align=True)
            for name, colour in COLOUR_NAMES.items():
                tag = COLOUR_TAGS.get(name)
                legend.label(text=f"{colour}: {name.lower()}",
                             icon="BLANK1" if tag is None else compat.colour_tag_icon(tag))


def draw_animation_menu(self, context: bpy.types.Context) -> None:
    """Object/Pose > Animation entries."""
    layout = self.layout
    layout.separator()
    layout.operator_menu_enum(ops.KEYANIM_OT_rotation_interpolation.bl_idname, "mode",
                              text="KeyAnim Rotation Interpolation")
    layout.operator_menu_enum(ops.KEYANIM_OT_convert_rotation_mode.bl_idname, "rotation_mode",
                              text="KeyAnim Convert Rotation Mode")
    layout.operator(ops.KEYANIM_OT_rotation_restore.bl_idname, text="KeyAnim Restore Rotation Keys")


register, unregister = ui.registrar((KEYANIM_OT_rotation_speed_plot, KEYANIM_PT_rotation),
                                    (("VIEW3D_MT_object_animation", draw_animation_menu),))
