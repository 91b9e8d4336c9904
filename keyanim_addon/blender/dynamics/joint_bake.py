"""The rigid bake of objects that hang on KeyAnim joints (keyanim.add_joint): the joints read from the joint
Empties, the bodies integrated together by core.dynamics.joints (the parents that are not baked move as keyed,
kinematic), and the result keyed on each joint Empty's own channel (a hinge's angle, a ball's quaternion, a slider's
location), so that Blender's Child Of / Limit constraints carry the bodies and the joints hold by construction.
A hinge's Limit Rotation on its axis and a slider's Limit Location along its axis are read as the joint's limits
(one-sided constraints of the core), and the keys they get are clamped to them, so that Blender's limits, evaluated,
change nothing; a ball joint's Limit Rotation bounds its Euler angles (in the limit's Euler order, each bound a
one-sided row of the core) and such a ball is keyed on its Euler channels in that order, clamped the same way. With
a ground or mesh colliders the bodies' vertices collide with them inside the same integration
(core.dynamics.joint_contact: the contacts solved with the joints), with colliders by edges and faces too (the
bodies' faces passed), the colliders sampled as for free bodies (colliders.sample); the baked bodies that are not
each other's joint partners (a chain's links two apart) collide with each other's faces and edges there too."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import math

import bpy
import numpy as np

from ...core.dynamics import joints as core_joints
from ...core.dynamics.rigid_contact import Surfaces
from ...core.kinematics import dh as kin
from ...core.rotation import euler
from ...core.rotation.quaternion import hemisphere_fix, matrix_to_quat, quat_to_matrix
from .. import compat, keys
from .joints import AXES, PROP, REACH

SUBSTEPS = 16  # steps per frame: the small-angle period of a hinged rod then within 1e-5 of the closed form
CHANNELS = {"HINGE": "rotation_euler", "BALL": "rotation_quaternion", "SLIDER": "location"}


@dataclass
class Hang:
    """A baked body's joint: the Empty, its kind and axis, the parent object, the Empty's rest matrices and its
    limits."""
    empty: bpy.types.Object
    kind: str
    axis: int
    parent: bpy.types.Object
    empty_world: np.ndarray
    """The Empty's world matrix at the start frame (4, 4)."""
    limits: Optional[tuple[float, float]] = None
    """The core's limits (lower, upper) from the start pose: the hinge's angle (radians) or the slider's offset
    along its axis (world length); None: unlimited."""
    bounds: Optional[tuple[np.ndarray, np.ndarray]] = None
    """The limits on the keyed channel: lowest and highest values per keyed index (±inf where free)."""
    order: Optional[str] = None
    """A limited ball's Euler order (keyed on rotation_euler in it); None: a ball keyed on its quaternion."""
    frames: Optional[tuple[np.ndarray, np.ndarray]] = None
    """A limited ball's frames (world rotations at the start): the parent's and the Empty's, whose relative
    rotation is the one the Limit Rotation reads."""


def joint_of(obj: bpy.types.Object) -> Optional[Hang]:
    """The KeyAnim joint `obj` hangs on (its Child Of whose target is a joint Empty made for it) with its limits
    read at the current frame (the bake's start), or None; ValueError for limits the bake cannot take."""
    for con in obj.constraints:
        empty = getattr(con, "target", None) if con.type == "CHILD_OF" else None
        info = empty.get(PROP) if empty is not None else None
        if info is None or info.get("child") != obj.name:
            continue
        follow = next((c for c in empty.constraints if c.type == "CHILD_OF"), None)
        parent = follow.target if follow is not None else bpy.data.objects.get(info.get("parent", ""))
        if parent is None:
            raise ValueError(f"the joint {empty.name!r} of {obj.name!r} has lost its parent")
        hang = Hang(empty, str(info["kind"]), AXES.index(str(info["axis"])), parent,
                    np.array(empty.matrix_world, dtype=np.float64))
        read_limits(hang, obj, np.array(parent.matrix_world, dtype=np.float64))
        return hang
    return None


