"""Kinematics, skinning, dynamics and soft objects as native data (course sections 7-9).

keyanim.add_dh_chain builds an armature from a Denavit-Hartenberg table; keyanim.solve_ik_to_keys bakes
damped least-squares IK for a target over a frame range into joint keys; keyanim.envelope_skin skins a
mesh by bone envelopes; keyanim.bake_spring replaces an object's keyed location by a spring-mass-damper
follow-through of it; keyanim.squash_stretch keys a volume-keeping scale from the keyed motion or a keyed
factor. The last two back up the original keys on the action (re-bakes start from them,
keyanim.restore_motion puts them back). Listed in Add > Armature and Object > Animation; every
property can be set from Python.
"""

from __future__ import annotations

import json
import math

import bpy
import numpy as np
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, PointerProperty,
                       StringProperty)

from ..keyanim_addon import props, ui
from ..keyanim_addon.blender import armature, compat, keys, squash_motion
from ..keyanim_addon.core import blending
from ..keyanim_addon.core import dynamics as dyn
from ..keyanim_addon.core import kinematics as kin
from ..keyanim_addon.core import skinning, squash

PRESETS = {
    "PLANAR2": [{"a": 1.0}, {"a": 0.8}],
    "PLANAR3": [{"a": 1.0, "min": -2.6, "max": 2.6}, {"a": 0.8, "min": -2.6, "max": 2.6},
                {"a": 0.5, "min": -2.6, "max": 2.6}],
    "SCARA": [{"d": 0.6, "a": 0.8, "min": -2.5, "max": 2.5}, {"a": 0.6, "alpha": math.pi, "min": -2.5, "max": 2.5},
              {"kind": "PRISMATIC", "d": 0.2, "min": -0.15, "max": 0.15}, {"d": 0.1}],
    "ARM6": [{"d": 0.67, "alpha": math.pi / 2}, {"a": 0.4318, "min": -2.5, "max": 2.5},
             {"d": 0.15, "a": 0.0203, "alpha": -math.pi / 2, "min": -2.5, "max": 2.5},
             {"d": 0.4318, "alpha": math.pi / 2}, {"alpha": -math.pi / 2, "min": -1.9, "max": 1.9}, {"d": 0.1}],
}
PRESET_ITEMS = [
    ("PLANAR2", "Planar 2 Links", "Two revolute joints in the XY plane (a = 1, 0.8)"),
    ("PLANAR3", "Planar 3 Links", "Three revolute joints in the XY plane, limits ±149°"),
    ("SCARA", "SCARA", "Two revolute, one prismatic (limits ±0.15) and one revolute joint"),
    ("ARM6", "6-Axis Arm", "A PUMA-like arm: six revolute joints with a spherical wrist"),
    ("CUSTOM", "Custom Table", "The JSON rows given in Table"),
]
AXIS_ITEMS = [(a, a, f"Local {a} axis") for a in squash.AXES] + [
    ("MOTION", "Motion", "Along the velocity: a KeyAnim Squash geometry-nodes modifier with keyed Factor and "
     "Direction (the object's scale keys stay as they are)")]
SOURCE_ITEMS = [
    ("VELOCITY", "Velocity", "Stretch by the speed along the axis: s = 1 + Gain · |v · axis| (units per second)"),
    ("FACTOR", "Factor", "s from a keyed property of the object (Factor Path), e.g. [\"squash\"]"),
]
FALLOFF_ITEMS = [
    ("QUADRATIC", "Quadratic (Native Envelopes)", "1 - ((d - r) / D)²: Blender's own bone envelopes deform"),
    ("LINEAR", "Linear (Vertex Groups)", "1 - (d - r) / D, written as normalized vertex-group weights"),
    ("SMOOTH", "Smooth (Vertex Groups)", "smoothstep of 1 - (d - r) / D, written as normalized vertex-group weights"),
    ("NEAREST", "Direct Assignment (Vertex Groups)", "Each vertex wholly to its nearest bone (rigid segments)"),
]
RECIPES = {"location": "keyanim_location", "scale": "keyanim_scale"}  # the bake recipe per channel, with "kind"
IK_RECIPE = "keyanim_ik"
POSTURE_ITEMS = [
    ("NONE", "Free", "Redundant joints go wherever the least-squares steps take them from the previous frame"),
    ("START", "Start Pose", "Among the reaching poses, the one nearest the chain's pose at Start (before baking)"),
    ("REST", "Rest Pose", "Among the reaching poses, the one nearest the rest pose (all joint values 0)"),
]
UNREACHABLE_ITEMS = [
    ("WARN", "Warn", "Key the closest pose on unreachable frames and report them as a warning"),
    ("CANCEL", "Cancel", "Write nothing if any frame is unreachable"),
]


def parse_table(text: str) -> kin.DHChain:
    """A chain from JSON rows [{"kind", "theta", "d", "a", "alpha", "min", "max"}, ...]; ValueError otherwise."""
    try:
        rows = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"the DH table is not JSON: {exc}") from exc
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise ValueError("the DH table must be a JSON list of objects, one per joint")
    unknown = sorted({k for r in rows for k in r} - {"kind", "theta", "d", "a", "alpha", "min", "max"})
    if unknown:
        raise ValueError(f"unknown DH fields {unknown}")
    return kin.DHChain.from_rows(rows)


