"""Rigid bodies and collision checks (course sections 6 and 8): keyanim.bake_rigid_body keys mesh objects as rigid
bodies that fly and tumble (mass and inertia from the closed mesh and a density, Euler's equations integrated by
core.dynamics.rigid) as location + quaternion keys; keyanim.check_collisions lists the frame ranges in which
objects interpenetrate, the deepest penetration and where."""

from __future__ import annotations

import json
import math

import bpy
import numpy as np
from bpy.props import FloatProperty, FloatVectorProperty, IntProperty, StringProperty

from ..keyanim_addon.blender import bodies
from ..keyanim_addon.blender.rotation import Target
from ..keyanim_addon.core import rotation as rot
from ..keyanim_addon.core.dynamics import rigid
from ..keyanim_addon.core.kinematics import dh as kin
from . import base
from .rotation import write_channel_keys

RECIPE = "keyanim_rigid_body"
RESULT = "keyanim_collisions"
MAX_TURN_PER_STEP = 0.02  # radians: |ω|·h, the 4th-order splitting's energy error is then below 1e-8


def _objects(op: bpy.types.Operator, context: bpy.types.Context) -> list[bpy.types.Object]:
    """The named objects (object, then objects), else the selected ones; ValueError if none or repeated."""
    named = op.object or len(op.objects)
    objs = base.named_objects(context, op.object, op.objects) if named else list(context.selected_objects)
    if not objs:
        raise ValueError("no objects (give Object and Objects or select some)")
    if len(set(objs)) != len(objs):
        raise ValueError("each object may be listed once")
    return objs


class KEYANIM_OT_bake_rigid_body(base.RigOperator):
    """Key mesh objects as rigid bodies under gravity: mass and inertia from the closed mesh and a density,
    tumbling by Euler's equations, as location and quaternion keys"""

    bl_idname = "keyanim.bake_rigid_body"
    bl_label = "Bake Rigid Body"

    object: StringProperty(name="Object", description="First body (empty with no Objects: the selected objects)")
    objects: base.objects_property("Further bodies (each independent of the others)")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=120)
    density: FloatProperty(name="Density", default=1000.0, description="Mass per volume (kg/m³) of the solid "
                           "the closed mesh bounds")
    mass: FloatProperty(name="Mass", default=0.0, description="Total mass (kg) of each body instead of the "
                        "density's (0: from the density); the inertia scales with it")
    velocity: FloatVectorProperty(name="Velocity", size=3, subtype="VELOCITY",
                                  description="Start velocity of the centre of mass (units per second)")
    angular_velocity: FloatVectorProperty(name="Angular Velocity", size=3, default=(0.0, 0.0, 0.0),
                                          description="Start angular velocity (radians per second, world axes)")
    gravity: FloatVectorProperty(name="Gravity", size=3, default=(0.0, 0.0, -9.81), subtype="ACCELERATION")
    error_bound: FloatProperty(name="Rotation Error", default=0.05, min=1e-4, max=10.0,
                               description="Largest angle (degrees) between the keyed and the integrated rotation")
    tolerance: FloatProperty(name="Location Tolerance", default=1e-4, min=1e-7, precision=6, subtype="DISTANCE")

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            objs = _objects(self, context)
            if self.frame_end <= self.frame_start:
                raise ValueError(f"need frame_start < frame_end, got {self.frame_start}..{self.frame_end}")
            if not (math.isfinite(self.density) and self.density > 0):
                raise ValueError(f"density must be positive, got {self.density:g}")
            if not (math.isfinite(self.mass) and self.mass >= 0):
                raise ValueError(f"mass must be positive (or 0 for the density's), got {self.mass:g}")
            scene = context.scene
            scene.frame_set(self.frame_start)
            depsgraph = context.evaluated_depsgraph_get()
            found = [bodies.rigid_body(o, self.density, depsgraph) for o in objs]
            baked = self.bake(context, found)
        except ValueError as exc:
            return self._fail(str(exc))
        steps, worst, nkeys = baked
        base.report(self, context, f"baked {len(objs)} rigid bodies over frames {self.frame_start}-"
                                 f"{self.frame_end} ({steps} steps), rotation within {math.degrees(worst):.3g}° "
                                 f"of the integration, {nkeys} keys per channel at most")
        return {"FINISHED"}

    def bake(self, context: bpy.types.Context, found: list) -> tuple[int, float, int]:
        """Integrate every body, fit the keys, write them; ValueError before writing if a fit fails."""
        rate = context.scene.render.fps / context.scene.render.fps_base
        scale = np.array([self.mass / b.mass if self.mass > 0 else 1.0 for b in found])
        mass = np.array([b.mass for b in found]) * scale
        moments = np.array([b.moments for b in found]) * scale[:, None]
        frames = self.frame_end - self.frame_start
        omega = np.tile(np.array(self.angular_velocity, dtype=np.float64), (len(found), 1))
        sub = max(4, math.ceil(float(np.linalg.norm(omega[0])) / rate / MAX_TURN_PER_STEP))
        h, steps = 1.0 / (rate * sub), frames * sub
        if steps > rigid.max_steps(len(found)):
            raise ValueError(f"{steps} steps for {len(found)} bodies exceed the 512 MB budget: bake fewer frames "
                             "or slower spins")
        g = np.array(self.gravity, dtype=np.float64)
        wrench = (lambda t, x, v, q, w: (mass[:, None] * g, np.zeros_like(x))) if g.any() else None
        traj = rigid.simulate(mass, moments, [b.centre for b in found], np.tile(self.velocity, (len(found), 1)),
                              rot.matrix_to_quat(np.array([b.axes for b in found])), omega, h, steps, wrench)
        body_m = np.einsum("tbji,tbj->tbi", rot.quat_to_matrix(traj.quats), traj.momentum)
        f0 = float(self.frame_start)
        fits, worst, nkeys = [], 0.0, 0
        with base.progress(context, len(found)) as step:
            for k, body in enumerate(found):
                def pose(t: np.ndarray, k: int = k) -> tuple[np.ndarray, np.ndarray]:
                    s = np.clip((np.asarray(t, dtype=np.float64) - f0) * sub, 0.0, steps)
                    i = np.minimum(np.floor(s).astype(int), steps - 1)
                    dt = (s - i) * h
                    q, _ = rigid.free_rotation(traj.quats[i, k], body_m[i, k], np.tile(moments[k], (len(i), 1)), dt)
                    x = traj.centres[i, k] + traj.velocities[i, k] * dt[:, None] + 0.5 * g * (dt * dt)[:, None]
                    return body.object_pose(x, q)

                every = f0 + np.arange(frames + 1, dtype=np.float64)
                loc, _ = pose(every)
                tk, vk, sk = kin.joint_keys(every, loc, self.tolerance, min_gap=0.02)
                fitted = rot.fit_rotation(lambda t: pose(np.atleast_1d(t))[1], every[::8] if frames % 8 == 0 else
                                          np.union1d(every[::8], every[-1:]), "QUATERNION",
                                          math.radians(self.error_bound))
                fits.append((tk, vk, sk, fitted))
                worst = max(worst, fitted.max_error)
                nkeys = max(nkeys, len(tk), len(fitted.frames))
                step(k + 1)
        for body, (tk, vk, sk, fitted) in zip(found, fits):
            obj = body.obj
            obj.rotation_mode = "QUATERNION"
            bodies.write_location(obj, tk, vk, sk)
            write_channel_keys(Target(obj, obj, "", "Object Transforms"), fitted)
            obj[RECIPE] = {"frame_start": self.frame_start, "frame_end": self.frame_end, "mass": float(
                body.mass * (self.mass / body.mass if self.mass > 0 else 1.0)), "density": self.density}
        return steps, worst, nkeys


