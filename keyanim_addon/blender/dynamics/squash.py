"""Squash and stretch along the motion: the velocity's direction in object space and the factor s keyed on
a "KeyAnim Squash" geometry-nodes modifier (nodes_squash), and removed again by keyanim.restore_motion."""

from __future__ import annotations

import bpy
import numpy as np

from ...core.kinematics import dh as kin
from ...core.dynamics import squash
from .. import compat, keys, nodetree
from . import squash_nodes as nodes_squash

RECIPE = "keyanim_squash"
GROUP = "KeyAnim Squash"
MIN_KEY_GAP = 0.02
"""Closest keys written (frames): Blender merges keys closer than 0.01 frame, which bent the curve there."""


def basis_matrices(obj: bpy.types.Object, frames: np.ndarray) -> np.ndarray:
    """The object's matrix_basis (F, 4, 4) at the (sub)frames, read by setting the scene's frame (restored)."""
    scene = bpy.context.scene
    current = (scene.frame_current, scene.frame_subframe)
    out = np.empty((len(frames), 4, 4))
    try:
        for k, f in enumerate(frames):
            whole = int(np.floor(f))
            scene.frame_set(whole, subframe=float(f - whole))
            out[k] = np.array(obj.matrix_basis)
    finally:
        scene.frame_set(current[0], subframe=current[1])
    return out


def object_directions(obj: bpy.types.Object, frames: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Unit motion directions (F, 3) in the object's own space: the parent-space velocity through the
    inverse of the object's rotation and scale at each frame, sign-consistent (core.squash.motion_directions)."""
    basis = basis_matrices(obj, frames)[:, :3, :3]
    local = np.linalg.solve(basis, velocity[:, :, None])[:, :, 0]
    return squash.motion_directions(local)


def bake(obj: bpy.types.Object, frames: np.ndarray, s: np.ndarray, directions: np.ndarray,
         tolerance: float) -> int:
    """Key Factor s and Direction on the object's "KeyAnim Squash" modifier (added if missing, keys of
    an earlier bake replaced) within `tolerance`; returns the number of keys per channel."""
    tk, vk, sk = kin.joint_keys(frames, np.column_stack([s, directions]), tolerance, MIN_KEY_GAP)
    modifier = nodes_squash.ensure_modifier(obj)
    channels = [(nodetree.input_path(modifier, "Factor"), 0)]
    channels += [(nodetree.input_path(modifier, "Direction"), i) for i in range(3)]
    for column, (path, index) in enumerate(channels):
        fcurve = compat.ensure_fcurve(obj, path, index, group=GROUP)
        keys.write_keys(fcurve, keys.hermite_keys(tk, vk[:, column], sk[:, column]))
    obj[RECIPE] = {"frame_start": float(frames[0]), "frame_end": float(frames[-1]), "modifier": modifier.name}
    obj.update_tag()
    return len(tk)


def remove(obj: bpy.types.Object) -> bool:
    """Remove the modifier a bake added and its F-curves; False if the object has none."""
    if RECIPE not in obj:
        return False
    name = obj[RECIPE].get("modifier", nodes_squash.MODIFIER_NAME)
    modifier = obj.modifiers.get(name)
    if modifier is not None:
        prefix = f'modifiers["{bpy.utils.escape_identifier(name)}"]'
        for fcurve in [f for f in compat.fcurves(obj) if f.data_path.startswith(prefix)]:
            compat.remove_fcurve(obj, fcurve)
        obj.modifiers.remove(modifier)
    del obj[RECIPE]
    return True