def frame_ranges(frames: np.ndarray) -> str:
    """"3-7, 12" for the frames 3, 4, 5, 6, 7, 12."""
    parts, start = [], None
    for k, f in enumerate(frames):
        if start is None:
            start = f
        if k + 1 == len(frames) or frames[k + 1] != f + 1:
            parts.append(f"{start}" if start == f else f"{start}-{f}")
            start = None
    return ", ".join(parts)


class _Operator(bpy.types.Operator):
    """Shared error reporting."""

    bl_options = {"REGISTER", "UNDO"}

    def _fail(self, reason: str) -> set[str]:
        """Report `reason` as an error and cancel."""
        self.report({"ERROR"}, reason)
        return {"CANCELLED"}


class KEYANIM_OT_add_dh_chain(_Operator):
    """Add an armature built from a Denavit-Hartenberg table, one bone per joint"""

    bl_idname = "keyanim.add_dh_chain"
    bl_label = "Add DH Chain"

    name: StringProperty(name="Name", default="DH Chain")
    preset: EnumProperty(name="Preset", items=PRESET_ITEMS, default="PLANAR3")
    table: StringProperty(name="Table", description='JSON rows [{"kind": "REVOLUTE"|"PRISMATIC", "theta", "d", '
                          '"a", "alpha", "min", "max"}] in radians and scene units (Custom Table)')
    display_length: FloatProperty(name="Display Length", default=0.0, min=0.0, subtype="DISTANCE",
                                  description="Length of bones of joints without a link (0: a tenth of the reach)")
    location: FloatVectorProperty(name="Location", size=3, subtype="TRANSLATION")

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            chain = parse_table(self.table) if self.preset == "CUSTOM" else kin.DHChain.from_rows(PRESETS[self.preset])
            kin.bone_layout(chain, self.display_length or None)
        except ValueError as exc:
            return self._fail(str(exc))
        obj = armature.build_chain(context, self.name, chain, context.collection, self.display_length or None)
        obj.location = self.location
        self.report({"INFO"}, f"added {obj.name!r}: {chain.n} joints, reach {chain.reach:.4g}")
        return {"FINISHED"}


class KEYANIM_OT_solve_ik_to_keys(_Operator):
    """Bake inverse kinematics for a target over a frame range into the chain's joint keys"""

    bl_idname = "keyanim.solve_ik_to_keys"
    bl_label = "Bake IK to Joint Keys"

    armature_name: StringProperty(name="Armature", description="KeyAnim DH armature (empty: the active object)")
    target: StringProperty(name="Target", description="Object whose world position the chain's end follows")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)
    tolerance: FloatProperty(name="Key Tolerance", default=1e-4, min=0.0, precision=6,
                             description="Largest joint deviation (radians / units) from the per-frame solution "
                                         "allowed to save keys (0: a key on every frame)")
    match_rotation: BoolProperty(name="Match Rotation", default=False,
                                 description="Also turn the chain's end frame (its x, y, z axes) to the target's "
                                             "rotation (needs six degrees of freedom)")
    damping: FloatProperty(name="Damping", default=0.05, min=1e-6, max=10.0,
                           description="Initial damping λ of the least-squares steps, relative to the reach")
    posture: EnumProperty(name="Posture", items=POSTURE_ITEMS, default="NONE")
    on_unreachable: EnumProperty(name="Unreachable", items=UNREACHABLE_ITEMS, default="WARN")

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = bpy.data.objects.get(self.armature_name) if self.armature_name else context.active_object
        if obj is None:
            return self._fail(f"no object named {self.armature_name!r}" if self.armature_name else "no active object")
        target = bpy.data.objects.get(self.target)
        if target is None:
            return self._fail(f"no target object named {self.target!r}")
        if target == obj:
            return self._fail("the target must not be the armature itself")
        if self.frame_end <= self.frame_start:
            return self._fail(f"need frame_start < frame_end, got {self.frame_start}..{self.frame_end}")
        try:
            chain = armature.read_chain(obj)
        except ValueError as exc:
            return self._fail(str(exc))
        scene = context.scene
        frames = np.arange(self.frame_start, self.frame_end + 1)
        old_frame = scene.frame_current
        recipe = obj.get(IK_RECIPE)
        static = list(recipe["static_q"]) if recipe is not None else armature.current_q(obj, chain).tolist()
        q0 = armature.original_q(obj, chain, self.frame_start, static)
        targets, turns = np.empty((len(frames), 3)), np.empty((len(frames), 3, 3))
        for k, f in enumerate(frames):
            scene.frame_set(int(f))
            base = np.array(obj.matrix_world, dtype=np.float64)
            world = np.append(np.array(target.matrix_world.translation, dtype=np.float64), 1.0)
            targets[k] = np.linalg.solve(base, world)[:3]
            turns[k] = (np.array(obj.matrix_world.to_3x3().normalized(), dtype=np.float64).T
                        @ np.array(target.matrix_world.to_3x3().normalized(), dtype=np.float64))
        scene.frame_set(old_frame)
        try:
            turns = kin.orthonormalize(turns) if self.match_rotation else None
            q0 = np.clip(q0, chain.lower, chain.upper)
            preferred = {"NONE": None, "START": q0, "REST": np.zeros(chain.n)}[self.posture]
            res = kin.bake_ik(chain, targets, q0, orientations=turns, damping=self.damping, preferred=preferred)
            tk, vk, sk = kin.joint_keys(frames.astype(np.float64), res.q, self.tolerance)
        except ValueError as exc:
            return self._fail(str(exc))
        missed = frames[~res.reached]
        off = ~res.reached if len(missed) else np.ones(len(frames), dtype=bool)
        worst = f"up to {res.error[off].max():.4g} away" + (
            f", {math.degrees(res.angle_error[off].max()):.3g}° turned" if res.angle_error is not None else "")
        if len(missed) and self.on_unreachable == "CANCEL":
            return self._fail(f"target unreachable on frames {frame_ranges(missed)} ({worst}); nothing written")
        armature.key_joints(obj, chain, tk, vk, sk, (float(frames[0]), float(frames[-1])))
        obj[IK_RECIPE] = {"target": target.name, "frame_start": self.frame_start, "frame_end": self.frame_end,
                          "match_rotation": self.match_rotation, "tolerance": self.tolerance,
                          "posture": self.posture, "static_q": static}
        scene.frame_set(old_frame)
        self.report({"INFO"}, f"baked IK for {target.name!r} on frames {frames[0]}-{frames[-1]} into {len(tk)} "
                              f"keys per joint of {obj.name!r} (solved {worst})")
        if len(missed):
            self.report({"WARNING"}, f"target unreachable on frames {frame_ranges(missed)}: keyed the closest pose "
                                     f"({worst})")
        return {"FINISHED"}


