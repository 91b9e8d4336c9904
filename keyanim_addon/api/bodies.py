"""Rigid bodies and collision checks from Python: bake mesh objects as tumbling rigid bodies, list the frame
ranges in which objects interpenetrate."""

from __future__ import annotations

import json
from typing import Any

import bpy

from .common import run, split_targets, target_object

__all__ = ["bake_rigid_body", "restore_rigid_body", "add_joint", "check_collisions"]


def bake_rigid_body(object: Any = "", frame_start: int = 1, frame_end: int = 120,
                    **options: Any) -> list[bpy.types.Object]:
    """Key one mesh object or a list of them as rigid bodies under gravity, mass and inertia from the closed
    mesh and `density` (or `mass`), start `velocity` and `angular_velocity`; with `ground=True` or `colliders` (a
    list of mesh objects) they collide, with each body's restitution and friction; free convex bodies baked
    together also collide with each other; bodies that hang on
    keyanim.add_joint joints are integrated with them, stopping at hinge and slider limits that give back
    `limit_restitution` of the speed (keyanim.bake_rigid_body)."""
    first, more = split_targets(object)
    run("bake_rigid_body", object=first, objects=more, frame_start=frame_start, frame_end=frame_end, **options)
    if not first:
        return list(bpy.context.selected_objects)
    return [target_object(o) for o in [first, *more]]


def restore_rigid_body(object: Any = "") -> list[bpy.types.Object]:
    """Put back the location and rotation keys and the rotation mode a rigid-body bake replaced, for one object or
    a list of them (keyanim.restore_rigid_body); returns the objects."""
    first, more = split_targets(object)
    run("restore_rigid_body", object=first, objects=more)
    if not first:
        return list(bpy.context.selected_objects)
    return [target_object(o) for o in [first, *more]]


def add_joint(object: Any = "", target: Any = "", kind: str = "HINGE", **options: Any) -> bpy.types.Object:
    """Hang `object` on `target` by a HINGE, BALL or SLIDER joint (`axis`, `pivot`, `use_limits` with
    `angle_min`/`angle_max` or `distance_min`/`distance_max`) made of native constraints (keyanim.add_joint);
    returns the joint Empty to key."""
    child = target_object(object)
    before = set(bpy.data.objects)
    run("add_joint", object=object, target=target, kind=kind, **options)
    made = [o for o in bpy.data.objects if o not in before and o.get("keyanim_joint", {}).get("child") ==
            (child.name if child is not None else "")]
    return made[0] if made else None


def check_collisions(object: Any = "", frame_start: int = 1, frame_end: int = 120) -> list[dict]:
    """Every frame range in which two of the objects (a list, else the selected ones) interpenetrate, as dicts
    with objects, frame_start, frame_end, depth (deepest vertex penetration), where and frame of it
    (keyanim.check_collisions)."""
    first, more = split_targets(object)
    run("check_collisions", object=first, objects=more, frame_start=frame_start, frame_end=frame_end)
    return json.loads(bpy.context.scene.get("keyanim_collisions", "[]"))
