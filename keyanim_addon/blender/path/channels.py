"""The keyed channels of one vector property and their key backups, shared by the path operators.

`read_channels` finds the keyed channels and the keys a stage starts from (its own backup, so re-applying is
idempotent); `backup_name` names one F-curve's backup for one stage.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Optional

import bpy

from .. import compat, keys
from ...core.path import blending

RECIPE_RETIME = "keyanim_retime"
FRAME_TOL = 1e-4
MAX_ID_NAME = 63


@dataclass
class Channels:
    """The keyed channels of one vector property: F-curves, their source keys and exact evaluators."""

    obj: bpy.types.Object
    data_path: str
    indices: list[int]
    fcurves: list[bpy.types.FCurve]
    sources: list[keys.KeyData]

    @property
    def path(self) -> blending.KeyedPath:
        return blending.KeyedPath(tuple(_channel(k) for k in self.sources))


def _channel(data: keys.KeyData) -> blending.BlenderChannel:
    """The core evaluator of one F-curve's keys."""
    if len(data) < 2:
        raise ValueError(f"a path needs at least two keys per keyed channel, found {len(data)}")
    return blending.BlenderChannel(data.co, data.handle_left, data.handle_right,
                                   tuple(data.enums["interpolation"]), tuple(data.enums["easing"]))


def backup_name(obj: bpy.types.Object, fcurve: bpy.types.FCurve, stage: str) -> str:
    """Backup key of one F-curve for one stage ('interpolate' or 'retime').

    ID property names hold at most 63 bytes (a Follow Path offset factor on an object named 'Driven Offset' is 64):
    longer ones become a digest of the full name, still one per F-curve and stage.
    """
    name = f"{keys.fcurve_key(obj, fcurve)}|{stage}"
    if len(name.encode()) <= MAX_ID_NAME:
        return name
    return f"#{hashlib.sha1(name.encode()).hexdigest()}|{stage}"


def _stored(obj: bpy.types.Object, fcurve: bpy.types.FCurve, stage: str) -> Optional[keys.KeyData]:
    store = obj.animation_data.action.get(keys.BACKUP_PROP)
    name = backup_name(obj, fcurve, stage)
    return keys.KeyData.from_dict(store[name]) if store is not None and name in store else None


def read_channels(context: bpy.types.Context, object_name: str, data_path: str, stage: str) -> Channels:
    """The keyed channels of `data_path` on the object (its keys before this stage last ran); ValueError if none.

    stage "interpolate" starts from the user's original keys (its own backup, else a retime's backup);
    stage "retime" from the keys before the last retime (so re-applying is idempotent).
    """
    obj = bpy.data.objects.get(object_name) if object_name else context.active_object
    if obj is None:
        raise ValueError(f"no object named {object_name!r}" if object_name else "no active object")
    try:
        value = obj.path_resolve(data_path)
        size = 1 if isinstance(value, float) else len(value)
        float(value if isinstance(value, float) else value[0])
    except (ValueError, TypeError, AttributeError):
        raise ValueError(f"{obj.name!r} has no float vector property {data_path!r}") from None
    indices, curves, sources = [], [], []
    for index in range(size):
        fcurve = compat.find_fcurve(obj, data_path, index)
        if fcurve is None or len(fcurve.keyframe_points) == 0:
            continue
        indices.append(index)
        curves.append(fcurve)
        earlier = _stored(obj, fcurve, "retime") if stage == "interpolate" else None
        sources.append(_stored(obj, fcurve, stage) or earlier or keys.read_keys(fcurve))
    if not curves:
        raise ValueError(f"{obj.name!r} has no keys on {data_path}")
    return Channels(obj, data_path, indices, curves, sources)