def fps(scene: bpy.types.Scene) -> float:
    """Frames per second of the scene."""
    return scene.render.fps / scene.render.fps_base


def static_values(obj: bpy.types.Object, data_path: str) -> list[float]:
    """The unkeyed values of a vector property before any bake (stored with the bake's recipe)."""
    recipe = obj.get(RECIPES[data_path])
    if recipe is not None and "static" in recipe:
        return [float(v) for v in recipe["static"]]
    return [float(v) for v in obj.path_resolve(data_path)]


class Motion:
    """A keyed vector property (location, scale) read once and evaluated exactly as Blender does, with its
    derivative per frame (core.blending.BlenderChannel); unkeyed channels hold their value. `original`:
    the keys from before any KeyAnim bake of this property (else its keys as they are now)."""

    def __init__(self, obj: bpy.types.Object, data_path: str, original: bool = True) -> None:
        static = static_values(obj, data_path) if original else [float(v) for v in obj.path_resolve(data_path)]
        self.channels: list = []
        for i in range(3):
            fcurve = compat.find_fcurve(obj, data_path, i)
            if original or fcurve is None:
                data = armature.original_keys(obj, data_path, i)
            else:
                data = keys.read_keys(fcurve)
            if data is None or not len(data):
                self.channels.append(float(static[i]))
                continue
            if len(data) == 1:
                self.channels.append(float(data.values[0]))
                continue
            self.channels.append(blending.BlenderChannel(data.co, data.handle_left, data.handle_right,
                                                         tuple(data.enums["interpolation"]),
                                                         tuple(data.enums["easing"])))

    def value(self, frames: np.ndarray) -> np.ndarray:
        """Values (F, 3) at frames."""
        return np.stack([c.evaluate(frames) if not isinstance(c, float) else np.full(len(frames), c)
                         for c in self.channels], axis=1)

    def slope(self, frames: np.ndarray, before: bool = False) -> np.ndarray:
        """Derivatives per frame (F, 3), from the right at keys (or from the left with `before`)."""
        at = frames - 1e-7 if before else frames
        return np.stack([c.evaluate(at, derivative=True) if not isinstance(c, float) else np.zeros(len(frames))
                         for c in self.channels], axis=1)


def restore(obj: bpy.types.Object, data_path: str) -> bool:
    """Put back the keys of a vector property backed up by a bake; empty F-curves left behind are removed."""
    action = obj.animation_data.action if obj.animation_data else None
    found = False
    for i in range(3):
        fcurve = compat.find_fcurve(obj, data_path, i) if action else None
        if fcurve is not None and keys.restore_keys(fcurve, action, keys.fcurve_key(obj, fcurve)):
            found = True
            if not len(fcurve.keyframe_points):
                compat.remove_fcurve(obj, fcurve)
    return found


def write_channels(obj: bpy.types.Object, data_path: str, tk: np.ndarray, vk: np.ndarray, sk: np.ndarray,
                   sk_out: "np.ndarray | None" = None) -> None:
    """Back up the three channels once, then key them with the original keys outside tk[0]..tk[-1] and the
    Hermite keys inside (slopes sk arriving at each key, sk_out leaving it: default the same)."""
    for i in range(3):
        original = armature.original_keys(obj, data_path, i)
        fcurve = compat.ensure_fcurve(obj, data_path, i, group="Object Transforms")
        keys.backup_keys(fcurve, obj.animation_data.action, keys.fcurve_key(obj, fcurve))
        new = keys.hermite_keys(tk, vk[:, i], sk[:, i], None if sk_out is None else sk_out[:, i])
        keys.write_keys(fcurve, new if original is None else keys.splice_keys(original, new, float(tk[0]),
                                                                               float(tk[-1])))


