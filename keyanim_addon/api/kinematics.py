"""Kinematics from Python: Denavit-Hartenberg chains and IK baked into joint keys."""

from __future__ import annotations

from typing import Optional

import bpy

__all__ = ["add_dh_chain", "bake_ik"]


def add_dh_chain(name: str = "DH Chain", preset: str = "PLANAR3", table: Optional[list] = None,
                 **options) -> bpy.types.Object:
    """A DH armature via keyanim.add_dh_chain (table: rows of kind/theta/d/a/alpha/min/max); returns it."""
    import json

    extra = {"preset": "CUSTOM", "table": json.dumps(table)} if table is not None else {"preset": preset}
    bpy.ops.keyanim.add_dh_chain(name=name, **extra, **options)  # RuntimeError on bad input
    return bpy.context.view_layer.objects.active


def bake_ik(armature: str, target: str, frame_start: int, frame_end: int, **options) -> None:
    """Bake IK of a DH armature toward a target into joint keys (keyanim.solve_ik_to_keys)."""
    bpy.ops.keyanim.solve_ik_to_keys(armature_name=armature, target=target, frame_start=frame_start,
                                     frame_end=frame_end, **options)
