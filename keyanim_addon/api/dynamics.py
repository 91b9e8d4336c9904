"""Dynamics from Python: spring follow-through, squash and stretch, particles, and undoing those bakes."""

from __future__ import annotations

from typing import Any

import bpy

from .common import run, split_targets, target_object

__all__ = ["bake_spring", "squash_stretch", "bake_particles", "restore_motion"]


def bake_spring(object: "str | bpy.types.Object" = "", frame_start: int = 1, frame_end: int = 120,
                **options: Any) -> bpy.types.Object:
    """Replace an object's keyed location by a spring-mass-damper follow-through of it (keyanim.bake_spring);
    returns the object."""
    run("bake_spring", object=object, frame_start=frame_start, frame_end=frame_end, **options)
    return target_object(object)


def squash_stretch(object: "str | bpy.types.Object" = "", frame_start: int = 1, frame_end: int = 120,
                   axis: str = "Z", **options: Any) -> bpy.types.Object:
    """Key a volume-keeping squash and stretch from the keyed motion (keyanim.squash_stretch); axis X, Y, Z
    scales the object, axis MOTION keys a "KeyAnim Squash" modifier along the velocity. Returns the object."""
    run("squash_stretch", object=object, frame_start=frame_start, frame_end=frame_end, axis=axis, **options)
    return target_object(object)


def bake_particles(object: Any = "", frame_start: int = 1, frame_end: int = 120, objects: Any = (),
                   **options: Any) -> list[bpy.types.Object]:
    """Key one object or a list of them (in spring-chain order) as particles under gravity, a field, drag and
    springs (keyanim.bake_particles); returns the objects."""
    first, more = split_targets(object, objects)
    run("bake_particles", object=first, objects=more, frame_start=frame_start, frame_end=frame_end, **options)
    if not first:
        return list(bpy.context.selected_objects)
    return [target_object(o) for o in [first, *more]]


def restore_motion(object: "str | bpy.types.Object" = "") -> bpy.types.Object:
    """Undo an IK, spring, particle or squash bake: the original keys back, a squash modifier removed."""
    run("restore_motion", object=object)
    return target_object(object)