class _MotionOperator(_Operator):
    """Shared target checks of the motion bakes."""

    object_name: StringProperty(name="Object", description="Object whose keyed motion is used (empty: active)")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=120)

    def target(self, context: bpy.types.Context) -> "bpy.types.Object | str":
        """The object to bake, or the reason why there is none."""
        obj = bpy.data.objects.get(self.object_name) if self.object_name else context.active_object
        if obj is None:
            return f"no object named {self.object_name!r}" if self.object_name else "no active object"
        if self.frame_end <= self.frame_start:
            return f"need frame_start < frame_end, got {self.frame_start}..{self.frame_end}"
        return obj


class KEYANIM_OT_bake_spring(_MotionOperator):
    """Replace the keyed location by a spring-mass-damper that follows it (lag, overshoot, settle)"""

    bl_idname = "keyanim.bake_spring"
    bl_label = "Bake Spring Follow-Through"

    frequency: FloatProperty(name="Frequency", default=2.0, min=0.01, max=100.0, unit="NONE",
                             description="Natural frequency of the spring in Hz (higher: follows more tightly)")
    damping_ratio: FloatProperty(name="Damping Ratio", default=0.3, min=0.0, max=10.0,
                                 description="ζ: 0 rings forever, 1 is critical (no overshoot)")
    gravity: FloatVectorProperty(name="Gravity", size=3, default=(0.0, 0.0, 0.0), subtype="ACCELERATION",
                                 description="Constant acceleration on the mass (sags by g / ω²)")
    tolerance: FloatProperty(name="Key Tolerance", default=1e-4, min=1e-7, precision=6, subtype="DISTANCE",
                             description="Largest deviation of the keys from the simulated path")

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = self.target(context)
        if isinstance(obj, str):
            return self._fail(obj)
        if not any(compat.find_fcurve(obj, "location", i) for i in range(3)):
            return self._fail(f"{obj.name!r} has no keyed location to follow")
        rate = fps(context.scene)
        f0, f1 = float(self.frame_start), float(self.frame_end)
        try:
            dyn.check_spring(self.frequency, self.damping_ratio, self.gravity)
        except ValueError as exc:
            return self._fail(str(exc))
        restored = RECIPES["location"] in obj
        static = static_values(obj, "location")
        try:
            path = Motion(obj, "location")
        except ValueError as exc:
            return self._fail(f"{obj.name!r}: {exc}")

        def anchor(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            frames = f0 + t * rate
            return path.value(frames), path.slope(frames) * rate

        try:
            times, xs, vs = dyn.follow_through(anchor, 0.0, (f1 - f0) / rate, self.frequency, self.damping_ratio,
                                               self.gravity)
            tk, vk, sk = dyn.fit_trajectory(f0 + times * rate, xs, vs / rate, self.tolerance)
        except ValueError as exc:
            return self._fail(str(exc))
        write_channels(obj, "location", tk, vk, sk)
        obj[RECIPES["location"]] = {"kind": "SPRING", "frequency": self.frequency, "damping_ratio": self.damping_ratio,
                                    "frame_start": self.frame_start, "frame_end": self.frame_end, "static": static}
        offset = float(np.linalg.norm(xs[-1] - anchor(times[-1:])[0][0]))
        self.report({"INFO"}, f"{obj.name!r}: spring follow-through on frames {self.frame_start}-{self.frame_end}, "
                              f"{len(times) - 1} steps, {len(tk)} keys per axis{' (re-baked)' if restored else ''}; "
                              f"still {offset:.3g} from the keyed path at the end")
        return {"FINISHED"}


class KEYANIM_OT_squash_stretch(_MotionOperator):
    """Key a volume-keeping scale: s along the axis, 1/√s across, from the speed or a keyed factor"""

    bl_idname = "keyanim.squash_stretch"
    bl_label = "Squash and Stretch"

    axis: EnumProperty(name="Axis", items=AXIS_ITEMS, default="Z")
    source: EnumProperty(name="Source", items=SOURCE_ITEMS, default="VELOCITY")
    gain: FloatProperty(name="Gain", default=0.05, min=0.0, description="Stretch per unit of speed (per unit/s)")
    max_stretch: FloatProperty(name="Max Stretch", default=2.0, min=1.0, max=100.0,
                               description="s stays within [1 / Max Stretch, Max Stretch]")
    factor_path: StringProperty(name="Factor Path", default='["squash"]',
                                description="Data path of the keyed factor s on the object (Source: Factor)")
    samples_per_frame: IntProperty(name="Samples per Frame", default=4, min=1, max=64)
    tolerance: FloatProperty(name="Key Tolerance", default=1e-4, min=1e-7, precision=6,
                             description="Largest deviation of the scale keys from the sampled scale")

    def factor(self, obj: bpy.types.Object, frames: np.ndarray) -> np.ndarray:
        """The keyed factor at frames (its current value where it is not keyed); ValueError if missing."""
        try:
            value = obj.path_resolve(self.factor_path)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"no property {self.factor_path!r}") from exc
        if not isinstance(value, (int, float)):
            raise ValueError(f"{self.factor_path!r} is not a number")
        fcurve = compat.find_fcurve(obj, self.factor_path, 0)
        return keys.evaluate(fcurve, frames) if fcurve is not None else np.full(len(frames), float(value))

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = self.target(context)
        if isinstance(obj, str):
            return self._fail(obj)
        if self.source == "VELOCITY" and not any(compat.find_fcurve(obj, "location", i) for i in range(3)):
            return self._fail(f"{obj.name!r} has no keyed location to take the speed from")
        frames = np.linspace(self.frame_start, self.frame_end,
                             (self.frame_end - self.frame_start) * self.samples_per_frame + 1)
        if self.axis == "MOTION":
            return self.along_motion(context, obj, frames)
        try:
            if self.source == "VELOCITY":
                direction = np.array(obj.matrix_basis.to_3x3().normalized().col[squash.axis_index(self.axis)])
                path, rate = Motion(obj, "location", original=False), fps(context.scene)
                s = squash.stretch_from_velocity(path.slope(frames, before=True) * rate, direction, self.gain,
                                                 self.max_stretch, velocity_after=path.slope(frames) * rate)
            else:
                s = squash.clamp_factor(self.factor(obj, frames), self.max_stretch)
            factors = squash.volume_scale(s, self.axis)
            static = static_values(obj, "scale")
            base = Motion(obj, "scale").value(frames)
        except ValueError as exc:
            return self._fail(f"{obj.name!r}: {exc}")
        tk, vk, sk = kin.joint_keys(frames, base * factors, self.tolerance, squash_motion.MIN_KEY_GAP)
        write_channels(obj, "scale", tk, vk, sk)
        obj[RECIPES["scale"]] = {"kind": "SQUASH", "axis": self.axis, "source": self.source,
                                 "frame_start": self.frame_start,
                                 "frame_end": self.frame_end, "static": static}
        self.report({"INFO"}, f"{obj.name!r}: squash and stretch along {self.axis} on frames {self.frame_start}-"
                              f"{self.frame_end}: s in {s.min():.3g}..{s.max():.3g}, {len(tk)} keys per axis")
        return {"FINISHED"}


    def along_motion(self, context: bpy.types.Context, obj: bpy.types.Object, frames: np.ndarray) -> set[str]:
        """Key Factor and Direction of a KeyAnim Squash modifier from the keyed location (and factor)."""
        if not any(compat.find_fcurve(obj, "location", i) for i in range(3)):
            return self._fail(f"{obj.name!r} has no keyed location to take the motion direction from")
        try:
            path, rate = Motion(obj, "location", original=False), fps(context.scene)
            before, after = path.slope(frames, before=True) * rate, path.slope(frames) * rate
            if self.source == "VELOCITY":
                s = squash.stretch_from_speed(np.linalg.norm(before, axis=1), self.gain, self.max_stretch,
                                              np.linalg.norm(after, axis=1))
            else:
                s = squash.clamp_factor(self.factor(obj, frames), self.max_stretch)
            velocity = np.where(np.linalg.norm(after, axis=1)[:, None] > 0, after, before)
            directions = squash_motion.object_directions(obj, frames, velocity)
        except (ValueError, np.linalg.LinAlgError) as exc:
            return self._fail(f"{obj.name!r}: {exc}")
        count = squash_motion.bake(obj, frames, s, directions, self.tolerance)
        self.report({"INFO"}, f"{obj.name!r}: squash and stretch along the motion on frames {self.frame_start}-"
                              f"{self.frame_end} (modifier {squash_motion.GROUP!r}): s in {s.min():.3g}.."
                              f"{s.max():.3g}, {count} keys per channel")
        return {"FINISHED"}


