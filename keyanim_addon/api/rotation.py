"""Rotations from Python: re-key orientations with the course's interpolations, convert rotation modes, restore
the keys, plot the angular speed. The target is an object, or one of its pose bones with bone=."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import bpy

from ..blender import compat
from .common import run, target_object

__all__ = ["rotation_interpolation", "convert_rotation_mode", "rotation_restore", "rotation_speed_plot"]


def rotation_interpolation(object: "str | bpy.types.Object" = "", mode: str = "SLERP", bone: str = "",
                           sketch: Optional[Sequence[tuple[float, float]]] = None,
                           **options: Any) -> list[bpy.types.FCurve]:
    """Re-key the rotation with EULER, AXIS_FIXED, AXIS_THEN_ANGLE, NLERP, SLERP or SQUAD
    (keyanim.rotation_interpolation); kinegraph="SKETCHED" takes sketch=[(t, value), ...]. Returns the rotation's
    F-curves."""
    if sketch is not None:
        options["sketch"] = sketch
    run("rotation_interpolation", object=object, bone=bone, mode=mode, **options)
    return _rotation_curves(object, bone)


def convert_rotation_mode(object: "str | bpy.types.Object" = "", rotation_mode: str = "QUATERNION",
                          bone: str = "", **options: Any) -> list[bpy.types.FCurve]:
    """The same motion in another rotation mode, Euler-filtered (keyanim.convert_rotation_mode); returns the
    F-curves of the new mode."""
    run("convert_rotation_mode", object=object, bone=bone, rotation_mode=rotation_mode, **options)
    return _rotation_curves(object, bone)


def _rotation_curves(object: "str | bpy.types.Object", bone: str) -> list[bpy.types.FCurve]:
    """The F-curves of the rotation in its current mode, of the object or of its pose bone `bone`."""
    obj = target_object(object)
    owner = obj.pose.bones[bone] if bone else obj
    prop = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(owner.rotation_mode,
                                                                                           "rotation_euler")
    path = f'pose.bones["{bpy.utils.escape_identifier(bone)}"].{prop}' if bone else prop
    return sorted((fc for fc in compat.fcurves(obj) if fc.data_path == path), key=lambda fc: fc.array_index)


def rotation_restore(object: "str | bpy.types.Object" = "", bone: str = "") -> None:
    """Put back the rotation keys that KeyAnim replaced (keyanim.rotation_restore)."""
    run("rotation_restore", object=object, bone=bone)


def rotation_speed_plot(object: "str | bpy.types.Object" = "", bone: str = "") -> None:
    """Draw the angular speed of the rotation (and of each mode) into the panel picture
    (keyanim.rotation_speed_plot)."""
    run("rotation_speed_plot", object=object, bone=bone)
