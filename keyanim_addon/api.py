"""KeyAnim's Python API for the console and for scripts: `import keyanim` once the extension is enabled.

Everything here takes explicit arguments (object names or IDs, data paths, frames) and needs no UI
context. Features add their entry points below the foundation's.
"""

from __future__ import annotations

import sys
from typing import Optional, Sequence

import bpy
import numpy as np

from .blender import compat, keys

ALIAS = "keyanim"


def version() -> tuple[int, int, int]:
    """The version of the enabled KeyAnim extension."""
    from . import VERSION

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


def add_deformer(obj: "str | bpy.types.Object", kind: str, **options) -> bpy.types.Modifier:
    """Add a KeyAnim TAPER/TWIST/BEND modifier via keyanim.add_deformer (options as its properties); returns it."""
    target = resolve_object(obj)
    bpy.ops.keyanim.add_deformer(type=kind, object_name=target.name, **options)  # RuntimeError on bad input
    return target.modifiers.active


def deformer_input_path(modifier: bpy.types.Modifier, name: str) -> str:
    """Data path of a KeyAnim deformer input (e.g. "Factor") on its object, to key it with a kinegraph."""
    from .blender import nodetree

    return nodetree.input_path(modifier, name)


def apply_kinegraph(id_name: str, data_path: str, kind: str, index: int = -1, samples=None, **options) -> None:
    """Run keyanim.apply_kinegraph on an explicit target; samples=(T, alpha) for SKETCHED; RuntimeError on bad input."""
    if samples is not None:
        options["sketch"] = [{"name": "", "t": float(t), "a": float(a)} for t, a in zip(*samples)]
    bpy.ops.keyanim.apply_kinegraph(object=id_name, data_path=data_path, index=index, kind=kind, **options)


def remove_kinegraph(id_name: str, data_path: str, index: int = -1, **options) -> None:
    """Run keyanim.remove_kinegraph (restores the original keys) on an explicit target."""
    bpy.ops.keyanim.remove_kinegraph(object=id_name, data_path=data_path, index=index, **options)


def rotation_interpolation(obj: str, mode: str = "SLERP", bone: str = "", **options) -> None:
    """Run keyanim.rotation_interpolation (EULER, AXIS_FIXED, AXIS_THEN_ANGLE, NLERP, SLERP, SQUAD) on an object or pose bone."""
    bpy.ops.keyanim.rotation_interpolation(object=obj, bone=bone, mode=mode, **options)


def convert_rotation_mode(obj: str, rotation_mode: str, bone: str = "", **options) -> None:
    """Run keyanim.convert_rotation_mode: the same motion in another rotation mode (Euler-filtered)."""
    bpy.ops.keyanim.convert_rotation_mode(object=obj, bone=bone, rotation_mode=rotation_mode, **options)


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
    from .blender import nodetree

    mod = obj.modifiers[modifier]
    return mod[nodetree.input_identifier(mod.node_group, "Cage")]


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


def bake_spring(obj: str, frame_start: int, frame_end: int, **options) -> None:
    """Replace an object's keyed location by a spring-mass-damper follow-through of it (keyanim.bake_spring)."""
    bpy.ops.keyanim.bake_spring(object_name=obj, frame_start=frame_start, frame_end=frame_end, **options)


def squash_stretch(obj: str, frame_start: int, frame_end: int, axis: str = "Z", **options) -> None:
    """Key a volume-keeping squash and stretch from the keyed motion (keyanim.squash_stretch); axis X, Y, Z
    scales the object, axis MOTION keys a "KeyAnim Squash" modifier along the velocity."""
    bpy.ops.keyanim.squash_stretch(object_name=obj, frame_start=frame_start, frame_end=frame_end, axis=axis,
                                   **options)


def restore_motion(obj: str) -> None:
    """Undo an IK, spring, particle or squash bake: the original keys back, a squash modifier removed."""
    bpy.ops.keyanim.restore_motion(object_name=obj)


def add_image_morph(method: str, source_image: str, target_image: str, **options) -> bpy.types.Node:
    """Run keyanim.add_image_morph (FEATURE, MESH, DISSOLVE; rig= or spec_path=, frames=...); returns the group node."""
    from .blender import compat

    bpy.ops.keyanim.add_image_morph(method=method, source_image=source_image, target_image=target_image, **options)
    tree = compat.compositor_tree(bpy.context.scene)
    return tree.nodes[f"KeyAnim {dict(FEATURE='Feature Morph', MESH='Mesh Morph', DISSOLVE='Cross Dissolve')[method]}"]


def morph_spec(rig: "str | bpy.types.Object") -> dict:
    """The morph JSON (pixels, origin top-left, y down) of a feature or mesh rig, as scripts/morph.py reads it."""
    from .blender.morph import rig as morph_rig

    return morph_rig.spec_json(resolve_object(rig))


def interpolate_path(obj: str, mode: str = "CATMULL_ROM", data_path: str = "location", **options) -> None:
    """Run keyanim.interpolate_path: re-key a vector property through its keys with one of the course's blendings."""
    bpy.ops.keyanim.interpolate_path(object=obj, data_path=data_path, mode=mode, **options)


def retime_by_arclength(obj: str, speed: str = "CONSTANT", data_path: str = "location", **options) -> None:
    """Run keyanim.retime_by_arclength: same path (or Follow Path curve), constant or eased speed."""
    bpy.ops.keyanim.retime_by_arclength(object=obj, data_path=data_path, speed=speed, **options)


def register() -> None:
    sys.modules[ALIAS] = sys.modules[__name__]


def unregister() -> None:
    if sys.modules.get(ALIAS) is sys.modules[__name__]:
        del sys.modules[ALIAS]
