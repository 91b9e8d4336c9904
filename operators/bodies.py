"""Rigid bodies and collision checks (course sections 6 and 8): keyanim.bake_rigid_body keys mesh objects as rigid
bodies that fly and tumble (mass and inertia from the closed mesh and a density, Euler's equations integrated by
core.dynamics.rigid) as location + quaternion keys; keyanim.check_collisions lists the frame ranges in which
objects interpenetrate, the deepest penetration and where."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Optional

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, StringProperty

from ..keyanim_addon.blender import bodies, compat, guard, keys
from ..keyanim_addon.blender.dynamics import colliders as mesh_colliders
from ..keyanim_addon.blender.dynamics import joint_bake, joints
from ..keyanim_addon.blender.rotation import Target
from ..keyanim_addon.core import rotation as rot
from ..keyanim_addon.core.dynamics import body_contact, rigid, rigid_contact
from ..keyanim_addon.core.kinematics import dh as kin
from . import base, modal
from .rotation import write_channel_keys

RECIPE = "keyanim_rigid_body"
RESULT = "keyanim_collisions"
CONTACTS = "keyanim_rigid_contacts"  # the last rigid bake's impacts (JSON list) on the scene
LINK = "another body"  # what a chain link's impact on another baked link lists as its collider
CONTACT_SUBSTEPS = 8  # steps per frame at least when the bodies collide
MAX_TURN_PER_STEP = 0.02  # radians: |ω|·h, the 4th-order splitting's energy error is then below 1e-8
MAX_TURN_PER_FRAME = 40.0  # radians: about 1.1 rad per quaternion key within 0.05°, and 50 keys a frame at most
FREE_CHANNELS = [("location", i) for i in range(3)] + [("rotation_quaternion", i) for i in range(4)]


def _objects(op: bpy.types.Operator, context: bpy.types.Context) -> list[bpy.types.Object]:
    """The named objects (object, then objects), else the selected ones; ValueError if none or repeated."""
    named = op.object or len(op.objects)
    objs = base.named_objects(context, op.object, op.objects) if named else list(context.selected_objects)
    if not objs:
        raise ValueError("no objects (give Object and Objects or select some)")
    if len(set(objs)) != len(objs):
        raise ValueError("each object may be listed once")
    return objs


class KEYANIM_OT_bake_rigid_body(modal.BackgroundBake, base.RigOperator):
    """Key mesh objects as rigid bodies under gravity: mass and inertia from the closed mesh and a density,
    tumbling by Euler's equations, as location and quaternion keys"""

    bl_idname = "keyanim.bake_rigid_body"
    bl_label = "Bake Rigid Body"

    object: StringProperty(name="Object", description="First body (empty with no Objects: the selected objects)")
    objects: base.objects_property("Further bodies (free ones collide with each other)")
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
    ground: BoolProperty(name="Ground", default=False, description="Collide with a level ground (restitution and "
                         "friction from each body's KeyAnim body settings)")
    ground_height: FloatProperty(name="Ground Height", default=0.0, subtype="DISTANCE")
    colliders: base.objects_property("Mesh objects the bodies collide with (static or keyed), beside every mesh "
                                     "whose Collider box is ticked")
    error_bound: FloatProperty(name="Rotation Error", default=0.05, min=1e-4, max=10.0,
                               description="Largest angle (degrees) between the keyed and the integrated rotation")
    tolerance: FloatProperty(name="Location Tolerance", default=1e-4, min=1e-7, precision=6, subtype="DISTANCE")
    limit_restitution: FloatProperty(name="Limit Restitution", default=0.0, min=0.0, max=1.0,
                                     description="Share of its speed a jointed body keeps, reversed, when its joint "
                                     "reaches a limit (0: it stops there, 1: elastic)")

    def bake(self, context: bpy.types.Context):
        """Checks and reads at Start (the scene's frame put back after); the bodies integrated and their keys fitted
        (in a thread from invoke: modal.BackgroundBake); the writes. Free bodies, colliding ones and jointed ones."""
        scene = context.scene
        now = scene.frame_current, scene.frame_subframe
        try:
            objs = _objects(self, context)
            guard.finite_props(self)
            for obj in objs:
                guard.editable_animation(obj)
            if self.frame_end <= self.frame_start:
                raise ValueError(f"need frame_start < frame_end, got {self.frame_start}..{self.frame_end}")
            guard.frame_range(self.frame_start, self.frame_end)
            guard.budget("Frames", self.frame_end - self.frame_start + 1, guard.FRAME_BUDGET)
            if not (math.isfinite(self.density) and self.density > 0):
                raise ValueError(f"density must be positive, got {self.density:g}")
            if not (math.isfinite(self.mass) and self.mass >= 0):
                raise ValueError(f"mass must be positive (or 0 for the density's), got {self.mass:g}")
            scene.frame_set(self.frame_start)
            try:
                depsgraph = context.evaluated_depsgraph_get()
                found = [bodies.rigid_body(o, self.density, depsgraph) for o in objs]
                hangs = [joint_bake.joint_of(o) for o in objs]
                if any(hangs):
                    joint_bake.check(objs, hangs, joints._depends_on)
                    for h in hangs:
                        guard.editable_animation(h.empty)
                hit_objs = mesh_colliders.find(scene, objs, base.named_objects(context, "", self.colliders)
                                               if len(self.colliders) else [])
            finally:
                scene.frame_set(now[0], subframe=now[1])
            self.check_motion(scene, found)
            for obj, h in zip(objs, hangs):      # the F-curves the bake rewrites: not locked, no active modifiers
                owner, paths = (h.empty, joint_bake.channels(h.kind, h.axis)) if h else (obj, FREE_CHANNELS)
                guard.keyed(owner, [compat.find_fcurve(owner, path, i) for path, i in paths])
        except ValueError as exc:
            return self._fail(str(exc))
        if any(hangs):
            return (yield from self.bake_jointed(context, found, hangs, hit_objs))
        return (yield from self.bake_free(context, found, hit_objs))

    def check_motion(self, scene: bpy.types.Scene, found: list) -> None:
        """Refuse, before integrating, a start spin faster than rotation keys can follow and a start velocity or
        gravity that would carry the bodies past the keys' value limit (naming the property and its value)."""
        rate = scene.render.fps / scene.render.fps_base
        spin = float(np.linalg.norm(np.array(self.angular_velocity, dtype=np.float64)))   # float32 would overflow
        if spin / rate > MAX_TURN_PER_FRAME:
            raise ValueError(f"Angular Velocity is {spin:g} rad/s: {spin / rate:.3g} rad per frame, more than the "
                             f"{MAX_TURN_PER_FRAME:g} that rotation keys (50 a frame at most) can follow: give a "
                             "slower spin")
        t = (self.frame_end - self.frame_start) / rate
        speed = float(np.linalg.norm(np.array(self.velocity, dtype=np.float64)))
        g = float(np.linalg.norm(np.array(self.gravity, dtype=np.float64)))
        start = max(float(np.abs(b.centre).max()) for b in found)
        reach = start + speed * t + 0.5 * g * t * t
        if reach > guard.KEY_VALUE_LIMIT:
            name, value = ("Velocity", speed) if speed * t >= 0.5 * g * t * t else ("Gravity", g)
            raise ValueError(f"{name} is {value:g}: the bodies would move up to {reach:.3g} units over frames "
                             f"{self.frame_start}-{self.frame_end}, past the key limit of {guard.KEY_VALUE_LIMIT:g}")

    def bake_free(self, context: bpy.types.Context, found: list, hit_objs: list):
        """Integrate every body, fit the keys (a refusal before writing if a fit fails), write them. With a ground
        or colliders the bodies collide (collide(): core.dynamics.rigid_contact) and their impacts are listed; bodies
        that meet each other are integrated again together (meet(): core.dynamics.body_contact)."""
        scene = context.scene
        rate = scene.render.fps / scene.render.fps_base
        scale = np.array([self.mass / b.mass if self.mass > 0 else 1.0 for b in found])
        mass = np.array([b.mass for b in found]) * scale
        moments = np.array([b.moments for b in found]) * scale[:, None]
        frames = self.frame_end - self.frame_start
        omega = np.tile(np.array(self.angular_velocity, dtype=np.float64), (len(found), 1))
        colliding = self.ground or bool(hit_objs)
        sub = max(CONTACT_SUBSTEPS if colliding or len(found) > 1 else 4,
                  math.ceil(float(np.linalg.norm(omega[0])) / rate / MAX_TURN_PER_STEP))
        h, steps = 1.0 / (rate * sub), frames * sub
        if steps > rigid.max_steps(len(found)):
            return self._fail(f"{steps} steps for {len(found)} bodies exceed the 512 MB budget: bake fewer frames "
                              "or slower spins")
        g = np.array(self.gravity, dtype=np.float64)
        wrench = (lambda t, x, v, q, w: (mass[:, None] * g, np.zeros_like(x))) if g.any() else None
        quats0 = rot.matrix_to_quat(np.array([b.axes for b in found]))
        v0 = np.tile(np.array(self.velocity, dtype=np.float64), (len(found), 1))
        f0, tolerance, error_bound = float(self.frame_start), self.tolerance, math.radians(self.error_bound)
        simulated = (frames + 1 if hit_objs else 0) + steps if colliding else 1   # collide()'s steps, or one
        contacts, impacts = None, []
        settings = [(b.obj.keyanim_body.restitution, b.obj.keyanim_body.friction) for b in found]
        groups: list = []
        try:
            with self.progress(context, simulated + len(found)) as step:
                read = self.surfaces(context, found, hit_objs, sub, step) if colliding else None
                yield True                        # the computation, numpy only (in a thread from invoke)
                if colliding:
                    traj, contacts, impacts = self.collide(read, found, mass, moments, v0, quats0, omega, g, h, sub,
                                                           step)
                else:
                    traj = rigid.simulate(mass, moments, [b.centre for b in found], v0, quats0, omega, h, steps,
                                          wrench)
                if len(found) > 1:
                    traj, contacts, impacts, groups = self.meet(found, traj, contacts, impacts, mass, moments, g, h,
                                                                settings, read, lambda i: step(simulated))
                step(simulated)
                fits, worst, nkeys = self.fit_keys(found, traj, impacts, moments, g, f0, frames, sub, h,
                                                   colliding or bool(groups), tolerance, error_bound,
                                                   lambda k: step(simulated + k))
        except ValueError as exc:
            return self._fail(str(exc))
        yield                                     # the writes, in the main thread
        scene.frame_set(self.frame_start)         # where the bake read the bodies (as before modal.BackgroundBake)
        with guard.uninterrupted():               # Ctrl-C: every body written or none
            for body, (tk, vk, sk, fitted) in zip(found, fits):
                obj = body.obj
                recipe = obj.get(RECIPE)
                first = recipe.to_dict() if recipe is not None else {
                    "rotation_mode": obj.rotation_mode, "static_location": list(obj.location),
                    "static_quaternion": list(obj.rotation_quaternion), "static_euler": list(obj.rotation_euler),
                    "static_axis_angle": list(obj.rotation_axis_angle)}
                first.update(frame_start=self.frame_start, frame_end=self.frame_end, density=self.density,
                             mass=float(body.mass * (self.mass / body.mass if self.mass > 0 else 1.0)))
                obj.rotation_mode = "QUATERNION"
                bodies.write_location(obj, tk, vk, sk)
                write_channel_keys(Target(obj, obj, "", "Object Transforms"), fitted)
                obj[RECIPE] = first
        shared = "".join(dict.fromkeys(guard.shared_note(b.obj) for b in found))
        base.report(self, context, f"baked {len(found)} rigid bodies over frames {self.frame_start}-"
                                 f"{self.frame_end} ({steps} steps), rotation within {math.degrees(worst):.3g}° "
                                 f"of the integration, {nkeys} keys per channel at most{shared}")
        if contacts is not None:
            scene[CONTACTS] = json.dumps(contacts)
            names = [o.name for o in hit_objs] + (["ground"] if self.ground else []) \
                + [found[k].obj.name for group in groups for k in group]
            base.report(self, context, mesh_colliders.contact_summary(contacts, names))
        return {"FINISHED"}

    def meet(self, found: list, traj, contacts: Optional[list], impacts: list, mass: np.ndarray,
             moments: np.ndarray, g: np.ndarray, h: float, settings: list, read: Optional["_Surfaces"],
             step) -> tuple:
        """The bodies whose bounding spheres meet over the run integrated again together, colliding with each
        other and the ground (core.dynamics.body_contact), until no group meets another body (numpy only): the
        trajectory, the contacts and impacts with theirs in place of the first run's, and the groups. A group
        collides with the collider meshes' triangles (`read`) too (static or keyed, per step), where its bounding
        spheres come near their box; body_contact refuses what it cannot solve (a body that is not convex, more than
        its MAX_BODIES in a group)."""
        reach = np.array([float(np.linalg.norm(b.hull, axis=1).max()) for b in found])
        shapes: dict = {}
        solved: list = []
        frames, steps = self.frame_end - self.frame_start, len(traj.times) - 1
        rate = frames / (h * steps)
        box = None
        if read is not None and read.names:          # the colliders' box over the whole bake
            flat = read.surfaces.triangles.reshape(-1, 3)
            box = flat.min(axis=0), flat.max(axis=0)
        for _ in range(len(found)):
            groups = body_contact.meeting(traj.centres, reach, solved)
            if groups == solved:
                break
            for group in groups:
                if group in solved:
                    continue
                tris = None
                if box is not None:
                    near = np.maximum(box[0] - traj.centres[:, group], 0.0) \
                        + np.maximum(traj.centres[:, group] - box[1], 0.0)
                    if (np.linalg.norm(near, axis=2) <= 1.01 * reach[group] + 1e-6).any():
                        tris = read.surfaces.triangles
                for k in group:
                    if k not in shapes:
                        shapes[k] = body_contact.shape(found[k].hull, found[k].faces, repr(found[k].obj.name))
                run = body_contact.simulate(
                    mass[group], moments[group], [shapes[k] for k in group], traj.centres[0, group],
                    traj.velocities[0, group], traj.quats[0, group], traj.omega[0, group], h, steps, g,
                    self.ground_height if self.ground else None, [settings[k][0] for k in group],
                    [settings[k][1] for k in group], step=step, triangles=tris)
                t = run.trajectory
                for name in ("centres", "velocities", "quats", "omega", "momentum"):
                    getattr(traj, name)[:, group] = getattr(t, name)
                impacts = [i for i in impacts if i[0] not in group] + [
                    (group[b], t_hit, point, normal, impulse) for b, t_hit, point, normal, impulse, _ in run.impacts]
                body_names = {k: found[k].obj.name for k in group}
                contacts = [c for c in (contacts or []) if c["body"] not in body_names.values()] + [
                    {"frame": self.frame_start + t_hit * rate, "body": body_names[group[b]],
                     "collider": "ground" if other == body_contact.GROUND else body_names[group[other]]
                     if other >= 0 else _nearest_collider(point, read.surfaces.triangles, read.owner, read.names,
                                                          t_hit, h), "impulse": impulse}
                    for b, t_hit, point, normal, impulse, other in run.impacts]
            solved = groups
        return traj, contacts, impacts, solved

    @staticmethod
    def fit_keys(found: list, traj, impacts: list, moments: np.ndarray, g: np.ndarray, f0: float, frames: int,
                 sub: int, h: float, colliding: bool, tolerance: float, error_bound: float, step) -> tuple:
        """Each body's location keys (within `tolerance`) and quaternion keys (within `error_bound` radians) from
        the integrated trajectory, numpy only: the fits, the worst rotation error, the most keys per channel."""
        steps = frames * sub
        body_m = np.einsum("tbji,tbj->tbi", rot.quat_to_matrix(traj.quats), traj.momentum)
        fits, worst, nkeys = [], 0.0, 0
        for k, body in enumerate(found):
            def pose(t: np.ndarray, k: int = k, body=body) -> tuple[np.ndarray, np.ndarray]:
                s = np.clip((np.asarray(t, dtype=np.float64) - f0) * sub, 0.0, steps)
                i = np.minimum(np.floor(s).astype(int), steps - 1)
                dt = (s - i) * h
                q, _ = rigid.free_rotation(traj.quats[i, k], body_m[i, k], np.tile(moments[k], (len(i), 1)), dt)
                x = traj.centres[i, k] + traj.velocities[i, k] * dt[:, None] + 0.5 * g * (dt * dt)[:, None]
                if colliding:  # blend with the flight back from the next step: continuous across impacts
                    back = dt - h
                    qb, _ = rigid.free_rotation(traj.quats[i + 1, k], body_m[i + 1, k],
                                                np.tile(moments[k], (len(i), 1)), back)
                    xb = traj.centres[i + 1, k] + traj.velocities[i + 1, k] * back[:, None] \
                        + 0.5 * g * (back * back)[:, None]
                    w = (dt / h)[:, None]
                    qb = qb * np.where(np.einsum("ij,ij->i", q, qb) < 0, -1.0, 1.0)[:, None]
                    q = (1 - w) * q + w * qb
                    q /= np.linalg.norm(q, axis=1, keepdims=True)
                    x = (1 - w) * x + w * xb
                return body.object_pose(x, q)

            every = f0 + np.arange(frames + 1, dtype=np.float64)
            loc, _ = pose(every)
            tk, vk, sk = kin.joint_keys(every, loc, tolerance, min_gap=0.02)
            key_times = every[::8] if frames % 8 == 0 else np.union1d(every[::8], every[-1:])
            steps_hit = np.unique([min(int(t / h), steps - 1) for b, t, *_ in impacts if b == k])
            for f in np.unique(np.r_[steps_hit, steps_hit + 1]) / sub + f0:
                # the rotation keys may break at both ends of a step with an impact (the spin jumps there)
                if np.abs(key_times - f).min() > 0.05:
                    key_times = np.union1d(key_times, [f])
            fitted = rot.fit_rotation(lambda t: pose(np.atleast_1d(t))[1], key_times, "QUATERNION", error_bound)
            fits.append((tk, vk, sk, fitted))
            worst = max(worst, fitted.max_error)
            nkeys = max(nkeys, len(tk), len(fitted.frames))
            step(k + 1)
        return fits, worst, nkeys

    def bake_jointed(self, context: bpy.types.Context, found: list, hangs: list, hit_objs: list):
        """Bodies that hang on KeyAnim joints: integrated together with their joints held (core.dynamics.joints),
        colliding with the ground and the colliders inside that integration (core.dynamics.joint_contact), keyed on
        the joint Empties' channels; a refusal before writing if they cannot be."""
        objs = [b.obj for b in found]
        scene = context.scene
        rate = scene.render.fps / scene.render.fps_base
        scale = np.array([self.mass / b.mass if self.mass > 0 else 1.0 for b in found])
        mass = np.array([b.mass for b in found]) * scale
        moments = np.array([b.moments for b in found]) * scale[:, None]
        frames = self.frame_end - self.frame_start
        sub = joint_bake.SUBSTEPS
        if frames * sub > rigid.max_steps(len(found)):
            return self._fail(f"{frames * sub} steps for {len(found)} jointed bodies exceed the 512 MB budget: bake "
                              "fewer frames")
        colliding = self.ground or bool(hit_objs)
        tris, owner, names = None, np.zeros(0, int), []
        velocity, omega = np.array(self.velocity, dtype=np.float64), np.array(self.angular_velocity, dtype=np.float64)
        gravity, f0, f1 = np.array(self.gravity, dtype=np.float64), self.frame_start, self.frame_end
        restitution, ground = self.limit_restitution, self.ground_height if self.ground else None
        offset = frames + 1 if hit_objs else 0
        try:
            with self.progress(context, (frames + 1) * (2 if hit_objs else 1) + frames * sub) as step:
                if hit_objs:
                    sampled = mesh_colliders.sample(hit_objs, f0, f1, sub, scene, step)
                    tris, owner, names = sampled.per_step(sub), sampled.owner, sampled.names
                read = joint_bake.sample(found, hangs, f0, f1, scene, lambda i: step(offset + i))
                yield True                        # the computation, numpy only (in a thread from invoke)
                run, kin_world, kin_parents = joint_bake.simulate(
                    found, hangs, read, mass, moments, velocity, omega, gravity, rate, f0, f1,
                    lambda i: step(offset + i), restitution, ground, tris)
        except ValueError as exc:
            return self._fail(str(exc))
        yield                                     # the keys' values and the writes, in the main thread
        scene.frame_set(self.frame_start)
        t = run.trajectory
        worlds = [joint_bake.world_matrices(b, t.centres[:, k], t.quats[:, k]) for k, b in enumerate(found)]
        every = float(self.frame_start) + np.arange(frames * sub + 1, dtype=np.float64) / sub
        writes = []
        for k, (body, h) in enumerate(zip(found, hangs)):
            parent = worlds[objs.index(h.parent)] if h.parent in objs else kin_world[:, kin_parents.index(h.parent)]
            values = joint_bake.channel_values(h, worlds[k], worlds[k][0], parent)
            past = joint_bake.past_limits(h, values)
            if past > 1e-6:
                return self._fail(f"the integrated {h.kind.lower()} joint of {body.obj.name!r} passes its limits by "
                                  f"{past:.2e}: its Limit constraints are not the ones the bake read")
            # a limited or colliding joint is keyed from every step (its stops are kinks between frames), a free one
            # per frame
            at = slice(None) if h.bounds is not None or colliding or run.impacts else slice(None, None, sub)
            if h.bounds is not None:
                values = np.clip(values, h.bounds[0], h.bounds[1])
            writes.append((every[at], values[at]))
        nkeys = 0
        with guard.uninterrupted():               # Ctrl-C: every joint written or none
            for body, h, (times, values) in zip(found, hangs, writes):
                empty, obj = h.empty, body.obj
                recipe = obj.get(RECIPE)
                first = recipe.to_dict() if recipe is not None else {
                    "joint": empty.name, "rotation_mode": empty.rotation_mode,
                    "static_location": list(empty.location), "static_quaternion": list(empty.rotation_quaternion),
                    "static_euler": list(empty.rotation_euler)}
                first.update(frame_start=self.frame_start, frame_end=self.frame_end, density=self.density,
                             mass=float(mass[objs.index(obj)]), joint=empty.name, kind=h.kind, axis=h.axis)
                nkeys = max(nkeys, joint_bake.write(h, times, values, self.tolerance))
                obj[RECIPE] = first
        hits = f", {len(run.events)} limit hits" if any(h.limits is not None for h in hangs) else ""
        deep = f", no vertex, edge or face deeper than {run.penetration.max():.1e} behind the ground or a collider" \
            if colliding else ""
        shared = "".join(dict.fromkeys(guard.shared_note(h.empty) for h in hangs))
        base.report(self, context, f"baked {len(objs)} jointed rigid bodies over frames {self.frame_start}-"
                                 f"{self.frame_end} ({frames * sub} steps): joints held within "
                                 f"{run.residual.max():.1e} by the integration{hits}{deep}, keyed on the joint "
                                 f"Empties ({nkeys} keys per channel at most){shared}")
        if colliding or run.impacts:              # links of a chain also collide with each other
            h = 1.0 / (rate * sub)
            contacts = []
            for t, body, point, normal, arrival, _ in run.impacts:
                z_ground = self.ground and abs(point[2] - self.ground_height) < 1e-3 and normal[2] > 0.999
                collider = "ground" if z_ground else (names and _nearest_collider(point, tris, owner, names, t, h,
                                                                                  within=1e-3)) or LINK
                contacts.append({"frame": self.frame_start + t * rate, "body": objs[body].name,
                                 "collider": collider, "speed": arrival})
            scene[CONTACTS] = json.dumps(contacts)
            base.report(self, context, mesh_colliders.contact_summary(
                contacts, [o.name for o in hit_objs] + (["ground"] if self.ground else []) + [LINK]))
        return {"FINISHED"}

    def surfaces(self, context: bpy.types.Context, found: list, hit_objs: list, sub: int, step) -> "_Surfaces":
        """What collide() integrates against, read from Blender in the main thread: the colliders' triangles per
        step (their frames sampled, counted by `step`), the ground, the bodies' restitution and friction."""
        tris, owner, names = None, np.zeros(0, int), []
        if hit_objs:
            sampled = mesh_colliders.sample(hit_objs, self.frame_start, self.frame_end, sub, context.scene, step)
            tris, owner, names = sampled.per_step(sub), sampled.owner, sampled.names
        settings = [b.obj.keyanim_body for b in found]
        ground = self.ground_height if self.ground else None
        return _Surfaces(rigid_contact.Surfaces(ground, tris), owner, names, [s.restitution for s in settings],
                         [s.friction for s in settings], [b.obj.name for b in found])

    def collide(self, read: "_Surfaces", found: list, mass: np.ndarray, moments: np.ndarray, v0: np.ndarray,
                quats0: np.ndarray, omega: np.ndarray, g: np.ndarray, h: float, sub: int, step) -> tuple:
        """The bodies' contact run among the ground and the colliders' triangles per step (the bodies' vertices,
        edges and faces against the triangles' faces, edges and vertices), numpy only: the trajectory and the
        impacts as (frame, body, collider) records."""
        k = max(len(b.hull) for b in found)
        hull = np.array([np.concatenate([b.hull, np.repeat(b.hull[-1:], k - len(b.hull), axis=0)]) for b in found])
        frames = self.frame_end - self.frame_start
        offset = frames + 1 if read.names else 0     # the colliders' frames sampled first
        run = rigid_contact.simulate(mass, moments, hull, [b.centre for b in found], v0, quats0, omega, h,
                                     frames * sub, g, read.surfaces, read.restitution, read.friction,
                                     step=lambda i: step(offset + i), faces=[b.faces for b in found])
        rate = 1.0 / (h * sub)
        ground = read.surfaces.ground
        contacts = []
        for body, t, point, normal, impulse in run.impacts:
            z_ground = ground is not None and abs(point[2] - ground) < 1e-3 and normal[2] > 0.999
            contacts.append({"frame": self.frame_start + t * rate, "body": read.bodies[body],
                             "collider": "ground" if z_ground or not read.names else
                             _nearest_collider(point, read.surfaces.triangles, read.owner, read.names, t, h),
                             "impulse": impulse})
        return run.trajectory, contacts, run.impacts


