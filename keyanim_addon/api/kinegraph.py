"""Kinegraphs from Python: retime a property's keys with a motion profile, undo it, and the Kinegraph panel's
presets and preview. A sketch is a list of (t, value) pairs, t and value in 0..1."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import bpy

from .common import run

__all__ = ["apply_kinegraph", "remove_kinegraph", "kinegraph_preset", "kinegraph_preview"]


def apply_kinegraph(object: "str | bpy.types.ID" = "", data_path: str = "", kind: str = "EASE_IN_OUT",
                    index: int = -1, sketch: Optional[Sequence[tuple[float, float]]] = None,
                    **options: Any) -> None:
    """Apply a kinegraph to `data_path[index]` of an ID (keyanim.apply_kinegraph; index -1: every channel);
    kind SKETCHED takes sketch=[(t, value), ...]."""
    if sketch is not None:
        options["sketch"] = sketch
    run("apply_kinegraph", object=object, data_path=data_path, index=index, kind=kind, **options)


def remove_kinegraph(object: "str | bpy.types.ID" = "", data_path: str = "", index: int = -1,
                     **options: Any) -> None:
    """Remove the kinegraphs of `data_path[index]` and restore the original keys (keyanim.remove_kinegraph)."""
    run("remove_kinegraph", object=object, data_path=data_path, index=index, **options)


def kinegraph_preset(preset: str) -> None:
    """Set the Kinegraph panel's settings to a preset (keyanim.kinegraph_preset)."""
    run("kinegraph_preset", preset=preset)


def kinegraph_preview() -> None:
    """Redraw the Kinegraph panel's preview picture (keyanim.kinegraph_preview)."""
    run("kinegraph_preview")
