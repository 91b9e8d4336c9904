"""Deformation from Python: Barr deformers (taper, twist, bend), Bernstein FFD and extended FFD cages."""

from __future__ import annotations

from typing import Sequence

import bpy

from .common import resolve_object

__all__ = ["add_deformer", "deformer_input_path", "add_ffd", "add_effd"]


def add_deformer(obj: "str | bpy.types.Object", kind: str, **options) -> bpy.types.Modifier:
    """Add a KeyAnim TAPER/TWIST/BEND modifier via keyanim.add_deformer (options as its properties); returns it."""
    target = resolve_object(obj)
    bpy.ops.keyanim.add_deformer(type=kind, object_name=target.name, **options)  # RuntimeError on bad input
    return target.modifiers.active


def deformer_input_path(modifier: bpy.types.Modifier, name: str) -> str:
    """Data path of a KeyAnim deformer input (e.g. "Factor") on its object, to key it with a kinegraph."""
    from ..blender import nodetree

    return nodetree.input_path(modifier, name)


def add_ffd(obj: "str | bpy.types.Object", resolution: Sequence[int] = (4, 4, 4), **options) -> bpy.types.Object:
    """Run keyanim.add_ffd (Bernstein FFD) on an object or comma-separated names; returns the cage to edit or key."""
    name = obj if isinstance(obj, str) else obj.name
    u, v, w = resolution
    bpy.ops.keyanim.add_ffd(object=name, resolution_u=u, resolution_v=v, resolution_w=w, **options)
    return _cage_of(resolve_object(name.split(",")[0].strip()), "KeyAnim FFD")


def add_effd(obj: "str | bpy.types.Object", shape: str = "CYLINDER", **options) -> bpy.types.Object:
    """Run keyanim.add_effd (extended FFD, CYLINDER or JOINED) on an object or names; returns the cage."""
    name = obj if isinstance(obj, str) else obj.name
    bpy.ops.keyanim.add_effd(object=name, shape=shape, **options)
    return _cage_of(resolve_object(name.split(",")[0].strip()), "KeyAnim EFFD")


def _cage_of(obj: bpy.types.Object, modifier: str) -> bpy.types.Object:
    """The cage object a KeyAnim FFD/EFFD modifier reads."""
    from ..blender import nodetree

    mod = obj.modifiers[modifier]
    return mod[nodetree.input_identifier(mod.node_group, "Cage")]