class KEYANIM_OT_bake_particles(_Operator):
    """Key objects as particles under gravity, an attractor field, drag and springs between them"""

    bl_idname = "keyanim.bake_particles"
    bl_label = "Bake Particles"

    objects: StringProperty(name="Objects", description="Comma-separated object names (empty: the selected "
                            "objects); their order is the spring chain's")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=120)
    velocity: FloatVectorProperty(name="Velocity", size=3, subtype="VELOCITY",
                                  description="Start velocity (units per second) of objects whose location is "
                                              "not keyed at Start; keyed ones start with their keyed velocity")
    gravity: FloatVectorProperty(name="Gravity", size=3, default=(0.0, 0.0, -9.81), subtype="ACCELERATION")
    drag: FloatProperty(name="Drag", default=0.0, min=0.0, description="Linear drag, per second")
    attractor: StringProperty(name="Attractor", description="Object whose position is the centre of an "
                              "inverse-square field (optional)")
    strength: FloatProperty(name="Strength", default=1.0, description="Field strength (units³/s²; negative "
                            "repels): a = Strength · r / |r|³")
    springs: BoolProperty(name="Chain Springs", default=False,
                          description="Join consecutive objects by damped springs at their start distances")
    stiffness: FloatProperty(name="Stiffness", default=200.0, min=0.0, description="Spring stiffness per unit "
                             "mass (1/s²)")
    spring_damping: FloatProperty(name="Spring Damping", default=1.0, min=0.0, description="Spring damping per "
                                  "unit mass (1/s)")
    pin_first: BoolProperty(name="Pin First", default=False, description="The first object stays where it is")
    floor: BoolProperty(name="Floor", default=False, description="Collide with a level floor (keys break at "
                        "the impacts)")
    floor_height: FloatProperty(name="Floor Height", default=0.0, subtype="DISTANCE")
    restitution: FloatProperty(name="Restitution", default=0.8, min=0.0, max=1.0,
                               description="Share of the normal speed kept at an impact (1: no loss)")
    friction: FloatProperty(name="Friction", default=0.0, min=0.0, max=1.0,
                            description="Share of the sliding speed lost at an impact")
    tolerance: FloatProperty(name="Key Tolerance", default=1e-4, min=1e-7, precision=6, subtype="DISTANCE")

    def execute(self, context: bpy.types.Context) -> set[str]:
        names = [n.strip() for n in self.objects.split(",") if n.strip()]
        objs = [bpy.data.objects.get(n) for n in names] if names else list(context.selected_objects)
        if not objs:
            return self._fail("no objects to simulate (give Objects or select some)")
        missing = [n for n, o in zip(names, objs) if o is None]
        if missing:
            return self._fail(f"no objects named {missing}")
        if len(set(objs)) != len(objs):
            return self._fail("each object may be listed once")
        parented = [o.name for o in objs if o.parent is not None]
        if parented:
            return self._fail(f"parented objects are not supported: {parented}")
        if self.frame_end <= self.frame_start:
            return self._fail(f"need frame_start < frame_end, got {self.frame_start}..{self.frame_end}")
        centre = None
        if self.attractor:
            target = bpy.data.objects.get(self.attractor)
            if target is None or target in objs:
                return self._fail(f"the attractor {self.attractor!r} must be another existing object")
            centre = np.array(target.matrix_world.translation, dtype=np.float64)
        rate, at = fps(context.scene), np.array([float(self.frame_start)])
        keyed = [any(len(armature.original_keys(o, "location", i) or ()) for i in range(3)) for o in objs]
        pinned = np.zeros(len(objs), dtype=bool)
        pinned[0] = self.pin_first
        try:
            motions = [Motion(o, "location") for o in objs]
            start = np.array([m.value(at)[0] for m in motions])
            v0 = np.array([m.slope(at)[0] * rate if k else np.array(self.velocity) for m, k in zip(motions, keyed)])
            forces = [dyn.gravity(self.gravity), dyn.drag(self.drag)]
            omega = 0.0
            if centre is not None:
                forces.append(dyn.point_field(centre, self.strength, softening=1e-3))
                r_min = float(np.linalg.norm(start - centre, axis=1).min())
                omega = max(omega, math.sqrt(abs(self.strength) / max(r_min, 1e-3) ** 3))
            if self.springs and len(objs) > 1:
                pairs = np.stack([np.arange(len(objs) - 1), np.arange(1, len(objs))], axis=1)
                rest = np.linalg.norm(start[1:] - start[:-1], axis=1)
                forces.append(dyn.springs(pairs, rest, self.stiffness, self.spring_damping, np.ones(len(objs))))
                omega = max(omega, 2.0 * math.sqrt(self.stiffness) + self.spring_damping)
            duration = (self.frame_end - self.frame_start) / rate
            steps = max(dyn.steps_for(omega, duration), 4 * (self.frame_end - self.frame_start))
            floor = [dyn.Plane((0.0, 0.0, self.floor_height), (0.0, 0.0, 1.0), self.restitution, self.friction)]
            if self.floor and (start[~pinned, 2] < self.floor_height).any():
                raise ValueError(f"objects start below the floor at z = {self.floor_height:g}")
            impacts: list = []
            times, xs, vs = dyn.integrate(dyn.combine(*forces), start, v0, 0.0, duration, steps, pinned=pinned,
                                          colliders=floor if self.floor else (), impacts=impacts)
            frames = at[0] + times * rate
            fits = [dyn.fit_with_breaks(frames, xs[:, k], vs[:, k] / rate, self.tolerance,
                                        [(at[0] + t * rate, p, vi / rate, vo / rate)
                                         for i, t, p, vi, vo in impacts if i == k])
                    for k in range(len(objs))]
        except ValueError as exc:
            return self._fail(str(exc))
        for obj, (tk, vk, sk, sk_out) in zip(objs, fits):
            static = static_values(obj, "location")
            write_channels(obj, "location", tk, vk, sk, sk_out)
            obj[RECIPES["location"]] = {"kind": "PARTICLES", "frame_start": self.frame_start,
                                        "frame_end": self.frame_end, "static": static}
        self.report({"INFO"}, f"baked {len(objs)} particles over frames {self.frame_start}-{self.frame_end} "
                              f"({steps} RK4 steps, {len(impacts)} impacts), {max(len(f[0]) for f in fits)} keys "
                              "per axis at most")
        return {"FINISHED"}


