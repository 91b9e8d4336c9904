"""What moves a Follow Path rider besides keys: drivers, a cyclic curve, the constraint's influence.

Helpers of the Follow Path retime (path_rider, path_curve), each about one thing Blender does to a rider.
"""

from __future__ import annotations

from typing import Optional

import bpy
import numpy as np

from .. import compat

DRIVER_SAMPLES_PER_FRAME = 8


def driver(id_data: bpy.types.ID, data_path: str) -> Optional[bpy.types.FCurve]:
    """The unmuted driver on `data_path` of `id_data` (drivers override its action F-curve), or None."""
    anim = id_data.animation_data
    found = anim.drivers.find(data_path) if anim is not None else None
    return found if found is not None and not found.mute else None


def check_driver(fcurve: bpy.types.FCurve, what: str) -> None:
    """ValueError if Blender cannot evaluate the driver (its value then is 0, not what the user meant)."""
    if not fcurve.driver.is_valid:
        raise ValueError(f"the driver on {what} is invalid (a Python expression with auto-run off, or a broken "
                         "variable), so its value is unknown: fix it or enable Auto Run Python Scripts")


def is_cyclic(curve: bpy.types.Curve) -> bool:
    """Blender builds the path from the first spline: a cyclic one wraps the curve time past its ends."""
    return any(s.use_cyclic_u for s in curve.splines[:1])


def wrap(factors: np.ndarray, cyclic: bool) -> np.ndarray:
    """The factor Blender evaluates: the fractional part on a cyclic curve (where_on_path wraps), else as is."""
    factors = np.asarray(factors, dtype=np.float64)
    return factors - np.floor(factors) if cyclic else factors


def check_influence(obj: bpy.types.Object, con: bpy.types.Constraint, path_of) -> None:
    """ValueError if the influence is keyed or driven: the blend would change the rider's speed over time."""
    path = path_of(con, "influence")
    keyed = compat.find_fcurve(obj, path, 0)
    if (keyed is not None and not keyed.mute and (len(keyed.keyframe_points) or len(keyed.modifiers))) or \
            driver(obj, path) is not None:
        raise ValueError(f"Follow Path {con.name!r}: its influence is animated, so the rider's speed also depends "
                         "on the blend with its own location; KeyAnim retimes a constant influence only")


def sampled_values(context: bpy.types.Context, reads: list, f0: float, f1: float) -> tuple[np.ndarray, list]:
    """Frames f0..f1 (8 per frame) and, for each read(depsgraph) -> float, its evaluated value there (frame restored)."""
    scene = context.scene
    current, sub = scene.frame_current, scene.frame_subframe
    frames = np.linspace(f0, f1, int(round((f1 - f0) * DRIVER_SAMPLES_PER_FRAME)) + 1)
    values = [np.empty(len(frames)) for _ in reads]
    try:
        for i, f in enumerate(frames):
            whole = int(np.floor(f))
            scene.frame_set(whole, subframe=float(f - whole))
            depsgraph = context.evaluated_depsgraph_get()
            for out, read in zip(values, reads):
                out[i] = read(depsgraph)
    finally:
        scene.frame_set(current, subframe=sub)
    return frames, values
