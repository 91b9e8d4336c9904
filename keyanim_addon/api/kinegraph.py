"""Kinegraphs from Python: retime a property's keys with a motion profile, undo it, and the Kinegraph panel's
presets and preview. A sketch is a list of (t, value) pairs, t and value in 0..1."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import bpy

from ..blender import compat
from .common import run

__all__ = ["apply_kinegraph", "remove_kinegraph", "kinegraph_preset", "kinegraph_preview"]


def apply_kinegraph(object: "str | bpy.types.ID" = "", data_path: str = "", kind: str = "EASE_IN_OUT",
                    index: int = -1, sketch: Optional[Sequence[tuple[float, float]]] = None,
                    **options: Any) -> list[bpy.types.FCurve]:
    """Apply a kinegraph to `data_path[index]` of an ID (keyanim.apply_kinegraph; index -1: every channel);
    kind SKETCHED takes sketch=[(t, value), ...]. Returns the re-keyed F-curves (none listed for the selected keys
    of an editor, object="")."""
    if sketch is not None:
        options["sketch"] = sketch
    run("apply_kinegraph", object=object, data_path=data_path, index=index, kind=kind, **options)
    return _curves(object, options.get("id_type", "OBJECT"), data_path, index)


def remove_kinegraph(object: "str | bpy.types.ID" = "", data_path: str = "", index: int = -1,
                     **options: Any) -> list[bpy.types.FCurve]:
    """Remove the kinegraphs of `data_path[index]` and restore the original keys (keyanim.remove_kinegraph);
    returns the F-curves."""
    run("remove_kinegraph", object=object, data_path=data_path, index=index, **options)
    return _curves(object, options.get("id_type", "OBJECT"), data_path, index)


def _curves(object: "str | bpy.types.ID", id_type: str, data_path: str, index: int) -> list[bpy.types.FCurve]:
    """The F-curves of `data_path[index]` (index -1: all) on an explicit target; none for the editor's selection."""
    if not object:
        return []
    from ...operators.kinegraph import resolve_id

    id_data = object if isinstance(object, bpy.types.ID) else resolve_id(id_type, object)
    return [fc for fc in compat.fcurves(id_data) if fc.data_path == data_path and index in (-1, fc.array_index)]


def kinegraph_preset(preset: str) -> None:
    """Set the Kinegraph panel's settings to a preset (keyanim.kinegraph_preset)."""
    run("kinegraph_preset", preset=preset)


def kinegraph_preview() -> None:
    """Redraw the Kinegraph panel's preview picture (keyanim.kinegraph_preview)."""
    run("kinegraph_preview")
