"""The foundation of the API: the extension's version, objects by name, F-curves and their keys."""

from __future__ import annotations

from typing import Optional, Sequence

import bpy
import numpy as np

from ..blender import compat, keys

__all__ = ["version", "resolve_object", "fcurves", "read_keys", "write_hermite_keys", "evaluate"]


def version() -> tuple[int, int, int]:
    """The version of the enabled KeyAnim extension."""
    from .. import VERSION

    return VERSION


def resolve_object(obj: "str | bpy.types.Object") -> bpy.types.Object:
    """An object given by name or as itself; ValueError if there is none."""
    if isinstance(obj, bpy.types.Object):
        return obj
    found = bpy.data.objects.get(obj)
    if found is None:
        raise ValueError(f"no object named {obj!r}")
    return found


def fcurves(id_data: "str | bpy.types.ID") -> list[bpy.types.FCurve]:
    """The F-curves that animate an ID (an object name is looked up), on every Blender version."""
    target = resolve_object(id_data) if isinstance(id_data, str) else id_data
    return list(compat.fcurves(target))


def read_keys(id_data: "str | bpy.types.ID", data_path: str, index: int = 0) -> keys.KeyData:
    """The keys of one F-curve, as arrays (frames, values, handles, interpolation, easing)."""
    target = resolve_object(id_data) if isinstance(id_data, str) else id_data
    fcurve = compat.find_fcurve(target, data_path, index)
    if fcurve is None:
        raise ValueError(f"{target.name!r} has no F-curve {data_path}[{index}]")
    return keys.read_keys(fcurve)


def write_hermite_keys(
    id_data: "str | bpy.types.ID",
    data_path: str,
    index: int,
    frames: Sequence[float],
    values: Sequence[float],
    slopes: Sequence[float],
    slopes_out: Optional[Sequence[float]] = None,
) -> bpy.types.FCurve:
    """Key `data_path[index]` with the cubic Hermite through (frame, value, slope), exactly, as Bézier keys."""
    target = resolve_object(id_data) if isinstance(id_data, str) else id_data
    data = keys.hermite_keys(frames, values, slopes, slopes_out)
    fcurve = compat.ensure_fcurve(target, data_path, index)
    keys.write_keys(fcurve, data)
    return fcurve


def evaluate(fcurve: bpy.types.FCurve, frames: Sequence[float]) -> np.ndarray:
    """Blender's own evaluation of an F-curve at the given (sub)frames."""
    return keys.evaluate(fcurve, np.asarray(frames, dtype=np.float64))
