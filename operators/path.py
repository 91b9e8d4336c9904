"""Path operators: re-interpolate a keyed vector property through its keys, and retime it by arc length.

Both read the keys as Blender stores them (core.blending.BlenderChannel evaluates them exactly), let the
core compute, and write native Bézier keys (keys.hermite_keys). Originals are backed up on the action
so that re-applying starts from them and keyanim.path_restore puts them back.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from typing import Callable, NamedTuple, Optional

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..keyanim_addon.blender import compat, keys
from ..keyanim_addon.core import arclength, blending
from . import path_curve, path_follow

RECIPE_INTERPOLATE = "keyanim_path"
RECIPE_RETIME = "keyanim_retime"
_FRAME_TOL = 1e-4
MAX_ID_NAME = 63

MODE_ITEMS = [
    ("LINEAR", "Linear", "Straight lines between keys, constant speed per segment"),
    ("SINE", "Sinusoidal", "Straight lines, easing in and out at every key (native SINE easing)"),
    ("QUADRATIC", "Quadratic", "Keys 0, 2, 4 ... are passed; the keys between are the control points C"),
    ("CUBIC", "Cubic", "Keys 0, 3, 6 ... are passed; the two keys between are the control points C and D"),
    ("HERMITE", "Hermite", "Through every key, tangent along previous to next key times (1 - tension)"),
    ("PARABOLIC", "Parabolic Blending", "Overhauser: blend the parabolas through neighbouring keys, in key time"),
    ("CATMULL_ROM", "Catmull-Rom", "Through every key; knots spaced uniformly, centripetally or by chord length"),
    ("BEZIER", "Bézier", "One Bézier curve with all keys as its control polygon (through first and last key)"),
    ("BSPLINE", "B-Spline", "Uniform cubic B-spline of the keys: from the first to the last key, near the others"),
]
PARAM_ITEMS = [
    ("UNIFORM", "Uniform", "Knot spacing 1 (α = 0)"),
    ("CENTRIPETAL", "Centripetal", "Knot spacing √chord (α = ½): no cusps or self-intersections"),
    ("CHORDAL", "Chordal", "Knot spacing = chord length (α = 1)"),
]
SPEED_ITEMS = [
    ("CONSTANT", "Constant", "Constant speed along the path"),
    ("EASE", "Ease Durations", "Accelerate over Ease In frames, cruise, decelerate over Ease Out frames"),
    ("KINEGRAPH", "Kinegraph", "Distance over time follows a kinegraph"),
]
METHOD_ITEMS = [
    ("GAUSS", "Gauss-Legendre", "Adaptive Gauss-Legendre integration of the speed (exact to ~1e-12)"),
    ("CHORDS", "Chords", "Accumulated chords over samples spread evenly along the path (course's method)"),
]
KINEGRAPH_ITEMS = [
    ("LINEAR", "Linear", ""), ("EASE_IN", "Ease In", ""), ("EASE_OUT", "Ease Out", ""),
    ("EASE_IN_OUT", "Ease In and Out", ""), ("SPLINE", "Spline", "Cubic with start slope m and end slope n"),
]
FOLLOW_TARGET_ITEMS = [
    ("RIDER", "Rider's Offset Factor", "Follow Path without Fixed Position: switch this constraint to Fixed Position "
     "and key its Offset Factor (the curve and its other riders unchanged)"),
    ("CURVE", "Curve's Evaluation Time", "Follow Path without Fixed Position: key the curve's Evaluation Time "
     "(moves every rider of the curve; its F-modifiers are muted)"),
]
SHAPE_ITEMS = [("QUADRATIC", "Quadratic", ""), ("SINE", "Sine", ""), ("CUBIC", "Cubic", "")]


@dataclass
class Channels:
    """The keyed channels of one vector property: F-curves, their source keys and exact evaluators."""

    obj: bpy.types.Object
    data_path: str
    indices: list[int]
    fcurves: list[bpy.types.FCurve]
    sources: list[keys.KeyData]

    @property
    def path(self) -> blending.KeyedPath:
        return blending.KeyedPath(tuple(_channel(k) for k in self.sources))


def _channel(data: keys.KeyData) -> blending.BlenderChannel:
    """The core evaluator of one F-curve's keys."""
    if len(data) < 2:
        raise ValueError(f"a path needs at least two keys per keyed channel, found {len(data)}")
    return blending.BlenderChannel(data.co, data.handle_left, data.handle_right,
                                   tuple(data.enums["interpolation"]), tuple(data.enums["easing"]))


