"""Constraints (course section 6): keyanim.add_constraint writes one constraint as Blender's own data (and warns when
it contradicts the object's others); keyanim.solve_constraints solves all of an object's constraints together per
frame with the core solver, bakes the result as few keys as keep the tolerance, mutes the native pieces it replaced
and reports every constraint's largest residual under Blender's stack and after the bake; keyanim.restore_constraints
puts the keys back and unmutes them."""

from __future__ import annotations

import math

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from ..keyanim_addon.blender import compat
from ..keyanim_addon.blender import constraints as bc
from ..keyanim_addon.core.constraints import solver
from ..keyanim_addon.core.kinematics import dh
from . import base
from .kinematics.chain import frame_ranges

KIND_ITEMS = [
    ("AIM", "Aim", "An axis of the object points at the target object (Track To, up axis kept)"),
    ("EQUAL", "Equal", "A property equals the target's property × factor + offset, or a value (a driver)"),
    ("MIN", "Minimum", "A property stays at or above a value (Limit constraint or F-curve Limits modifier)"),
    ("MAX", "Maximum", "A property stays at or below a value (Limit constraint or F-curve Limits modifier)"),
    ("ON_PATH", "On Path", "The object stays on the target curve, at its nearest point (Clamp To)"),
    ("IN_PLANE", "In Plane", "The object stays in (or on one side of) the target's XY plane (Limit Location)"),
    ("ON_TOP", "On Top", "The object rests on the target mesh, its lowest point touching it (Shrinkwrap)"),
]
AXIS_ITEMS = [(a, a, f"The object's {a} axis") for a in ("X", "Y", "Z", "-X", "-Y", "-Z")]
UP_ITEMS = [(a, a, f"The object's {a} axis points up") for a in ("X", "Y", "Z")]
SIDE_ITEMS = [("IN", "In", "Exactly in the plane"), ("ABOVE", "Above", "On the side the plane's Z axis points to"),
              ("BELOW", "Below", "On the other side")]
CONFLICT_ITEMS = [("WARN", "Warn", "Bake what the constraints in no contradiction allow and report the others"),
                  ("CANCEL", "Cancel", "Write nothing if any constraints contradict each other")]
NEEDS_TARGET = ("AIM", "ON_PATH", "IN_PLANE", "ON_TOP")


def _size(context: bpy.types.Context) -> float:
    """A length for relative thresholds: the largest world coordinate of the scene's objects (at least 1)."""
    coords = [abs(c) for o in context.scene.objects for c in o.matrix_world.translation]
    return max([1.0] + coords)