def _box(hang: Hang, kind: str, child: bpy.types.Object) -> tuple[np.ndarray, np.ndarray]:
    """The bounds (lowest, highest per channel index x, y, z; ±inf where unbounded) that the Empty's enabled
    Limit Rotation (kind 'ROTATION') or Limit Location ('LOCATION') constraints put on its own channels; ValueError
    for a bound that is not a number, a min above its max, or a limit of partial influence."""
    lo, hi = np.full(3, -math.inf), np.full(3, math.inf)
    for con in hang.empty.constraints:
        if con.type != f"LIMIT_{kind}" or con.mute or not getattr(con, "enabled", True):
            continue
        for k, a in enumerate("xyz"):
            sides = [("min", f"use_limit_{a}"), ("max", f"use_limit_{a}")] if kind == "ROTATION" else \
                [("min", f"use_min_{a}"), ("max", f"use_max_{a}")]
            used = [(side, float(getattr(con, f"{side}_{a}"))) for side, flag in sides if getattr(con, flag)]
            for side, value in used:
                if math.isnan(value):
                    raise ValueError(f"the {con.name!r} constraint of {child.name!r}'s joint {hang.empty.name!r} "
                                     f"has {side}_{a} = nan: set a number")
            if used and con.influence < 1.0:
                raise ValueError(f"the {con.name!r} constraint of {child.name!r}'s joint {hang.empty.name!r} has "
                                 f"influence {con.influence:g}: the bake models full limits only (set 1 or mute it)")
            values = dict(used)
            if "min" in values and "max" in values and values["min"] > values["max"]:
                raise ValueError(f"the {con.name!r} constraint of {child.name!r}'s joint {hang.empty.name!r} has "
                                 f"min_{a} {values['min']:g} above max_{a} {values['max']:g}")
            lo[k] = max(lo[k], values.get("min", -math.inf))
            hi[k] = min(hi[k], values.get("max", math.inf))
            if lo[k] > hi[k]:
                raise ValueError(f"the limits of {child.name!r}'s joint {hang.empty.name!r} on {a} leave no room "
                                 f"({lo[k]:g} above {hi[k]:g})")
    return lo, hi


def read_limits(hang: Hang, child: bpy.types.Object, parent_world: np.ndarray) -> None:
    """Set the hang's limits from its Empty's Limit constraints, relative to its pose now (the bake's start):
    a hinge's Limit Rotation on its axis, a slider's Limit Location along its axis; ValueError for a limited ball
    joint, bad bounds or a start beyond them."""
    a = hang.axis
    if hang.kind == "BALL":
        _ball_limits(hang, child, parent_world)
        return
    if hang.kind == "HINGE":
        lo, hi = _box(hang, "ROTATION", child)
        lo, hi = float(lo[a]), float(hi[a])
        if not (math.isfinite(lo) or math.isfinite(hi)):
            return
        start = float(channel_values(hang, np.eye(4)[None], np.eye(4), parent_world[None])[0, 0])
        if math.isfinite(lo) and math.isfinite(hi):  # Blender's Limit Rotation reads the angle modulo a turn
            turns = round(((lo + hi) / 2 - start) / (2 * math.pi))
            lo, hi = lo - 2 * math.pi * turns, hi - 2 * math.pi * turns
        rel = (lo - start, hi - start)
        bounds = (np.array([lo]), np.array([hi]))
    else:
        lo3, hi3 = _box(hang, "LOCATION", child)
        inv = np.linalg.inv(parent_world)
        basis = inv @ hang.empty_world
        n = hang.empty_world[:3, a] / np.linalg.norm(hang.empty_world[:3, a])
        c = inv[:3, :3] @ n  # the channel's change per unit of world offset along the axis
        slide = np.abs(c) > 1e-9 * np.abs(c).max()
        rel_lo, rel_hi = -math.inf, math.inf
        for k in np.flatnonzero(slide):
            ends = sorted(((lo3[k] - basis[k, 3]) / c[k], (hi3[k] - basis[k, 3]) / c[k]))
            rel_lo, rel_hi = max(rel_lo, ends[0]), min(rel_hi, ends[1])
        if not (math.isfinite(rel_lo) or math.isfinite(rel_hi)):
            return
        rel = (rel_lo, rel_hi)
        bounds = (np.where(slide, lo3, -math.inf), np.where(slide, hi3, math.inf))
    unit = "rad" if hang.kind == "HINGE" else "m"
    if rel[0] > 1e-5 or rel[1] < -1e-5:
        raise ValueError(f"the {hang.kind.lower()} joint of {child.name!r} starts beyond its limits ({rel[0]:g} to "
                         f"{rel[1]:g} {unit} from its pose at the start frame)")
    hang.limits = (min(rel[0], 0.0), max(rel[1], 0.0))
    hang.bounds = bounds




