"""Dynamics from Python: spring follow-through, squash and stretch, and undoing those bakes."""

from __future__ import annotations

import bpy

__all__ = ["bake_spring", "squash_stretch", "restore_motion"]


def bake_spring(obj: str, frame_start: int, frame_end: int, **options) -> None:
    """Replace an object's keyed location by a spring-mass-damper follow-through of it (keyanim.bake_spring)."""
    bpy.ops.keyanim.bake_spring(object_name=obj, frame_start=frame_start, frame_end=frame_end, **options)


def squash_stretch(obj: str, frame_start: int, frame_end: int, axis: str = "Z", **options) -> None:
    """Key a volume-keeping squash and stretch from the keyed motion (keyanim.squash_stretch); axis X, Y, Z
    scales the object, axis MOTION keys a "KeyAnim Squash" modifier along the velocity."""
    bpy.ops.keyanim.squash_stretch(object_name=obj, frame_start=frame_start, frame_end=frame_end, axis=axis,
                                   **options)


def restore_motion(obj: str) -> None:
    """Undo an IK, spring, particle or squash bake: the original keys back, a squash modifier removed."""
    bpy.ops.keyanim.restore_motion(object_name=obj)