def backup_name(obj: bpy.types.Object, fcurve: bpy.types.FCurve, stage: str) -> str:
    """Backup key of one F-curve for one stage ('interpolate' or 'retime').

    ID property names hold at most 63 bytes (a Follow Path offset factor on an object named 'Driven Offset' is 64):
    longer ones become a digest of the full name, still one per F-curve and stage.
    """
    name = f"{keys.fcurve_key(obj, fcurve)}|{stage}"
    if len(name.encode()) <= MAX_ID_NAME:
        return name
    return f"#{hashlib.sha1(name.encode()).hexdigest()}|{stage}"


def _stored(obj: bpy.types.Object, fcurve: bpy.types.FCurve, stage: str) -> Optional[keys.KeyData]:
    store = obj.animation_data.action.get(keys.BACKUP_PROP)
    name = backup_name(obj, fcurve, stage)
    return keys.KeyData.from_dict(store[name]) if store is not None and name in store else None


def read_channels(context: bpy.types.Context, object_name: str, data_path: str, stage: str) -> Channels:
    """The keyed channels of `data_path` on the object (its keys before this stage last ran); ValueError if none.

    stage "interpolate" starts from the user's original keys (its own backup, else a retime's backup);
    stage "retime" from the keys before the last retime (so re-applying is idempotent).
    """
    obj = bpy.data.objects.get(object_name) if object_name else context.active_object
    if obj is None:
        raise ValueError(f"no object named {object_name!r}" if object_name else "no active object")
    try:
        value = obj.path_resolve(data_path)
        size = 1 if isinstance(value, float) else len(value)
        float(value if isinstance(value, float) else value[0])
    except (ValueError, TypeError, AttributeError):
        raise ValueError(f"{obj.name!r} has no float vector property {data_path!r}") from None
    indices, curves, sources = [], [], []
    for index in range(size):
        fcurve = compat.find_fcurve(obj, data_path, index)
        if fcurve is None or len(fcurve.keyframe_points) == 0:
            continue
        indices.append(index)
        curves.append(fcurve)
        earlier = _stored(obj, fcurve, "retime") if stage == "interpolate" else None
        sources.append(_stored(obj, fcurve, stage) or earlier or keys.read_keys(fcurve))
    if not curves:
        raise ValueError(f"{obj.name!r} has no keys on {data_path}")
    return Channels(obj, data_path, indices, curves, sources)


def _diagonal(path: blending.KeyedPath, f0: float, f1: float) -> float:
    """Bounding-box diagonal of the path between two frames (dense samples plus the key frames)."""
    frames = path.frames
    f = np.concatenate([np.linspace(f0, f1, 4001), frames[(frames >= f0) & (frames <= f1)]])
    return float(np.linalg.norm(np.ptp(path.evaluate(f), axis=0)))


def _set_report(context: bpy.types.Context, text: str) -> None:
    if hasattr(context.scene, "keyanim"):
        context.scene.keyanim.last_report = text


def _write(channels: Channels, new: list[keys.KeyData], stage: str) -> None:
    """Back up each F-curve's source keys once for `stage`, then write its new keys."""
    action = channels.obj.animation_data.action
    if action.get(keys.BACKUP_PROP) is None:
        action[keys.BACKUP_PROP] = {}
    store = action[keys.BACKUP_PROP]
    for fcurve, source, data in zip(channels.fcurves, channels.sources, new):
        name = backup_name(channels.obj, fcurve, stage)
        if name not in store:
            store[name] = source.to_dict()
        keys.write_keys(fcurve, data)


def _forget(channels: Channels, stage: str) -> None:
    """Drop the backups of a stage (a new interpolation makes an older retime's backup stale)."""
    store = channels.obj.animation_data.action.get(keys.BACKUP_PROP)
    for fcurve in channels.fcurves:
        name = backup_name(channels.obj, fcurve, stage)
        if store is not None and name in store:
            del store[name]


class _Target:
    object: StringProperty(name="Object", description="Object to act on (empty: the active object)", default="")
    data_path: StringProperty(name="Data Path", description="Keyed float vector property", default="location")

    def invoke(self, context: bpy.types.Context, event) -> set[str]:
        """From the UI: fill in the active object."""
        if not self.object and context.active_object is not None:
            self.object = context.active_object.name
        return self.execute(context)


