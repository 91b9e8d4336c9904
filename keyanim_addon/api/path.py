"""Paths from Python: blend a vector property through its keys, retime it by arc length."""

from __future__ import annotations

import bpy

__all__ = ["interpolate_path", "retime_by_arclength"]


def interpolate_path(obj: str, mode: str = "CATMULL_ROM", data_path: str = "location", **options) -> None:
    """Run keyanim.interpolate_path: re-key a vector property through its keys with one of the course's blendings."""
    bpy.ops.keyanim.interpolate_path(object=obj, data_path=data_path, mode=mode, **options)


def retime_by_arclength(obj: str, speed: str = "CONSTANT", data_path: str = "location", **options) -> None:
    """Run keyanim.retime_by_arclength: same path (or Follow Path curve), constant or eased speed."""
    bpy.ops.keyanim.retime_by_arclength(object=obj, data_path=data_path, speed=speed, **options)
