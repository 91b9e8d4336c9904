"""The rigid bake of jointed objects (keyanim.bake_rigid_body on bodies that hang on keyanim.add_joint joints,
issue 17), evaluated through Blender at every frame: a hinged double pendulum of box meshes keeps both pivots and
hinge axes and follows an independent core run (inertia from the closed-form box, joints from the pivots) within
the key tolerance; a hinged rod under a keyed pivot moving at constant speed swings as under a still pivot
(Galilean); a ball chain keeps its pivots; a slider follows the closed-form slide down its rail; restore puts the
joints back; a hinge with limits stops on its Limit Rotation (the core's trajectory, the keys within the limits at
every step, Blender's limit evaluated changes nothing), with restitution it rebounds; a slider falls onto its Limit
Location and stays; a ball joint limited to ±90° (gimbal lock) and bad limits (min above max, nan) are refused with
nothing changed (limited ball joints: test_joints_ball_limits; jointed bodies that collide: test_joints_contacts)."""

from __future__ import annotations

import math

import bpy
import numpy as np
import pytest
from mathutils import Matrix

from .conftest import module
from .test_bodies import box as bodies_box

SIZE = (0.1, 0.1, 1.0)
DENSITY = 500.0


def box(name: str, size=SIZE, offset=(0.0, 0.0, 0.0)) -> bpy.types.Object:
    """test_bodies.box with this file's rod size by default."""
    return bodies_box(name, size, offset)


def roty(a: float) -> np.ndarray:
    return np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0], [-math.sin(a), 0.0, math.cos(a)]])


def worlds(objs, frames) -> np.ndarray:
    """World matrices (F, len(objs), 4, 4) as Blender evaluates the scene at the frames."""
    out = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        out.append([np.array(o.matrix_world) for o in objs])
    return np.array(out)


def hanging_rods(angles, top=(0.0, 0.0, 0.0), size=SIZE):
    """Rods (box meshes of edge lengths `size`, 1 long, origin at the centre) hanging end to end from `top`, tilted
    by `angles` about y; their pivots (world, at rest)."""
    rods, pivots, p = [], [], np.asarray(top, float)
    for k, a in enumerate(angles):
        r = roty(a)
        rod = box(f"Rod{k}", size)
        rod.matrix_world = Matrix(np.block([[r, (p + r @ [0, 0, -0.5])[:, None]], [np.zeros((1, 3)), 1.0]]).tolist())
        rods.append(rod)
        pivots.append(p.copy())
        p = p + r @ [0, 0, -1.0]
    bpy.context.view_layer.update()
    return rods, pivots


def core_double_pendulum(angles, frames: int, sub: int, fps: float, top=(0.0, 0.0, 0.0), velocity=(0, 0, 0)):
    """The same chain by core.dynamics.joints, from the closed-form box inertia: centres (F, B, 3), rotations."""
    joints = module("keyanim_addon.core.dynamics.joints")
    rigid = module("keyanim_addon.core.dynamics.rigid")
    quat = module("keyanim_addon.core.rotation.quaternion")
    m = DENSITY * SIZE[0] * SIZE[1] * SIZE[2]
    moments = np.diag(rigid.box_inertia(m, SIZE))
    steps, h = frames * sub, 1.0 / (fps * sub)
    t = h * np.arange(steps + 1)
    kin = joints.Kinematic(np.asarray(top, float) + np.outer(t, velocity)[:, None],
                           np.tile(np.eye(3), (steps + 1, 1, 1, 1)))
    centres, rots, poses, p = [], [], [(np.asarray(top, float), np.eye(3))], np.asarray(top, float)
    js = []
    for k, a in enumerate(angles):
        r = roty(a)
        c = p + r @ [0, 0, -0.5]
        centres.append(c)
        rots.append(r)
        js.append(joints.make_joint("HINGE", k - 1 if k else -1, k, p, (0, 1, 0), poses[-1], (c, r)))
        poses.append((c, r))
        p = p + r @ [0, 0, -1.0]
    n = len(angles)
    run = joints.simulate(np.full(n, m), np.tile(moments, (n, 1)), centres, np.tile(velocity, (n, 1)),
                          quat.matrix_to_quat(np.array(rots)), np.zeros((n, 3)), js, h, steps, kinematic=kin)
    return run.trajectory.centres[::sub], quat.quat_to_matrix(run.trajectory.quats[::sub])