@dataclass
class _Surfaces:
    """What a free bake's contacts read from Blender before the computation (KEYANIM_OT_bake_rigid_body.surfaces)."""
    surfaces: rigid_contact.Surfaces
    owner: np.ndarray
    names: list
    restitution: list
    friction: list
    bodies: list


def _nearest_collider(point: np.ndarray, tris: np.ndarray, owner: np.ndarray, names: list, t: float,
                      h: float, within: float = math.inf) -> Optional[str]:
    """The name of the collider whose triangle is nearest to an impact point at time t (None if it is farther
    than `within`: the point is on something else, another link of a chain)."""
    from ..keyanim_addon.core.dynamics.collide import closest_points

    at = tris if tris.ndim == 3 else tris[min(int(round(t / h)), len(tris) - 1)]
    p = np.tile(point, (len(at), 1))
    d = np.linalg.norm(p - closest_points(p, at[:, 0], at[:, 1], at[:, 2]), axis=1)
    return names[int(owner[int(d.argmin())])] if d.min() <= within else None


class KEYANIM_OT_restore_rigid_body(base.RigOperator):
    """Put back the location and rotation keys (and rotation mode) a rigid-body bake replaced"""

    bl_idname = "keyanim.restore_rigid_body"
    bl_label = "Restore Rigid Body"

    object: StringProperty(name="Object", description="First body (empty with no Objects: the selected objects)")
    objects: base.objects_property("Further bodies to restore")

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            objs = _objects(self, context)
            for obj in objs:
                guard.editable_animation(obj)
        except ValueError as exc:
            return self._fail(str(exc))
        missing = [o.name for o in objs if RECIPE not in o]
        if missing:
            return self._fail(f"not baked as rigid bodies by KeyAnim: {missing}")
        for obj in objs:
            recipe = obj[RECIPE].to_dict()
            if "joint" in recipe:
                _restore_joint(obj, recipe)
                continue
            keys.restore_channels(obj, [("location", i) for i in range(3)] +
                                  [("rotation_quaternion", i) for i in range(4)])
            for i in range(3):
                if compat.find_fcurve(obj, "location", i) is None and "static_location" in recipe:
                    obj.location[i] = recipe["static_location"][i]
            for i in range(4):
                if compat.find_fcurve(obj, "rotation_quaternion", i) is None and "static_quaternion" in recipe:
                    obj.rotation_quaternion[i] = recipe["static_quaternion"][i]
            if "rotation_mode" in recipe:
                obj.rotation_mode = recipe["rotation_mode"]  # converts the values: the unkeyed ones go back below
            for path, key in (("rotation_euler", "static_euler"), ("rotation_axis_angle", "static_axis_angle")):
                values = getattr(obj, path)
                for i in range(len(values)):
                    if compat.find_fcurve(obj, path, i) is None and key in recipe:
                        values[i] = recipe[key][i]
            del obj[RECIPE]
        base.report(self, context, f"restored the keys from before the rigid-body bake of {len(objs)} objects")
        return {"FINISHED"}