def _limit_order(hang: Hang, child: bpy.types.Object) -> str:
    """The Euler order the ball Empty's enabled Limit Rotation constraints read its rotation in (their own, or with
    Auto the Empty's Euler rotation mode, XYZ for a quaternion or axis-angle one); ValueError if they differ."""
    mode = hang.empty.rotation_mode
    orders = {con.euler_order if con.euler_order != "AUTO" else (mode if len(mode) == 3 else "XYZ")
              for con in hang.empty.constraints if con.type == "LIMIT_ROTATION" and not con.mute
              and getattr(con, "enabled", True) and (con.use_limit_x or con.use_limit_y or con.use_limit_z)}
    if len(orders) > 1:
        raise ValueError(f"the Limit Rotation constraints of {child.name!r}'s ball joint {hang.empty.name!r} read "
                         f"the rotation in different Euler orders {sorted(orders)}: use one order")
    return orders.pop() if orders else "XYZ"


def _ball_limits(hang: Hang, child: bpy.types.Object, parent_world: np.ndarray) -> None:
    """A ball joint's Limit Rotation as bounds on its Euler angles (in the limit's order) of the Empty's rotation
    in the parent's frame; ValueError for limits without a one-sided model (the middle angle near gimbal lock,
    a box Blender reads through the other Euler triple, a legacy limit past ±180°) or a start beyond them."""
    lo, hi = _box(hang, "ROTATION", child)
    if not (np.isfinite(lo).any() or np.isfinite(hi).any()):
        return
    order = _limit_order(hang, child)
    who = f"the ball joint of {child.name!r} ({hang.empty.name!r})"
    try:
        core_joints.check_ball_limits(lo, hi, order, 0.0)
    except ValueError as err:
        raise ValueError(f"{who}: {err}") from None
    reach = core_joints.euler_reach(lo, hi)
    if reach > REACH:
        raise ValueError(f"{who}: its Limit Rotation allows |x| + |y| + |z| up to {math.degrees(reach):.0f}°, over "
                         f"{math.degrees(REACH):.0f}°, where Blender reads a rotation as the other Euler triple and "
                         "clamps it elsewhere: limit all three angles, narrower")
    legacy = any(getattr(c, "use_legacy_behavior", False) for c in hang.empty.constraints
                 if c.type == "LIMIT_ROTATION" and not c.mute)
    if legacy and max(np.abs(np.r_[lo, hi])[np.isfinite(np.r_[lo, hi])]) > math.pi:
        raise ValueError(f"{who}: a Legacy Behavior Limit Rotation with a bound past ±180° clamps the angle as read "
                         "in -180°..180°: untick Legacy Behavior or bring the bounds within ±180°")
    rot = _euler_rotation(hang, hang.empty_world[None], parent_world[None])[0]
    start = euler.matrix_to_euler(rot, order)
    for n in range(3):
        mid = 0.5 * (lo[n] + hi[n]) if math.isfinite(lo[n]) else 0.0
        value = mid + math.remainder(start[n] - mid, 2 * math.pi)
        if not lo[n] - 1e-5 <= value <= hi[n] + 1e-5:
            raise ValueError(f"{who} starts beyond its limits ({'xyz'[n]} = {math.degrees(value):.2f}°, limits "
                             f"{math.degrees(lo[n]):.2f}° to {math.degrees(hi[n]):.2f}°, {order})")
    u, _, vt = np.linalg.svd(rot)
    p_rot = _unit_frame(parent_world)[1]
    pu, _, pvt = np.linalg.svd(p_rot)
    hang.order, hang.limits, hang.bounds = order, (lo, hi), (lo, hi)
    hang.frames = (pu @ pvt, pu @ pvt @ u @ vt)  # the nearest rotations to Blender's float32 matrices