class KEYANIM_OT_interpolate_path(_Target, bpy.types.Operator):
    """Re-key a keyed vector property so it follows one of the course's interpolations through its keys"""

    bl_idname = "keyanim.interpolate_path"
    bl_label = "Interpolate Path"
    bl_options = {"REGISTER", "UNDO"}

    mode: EnumProperty(name="Mode", items=MODE_ITEMS, default="CATMULL_ROM")
    tension: FloatProperty(name="Tension", default=0.0, soft_min=-1.0, soft_max=1.0,
                           description="HERMITE: tangents scaled by 1 - tension (0: Catmull-Rom-like, 1: zero)")
    parametrization: EnumProperty(name="Parametrization", items=PARAM_ITEMS, default="CENTRIPETAL")
    error_bound: FloatProperty(name="Error Bound", default=1e-4, min=1e-8, max=0.1, precision=6,
                               description="BEZIER with more than 4 keys: fit error, fraction of the path's size")

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            channels = read_channels(context, self.object, self.data_path, "interpolate")
            path = channels.path
            frames = path.frames
            merged = any(len(s) != len(frames) for s in channels.sources)
            values = path.evaluate(frames)
            tol = self.error_bound * _diagonal(path, frames[0], frames[-1])
            segments = blending.path_segments(self.mode, frames, values, self.tension, self.parametrization, tol)
        except ValueError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        knots, kvalues, s_in, s_out = blending.key_slopes(segments)
        n = len(knots)
        interpolation = ["SINE"] * n if segments.easing == "SINE" else None
        easing = ["EASE_IN_OUT"] * n if segments.easing == "SINE" else None
        new = [keys.hermite_keys(knots, kvalues[:, j], s_in[:, j], s_out[:, j], interpolation, easing)
               for j in range(len(channels.fcurves))]
        _forget(channels, "retime")
        _write(channels, new, "interpolate")
        channels.obj.pop(RECIPE_RETIME, None)
        channels.obj[RECIPE_INTERPOLATE] = {"data_path": self.data_path, "mode": self.mode, "tension": self.tension,
                                            "parametrization": self.parametrization, "keys": n}
        text = (f"{channels.obj.name}: {self.data_path} {self.mode} through {len(frames)} keys -> {n} Bézier keys"
                + (" (channels keyed at different frames were merged)" if merged else ""))
        _set_report(context, text)
        self.report({"INFO"}, text)
        return {"FINISHED"}


def _join(base: keys.KeyData, new: keys.KeyData, f0: float, f1: float) -> keys.KeyData:
    """`base` with its keys in [f0, f1] replaced by `new`, the curve outside kept exactly (segments split there)."""
    base = replace(base, co=base.co.copy(), handle_left=base.handle_left.copy(), handle_right=base.handle_right.copy(),
                   enums={k: list(v) for k, v in base.enums.items()})
    new = replace(new, handle_left=new.handle_left.copy(), handle_right=new.handle_right.copy(),
                  enums={k: list(v) for k, v in new.enums.items()})
    frames = base.frames
    # Split from the original handles (both edges may fall in one segment) and keep only the outer side of each.
    right_before, left_before = base.handle_right.copy(), base.handle_left.copy()
    for edge, first in ((f0, True), (f1, False)):
        k = int(np.argmin(np.abs(frames - edge)))
        j = 0 if first else len(new) - 1
        if abs(frames[k] - edge) <= _FRAME_TOL:
            if first:
                new.handle_left[j] = base.handle_left[k]
            else:
                new.handle_right[j] = base.handle_right[k]
                new.enums["interpolation"][j] = base.enums["interpolation"][k]
                new.enums["easing"][j] = base.enums["easing"][k]
            continue
        if edge < frames[0] or edge > frames[-1]:
            continue
        i = int(np.searchsorted(frames, edge)) - 1
        kind = base.enums["interpolation"][i]
        if kind == "BEZIER":
            right, _, left, right_new, left_next = blending.split_blender_segment(
                base.co[i], right_before[i], left_before[i + 1], base.co[i + 1], edge)
            if first:
                base.handle_right[i] = right
            else:
                base.handle_left[i + 1] = left_next
            base.enums["handle_right_type"][i] = base.enums["handle_left_type"][i + 1] = "FREE"
            if base.enums["handle_left_type"][i] in ("AUTO", "AUTO_CLAMPED", "VECTOR"):
                base.enums["handle_left_type"][i] = "FREE"
            if base.enums["handle_right_type"][i + 1] in ("AUTO", "AUTO_CLAMPED", "VECTOR"):
                base.enums["handle_right_type"][i + 1] = "FREE"
            if first:
                new.handle_left[j] = left
            else:
                new.handle_right[j] = right_new
        elif kind != "LINEAR":
            raise ValueError(f"frame {edge:g} falls inside a {kind} segment, which cannot be split exactly: "
                             "start or end the retime on a key")
        if not first:
            new.enums["interpolation"][j] = kind
    return keys.splice_keys(base, new, f0 - _FRAME_TOL, f1 + _FRAME_TOL)