class KEYANIM_OT_add_constraint(base.RigOperator):
    """Add a constraint of the course (aim, equal, min, max, on a path, in a plane, on top) as Blender's own data"""

    bl_idname = "keyanim.add_constraint"
    bl_label = "Add KeyAnim Constraint"

    object: StringProperty(name="Object", description="The constrained object (empty: the active object)")
    kind: EnumProperty(name="Kind", items=KIND_ITEMS, default="AIM")
    data_path: StringProperty(name="Data Path", default="location", description="EQUAL / MIN / MAX: the property")
    index: IntProperty(name="Index", default=0, min=0, description="EQUAL / MIN / MAX: the array index")
    target: StringProperty(name="Target", description="The object aimed at, the path, the plane, the ground, or "
                                                      "the object an EQUAL copies from (empty: copy `value`)")
    source_path: StringProperty(name="Source Path", description="EQUAL: the target's property (empty: data_path)")
    source_index: IntProperty(name="Source Index", default=-1, min=-1, description="EQUAL: its index (-1: index)")
    value: FloatProperty(name="Value", default=0.0, description="MIN / MAX bound, or the value an EQUAL holds")
    factor: FloatProperty(name="Factor", default=1.0, description="EQUAL: property = factor · source + offset")
    offset: FloatProperty(name="Offset", default=0.0, description="EQUAL: property = factor · source + offset")
    axis: EnumProperty(name="Aim Axis", items=AXIS_ITEMS, default="-Z", description="AIM: the axis that points")
    up: EnumProperty(name="Up Axis", items=UP_ITEMS, default="Y", description="AIM: the axis kept up (world Z)")
    side: EnumProperty(name="Side", items=SIDE_ITEMS, default="IN", description="IN_PLANE: in it or on one side")

    def _spec(self, obj: bpy.types.Object, context: bpy.types.Context) -> dict:
        """The validated spec; ValueError with the reason."""
        kind = self.kind
        target = bpy.data.objects.get(self.target) if self.target else None
        if self.target and target is None:
            raise ValueError(f"no target object named {self.target!r}")
        if target == obj:
            raise ValueError("the target must be another object, not the constrained object itself")
        if kind in NEEDS_TARGET and target is None:
            raise ValueError(f"{kind} needs a target object")
        spec = {"kind": kind, "data_path": self.data_path, "index": self.index, "target": target.name if target else "",
                "value": self.value}
        if kind in ("EQUAL", "MIN", "MAX"):
            bc.resolve_property(obj, self.data_path, self.index)
        if kind == "EQUAL":
            spec.update(factor=self.factor, offset=self.offset, source_path=self.source_path or self.data_path,
                        source_index=self.index if self.source_index < 0 else self.source_index)
            if target is not None:
                bc.resolve_property(target, spec["source_path"], spec["source_index"])
            ad = obj.animation_data
            if ad and ad.drivers.find(self.data_path, index=self.index):
                raise ValueError(f"{self.data_path}[{self.index}] already has a driver")
        elif kind in ("MIN", "MAX"):
            if self.data_path not in bc.TRANSFORMS and not getattr(
                    compat.find_fcurve(obj, self.data_path, self.index), "keyframe_points", None):
                raise ValueError(f"{self.data_path}[{self.index}] has no keys: MIN / MAX on a property other than "
                                 "location, rotation_euler or scale is an F-curve Limits modifier, which needs keys")
            for other in bc.specs(obj):
                if other["kind"] in ("MIN", "MAX") and other["kind"] != kind and (
                        other["data_path"], other["index"]) == (self.data_path, self.index):
                    lo, hi = (self.value, other["value"]) if kind == "MIN" else (other["value"], self.value)
                    if lo > hi:
                        raise ValueError(f"min {lo:.6g} is above max {hi:.6g} on {self.data_path}[{self.index}]")
        elif kind == "AIM":
            if self.axis.lstrip("-") == self.up:
                raise ValueError(f"the aim axis {self.axis} and the up axis {self.up} must differ")
            gap = (target.matrix_world.translation - obj.matrix_world.translation).length
            if gap <= 1e-9 * _size(context):
                raise ValueError(f"degenerate aim: {target.name!r} is at the origin of {obj.name!r}")
            spec.update(axis=self.axis, up=self.up)
        elif kind == "ON_PATH":
            if target.type != "CURVE":
                raise ValueError(f"the path {target.name!r} is not a curve ({target.type.lower()})")
            bc.curve_segments(target)
        elif kind == "IN_PLANE":
            _, normal = bc.world_axes(target)
            if np.linalg.norm(normal) <= 1e-12 * _size(context) ** 2 or (
                    target.type == "MESH" and len(target.data.vertices) and max(target.dimensions[:2]) == 0):
                raise ValueError(f"the plane object {target.name!r} has zero size")
            spec["side"] = {"IN": 0, "ABOVE": 1, "BELOW": -1}[self.side]
        elif kind == "ON_TOP":
            if target.type != "MESH" or not len(target.data.polygons):
                raise ValueError(f"the ground {target.name!r} is not a mesh with faces")
            _, normal = bc.world_axes(target)
            if np.linalg.norm(normal) <= 1e-12 * _size(context) ** 2:
                raise ValueError(f"the ground {target.name!r} has zero size")
            spec["depth"] = bc.ground_depth(obj, normal / np.linalg.norm(normal))
        return spec

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = base.object_or_active(context, self.object)
        if isinstance(obj, str):
            return self._fail(obj)
        try:
            spec = self._spec(obj, context)
        except ValueError as exc:
            return self._fail(str(exc))
        items = bc.specs(obj)
        spec["id"] = max([s["id"] for s in items], default=0) + 1
        bc.add_native(obj, spec)
        if spec["native"].get("simple") is False:
            obj.driver_remove(self.data_path, self.index)
            return self._fail("the driver's expression is not in Blender's simple-expression subset")
        items.append(spec)
        bc.save_specs(obj, items)
        base.report(self, context, f"added {bc.label(spec)} to {obj.name!r} ({_native_name(spec)})")
        _warn_contradictions(self, context, obj, items)
        return {"FINISHED"}


def _native_name(spec: dict) -> str:
    native = spec["native"]
    return {"CONSTRAINT": f"constraint {native.get('name')!r}", "DRIVER": "a simple-expression driver",
            "FMODIFIER": "an F-curve Limits modifier"}[native["type"]]


