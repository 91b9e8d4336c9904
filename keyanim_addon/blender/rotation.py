"""Reading a rotation animation: the target (object or pose bone), its keys in its own mode, and their
values converted for an interpolation mode; shared by the rotation operators and the Rotation panel."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import bpy
import numpy as np

from ..core import rotation as rot
from . import compat, keys

RECIPE_PROP = "keyanim_rotation"
FRAME_TOL = 1e-3


@dataclass
class Target:
    """What a rotation operator acts on: an object or one of its pose bones."""

    obj: bpy.types.Object
    owner: "bpy.types.Object | bpy.types.PoseBone"
    prefix: str
    group: str

    def path(self, rotation_mode: str) -> str:
        """The data path of the rotation channels of a mode."""
        prop = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(rotation_mode,
                                                                                             "rotation_euler")
        return self.prefix + prop

    @property
    def label(self) -> str:
        return self.obj.name if not self.prefix else f"{self.obj.name}:{self.owner.name}"


def resolve_target(context: bpy.types.Context, object_name: str, bone_name: str) -> Target:
    """The object (by name, else the active one) or its pose bone; ValueError if there is none."""
    obj = bpy.data.objects.get(object_name) if object_name else context.active_object
    if obj is None:
        raise ValueError(f"no object named {object_name!r}" if object_name else "no active object")
    if not bone_name:
        return Target(obj, obj, "", "Object Transforms")
    if obj.pose is None or bone_name not in obj.pose.bones:
        raise ValueError(f"{obj.name!r} has no pose bone {bone_name!r}")
    pbone = obj.pose.bones[bone_name]
    return Target(obj, pbone, f'pose.bones["{bpy.utils.escape_identifier(bone_name)}"].', bone_name)


def source_keys(target: Target, fcurve: bpy.types.FCurve) -> keys.KeyData:
    """The keys a re-interpolation starts from: the backed-up originals if KeyAnim already rewrote them."""
    return keys.original_keys(fcurve, target.obj.animation_data.action, keys.fcurve_key(target.obj, fcurve))


def read_rotation_keys(target: Target, frame_range: Optional[tuple[float, float]] = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Key frames and channel values of the target's rotation in its own mode (originals if backed up).

    Raises ValueError when nothing is keyed, when keyed channels have keys at different frames or
    when fewer than two keys fall in the range. An unkeyed channel holds its current value.
    """
    mode = target.owner.rotation_mode
    m = rot.channel_count(mode)
    path = target.path(mode)
    curves = [compat.find_fcurve(target.obj, path, c) for c in range(m)]
    if not any(curves):
        raise ValueError(f"{target.label} has no rotation keys ({path})")
    data = [None if fc is None else source_keys(target, fc) for fc in curves]
    frames = next(d.frames for d in data if d is not None)
    for c, d in enumerate(data):
        if d is not None and (len(d) != len(frames) or np.any(np.abs(d.frames - frames) > FRAME_TOL)):
            raise ValueError(f"{path}[{c}] has keys at other frames than the other channels: key all channels together")
    current = np.array(getattr(target.owner, path.rsplit(".", 1)[-1]), dtype=np.float64)
    values = np.stack([current[c] + 0.0 * frames if d is None else d.values for c, d in enumerate(data)], axis=1)
    return keys.keys_in_range(frames, values, frame_range, f"{target.label} needs at least two rotation keys",
                              FRAME_TOL)


def keys_for_mode(values: np.ndarray, rotation_mode: str, mode: str, order: str) -> np.ndarray:
    """Key values converted from the target's rotation mode to what an interpolation mode interpolates."""
    q = rot.from_mode(values, rotation_mode)
    if mode == "EULER":
        return values if rotation_mode == order else rot.to_mode(q, order)
    if mode in ("AXIS_FIXED", "AXIS_THEN_ANGLE"):
        return values if rotation_mode == "AXIS_ANGLE" else rot.to_mode(q, "AXIS_ANGLE")
    return values if rotation_mode == "QUATERNION" else q