def retime_plan(channels: Channels, frame_start: Optional[float], frame_end: Optional[float], speed: str,
                method: str, speed_tolerance: float, position_tolerance: float, chord_samples: int = 0,
                **profile) -> tuple[arclength.FittedMotion, float, float, float]:
    """The fitted retimed motion, the frame range and the path's bbox diagonal (ValueError on bad input)."""
    path = channels.path
    frames = path.frames
    f0 = frames[0] if frame_start is None else float(frame_start)
    f1 = frames[-1] if frame_end is None else float(frame_end)
    if not (np.isfinite(f0) and np.isfinite(f1)) or not f1 > f0:
        raise ValueError(f"the frame range {f0:g}..{f1:g} is empty")
    if f0 < frames[0] - _FRAME_TOL or f1 > frames[-1] + _FRAME_TOL:
        raise ValueError(f"frames {f0:g}..{f1:g} lie outside the keys ({frames[0]:g}..{frames[-1]:g})")
    f0, f1 = max(f0, frames[0]), min(f1, frames[-1])
    diagonal = _diagonal(path, f0, f1)
    if not diagonal > 0:
        raise ValueError("the path does not move between these frames (all keys coincide)")
    proxy, proxy_error = arclength.hermite_proxy(path, f0, f1)
    if proxy_error > 1e-3 * position_tolerance * diagonal:
        raise ValueError(f"the keyed path is too rough to retime (stand-in off by {proxy_error:.2g})")
    samples = chord_samples or max(4096, int(8 * (f1 - f0)))
    motion = arclength.retime(proxy, f0, f1, arclength.speed_profile(speed, f1 - f0, **profile), method,
                              samples=samples)
    fit = arclength.fit_retimed(motion, speed_tol=speed_tolerance, position_tol=position_tolerance * diagonal)
    return fit, f0, f1, diagonal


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


def _constraint_path(con: bpy.types.Constraint, prop: str) -> str:
    return f'constraints["{bpy.utils.escape_identifier(con.name)}"].{prop}'


def _affine(data: keys.KeyData, scale: float, shift: float) -> keys.KeyData:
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
    offset_path = _constraint_path(con, "offset")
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
        source = (_affine(data, 1 / duration, -offset_const / duration) if keyed[0] is eval_fc
                  else _affine(data, -1 / duration, eval_const / duration))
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
    channels = Channels(obj, _constraint_path(con, "offset_factor"), [0], [], [source])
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
        if any(c.influence > 0 or compat.find_fcurve(obj, _constraint_path(c, "influence"), 0) is not None
               for c in riding):
            raise ValueError(f"{obj.name!r} has keyed location and an active Follow Path: its world motion blends "
                             "both, which KeyAnim does not retime (mute the constraint or remove the location keys)")
        return None
    for con in riding:
        path_follow.check_influence(obj, con, _constraint_path)
        if path_follow.driver(obj, _constraint_path(con, "offset_factor")) is not None:
            raise ValueError(f"Follow Path {con.name!r}: its Offset Factor is driven, and the driver would override "
                             "retimed keys (remove the driver, or drive Evaluation Time with Fixed Position off)")
        if not con.use_fixed_location:
            return _path_time(context, obj, con)
        path = _constraint_path(con, "offset_factor")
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
    if not f1 > f0 or f0 < frames[0] - _FRAME_TOL or f1 > frames[-1] + _FRAME_TOL:
        raise ValueError(f"frames {f0:g}..{f1:g} are empty or lie outside the keys ({frames[0]:g}..{frames[-1]:g})")
    f0, f1 = max(f0, frames[0]), min(f1, frames[-1])
    if not follow.exact and (f0 > frames[0] + _FRAME_TOL or f1 < frames[-1] - _FRAME_TOL):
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
        path = _constraint_path(con, "offset_factor")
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


