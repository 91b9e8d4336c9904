"""Rotations from Python: re-key orientations with the course's interpolations, convert rotation modes."""

from __future__ import annotations

import bpy

__all__ = ["rotation_interpolation", "convert_rotation_mode"]


def rotation_interpolation(obj: str, mode: str = "SLERP", bone: str = "", **options) -> None:
    """Run keyanim.rotation_interpolation (EULER, AXIS_FIXED, AXIS_THEN_ANGLE, NLERP, SLERP, SQUAD) on an object or pose bone."""
    bpy.ops.keyanim.rotation_interpolation(object=obj, bone=bone, mode=mode, **options)


def convert_rotation_mode(obj: str, rotation_mode: str, bone: str = "", **options) -> None:
    """Run keyanim.convert_rotation_mode: the same motion in another rotation mode (Euler-filtered)."""
    bpy.ops.keyanim.convert_rotation_mode(object=obj, bone=bone, rotation_mode=rotation_mode, **options)
