"""Deformation quality from Python (course section 9): check a deformed mesh frame by frame for flipped, collapsed
and self-intersecting faces, and subdivide a mesh where a deformation needs more vertices."""

from __future__ import annotations

from typing import Any

import bpy

from ..blender import deform_quality as bq
from .common import run, target_object

__all__ = ["check_deformation", "refine_for_deformation"]


def check_deformation(object: "str | bpy.types.Object" = "", frame_start: int = 1, frame_end: int = 250,
                      **options: Any) -> dict:
    """Check an object's evaluated mesh over frame_start..frame_end (keyanim.check_deformation; options:
    min_area_ratio, intersections, compare_bvh, budget, mark). Returns {"lines": report lines, "frames": {frame:
    {"flipped": faces, "collapsed": faces, "intersecting": triangle pairs}} for the frames with problems}."""
    run("check_deformation", object=object, frame_start=frame_start, frame_end=frame_end, **options)
    obj = target_object(object)
    counts = obj.get(bq.COUNTS_KEY, {})
    frames = {int(f): {k: int(v) for k, v in c.items()} for f, c in counts.items()}
    return {"lines": bq.stored_summary(obj), "frames": frames}


def refine_for_deformation(object: "str | bpy.types.Object" = "", tolerance: float = 0.01, **options: Any) -> str:
    """Subdivide the mesh where its modifier stack bends it until the deformed mesh is within `tolerance` of the
    exactly deformed surface (keyanim.refine_for_deformation; options: max_vertices, compare_uniform). Destructive:
    the mesh becomes triangles (one undo step). Returns the report line."""
    run("refine_for_deformation", object=object, tolerance=tolerance, **options)
    return bpy.context.scene.keyanim.last_report if hasattr(bpy.context.scene, "keyanim") else ""