def _euler_rotation(hang: Hang, empty_world: np.ndarray, parent_world: np.ndarray) -> np.ndarray:
    """The Empty's rotation in its parent's frame (F, 3, 3), as its channels give it: (parent⁻¹·Empty) without the
    Empty's scale."""
    basis = np.linalg.inv(parent_world) @ empty_world
    return basis[:, :3, :3] / np.array(hang.empty.scale, dtype=np.float64)


def check(objs: list, hangs: list, depends_on: Callable) -> None:
    """ValueError unless every body hangs on a joint whose parent is a baked body or moves independently of the
    baked ones."""
    loose = [o.name for o, h in zip(objs, hangs) if h is None]
    if loose:
        raise ValueError(f"{loose} hang on no KeyAnim joint while others do: bake the free bodies separately")
    for obj, hang in zip(objs, hangs):
        if hang.parent not in objs:
            for other in objs:
                if depends_on(hang.parent, other):
                    raise ValueError(f"{hang.parent.name!r} (the parent of {obj.name!r}, not baked) follows the baked "
                                     f"{other.name!r}: bake it too")
        if hang.empty.parent is not None or hang.empty.animation_data and hang.empty.animation_data.drivers:
            raise ValueError(f"the joint Empty {hang.empty.name!r} is parented or driven: it must be KeyAnim's own")


def _unit_frame(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origin and rotation (columns scaled to unit) of world matrices (..., 4, 4)."""
    r = m[..., :3, :3] / np.linalg.norm(m[..., :3, :3], axis=-2, keepdims=True)
    return m[..., :3, 3], r


def sample_parents(parents: list, frame_start: int, frame_end: int, sub: int, scene: bpy.types.Scene,
                   step: Callable[[int], None]) -> np.ndarray:
    """World matrices (S+1, K, 4, 4) of the kinematic parents at every step: read at the frames, and at the
    sub-frames too if any of them moves."""
    frames = frame_end - frame_start
    current = scene.frame_current, scene.frame_subframe
    try:
        at_frames = []
        for n, f in enumerate(range(frame_start, frame_end + 1)):
            scene.frame_set(f)
            at_frames.append([np.array(p.matrix_world, dtype=np.float64) for p in parents])
            step(n + 1)
        at_frames = np.array(at_frames).reshape(frames + 1, len(parents), 4, 4)
        if np.abs(at_frames - at_frames[:1]).max(initial=0.0) == 0.0:
            return np.repeat(at_frames[:1], frames * sub + 1, axis=0)
        out = np.empty((frames * sub + 1, len(parents), 4, 4))
        for s in range(frames * sub + 1):
            f, k = divmod(s, sub)
            scene.frame_set(frame_start + f, subframe=k / sub)
            out[s] = [np.array(p.matrix_world, dtype=np.float64) for p in parents]
        return out
    finally:
        scene.frame_set(current[0], subframe=current[1])


@dataclass
class Sampled:
    """What a jointed run reads from Blender (main thread, before the numpy-only integration): the kinematic
    parents (objects not baked), their world matrices per step (S+1, K, 4, 4) or None, and each body's
    restitution and friction (Object.keyanim_body)."""
    kin_parents: list
    kin_world: Optional[np.ndarray]
    restitution: list
    friction: list


def sample(found: list, hangs: list, frame_start: int, frame_end: int, scene: bpy.types.Scene,
           step: Callable[[int], None]) -> Sampled:
    """Read from Blender what `simulate` needs: the unbaked parents' frames (`step` counts frame_end - frame_start
    + 1 of them) and the bodies' contact settings; a bake calls it in the main thread."""
    objs = [b.obj for b in found]
    kin_parents = []
    for h in hangs:
        if h.parent not in objs and h.parent not in kin_parents:
            kin_parents.append(h.parent)
    kin_world = sample_parents(kin_parents, frame_start, frame_end, SUBSTEPS, scene, step) if kin_parents else None
    settings = [b.obj.keyanim_body for b in found]
    return Sampled(kin_parents, kin_world, [s.restitution for s in settings], [s.friction for s in settings])