class KEYANIM_OT_restore_motion(_Operator):
    """Put back the keys an IK, spring, particle or squash bake replaced"""

    bl_idname = "keyanim.restore_motion"
    bl_label = "Restore Keyed Motion"

    object_name: StringProperty(name="Object", description="Object to restore (empty: the active object)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = bpy.data.objects.get(self.object_name) if self.object_name else context.active_object
        if obj is None:
            return self._fail(f"no object named {self.object_name!r}" if self.object_name else "no active object")
        done = []
        if armature.is_chain(obj) and armature.restore_joints(obj, armature.read_chain(obj)):
            done.append("joint")
            static = obj[IK_RECIPE]["static_q"] if IK_RECIPE in obj else None
            if static is not None:
                chain = armature.read_chain(obj)
                keyed = [compat.find_fcurve(obj, p, i) is not None for p, i, _ in armature.joint_channels(obj, chain)]
                q = np.where(keyed, armature.current_q(obj, chain), static)
                armature.set_pose(obj, chain, q)
        if IK_RECIPE in obj:
            del obj[IK_RECIPE]
        removed = squash_motion.remove(obj)
        for path, prop in RECIPES.items():
            static = static_values(obj, path)
            if restore(obj, path):
                done.append(path)
                values = obj.path_resolve(path)
                for i in range(3):
                    if compat.find_fcurve(obj, path, i) is None:
                        values[i] = static[i]
            if prop in obj:
                del obj[prop]
        if not done and not removed:
            return self._fail(f"{obj.name!r} has no keys backed up by a KeyAnim IK, spring, particle or squash bake")
        parts = [f"restored the original {' and '.join(done)} keys"] if done else []
        parts += [f"removed the {squash_motion.GROUP!r} modifier and its keys"] if removed else []
        self.report({"INFO"}, f"{obj.name!r}: {'; '.join(parts)}")
        return {"FINISHED"}


class KEYANIM_OT_envelope_skin(_Operator):
    """Skin a mesh to an armature by bone envelopes: inner radius, falloff distance, normalized weights"""

    bl_idname = "keyanim.envelope_skin"
    bl_label = "Envelope Skin"

    mesh_name: StringProperty(name="Mesh", description="Mesh object to deform (empty: the active object)")
    armature_name: StringProperty(name="Armature", description="Armature object whose bones deform the mesh")
    radius: FloatProperty(name="Radius", default=0.25, min=0.0, description="Inner radius at head and tail, "
                          "as a fraction of each bone's length (weight 1 inside)")
    distance: FloatProperty(name="Falloff", default=0.5, min=0.0, description="Falloff distance beyond the "
                            "inner radius, as a fraction of each bone's length (weight 0 beyond)")
    falloff: EnumProperty(name="Falloff Shape", items=FALLOFF_ITEMS, default="QUADRATIC")

    def execute(self, context: bpy.types.Context) -> set[str]:
        mesh = bpy.data.objects.get(self.mesh_name) if self.mesh_name else context.active_object
        if mesh is None or mesh.type != "MESH" or not len(mesh.data.vertices):
            return self._fail(f"{self.mesh_name or 'the active object'!r} is not a mesh object with vertices")
        arm = bpy.data.objects.get(self.armature_name)
        if arm is None or arm.type != "ARMATURE" or not len(arm.data.bones):
            return self._fail(f"no armature object with bones named {self.armature_name!r}")
        bones, heads, tails = armature.deform_bones(arm)
        if not bones:
            return self._fail(f"{arm.name!r} has no deforming bones")
        lengths = np.linalg.norm(tails - heads, axis=1)
        co = np.empty(3 * len(mesh.data.vertices))
        mesh.data.vertices.foreach_get("co", co)
        to_arm = np.linalg.solve(np.array(arm.matrix_world), np.array(mesh.matrix_world))
        points = co.reshape(-1, 3) @ to_arm[:3, :3].T + to_arm[:3, 3]
        try:
            raw = skinning.nearest_bone_weights(points, heads, tails) if self.falloff == "NEAREST" else \
                skinning.envelope_weights(points, heads, tails, self.radius * lengths, self.radius * lengths,
                                          self.distance * lengths, 1.0, self.falloff)
            weights, used = skinning.normalize(raw)
        except ValueError as exc:
            return self._fail(str(exc))
        if self.falloff == "QUADRATIC":
            armature.set_envelopes(bones, self.radius * lengths, self.distance * lengths)
        else:
            armature.write_vertex_groups(mesh, [b.name for b in bones], weights)
        armature.armature_modifier(mesh, arm, envelopes=self.falloff == "QUADRATIC")
        self.report({"INFO"}, f"{mesh.name!r} skinned to {len(bones)} bones of {arm.name!r}; "
                              f"{int(used.sum())} of {len(points)} vertices inside an envelope")
        if not used.all():
            self.report({"WARNING"}, f"{int((~used).sum())} vertices of {mesh.name!r} lie outside every envelope "
                                     "and will not move: raise Radius or Falloff")
        return {"FINISHED"}


class KeyAnimRigSettings(bpy.types.PropertyGroup):
    """Sidebar settings of the rig tools: `Scene.keyanim.rig`."""

    ik_target: PointerProperty(name="IK Target", type=bpy.types.Object,
                               description="Object whose position (and rotation) the chain's end follows")
    match_rotation: BoolProperty(name="Match Rotation", default=False,
                                 description="Also turn the end frame to the target's rotation")


class KEYANIM_PT_rig(ui.View3DPanel, bpy.types.Panel):
    """The DH table of the active KeyAnim armature, IK bake, envelopes and the motion bakes."""

    bl_label = "Rig and Motion"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.active_object is not None and hasattr(context.scene, "keyanim")

    def draw(self, context: bpy.types.Context) -> None:
        layout, obj, scene = self.layout, context.active_object, context.scene
        settings = scene.keyanim.rig
        if armature.is_chain(obj):
            box = layout.box()
            grid = box.grid_flow(columns=6, even_columns=True, align=True)
            for head in ("joint", "θ°", "d", "a", "α°", "q range"):
                grid.label(text=head)
            for i, row in enumerate(json.loads(obj.data[armature.DH_PROP])):
                lo, hi = row.get("min", -math.inf), row.get("max", math.inf)
                revolute = row["kind"] == kin.REVOLUTE
                unit = math.degrees if revolute else float
                grid.label(text=f"J{i + 1} {'R' if revolute else 'P'}")
                for value in (math.degrees(row["theta"]), row["d"], row["a"], math.degrees(row["alpha"])):
                    grid.label(text=f"{value:.4g}")
                grid.label(text=f"{unit(lo):.3g}..{unit(hi):.3g}")
            box.prop(settings, "ik_target")
            box.prop(settings, "match_rotation")
            row = box.row()
            row.enabled = settings.ik_target is not None
            op = row.operator(KEYANIM_OT_solve_ik_to_keys.bl_idname)
            op.armature_name, op.frame_start, op.frame_end = obj.name, scene.frame_start, scene.frame_end
            op.target = settings.ik_target.name if settings.ik_target else ""
            op.match_rotation = settings.match_rotation
        elif obj.type == "MESH":
            arm = obj.find_armature() or next((m.object for m in obj.modifiers if m.type == "ARMATURE" and m.object),
                                              None)
            if arm is not None:
                op = layout.operator(KEYANIM_OT_envelope_skin.bl_idname)
                op.mesh_name, op.armature_name = obj.name, arm.name
        col = layout.column(align=True)
        for cls in (KEYANIM_OT_bake_spring, KEYANIM_OT_squash_stretch, KEYANIM_OT_restore_motion):
            op = col.operator(cls.bl_idname)
            op.object_name = obj.name
            if cls is not KEYANIM_OT_restore_motion:
                op.frame_start, op.frame_end = scene.frame_start, scene.frame_end
        op = col.operator(KEYANIM_OT_bake_particles.bl_idname, text="Bake Selected as Particles")
        op.frame_start, op.frame_end = scene.frame_start, scene.frame_end
        layout.operator(KEYANIM_OT_add_dh_chain.bl_idname, icon="CON_KINEMATIC")


def draw_add_menu(menu: bpy.types.Menu, context: bpy.types.Context) -> None:
    """Add > Armature: KeyAnim DH Chain."""
    menu.layout.operator(KEYANIM_OT_add_dh_chain.bl_idname, text="KeyAnim DH Chain", icon="CON_KINEMATIC")


def draw_animation_menu(menu: bpy.types.Menu, context: bpy.types.Context) -> None:
    """Object > Animation: the KeyAnim bakes."""
    layout = menu.layout
    layout.separator()
    layout.operator(KEYANIM_OT_solve_ik_to_keys.bl_idname, text="KeyAnim Bake IK to Joint Keys")
    layout.operator(KEYANIM_OT_bake_spring.bl_idname, text="KeyAnim Spring Follow-Through")
    layout.operator(KEYANIM_OT_squash_stretch.bl_idname, text="KeyAnim Squash and Stretch")
    layout.operator(KEYANIM_OT_bake_particles.bl_idname, text="KeyAnim Bake Particles")
    layout.operator(KEYANIM_OT_restore_motion.bl_idname, text="KeyAnim Restore Keyed Motion")
    layout.operator(KEYANIM_OT_envelope_skin.bl_idname, text="KeyAnim Envelope Skin")


_CLASSES = (KEYANIM_OT_add_dh_chain, KEYANIM_OT_solve_ik_to_keys, KEYANIM_OT_bake_spring, KEYANIM_OT_squash_stretch,
            KEYANIM_OT_bake_particles, KEYANIM_OT_restore_motion, KEYANIM_OT_envelope_skin, KeyAnimRigSettings,
            KEYANIM_PT_rig)
_MENUS = (("VIEW3D_MT_armature_add", draw_add_menu), ("VIEW3D_MT_object_animation", draw_animation_menu))


def register() -> None:
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    props.attach("rig", KeyAnimRigSettings)
    for menu, func in _MENUS:
        getattr(bpy.types, menu).append(func)


def unregister() -> None:
    for menu, func in reversed(_MENUS):
        getattr(bpy.types, menu).remove(func)
    props.detach("rig")
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
