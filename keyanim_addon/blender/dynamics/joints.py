"""Kinematic joints between separate objects as native constraints (course section 6): an Empty at the joint,
kept in the parent's frame by a Child Of constraint (its own location and rotation channels are then the joint's
translation and rotation relative to the parent), limited by Limit Rotation / Limit Location before that, and the
child held by the Empty through a Child Of constraint with the inverse set at the rest pose. Animators key the
joint Empty: HINGE turns about one of the parent's axes (within limits), BALL turns freely about the pivot,
SLIDER slides along one axis (within limits). A chain of objects joined this way moves as linked, and plays
without KeyAnim."""

from __future__ import annotations

import math
from typing import Optional, Sequence

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ...core.dynamics import joints as core_joints

KINDS = ("HINGE", "BALL", "SLIDER")
AXES = ("X", "Y", "Z")
PROP = "keyanim_joint"  # on the joint Empty: {"kind", "axis", "parent", "child"}
REACH = math.radians(265.0)
"""The largest |x| + |y| + |z| a ball's limits may allow: past 270° Blender's Euler decomposition (the triple with
the least sum) reads a rotation as the other triple (x ± 180°, 180° − y, z ± 180°), which its Limit Rotation then
clamps differently."""


def _depends_on(obj: bpy.types.Object, other: bpy.types.Object, seen: Optional[set] = None) -> bool:
    """True if obj's transform depends on `other` (parents and constraint targets, followed through)."""
    seen = set() if seen is None else seen
    if obj in seen:
        return False
    seen.add(obj)
    sources = [obj.parent] + [getattr(c, "target", None) for c in obj.constraints]
    for src in sources:
        if src is None:
            continue
        if src == other or _depends_on(src, other, seen):
            return True
    return False


def check(child: bpy.types.Object, parent: bpy.types.Object, kind: str, axis: str, pivot: Sequence[float],
          limits: Optional[tuple[float, float]]) -> None:
    """ValueError with the reason for a joint that cannot be made."""
    if kind not in KINDS:
        raise ValueError(f"joint kind must be one of {KINDS}, got {kind!r}")
    if axis not in AXES:
        raise ValueError(f"joint axis must be one of {AXES}, got {axis!r}")
    if child == parent:
        raise ValueError(f"{child.name!r} cannot be jointed to itself")
    if _depends_on(parent, child):
        raise ValueError(f"{parent.name!r} already follows {child.name!r}: the joint would make a cycle")
    if not all(math.isfinite(c) for c in pivot):
        raise ValueError(f"the pivot must be a finite point, got {tuple(pivot)}")
    if limits is not None:
        lo, hi = limits
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"joint limits need finite min ≤ max, got {lo:g}, {hi:g}")
        if kind == "BALL" and not (hi >= 0 >= lo):
            raise ValueError("ball joint limits must contain 0 (they bound each Euler angle)")
        if kind == "BALL":  # what the rigid bake takes (joint_bake), said now rather than at the bake
            core_joints.check_ball_limits((lo,) * 3, (hi,) * 3, "XYZ", 0.0)
            if core_joints.euler_reach((lo,) * 3, (hi,) * 3) > REACH:
                raise ValueError(f"ball joint limits {math.degrees(lo):g}°..{math.degrees(hi):g}° on all three Euler "
                                 f"angles allow |x| + |y| + |z| over {math.degrees(REACH):.0f}°, where Blender reads "
                                 "a rotation as the other Euler triple: narrow them (e.g. ±60°)")


def add(child: bpy.types.Object, parent: bpy.types.Object, kind: str, axis: str, pivot: Sequence[float],
        limits: Optional[tuple[float, float]], collection: bpy.types.Collection) -> bpy.types.Object:
    """Make the joint: the Empty with its constraints, and the child's Child Of; returns the Empty."""
    bpy.context.view_layer.update()
    p_world = np.array(parent.matrix_world, dtype=np.float64)
    scale = np.linalg.norm(p_world[:3, :3], axis=0)
    rot = Matrix((p_world[:3, :3] / scale).tolist()).to_4x4()
    joint_world = Matrix.Translation(Vector(pivot)) @ rot  # at the pivot, the parent's axes, unit scale
    empty = bpy.data.objects.new(f"{child.name} {kind.title()} Joint", None)
    empty.empty_display_type = "ARROWS" if kind != "BALL" else "SPHERE"
    empty.empty_display_size = 0.25
    collection.objects.link(empty)
    local = parent.matrix_world.inverted() @ joint_world  # the joint's rest in the parent's frame
    empty.matrix_basis = Matrix.Identity(4)
    i = AXES.index(axis)
    rest_loc = local.to_translation()
    rest_rot = local.to_euler("XYZ")
    empty.rotation_mode = "XYZ"
    empty.location, empty.rotation_euler = rest_loc, rest_rot
    empty.scale = local.to_scale()
    if kind in ("HINGE", "SLIDER"):
        lr = empty.constraints.new("LIMIT_ROTATION")
        lr.name = "KeyAnim Joint Rotation"
        lr.owner_space = "WORLD"  # before the Child Of the Empty (no parent) is still at its own channels
        for k, a in enumerate("xyz"):
            setattr(lr, f"use_limit_{a}", True)
            free = kind == "HINGE" and k == i
            lo, hi = (limits if (free and limits is not None) else ((-math.pi * 1e3, math.pi * 1e3) if free else (0, 0)))
            setattr(lr, f"min_{a}", rest_rot[k] + lo)
            setattr(lr, f"max_{a}", rest_rot[k] + hi)
            if free and limits is None:
                setattr(lr, f"use_limit_{a}", False)
    elif limits is not None:
        lr = empty.constraints.new("LIMIT_ROTATION")
        lr.name = "KeyAnim Joint Rotation"
        lr.owner_space = "WORLD"  # before the Child Of the Empty (no parent) is still at its own channels
        for k, a in enumerate("xyz"):
            setattr(lr, f"use_limit_{a}", True)
            setattr(lr, f"min_{a}", rest_rot[k] + limits[0])
            setattr(lr, f"max_{a}", rest_rot[k] + limits[1])
    ll = empty.constraints.new("LIMIT_LOCATION")
    ll.name = "KeyAnim Joint Location"
    ll.owner_space = "WORLD"
    axis_dir = np.array(local.to_3x3().col[i])  # the slider axis in the parent's frame (the joint's local axis)
    for k, a in enumerate("xyz"):
        slide = kind == "SLIDER" and abs(axis_dir[k]) > 1e-9
        lo, hi = (0.0, 0.0)
        if slide and limits is not None:
            ends = sorted((limits[0] * axis_dir[k], limits[1] * axis_dir[k]))
            lo, hi = ends
        for side, value in (("min", lo), ("max", hi)):
            setattr(ll, f"use_{side}_{a}", not slide or limits is not None)
            setattr(ll, f"{side}_{a}", rest_loc[k] + value)
    follow = empty.constraints.new("CHILD_OF")
    follow.name = "KeyAnim Joint Parent"
    follow.target = parent
    follow.inverse_matrix = Matrix.Identity(4)
    follow.set_inverse_pending = False
    hold = child.constraints.new("CHILD_OF")
    hold.name = f"KeyAnim {kind.title()} Joint"
    hold.target = empty
    bpy.context.view_layer.update()
    hold.inverse_matrix = empty.matrix_world.inverted()
    empty[PROP] = {"kind": kind, "axis": axis, "parent": parent.name, "child": child.name}
    return empty
