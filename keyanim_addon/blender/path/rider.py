"""Follow Path riders: the curve time that moves one, its retime plan, and the switch to a keyed Offset Factor.

Fixed Position on: the keyed Offset Factor is retimed. Fixed Position off: the factor (eval_time - offset) /
path_duration (keys, Animate Path's Generator, drivers: path_follow) is moved onto a keyed Offset Factor by switching
that constraint to Fixed Position (switch_to_fixed, undone by unswitch_fixed), or onto the curve (path_curve).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable, NamedTuple, Optional

import bpy
import numpy as np

from .. import compat, keys
from ...core.path import arclength, blending
from . import follow as path_follow
from .channels import FRAME_TOL, RECIPE_RETIME, Channels, backup_name, read_channels

FOLLOW_SAMPLES = 2049
RECIPE_FOLLOW = "keyanim_follow"


class FollowPath(NamedTuple):
    """A Follow Path rider to retime through its constraint's offset factor.

    `factor(frames)` is the curve-time factor the constraint uses now: the keyed offset factor (Fixed Position),
    or (eval_time - offset) / path_duration of the curve's path animation (Fixed Position off, to be switched on).
    `exact`: channels.sources[0] reproduces that factor exactly, so a part of the range can be retimed.
    """

    channels: Channels
    con: bpy.types.Constraint
    factor: Callable[[np.ndarray], np.ndarray]
    switch: bool = False
    exact: bool = True
    note: str = ""


def constraint_path(con: bpy.types.Constraint, prop: str) -> str:
    return f'constraints["{bpy.utils.escape_identifier(con.name)}"].{prop}'


def affine(data: keys.KeyData, scale: float, shift: float) -> keys.KeyData:
    """The keys of `data` with every value v mapped to scale·v + shift (exact for Blender's interpolations)."""
    def map_(arr: np.ndarray) -> np.ndarray:
        out = arr.copy()
        out[:, 1] = scale * out[:, 1] + shift
        return out
    enums = {k: list(v) for k, v in data.enums.items()}
    for side in ("handle_left_type", "handle_right_type"):   # the handles as they are, never recomputed
        enums[side] = ["FREE"] * len(data)
    return replace(data, co=map_(data.co), handle_left=map_(data.handle_left), handle_right=map_(data.handle_right),
                   enums=enums,
                   floats={k: v.copy() for k, v in data.floats.items()})


def _modifiers(fcurve: bpy.types.FCurve) -> bool:
    """Whether an F-modifier acts on the F-curve (muted ones do not: a retime onto Evaluation Time mutes them)."""
    return any(not m.mute for m in fcurve.modifiers)


def _path_time(context: bpy.types.Context, obj: bpy.types.Object, con: bpy.types.Constraint) -> FollowPath:
    """Fixed Position off: the factor (eval_time - offset) / path_duration as Blender's constraint evaluates it.

    A driver on Evaluation Time or on the offset overrides its keys: it is evaluated per frame (8 samples a frame,
    through the depsgraph, so what the user sees), and only the whole range can then be retimed.
    """
    curve = con.target.data
    if not isinstance(curve, bpy.types.Curve):
        raise ValueError(f"Follow Path {con.name!r}: its target {con.target.name!r} is not a curve")
    duration = float(curve.path_duration)
    if not duration > 0:
        raise ValueError(f"Follow Path {con.name!r}: the curve's path duration is {duration:g} frames")
    offset_path = constraint_path(con, "offset")
    eval_drv, offset_drv = path_follow.driver(curve, "eval_time"), path_follow.driver(obj, offset_path)
    eval_fc = None if eval_drv is not None else compat.find_fcurve(curve, "eval_time", 0)
    offset_fc = None if offset_drv is not None else compat.find_fcurve(obj, offset_path, 0)
    eval_fc = eval_fc if eval_fc is not None and not eval_fc.mute and (len(eval_fc.keyframe_points) or _modifiers(eval_fc)) else None
    offset_fc = offset_fc if offset_fc is not None and not offset_fc.mute and (len(offset_fc.keyframe_points) or _modifiers(offset_fc)) else None
    driven = eval_drv is not None or offset_drv is not None
    if eval_fc is None and offset_fc is None and not driven:
        raise ValueError(f"Follow Path {con.name!r} (Fixed Position off): the curve {curve.name!r} has no path "
                         "animation (Evaluation Time not keyed, see Animate Path) and the offset is not keyed")
    eval_const, offset_const = float(curve.eval_time), float(con.offset)
    cyclic = path_follow.is_cyclic(curve)
    clamp = curve.use_path_clamp and not cyclic
    scene = context.scene
    if driven:
        reads = [lambda d: float(curve.evaluated_get(d).eval_time),
                 lambda d: float(obj.evaluated_get(d).constraints[con.name].offset)]
        grid, (e_s, o_s) = path_follow.sampled_values(context, reads, scene.frame_start, scene.frame_end)
        for drv, what in ((eval_drv, f"{curve.name!r} Evaluation Time"), (offset_drv, f"{con.name!r} Offset")):
            if drv is not None:     # is_valid is only known once Blender has tried to evaluate it
                path_follow.check_driver(drv, what)

    def raw(frames: np.ndarray) -> np.ndarray:
        frames = np.asarray(frames, dtype=np.float64)
        if driven:
            return (np.interp(frames, grid, e_s) - np.interp(frames, grid, o_s)) / duration
        e = keys.evaluate(eval_fc, frames) if eval_fc is not None else np.full(len(frames), eval_const)
        o = keys.evaluate(offset_fc, frames) if offset_fc is not None else np.full(len(frames), offset_const)
        return (e - o) / duration

    def factor(frames: np.ndarray) -> np.ndarray:
        t = raw(frames)
        return (np.clip(t, 0.0, 1.0) if clamp else t)[:, None]

    keyed = [] if driven else [fc for fc in (eval_fc, offset_fc) if fc is not None and len(fc.keyframe_points) >= 2]
    source, exact = None, False
    if len(keyed) == 1 and not _modifiers(keyed[0]) and (eval_fc is None or offset_fc is None) and not clamp:
        data = keys.read_keys(keyed[0])
        source = (affine(data, 1 / duration, -offset_const / duration) if keyed[0] is eval_fc
                  else affine(data, -1 / duration, eval_const / duration))
        exact = True
    if source is None:
        frames = [float(f) for fc in keyed for f in keys.read_keys(fc).frames]
        if frames:
            f0, f1 = min(frames), max(frames)
        else:
            # Path animation without keys (Animate Path's Generator, a driver): the frames the rider is on the curve
            # (a cyclic curve: the whole scene, the curve time wraps).
            f = np.linspace(scene.frame_start, scene.frame_end, 4 * (scene.frame_end - scene.frame_start) + 1)
            t = raw(f)
            sign = 1.0 if t[-1] >= t[0] else -1.0
            if np.any(np.diff(sign * t) < -1e-9):
                raise ValueError("the curve time goes back and forth over the scene's frames: retime each direction apart")
            inside = np.ones(len(t), bool) if cyclic else (t >= -1e-9) & (t <= 1 + 1e-9)
            if not np.any(inside) or not np.ptp(t) > 0:
                raise ValueError(f"the rider does not move along the curve within the scene's frames "
                                 f"{scene.frame_start}-{scene.frame_end}")
            st = sign * t
            if cyclic:
                f0, f1 = float(f[0]), float(f[-1])
            else:
                lo, hi = max(st[0], min(sign * 0.0, sign * 1.0)), min(st[-1], max(sign * 0.0, sign * 1.0))
                f0, f1 = float(np.interp(lo, st, f)), float(np.interp(hi, st, f))
        if not f1 > f0:
            raise ValueError(f"Follow Path {con.name!r}: the path animation spans no frames")
        v = factor(np.array([f0, f1]))[:, 0]
        slope = (v[1] - v[0]) / (f1 - f0)
        source = keys.hermite_keys([f0, f1], v, [slope, slope], interpolation=["LINEAR", "LINEAR"])
    channels = Channels(obj, constraint_path(con, "offset_factor"), [0], [], [source])
    note = "" if exact or keyed else f" (outside frames {f0:g}-{f1:g} it now rests where it is at those frames)"
    if driven:
        note += "; the driver's values over the scene were used: the rider no longer follows the driver"
    return FollowPath(channels, con, factor, switch=True, exact=exact, note=note)


def follow_path_offset(context: bpy.types.Context, object_name: str) -> Optional[FollowPath]:
    """The object's Follow Path to retime, if its location is not keyed.

    Fixed Position on: its keyed offset factor. Fixed Position off: the curve's path animation and the offset
    in frames, retimed by switching on Fixed Position with a keyed offset factor (ValueError if nothing moves it).
    """
    obj = bpy.data.objects.get(object_name) if object_name else context.active_object
    if obj is None:
        return None
    riding = [c for c in obj.constraints if c.type == "FOLLOW_PATH" and c.target is not None and not c.mute]
    if any(compat.find_fcurve(obj, "location", i) is not None for i in range(3)):
        if any(c.influence > 0 or compat.find_fcurve(obj, constraint_path(c, "influence"), 0) is not None
               for c in riding):
            raise ValueError(f"{obj.name!r} has keyed location and an active Follow Path: its world motion blends "
                             "both, which KeyAnim does not retime (mute the constraint or remove the location keys)")
        return None
    for con in riding:
        path_follow.check_influence(obj, con, constraint_path)
        if path_follow.driver(obj, constraint_path(con, "offset_factor")) is not None:
            raise ValueError(f"Follow Path {con.name!r}: its Offset Factor is driven, and the driver would override "
                             "retimed keys (remove the driver, or drive Evaluation Time with Fixed Position off)")
        if not con.use_fixed_location:
            return _path_time(context, obj, con)
        path = constraint_path(con, "offset_factor")
        if compat.find_fcurve(obj, path, 0) is None:
            continue
        channels = read_channels(context, obj.name, path, "retime")
        return FollowPath(channels, con, lambda f, c=channels.path: c.evaluate(np.asarray(f, dtype=np.float64)))
    return None


def sample_follow_path(context: bpy.types.Context, channels: Channels, con: bpy.types.Constraint,
                       factors: np.ndarray) -> np.ndarray:
    """World positions of the object at each offset factor (Fixed Position on and its F-curve muted meanwhile,
    everything restored)."""
    obj = channels.obj
    fcurve = compat.find_fcurve(obj, channels.data_path, 0)
    mute = fcurve.mute if fcurve is not None else False
    value, fixed, frame = con.offset_factor, con.use_fixed_location, context.scene.frame_current
    out = np.empty((len(factors), 3))
    # Setting offset_factor clamps to 0..1; keyed it is not clamped, and a cyclic curve wraps it (measured 1e-6).
    factors = path_follow.wrap(factors, path_follow.is_cyclic(con.target.data))
    try:
        if fcurve is not None:
            fcurve.mute = True
        con.use_fixed_location = True
        for i, factor in enumerate(factors):
            con.offset_factor = float(factor)
            context.view_layer.update()
            out[i] = obj.evaluated_get(context.evaluated_depsgraph_get()).matrix_world.translation
    finally:
        if fcurve is not None:
            fcurve.mute = mute
        con.use_fixed_location = fixed
        con.offset_factor = value
        context.scene.frame_set(frame)
    return out


def follow_path_plan(context: bpy.types.Context, follow: FollowPath,
                     frame_start: Optional[float], frame_end: Optional[float], speed: str, method: str,
                     speed_tolerance: float, position_tolerance: float, **profile
                     ) -> tuple[arclength.FittedMotion, float, float, float]:
    """Retimed offset-factor keys so the object moves along the curve with the speed profile."""
    channels, con = follow.channels, follow.con
    frames = channels.path.frames
    f0 = frames[0] if frame_start is None else float(frame_start)
    f1 = frames[-1] if frame_end is None else float(frame_end)
    if not f1 > f0 or f0 < frames[0] - FRAME_TOL or f1 > frames[-1] + FRAME_TOL:
        raise ValueError(f"frames {f0:g}..{f1:g} are empty or lie outside the keys ({frames[0]:g}..{frames[-1]:g})")
    f0, f1 = max(f0, frames[0]), min(f1, frames[-1])
    if not follow.exact and (f0 > frames[0] + FRAME_TOL or f1 < frames[-1] - FRAME_TOL):
        raise ValueError(f"with Fixed Position off KeyAnim retimes the whole path animation ({frames[0]:g}-"
                         f"{frames[-1]:g}); retime that first, then a part of it")
    offsets = follow.factor(np.linspace(f0, f1, 2001))[:, 0]
    what = "offset factor" if not follow.switch else "curve time"
    if not np.all(np.isfinite(offsets)):
        raise ValueError(f"the {what} is not a number between these frames")
    sign = 1.0 if offsets[-1] >= offsets[0] else -1.0
    if np.any(np.diff(sign * offsets) < -1e-9):
        raise ValueError(f"the {what} goes back and forth between these frames: retime each direction apart")
    lo, hi = sign * offsets[0], sign * offsets[-1]
    if not hi > lo:
        raise ValueError(f"the {what} does not change between these frames")
    if not path_follow.is_cyclic(con.target.data) and (offsets.min() < -1e-6 or offsets.max() > 1 + 1e-6):
        raise ValueError(f"the {what} runs from {offsets[0]:.4g} to {offsets[-1]:.4g}, past the ends of the open curve "
                         f"{con.target.name!r}, where Blender extends it in a straight line: retime the frames the "
                         "rider is on the curve (or make the curve cyclic)")
    q = np.linspace(lo, hi, FOLLOW_SAMPLES)
    positions = sample_follow_path(context, channels, con, sign * q)
    diagonal = float(np.linalg.norm(np.ptp(positions, axis=0)))
    if not diagonal > 0:
        raise ValueError("the object does not move along the curve between these frames")
    curve = arclength.Proxy(blending.catmull_rom_segments(q, positions), np.array([lo, hi]))
    motion = arclength.retime(curve, f0, f1, arclength.speed_profile(speed, f1 - f0, **profile), method,
                              span=(lo, hi), samples=max(4096, 2 * FOLLOW_SAMPLES))
    fit = arclength.fit_parameter(motion, speed_tol=speed_tolerance, position_tol=position_tolerance * diagonal)
    signed = arclength.FittedMotion(fit.frames, sign * fit.values, sign * fit.slopes_in, sign * fit.slopes_out,
                                    fit.speed_error, fit.position_error)
    return signed, f0, f1, diagonal


def switch_to_fixed(follow: FollowPath) -> str:
    """Switch the constraint to Fixed Position with a (new or reused) offset-factor F-curve; remember how to undo it."""
    obj, con = follow.channels.obj, follow.con
    path = follow.channels.data_path
    fcurve = compat.find_fcurve(obj, path, 0)
    record = {"constraint": con.name, "offset_factor": float(con.offset_factor),
              "had_action": obj.animation_data is not None and obj.animation_data.action is not None,
              "had_fcurve": fcurve is not None}
    if fcurve is not None:
        record["keys"] = keys.read_keys(fcurve).to_dict()
        record["mute"] = fcurve.mute
        if obj.get(RECIPE_RETIME) is not None:
            record["recipe"] = obj[RECIPE_RETIME].to_dict()
        # Backups of an earlier Fixed Position retime describe other keys now: the record restores these.
        store = obj.animation_data.action.get(keys.BACKUP_PROP)
        for stage in ("interpolate", "retime"):
            name = backup_name(obj, fcurve, stage)
            if store is not None and name in store:
                del store[name]
    else:
        fcurve = compat.ensure_fcurve(obj, path, 0)
    fcurve.mute = False
    con.use_fixed_location = True
    if obj.get(RECIPE_FOLLOW) is None:     # switched before (and back by hand): the first record is the original
        obj[RECIPE_FOLLOW] = record
    follow.channels.fcurves[:] = [fcurve]
    return (f"Follow Path {con.name!r} switched to Fixed Position, the motion of the curve's path animation "
            "moved onto a keyed Offset Factor")


def unswitch_fixed(obj: bpy.types.Object) -> bool:
    """Undo switch_to_fixed (after the offset-factor keys were restored): Fixed Position off, F-curve as before."""
    record = obj.get(RECIPE_FOLLOW)
    if record is None:
        return False
    record = record.to_dict()   # a plain copy: the IDProperty is freed by the del below
    con = obj.constraints.get(record["constraint"])
    if con is not None:
        path = constraint_path(con, "offset_factor")
        fcurve = compat.find_fcurve(obj, path, 0)
        if fcurve is not None:
            if record["had_fcurve"]:
                keys.write_keys(fcurve, keys.KeyData.from_dict(record["keys"]))
                fcurve.mute = bool(record["mute"])
                if "recipe" in record:
                    obj[RECIPE_RETIME] = record["recipe"]
            else:
                compat.remove_fcurve(obj, fcurve)
        con.use_fixed_location = False
        con.offset_factor = float(record["offset_factor"])
    del obj[RECIPE_FOLLOW]
    anim = obj.animation_data
    if not record["had_action"] and anim is not None and anim.action is not None:
        action = anim.action
        store = action.get(keys.BACKUP_PROP)
        if not len(compat.fcurves(obj)) and (store is None or not len(store)):
            if len(anim.drivers):       # the user's drivers live on the animation data too: keep them
                anim.action = None
            else:
                obj.animation_data_clear()
            if action.users == 0:
                bpy.data.actions.remove(action)
    return True