def test_a_baked_hinged_double_pendulum_keeps_its_joints_and_follows_the_core(keyanim, clean_scene):
    bake = module("keyanim_addon.blender.dynamics.joint_bake")
    base = box("Base", (0.3, 0.3, 0.1), offset=(0.0, 0.0, 0.05))
    angles = [0.6, 1.1]
    rods, pivots = hanging_rods(angles)
    j0 = keyanim.add_joint(rods[0], base, "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[0]))
    j1 = keyanim.add_joint(rods[1], rods[0], "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[1]))
    rest = worlds(rods, [1])[0]
    keyanim.bake_rigid_body(rods, frame_start=1, frame_end=49, density=DENSITY, tolerance=1e-5)
    assert j0.animation_data.action and j1.animation_data.action  # keyed on the joint Empties
    assert not (rods[0].animation_data and rods[0].animation_data.action)
    frames = np.arange(1, 50)
    w = worlds(rods, frames)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    centres, rots = core_double_pendulum(angles, 48, bake.SUBSTEPS, fps)
    # the joints as Blender carries them: each pivot fixed in both bodies, the hinge axes along y
    local = [np.linalg.inv(rest[k]) @ np.r_[pivots[k], 1.0] for k in range(2)]
    bottom0 = np.linalg.inv(rest[0]) @ np.r_[pivots[1], 1.0]
    top_err = np.abs(np.einsum("fij,j->fi", w[:, 0], local[0])[:, :3] - pivots[0]).max()
    mid_err = np.abs(np.einsum("fij,j->fi", w[:, 1], local[1]) - np.einsum("fij,j->fi", w[:, 0], bottom0)).max()
    axis_err = max(np.abs(w[:, k, :3, 1] / np.linalg.norm(w[:, k, :3, 1], axis=1)[:, None] - [0, 1, 0]).max()
                   for k in range(2))
    core_err = np.abs(w[:, :, :3, 3] - centres).max()
    rot_err = np.abs(w[:, :, :3, :3] - rots).max()
    swing = np.ptp(np.arctan2(w[:, 1, 0, 3] - w[:, 0, 0, 3], w[:, 0, 2, 3] - w[:, 1, 2, 3]))
    print(f"jointed bake: pivots within {top_err:.1e} and {mid_err:.1e}, hinge axes {axis_err:.1e}; against the core "
          f"{core_err:.1e} (centres), {rot_err:.1e} (rotations); lower rod swung {swing:.2f} rad")
    assert max(top_err, mid_err) < 2e-6 and axis_err < 1e-6  # float32 matrices; measured 1.4e-7, 0
    assert core_err < 1e-5 and rot_err < 1e-5  # measured 2.8e-7, 2.4e-7 (key tolerance 1e-5 rad, float32)
    assert not any(o.animation_data and o.animation_data.drivers for o in bpy.data.objects)  # plays without KeyAnim
    assert swing > 1.0


def test_a_hinged_rod_under_a_pivot_keyed_at_constant_speed_swings_as_under_a_still_one(keyanim, clean_scene):
    bake = module("keyanim_addon.blender.dynamics.joint_bake")
    speed = np.array([1.5, 0.0, 0.5])
    base = box("Cart", (0.3, 0.3, 0.1), offset=(0.0, 0.0, 0.05))
    for f, at in ((1, np.zeros(3)), (49, speed * 2.0)):
        base.location = tuple(at)
        base.keyframe_insert("location", frame=f)
    _linear(base)
    bpy.context.scene.frame_set(1)
    rods, pivots = hanging_rods([0.5])
    keyanim.add_joint(rods[0], base, "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[0]))
    rest = worlds(rods, [1])[0]
    keyanim.bake_rigid_body(rods, frame_start=1, frame_end=49, density=DENSITY, velocity=tuple(speed),
                            tolerance=1e-5)
    frames = np.arange(1, 50)
    w = worlds(rods + [base], frames)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    still, _ = core_double_pendulum([0.5], 48, bake.SUBSTEPS, fps)
    moving = w[:, 0, :3, 3] - w[:, 1, :3, 3]  # relative to the cart (which starts at the origin)
    pivot = np.einsum("fij,j->fi", w[:, 0], np.linalg.inv(rest[0]) @ np.r_[pivots[0], 1.0])[:, :3] - w[:, 1, :3, 3]
    err = np.abs(moving - still[:, 0]).max()
    print(f"moving pivot: relative motion off the still pivot's by {err:.1e}, pivot on the cart within "
          f"{np.abs(pivot).max():.1e}, cart travelled {np.linalg.norm(w[-1, 1, :3, 3]):.2f}")
    assert np.abs(pivot).max() < 2e-6  # measured 1.8e-7
    assert err < 1e-5  # measured 1.8e-7


def _linear(obj: bpy.types.Object) -> None:
    """Make every key of obj linear (Blender 4.4+ keeps F-curves in channel bags)."""
    compat = module("keyanim_addon.blender.compat")
    for fc in compat.fcurves(obj):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"


def test_a_baked_ball_chain_keeps_its_pivots(keyanim, clean_scene):
    base = box("Hook", (0.2, 0.2, 0.2), offset=(0.0, 0.0, 0.1))
    rods, pivots = hanging_rods([0.7, -0.3])
    keyanim.add_joint(rods[0], base, "BALL", use_pivot=True, pivot=tuple(pivots[0]))
    keyanim.add_joint(rods[1], rods[0], "BALL", use_pivot=True, pivot=tuple(pivots[1]))
    rest = worlds(rods, [1])[0]
    keyanim.bake_rigid_body(rods, frame_start=1, frame_end=37, density=DENSITY, velocity=(0.0, 1.2, 0.0),
                            angular_velocity=(0.0, 0.0, 2.0), tolerance=1e-5)
    w = worlds(rods, np.arange(1, 38))
    top = np.einsum("fij,j->fi", w[:, 0], np.linalg.inv(rest[0]) @ np.r_[pivots[0], 1.0])[:, :3] - pivots[0]
    mid = (np.einsum("fij,j->fi", w[:, 1], np.linalg.inv(rest[1]) @ np.r_[pivots[1], 1.0])
           - np.einsum("fij,j->fi", w[:, 0], np.linalg.inv(rest[0]) @ np.r_[pivots[1], 1.0]))[:, :3]
    sideways = np.ptp(w[:, 1, 1, 3])
    print(f"ball chain: pivots within {np.abs(top).max():.1e} and {np.abs(mid).max():.1e}, swung {sideways:.2f} "
          "sideways")
    assert max(np.abs(top).max(), np.abs(mid).max()) < 2e-6  # measured 1.4e-7
    assert sideways > 0.3  # it moved out of its plane: a real ball joint


def test_a_baked_slider_follows_the_closed_form_slide(keyanim, clean_scene):
    slope = math.radians(30)
    rail = box("Rail", (3.0, 0.1, 0.1))
    rail.rotation_euler.y = slope  # the rail's x axis points down the slope
    cart = box("Cart", (0.3, 0.2, 0.2))
    cart.location = (0.0, 0.0, 0.2)
    bpy.context.view_layer.update()
    keyanim.add_joint(cart, rail, "SLIDER", axis="X")
    keyanim.bake_rigid_body(cart, frame_start=1, frame_end=25, density=DENSITY, tolerance=1e-6)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    frames = np.arange(1, 26)
    w = worlds([cart], frames)[:, 0]
    t = (frames - 1) / fps
    down = np.array([math.cos(slope), 0.0, -math.sin(slope)])
    closed = np.array([0.0, 0.0, 0.2]) + np.outer(0.5 * 9.81 * math.sin(slope) * t * t, down)
    err = np.abs(w[:, :3, 3] - closed).max()
    turn = np.abs(w[:, :3, :3] - w[0, :3, :3]).max()
    print(f"slider: off the closed form by {err:.1e} over {np.linalg.norm(closed[-1] - closed[0]):.2f}, turned "
          f"{turn:.1e}")
    assert err < 1e-5 and turn < 1e-6  # measured 1.5e-7, 0


def test_restore_puts_the_joints_back_and_bad_jointed_bakes_change_nothing(keyanim, clean_scene):
    base = box("Base", (0.3, 0.3, 0.1))
    rods, pivots = hanging_rods([0.4])
    j = keyanim.add_joint(rods[0], base, "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[0]))
    rest = worlds(rods, [1])[0, 0]
    keyanim.bake_rigid_body(rods, frame_start=1, frame_end=13, density=DENSITY)
    bpy.context.scene.frame_set(13)
    assert np.abs(np.array(rods[0].matrix_world) - rest).max() > 1e-2
    keyanim.restore_rigid_body(rods)
    bpy.context.scene.frame_set(13)
    assert np.abs(np.array(rods[0].matrix_world) - rest).max() < 1e-6
    compat = module("keyanim_addon.blender.compat")
    assert not len(list(compat.fcurves(j)))
    # a ball joint limited to ±90° (add_joint's default limits) reaches gimbal lock: add_joint refuses it with the
    # bake's reason, nothing made; limits widened so afterwards (on the Empty's Limit Rotation) the bake refuses,
    # nothing keyed (limited ball joints: test_joints_ball_limits; colliding jointed bakes: test_joints_contacts)
    other, pv = hanging_rods([0.2])
    guard = module("keyanim_addon.blender.guard")
    before = guard.fingerprint()
    with pytest.raises(RuntimeError, match=r"middle Euler angle \(Y of XYZ\) within ±85°"):
        keyanim.add_joint(other[0], base, "BALL", use_pivot=True, pivot=tuple(pv[0]), use_limits=True)
    assert guard.fingerprint() == before
    ball = keyanim.add_joint(other[0], base, "BALL", use_pivot=True, pivot=tuple(pv[0]), use_limits=True,
                             angle_min=-0.5, angle_max=0.5)
    limit = next(c for c in ball.constraints if c.type == "LIMIT_ROTATION")
    limit.min_y, limit.max_y = -1.57, 1.57
    with pytest.raises(RuntimeError, match=r"ball joint of 'Rod0.001'.*middle Euler angle \(Y of XYZ\) within ±85°"):
        keyanim.bake_rigid_body(other, frame_start=1, frame_end=13, density=DENSITY)
    assert not any(len(list(compat.fcurves(o))) for o in bpy.data.objects)


def hinge_angle(w: np.ndarray, base_world: np.ndarray) -> np.ndarray:
    """The hinge angle about y of world matrices (F, 4, 4) relative to the base (4, 4): atan2 of the rotation."""
    r = np.einsum("ij,fjk->fik", np.linalg.inv(base_world[:3, :3]), w[:, :3, :3])
    r = r / np.linalg.norm(r, axis=1, keepdims=True)
    return np.unwrap(np.arctan2(r[:, 0, 2], r[:, 2, 2]))


def core_rod(kind: str, r: np.ndarray, axis, limits, restitution: float, spin, frames: int, fps: float, **ball):
    """A rod of the test's box hanging from the origin (its top end) in the rotation r, jointed there to a fixed
    base by a `kind` joint about `axis` with `limits`, started spinning at `spin`, by core.dynamics.joints: the
    rod's rotation matrices per step and the run."""
    joints = module("keyanim_addon.core.dynamics.joints")
    rigid = module("keyanim_addon.core.dynamics.rigid")
    quat = module("keyanim_addon.core.rotation.quaternion")
    bake = module("keyanim_addon.blender.dynamics.joint_bake")
    m = DENSITY * SIZE[0] * SIZE[1] * SIZE[2]
    steps, h = frames * bake.SUBSTEPS, 1.0 / (fps * bake.SUBSTEPS)
    c = r @ [0.0, 0.0, -0.5]
    kin = joints.Kinematic(np.zeros((steps + 1, 1, 3)), np.tile(np.eye(3), (steps + 1, 1, 1, 1)))
    joint = joints.make_joint(kind, -1, 0, (0, 0, 0), axis, (np.zeros(3), np.eye(3)), (c, r), limits, restitution,
                              **ball)
    run = joints.simulate([m], [np.diag(rigid.box_inertia(m, SIZE))], [c], [[0, 0, 0]], quat.matrix_to_quat(r[None]),
                          [spin], [joint], h, steps, kinematic=kin)
    return quat.quat_to_matrix(run.trajectory.quats[:, 0]), run


def core_limited_rod(a0: float, limits, restitution: float, frames: int, fps: float):
    """A rod of the test's box hinged at its top end (the origin) about y, tilted a0, by core.dynamics.joints with
    the hinge's limits (from the rest): its hinge angle per step (relative to the rest) and the run."""
    rr, run = core_rod("HINGE", roty(a0), (0, 1, 0), limits, restitution, [0, 0, 0], frames, fps)
    return np.unwrap(np.arctan2(rr[:, 0, 2], rr[:, 2, 2])) - a0, run


@pytest.mark.parametrize("restitution", [0.0, 0.5])
def test_a_limited_hinge_stops_on_its_limit_and_blenders_limit_changes_nothing(keyanim, clean_scene, restitution):
    compat = module("keyanim_addon.blender.compat")
    bake = module("keyanim_addon.blender.dynamics.joint_bake")
    base = box("Base", (0.3, 0.3, 0.1), offset=(0.0, 0.0, 0.05))
    top = math.pi / 3
    rods, pivots = hanging_rods([-math.pi / 2])  # horizontal: it falls onto its upper limit, 60° below
    j = keyanim.add_joint(rods[0], base, "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[0]),
                          use_limits=True, angle_min=-0.1, angle_max=top)
    limit = next(c for c in j.constraints if c.type == "LIMIT_ROTATION")
    lo, hi = limit.min_y, limit.max_y
    frames = 36
    keyanim.bake_rigid_body(rods, frame_start=1, frame_end=frames + 1, density=DENSITY, tolerance=1e-5,
                            limit_restitution=restitution)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    core, run = core_limited_rod(-math.pi / 2, (-0.1, top), restitution, frames, fps)
    sub = bake.SUBSTEPS
    steps = 1.0 + np.arange(frames * sub + 1) / sub
    fcurve = compat.find_fcurve(j, "rotation_euler", 1)
    keyed = np.array([fcurve.evaluate(f) for f in steps])
    evaluated = []
    for f in steps:
        bpy.context.scene.frame_set(int(f), subframe=float(f - int(f)))
        evaluated.append(np.array(j.matrix_world))
    evaluated = hinge_angle(np.array(evaluated), np.array(base.matrix_world))
    dense = np.array([fcurve.evaluate(f) for f in np.linspace(1.0, frames + 1.0, 20 * frames * sub + 1)])
    core_err = np.abs(keyed - core)
    hit = run.events[0][0] * fps + 1.0
    far = np.abs(steps - hit) > 1.0
    print(f"limited hinge (restitution {restitution}): {len(run.events)} hits, the first at frame {hit:.3f}; keys "
          f"{len(fcurve.keyframe_points)}, within [{lo:.4f}, {hi:.4f}]: densest {dense.max() - hi:+.1e} past the "
          f"top; off the core by {core_err.max():.1e} (within a frame of the hit) and {core_err[far].max():.1e} "
          f"(elsewhere); Blender's Limit Rotation moves the evaluated angle by {np.abs(evaluated - keyed).max():.1e}")
    assert dense.max() <= hi + 1e-6 and dense.min() >= lo - 1e-6  # float32 keys: measured 0
    assert np.abs(evaluated - keyed).max() < 2e-6  # measured 6e-8, 1.2e-7: the limit changes nothing (float32)
    assert core_err[far].max() < 2e-5  # measured 7.6e-6, 1.0e-5 (key tolerance 1e-5 rad)
    assert core_err.max() < 1e-4  # measured the same near the stops: keyed from every step, the kink within one
    if restitution == 0.0:
        after = steps > hit + 1.0
        assert len(run.events) == 1 and np.abs(keyed[after] - hi).max() < 1e-6  # it stays on the limit
    else:
        assert len(run.events) > 2 and keyed[steps > hit + 1.0].min() < hi - 0.2  # it rebounded


def test_a_limited_slider_falls_onto_its_limit_and_stays(keyanim, clean_scene):
    compat = module("keyanim_addon.blender.compat")
    rail = box("Rail", (0.1, 0.1, 3.0))
    cart = box("Cart", (0.3, 0.2, 0.2))
    cart.location = (0.0, 0.0, 0.5)
    bpy.context.view_layer.update()
    drop = 0.4
    j = keyanim.add_joint(cart, rail, "SLIDER", axis="Z", use_limits=True, distance_min=-drop, distance_max=0.3)
    keyanim.bake_rigid_body(cart, frame_start=1, frame_end=25, density=DENSITY, tolerance=1e-6)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    frames = np.linspace(1.0, 25.0, 24 * 16 + 1)
    z = []
    for f in frames:
        bpy.context.scene.frame_set(int(f), subframe=float(f - int(f)))
        z.append(cart.matrix_world[2][3])
    z = np.array(z)
    t = (frames - 1) / fps
    closed = 0.5 - np.minimum(0.5 * 9.81 * t * t, drop)
    fcurve = compat.find_fcurve(j, "location", 2)
    keyed = np.array([fcurve.evaluate(f) for f in frames])
    t_hit = math.sqrt(2 * drop / 9.81)
    near = np.abs(t - t_hit) < 1.0 / fps
    err = np.abs(z - closed)
    print(f"limited slider: off the closed form by {err[~near].max():.1e} (within a frame of the stop at "
          f"{t_hit * fps + 1:.2f}: {err[near].max():.1e}); lowest {z.min() - (0.5 - drop):+.1e} from the limit; "
          f"keyed z within {keyed.min() - (0.5 - drop):+.1e} of its Limit Location")
    assert z.min() >= 0.5 - drop - 1e-6 and keyed.min() >= 0.5 - drop - 1e-6  # never past it: measured 6e-9
    assert err[~near].max() < 1e-5 and err[near].max() < 1e-5  # measured 3.1e-8 for both (key tolerance 1e-6)
    assert np.abs(z[t > t_hit + 1.0 / fps] - (0.5 - drop)).max() < 1e-6  # it stays there


def test_bad_joint_limits_are_refused_and_change_nothing(keyanim, clean_scene):
    guard = module("keyanim_addon.blender.guard")
    base = box("Base", (0.3, 0.3, 0.1))
    rods, pivots = hanging_rods([0.4])
    j = keyanim.add_joint(rods[0], base, "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[0]),
                          use_limits=True, angle_min=-0.5, angle_max=0.5)
    limit = next(c for c in j.constraints if c.type == "LIMIT_ROTATION")
    bpy.context.scene.frame_set(1)
    before = guard.fingerprint()
    for attr, value, message in (("min_y", 0.9, "min_y 0.9 above max_y 0.5"), ("max_y", math.nan, "max_y = nan")):
        old = getattr(limit, attr)
        setattr(limit, attr, value)
        with pytest.raises(RuntimeError, match=message):
            keyanim.bake_rigid_body(rods, frame_start=1, frame_end=13, density=DENSITY)
        setattr(limit, attr, old)
        assert guard.fingerprint() == before
    limit.influence = 0.5
    with pytest.raises(RuntimeError, match="influence 0.5"):
        keyanim.bake_rigid_body(rods, frame_start=1, frame_end=13, density=DENSITY)
    assert guard.fingerprint() == before
