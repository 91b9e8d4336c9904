"""Paths from Python: blend a keyed vector property through its keys, retime it by arc length, restore it, and
the speed graph."""

from __future__ import annotations

from typing import Any

import bpy

from ..blender import compat
from .common import run, target_object

__all__ = ["interpolate_path", "retime_by_arclength", "path_restore", "path_speed_graph"]


def interpolate_path(object: "str | bpy.types.Object" = "", mode: str = "CATMULL_ROM", data_path: str = "location",
                     **options: Any) -> list[bpy.types.FCurve]:
    """Re-key a vector property through its keys with one of the course's blendings (keyanim.interpolate_path);
    returns its F-curves."""
    run("interpolate_path", object=object, data_path=data_path, mode=mode, **options)
    obj = target_object(object)
    return sorted((fc for fc in compat.fcurves(obj) if fc.data_path == data_path), key=lambda fc: fc.array_index)


def retime_by_arclength(object: "str | bpy.types.Object" = "", speed: str = "CONSTANT",
                        data_path: str = "location", **options: Any) -> None:
    """Same path (or Follow Path curve), constant or eased speed (keyanim.retime_by_arclength)."""
    run("retime_by_arclength", object=object, data_path=data_path, speed=speed, **options)


def path_restore(object: "str | bpy.types.Object" = "", data_path: str = "location") -> None:
    """Put back the keys (or Evaluation Time) KeyAnim replaced on the path (keyanim.path_restore)."""
    run("path_restore", object=object, data_path=data_path)


def path_speed_graph(object: "str | bpy.types.Object" = "", data_path: str = "location") -> None:
    """Draw the speed along the path into the panel's graph (keyanim.path_speed_graph)."""
    run("path_speed_graph", object=object, data_path=data_path)