class KEYANIM_OT_retime_by_arclength(_Target, bpy.types.Operator):
    """Retime a keyed path (or a Follow Path rider: its offset factor or its curve's path animation) so the object moves at constant or eased speed along it"""

    bl_idname = "keyanim.retime_by_arclength"
    bl_label = "Retime by Arc Length"
    bl_options = {"REGISTER", "UNDO"}

    speed: EnumProperty(name="Speed", items=SPEED_ITEMS, default="CONSTANT")
    ease_in_frames: FloatProperty(name="Ease In", default=10.0, min=0.0, description="EASE: frames of acceleration")
    ease_out_frames: FloatProperty(name="Ease Out", default=10.0, min=0.0, description="EASE: frames of deceleration")
    kinegraph: EnumProperty(name="Kinegraph", items=KINEGRAPH_ITEMS, default="EASE_IN_OUT",
                            description="KINEGRAPH: fraction of the path covered over normalized time")
    shape: EnumProperty(name="Ease Shape", items=SHAPE_ITEMS, default="SINE")
    slope_start: FloatProperty(name="Start Slope m", default=0.0)
    slope_end: FloatProperty(name="End Slope n", default=0.0)
    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="GAUSS")
    use_frame_range: BoolProperty(name="Use Frame Range", default=False,
                                  description="Retime only between Start and End (else the whole keyed range)")
    frame_start: FloatProperty(name="Start", default=1.0)
    frame_end: FloatProperty(name="End", default=250.0)
    speed_tolerance: FloatProperty(name="Speed Tolerance", default=0.005, min=1e-5, max=0.5, precision=4,
                                   description="Largest speed deviation from the profile, fraction of its peak speed")
    position_tolerance: FloatProperty(name="Position Tolerance", default=1e-4, min=1e-8, max=0.1, precision=6,
                                      description="Largest distance from the path, fraction of its bounding-box diagonal")
    chord_samples: IntProperty(name="Chord Samples", default=0, min=0,
                               description="CHORDS: samples along the path (0: 8 per frame, at least 4096)")
    follow_target: EnumProperty(name="Write On", items=FOLLOW_TARGET_ITEMS, default="RIDER",
                                description="Follow Path without Fixed Position: where the retimed curve time goes")

    def execute(self, context: bpy.types.Context) -> set[str]:
        start = self.frame_start if self.use_frame_range else None
        end = self.frame_end if self.use_frame_range else None
        try:
            follow = follow_path_offset(context, self.object) if self.data_path == "location" else None
            curve = None
            if self.follow_target == "CURVE":
                if follow is None or not follow.switch:
                    raise ValueError("Write On Curve's Evaluation Time needs a Follow Path rider without Fixed "
                                     "Position whose location is not keyed")
                curve = path_curve.check(follow.channels.obj, follow.con, _constraint_path(follow.con, "offset"))
            if follow is not None:
                channels = follow.channels
                fit, f0, f1, diagonal = follow_path_plan(
                    context, follow, start, end, self.speed, self.method, self.speed_tolerance,
                    self.position_tolerance, **self.profile_options())
            else:
                channels = read_channels(context, self.object, self.data_path, "retime")
                fit, f0, f1, diagonal = retime_plan(
                    channels, start, end, self.speed, self.method, self.speed_tolerance, self.position_tolerance,
                    self.chord_samples, **self.profile_options())
            new = [_join(source, keys.hermite_keys(fit.frames, fit.values[:, j], fit.slopes_in[:, j], fit.slopes_out[:, j]),
                         f0, f1) for j, source in enumerate(channels.sources)]
        except ValueError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        if curve is not None:
            path_curve.write_eval_time(curve, _affine(new[0], curve.path_duration, follow.con.offset))
            others = len(path_curve.riders(curve)) - 1
            switched = (f"keys on {curve.name!r} Evaluation Time"
                        + (f" (they move {others} other rider{'s' if others != 1 else ''} too)" if others else "")
                        + "; ")
        else:
            switched = switch_to_fixed(follow) + (follow.note or "") + "; " if follow is not None and follow.switch else ""
            _write(channels, new, "retime")
        channels.obj[RECIPE_RETIME] = {
            "data_path": channels.data_path, "speed": self.speed, "method": self.method, "frame_start": f0, "frame_end": f1,
            "ease_in_frames": self.ease_in_frames, "ease_out_frames": self.ease_out_frames, "kinegraph": self.kinegraph,
            "shape": self.shape, "keys": len(fit.frames), "speed_error": fit.speed_error,
            "follow_target": self.follow_target if follow is not None else "",
            "position_error": fit.position_error / diagonal,
        }
        text = (f"{channels.obj.name}: {switched}{self.speed} speed over frames {f0:g}-{f1:g} with {len(fit.frames)} keys"
                f"{' on the Follow Path offset' if channels.data_path != self.data_path and curve is None else ''}, "
                f"speed within {fit.speed_error:.3%}, path within {fit.position_error / diagonal:.1e} of its size")
        if fit.speed_error > self.speed_tolerance:
            text += f" (over the {self.speed_tolerance:.2%} bound: the CHORDS table is too coarse, use GAUSS or more samples)"
            self.report({"WARNING"}, text)
        else:
            self.report({"INFO"}, text)
        _set_report(context, text)
        return {"FINISHED"}

    def profile_options(self) -> dict:
        """Keyword arguments of core.arclength.speed_profile for this operator's settings."""
        return {"ease_in_frames": self.ease_in_frames, "ease_out_frames": self.ease_out_frames, "kind": self.kinegraph,
                "shape": self.shape, "m": self.slope_start, "n": self.slope_end}


