"""Colours from Python: re-key a keyed colour in a colour model (Oklab, OkLCh, CIE Lab / LCh, HSV, HSL), restore it."""

from __future__ import annotations

import bpy

__all__ = ["interpolate_colour", "restore_colour"]


def interpolate_colour(obj: str, data_path: str, space: str = "OKLAB", hue: str = "SHORTER", **options) -> None:
    """Run keyanim.interpolate_colour on the colour `data_path` of the ID named `obj` (object, material, light,
    world or node group); options: kinegraph, shape, jump_at, tolerance (ΔE_OK), frame_start, frame_end.
    RuntimeError with the operator's message on bad input."""
    bpy.ops.keyanim.interpolate_colour(object=obj, data_path=data_path, space=space, hue=hue, **options)


def restore_colour(obj: str, data_path: str) -> None:
    """Run keyanim.restore_colour: put back the colour keys keyanim.interpolate_colour replaced."""
    bpy.ops.keyanim.restore_colour(object=obj, data_path=data_path)