class KEYANIM_OT_check_collisions(base.RigOperator):
    """List every frame range in which two of the objects interpenetrate, the deepest penetration and where"""

    bl_idname = "keyanim.check_collisions"
    bl_label = "Check Collisions"

    object: StringProperty(name="Object", description="First object (empty with no Objects: the selected ones)")
    objects: base.objects_property("Further objects to check against each other")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=120)

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            objs = _objects(self, context)
            if len(objs) < 2:
                raise ValueError("a collision check needs two different objects at least")
            meshless = [o.name for o in objs if o.type != "MESH"]
            if meshless:
                raise ValueError(f"not mesh objects: {meshless}")
            if self.frame_end < self.frame_start:
                raise ValueError(f"need frame_start ≤ frame_end, got {self.frame_start}..{self.frame_end}")
            frames = range(self.frame_start, self.frame_end + 1)
            with base.progress(context, len(frames)) as step:
                found = bodies.interpenetrations(objs, frames, context.scene, step)
        except ValueError as exc:
            return self._fail(str(exc))
        context.scene[RESULT] = json.dumps(found)
        for r in found:
            where = ", ".join(f"{c:.3g}" for c in r["where"]) if r["depth"] > 0 else "surfaces only"
            base.report(self, context, f"{r['objects'][0]} and {r['objects'][1]} interpenetrate over frames "
                                     f"{r['frame_start']}-{r['frame_end']}: deepest {r['depth']:.4g} at frame "
                                     f"{r['frame']} ({where})", "WARNING")
        if not found:
            base.report(self, context, f"no interpenetration among {len(objs)} objects over frames "
                                     f"{self.frame_start}-{self.frame_end}")
        return {"FINISHED"}


_CLASSES = (KEYANIM_OT_bake_rigid_body, KEYANIM_OT_check_collisions)
register, unregister = bpy.utils.register_classes_factory(_CLASSES)