def simulate(found: list, hangs: list, sampled: Sampled, mass: np.ndarray, moments: np.ndarray,
             velocity: np.ndarray, omega: np.ndarray, gravity: np.ndarray, rate: float, frame_start: int,
             frame_end: int, step: Callable[[int], None],
             restitution: float = 0.0, ground: Optional[float] = None,
             triangles: Optional[np.ndarray] = None) -> tuple[core_joints.JointRun, np.ndarray, list]:
    """The jointed run of the bodies `found` (bodies.Body) at SUBSTEPS per frame, numpy only (what it reads from
    Blender is `sampled`): the joints' limits giving back `restitution` of the arrival rate, the bodies' vertices
    colliding with the `ground` height and the colliders' `triangles` ((T, 3, 3) static or per step; their edges and
    faces too: a body's edge across a collider's ridge, a collider's spike under a body's face), and with the faces
    and edges of the baked bodies that are not their joint's partners, with each body's restitution and friction; the
    run, the kinematic parents' world matrices per step (S+1, K, 4, 4) and those parents."""
    objs = [b.obj for b in found]
    kin_parents, kin_world = sampled.kin_parents, sampled.kin_world
    frames = frame_end - frame_start
    steps = frames * SUBSTEPS
    quats0 = matrix_to_quat(np.array([b.axes for b in found]))
    poses = [(b.centre, b.axes) for b in found]
    joint_list = []
    for k, (body, h) in enumerate(zip(found, hangs)):
        if h.parent in objs:
            parent, parent_pose = objs.index(h.parent), poses[objs.index(h.parent)]
        else:
            j = kin_parents.index(h.parent)
            parent, parent_pose = -1 - j, _unit_frame(kin_world[0, j])
        pivot, rot = _unit_frame(h.empty_world)
        ball = dict(order=h.order, frames=h.frames) if h.order is not None else {}
        joint_list.append(core_joints.make_joint(h.kind, parent, k, pivot, rot[:, h.axis], parent_pose, poses[k],
                                                 h.limits, restitution, **ball))
    kinematic = None
    if kin_world is not None:
        kinematic = core_joints.Kinematic(*_unit_frame(kin_world))
    contact = {}
    jointed = {frozenset((objs.index(h.parent), k)) for k, h in enumerate(hangs) if h.parent in objs}
    linked = len(found) * (len(found) - 1) // 2 > len(jointed)  # some baked bodies are not each other's partners
    if ground is not None or triangles is not None or linked:
        contact = dict(hull=[b.hull for b in found], surfaces=Surfaces(ground, triangles),
                       restitution=sampled.restitution, friction=sampled.friction,
                       faces=[b.hull[b.faces] for b in found] if linked or triangles is not None else None)
    run = core_joints.simulate(mass, moments, [b.centre for b in found], np.tile(velocity, (len(found), 1)), quats0,
                               np.tile(omega, (len(found), 1)), joint_list, 1.0 / (rate * SUBSTEPS), steps, gravity,
                               kinematic, step=lambda i: step(frames + 1 + i), **contact)
    return run, kin_world, kin_parents


