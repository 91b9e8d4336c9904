"""Path operators: re-interpolate a keyed vector property through its keys, and retime it by arc length.

Both read the keys as Blender stores them (core.blending.BlenderChannel evaluates them exactly), let the
core compute, and write native Bézier keys (keys.hermite_keys). Originals are backed up on the action
so that re-applying starts from them and keyanim.path_restore puts them back.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..keyanim_addon.blender import compat, keys
from ..keyanim_addon.core import arclength, blending

RECIPE_INTERPOLATE = "keyanim_path"
RECIPE_RETIME = "keyanim_retime"
_FRAME_TOL = 1e-4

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
    """Backup key of one F-curve for one stage ('interpolate' or 'retime')."""
    return f"{keys.fcurve_key(obj, fcurve)}|{stage}"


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
                base.co[i], base.handle_right[i], base.handle_left[i + 1], base.co[i + 1], edge)
            base.handle_right[i], base.handle_left[i + 1] = right, left_next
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


def follow_path_offset(context: bpy.types.Context, object_name: str) -> Optional[tuple[Channels, bpy.types.Constraint]]:
    """The keyed offset factor of the object's Follow Path constraint (Fixed Position), if its location is not keyed."""
    obj = bpy.data.objects.get(object_name) if object_name else context.active_object
    if obj is None or any(compat.find_fcurve(obj, "location", i) is not None for i in range(3)):
        return None
    for con in obj.constraints:
        if con.type != "FOLLOW_PATH" or con.target is None:
            continue
        path = f'constraints["{bpy.utils.escape_identifier(con.name)}"].offset_factor'
        fcurve = compat.find_fcurve(obj, path, 0)
        if fcurve is None:
            continue
        if not con.use_fixed_location:
            raise ValueError(f"Follow Path {con.name!r}: switch on Fixed Position to retime its keyed offset factor")
        return read_channels(context, obj.name, path, "retime"), con
    return None


def sample_follow_path(context: bpy.types.Context, channels: Channels, con: bpy.types.Constraint,
                       factors: np.ndarray) -> np.ndarray:
    """World positions of the object at each offset factor (its F-curve muted meanwhile, everything restored)."""
    obj, fcurve = channels.obj, channels.fcurves[0]
    mute, value, frame = fcurve.mute, con.offset_factor, context.scene.frame_current
    out = np.empty((len(factors), 3))
    try:
        fcurve.mute = True
        for i, factor in enumerate(factors):
            con.offset_factor = float(factor)
            context.view_layer.update()
            out[i] = obj.evaluated_get(context.evaluated_depsgraph_get()).matrix_world.translation
    finally:
        fcurve.mute = mute
        con.offset_factor = value
        context.scene.frame_set(frame)
    return out


def follow_path_plan(context: bpy.types.Context, channels: Channels, con: bpy.types.Constraint,
                     frame_start: Optional[float], frame_end: Optional[float], speed: str, method: str,
                     speed_tolerance: float, position_tolerance: float, **profile
                     ) -> tuple[arclength.FittedMotion, float, float, float]:
    """Retimed offset-factor keys so the object moves along the curve with the speed profile."""
    channel = channels.path
    frames = channel.frames
    f0 = frames[0] if frame_start is None else float(frame_start)
    f1 = frames[-1] if frame_end is None else float(frame_end)
    if not f1 > f0 or f0 < frames[0] - _FRAME_TOL or f1 > frames[-1] + _FRAME_TOL:
        raise ValueError(f"frames {f0:g}..{f1:g} are empty or lie outside the keys ({frames[0]:g}..{frames[-1]:g})")
    f0, f1 = max(f0, frames[0]), min(f1, frames[-1])
    offsets = channel.evaluate(np.linspace(f0, f1, 2001))[:, 0]
    sign = 1.0 if offsets[-1] >= offsets[0] else -1.0
    if np.any(np.diff(sign * offsets) < -1e-9):
        raise ValueError("the offset factor goes back and forth between these frames: retime each direction apart")
    lo, hi = sign * offsets[0], sign * offsets[-1]
    if not hi > lo:
        raise ValueError("the offset factor does not change between these frames")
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


class KEYANIM_OT_retime_by_arclength(_Target, bpy.types.Operator):
    """Retime a keyed path (or a Follow Path offset factor) so the object moves at constant or eased speed along it"""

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

    def execute(self, context: bpy.types.Context) -> set[str]:
        start = self.frame_start if self.use_frame_range else None
        end = self.frame_end if self.use_frame_range else None
        try:
            follow = follow_path_offset(context, self.object) if self.data_path == "location" else None
            if follow is not None:
                channels, con = follow
                fit, f0, f1, diagonal = follow_path_plan(
                    context, channels, con, start, end, self.speed, self.method, self.speed_tolerance,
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
        _write(channels, new, "retime")
        channels.obj[RECIPE_RETIME] = {
            "data_path": channels.data_path, "speed": self.speed, "method": self.method, "frame_start": f0, "frame_end": f1,
            "ease_in_frames": self.ease_in_frames, "ease_out_frames": self.ease_out_frames, "kinegraph": self.kinegraph,
            "shape": self.shape, "keys": len(fit.frames), "speed_error": fit.speed_error,
            "position_error": fit.position_error / diagonal,
        }
        text = (f"{channels.obj.name}: {self.speed} speed over frames {f0:g}-{f1:g} with {len(fit.frames)} keys"
                f"{' on the Follow Path offset' if channels.data_path != self.data_path else ''}, "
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
        try:
            channels = read_channels(context, self.object, self.data_path, "interpolate")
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
            self.report({"ERROR"}, f"{channels.obj.name} has no KeyAnim path backup for {self.data_path}")
            return {"CANCELLED"}
        channels.obj.pop(RECIPE_INTERPOLATE, None)
        channels.obj.pop(RECIPE_RETIME, None)
        self.report({"INFO"}, f"{channels.obj.name}: restored {restored} channels of {self.data_path}")
        return {"FINISHED"}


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