class KEYANIM_OT_path_restore(_Target, bpy.types.Operator):
    """Put back the keys a KeyAnim path interpolation or retime replaced"""

    bl_idname = "keyanim.path_restore"
    bl_label = "Restore Path Keys"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        data_path = self.data_path
        obj = bpy.data.objects.get(self.object) if self.object else context.active_object
        curve = _retimed_curve(obj) if data_path == "location" else None
        if curve is not None:
            path_curve.restore_eval_time(curve)
            obj.pop(RECIPE_RETIME, None)
            self.report({"INFO"}, f"{obj.name}: restored the Evaluation Time of {curve.name!r}")
            return {"FINISHED"}
        if data_path == "location" and obj is not None and not any(
                compat.find_fcurve(obj, "location", i) is not None for i in range(3)):
            # A Follow Path rider: its retime lives on the constraint's offset factor.
            for con in obj.constraints:
                path = _constraint_path(con, "offset_factor")
                if con.type == "FOLLOW_PATH" and compat.find_fcurve(obj, path, 0) is not None:
                    data_path = path
                    break
        try:
            channels = read_channels(context, self.object, data_path, "interpolate")
        except ValueError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        action = channels.obj.animation_data.action
        restored = 0
        for fcurve in channels.fcurves:
            first = keys.restore_keys(fcurve, action, backup_name(channels.obj, fcurve, "interpolate"))
            later = (keys.restore_keys if not first else _drop)(fcurve, action, backup_name(channels.obj, fcurve, "retime"))
            restored += bool(first or later)
        if not restored:
            self.report({"ERROR"}, f"{channels.obj.name} has no KeyAnim path backup for {data_path}")
            return {"CANCELLED"}
        channels.obj.pop(RECIPE_INTERPOLATE, None)
        channels.obj.pop(RECIPE_RETIME, None)
        unswitched = unswitch_fixed(channels.obj) if channels.obj.get(RECIPE_FOLLOW) is not None else False
        self.report({"INFO"}, f"{channels.obj.name}: restored {restored} channels of {data_path}"
                              + (" (Follow Path back to Fixed Position off)" if unswitched else ""))
        return {"FINISHED"}


def _retimed_curve(obj: Optional[bpy.types.Object]) -> Optional[bpy.types.Curve]:
    """The curve whose Evaluation Time holds this rider's retime (and the record to undo it), if any."""
    if obj is None or obj.get(RECIPE_FOLLOW) is not None:
        return None
    for con in obj.constraints:
        if con.type == "FOLLOW_PATH" and con.target is not None and path_curve.RECIPE_CURVE in con.target.data:
            return con.target.data
    return None