def _warn_contradictions(op: bpy.types.Operator, context: bpy.types.Context, obj: bpy.types.Object,
                         items: list[dict]) -> None:
    """Report (as a warning) the constraints that contradict each other on the current frame."""
    frame = np.array([context.scene.frame_current])
    bc.set_muted(obj, items, True)
    try:
        free = bc.sample(context, obj, items, frame)
        cons = bc.core_constraints(obj, items, free)
        sol = solver.solve(cons, free.position, free.rotation, free.values)
    except ValueError as exc:
        base.report(op, context, f"could not check for contradictions: {exc}", "WARNING")
        return
    finally:
        bc.set_muted(obj, items, False)
        context.scene.frame_set(int(frame[0]))
    for c in sol.conflicts:
        names = " and ".join(bc.label(items[i]) for i in c.members)
        base.report(op, context, f"contradiction on frame {frame[0]}: {names} cannot hold together", "WARNING")


def _channels(obj: bpy.types.Object, items: list[dict]) -> list[tuple[str, int]]:
    """Every channel a bake of these specs may write (for restoring)."""
    out = [("location", i) for i in range(3)] + [("rotation_euler", i) for i in range(3)]
    return out + [("rotation_quaternion", i) for i in range(4)] + bc.channels(items)


class KEYANIM_OT_solve_constraints(base.RigOperator):
    """Solve the object's KeyAnim constraints together on every frame and bake them into keys"""

    bl_idname = "keyanim.solve_constraints"
    bl_label = "Solve Constraints to Keys"

    object: StringProperty(name="Object", description="The constrained object (empty: the selected objects with "
                                                      "KeyAnim constraints)")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)
    tolerance: FloatProperty(name="Tolerance", default=1e-4, min=1e-9, precision=6,
                             description="Largest residual (scene units or radians) every constraint may keep "
                                         "after the bake, on every frame")
    on_conflict: EnumProperty(name="Contradictions", items=CONFLICT_ITEMS, default="WARN")

    def _targets(self, context: bpy.types.Context) -> list[bpy.types.Object]:
        if self.object:
            obj = bpy.data.objects.get(self.object)
            if obj is None:
                raise ValueError(f"no object named {self.object!r}")
            objs = [obj]
        else:
            objs = [o for o in context.selected_objects if bc.specs(o)] or (
                [context.active_object] if context.active_object else [])
        if not objs:
            raise ValueError("no object with KeyAnim constraints selected")
        for obj in objs:
            items = bc.specs(obj)
            if not items:
                raise ValueError(f"{obj.name!r} has no KeyAnim constraints")
            moving = any(s["kind"] not in ("EQUAL", "MIN", "MAX") or s["data_path"] == "location" for s in items)
            if obj.parent is not None and moving:
                raise ValueError(f"{obj.name!r} has a parent: solving position and aim needs an unparented object")
            if any(s["kind"] == "AIM" for s in items):
                if obj.rotation_mode == "AXIS_ANGLE":
                    raise ValueError(f"{obj.name!r}: an AIM bake needs Euler or quaternion rotation, not axis-angle")
                if any(s["kind"] in ("EQUAL", "MIN", "MAX") and s["data_path"].startswith("rotation") for s in items):
                    raise ValueError(f"{obj.name!r}: an AIM sets the whole rotation; solve it without EQUAL / MIN / "
                                     "MAX on the rotation")
            for s in items:
                if s.get("target") and s["target"] not in bpy.data.objects:
                    raise ValueError(f"{obj.name!r}: the target {s['target']!r} of {s['kind']} is missing")
        return objs

    def execute(self, context: bpy.types.Context) -> set[str]:
        if self.frame_end <= self.frame_start:
            return self._fail(f"need frame_start < frame_end, got {self.frame_start}..{self.frame_end}")
        try:
            objs = self._targets(context)
        except ValueError as exc:
            return self._fail(str(exc))
        scene, old_frame = context.scene, context.scene.frame_current
        frames = np.arange(self.frame_start, self.frame_end + 1)
        plans = []
        with base.progress(context, 2 * len(frames) * len(objs)) as step:
            for n, obj in enumerate(objs):
                try:
                    plans.append(self._solve(context, obj, frames, lambda k, n=n: step(2 * n * len(frames) + k)))
                except ValueError as exc:
                    scene.frame_set(old_frame)
                    return self._fail(f"{obj.name!r}: {exc}")
        scene.frame_set(old_frame)
        if self.on_conflict == "CANCEL" and any(p["sol"].conflicts for p in plans):
            worst = next(p for p in plans if p["sol"].conflicts)
            return self._fail(f"{worst['obj'].name!r}: {self._conflict_text(worst, worst['sol'].conflicts[0])}; "
                              "nothing written")
        for plan in plans:
            self._bake(context, plan, frames)
        scene.frame_set(old_frame)
        return {"FINISHED"}

    def _solve(self, context: bpy.types.Context, obj: bpy.types.Object, frames: np.ndarray, step) -> dict:
        """Sample Blender's stack and the free motion, solve; nothing written yet."""
        items = bc.specs(obj)
        muted = [bc.is_muted(obj, s) for s in items]
        bc.set_muted(obj, items, False)
        stack = bc.sample(context, obj, items, frames, step)
        bc.set_muted(obj, items, True)
        free = bc.sample(context, obj, items, frames, lambda k: step(len(frames) + k))
        for spec, was in zip(items, muted):
            bc.set_muted(obj, [spec], was)
        cons = bc.core_constraints(obj, items, free)
        sol = solver.solve(cons, free.position, free.rotation, free.values, tol=0.01 * self.tolerance)
        before = solver.residuals(cons, stack.position, stack.rotation, stack.values)
        return {"obj": obj, "items": items, "cons": cons, "sol": sol, "before": before}

    def _conflict_text(self, plan: dict, conflict: solver.Conflict) -> str:
        names = " and ".join(bc.label(plan["items"][i]) for i in conflict.members)
        frames = frame_ranges([int(f) + self.frame_start for f in conflict.frames])
        if conflict.reason == "unsettled":
            return f"{names} did not settle on frames {frames} (the aim target is inside the object)"
        return f"{names} cannot hold together on frames {frames}"

    def _bake(self, context: bpy.types.Context, plan: dict, frames: np.ndarray) -> None:
        obj, items, sol = plan["obj"], plan["items"], plan["sol"]
        paths, columns = [], []
        if any(c.positional for c in plan["cons"]):
            paths += [("location", i) for i in range(3)]
            columns.append(sol.position)
        if any(s["kind"] == "AIM" for s in items):
            rot_paths, rot = bc.rotation_channels(obj, sol.rotation)
            paths += rot_paths
            columns.append(rot)
        for ch in bc.channels(items):
            paths.append(ch)
            columns.append(sol.values[ch][:, None])
        q = np.concatenate(columns, axis=1)
        tk, vk, sk = dh.joint_keys(frames.astype(np.float64), q, 0.25 * self.tolerance, min_gap=0.02)
        bc.key_channels(obj, paths, tk, vk, sk, (float(frames[0]), float(frames[-1])))
        bc.set_muted(obj, items, True)
        after_state = bc.sample(context, obj, items, frames)
        after = solver.residuals(plan["cons"], after_state.position, after_state.rotation, after_state.values)
        lines = [f"{obj.name}: {len(items)} constraints solved on frames {frames[0]}-{frames[-1]}, {len(tk)} keys "
                 f"per channel for {len(frames)} frames"]
        for i, spec in enumerate(items):
            b, a = np.nanmax(plan["before"][:, i]), np.nanmax(after[:, i])
            unit = "°" if spec["kind"] == "AIM" else ""
            scale = math.degrees if spec["kind"] == "AIM" else float
            spec["before"], spec["after"] = float(b), float(a)
            spec["conflict"] = [bc.label(items[j]) for c in sol.conflicts if i in c.members
                                for j in c.members if j != i]
            lines.append(f"{bc.label(spec)}: largest residual {scale(b):.3g}{unit} in Blender's stack, "
                         f"{scale(a):.3g}{unit} baked")
        bc.save_specs(obj, items)
        for line in lines:
            base.report(self, context, line)
        for c in sol.conflicts:
            text = self._conflict_text(plan, c)
            lines.append(text)
            base.report(self, context, f"{obj.name}: {text} (left to the others there)", "WARNING")
        bc.store_report(obj, lines)


class KEYANIM_OT_restore_constraints(base.RigOperator):
    """Put back the keys a constraint solve replaced and unmute the object's native constraints"""

    bl_idname = "keyanim.restore_constraints"
    bl_label = "Restore Live Constraints"

    object: StringProperty(name="Object", description="The constrained object (empty: the active object)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = base.object_or_active(context, self.object)
        if isinstance(obj, str):
            return self._fail(obj)
        items = bc.specs(obj)
        if not items:
            return self._fail(f"{obj.name!r} has no KeyAnim constraints")
        restored = bc.restore(obj, _channels(obj, items))
        bc.set_muted(obj, items, False)
        base.report(self, context, f"{obj.name!r}: native constraints live again"
                                 + (", baked keys replaced by the originals" if restored else ""))
        return {"FINISHED"}


_CLASSES = (KEYANIM_OT_add_constraint, KEYANIM_OT_solve_constraints, KEYANIM_OT_restore_constraints)

register, unregister = bpy.utils.register_classes_factory(_CLASSES)