def world_matrices(body, centres: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """World matrices (F, 4, 4) of a body's object (its start scale kept) for principal-frame poses."""
    loc, q = body.object_pose(centres, quats)
    scale = np.linalg.norm(np.array(body.obj.matrix_world, dtype=np.float64)[:3, :3], axis=0)
    out = np.zeros((len(loc), 4, 4))
    out[:, :3, :3] = quat_to_matrix(q) * scale
    out[:, :3, 3], out[:, 3, 3] = loc, 1.0
    return out


def channel_values(hang: Hang, child_world: np.ndarray, child_world0: np.ndarray,
                   parent_world: np.ndarray) -> np.ndarray:
    """The joint Empty's keyed values (F, n) that put the child at `child_world` (F, 4, 4) under a parent at
    `parent_world` (F, 4, 4): the hinge's Euler angle about its axis, the ball's quaternion, the slider's location."""
    empty_world = child_world @ np.linalg.inv(child_world0) @ hang.empty_world
    basis = np.linalg.inv(parent_world) @ empty_world
    rot = _euler_rotation(hang, empty_world, parent_world)
    if hang.kind == "SLIDER":
        return basis[:, :3, 3]
    if hang.kind == "BALL" and hang.order is not None:  # continuous, each limited angle read next to its range
        angles = np.unwrap(euler.matrix_to_euler(rot, hang.order), axis=0)
        lo, hi = hang.bounds
        mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), angles[0])
        return angles + 2 * np.pi * np.round((mid - angles[0]) / (2 * np.pi))
    if hang.kind == "BALL":
        return hemisphere_fix(matrix_to_quat(rot))
    a = hang.axis
    j, k = (a + 1) % 3, (a + 2) % 3
    angle = np.unwrap(np.arctan2(rot[:, k, j], rot[:, j, j]))
    rest = float(hang.empty.rotation_euler[a]) if not hang.empty.animation_data else float(angle[0])
    return (angle + 2 * np.pi * np.round((rest - angle[0]) / (2 * np.pi)))[:, None]


def write(hang: Hang, frames: np.ndarray, values: np.ndarray, tolerance: float) -> int:
    """Key the Empty's channel (originals backed up once) with as few Hermite keys as keep `tolerance`, every key
    and handle clamped to the joint's limits (a Bezier segment stays within its control points, so the curve never
    passes them and Blender's Limit constraints change nothing); the key count."""
    empty = hang.empty
    path = CHANNELS[hang.kind] if hang.order is None else "rotation_euler"
    if hang.kind == "BALL":
        empty.rotation_mode = "QUATERNION" if hang.order is None else hang.order
    indices = [hang.axis] if hang.kind == "HINGE" else list(range(values.shape[1]))
    tk, vk, sk = kin.joint_keys(frames, values, tolerance, min_gap=0.02)
    action = compat.ensure_action(empty)
    for col, i in enumerate(indices):
        fcurve = compat.ensure_fcurve(empty, path, i, group="Object Transforms")
        keys.backup_keys(fcurve, action, keys.fcurve_key(empty, fcurve))
        old = keys.read_keys(fcurve)
        new = keys.hermite_keys(tk, vk[:, col], sk[:, col])
        if hang.bounds is not None:
            lo, hi = float(hang.bounds[0][col]), float(hang.bounds[1][col])
            for points in (new.co, new.handle_left, new.handle_right):
                np.clip(points[:, 1], lo, hi, out=points[:, 1])
        keys.write_keys(fcurve, keys.splice_keys(old, new, float(tk[0]), float(tk[-1])) if len(old) else new)
    return len(tk)


def past_limits(hang: Hang, values: np.ndarray) -> float:
    """How far the channel values (F, n) pass the joint's limits (0 within them)."""
    if hang.bounds is None:
        return 0.0
    lo, hi = hang.bounds
    return float(max(0.0, (values - hi).max(), (lo - values).max()))


def channels(kind: str, axis: int) -> list[tuple[str, int]]:
    """The (data path, index) pairs a bake keys on a joint Empty of this kind (a ball: its quaternion, or its Euler
    angles when it has limits)."""
    if kind == "HINGE":
        return [("rotation_euler", axis)]
    if kind == "BALL":
        return [("rotation_quaternion", i) for i in range(4)] + [("rotation_euler", i) for i in range(3)]
    return [(CHANNELS[kind], i) for i in range(3)]
