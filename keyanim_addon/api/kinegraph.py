"""Kinegraphs from Python: retime a property's keys with a motion profile, and undo it."""

from __future__ import annotations

import bpy

__all__ = ["apply_kinegraph", "remove_kinegraph"]


def apply_kinegraph(id_name: str, data_path: str, kind: str, index: int = -1, samples=None, **options) -> None:
    """Run keyanim.apply_kinegraph on an explicit target; samples=(T, alpha) for SKETCHED; RuntimeError on bad input."""
    if samples is not None:
        options["sketch"] = [{"name": "", "t": float(t), "a": float(a)} for t, a in zip(*samples)]
    bpy.ops.keyanim.apply_kinegraph(object=id_name, data_path=data_path, index=index, kind=kind, **options)


def remove_kinegraph(id_name: str, data_path: str, index: int = -1, **options) -> None:
    """Run keyanim.remove_kinegraph (restores the original keys) on an explicit target."""
    bpy.ops.keyanim.remove_kinegraph(object=id_name, data_path=data_path, index=index, **options)