def _drop(fcurve: bpy.types.FCurve, action: bpy.types.Action, name: str) -> bool:
    """Forget a backup without applying it (the earlier stage's backup was restored instead)."""
    store = action.get(keys.BACKUP_PROP)
    if store is not None and name in store:
        del store[name]
    return False


def _menu(self, context: bpy.types.Context) -> None:
    """Object > Animation: the path tools."""
    layout = self.layout
    layout.separator()
    layout.operator_menu_enum(KEYANIM_OT_interpolate_path.bl_idname, "mode", text="KeyAnim Interpolate Path")
    layout.operator_menu_enum(KEYANIM_OT_retime_by_arclength.bl_idname, "speed", text="KeyAnim Retime by Arc Length")
    layout.operator(KEYANIM_OT_path_restore.bl_idname, text="KeyAnim Restore Path Keys")




GRAPH_GROUP = ".KeyAnim Path Speed"
GRAPH_POINTS = 64


def speed_graph(obj: bpy.types.Object, data_path: str = "location") -> tuple[bpy.types.Node, float, float]:
    """Fill a Float Curve node with the object's speed over its keyed range (normalized to the peak).

    Speeds come from Blender's own evaluation of the F-curves, central differences over a quarter frame;
    returns the node, the peak speed and the relative spread (max - min) / max inside the range.
    """
    curves = [fc for fc in (compat.find_fcurve(obj, data_path, i) for i in range(len(obj.path_resolve(data_path))))
              if fc is not None and len(fc.keyframe_points) > 1]
    if not curves:
        raise ValueError(f"{obj.name!r} has no keys on {data_path}")
    frames = np.unique(np.concatenate([keys.read_keys(fc).frames for fc in curves]))
    t = np.linspace(frames[0], frames[-1], max(GRAPH_POINTS * 4, int(frames[-1] - frames[0]) * 4 + 1))
    positions = np.stack([keys.evaluate(fc, t) for fc in curves], axis=1)
    speed = arclength.measured_speed(t, positions)
    peak = float(speed.max()) or 1.0
    group = bpy.data.node_groups.get(GRAPH_GROUP) or bpy.data.node_groups.new(GRAPH_GROUP, "ShaderNodeTree")
    node = group.nodes.get(obj.name) or group.nodes.new("ShaderNodeFloatCurve")
    node.name = obj.name
    mapping = node.mapping
    curve = mapping.curves[0]
    while len(curve.points) > 2:
        curve.points.remove(curve.points[-1])
    x = np.linspace(0, 1, GRAPH_POINTS)
    y = np.interp(np.linspace(t[0], t[-1], GRAPH_POINTS), t, speed) / peak
    curve.points[0].location = (0.0, float(y[0]))
    curve.points[1].location = (1.0, float(y[-1]))
    for xi, yi in zip(x[1:-1], y[1:-1]):
        curve.points.new(float(xi), float(yi))
    for point in curve.points:
        point.handle_type = "VECTOR"
    mapping.use_clip = True
    mapping.clip_min_y, mapping.clip_max_y = 0.0, 1.0
    mapping.update()
    inner = speed[2:-2] if len(speed) > 8 else speed
    return node, peak, float((inner.max() - inner.min()) / peak)


class KEYANIM_OT_path_speed_graph(_Target, bpy.types.Operator):
    """Draw the object's speed over time in the KeyAnim Path panel"""

    bl_idname = "keyanim.path_speed_graph"
    bl_label = "Update Speed Graph"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = bpy.data.objects.get(self.object) if self.object else context.active_object
        if obj is None:
            self.report({"ERROR"}, f"no object named {self.object!r}" if self.object else "no active object")
            return {"CANCELLED"}
        try:
            _, peak, spread = speed_graph(obj, self.data_path)
        except (ValueError, TypeError, AttributeError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        obj["keyanim_speed"] = {"peak": peak, "spread": spread}
        self.report({"INFO"}, f"{obj.name}: peak speed {peak:.4g} per frame, spread {spread:.2%}")
        return {"FINISHED"}


_CLASSES = (KEYANIM_OT_interpolate_path, KEYANIM_OT_retime_by_arclength, KEYANIM_OT_path_restore,
            KEYANIM_OT_path_speed_graph)


def register() -> None:
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.VIEW3D_MT_object_animation.append(_menu)


def unregister() -> None:
    bpy.types.VIEW3D_MT_object_animation.remove(_menu)
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