def _restore_joint(obj: bpy.types.Object, recipe: dict) -> None:
    """Put back the joint Empty's channels a jointed bake keyed (and its rotation mode and unkeyed values)."""
    empty = bpy.data.objects.get(recipe["joint"])
    if empty is not None:
        keys.restore_channels(empty, joint_bake.channels(recipe["kind"], int(recipe["axis"])))
        empty.rotation_mode = recipe["rotation_mode"]
        for path, key in (("location", "static_location"), ("rotation_quaternion", "static_quaternion"),
                          ("rotation_euler", "static_euler")):
            values = getattr(empty, path)
            for i in range(len(values)):
                if compat.find_fcurve(empty, path, i) is None:
                    values[i] = recipe[key][i]
    del obj[RECIPE]


JOINT_ITEMS = [("HINGE", "Hinge", "Turns about one of the parent's axes (Limit Rotation locks the other two)"),
               ("BALL", "Ball", "Turns freely about the pivot (each Euler angle within the limits, if any)"),
               ("SLIDER", "Slider", "Slides along one of the parent's axes (Limit Location), no rotation")]


class KEYANIM_OT_add_joint(base.RigOperator):
    """Join an object to a parent by a hinge, ball or slider joint: a joint Empty that follows the parent, limited
    by native constraints, and the object held by it (key the Empty to move the joint)"""

    bl_idname = "keyanim.add_joint"
    bl_label = "Add Joint"

    object: StringProperty(name="Object", description="Object that hangs on the joint (empty: the active object)")
    target: StringProperty(name="Parent", description="Object the joint is fixed to (empty: the other selected "
                           "object)")
    kind: EnumProperty(name="Kind", items=JOINT_ITEMS, default="HINGE")
    axis: EnumProperty(name="Axis", items=[(a, a, f"The parent's local {a} axis") for a in joints.AXES], default="Z",
                       description="Hinge axis or slider direction, in the parent's axes")
    use_pivot: BoolProperty(name="Use Pivot", default=False, description="Put the joint at Pivot (off: at the "
                            "object's origin)")
    pivot: FloatVectorProperty(name="Pivot", size=3, subtype="TRANSLATION", description="World point of the joint")
    use_limits: BoolProperty(name="Limits", default=False, description="Bound the joint's angle or travel")
    angle_min: FloatProperty(name="Min Angle", default=-math.pi / 2, subtype="ANGLE")
    angle_max: FloatProperty(name="Max Angle", default=math.pi / 2, subtype="ANGLE")
    distance_min: FloatProperty(name="Min Travel", default=-1.0, subtype="DISTANCE")
    distance_max: FloatProperty(name="Max Travel", default=1.0, subtype="DISTANCE")

    def execute(self, context: bpy.types.Context) -> set[str]:
        child = base.object_or_active(context, self.object)
        if isinstance(child, str):
            return self._fail(child)
        if self.target:
            parent = bpy.data.objects.get(self.target)
            if parent is None:
                return self._fail(f"no parent object named {self.target!r}")
        else:
            others = [o for o in getattr(context, "selected_objects", []) if o != child]
            if len(others) != 1:
                return self._fail("give the Parent (or select exactly one other object)")
            parent = others[0]
        pivot = tuple(self.pivot) if self.use_pivot else tuple(child.matrix_world.translation)
        limits = None
        if self.use_limits:
            limits = (self.distance_min, self.distance_max) if self.kind == "SLIDER" else (self.angle_min,
                                                                                        self.angle_max)
        try:
            guard.finite_props(self)
            guard.editable_id(child)
            joints.check(child, parent, self.kind, self.axis, pivot, limits)
        except ValueError as exc:
            return self._fail(str(exc))
        empty = joints.add(child, parent, self.kind, self.axis, pivot, limits,
                           child.users_collection[0] if child.users_collection else context.scene.collection)
        what = {"HINGE": f"turns about {parent.name}'s {self.axis} axis", "BALL": "turns about the pivot",
                "SLIDER": f"slides along {parent.name}'s {self.axis} axis"}[self.kind]
        base.report(self, context, f"{child.name!r} hangs on {parent.name!r} by a {self.kind.lower()} joint at "
                                 f"({', '.join(f'{c:.3g}' for c in pivot)}): key {empty.name!r}, which {what}")
        return {"FINISHED"}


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
        depsgraph = context.evaluated_depsgraph_get()
        for obj in objs:
            v, tri, _ = bodies.world_mesh(obj, depsgraph)
            try:
                rigid.check_closed(tri, len(v))
            except ValueError as exc:
                base.report(self, context, f"{obj.name!r}: {exc}; the inside test assumes closed meshes, so for it "
                                         "only surface crossings count", "WARNING")
        return {"FINISHED"}


_CLASSES = (KEYANIM_OT_bake_rigid_body, KEYANIM_OT_restore_rigid_body, KEYANIM_OT_add_joint,
            KEYANIM_OT_check_collisions)
register, unregister = bpy.utils.register_classes_factory(_CLASSES)
